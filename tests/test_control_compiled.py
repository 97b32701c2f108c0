"""The servo's compiled algebra (``control/compiled.py``) and the compiled grasp target
(``methods/mbt/geometry.py``) against their references: numpy's ``pinv``, the Moore–Penrose
conditions, eq. 10 as ``features.rotation_block`` writes it, the null-space formula in numpy, and
the grasp target's numpy steps."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from naograsp.control import compiled as C
from naograsp.control.features import XYZ_YAW, PoseFeature, rotation_block
from naograsp.control.linalg import skew3
from naograsp.methods.mbt import geometry as mt

SHAPES = [(1, 1), (1, 5), (2, 2), (2, 6), (4, 5), (5, 4), (6, 6), (3, 7), (7, 3)]


def _close(a: np.ndarray, b: np.ndarray, rel: float) -> bool:
    return bool(np.abs(a - b).max() <= rel * max(np.abs(b).max(), 1e-300))


@pytest.mark.parametrize("shape", SHAPES)
def test_pinv_is_numpys_to_rounding_at_any_scale(shape):
    rng = np.random.default_rng(sum(shape))
    for _ in range(200):
        A = rng.standard_normal(shape) * 10.0 ** rng.uniform(-4, 4)
        assert _close(C.pinv(A), np.linalg.pinv(A), 1e-12)


@pytest.mark.parametrize("shape", [(4, 5), (2, 2), (6, 3)])
def test_pinv_meets_the_moore_penrose_conditions_on_ill_conditioned_matrices(shape):
    rng = np.random.default_rng(7)
    m, n = shape
    for cond in (1e2, 1e6, 1e10):
        U, _ = np.linalg.qr(rng.standard_normal((m, m)))
        V, _ = np.linalg.qr(rng.standard_normal((n, n)))
        s = np.geomspace(1.0, 1.0 / cond, min(m, n))
        A = U[:, : len(s)] @ np.diag(s) @ V[:, : len(s)].T
        P = C.pinv(A)
        tol = 1e-14 * cond
        assert _close(A @ P @ A, A, tol)
        assert _close(P @ A @ P, P, tol * cond)
        assert _close((A @ P).T, A @ P, tol)
        assert _close((P @ A).T, P @ A, tol)


def test_pinv_drops_the_singular_values_numpy_drops():
    rng = np.random.default_rng(11)
    A = rng.standard_normal((4, 5))
    A[3] = A[2]  # rank 3: numpy's cut-off drops the fourth singular value (~1e-16)
    assert _close(C.pinv(A), np.linalg.pinv(A), 1e-12)
    assert np.array_equal(C.pinv(np.zeros((2, 3))), np.zeros((3, 2)))
    x, P = C.pinv_solve(A, np.arange(4.0))
    assert _close(x, np.linalg.pinv(A) @ np.arange(4.0), 1e-12)


def _L_reference(t: np.ndarray, tu: np.ndarray) -> np.ndarray:
    L = np.zeros((6, 6))
    L[:3, :3] = -np.eye(3)
    L[:3, 3:] = skew3(t)
    L[3:, 3:] = -rotation_block(tu)
    return L


@pytest.mark.parametrize("theta", [0.0, 1e-7, 5e-5, 1e-4, 1.5e-4, 0.3, 1.0, 2.5, 3.1])
def test_pose_interaction_matrix_is_eq_10_on_both_sides_of_the_series_switch(theta):
    rng = np.random.default_rng(int(theta * 1e4))
    u = rng.standard_normal(3)
    tu = theta * u / np.linalg.norm(u)
    t = rng.standard_normal(3) * 0.1
    rows = np.array([0, 1, 2, 3, 4, 5])
    assert _close(C.pose_interaction_matrix(t, tu, rows), _L_reference(t, tu), 1e-14)
    sel = np.array(XYZ_YAW)
    assert np.array_equal(
        C.pose_interaction_matrix(t, tu, sel), C.pose_interaction_matrix(t, tu, rows)[sel]
    )


def test_pose_feature_interaction_matrix_predicts_the_feature_rate():
    """Finite differences of s = (t, θu) of ^cM_d under a small motion of the frame c (the
    exact kinematics through pinocchio's exp6), against L (v, ω)."""
    M = pin.SE3(pin.exp3(np.array([0.4, -0.3, 0.2])), np.array([0.03, -0.02, 0.08]))
    f = PoseFeature(M)
    V = np.array([0.01, -0.02, 0.015, 0.05, -0.04, 0.03])
    h = 1e-6
    moved = PoseFeature(pin.exp6(pin.Motion(V * h)).actInv(M))
    rate = (np.r_[moved.translation, moved.theta_u] - np.r_[f.translation, f.theta_u]) / h
    assert np.allclose(f.interaction_matrix() @ V, rate, atol=1e-6)


def _nullspace_reference(A1, A1_pinv, qdot1, A2, edot2, damping):
    P = np.eye(A1.shape[1]) - A1_pinv @ A1
    B = A2 @ P
    G = B @ B.T + damping**2 * np.eye(B.shape[0])
    return P @ (B.T @ np.linalg.solve(G, edot2 - A2 @ qdot1))


@pytest.mark.parametrize("m2", [1, 2, 3])
def test_nullspace_correction_is_the_numpy_formula_and_keeps_the_primary_rows(m2):
    rng = np.random.default_rng(m2)
    for _ in range(100):
        A1 = rng.standard_normal((4, 5))
        A2 = rng.standard_normal((m2, 5))
        q1, e2 = rng.standard_normal(5), rng.standard_normal(m2)
        P1 = np.linalg.pinv(A1)
        dq = C.nullspace_correction(A1, P1, q1, A2, e2, 0.1)
        B = A2 @ (np.eye(5) - P1 @ A1)
        G = B @ B.T + 0.01 * np.eye(m2)
        # rounding: relative to the terms summed (P Bᵀ y can cancel), grown by cond(G)
        scale = np.abs(B).max() * np.abs(np.linalg.solve(G, e2 - A2 @ q1)).max()
        err = np.abs(dq - _nullspace_reference(A1, P1, q1, A2, e2, 0.1)).max()
        assert err <= 1e-14 * np.linalg.cond(G) * scale
        assert np.abs(A1 @ dq).max() < 1e-12 * max(1.0, np.abs(dq).max())  # A1 q̇ unchanged


def _grasp_cases(n: int):
    rng = np.random.default_rng(5)
    for i in range(n):
        T = np.eye(4)
        T[:3, :3] = pin.exp3(rng.standard_normal(3) * 2.0)
        T[:3, 3] = rng.standard_normal(3) * 0.2
        normal = None if i % 2 else rng.standard_normal(3)
        yield T, rng.standard_normal(3), rng.standard_normal(3), rng.uniform(-1, 1), 0.01, normal


def test_grasp_target_is_its_numpy_reference():
    for T, up, x, yaw, h, normal in _grasp_cases(500):
        a, na = mt.grasp_target(T, up, x, yaw, h, normal)
        b, nb = mt.grasp_target_reference(T, up, x, yaw, h, normal)
        assert _close(a, b, 1e-13) and _close(na, nb, 1e-13)
        R = a[:3, :3]
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-12) and math.isclose(
            np.linalg.det(R), 1.0, abs_tol=1e-12
        )


def test_grasp_target_rejects_a_zero_normal():
    T = np.eye(4)
    with pytest.raises(ValueError, match="zero vector"):
        mt.grasp_target(T, np.array([0.0, 0.0, 1.0]), np.array([1.0, 0, 0]), 0.0, 0.0, np.zeros(3))
