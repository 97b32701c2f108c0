"""The virtual-thumb method (``GraspMethod`` "virtual-thumb") and one run of it: the phases in
order (start, approach, exploration, servo, descent, closing, lift) and the result."""

from __future__ import annotations

import numpy as np

from naograsp.kinematics.model import NaoKinematics
from naograsp.methods.base import MethodContext, MethodResult
from naograsp.methods.virtual_thumb.base import _Outcome
from naograsp.methods.virtual_thumb.config import VirtualThumbConfig
from naograsp.methods.virtual_thumb.phases import _Phases
from naograsp.methods.virtual_thumb.servo import _Servo
from naograsp.robot.interface import NaoRobot


class VirtualThumbMethod:
    """Paper 000's grasp: virtual-thumb 2D visual servoing with a constant interaction matrix."""

    name = "virtual-thumb"

    def __init__(self, config: VirtualThumbConfig | None = None) -> None:
        self.config = config or VirtualThumbConfig()

    # -- public ---------------------------------------------------------------------------
    def run(self, robot: NaoRobot, kin: NaoKinematics, ctx: MethodContext) -> MethodResult:
        run = _Run(self.config, robot, kin, ctx)
        return run.execute()


class _Run(_Servo, _Phases):
    """One execution of the method (one trial): state and helpers (``base.py``), phases
    (``phases.py``), servo (``servo.py``)."""

    def execute(self) -> MethodResult:
        try:
            self._start()
            self._move_to_servo_height()
            self._explore()
            self._servo()
            self._descend()
            self._close()
            self._lift()
            outcome = None
        except _Outcome as o:
            outcome = o.outcome
            self.extra["reason"] = o.reason
        for k, v in self.timing.items():  # median per control step (s); wall clock, *_wall_s
            self.extra[f"{k}_step_median_wall_s"] = float(np.median(v)) if v else None
        if self.L_hat is not None:
            self.extra["L_hat"] = self.L_hat.tolist()
        if self.feet_plane is not None:  # paper 000's plane from the feet (the touch's: extra)
            self.extra["table_normal_torso"] = [float(v) for v in self.feet_plane.normal]
            self.extra["table_offset_m"] = float(self.feet_plane.offset)
        return MethodResult(
            declared_outcome=outcome,
            converge_time_s=self.converge_time,
            final_error_px=self.final_error,
            extra=self.extra,
        )
