"""Tasks: a servo task (a feature, the kinematic Jacobian, a gain law and eq. 3 in between), the
rows a task hands to the joint-velocity solver (``control.solve``), and the level-axis task.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Protocol

import numpy as np

from naograsp.control.gains import GainLaw, regulated_error_rate
from naograsp.control.law import pseudo_inverse_solve
from naograsp.control.linalg import cross3
from naograsp.control.linalg import norm as _norm


class Feature(Protocol):
    """What a task needs from a visual feature (eq. 1: ``ṡ = L V``)."""

    def error(self) -> np.ndarray: ...

    def interaction_matrix(self) -> np.ndarray: ...


@dataclass(frozen=True)
class TaskRows:
    """One task's rows of a joint-velocity least-squares problem: ``A q̇ ≈ b``.

    ``A`` (m×n) maps joint velocities to the task's rate, ``b`` (m) is the desired rate (from a
    gain law), ``weight`` one weight for all rows or one per row (the weighted solve of
    ``control.solve``)."""

    A: np.ndarray
    b: np.ndarray
    weight: float | np.ndarray = 1.0

    def weights(self) -> np.ndarray:
        """The weight of each row (m-vector)."""
        w = self.weight
        if isinstance(w, float | int):
            return _uniform_weights(self.A.shape[0], float(w))
        return np.broadcast_to(np.asarray(w, dtype=float), (self.A.shape[0],))


@lru_cache(maxsize=64)
def _uniform_weights(m: int, w: float) -> np.ndarray:
    """``np.full(m, w)``, made once per (m, w) (read-only)."""
    out = np.full(m, w)
    out.setflags(write=False)
    return out


def default_norm(feature: Feature, e: np.ndarray) -> float:
    """The norm the gain is scheduled on: ``feature.regulation_norm()`` if the feature has one
    (``PoseFeature``: translation norm, metres), else the Euclidean norm of the error."""
    f = getattr(feature, "regulation_norm", None)
    return float(f()) if callable(f) else _norm(e)


@dataclass
class Task:
    """Couples a gain law (eqs. 4/5/7) with the control law (eq. 3).

    Each control period, :meth:`step` takes the freshly measured feature and the Jacobian ``J``
    (6×n, joint velocities → velocity screw of the sensor / control point, expressed in the frame
    of the feature's ``L``) and returns ``q̇ = (L J)⁺ ė`` with ``ė = -λ(‖e‖) e``.
    Both features use the moving frame's own axes, i.e. ``J`` is
    ``pin.getFrameJacobian(model, data, frame_id, pin.LOCAL)`` of the camera *optical* frame
    (z forward, x right, y down; rotate a MuJoCo/URDF camera frame into it first) or of the
    gripper control point.
    The scheduled norm ``‖e‖`` of every step is appended to ``trace`` as ``(t, ‖e‖)``.
    After a step, ``last_matrix`` is its ``L J`` and ``last_pinv`` its ``(L J)⁺`` (None when
    damped), for a secondary task in the null space of this one. :meth:`rows` gives the same
    ``(L J, ė)`` to ``control.solve`` instead (joint limits, a secondary task).
    """

    gain: GainLaw
    damping: float = 0.0
    norm: Callable[[Feature, np.ndarray], float] = default_norm
    trace: list[tuple[float, float]] = field(default_factory=list)
    last_matrix: np.ndarray | None = field(default=None, init=False, repr=False, compare=False)
    last_pinv: np.ndarray | None = field(default=None, init=False, repr=False, compare=False)

    def rows(self, feature: Feature, J: np.ndarray, t: float | None = None) -> TaskRows:
        """This period's ``(L J, ė)`` with ``ė = -λ(‖e‖) e`` (eqs. 4/5/7), its norm traced."""
        e = np.asarray(feature.error(), dtype=float)
        n = self.norm(feature, e)
        self.trace.append((float("nan") if t is None else float(t), n))
        edot = regulated_error_rate(self.gain, e, n).reshape(-1)
        A = np.asarray(feature.interaction_matrix(), dtype=float) @ np.asarray(J, dtype=float)
        return TaskRows(A, edot)

    def step(self, feature: Feature, J: np.ndarray, t: float | None = None) -> np.ndarray:
        """One control period: returns the joint velocities of eq. 3 (rad/s)."""
        r = self.rows(feature, J, t)
        qdot, self.last_pinv = pseudo_inverse_solve(r.A, r.b, self.damping)
        self.last_matrix = r.A
        return qdot

    @property
    def times(self) -> np.ndarray:
        return np.array([p[0] for p in self.trace])

    @property
    def norms(self) -> np.ndarray:
        return np.array([p[1] for p in self.trace])


def level_axis_task(
    axis: np.ndarray,
    normal: np.ndarray,
    J_w: np.ndarray,
    gain: float,
    R: np.ndarray | None = None,
    scale: float = 1.0,
    weight: float = 1.0,
) -> tuple[TaskRows, float]:
    """Keep a hand axis level: the body axis ``a`` (unit, world axes) perpendicular to the table
    normal ``n``; the rows and the error ``e = a · n`` (the sine of the axis' elevation above the
    table plane).

    Both papers' grasping orientation: paper 000 (the wrist z axis horizontal, "fingers and thumb
    side by side", and the finger axis level) and paper 001's fifth arm DOF (the wrist z axis, in
    the null space of the 4-DOF task). With ``ȧ = ω × a``: ``ė = (a × n) · ω`` and
    ``ω = R J_w q̇`` (``J_w``: 3×k angular Jacobian in the axes of the frame whose rotation is
    ``R``; ``R = None``: ``J_w`` already in world axes), so the row is ``(a × n)ᵀ R J_w`` and the
    desired rate ``-gain e`` (exponential decrease, eq. 4). ``scale`` (m/rad) multiplies the row
    and the rate (an orientation row made commensurate with position rows)."""
    c = cross3(axis, normal)
    e = float(axis @ normal)
    row = (c @ J_w if R is None else c @ R @ J_w) * scale
    rate = -gain * e * scale
    return TaskRows(row.reshape(1, -1), np.array([rate]), weight), e
