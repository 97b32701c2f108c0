"""The servo layer shared by both methods: the joint-limited weighted solver (``control.solve``),
the limits policies (``control.limits``), the level-axis task and the task rows
(``control.task``), and the constant-L feature with paper 000's law (``control.features``,
``control.law``). Expected values by hand, from ``np.linalg.lstsq`` or from finite differences."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from naograsp.control import XYZ_YAW, ExponentialGain, PoseFeature, Task
from naograsp.control.features import ConstantInteractionFeature
from naograsp.control.law import clip_norm, constant_matrix_velocity
from naograsp.control.limits import HOLD, STOP, JointLimits
from naograsp.control.solve import (
    PINV,
    nullspace_correction,
    nullspace_projector,
    solve_joint_velocities,
)
from naograsp.control.task import TaskRows, level_axis_task

WIDE = JointLimits(np.full(2, -10.0), np.full(2, 10.0), 0.02, HOLD)


# ------------------------------------------------------------------------ the solver, no limits
def test_weighted_solve_hand_computed():
    # rows x = 1, y = 0, x + y = 3 (weight 2): A^T W A = [[3, 2], [2, 3]], A^T W b = [7, 6]
    # -> (x, y) = ((21 - 12) / 5, (18 - 14) / 5)
    tasks = [
        TaskRows(np.array([[1.0, 0.0], [0.0, 1.0]]), np.array([1.0, 0.0])),
        TaskRows(np.array([[1.0, 1.0]]), np.array([3.0]), weight=2.0),
    ]
    cmd = solve_joint_velocities(tasks, np.zeros(2), 0.05)
    np.testing.assert_allclose(cmd.qdot, [1.8, 0.8], rtol=0, atol=1e-15)
    assert not cmd.at_limit and not cmd.speed_clipped
    # residuals 0.8, 0.8, 0.4 (weight 2): sqrt(0.64 + 0.64 + 2 * 0.16)
    assert cmd.residual == pytest.approx(np.sqrt(1.6), abs=1e-15)
    # one row, one joint, damped: (2 * 4) / (2^2 + 1^2)
    cmd = solve_joint_velocities([TaskRows(np.array([[2.0]]), np.array([4.0]))], [0.0], 0.05,
                                 damping=1.0)  # fmt: skip
    assert cmd.qdot[0] == pytest.approx(1.6, abs=1e-15)


def test_pinv_path_is_the_minimum_norm_solution():
    cmd = solve_joint_velocities([TaskRows(np.array([[1.0, 1.0]]), np.array([2.0]))],
                                 np.zeros(2), 0.05, numerics=PINV)  # fmt: skip
    np.testing.assert_allclose(cmd.qdot, [1.0, 1.0], atol=1e-15)
    with pytest.raises(ValueError, match="unweighted"):
        solve_joint_velocities([TaskRows(np.eye(2), np.ones(2), 2.0)], np.zeros(2), 0.05,
                               numerics=PINV)  # fmt: skip


@pytest.mark.parametrize("seed", range(20))
def test_solve_matches_lstsq_on_random_problems(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 7))
    m1 = int(rng.integers(1, n + 1))
    m2 = n + 2 - m1  # m1 + m2 > n rows: the weighted problem has one least-squares answer
    A1, A2 = rng.normal(size=(m1, n)), rng.normal(size=(m2, n))
    b1, b2 = rng.normal(size=m1), rng.normal(size=m2)
    w2 = float(rng.uniform(0.1, 3.0))
    mu = float(rng.uniform(0.0, 0.3))
    tasks = [TaskRows(A1, b1), TaskRows(A2, b2, w2)]
    limits = JointLimits(np.full(n, -1e6), np.full(n, 1e6), 0.02, HOLD)  # never active
    cmd = solve_joint_velocities(tasks, np.zeros(n), 0.05, limits, damping=mu)
    # argmin |sqrt(W)(A q - b)|^2 + mu^2 |q|^2 as an ordinary least-squares problem
    sw = np.sqrt(np.r_[np.ones(m1), np.full(m2, w2)])
    M = np.vstack([sw[:, None] * np.vstack([A1, A2]), mu * np.eye(n)])
    y = np.r_[sw * np.r_[b1, b2], np.zeros(n)]
    expected = np.linalg.lstsq(M, y, rcond=None)[0]
    np.testing.assert_allclose(cmd.qdot, expected, rtol=1e-9, atol=1e-9)
    assert not cmd.at_limit
    # the pseudo-inverse path: unweighted, minimum norm (also when under-determined)
    cmd = solve_joint_velocities([TaskRows(A1, b1)], np.zeros(n), 0.05, numerics=PINV)
    np.testing.assert_allclose(cmd.qdot, np.linalg.lstsq(A1, b1, rcond=None)[0], atol=1e-9)


# ----------------------------------------------------------------------------- the limits
_A = np.array([[1.0, 0.0], [1.0, 1.0]])
_B = np.array([1.0, 1.5])  # unconstrained: q_dot = (1.0, 0.5)
_Q = np.array([0.95, 0.0])  # joint 0 would reach 1.05, past upper - margin = 0.98, in 0.1 s


def test_hold_policy_holds_the_crossing_joint_at_the_margin_and_resolves_the_other():
    lim = JointLimits([-1.0, -1.0], [1.0, 1.0], 0.02, HOLD)
    cmd = solve_joint_velocities([TaskRows(_A, _B)], _Q, 0.1, lim)
    # joint 0 held: (0.98 - 0.95) / 0.1 = 0.3; joint 1 re-solved on b - A[:, 0] 0.3 = (0.7, 1.2),
    # whose only column (0, 1) gives 1.2
    np.testing.assert_allclose(cmd.qdot, [0.3, 1.2], atol=1e-12)
    assert cmd.at_limit and list(cmd.limited) == [True, False]
    np.testing.assert_allclose(_Q + 0.1 * cmd.qdot, [0.98, 0.12], atol=1e-12)


def test_stop_policy_stops_the_joint_moving_towards_its_limit():
    lim = JointLimits([-1.0, -1.0], [1.0, 1.0], 0.02, STOP)
    cmd = solve_joint_velocities([TaskRows(_A, _B)], _Q, 0.1, lim, numerics=PINV)
    # joint 0 stopped; joint 1 re-solved on the unchanged b: pinv((0, 1)^T) b = 1.5
    np.testing.assert_allclose(cmd.qdot, [0.0, 1.5], atol=1e-12)
    assert list(cmd.limited) == [True, False]
    # past the margin already but moving away from the limit: not stopped (hold would pin it)
    q = np.array([0.99, 0.0])
    b = np.array([-0.05, 0.45])  # unconstrained: (-0.05, 0.5), joint 0 ends at 0.985 > 0.98
    cmd = solve_joint_velocities([TaskRows(_A, b)], q, 0.1, lim, numerics=PINV)
    np.testing.assert_allclose(cmd.qdot, [-0.05, 0.5], atol=1e-12)
    assert not cmd.at_limit
    hold = JointLimits([-1.0, -1.0], [1.0, 1.0], 0.02, HOLD)
    cmd = solve_joint_velocities([TaskRows(_A, b)], q, 0.1, hold)
    # to the margin 0.98 in one period: -0.1; joint 1 on b + 0.1 A[:, 0] = (0.05, 0.55)
    np.testing.assert_allclose(cmd.qdot, [-0.1, 0.55], atol=1e-12)


def test_a_stopped_joint_stands_still_even_when_stopped_on_the_last_pass():
    # one joint: the one pass stops it (mbt_tasks.limited_solve returned its velocity, 1.0)
    lim = JointLimits([-1.0], [1.0], 0.02, STOP)
    cmd = solve_joint_velocities([TaskRows(np.eye(1), np.ones(1))], [0.97], 0.1, lim,
                                 numerics=PINV)  # fmt: skip
    assert cmd.qdot.tolist() == [0.0] and cmd.at_limit


def test_speed_limit_scales_the_whole_solution():
    lim = JointLimits([-10.0, -10.0], [10.0, 10.0], 0.0, HOLD, speed_max=0.5)
    cmd = solve_joint_velocities([TaskRows(_A, _B)], np.zeros(2), 0.1, lim)
    np.testing.assert_allclose(cmd.qdot, [0.5, 0.25], atol=1e-12)  # (1, 0.5) scaled by 1/2
    assert cmd.speed_clipped and not cmd.at_limit


def test_limits_validate():
    with pytest.raises(ValueError, match="policy"):
        JointLimits([0.0], [1.0], 0.0, "brake")
    with pytest.raises(ValueError, match="margin"):
        JointLimits([0.0], [1.0], 0.6)


# ------------------------------------------------------------------- null-space secondaries
def test_secondary_task_and_posture_leave_the_primary_rows_and_the_limited_joints():
    rng = np.random.default_rng(7)
    A1, b1 = rng.normal(size=(2, 4)), rng.normal(size=2)
    A2, b2 = rng.normal(size=(1, 4)), np.array([0.3])
    q0 = np.zeros(4)
    plain = solve_joint_velocities([TaskRows(A1, b1)], q0, 0.05, numerics=PINV)
    cmd = solve_joint_velocities([TaskRows(A1, b1)], q0, 0.05, numerics=PINV,
                                 secondary=TaskRows(A2, b2), secondary_damping=0.0)  # fmt: skip
    np.testing.assert_allclose(A1 @ cmd.qdot, b1, atol=1e-10)  # primary unchanged
    assert (A2 @ cmd.qdot)[0] == pytest.approx(0.3, abs=1e-10)  # 4 joints: room for both
    z = rng.normal(size=4)
    cmd = solve_joint_velocities([TaskRows(A1, b1)], q0, 0.05, numerics=PINV, posture=z)
    np.testing.assert_allclose(A1 @ cmd.qdot, b1, atol=1e-10)
    # the posture's part is z's projection on the null space of A1: orthogonal to A1's rows
    np.testing.assert_allclose(cmd.qdot - plain.qdot, z - np.linalg.pinv(A1) @ (A1 @ z),
                               atol=1e-10)  # fmt: skip
    limited = np.array([False, True, False, False])
    P = nullspace_projector(A1, limited)
    assert np.all(P[1] == 0.0) and np.all(P[:, 1] == 0.0)
    dq = nullspace_correction(A1, plain.qdot, A2, b2, 1e-3, limited=limited)
    assert dq[1] == 0.0
    np.testing.assert_allclose((A1 * ~limited) @ dq, 0.0, atol=1e-10)


# ------------------------------------------------------------------------ tasks and features
def test_level_axis_task_row_matches_finite_differences():
    rng = np.random.default_rng(3)
    n = np.array([0.1, -0.2, 1.0]) / np.linalg.norm([0.1, -0.2, 1.0])
    R0 = pin.exp3(rng.normal(size=3))
    a_body = np.array([0.0, 0.0, 1.0])  # the axis in the moving frame
    J = rng.normal(size=(3, 5))  # angular Jacobian, in the moving frame's axes
    rows, e = level_axis_task(R0 @ a_body, n, J, gain=2.0, R=R0, scale=0.05, weight=0.3)
    assert e == pytest.approx((R0 @ a_body) @ n, abs=1e-15)
    qdot = rng.normal(size=5)
    h = 1e-6
    # the frame turns by omega = J qdot (its own axes): R(h) = R0 exp3(h omega)
    ep = (R0 @ pin.exp3(h * (J @ qdot)) @ a_body) @ n
    em = (R0 @ pin.exp3(-h * (J @ qdot)) @ a_body) @ n
    assert (rows.A @ qdot)[0] == pytest.approx(0.05 * (ep - em) / (2 * h), abs=1e-8)
    assert rows.b[0] == pytest.approx(-2.0 * e * 0.05, abs=1e-15)
    assert rows.weights().tolist() == [0.3]


def test_task_rows_solved_by_pinv_are_the_task_step_bit_for_bit():
    """The mbt arm's eq. 3 through ``control.solve`` is ``Task.step``'s, to the last bit."""
    rng = np.random.default_rng(5)
    M = np.eye(4)
    M[:3, :3] = pin.exp3(np.array([0.1, -0.2, 0.3]))
    M[:3, 3] = (0.02, -0.01, 0.05)
    f = PoseFeature(M, XYZ_YAW)
    J = rng.normal(size=(6, 5))
    rows = Task(ExponentialGain(1.2)).rows(f, J, t=0.0)
    np.testing.assert_array_equal(rows.b, -1.2 * f.error())
    cmd = solve_joint_velocities([rows], np.zeros(5), 0.05, numerics=PINV)
    assert np.array_equal(cmd.qdot, Task(ExponentialGain(1.2)).step(f, J, t=0.0))


def test_constant_interaction_feature_error_and_law():
    L = np.array([[2.0, 0.5], [-1.0, 3.0]])
    feat = ConstantInteractionFeature(L).at([10.0, 20.0], [12.0, 17.0])
    np.testing.assert_array_equal(feat.error(), [-2.0, 3.0])
    assert feat.interaction_matrix() is feat.L
    # L^-1 = [[3, -0.5], [1, 2]] / 6.5, so L^-1 e = (-7.5, 4) / 6.5; v = -1.5 L^-1 e
    v = constant_matrix_velocity(feat.L_pinv, feat.error(), 1.5)
    np.testing.assert_allclose(v, [11.25 / 6.5, -6.0 / 6.5], atol=1e-14)
    np.testing.assert_allclose(clip_norm(v.copy(), 1.0), v / np.linalg.norm(v), atol=1e-15)
    assert clip_norm(np.array([0.3, 0.4]), 1.0).tolist() == [0.3, 0.4]


def test_constant_interaction_matrix_estimated_from_moves():
    L = np.array([[800.0, -120.0], [60.0, 950.0]])  # px per m
    d = 0.015
    X = np.array([[0, 0], [d, 0], [-d, 0], [0, 0], [0, d], [0, -d], [0, 0]]) + [0.2, -0.1]
    S = X @ L.T + [160.0, 120.0]
    est = ConstantInteractionFeature.estimate(X, S, rank_tol=1e-3 * d)
    assert est is not None
    feat, rms = est
    np.testing.assert_allclose(feat.L, L, rtol=1e-9)
    assert rms < 1e-9
    along_x = X * [1.0, 0.0]  # the hand never moved along y
    assert ConstantInteractionFeature.estimate(along_x, S, rank_tol=1e-3 * d) is None
