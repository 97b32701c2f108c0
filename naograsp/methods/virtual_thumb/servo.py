"""Paper 000's visual servo (the virtual-thumb method's servo phase): the goal ``s*`` from the
blob's bottom line, the virtual thumb ``s`` as a constant-``L̂`` feature
(``control.features.ConstantInteractionFeature``), ``v_h = -λ L̂⁺ e``
(``control.law.constant_matrix_velocity``) in the table-parallel plane, through the arm's
solver (``arm.py``), until converged."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from naograsp.control.law import clip_norm, constant_matrix_velocity
from naograsp.control.linalg import norm
from naograsp.control.solve import JointCommand
from naograsp.methods.virtual_thumb.arm import ARM, HandState, arm_velocities
from naograsp.methods.virtual_thumb.base import _Outcome, _RunBase
from naograsp.methods.virtual_thumb.geometry import CameraView, fit_footprint, footprint_centre
from naograsp.perception.blob import Blob


@dataclass
class _ServoState:
    """The servo loop's counters."""

    t_servo: float  # servo start (robot time)
    best_t: float  # when |e| last improved by stall_px
    best: float = math.inf
    lost: int = 0  # frames without a blob, in a row
    below: int = 0  # frames that saw the cube with |e| < converge_px, in a row
    below_since: float | None = None
    limit_run: int = 0  # frames with a joint limit cutting the arm's solution, in a row
    first: bool = True
    n_frames: int = 0
    n_blob: int = 0


