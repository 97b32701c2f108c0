"""The small fixed-size helpers of the control loops give numpy's answers bit for bit."""

import numpy as np
import pinocchio as pin
import pytest

from naograsp.control import ExponentialGain, PoseFeature, Task
from naograsp.control.features import XYZ_YAW
from naograsp.control.law import joint_velocities, pseudo_inverse_solve
from naograsp.control.linalg import ErrState, cross3, inv, norm, pinv, skew3, solve


def _vectors(rng, n=2000):
    for _ in range(n):
        yield rng.normal(size=3) * 10.0 ** rng.uniform(-6, 6)


def test_cross3_and_skew3_are_numpy_bitwise():
    rng = np.random.default_rng(0)
    for a, b in zip(_vectors(rng), _vectors(rng), strict=True):
        assert np.array_equal(cross3(a, b), np.cross(a, b))
        np.testing.assert_allclose(skew3(a) @ b, np.cross(a, b), rtol=1e-12, atol=1e-300)
    R = rng.normal(size=(3, 3))
    assert np.array_equal(cross3(R[:, 0], R[:, 2]), np.cross(R[:, 0], R[:, 2]))  # strided views
    assert np.array_equal(cross3((1, 0, 0), [0, 1, 0]), [0.0, 0.0, 1.0])
    np.testing.assert_array_equal(
        skew3(np.array([1.0, 2.0, 3.0])), [[0, -3, 2], [3, 0, -1], [-2, 1, 0]]
    )


def test_norm_is_numpy_bitwise():
    rng = np.random.default_rng(1)
    for v in _vectors(rng):
        assert norm(v) == float(np.linalg.norm(v))
    M = rng.normal(size=(4, 5))
    assert norm(M[:, 1]) == float(np.linalg.norm(M[:, 1]))  # strided
    assert norm(M[1, :3]) == float(np.linalg.norm(M[1, :3]))
    assert norm(M) == float(np.linalg.norm(M))  # Frobenius
    assert norm([3, 4]) == 5.0
    assert norm(np.zeros(0)) == 0.0


def test_pinv_is_numpy_bitwise():
    rng = np.random.default_rng(2)
    for k in range(2000):
        m, n = (int(v) for v in rng.integers(1, 7, 2))
        A = rng.normal(size=(m, n)) * 10.0 ** rng.uniform(-4, 4)
        if k % 5 == 0 and n > 1:
            A[:, 0] = A[:, -1]  # rank deficient
        assert np.array_equal(pinv(A), np.linalg.pinv(A))
    assert np.array_equal(pinv(np.zeros((2, 3))), np.linalg.pinv(np.zeros((2, 3))))
    assert pinv(np.zeros((0, 3))).shape == (3, 0)


def test_solve_is_numpy_bitwise():
    rng = np.random.default_rng(9)
    for _ in range(2000):
        n = int(rng.integers(1, 7))
        A = rng.normal(size=(n, n)) * 10.0 ** rng.uniform(-4, 4)
        b = rng.normal(size=n)
        assert np.array_equal(solve(A, b), np.linalg.solve(A, b))
    with pytest.raises(np.linalg.LinAlgError):
        solve(np.zeros((2, 2)), np.ones(2))


def test_inv_is_numpy_bitwise():
    rng = np.random.default_rng(10)
    for _ in range(2000):
        n = int(rng.integers(1, 7))
        A = rng.normal(size=(n, n)) * 10.0 ** rng.uniform(-4, 4)
        assert np.array_equal(inv(A), np.linalg.inv(A))
    T = np.eye(4)
    T[:3, :3] = pin.exp3(np.array([0.3, -0.1, 0.2]))
    T[:3, 3] = (0.1, -0.2, 0.3)
    assert np.array_equal(inv(T), np.linalg.inv(T))
    with pytest.raises(np.linalg.LinAlgError):
        inv(np.zeros((3, 3)))


def test_errstate_is_np_errstate_and_restores_the_state():
    before = np.geterr()
    e = ErrState(invalid="raise", divide="ignore")
    token = e.enter()
    try:
        assert np.geterr()["invalid"] == "raise" and np.geterr()["divide"] == "ignore"
        assert np.geterr()["over"] == before["over"]  # derived from the current state
        with pytest.raises(FloatingPointError):
            np.array([0.0]) / np.array([0.0])
    finally:
        e.exit(token)
    assert np.geterr() == before
    with np.errstate(over="raise"):  # a new current state: derived from it
        token = e.enter()
        assert np.geterr()["over"] == "raise" and np.geterr()["invalid"] == "raise"
        e.exit(token)


@pytest.mark.parametrize("damping", [0.0, 0.05])
def test_task_step_exposes_its_matrix_and_pseudo_inverse(damping):
    rng = np.random.default_rng(3)
    M = np.eye(4)
    M[:3, :3] = pin.exp3(np.array([0.1, -0.2, 0.3]))
    M[:3, 3] = (0.02, -0.01, 0.05)
    f = PoseFeature(M, XYZ_YAW)
    J = rng.normal(size=(6, 5))
    task = Task(ExponentialGain(1.2), damping=damping)
    qd = task.step(f, J, t=0.0)
    edot = -1.2 * f.error()
    assert np.array_equal(qd, joint_velocities(f.interaction_matrix(), J, edot, damping))
    assert np.array_equal(task.last_matrix, f.interaction_matrix() @ J)
    if damping == 0.0:
        # the compiled Moore-Penrose inverse (control.compiled.pinv): numpy's to rounding
        ref = np.linalg.pinv(f.interaction_matrix() @ J)
        assert np.allclose(task.last_pinv, ref, rtol=0.0, atol=1e-13 * abs(ref).max())
    else:
        assert task.last_pinv is None
    q2, Ap = pseudo_inverse_solve(f.interaction_matrix() @ J, edot, damping)
    assert np.array_equal(q2, qd)
    assert (Ap is None) if damping else np.array_equal(Ap, task.last_pinv)


def test_pose_feature_caches_without_sharing_arrays():
    M = np.eye(4)
    M[:3, 3] = (0.1, 0.2, 0.3)
    f = PoseFeature(M, XYZ_YAW)
    t = f.translation
    t[0] = 99.0  # a caller's copy
    assert f.translation[0] == 0.1
    L = f.interaction_matrix()
    L[:] = 0.0
    assert f.interaction_matrix()[0, 0] == -1.0
    assert f == PoseFeature(M, XYZ_YAW)  # the caches are not fields
