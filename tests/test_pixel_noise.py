"""The camera's pixel noise: an 8-bit image of the scene plus Gaussian noise of the profile's std.

Expected values from the model itself, written independently of the code: a pixel of integer
intensity i with noise std * z, z ~ N(0, 1), is recorded as clip(floor(i + std z), 0, 255), so the
recorded error k = floor(std z) has P(k) = Phi((k + 1) / std) - Phi(k / std) (math.erf here)."""

import math

import numpy as np
import pytest

from naograsp.robot.realism import PAPER, ImageNoise, RealismProfile, pixel_noise_table


def _phi(x: float) -> float:
    return 0.5 * (1.0 + math.erf(x / math.sqrt(2.0)))


@pytest.mark.parametrize("std", [0.7, 3.0, 10.0])
def test_table_has_the_law_of_the_recorded_noise(std):
    table = pixel_noise_table(std)
    n = table.size
    values, counts = np.unique(table, return_counts=True)
    for k, c in zip(values, counts, strict=True):
        p = _phi((k + 1) / std) - _phi(k / std)
        if k in (values[0], values[-1]):  # the extreme entries also hold the far tails
            p = _phi((k + 1) / std) if k == values[0] else 1.0 - _phi(k / std)
        assert abs(c / n - p) <= 1.0 / n, (k, c / n, p)
    assert table.dtype == np.int16 and not table.flags.writeable


def _noise(std: float, seed: int) -> ImageNoise:
    """The camera-noise effect on its own (no world: the noise needs none)."""
    return ImageNoise(RealismProfile(name="t", image_noise_std=std), np.random.default_rng(seed))


def test_noisy_image_statistics_match_additive_gaussian_noise():
    std = PAPER.image_noise_std
    img = np.full((240, 320, 3), 128, np.uint8)
    out = _noise(std, 0).image(img).astype(float)
    # floor(std z) has mean -1/2 and variance std^2 + 1/12 (Sheppard's correction; std >> 1/12)
    m = out.size
    assert out.mean() == pytest.approx(127.5, abs=4 * math.sqrt((std**2 + 1 / 12) / m))
    assert out.var() == pytest.approx(std**2 + 1 / 12, rel=0.02)


def test_dark_pixels_clip_at_zero_like_the_camera():
    std = 3.0
    img = np.zeros((200, 200, 3), np.uint8)
    out = _noise(std, 1).image(img)
    # P(recorded 0) = P(floor(std z) <= 0) = Phi(1 / std)
    assert (out == 0).mean() == pytest.approx(_phi(1 / std), abs=0.005)
    assert out.dtype == np.uint8 and out.max() <= 13


def test_noise_is_drawn_from_the_trial_generator():
    img = np.full((24, 32, 3), 100, np.uint8)
    a = _noise(3.0, 5).image(img)
    b = _noise(3.0, 5).image(img)
    c = _noise(3.0, 6).image(img)
    np.testing.assert_array_equal(a, b)
    assert (a != c).any()


@pytest.mark.parametrize(
    "shape, before",
    [
        ((240, 320, 3), "none"),  # the fast path: raw 64-bit draws read as uint16
        ((240, 320, 3), "uint32"),  # a 32-bit half left in the generator: integers()
        ((5, 7, 3), "none"),  # not a multiple of 4 values: integers()
        ((8, 2), "normal"),
    ],
)
def test_uniform16_is_numpys_integers_draw(shape, before):
    """The noise's uniforms equal numpy's own ``integers(0, 2**16, uint16)``, value for value,
    and leave the generator where ``integers`` leaves it (later draws unchanged)."""
    from naograsp.robot.realism import uniform16

    def gen():
        g = np.random.default_rng(11)
        if before == "uint32":
            g.integers(0, 10, size=3, dtype=np.uint32)  # odd number of 32-bit draws
        elif before == "normal":
            g.normal(size=3)
        return g

    a, b = gen(), gen()
    expected = a.integers(0, 1 << 16, size=shape, dtype=np.uint16)
    got = uniform16(b, shape)
    assert got.dtype == np.uint16 and got.shape == shape
    np.testing.assert_array_equal(got, expected)
    sa, sb = a.bit_generator.state, b.bit_generator.state
    assert sb["state"] == sa["state"] and sb["has_uint32"] == sa["has_uint32"]
    # (``uinteger``, a stale half, is only read when ``has_uint32`` is set)
    assert b.random() == a.random()
    np.testing.assert_array_equal(
        b.integers(0, 1000, size=5, dtype=np.uint32), a.integers(0, 1000, size=5, dtype=np.uint32)
    )