class _Servo(_RunBase):
    """The goal and the servo loop."""

    def _footprint(self, blob: Blob, view: CameraView) -> np.ndarray | None:
        """C(b): the table point under the cube's centre (torso frame), from the box's bottom
        line: ``goal_model = "fit"`` fits a cube resting on the plane to the bottom line's ends
        and height (warm-started from the last frame), ``"ray"`` (and the fit's fallback) steps
        ``footprint_factor x cube size`` beyond the bottom-line centre's ray."""
        assert self.plane is not None
        cfg, a = self.cfg, self.ctx.cube_size
        if self._fit_key is not None and self._fit_key == blob.bbox:
            return self._fit_C  # same box as last frame (the head does not move): same C
        C = footprint_centre(blob.bottom_centre, view, self.plane, a, cfg.footprint_factor)
        if C is not None and cfg.goal_model == "fit":
            E = self.plane.basis
            fit = None
            if self._fit is not None:  # warm start: one yaw, from the last solution
                fit = fit_footprint(
                    blob, view, self.plane, a, self._fit[0], (self._fit[1],), iterations=4
                )
            if fit is None or fit[2] > max(cfg.fit_max_rms_px, self._fit[2] + 0.5):
                fit = fit_footprint(blob, view, self.plane, a, E.T @ C)
            if fit is not None and fit[2] <= cfg.fit_max_rms_px:
                self._fit = fit
                C = self.plane.offset * self.plane.normal + E @ fit[0]
        self._fit_key, self._fit_C = blob.bbox, C
        return C

    def _goal(self, blob: Blob, hs: HandState) -> tuple[np.ndarray, np.ndarray]:
        """(s*, offset) from the blob: s* = b + o(q, b), see the module docstring."""
        assert self.plane is not None
        view = self._view(hs)
        b = blob.bottom_centre
        C = self._footprint(blob, view)
        if C is None:
            raise _Outcome("lost_target", "blob above the horizon of the table plane")
        vt = self.plane.project(hs.thumb)
        G = self.plane.project(hs.grasp)
        sstar = view.project(C + vt - G)
        return sstar, sstar - b

    def _servo(self, height: float | None = None, phase: str = "servo") -> None:
        """Paper 000's visual servo: e = s - s*, v_h = -lambda L^+ e in the table-parallel plane
        with the grasp point ``height`` above it (default ``servo_height_m``), 20 Hz, until
        ||e|| < converge_px for converge_frames frames."""
        assert self.plane is not None and self.feature is not None
        robot = self.robot
        self.phase = phase
        self._servo_height = self.cfg.servo_height_m if height is None else height
        st = _ServoState(t_servo=robot.time, best_t=robot.time)
        # The servo acts on the last detected blob only: without one the hand holds still (and
        # converges on no frame); lost_frames in a row -> lost_target. Recorded like mbt's
        # coasting: the longest run of servo frames without a blob, and the share with one.
        self.extra["longest_coast_s"] = 0.0
        while True:
            blob, hs, s, offset, t_kin = self._servo_look(st)
            t0 = time.perf_counter()
            if self._sstar is None:  # no goal yet: hold still until a blob or lost_frames
                robot.set_velocities(ARM, np.zeros(len(ARM)))
                self._record(hs, s_u=s[0], s_v=s[1], blob_area=None)
                self._wait()
                continue
            e, en, cmd = self._servo_command(st, blob, hs, s)
            self.timing["control"].append(time.perf_counter() - t0 + t_kin)
            self._servo_trace(st, blob, hs, s, e, en, offset, cmd)
            if st.below >= self.cfg.converge_frames:
                self._servo_converged(st, blob, hs, s)
                return
            self._servo_progress(st, en, cmd, blob, hs, s)
            robot.set_velocities(ARM, cmd.qdot)
            try:
                self._wait()
            except _Outcome:
                self._save_end(blob, hs, s)
                raise

    def _servo_look(
        self, st: _ServoState
    ) -> tuple[Blob | None, HandState, np.ndarray, np.ndarray, float]:
        """One frame: (blob, hand state, virtual thumb s, goal offset, kinematics time); the goal
        s* updated from the blob, the frames without one counted (lost_target after
        lost_frames)."""
        blob = self._perceive()
        t0 = time.perf_counter()
        hs = self._hand()
        s, _, _ = self._virtual_thumb(hs)
        t_kin = time.perf_counter() - t0
        offset = np.full(2, np.nan)
        st.n_frames += 1
        st.n_blob += int(blob is not None)
        self.extra["confirmed_share"] = st.n_blob / st.n_frames
        if blob is None:
            st.lost += 1
            run_s = round(st.lost * self.dt, 3)
            self.extra["longest_coast_s"] = max(self.extra["longest_coast_s"], run_s)
            if st.lost >= self.cfg.lost_frames:
                raise _Outcome("lost_target", f"no blob for {st.lost} consecutive frames")
        else:
            st.lost = 0
            tg = time.perf_counter()
            self._sstar, offset = self._goal(blob, hs)
            self.timing["goal"].append(time.perf_counter() - tg)
            self._last_blob = blob
        return blob, hs, s, offset, t_kin

    def _servo_command(
        self, st: _ServoState, blob: Blob | None, hs: HandState, s: np.ndarray
    ) -> tuple[np.ndarray, float, JointCommand]:
        """(e, ||e||, arm command): the constant-L feature's error, the convergence count (on
        frames that saw the cube), v_h = -lambda L^+ e capped at servo_speed_max (zero while the
        target is not seen) and the arm's joint velocities for it."""
        assert self.plane is not None and self.feature is not None and self._sstar is not None
        cfg = self.cfg
        feature = self.feature.at(s, self._sstar)
        e = feature.error()
        en = norm(e)
        self.final_error = en
        if en < cfg.converge_px and blob is not None:  # converged on frames that saw the cube
            if st.below == 0:
                st.below_since = self.robot.time
            st.below += 1
        else:
            st.below = 0
        if blob is None:
            v = np.zeros(2)  # hold still while the target is not seen
        else:
            v = constant_matrix_velocity(feature.L_pinv, e, cfg.servo_gain)
            v = clip_norm(v, cfg.servo_speed_max)
        cmd = arm_velocities(hs, self.plane, v, self._servo_height, cfg, self.limits, self.dt)
        return e, en, cmd

    def _servo_trace(
        self,
        st: _ServoState,
        blob: Blob | None,
        hs: HandState,
        s: np.ndarray,
        e: np.ndarray,
        en: float,
        offset: np.ndarray,
        cmd: JointCommand,
    ) -> None:
        """The frame's trace row, its first annotated frame and the video frame."""
        assert self.plane is not None and self._sstar is not None
        b = blob.bottom_centre if blob is not None else (np.nan, np.nan)
        self._record(
            hs,
            s_u=s[0], s_v=s[1],
            sstar_u=self._sstar[0], sstar_v=self._sstar[1],
            e_u=e[0], e_v=e[1], e_norm=en,
            b_u=b[0], b_v=b[1], offset_u=offset[0], offset_v=offset[1],
            blob_area=None if blob is None else blob.area,
            height_m=float(self.plane.height(hs.grasp)),
            at_limit=cmd.at_limit,
        )  # fmt: skip
        if st.first and self.ctx.save_frame is not None:
            self.ctx.save_frame("servo_start", self._annotate(blob, hs, s))
            st.first = False
        self._video(blob, hs, s)

    def _servo_converged(
        self, st: _ServoState, blob: Blob | None, hs: HandState, s: np.ndarray
    ) -> None:
        assert st.below_since is not None and self._sstar is not None
        if self.phase != "servo":  # the servo again at the touch height: its own fields
            self.extra[f"{self.phase}_converge_s"] = st.below_since - st.t_servo
            return
        self.converge_time = st.below_since - st.t_servo
        self.extra["servo_start_s"] = st.t_servo
        self.extra["servo_converged_at_s"] = st.below_since
        if self.ctx.save_frame is not None:
            self.ctx.save_frame("servo_end", self._annotate(blob, hs, s))
        self.extra["servo_end_goal_px"] = [float(v) for v in self._sstar]

    def _servo_progress(
        self,
        st: _ServoState,
        en: float,
        cmd: JointCommand,
        blob: Blob | None,
        hs: HandState,
        s: np.ndarray,
    ) -> None:
        """Progress and reachability: ``unreachable`` after stall_s without |e| improving by
        stall_px, or limit_frames with a joint limit cutting the solution far from the goal."""
        cfg, robot = self.cfg, self.robot
        if en < st.best - cfg.stall_px:
            st.best, st.best_t = en, robot.time
        st.limit_run = st.limit_run + 1 if cmd.at_limit else 0
        if robot.time - st.best_t > cfg.stall_s:
            self._save_end(blob, hs, s)
            raise _Outcome(
                "unreachable", f"servo made no progress for {cfg.stall_s} s (|e| {en:.1f} px)"
            )
        if st.limit_run >= cfg.limit_frames and en > 2 * cfg.converge_px:
            self._save_end(blob, hs, s)
            raise _Outcome("unreachable", f"arm at its limits for {st.limit_run} frames")

    def _save_end(self, blob: Blob | None, hs: HandState, s: np.ndarray) -> None:
        if self.ctx.save_frame is not None and self._frame is not None:
            self.ctx.save_frame("servo_end", self._annotate(blob, hs, s))
