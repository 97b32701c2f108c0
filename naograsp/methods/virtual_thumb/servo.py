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
from naograsp.methods.base import MethodContext
from naograsp.methods.virtual_thumb.arm import ARM, HandState, arm_velocities
from naograsp.methods.virtual_thumb.geometry import CameraView, fit_footprint, footprint_centre
from naograsp.methods.virtual_thumb.perception import Perception
from naograsp.methods.virtual_thumb.state import Outcome, RunSetup, RunState
from naograsp.perception.blob import Blob
from naograsp.robot.interface import NaoRobot


@dataclass
class ServoLoop:
    """One servo loop's settings and counters."""

    t_servo: float  # servo start (robot time)
    best_t: float  # when |e| last improved by stall_px
    height: float  # the grasp point's height above the plane (m)
    lost_frames: int  # frames without a blob, in a row, that end it (lost_target)
    stall_s: float  # time without progress that ends it (unreachable)
    best: float = math.inf
    lost: int = 0  # frames without a blob, in a row
    below: int = 0  # frames that saw the cube with |e| < converge_px, in a row
    below_since: float | None = None
    limit_run: int = 0  # frames with a joint limit cutting the arm's solution, in a row
    first: bool = True
    n_frames: int = 0
    n_blob: int = 0


class Servo:
    """The goal and the servo loop; it writes the run state's goal, convergence time and final
    error (and reads its plane and feature)."""

    def __init__(
        self,
        setup: RunSetup,
        st: RunState,
        robot: NaoRobot,
        ctx: MethodContext,
        perception: Perception,
    ) -> None:
        self.setup, self.st, self.robot, self.ctx, self.perception = (
            setup,
            st,
            robot,
            ctx,
            perception,
        )
        self.cfg = setup.cfg
        # The footprint fit's cache: the last fit (warm start) and the box C was found for.
        self._fit: tuple[np.ndarray, float, float] | None = None
        self._fit_key: tuple[int, int, int, int] | None = None
        self._fit_C: np.ndarray | None = None

    def forget_footprint(self) -> None:
        """The plane moved: the footprint fit (on the old plane) is no longer a warm start."""
        self._fit = self._fit_key = None

    def _footprint(self, blob: Blob, view: CameraView) -> np.ndarray | None:
        """C(b): the table point under the cube's centre (torso frame), from the box's bottom
        line: ``goal_model = "fit"`` fits a cube resting on the plane to the bottom line's ends
        and height (warm-started from the last frame), ``"ray"`` (and the fit's fallback) steps
        ``footprint_factor x cube size`` beyond the bottom-line centre's ray."""
        plane = self.st.plane
        assert plane is not None
        cfg, a = self.cfg, self.ctx.cube_size
        if self._fit_key is not None and self._fit_key == blob.bbox:
            return self._fit_C  # same box as last frame (the head does not move): same C
        C = footprint_centre(blob.bottom_centre, view, plane, a, cfg.footprint_factor)
        if C is not None and cfg.goal_model == "fit":
            E = plane.basis
            fit = None
            if self._fit is not None:  # warm start: one yaw, from the last solution
                fit = fit_footprint(
                    blob, view, plane, a, self._fit[0], (self._fit[1],), iterations=4
                )
            if fit is None or fit[2] > max(cfg.fit_max_rms_px, self._fit[2] + 0.5):
                fit = fit_footprint(blob, view, plane, a, E.T @ C)
            if fit is not None and fit[2] <= cfg.fit_max_rms_px:
                self._fit = fit
                C = plane.offset * plane.normal + E @ fit[0]
        self._fit_key, self._fit_C = blob.bbox, C
        return C

    def _goal(self, blob: Blob, hs: HandState) -> tuple[np.ndarray, np.ndarray]:
        """(s*, offset) from the blob: s* = b + o(q, b), see the package docstring."""
        plane = self.st.plane
        assert plane is not None
        view = self.perception.view(hs)
        b = blob.bottom_centre
        C = self._footprint(blob, view)
        if C is None:
            raise Outcome("lost_target", "blob above the horizon of the table plane")
        vt = plane.project(hs.thumb)
        G = plane.project(hs.grasp)
        sstar = view.project(C + vt - G)
        return sstar, sstar - b

    def run(
        self,
        height: float | None = None,
        phase: str = "servo",
        lost_frames: int | None = None,
        stall_s: float | None = None,
    ) -> None:
        """Paper 000's visual servo: e = s - s*, v_h = -lambda L^+ e in the table-parallel plane
        with the grasp point ``height`` above it (default ``servo_height_m``), 20 Hz, until
        ||e|| < converge_px for converge_frames frames; ``lost_target`` after `lost_frames`
        without a blob, ``unreachable`` after `stall_s` without progress (defaults: the
        config's)."""
        st, cfg, robot, sense = self.st, self.cfg, self.robot, self.perception
        assert st.plane is not None and st.feature is not None
        st.phase = phase
        loop = ServoLoop(
            t_servo=robot.time,
            best_t=robot.time,
            height=cfg.servo_height_m if height is None else height,
            lost_frames=cfg.lost_frames if lost_frames is None else lost_frames,
            stall_s=cfg.stall_s if stall_s is None else stall_s,
        )
        # The servo acts on the last detected blob only: without one the hand holds still (and
        # converges on no frame); lost_frames in a row -> lost_target. Recorded like mbt's
        # coasting: the longest run of servo frames without a blob, and the share with one.
        st.extra["longest_coast_s"] = 0.0
        while True:
            blob, hs, s, offset, t_kin = self._look(loop)
            t0 = time.perf_counter()
            if st.sstar is None:  # no goal yet: hold still until a blob or lost_frames
                robot.set_velocities(ARM, np.zeros(len(ARM)))
                sense.record(hs, s_u=s[0], s_v=s[1], blob_area=None)
                sense.wait()
                continue
            e, en, cmd = self._command(loop, blob, hs, s)
            st.timing["control"].append(time.perf_counter() - t0 + t_kin)
            self._trace(loop, blob, hs, s, e, en, offset, cmd)
            if loop.below >= cfg.converge_frames:
                self._converged(loop, blob, hs, s)
                return
            self._progress(loop, en, cmd, blob, hs, s)
            robot.set_velocities(ARM, cmd.qdot)
            try:
                sense.wait()
            except Outcome:
                self._save_end(blob, hs, s)
                raise

    def _look(
        self, loop: ServoLoop
    ) -> tuple[Blob | None, HandState, np.ndarray, np.ndarray, float]:
        """One frame: (blob, hand state, virtual thumb s, goal offset, kinematics time); the goal
        s* updated from the blob, the frames without one counted (lost_target after
        lost_frames)."""
        st, sense = self.st, self.perception
        blob = sense.perceive()
        t0 = time.perf_counter()
        hs = sense.hand()
        s, _, _ = sense.virtual_thumb(hs)
        t_kin = time.perf_counter() - t0
        offset = np.full(2, np.nan)
        loop.n_frames += 1
        loop.n_blob += int(blob is not None)
        st.extra["confirmed_share"] = loop.n_blob / loop.n_frames
        if blob is None:
            loop.lost += 1
            run_s = round(loop.lost * self.setup.dt, 3)
            st.extra["longest_coast_s"] = max(st.extra["longest_coast_s"], run_s)
            if loop.lost >= loop.lost_frames:
                raise Outcome("lost_target", f"no blob for {loop.lost} consecutive frames")
        else:
            loop.lost = 0
            tg = time.perf_counter()
            st.sstar, offset = self._goal(blob, hs)
            st.timing["goal"].append(time.perf_counter() - tg)
        return blob, hs, s, offset, t_kin

    def _command(
        self, loop: ServoLoop, blob: Blob | None, hs: HandState, s: np.ndarray
    ) -> tuple[np.ndarray, float, JointCommand]:
        """(e, ||e||, arm command): the constant-L feature's error, the convergence count (on
        frames that saw the cube), v_h = -lambda L^+ e capped at servo_speed_max (zero while the
        target is not seen) and the arm's joint velocities for it."""
        st, cfg = self.st, self.cfg
        assert st.plane is not None and st.feature is not None and st.sstar is not None
        feature = st.feature.at(s, st.sstar)
        e = feature.error()
        en = norm(e)
        st.final_error = en
        if en < cfg.converge_px and blob is not None:  # converged on frames that saw the cube
            if loop.below == 0:
                loop.below_since = self.robot.time
            loop.below += 1
        else:
            loop.below = 0
        if blob is None:
            v = np.zeros(2)  # hold still while the target is not seen
        else:
            v = constant_matrix_velocity(feature.L_pinv, e, cfg.servo_gain)
            v = clip_norm(v, cfg.servo_speed_max)
        cmd = arm_velocities(hs, st.plane, v, loop.height, cfg, self.setup.limits, self.setup.dt)
        return e, en, cmd

    def _trace(
        self,
        loop: ServoLoop,
        blob: Blob | None,
        hs: HandState,
        s: np.ndarray,
        e: np.ndarray,
        en: float,
        offset: np.ndarray,
        cmd: JointCommand,
    ) -> None:
        """The frame's trace row, its first annotated frame and the video frame."""
        st, sense = self.st, self.perception
        assert st.plane is not None and st.sstar is not None
        b = blob.bottom_centre if blob is not None else (np.nan, np.nan)
        sense.record(
            hs,
            s_u=s[0], s_v=s[1],
            sstar_u=st.sstar[0], sstar_v=st.sstar[1],
            e_u=e[0], e_v=e[1], e_norm=en,
            b_u=b[0], b_v=b[1], offset_u=offset[0], offset_v=offset[1],
            blob_area=None if blob is None else blob.area,
            height_m=float(st.plane.height(hs.grasp)),
            at_limit=cmd.at_limit,
        )  # fmt: skip
        if loop.first and self.ctx.save_frame is not None:
            sense.save("servo_start", blob, hs, s)
            loop.first = False
        sense.video(blob, hs, s)

    def _converged(self, loop: ServoLoop, blob: Blob | None, hs: HandState, s: np.ndarray) -> None:
        st = self.st
        assert loop.below_since is not None and st.sstar is not None
        if st.phase != "servo":  # the servo again at the touch height: its own fields
            st.extra[f"{st.phase}_converge_s"] = loop.below_since - loop.t_servo
            return
        st.converge_time = loop.below_since - loop.t_servo
        st.extra["servo_start_s"] = loop.t_servo
        st.extra["servo_converged_at_s"] = loop.below_since
        self.perception.save("servo_end", blob, hs, s)
        st.extra["servo_end_goal_px"] = [float(v) for v in st.sstar]

    def _progress(
        self,
        loop: ServoLoop,
        en: float,
        cmd: JointCommand,
        blob: Blob | None,
        hs: HandState,
        s: np.ndarray,
    ) -> None:
        """Progress and reachability: ``unreachable`` after stall_s without |e| improving by
        stall_px, or limit_frames with a joint limit cutting the solution far from the goal."""
        cfg, robot = self.cfg, self.robot
        if en < loop.best - cfg.stall_px:
            loop.best, loop.best_t = en, robot.time
        loop.limit_run = loop.limit_run + 1 if cmd.at_limit else 0
        if robot.time - loop.best_t > loop.stall_s:
            self._save_end(blob, hs, s)
            raise Outcome(
                "unreachable", f"servo made no progress for {loop.stall_s} s (|e| {en:.1f} px)"
            )
        if loop.limit_run >= cfg.limit_frames and en > 2 * cfg.converge_px:
            self._save_end(blob, hs, s)
            raise Outcome("unreachable", f"arm at its limits for {loop.limit_run} frames")

    def _save_end(self, blob: Blob | None, hs: HandState, s: np.ndarray) -> None:
        if self.perception.frame is not None:
            self.perception.save("servo_end", blob, hs, s)
