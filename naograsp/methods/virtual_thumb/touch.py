"""Touch from the encoders: what a real Nao senses when its hand is stopped by the table or the
cube. A position-controlled joint that is blocked lags its command (ALMotion's
``getAngles(names, False)`` against ``getAngles(names, True)``); through the kinematics, the
commanded grasp point goes on down while the sensed one stays. A touch is that lag, along the
table normal, growing by more than ``touch_lag_m`` over its value once the commanded grasp point
has gone ``arm_m`` down (that reference takes out the encoders' calibration offsets, the servo's
steady lag and the joint play taken up when the arm reverses into the descent: 0.5 deg of backlash
per joint is a few mm at the hand)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from naograsp.kinematics.model import NaoKinematics
from naograsp.methods.virtual_thumb.arm import HandState, hand_state
from naograsp.perception.table_plane import TablePlane
from naograsp.robot.interface import NaoRobot

if TYPE_CHECKING:
    from naograsp.methods.virtual_thumb.config import VirtualThumbConfig


class TouchSensor:
    """The commanded-minus-sensed height of the grasp point, against its value once armed."""

    def __init__(
        self,
        kin: NaoKinematics,
        robot: NaoRobot,
        lag_m: float,
        arm_m: float,
        cfg: VirtualThumbConfig,
    ) -> None:
        self.kin, self.robot, self.lag_m, self.arm_m, self.cfg = kin, robot, lag_m, arm_m, cfg
        self.h0: float | None = None  # commanded height at the start
        self.baseline: float | None = None
        self.last_lag = 0.0
        self.fired = False

    def _heights(self, hs: HandState, plane: TablePlane) -> tuple[float, float]:
        """(commanded grasp-point height, sensed minus commanded) along the plane normal (m)."""
        q_cmd = self.kin.full_configuration(self.robot.joint_names, self.robot.get_commands())
        commanded = plane.normal @ hand_state(self.kin, q_cmd, self.cfg).grasp
        return float(commanded), float(plane.normal @ hs.grasp - commanded)

    def start(self, hs: HandState, plane: TablePlane) -> None:
        self.h0, _ = self._heights(hs, plane)
        self.baseline, self.fired = None, False

    def touched(self, hs: HandState, plane: TablePlane) -> bool:
        h_cmd, lag = self._heights(hs, plane)
        if self.baseline is None:
            if self.h0 is not None and self.h0 - h_cmd >= self.arm_m:
                self.baseline = lag
            return False
        self.last_lag = lag - self.baseline
        self.fired = bool(self.last_lag > self.lag_m)
        return self.fired


__all__ = ["TouchSensor"]
