"""One run of the model-based method (one trial): the 20 Hz loop (pose estimate, the visibility
task on the head, the arm's tasks, the speed limits), and the result."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from naograsp.control import PointFeature, clip_joint_velocities
from naograsp.control.linalg import norm
from naograsp.methods.base import MethodResult
from naograsp.methods.mbt.arm import _Arm
from naograsp.methods.mbt.state import ARM, HEAD, PHASE_GRASP, PHASE_PREGRASP
from naograsp.perception.pose_source import InitialisationFailed, PoseEstimate


class _Run(_Arm):
    """State (``state.py``), perception (``perception.py``), arm (``arm.py``) and the loop."""

    def execute(self) -> MethodResult:
        robot, ctx, sv = self.robot, self.ctx, self.cfg.servo
        robot.open_hand("R")
        self.source = self.m.pose_source(robot, ctx)
        self.want_images = self.source.needs_image or ctx.video_frame is not None
        self.t_start = self.phase_t0 = robot.time
        est: PoseEstimate | None = None
        while True:
            t = robot.time
            q_all = robot.get_angles()
            self.q = self.kin.full_configuration(robot.joint_names, q_all)
            self.kin.update(self.q)
            self.img = robot.get_image(sv.camera, sv.resolution) if self.want_images else None
            if self.img is not None and self.m.image_hook is not None:
                self.img = self.m.image_hook(t, self.img)
            est = self._estimate(t, est)
            if est is None:  # nothing to click: nothing moves
                break
            row = self._perceive(t, est)
            qd_head = self._visibility(t, row)
            qd_arm = self._arm(t, row)
            qd_head, sat_h = _saturate(qd_head, self.qmax_head, sv.saturate)
            qd_arm, sat_a = _saturate(qd_arm, self.qmax_arm, sv.saturate)
            self.saturated["head"] += int(sat_h)
            self.saturated["arm"] += int(sat_a)
            row.update(zip(self.q_keys, q_all[self.i_head + self.i_arm].tolist(), strict=True))
            ctx.trace.add(**row)
            if self.steps == 0 and ctx.save_frame is not None:
                ctx.save_frame("tracking_start", self.annotate())
            if ctx.video_frame is not None:
                ctx.video_frame(self.annotate())
            if self.declared is None and not self.done:
                if t - self.t_start >= ctx.sim_time_budget_s:
                    self.declared = "timeout"
            if self.declared is not None or self.done:
                robot.set_velocities(HEAD + ARM, np.zeros(len(HEAD + ARM)))
                break
            robot.set_velocities(HEAD, qd_head)
            robot.set_velocities(ARM, qd_arm)
            robot.wait_cycle()
            self.steps += 1
        return self._result()

    def _estimate(self, t: float, est: PoseEstimate | None) -> PoseEstimate | None:
        """This frame's pose estimate: the pose source started on the first frame (None, the run
        declared lost_target and the robot stopped, when initialisation fails), updated after."""
        if est is None:
            try:
                return self.source.start(self.img)
            except InitialisationFailed as e:  # nothing to click: nothing moves
                self.declared, self.lost_reason = "lost_target", f"initialisation: {e}"
                self.ctx.trace.add(t=t, phase="init", track_ok=False, confirmed=False)
                self.robot.set_velocities(HEAD + ARM, np.zeros(len(HEAD + ARM)))
                return None
        # Where the static cube should be now, through the kinematics (the tracker restarts from
        # it if it is lost and its own re-initialisation fails, or if its last pose was
        # rejected): the last confirmed pose; in grasp, the one confirmed with a clear view at
        # the end of pre-grasp (the gate's reference).
        hint = None
        if self.confirmed_once and self.lost_run > 0:
            T = self.T_ref if self.T_ref is not None else self.T_to
            hint = self.kin.se3(self.cam_frame).inverse().homogeneous @ T
        restart = self.rejected and self.cfg.servo.restart_on_gate
        return self.source.update(self.img, hint, restart=restart)

    def _visibility(self, t: float, row: dict[str, Any]) -> np.ndarray:
        P_c = self.cMo[:3, 3]
        if not self.confirmed_once or not P_c[2] > 1e-3:  # the task starts on a confirmed pose
            return np.zeros(len(HEAD))
        feat = PointFeature.from_point(P_c)
        e = feat.error()
        en = norm(e)
        row.update(vis_ex=e[0], vis_ey=e[1], vis_norm=en, vis_lam=self.vis_task.gain.gain(en))
        if self.vis_logging:
            self.logs["visibility"].add(t, en)
        if not self.active:
            return np.zeros(len(HEAD))
        J = self.kin.jacobian(self.cam_frame, HEAD, local=True)
        return self.vis_task.step(feat, J, t)

    def _result(self) -> MethodResult:
        cfg = self.cfg
        logs = self.logs
        conv = {
            "visibility": logs["visibility"].convergence(cfg.visibility.e_inf),
            PHASE_PREGRASP: logs[PHASE_PREGRASP].convergence(*self.e_inf[PHASE_PREGRASP]),
            PHASE_GRASP: logs[PHASE_GRASP].convergence(*self.e_inf[PHASE_GRASP]),
        }
        vlog = logs["visibility"]
        extra: dict[str, Any] = {
            **self.source.stats(),
            "perception": self.source.label,
            "gain_kind": self.m.gain_kind,
            "saturated_steps": self.saturated["head"] + self.saturated["arm"],
            "saturated_steps_head": self.saturated["head"],
            "saturated_steps_arm": self.saturated["arm"],
            "saturation_enabled": cfg.servo.saturate,
            "coasting_frames": self.coast_frames,
            "gated_frames": self.gated_frames,
            "grasp_settled": self.grasp_settled,
            "confirmed_at_s": None if self.t_confirm is None else self.t_confirm - self.t_start,
            "confirmed_share": (
                self.confirmed_frames / self.servo_frames if self.servo_frames else None
            ),
            "longest_coast_s": (
                round(max(self.longest_coast.values()), 3) if self.servo_frames else None
            ),
            **{f"longest_coast_s_{k}": round(v, 3) for k, v in self.longest_coast.items()},
            "lost_reason": self.lost_reason,
            "grasp_yaw_offset_deg": math.degrees(self.yaw_off),
            "level_hand_residual": self.reach_residual,
            "steps": self.steps,
            "final_phase": self.phase,
            "visibility_e0": vlog.norm[0] if vlog.norm else None,
            "pregrasp_e0_m": logs[PHASE_PREGRASP].norm[0] if logs[PHASE_PREGRASP].norm else None,
            "grasp_e0_m": logs[PHASE_GRASP].norm[0] if logs[PHASE_GRASP].norm else None,
            "task_start_s": {k: v.t_start for k, v in logs.items()},
            "grasp_time_s": getattr(self, "lift_t0", None),  # trial start to lift start
        }
        if self.normal is not None:
            extra["table_normal_torso"] = [float(x) for x in self.normal]
        # For the runner to score (and drop): the click + PnP pose and the first confirmed one.
        init = getattr(self.source, "init_cMo", None)
        if init is not None:
            extra["init_cMo"] = np.asarray(init).tolist()
        if self.confirm_cMo is not None and self.source.label == "vision":
            extra["confirm_cMo"] = self.confirm_cMo.tolist()
        final_px = float(vlog.norm[-1] * self.intr.fx) if vlog.norm else None
        return MethodResult(self.declared, conv, final_px, extra)


def _saturate(qd: np.ndarray, qmax: np.ndarray, enabled: bool) -> tuple[np.ndarray, bool]:
    """``clip_joint_velocities`` when enabled; always reports whether a limit would be hit."""
    clipped, sat = clip_joint_velocities(qd, qmax)
    return (clipped if enabled else qd), sat
