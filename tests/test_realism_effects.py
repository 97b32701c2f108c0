"""Realism as effect objects (issue 21): each effect owns its profile fields and draws from a
stream of its own, so a subset of a profile's effects draws what the full profile draws.

Expected values: the joint play and the stiffness loss by hand from their definitions
(configs/realism.toml's comments), the tilt's law from N(bias, std) magnitudes, the streams'
independence by running the same effect with and without the others."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from naograsp.robot.realism import (
    EFFECT_NAMES,
    EFFECTS,
    IDEAL,
    PAPER,
    JointPlay,
    Realism,
    RealismProfile,
    StiffnessLoss,
    get_profile,
    stream,
)

JOINTS = ("HeadYaw", "LHipPitch", "RKneePitch", "RElbowRoll")


def _field_names() -> set[str]:
    return {f.name for f in dataclasses.fields(RealismProfile)} - {"name"}


def test_every_profile_field_belongs_to_exactly_one_effect():
    owned = [p for e in EFFECTS for p in e.params]
    assert sorted(owned) == sorted(_field_names())
    assert EFFECT_NAMES == ("tilt", "encoders", "play", "stiffness", "image_noise")
    assert PAPER.effects == EFFECT_NAMES and IDEAL.effects == ()


def test_a_subset_keeps_its_fields_and_zeroes_the_others():
    p = get_profile("paper:encoders+tilt")
    assert p == get_profile("paper", effects=("tilt", "encoders"))
    assert p.name == "paper:tilt+encoders"  # EFFECTS order, whatever the order asked
    assert p.effects == ("tilt", "encoders")
    kept = {f for e in EFFECTS if e.name in ("encoders", "tilt") for f in e.params}
    for f in _field_names():
        assert getattr(p, f) == (getattr(PAPER, f) if f in kept else 0.0), f
    assert get_profile(p.name) == p  # the name parses back


@pytest.mark.parametrize(
    "name, effects, match",
    [
        ("paper:wobble", None, "wobble"),
        ("paper:", None, "none"),
        ("perfect", None, "unknown realism profile 'perfect'"),
        ("paper:encoders", ("tilt",), "not both"),
        ("paper", ("encoder",), "encoder"),
    ],
)
def test_bad_subsets_are_one_line_errors(name, effects, match):
    with pytest.raises(ValueError, match=match) as e:
        get_profile(name, effects=effects)
    assert "\n" not in str(e.value)


def test_config_accepts_a_subset_and_refuses_an_unknown_effect():
    from naograsp.experiment.config import ConfigError, load_config

    cfg = load_config(None, {"trial": {"realism": "paper:image_noise"}})
    assert cfg.trial.realism == "paper:image_noise"
    with pytest.raises(ConfigError, match="realism"):
        load_config(None, {"trial": {"realism": "paper:noise"}})


def test_each_effect_draws_the_same_alone_as_with_all_the_others():
    """Keyed streams: the tilt and the encoder offsets and noise of seed 7 do not depend on which
    other effects are on, nor on how much the image noise drew before."""
    full, q = Realism(PAPER, 7), np.zeros(len(JOINTS))
    full.start(JOINTS, q)
    for _ in range(5):
        full.image(np.zeros((24, 32, 3), np.uint8))
    tilt_alone = Realism(get_profile("paper:tilt"), 7)
    assert full.table_tilt((0.0, 0.0)) == tilt_alone.table_tilt((0.0, 0.0))
    enc_alone = Realism(get_profile("paper:encoders"), 7)
    enc_alone.start(JOINTS, q)
    np.testing.assert_array_equal(full.offsets, enc_alone.offsets)
    np.testing.assert_array_equal(full.read_encoders(q), enc_alone.read_encoders(q))
    other = Realism(PAPER, 8)
    other.start(JOINTS, q)
    assert np.abs(other.offsets - full.offsets).max() > 0
    assert Realism(IDEAL, 7).effects == {} and Realism(IDEAL, 7).offsets is None


def test_streams_are_keyed_by_name_and_seed():
    a = stream(3, "realism.tilt").random(4)
    np.testing.assert_array_equal(a, stream(3, "realism.tilt").random(4))
    assert not np.array_equal(a, stream(3, "realism.encoders").random(4))
    assert not np.array_equal(a, stream(4, "realism.tilt").random(4))
    assert not np.array_equal(a, np.random.default_rng(3).random(4))  # not the root stream


def test_tilt_magnitude_and_direction_follow_the_profile():
    """Magnitude ~ N(bias, std) about an axis of uniform direction: over n seeds the mean
    magnitude is within 4 standard errors of the bias, and the mean direction vector ~ 0."""
    n = 2000
    t = np.array([Realism(PAPER, s).table_tilt((0.0, 0.0)) for s in range(n)])
    mag = np.hypot(t[:, 0], t[:, 1])  # = |magnitude| (negative below bias - 3.3 std only)
    assert mag.mean() == pytest.approx(PAPER.table_tilt_bias_deg, abs=4 * 1.4 / math.sqrt(n))
    assert mag.std() == pytest.approx(PAPER.table_tilt_std_deg, rel=0.1)
    unit = t / mag[:, None]
    assert np.abs(unit.mean(axis=0)).max() < 4 / math.sqrt(2 * n)  # each axis: var 1/2
    # the configured tilt is added to the draw
    r1, r2 = Realism(PAPER, 5), Realism(PAPER, 5)
    d = np.subtract(r1.table_tilt((1.0, -2.0)), r2.table_tilt((0.0, 0.0)))
    np.testing.assert_allclose(d, [1.0, -2.0], atol=1e-12)


def test_joint_play_is_a_dead_band_around_the_command():
    e = JointPlay(RealismProfile(name="t", joint_play_rad=0.1), np.random.default_rng(0))
    e.start(JOINTS, np.zeros(1))
    # by hand: the output moves only when the command leaves [out - 0.1, out + 0.1]
    for cmd, out in ((0.05, 0.0), (0.25, 0.15), (0.2, 0.15), (0.0, 0.1), (-0.3, -0.2)):
        assert e.joint_targets(np.array([cmd]))[0] == pytest.approx(out), cmd


def test_stiffness_loss_is_linear_per_minute_down_to_a_fifth():
    e = StiffnessLoss(RealismProfile(name="t", stiffness_loss_per_min=0.05), None)
    s = np.array([1.0, 0.5])
    np.testing.assert_allclose(e.stiffness(s, 60.0), [0.95, 0.475])
    np.testing.assert_allclose(e.stiffness(s, 30.0), [0.975, 0.4875])
    np.testing.assert_allclose(e.stiffness(s, 60.0 * 100), [0.2, 0.1])
