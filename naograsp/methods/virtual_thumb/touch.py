"""Touch from the encoders: what a real Nao senses when its hand is stopped by the table or the
cube. A position-controlled joint that is blocked lags its command (ALMotion's
``getAngles(names, False)`` against ``getAngles(names, True)``); through the kinematics, the
commanded grasp point goes on down while the sensed one stays. A touch is that lag, along the
table normal, growing by more than ``touch_lag_m`` over its value when the move started (the
start value takes out the encoders' calibration offsets and the servo's steady lag)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from naograsp.kinematics.model import NaoKinematics
from naograsp.methods.virtual_thumb.arm import HandState, hand_state
from naograsp.perception.table_plane import TablePlane
from naograsp.robot.interface import NaoRobot

if TYPE_CHECKING:
    from naograsp.methods.virtual_thumb.config import VirtualThumbConfig


class TouchSensor:
    """The commanded-minus-sensed height of the grasp point, against its value at ``start``."""

    def __init__(
        self, kin: NaoKinematics, robot: NaoRobot, lag_m: float, cfg: VirtualThumbConfig
    ) -> None:
        self.kin, self.robot, self.lag_m, self.cfg = kin, robot, lag_m, cfg
        self.baseline = 0.0
        self.last_lag = 0.0
        self.fired = False

    def _lag(self, hs: HandState, plane: TablePlane) -> float:
        """Sensed minus commanded grasp-point height along the plane normal (m)."""
        q_cmd = self.kin.full_configuration(self.robot.joint_names, self.robot.get_commands())
        commanded = hand_state(self.kin, q_cmd, self.cfg).grasp
        return float(plane.normal @ (hs.grasp - commanded))

    def start(self, hs: HandState, plane: TablePlane) -> None:
        self.baseline = self._lag(hs, plane)
        self.fired = False

    def touched(self, hs: HandState, plane: TablePlane) -> bool:
        self.last_lag = self._lag(hs, plane) - self.baseline
        self.fired = bool(self.last_lag > self.lag_m)
        return self.fired


__all__ = ["TouchSensor"]
