"""Joint limits of a joint-velocity solve (``control.solve``): position limits with a margin and
a policy for a joint that would cross them, and the joint speed limit.

A joint *crosses* when its position after one control period, ``q + q̇ dt``, would leave
``[lower + margin, upper - margin]``. Two policies (the two the grasp methods use):

* ``"hold"`` (paper 000's arm): the crossing joint is given the velocity that puts it exactly at
  the margin after ``dt`` (``(clip(q + q̇ dt) - q) / dt``), whichever way it moves, and the other
  joints are re-solved with its motion accounted for;
* ``"stop"`` (paper 001's lift): a crossing joint *moving towards* the limit is locked at zero
  velocity and the other joints are re-solved.

The speed limit (``speed_max``, rad/s, one value or one per joint; None: none) scales the whole
solution uniformly (``clip_joint_velocities``: direction kept).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from naograsp.control.law import clip_joint_velocities

HOLD, STOP = "hold", "stop"
POLICIES = (HOLD, STOP)


@dataclass(frozen=True, eq=False)
class JointLimits:
    """Position limits ``lower``/``upper`` (rad, one per solved joint), the ``margin`` kept inside
    them, the crossing ``policy`` (``"hold"`` | ``"stop"``) and the speed limit ``speed_max``."""

    lower: np.ndarray
    upper: np.ndarray
    margin: float = 0.0
    policy: str = HOLD
    speed_max: float | np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.policy not in POLICIES:
            raise ValueError(f"policy must be one of {POLICIES}, got {self.policy!r}")
        lower = np.array(self.lower, dtype=float)
        upper = np.array(self.upper, dtype=float)
        if lower.shape != upper.shape or lower.ndim != 1:
            raise ValueError(
                f"lower and upper must be 1-D of one shape: {lower.shape}, {upper.shape}"
            )
        lo, hi = lower + self.margin, upper - self.margin
        if np.any(lo > hi):
            raise ValueError("margin leaves no room between the limits of some joint")
        for name, a in (("lower", lower), ("upper", upper), ("lo", lo), ("hi", hi)):
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    def crossing(
        self, q: np.ndarray, qdot: np.ndarray, dt: float, free: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(joints among ``free`` that cross under the policy, the positions ``q + q̇ dt``)."""
        nxt = q + qdot * dt
        if self.policy == HOLD:
            return free & ((nxt < self.lo) | (nxt > self.hi)), nxt
        return free & (((nxt > self.hi) & (qdot > 0)) | ((nxt < self.lo) & (qdot < 0))), nxt

    def limited_velocity(
        self, q: np.ndarray, nxt: np.ndarray, dt: float, bad: np.ndarray
    ) -> np.ndarray | float:
        """The velocities the policy gives the crossing joints ``bad``: at the margin after
        ``dt`` (hold) or zero (stop)."""
        if self.policy == HOLD:
            return (np.clip(nxt[bad], self.lo[bad], self.hi[bad]) - q[bad]) / dt
        return 0.0

    def clip_speed(self, qdot: np.ndarray) -> tuple[np.ndarray, bool]:
        """``clip_joint_velocities(qdot, speed_max)``; ``(qdot, False)`` without a speed limit."""
        if self.speed_max is None:
            return qdot, False
        return clip_joint_velocities(qdot, self.speed_max)
