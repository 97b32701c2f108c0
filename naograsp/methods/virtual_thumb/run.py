"""The virtual-thumb method (``GraspMethod`` "virtual-thumb") and one run of it: its parts built
and passed to one another (composed, not inherited), then the phases in order (start, approach,
exploration, servo, descent, closing, lift) and the result."""

from __future__ import annotations

import numpy as np

from naograsp.kinematics.model import NaoKinematics
from naograsp.methods.base import MethodContext, MethodResult
from naograsp.methods.virtual_thumb.config import VirtualThumbConfig
from naograsp.methods.virtual_thumb.grasp import GraspPhases
from naograsp.methods.virtual_thumb.moves import CartesianMoves
from naograsp.methods.virtual_thumb.perception import Perception
from naograsp.methods.virtual_thumb.phases import StartPhases
from naograsp.methods.virtual_thumb.servo import Servo
from naograsp.methods.virtual_thumb.state import Outcome, RunSetup, RunState
from naograsp.robot.interface import NaoRobot


class VirtualThumbMethod:
    """Paper 000's grasp: virtual-thumb 2D visual servoing with a constant interaction matrix."""

    name = "virtual-thumb"

    def __init__(self, config: VirtualThumbConfig | None = None) -> None:
        self.config = config or VirtualThumbConfig()

    def run(self, robot: NaoRobot, kin: NaoKinematics, ctx: MethodContext) -> MethodResult:
        return VirtualThumbRun(self.config, robot, kin, ctx).execute()


class VirtualThumbRun:
    """One run (one trial): the setup and the shared state (``state.py``), the perception
    (``perception.py``), the arm's moves (``moves.py``), the phases before the servo
    (``phases.py``), the servo (``servo.py``) and the grasp (``grasp.py``)."""

    def __init__(
        self, cfg: VirtualThumbConfig, robot: NaoRobot, kin: NaoKinematics, ctx: MethodContext
    ) -> None:
        self.setup = setup = RunSetup.build(cfg, robot, kin)
        self.st = st = RunState(extra={"perception": ctx.perception})
        self.perception = Perception(setup, st, robot, kin, ctx)
        self.moves = CartesianMoves(setup, st, robot, self.perception)
        self.start = StartPhases(setup, st, robot, kin, ctx, self.perception, self.moves)
        self.servo = Servo(setup, st, robot, ctx, self.perception)
        self.grasp = GraspPhases(setup, st, robot, kin, self.perception, self.moves, self.servo)

    def execute(self) -> MethodResult:
        st = self.st
        try:
            self.start.start()
            self.start.approach()
            self.start.explore()
            self._grasp()
            outcome = None
        except Outcome as o:
            outcome = o.outcome
            st.extra["reason"] = o.reason
        for k, v in st.timing.items():  # median per control step (s); wall clock, *_wall_s
            st.extra[f"{k}_step_median_wall_s"] = float(np.median(v)) if v else None
        if st.L_hat is not None:
            st.extra["L_hat"] = st.L_hat.tolist()
        if st.feet_plane is not None:  # paper 000's plane from the feet (the touch's: extra)
            st.extra["table_normal_torso"] = [float(v) for v in st.feet_plane.normal]
            st.extra["table_offset_m"] = float(st.feet_plane.offset)
        return MethodResult(
            declared_outcome=outcome,
            converge_time_s=st.converge_time,
            final_error_px=st.final_error,
            extra=st.extra,
        )

    def _grasp(self) -> None:
        """Servo, descent, close and lift; with ``retries``, a ``missed`` attempt (the method's
        own: the hand on the cube, closed empty, or empty again after the lift) is followed by a
        retreat and another attempt, up to ``retries`` more (off in paper 000's method);
        ``grasp_attempts`` and ``missed_reasons`` are recorded."""
        retries = self.setup.cfg.retries
        attempt = 0
        while True:
            attempt += 1
            if retries:  # (records without retries keep their fields)
                self.st.extra["grasp_attempts"] = attempt
            try:
                self.servo.run()
                self.grasp.descend()
                self.grasp.close()
            except Outcome as o:
                if o.outcome != "missed" or attempt > retries:
                    raise
                self.st.extra.setdefault("missed_reasons", []).append(o.reason)
                self.grasp.retreat()
                continue
            self.grasp.lift()
            if retries and self.grasp.dropped():
                if attempt > retries:
                    raise Outcome("missed", "the hand empty after the lift: dropped")
                self.st.extra.setdefault("missed_reasons", []).append("dropped in the lift")
                self.grasp.retreat()
                continue
            return
