"""Eq. 9 and eq. 10 against finite differences of the features under a small camera twist."""

import numpy as np
import pinocchio as pin
import pytest

from naograsp.control import XYZ_YAW, PointFeature, PoseFeature, rotation_block

H = 1e-6


def _project(P: np.ndarray) -> np.ndarray:
    return P[:2] / P[2]


def _moved(V: np.ndarray) -> pin.SE3:
    """Pose of the moved frame in the old one after the body-frame twist V (v, ω) for unit time."""
    return pin.exp6(pin.Motion(V))


def _numeric_point_jacobian(P_c: np.ndarray) -> np.ndarray:
    """d s / d V: the camera moves by exp6(h e_i); the fixed point is re-expressed, re-projected."""
    L = np.zeros((2, 6))
    for i in range(6):
        V = np.zeros(6)
        V[i] = H
        s_p = _project(_moved(V).actInv(P_c))
        s_m = _project(_moved(-V).actInv(P_c))
        L[:, i] = (s_p - s_m) / (2 * H)
    return L


def _s_pose(M: pin.SE3) -> np.ndarray:
    return np.concatenate([M.translation, pin.log3(M.rotation)])


def _numeric_pose_jacobian(cMd: pin.SE3) -> np.ndarray:
    """d (t, θu) / d V: the current frame moves by exp6(h e_i), the desired frame stays fixed."""
    L = np.zeros((6, 6))
    for i in range(6):
        V = np.zeros(6)
        V[i] = H
        s_p = _s_pose(_moved(V).actInv(cMd))
        s_m = _s_pose(_moved(-V).actInv(cMd))
        L[:, i] = (s_p - s_m) / (2 * H)
    return L


@pytest.mark.parametrize("seed", range(5))
def test_point_interaction_matrix_matches_finite_differences(seed):
    rng = np.random.default_rng(seed)
    P_c = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.4, 0.4), rng.uniform(0.3, 2.0)])
    f = PointFeature.from_point(P_c)
    np.testing.assert_allclose(f.interaction_matrix(), _numeric_point_jacobian(P_c), atol=1e-7)


def test_point_feature_error_and_hand_case():
    f = PointFeature.from_point([0.2, -0.1, 2.0], s_star=(0.05, 0.0))
    np.testing.assert_allclose(f.s, [0.1, -0.05])
    np.testing.assert_allclose(f.error(), [0.05, -0.05])
    # by hand at x = 0.1, y = -0.05, Z = 2, with the textbook entries -(1 + x²) and 1 + y²
    # (eq. 9 as printed swaps them: -(1 + y²), 1 + x²; the finite-difference test above decides)
    expected = [
        [-0.5, 0.0, 0.05, -0.005, -(1 + 0.01), -0.05],
        [0.0, -0.5, -0.025, 1 + 0.0025, 0.005, -0.1],
    ]
    np.testing.assert_allclose(f.interaction_matrix(), expected)
    with pytest.raises(ValueError, match="Z"):
        PointFeature.from_point([0.0, 0.0, -1.0])


def _random_pose(rng, angle: float) -> pin.SE3:
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    return pin.SE3(pin.exp3(angle * axis), rng.uniform(-0.3, 0.3, size=3))


@pytest.mark.parametrize("angle", [0.0, 1e-3, 0.3, 1.2, 2.6])
def test_pose_interaction_matrix_matches_finite_differences(angle):
    rng = np.random.default_rng(int(angle * 1000) + 7)
    cMd = _random_pose(rng, angle)
    f = PoseFeature(cMd)
    L_num = _numeric_pose_jacobian(cMd)
    np.testing.assert_allclose(f.interaction_matrix(), L_num, atol=2e-6)
    # Sign documented in PoseFeature: top block (-I, [t]x) as printed in eq. 10, rotation block is
    # -L_ω (the printed +L_ω would be wrong for θu of cRd).
    np.testing.assert_allclose(L_num[:3, :3], -np.eye(3), atol=1e-6)
    np.testing.assert_allclose(L_num[:3, 3:], pin.skew(cMd.translation), atol=1e-6)
    np.testing.assert_allclose(L_num[3:, 3:], -rotation_block(pin.log3(cMd.rotation)), atol=2e-6)


