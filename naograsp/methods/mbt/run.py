"""One run of the model-based method (one trial): its parts — the state (``state.py``), the
perception (``perception.py``), the head task (``head.py``) and the arm phases (``arm.py``) —
built and passed to one another here, the 20 Hz loop (pose estimate, perception, head, arm, the
speed limits), and the result."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from naograsp.control import GainLaw, clip_joint_velocities
from naograsp.kinematics.model import NaoKinematics
from naograsp.methods.base import MethodContext, MethodResult
from naograsp.methods.mbt.arm import ArmPhases
from naograsp.methods.mbt.config import MbtConfig
from naograsp.methods.mbt.head import HeadTask
from naograsp.methods.mbt.perception import Perception
from naograsp.methods.mbt.state import (
    ARM,
    HEAD,
    PHASE_GRASP,
    PHASE_PREGRASP,
    RunSetup,
    RunState,
)
from naograsp.perception.pose_source import InitialisationFailed, PoseEstimate, PoseSource
from naograsp.robot.interface import NaoRobot


class RunInputs(Protocol):
    """What a run takes from its method (``MbtMethod``)."""

    config: MbtConfig
    gain_kind: str
    gains: dict[str, GainLaw]  # per task: "visibility", "pregrasp", "grasp"
    image_hook: Callable[[float, np.ndarray], np.ndarray] | None

    def pose_source(self, robot: NaoRobot, ctx: MethodContext) -> PoseSource: ...


class MbtRun:
    """One run: the parts built from the method (its config, gain laws and pose source) and
    passed to one another, then the loop (`execute`)."""

    def __init__(
        self, method: RunInputs, robot: NaoRobot, kin: NaoKinematics, ctx: MethodContext
    ) -> None:
        self.m, self.robot, self.kin, self.ctx = method, robot, kin, ctx
        self.cfg = method.config
        self.setup = RunSetup(self.cfg, robot, kin)
        self.st = RunState(self.cfg)
        self.head = HeadTask(self.setup, self.st, kin, method.gains["visibility"])

    def execute(self) -> MethodResult:
        robot, ctx, sv, st, setup = self.robot, self.ctx, self.cfg.servo, self.st, self.setup
        robot.open_hand("R")
        self.source = self.m.pose_source(robot, ctx)
        perception = Perception(setup, st, robot, self.kin, self.source)
        arm = ArmPhases(setup, st, robot, self.kin, ctx, self.m.gains, perception.annotate)
        want_images = self.source.needs_image or ctx.video_frame is not None
        st.t_start = st.phase_t0 = robot.time
        est: PoseEstimate | None = None
        while True:
            t = robot.time
            q_all = robot.get_angles()
            st.q = self.kin.full_configuration(robot.joint_names, q_all)
            self.kin.update(st.q)
            st.img = robot.get_image(sv.camera, sv.resolution) if want_images else None
            if st.img is not None and self.m.image_hook is not None:
                st.img = self.m.image_hook(t, st.img)
            est = self._estimate(t, est)
            if est is None:  # nothing to click: nothing moves
                break
            row = perception.perceive(t, est)
            qd_head = self.head.step(t, row)
            qd_arm = arm.step(t, row)
            qd_head, sat_h = _saturate(qd_head, setup.qmax_head, sv.saturate)
            qd_arm, sat_a = _saturate(qd_arm, setup.qmax_arm, sv.saturate)
            st.saturated["head"] += int(sat_h)
            st.saturated["arm"] += int(sat_a)
            row.update(zip(setup.q_keys, q_all[setup.i_head_arm].tolist(), strict=True))
            ctx.trace.add(**row)
            if st.steps == 0 and ctx.save_frame is not None:
                ctx.save_frame("tracking_start", perception.annotate())
            if ctx.video_frame is not None:
                ctx.video_frame(perception.annotate())
            if st.declared is None and not st.done:
                if t - st.t_start >= ctx.sim_time_budget_s:
                    st.declared = "timeout"
            if st.declared is not None or st.done:
                robot.set_velocities(HEAD + ARM, np.zeros(len(HEAD + ARM)))
                break
            robot.set_velocities(HEAD, qd_head)
            robot.set_velocities(ARM, qd_arm)
            robot.wait_cycle()
            st.steps += 1
        return self._result()

    def _estimate(self, t: float, est: PoseEstimate | None) -> PoseEstimate | None:
        """This frame's pose estimate: the pose source started on the first frame (None, the run
        declared lost_target and the robot stopped, when initialisation fails), updated after."""
        st = self.st
        if est is None:
            try:
                return self.source.start(st.img)
            except InitialisationFailed as e:  # nothing to click: nothing moves
                st.declared, st.lost_reason = "lost_target", f"initialisation: {e}"
                self.ctx.trace.add(t=t, phase="init", track_ok=False, confirmed=False)
                self.robot.set_velocities(HEAD + ARM, np.zeros(len(HEAD + ARM)))
                return None
        # Where the static cube should be now, through the kinematics (the tracker restarts from
        # it if it is lost and its own re-initialisation fails, or if its last pose was
        # rejected): the last confirmed pose; in grasp, the one confirmed with a clear view at
        # the end of pre-grasp (the gate's reference).
        hint = None
        if st.confirmed_once and st.lost_run > 0:
            T = st.T_ref if st.T_ref is not None else st.T_to
            hint = self.kin.se3(self.setup.cam_frame).inverse().homogeneous @ T
        restart = st.rejected and self.cfg.servo.restart_on_gate
        return self.source.update(st.img, hint, restart=restart)

    def _result(self) -> MethodResult:
        cfg, st, e_inf = self.cfg, self.st, self.setup.e_inf
        logs = st.logs
        conv = {
            "visibility": logs["visibility"].convergence(cfg.visibility.e_inf),
            PHASE_PREGRASP: logs[PHASE_PREGRASP].convergence(*e_inf[PHASE_PREGRASP]),
            PHASE_GRASP: logs[PHASE_GRASP].convergence(*e_inf[PHASE_GRASP]),
        }
        vlog = logs["visibility"]
        extra: dict[str, Any] = {
            **self.source.stats(),
            "perception": self.source.label,
            "gain_kind": self.m.gain_kind,
            "saturated_steps": st.saturated["head"] + st.saturated["arm"],
            "saturated_steps_head": st.saturated["head"],
            "saturated_steps_arm": st.saturated["arm"],
            "saturation_enabled": cfg.servo.saturate,
            "coasting_frames": st.coast_frames,
            "gated_frames": st.gated_frames,
            "grasp_settled": st.grasp_settled,
            "confirmed_at_s": None if st.t_confirm is None else st.t_confirm - st.t_start,
            "confirmed_share": (st.confirmed_frames / st.servo_frames if st.servo_frames else None),
            "longest_coast_s": (
                round(max(st.longest_coast.values()), 3) if st.servo_frames else None
            ),
            **{f"longest_coast_s_{k}": round(v, 3) for k, v in st.longest_coast.items()},
            "lost_reason": st.lost_reason,
            "grasp_yaw_offset_deg": math.degrees(st.yaw_off),
            "level_hand_residual": st.reach_residual,
            "steps": st.steps,
            "final_phase": st.phase,
            "visibility_e0": vlog.norm[0] if vlog.norm else None,
            "pregrasp_e0_m": logs[PHASE_PREGRASP].norm[0] if logs[PHASE_PREGRASP].norm else None,
            "grasp_e0_m": logs[PHASE_GRASP].norm[0] if logs[PHASE_GRASP].norm else None,
            "task_start_s": {k: v.t_start for k, v in logs.items()},
            "grasp_time_s": st.lift_t0,  # trial start to lift start
        }
        if st.normal is not None:
            extra["table_normal_torso"] = [float(x) for x in st.normal]
        # For the runner to score (and drop): the click + PnP pose and the first confirmed one.
        init = getattr(self.source, "init_cMo", None)
        if init is not None:
            extra["init_cMo"] = np.asarray(init).tolist()
        if st.confirm_cMo is not None and self.source.label == "vision":
            extra["confirm_cMo"] = st.confirm_cMo.tolist()
        final_px = float(vlog.norm[-1] * self.setup.intr.fx) if vlog.norm else None
        return MethodResult(st.declared, conv, final_px, extra)


def _saturate(qd: np.ndarray, qmax: np.ndarray, enabled: bool) -> tuple[np.ndarray, bool]:
    """``clip_joint_velocities`` when enabled; always reports whether a limit would be hit."""
    clipped, sat = clip_joint_velocities(qd, qmax)
    return (clipped if enabled else qd), sat
