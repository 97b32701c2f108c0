"""The one joint-velocity solver of both grasp methods' arms: stacked task rows, joint limits
(``control.limits``), an optional secondary task or posture in the null space, the speed limit.

Two numerical paths, kept as a parameter because each method's records depend on its own
arithmetic (``tests/test_records_unchanged.py``):

* ``"normal"`` (paper 000's arm): weighted damped least squares through the normal equations,
  ``q̇ = argmin Σ_i w_i (a_i q̇ - b_i)² + μ² |q̇|² = (Aᵀ W A + μ² I)⁻¹ Aᵀ W b``;
* ``"pinv"`` (paper 001's arm, eq. 3): ``q̇ = A⁺ b`` (Moore–Penrose), or with ``μ > 0`` the
  damped ``Aᵀ (A Aᵀ + μ² I)⁻¹ b`` (``control.law.pseudo_inverse_solve``); unweighted.

Unweighted they are the same solution (for ``μ > 0`` by the push-through identity
``(AᵀA + μ² I)⁻¹ Aᵀ = Aᵀ (A Aᵀ + μ² I)⁻¹``; for ``μ = 0`` when ``A`` has full column rank, where
both are ``A⁺ b``); their last bits differ.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from naograsp.control import compiled
from naograsp.control.law import pseudo_inverse_solve
from naograsp.control.limits import HOLD, JointLimits
from naograsp.control.linalg import solve
from naograsp.control.task import TaskRows

NORMAL, PINV = "normal", "pinv"
_any = np.logical_or.reduce  # = ndarray.any() of a 1-D bool array, without its Python wrapper


@dataclass
class JointCommand:
    """A solve's joint velocities and what cut them."""

    qdot: np.ndarray
    limited: np.ndarray  # joints held / locked by the position-limit policy
    speed_clipped: bool  # the speed limit scaled the solution down
    A: np.ndarray = field(repr=False)  # the stacked primary rows ...
    b: np.ndarray = field(repr=False)
    w: np.ndarray = field(repr=False)  # ... and their weights

    @property
    def at_limit(self) -> bool:
        """A position limit cut the solution."""
        return bool(_any(self.limited))

    @property
    def residual(self) -> float:
        """Weighted residual of the primary rows, ``sqrt(Σ w_i (a_i q̇ - b_i)²)``."""
        return math.sqrt(float((self.w * (self.A @ self.qdot - self.b) ** 2).sum()))


@lru_cache(maxsize=16)
def _damping_matrix(damping: float, n: int) -> np.ndarray:
    """``damping**2 * np.eye(n)``, made once (read-only)."""
    m = damping**2 * np.eye(n)
    m.setflags(write=False)
    return m


@lru_cache(maxsize=16)
def _identity(n: int) -> np.ndarray:
    """``np.eye(n)``, made once (read-only)."""
    m = np.eye(n)
    m.setflags(write=False)
    return m