def test_pose_feature_accepts_homogeneous_matrix_and_selects_xyz_yaw():
    rng = np.random.default_rng(3)
    cMd = _random_pose(rng, 0.7)
    f = PoseFeature(cMd.homogeneous)
    np.testing.assert_allclose(f.error(), np.concatenate([cMd.translation, pin.log3(cMd.rotation)]))
    g = f.select(XYZ_YAW)
    np.testing.assert_allclose(g.error(), f.error()[[0, 1, 2, 5]])
    np.testing.assert_allclose(g.interaction_matrix(), f.interaction_matrix()[[0, 1, 2, 5]])
    assert g.interaction_matrix().shape == (4, 6)
    # a pure yaw: θu_z is the yaw angle, the translation norm is ||t||
    yaw = PoseFeature(pin.SE3(pin.rpy.rpyToMatrix(0, 0, 0.4), np.array([0.03, 0.04, 0.0])), XYZ_YAW)
    np.testing.assert_allclose(yaw.error(), [0.03, 0.04, 0.0, 0.4], atol=1e-12)
    assert yaw.translation_norm() == pytest.approx(0.05)
    assert yaw.rotation_norm() == pytest.approx(0.4)
    oMc, oMd = _random_pose(rng, 1.0), _random_pose(rng, 2.0)
    np.testing.assert_allclose(
        PoseFeature.from_poses(oMc, oMd).M.homogeneous,
        np.linalg.inv(oMc.homogeneous) @ oMd.homogeneous,
        atol=1e-12,
    )
    with pytest.raises(ValueError, match="dofs"):
        f.select((0, 0, 7))


@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-5, 1e-4, 0.5, 2.0, 3.0])
def test_rotation_block_equals_pinocchio_log_jacobian(angle):
    """L_ω(φ) of eq. 10 = Jacobian of log3 at R^T = exp3(-φ) (pin.Jlog3: d log3(R exp ω)/dω)."""
    rng = np.random.default_rng(11)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    phi = angle * axis
    expected = pin.Jlog3(pin.exp3(-phi))
    np.testing.assert_allclose(rotation_block(phi), expected, atol=1e-9)


def test_pose_servo_closed_loop_decays_exponentially():
    """Free-flying frame (J = I): eq. 3 with eq. 10 makes (t, θu) decay as exp(-λ t)."""
    rng = np.random.default_rng(5)
    cMd = _random_pose(rng, 1.5)
    lam, dt, steps = 1.0, 0.002, 1000
    e0 = PoseFeature(cMd).error()
    M = cMd
    for _ in range(steps):
        f = PoseFeature(M)
        V = np.linalg.solve(f.interaction_matrix(), -lam * f.error())
        M = _moved(V * dt).actInv(M)
    np.testing.assert_allclose(PoseFeature(M).error(), e0 * np.exp(-lam * dt * steps), atol=2e-3)


def test_point_servo_closed_loop_decays_exponentially():
    """Free camera (J = I): eq. 3 with eq. 9 makes s - s* decay as exp(-λ t), straight line."""
    P = np.array([0.3, -0.2, 1.0])
    lam, dt, steps = 2.0, 0.001, 1000
    e0 = PointFeature.from_point(P).error()
    for _ in range(steps):
        f = PointFeature.from_point(P)
        V = np.linalg.pinv(f.interaction_matrix()) @ (-lam * f.error())
        P = _moved(V * dt).actInv(P)
    np.testing.assert_allclose(PointFeature.from_point(P).error(), e0 * np.exp(-2.0), atol=1e-3)


def test_pose_feature_from_a_matrix_keeps_that_pose_after_the_matrix_changes():
    """The feature copies the matrix it is given: its M (made on first read), t and θu stay
    those of the pose at construction (pinocchio's SE3 and log3 of it) when the caller's array
    is overwritten afterwards, and it equals the feature built from the SE3 itself."""
    M = pin.SE3(pin.exp3(np.array([0.3, -0.2, 0.5])), np.array([0.1, -0.05, 0.2]))
    H = M.homogeneous.copy()
    f = PoseFeature(H, XYZ_YAW)
    H[:] = np.eye(4)  # the caller reuses its array
    assert np.array_equal(f.M.homogeneous, M.homogeneous)
    np.testing.assert_array_equal(f.translation, M.translation)
    np.testing.assert_allclose(f.theta_u, pin.log3(M.rotation), atol=1e-15)
    np.testing.assert_allclose(f.error(), np.r_[M.translation, pin.log3(M.rotation)[2]], atol=1e-15)
    assert f == PoseFeature(M, XYZ_YAW)


@pytest.mark.parametrize("bad", [(0, 0), (6,), (), (0, -1)])
def test_pose_feature_rejects_bad_rows_after_good_ones_were_seen(bad):
    """A checked dofs tuple is remembered; a bad one is still rejected afterwards, and a list of
    the same rows gives the same selection."""
    H = np.eye(4)
    assert PoseFeature(H, (0, 1, 2, 5)).dofs == XYZ_YAW
    assert PoseFeature(H, [0, 1, 2, 5]).dofs == XYZ_YAW
    with pytest.raises(ValueError):
        PoseFeature(H, bad)
