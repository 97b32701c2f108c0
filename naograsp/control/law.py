"""The visual servoing control law, eq. 3: ``q̇ = (L J)⁺ ė``, and joint-velocity saturation."""

from __future__ import annotations

import numpy as np

from naograsp.control.linalg import pinv, solve


def joint_velocities(
    L: np.ndarray, J: np.ndarray, edot: np.ndarray, damping: float = 0.0
) -> np.ndarray:
    """Eq. 3: joint velocities ``q̇ = (L J)⁺ ė``.

    ``L`` (m×6) is the interaction matrix of the feature, ``J`` (6×n) maps ``q̇`` to the sensor /
    control-point velocity screw ``(v, ω)`` expressed in the same frame as ``L`` (the moving frame),
    and ``ė`` (m) is the desired error derivative from a gain law. With ``damping = μ > 0`` the
    Moore–Penrose inverse is replaced by damped least squares
    ``(LJ)ᵀ ((LJ)(LJ)ᵀ + μ² I)⁻¹``, which stays bounded near singularities.
    """
    return solve_joint_velocities(L, J, edot, damping)[0]


def solve_joint_velocities(
    L: np.ndarray, J: np.ndarray, edot: np.ndarray, damping: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """:func:`joint_velocities` and what it computed on the way: ``(q̇, L J, (L J)⁺)``, the last
    None when damped."""
    A = np.asarray(L, dtype=float) @ np.asarray(J, dtype=float)
    edot = np.asarray(edot, dtype=float).reshape(-1)
    if A.shape[0] != edot.shape[0]:
        raise ValueError(f"L J has {A.shape[0]} rows but edot has {edot.shape[0]} entries")
    if damping < 0.0:
        raise ValueError(f"damping must be >= 0, got {damping!r}")
    if damping == 0.0:
        A_pinv = pinv(A)
        return A_pinv @ edot, A, A_pinv
    G = A @ A.T + damping**2 * np.eye(A.shape[0])
    return A.T @ solve(G, edot), A, None


def clip_joint_velocities(
    qdot: np.ndarray, qdot_max: np.ndarray | float
) -> tuple[np.ndarray, bool]:
    """Scale ``qdot`` uniformly so that ``|q̇_i| <= q̇max_i`` for every joint.

    The whole vector is multiplied by one factor ``s = min(1, min_i q̇max_i / |q̇_i|)``, so the
    direction (and hence the direction of the task-space motion) is kept. Returns the scaled
    vector and whether any limit was active (``s < 1``).
    """
    qdot = np.asarray(qdot, dtype=float)
    if isinstance(qdot_max, (float, int)):
        if qdot_max <= 0.0:
            raise ValueError("qdot_max must be > 0 for every joint")
        qmax = float(qdot_max)
    else:
        qmax = np.asarray(qdot_max, dtype=float)
        if qmax.shape != qdot.shape:
            qmax = np.broadcast_to(qmax, qdot.shape)
        if (qmax <= 0.0).any():
            raise ValueError("qdot_max must be > 0 for every joint")
    if not qdot.size:
        return qdot.copy(), False
    worst = float((np.abs(qdot) / qmax).max())
    if worst <= 1.0:
        return qdot.copy(), False
    return qdot / worst, True
