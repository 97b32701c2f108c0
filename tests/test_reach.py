"""The kinematic reach grid drawn on the success map (naograsp.experiment.reach)."""

import numpy as np

from naograsp.experiment.reach import ReachChecker, reach_grid

GRASP_POINT = (0.038, 0.0, -0.012)
HEIGHTS = (0.065, 0.022)


def test_reachable_points_lie_within_the_arms_length_of_the_shoulder():
    """Facts sheet: shoulder -> elbow 105 mm (+15 mm offset), forearm 55.95 mm, hand offset
    57.75 mm, plus the grasp point's 38 mm: no grasp point is farther than ~0.272 m from the
    shoulder joint, so no reachable cube centre is either (at the grasp height)."""
    g = reach_grid(0.16, 0.03, GRASP_POINT, HEIGHTS, (-0.09, 0.10, -0.30, 0.05), step=0.02)
    chk = ReachChecker(0.16, 0.03, GRASP_POINT, HEIGHTS)
    shoulder = (chk.T_nt @ np.r_[_shoulder(), 1.0])[:3]
    arm = 0.105 + 0.015 + 0.05595 + 0.05775 + 0.038
    gx, gy = np.meshgrid(g.xs, g.ys)
    for x, y in zip(gx[g.mask], gy[g.mask], strict=True):
        d = np.linalg.norm(np.array([x, y, 0.16 + HEIGHTS[1]]) - shoulder)
        assert d <= arm + 1e-3
    assert g.mask.any() and not g.mask.all()


def _shoulder() -> np.ndarray:
    """The right shoulder joint's origin in the torso frame (facts sheet: 0, -0.098, 0.100)."""
    return np.array([0.0, -0.098, 0.100])


def test_the_default_cube_is_reachable_and_a_far_cube_is_not():
    chk = ReachChecker(0.16, 0.03, GRASP_POINT, HEIGHTS)
    ok, q = chk.reachable((0.0, -0.10), [chk.q0])  # where the scripted grasp test grasps
    assert ok and q is not None
    ok, _ = chk.reachable((0.20, -0.10), [chk.q0])  # 0.39 m from the shoulder
    assert not ok


def test_cross3_is_numpys_cross_bit_for_bit():
    from naograsp.experiment.reach import _cross3

    rng = np.random.default_rng(3)
    for a, b in rng.normal(size=(200, 2, 3)):
        np.testing.assert_array_equal(_cross3(a, b), np.cross(a, b))
    col = np.eye(3)[:, 2]  # a column view, as the IK passes R[:, 2]
    np.testing.assert_array_equal(_cross3(col, np.array([1.0, 2.0, 3.0])), [-2.0, 1.0, 0.0])


def test_a_grid_is_computed_once_per_geometry_and_read_only(monkeypatch):
    from naograsp.experiment import reach

    calls = []
    tiny = reach.ReachGrid(np.zeros(2), np.zeros(1), np.zeros((1, 2), bool))

    def fake(*args):
        calls.append(args)
        return tiny

    monkeypatch.setattr(reach, "compute_reach_grid", fake)
    monkeypatch.setattr(reach, "_JOBS", {})
    extent = (0.0, 0.02, 0.0, 0.01)
    g1 = reach.reach_grid(0.16, 0.03, GRASP_POINT, HEIGHTS, extent)
    g2 = reach.reach_grid(0.16, 0.03, list(GRASP_POINT), HEIGHTS, extent, step=0.01)
    assert g1 is g2 is tiny and len(calls) == 1
    assert not g1.mask.flags.writeable
    reach.reach_grid(0.16, 0.03, GRASP_POINT, HEIGHTS, extent, step=0.005)
    assert len(calls) == 2
