"""A servo task: a feature, the kinematic Jacobian, a gain law, and eq. 3 in between."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from naograsp.control.gains import GainLaw, regulated_error_rate
from naograsp.control.law import solve_joint_velocities
from naograsp.control.linalg import norm as _norm


class Feature(Protocol):
    """What a task needs from a visual feature (eq. 1: ``ṡ = L V``)."""

    def error(self) -> np.ndarray: ...

    def interaction_matrix(self) -> np.ndarray: ...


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
    damped), for a secondary task in the null space of this one.
    """

    gain: GainLaw
    damping: float = 0.0
    norm: Callable[[Feature, np.ndarray], float] = default_norm
    trace: list[tuple[float, float]] = field(default_factory=list)
    last_matrix: np.ndarray | None = field(default=None, init=False, repr=False, compare=False)
    last_pinv: np.ndarray | None = field(default=None, init=False, repr=False, compare=False)

    def step(self, feature: Feature, J: np.ndarray, t: float | None = None) -> np.ndarray:
        """One control period: returns the joint velocities of eq. 3 (rad/s)."""
        e = np.asarray(feature.error(), dtype=float)
        n = self.norm(feature, e)
        self.trace.append((float("nan") if t is None else float(t), n))
        edot = regulated_error_rate(self.gain, e, n)
        qdot, self.last_matrix, self.last_pinv = solve_joint_velocities(
            feature.interaction_matrix(), J, edot, self.damping
        )
        return qdot

    @property
    def times(self) -> np.ndarray:
        return np.array([p[0] for p in self.trace])

    @property
    def norms(self) -> np.ndarray:
        return np.array([p[1] for p in self.trace])
