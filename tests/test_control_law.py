"""Eq. 3, velocity clipping, Task and convergence_time."""

import numpy as np
import pinocchio as pin
import pytest

from naograsp.control import (
    XYZ_YAW,
    ExponentialGain,
    PointFeature,
    PoseFeature,
    SwitchingGain,
    Task,
    clip_joint_velocities,
    convergence_time,
    joint_velocities,
)


def test_square_invertible_reproduces_edot():
    rng = np.random.default_rng(0)
    L = rng.normal(size=(6, 6)) + 3 * np.eye(6)
    J = rng.normal(size=(6, 6)) + 3 * np.eye(6)
    edot = rng.normal(size=6)
    qdot = joint_velocities(L, J, edot)
    np.testing.assert_allclose(L @ J @ qdot, edot, atol=1e-10)
    np.testing.assert_allclose(qdot, np.linalg.solve(L @ J, edot), atol=1e-10)


def test_redundant_gives_minimum_norm_solution():
    rng = np.random.default_rng(1)
    L, J, edot = rng.normal(size=(2, 6)), rng.normal(size=(6, 7)), rng.normal(size=2)
    qdot = joint_velocities(L, J, edot)
    A = L @ J
    np.testing.assert_allclose(A @ qdot, edot, atol=1e-10)
    # minimum norm: qdot lies in the row space of A (orthogonal to the null space)
    null = np.linalg.svd(A)[2][2:]
    np.testing.assert_allclose(null @ qdot, 0.0, atol=1e-10)


def test_damped_least_squares_matches_primal_form():
    rng = np.random.default_rng(2)
    L, J, edot = rng.normal(size=(4, 6)), rng.normal(size=(6, 5)), rng.normal(size=4)
    mu = 0.3
    A = L @ J
    # argmin ||A q - e||² + μ² ||q||²  <=>  (AᵀA + μ² I) q = Aᵀ e
    expected = np.linalg.solve(A.T @ A + mu**2 * np.eye(5), A.T @ edot)
    np.testing.assert_allclose(joint_velocities(L, J, edot, damping=mu), expected, atol=1e-10)
    with pytest.raises(ValueError):
        joint_velocities(L, J, edot[:3])


def test_clip_keeps_direction_and_limits():
    q, sat = clip_joint_velocities(np.array([2.0, -1.0, 0.5]), 1.0)
    np.testing.assert_allclose(q, [1.0, -0.5, 0.25])
    assert sat
    q, sat = clip_joint_velocities(np.array([0.3, -3.0, 1.0]), np.array([0.5, 2.0, 4.0]))
    np.testing.assert_allclose(q, np.array([0.3, -3.0, 1.0]) * (2.0 / 3.0))
    assert sat and np.all(np.abs(q) <= np.array([0.5, 2.0, 4.0]) + 1e-12)
    q, sat = clip_joint_velocities(np.array([0.1, -0.2]), 1.0)
    np.testing.assert_allclose(q, [0.1, -0.2])
    assert not sat


def test_task_point_feature_free_camera():
    f = PointFeature.from_point([0.2, 0.1, 1.0])
    task = Task(ExponentialGain(0.5))
    qdot = task.step(f, np.eye(6), t=0.0)
    np.testing.assert_allclose(f.interaction_matrix() @ qdot, -0.5 * f.error(), atol=1e-12)
    assert task.trace == [(0.0, pytest.approx(np.hypot(0.2, 0.1)))]


def test_task_pose_feature_schedules_on_translation_norm():
    # translation 3 cm (< e_lim = 5 cm) but 0.5 rad of yaw: the full norm is > e_lim,
    # the translation norm is not, so the switching law must use λ1.
    cMd = pin.SE3(pin.rpy.rpyToMatrix(0, 0, 0.5), np.array([0.03, 0.0, 0.0]))
    f = PoseFeature(cMd, XYZ_YAW)
    task = Task(SwitchingGain(lam0=1.0, lam1=5.0, e_lim=0.05))
    rng = np.random.default_rng(3)
    J = rng.normal(size=(6, 5))
    qdot = task.step(f, J, t=1.0)
    np.testing.assert_allclose(f.interaction_matrix() @ J @ qdot, -5.0 * f.error(), atol=1e-10)
    assert task.norms[0] == pytest.approx(0.03)
    assert task.times[0] == 1.0


def test_convergence_time_counts_the_last_entry():
    t = np.arange(10.0)
    n = [5, 4, 3, 0.5, 0.8, 2, 0.9, 0.6, 0.4, 0.3]
    assert convergence_time(t, n, 1.0) == 6.0  # dips at t=3, back above at t=5, stays from t=6
    assert convergence_time(t, n, 0.1) is None  # never
    assert convergence_time(t, n[:-1] + [1.5], 1.0) is None  # ends above
    assert convergence_time(t, [0.5] * 10, 1.0) == 0.0  # always below
    assert convergence_time(t, n[:-1] + [1.0], 1.0) == 6.0  # == e_inf counts as converged
    assert convergence_time([], [], 1.0) is None
