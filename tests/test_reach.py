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
