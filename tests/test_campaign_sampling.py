import numpy as np
import pytest

from naograsp.campaign.sampling import (
    grid_positions,
    points_in_polygon,
    sample_positions,
    trial_seeds,
)

# An L-shaped (non-convex) region, metres.
L_SHAPE = [[0.10, -0.10], [0.30, -0.10], [0.30, 0.00], [0.20, 0.00], [0.20, 0.10], [0.10, 0.10]]


def _inside_l(p):
    x, y = p[:, 0], p[:, 1]
    lower = (x > 0.10) & (x < 0.30) & (y > -0.10) & (y < 0.00)
    upper = (x > 0.10) & (x < 0.20) & (y >= 0.00) & (y < 0.10)
    return lower | upper


def test_polygon_sampling_reproducible_and_inside():
    a = sample_positions(500, L_SHAPE, seed=3)
    b = sample_positions(500, L_SHAPE, seed=3)
    c = sample_positions(500, L_SHAPE, seed=4)
    assert a.shape == (500, 2)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    assert _inside_l(a).all()  # independent inside test
    assert points_in_polygon(a, np.array(L_SHAPE)).all()
    # uniform: the lower bar has 2/3 of the area
    frac_lower = np.mean(a[:, 1] < 0.0)
    assert 0.60 < frac_lower < 0.73
    # n = 0 works
    assert sample_positions(0, L_SHAPE, seed=1).shape == (0, 2)


def test_rectangle_forms():
    rect = {"x": [0.1, 0.2], "y": [-0.05, 0.05]}
    p = sample_positions(200, rect, seed=0)
    assert ((p[:, 0] >= 0.1) & (p[:, 0] <= 0.2) & (np.abs(p[:, 1]) <= 0.05)).all()
    q = sample_positions(200, [[0.1, -0.05], [0.2, 0.05]], seed=0)
    r = sample_positions(200, {"xmin": 0.1, "xmax": 0.2, "ymin": -0.05, "ymax": 0.05}, seed=0)
    np.testing.assert_array_equal(p, q)
    np.testing.assert_array_equal(p, r)
    # the same as drawing directly from default_rng(seed)
    np.testing.assert_array_equal(
        p, np.random.default_rng(0).uniform([0.1, -0.05], [0.2, 0.05], size=(200, 2))
    )
    with pytest.raises(ValueError):
        sample_positions(3, {"x": [0, 0], "y": [0, 1]}, seed=0)


def test_grid_positions():
    g = grid_positions(2, 3, {"x": [0.0, 0.2], "y": [0.0, 0.3]})
    expected = np.array(
        [[0.05, 0.05], [0.15, 0.05], [0.05, 0.15], [0.15, 0.15], [0.05, 0.25], [0.15, 0.25]]
    )
    np.testing.assert_allclose(g, expected)
    gl = grid_positions(4, 4, L_SHAPE)
    assert 0 < len(gl) < 16 and _inside_l(gl).all()
    assert len(gl) == 12  # the 4 cells of the missing corner are dropped


def test_trial_seeds():
    s = trial_seeds(2024, 300)
    assert s == trial_seeds(2024, 300)
    assert len(set(s)) == 300
    assert all(isinstance(v, int) and 0 <= v < 2**32 for v in s)
    assert trial_seeds(2024, 10) == s[:10]  # growing a campaign keeps the earlier seeds
    assert trial_seeds(2025, 10) != s[:10]
    expected0 = int(np.random.SeedSequence(2024).spawn(1)[0].generate_state(1)[0])
    assert s[0] == expected0