def _stack(tasks: Sequence[TaskRows]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if len(tasks) == 1:
        t = tasks[0]
        return t.A, t.b, t.weights()
    A = np.concatenate([t.A for t in tasks])
    b = np.concatenate([t.b for t in tasks])
    return A, b, np.concatenate([t.weights() for t in tasks])


def _least_squares(
    A: np.ndarray, b: np.ndarray, w: np.ndarray, damping: float, numerics: str
) -> tuple[np.ndarray, np.ndarray | None]:
    """(q̇, A⁺ or None) of one unconstrained solve on the columns ``A`` (see the module
    docstring). ``A`` is Fortran-ordered in the weighted path, as a column selection is."""
    if numerics == PINV:
        return pseudo_inverse_solve(A, b, damping)
    wcol = w[:, None]
    H = A.T @ (wcol * A) + _damping_matrix(damping, A.shape[1])
    return solve(H, A.T @ (w * b)), None


def solve_joint_velocities(
    tasks: Sequence[TaskRows],
    q: np.ndarray,
    dt: float,
    limits: JointLimits | None = None,
    damping: float = 0.0,
    numerics: str = NORMAL,
    secondary: TaskRows | None = None,
    secondary_damping: float = 0.0,
    posture: np.ndarray | None = None,
) -> JointCommand:
    """Joint velocities for the stacked rows of ``tasks`` (``A q̇ ≈ b``, weighted; ``numerics``
    and ``damping``: see the module docstring) at joint positions ``q``, control period ``dt``.

    Joint limits (``limits``): :func:`_limited`. Then, over the joints the limits left free,
    either a ``secondary`` task in the null space of the primary rows (Siciliano–Slotine,
    :func:`nullspace_correction`, damped by ``secondary_damping``) or a joint-space ``posture``
    velocity projected on that null space (``(I - A⁺ A) z``, Liégeois). Last the speed limit.
    """
    if numerics not in (NORMAL, PINV):
        raise ValueError(f"numerics must be {NORMAL!r} or {PINV!r}, got {numerics!r}")
    A, b, w = _stack(tasks)
    if numerics == PINV and _any(w != 1.0):
        raise ValueError("the 'pinv' path is unweighted: every task weight must be 1")
    # Every joint free. (The weighted path takes a Fortran-ordered copy, as A[:, free] is, so
    # that its products keep the summation order of the re-solves of _limited.)
    A0 = np.asfortranarray(A) if numerics == NORMAL else A
    qdot, A_pinv = _least_squares(A0, b, w, damping, numerics)
    limited = np.zeros(A.shape[1], dtype=bool)
    if limits is not None:
        qdot, limited = _limited(A, b, w, q, dt, limits, damping, numerics, qdot)
        if _any(limited):
            A_pinv = None
    if secondary is not None:
        qdot = qdot + nullspace_correction(
            A, qdot, secondary.A, secondary.b, secondary_damping, A_pinv, limited
        )
    elif posture is not None:
        qdot = qdot + nullspace_projector(A, limited) @ posture
    speed_clipped = False
    if limits is not None:
        qdot, speed_clipped = limits.clip_speed(qdot)
    return JointCommand(qdot, limited, speed_clipped, A, b, w)


def _limited(
    A: np.ndarray,
    b: np.ndarray,
    w: np.ndarray,
    q: np.ndarray,
    dt: float,
    limits: JointLimits,
    damping: float,
    numerics: str,
    qdot: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The limits policy on the unconstrained solution ``qdot``: a joint that would cross is
    given its policy's velocity (hold: at the margin; stop: zero) and the free joints are
    re-solved (hold: with the held joints' motion subtracted from ``b``), until none crosses (at
    most one pass per joint). Returns (q̇, the joints held or stopped)."""
    nj = A.shape[1]
    hold = limits.policy == HOLD
    free = np.ones(nj, dtype=bool)
    for k in range(nj):
        if k > 0:
            if not hold:  # stop: the locked joints stand still, the free ones re-solved
                qdot = np.zeros(nj)
            if _any(free):
                bf = b - A[:, ~free] @ qdot[~free] if hold else b
                qdot[free] = _least_squares(A[:, free], bf, w, damping, numerics)[0]
        bad, nxt = limits.crossing(q, qdot, dt, free)
        if not _any(bad):
            break
        qdot[bad] = limits.limited_velocity(q, nxt, dt, bad)
        free &= ~bad
        if hold and not _any(free):
            break
    return qdot, ~free


def nullspace_projector(A: np.ndarray, limited: np.ndarray | None = None) -> np.ndarray:
    """``P = I - A⁺ A`` over the joints not ``limited`` (their columns of ``A`` and of ``P``
    zeroed: ``P z`` never moves them); ``A⁺`` by ``control.compiled.pinv``."""
    n = A.shape[1]
    if limited is None or not _any(limited):
        return _identity(n) - compiled.pinv(A) @ A
    keep = ~limited
    Af = A * keep
    return (_identity(n) - compiled.pinv(Af) @ Af) * keep


def nullspace_correction(
    A1: np.ndarray,
    qdot1: np.ndarray,
    A2: np.ndarray,
    edot2: np.ndarray,
    damping: float = 1e-3,
    A1_pinv: np.ndarray | None = None,
    limited: np.ndarray | None = None,
) -> np.ndarray:
    """Secondary task in the null space of the primary one (Siciliano–Slotine):
    ``dq = P (A2 P)^+ (edot2 - A2 qdot1)``, ``P = I - A1^+ A1``, the pseudo-inverse damped
    (``(A2 P)ᵀ ((A2 P)(A2 P)ᵀ + μ² I)⁻¹``). Leaves ``A1 qdot`` unchanged. ``A1_pinv``: ``A1^+``
    when the caller already has it; ``limited``: joints kept still (their columns of ``A1`` and
    ``A2`` zeroed). Compiled: ``control.compiled.nullspace_correction`` (and ``A1^+`` by
    ``control.compiled.pinv``)."""
    if limited is not None and _any(limited):
        A1, A2, A1_pinv = A1 * ~limited, A2 * ~limited, None
    if A1_pinv is None:
        A1_pinv = compiled.pinv(A1)
    return compiled.nullspace_correction(A1, A1_pinv, qdot1, A2, edot2, float(damping))
