"""The visual servoing control law, eq. 3: ``q̇ = (L J)⁺ ė``, and velocity saturation.

Two forms of the same law ``v = -λ L⁺ e``:

* :func:`joint_velocities` / :func:`pseudo_inverse_solve`: eq. 3 of paper 001, ``ė = -λ(‖e‖) e``
  from a gain law first, then ``(L J)⁺ ė`` (``Task``);
* :func:`constant_matrix_velocity`: paper 000's ``v_h = -λ L̂⁺ e`` with a constant interaction
  matrix ``L̂`` (``J = I``: the controlled velocity is the hand's own) whose ``L̂⁺`` is computed
  once; ``λ`` multiplies the product ``L̂⁺ e`` (the order the virtual-thumb method has always
  used: ``L̂⁺(-λ e)`` rounds differently).
"""

from __future__ import annotations

import numpy as np

from naograsp.control import compiled
from naograsp.control.linalg import norm, solve

_any = np.logical_or.reduce  # (ndarray.any / .max of a 1-D array without their Python wrappers)
_max = np.maximum.reduce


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
    A = np.asarray(L, dtype=float) @ np.asarray(J, dtype=float)
    return pseudo_inverse_solve(A, np.asarray(edot, dtype=float).reshape(-1), damping)[0]


def pseudo_inverse_solve(
    A: np.ndarray, b: np.ndarray, damping: float = 0.0
) -> tuple[np.ndarray, np.ndarray | None]:
    """The solve of eq. 3 on a given task matrix ``A = L J``: ``(A⁺ b, A⁺)`` (``A⁺`` the
    Moore–Penrose inverse, compiled: ``control.compiled.pinv``), or with ``damping = μ > 0``
    ``(Aᵀ (A Aᵀ + μ² I)⁻¹ b, None)``."""
    if A.shape[0] != b.shape[0]:
        raise ValueError(f"L J has {A.shape[0]} rows but edot has {b.shape[0]} entries")
    if damping < 0.0:
        raise ValueError(f"damping must be >= 0, got {damping!r}")
    if damping == 0.0:
        return compiled.pinv_solve(A, b)
    G = A @ A.T + damping**2 * np.eye(A.shape[0])
    return A.T @ solve(G, b), None


def constant_matrix_velocity(L_pinv: np.ndarray, e: np.ndarray, gain: float) -> np.ndarray:
    """Paper 000's servo law ``v = -λ L̂⁺ e`` (eq. 3 with ``J = I`` and a constant gain) for a
    constant interaction matrix whose pseudo-inverse ``L_pinv`` was computed once
    (``ConstantInteractionFeature``): ``-λ (L̂⁺ e)``, in that order."""
    return -gain * (L_pinv @ e)


def clip_norm(v: np.ndarray, v_max: float) -> np.ndarray:
    """``v`` scaled down to the norm ``v_max`` if longer (a Cartesian speed limit, direction
    kept); ``v`` itself is scaled in place and returned."""
    nv = norm(v)
    if nv > v_max:
        v *= v_max / nv
    return v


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
        if _any(qmax <= 0.0):
            raise ValueError("qdot_max must be > 0 for every joint")
    if not qdot.size:
        return qdot.copy(), False
    worst = float(_max(abs(qdot) / qmax))
    if worst <= 1.0:
        return qdot.copy(), False
    return qdot / worst, True
