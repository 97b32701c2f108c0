"""The virtual-thumb method's phases around the servo: start (head, hand, table plane), the
Cartesian moves of the hand (approach, exploratory moves and the estimate of the constant
interaction matrix, descent, lift) and closing the hand."""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from naograsp.control.features import ConstantInteractionFeature
from naograsp.control.law import clip_norm
from naograsp.control.linalg import norm
from naograsp.methods.virtual_thumb.arm import ARM, HandState, arm_velocities, orientation_error_deg
from naograsp.methods.virtual_thumb.base import _Outcome, _RunBase
from naograsp.methods.virtual_thumb.touch import TouchSensor
from naograsp.perception.table_plane import TablePlane
from naograsp.robot.interface import HEAD_JOINTS

HEAD = HEAD_JOINTS


class _Phases(_RunBase):
    """Start, moves, exploration, descent, closing and lift (the servo: ``servo.py``)."""

    def _start(self) -> None:
        """Head to the grasping view, hand open, settle; then the table plane (paper 000's
        parallel-planes estimate), averaged over the encoder readings of the last
        ``plane_samples`` control periods of the settling to reduce their noise."""
        cfg, robot = self.cfg, self.robot
        self.phase = "start"
        robot.set_angles(HEAD, np.array([cfg.head_yaw, cfg.head_pitch]), cfg.head_speed_fraction)
        robot.open_hand("R")
        n_settle = max(1, int(round(cfg.settle_s / self.dt)))
        qs = []
        for i in range(n_settle):
            self._wait()
            if i >= n_settle - max(1, cfg.plane_samples):  # one reading per control period
                qs.append(self.kin.full_configuration(robot.joint_names, robot.get_angles()))
        self.plane = TablePlane.from_encoders(self.kin, np.mean(qs, axis=0), self.ctx.table_height)
        self.feet_plane = self.plane  # paper 000's estimate, kept for the record
        hs = self._hand()
        blob = self._perceive()
        s, _, _ = self._virtual_thumb(hs)
        self._record(hs, s_u=s[0], s_v=s[1])
        self._video(blob, hs, s)
        if blob is None:
            # Confirm over a few frames before giving up (the arm may be passing in front).
            for _ in range(cfg.lost_frames - 1):
                self._wait()
                blob = self._perceive()
                if blob is not None:
                    break
            if blob is None:
                raise _Outcome("lost_target", "no blob in the start view")

    def _cartesian_move(
        self,
        target_plane: np.ndarray,
        height: float,
        timeout_s: float,
        pos_tol: float,
        speed_max: float,
        normal_speed_max: float,
        name: str,
        require: bool = True,
        stop_when_blocked: bool = False,
        touch: TouchSensor | None = None,
    ) -> HandState:
        """Move the thumb tip to in-plane coordinates ``target_plane`` (basis ``plane.basis``)
        and the grasp point to ``height`` above the table, in the grasping orientation; stop when
        blocked (``stop_when_blocked``), when ``touch`` senses a touch (the commanded and sensed
        angles part, ``touch.py``) or after ``timeout_s`` (``unreachable`` if ``require``)."""
        assert self.plane is not None
        cfg = self.cfg
        t_end = self.robot.time + timeout_s
        E = self.plane.basis
        history: list[tuple[float, float]] = []  # (time, distance to target)
        first = True
        while True:
            t0 = time.perf_counter()
            hs = self._hand()
            if touch is not None:
                if first:
                    touch.start(hs, self.plane)
                elif touch.touched(hs, self.plane):
                    self.robot.set_angles(ARM, hs.q_arm, 1.0)  # stop pushing, hold here
                    self.extra[f"{name}_touch_lag_m"] = touch.last_lag
                    return hs
                first = False
            dxy = np.asarray(target_plane) - E.T @ hs.thumb
            h_grasp = float(self.plane.height(hs.grasp))
            dh = height - h_grasp
            ori = orientation_error_deg(hs, self.plane)
            done = norm(dxy) < pos_tol and abs(dh) < pos_tol and ori < cfg.orientation_tol_deg
            self.timing["control"].append(time.perf_counter() - t0)
            if done:
                return hs
            dist = float(np.hypot(norm(dxy), dh))
            if stop_when_blocked and self._blocked(history, dist, t_end - timeout_s):
                # Blocked (palm or finger on the table or the cube): stop pushing, and bring the
                # command back to the measured arm angles so that it does not wind up.
                self.robot.set_angles(ARM, hs.q_arm, 1.0)
                self.extra[f"{name}_blocked_m"] = dist
                return hs
            if self.robot.time > t_end:
                if require:
                    raise _Outcome(
                        "unreachable",
                        f"{name}: hand not at target after {timeout_s} s "
                        f"(in-plane {norm(dxy) * 1e3:.1f} mm, height {dh * 1e3:.1f} mm,"
                        f" orientation {ori:.1f} deg)",
                    )
                return hs
            t0 = time.perf_counter()
            v = clip_norm(cfg.cart_gain * dxy, speed_max)
            cmd = arm_velocities(
                hs, self.plane, v, height, cfg, self.limits, self.dt, normal_speed_max
            )
            self.robot.set_velocities(ARM, cmd.qdot)
            self.timing["control"].append(time.perf_counter() - t0)
            if self.ctx.video_frame is not None:
                blob = self._perceive()
                s, _, _ = self._virtual_thumb(hs)
                self._video(blob, hs, s)
            self._record(hs, height_m=h_grasp, ori_deg=ori)
            self._wait()

    def _blocked(self, history: list[tuple[float, float]], dist: float, t_start: float) -> bool:
        """The hand got less than ``blocked_m`` closer to its target over the last ``blocked_s``
        of a move that started at ``t_start`` (``history``: the move's (time, distance))."""
        cfg, now = self.cfg, self.robot.time
        history.append((now, dist))
        while history and history[0][0] < now - cfg.blocked_s:
            history.pop(0)
        return now > t_start + cfg.blocked_s and history[0][1] - dist < cfg.blocked_m

    def _move_to_servo_height(self) -> None:
        """From SitReady, bring the grasp point to the servo height above the estimated table
        plane, straight along its normal, in the grasping orientation (encoders + kinematics +
        plane only)."""
        assert self.plane is not None
        self.phase = "approach"
        hs = self._hand()
        xy = self.plane.basis.T @ hs.thumb
        self._hs_servo = self._cartesian_move(
            xy,
            self.cfg.servo_height_m,
            self.cfg.move_timeout_s,
            self.cfg.position_tol_m,
            self.cfg.cart_speed_max,
            self.cfg.cart_speed_max,
            "approach",
        )

    def _explore(self) -> None:
        """Paper 000: "a constant interaction matrix, estimated by a few exploratory movements,
        observing the changes of s". Displacements of +/- explore_step along both in-plane axes;
        the displacements are measured (encoders) rather than assumed, and L is the least-squares
        fit ``ds = L dx`` over the centred samples (``ConstantInteractionFeature.estimate``)."""
        assert self.plane is not None
        cfg = self.cfg
        self.phase = "explore"
        E = self.plane.basis
        hs = self._hand()
        x0 = E.T @ hs.thumb
        d = cfg.explore_step_m
        X, S = [], []
        targets = [x0, x0 + [d, 0], x0 - [d, 0], x0, x0 + [0, d], x0 - [0, d], x0]
        for tgt in targets:
            hs = self._cartesian_move(
                tgt,
                cfg.servo_height_m,
                cfg.explore_timeout_s,
                cfg.explore_settle_tol_m,
                cfg.cart_speed_max,
                cfg.cart_speed_max,
                "explore",
                require=False,
            )
            s, _, _ = self._virtual_thumb(hs)
            X.append(E.T @ hs.thumb)
            S.append(s)
        est = ConstantInteractionFeature.estimate(np.array(X), np.array(S), rank_tol=1e-3 * d)
        if est is None:
            raise _Outcome("unreachable", "exploratory movements did not move the hand")
        self.feature, self.extra["explore_fit_rms_px"] = est

    def _descend(self) -> None:
        """Descend along the estimated table normal, the in-plane position held. With
        ``descend_to_touch`` (default): aim ``touch_probe_m`` below the grasp height and stop at
        the touch (``touch.py``: the hand's lowest part, the palm, is then on the table and the
        grasp point at the grasp height above the *true* table, whatever the feet-based plane's
        error); then back off by ``touch_backoff_m``. A touch more than ``cube_top_margin_m``
        above the grasp height is the hand landing on the cube: ``missed`` (nothing closes).
        Without it: paper 000's blind descent to ``grasp_height_m`` above the estimated plane,
        stopped early if the hand is blocked."""
        assert self.plane is not None
        cfg = self.cfg
        self.phase = "descend"
        hs = self._hand()
        xy = self.plane.basis.T @ hs.thumb
        if not cfg.descend_to_touch:
            hs = self._cartesian_move(
                xy,
                cfg.grasp_height_m,
                cfg.descend_timeout_s,
                cfg.descend_tol_m,
                cfg.cart_speed_max,
                cfg.descend_speed_max,
                "descend",
                require=False,
                stop_when_blocked=True,
            )
            self.extra["grasp_height_m"] = float(self.plane.height(hs.grasp))
            return
        touch = TouchSensor(self.kin, self.robot, cfg.touch_lag_m, cfg.touch_arm_m, cfg)
        hs = self._cartesian_move(
            xy,
            cfg.grasp_height_m - cfg.touch_probe_m,
            cfg.descend_timeout_s,
            cfg.descend_tol_m,
            cfg.cart_speed_max,
            cfg.descend_speed_max,
            "descend",
            require=False,
            touch=touch,
        )
        h_touch = float(self.plane.height(hs.grasp))
        self.extra["touched"] = touch.fired
        self.extra["touch_height_m"] = h_touch
        if touch.fired and h_touch > cfg.grasp_height_m + cfg.cube_top_margin_m:
            raise _Outcome(
                "missed",
                f"the hand touched down {h_touch * 1e3:.0f} mm above the plane: on the cube",
            )
        if touch.fired:
            # The palm rests on the table: the true table lies grasp_height_m below the grasp
            # point here. The plane keeps its normal and moves to pass through that point.
            shift = h_touch - cfg.grasp_height_m
            self.plane = TablePlane(self.plane.normal, self.plane.offset + shift)
            self.extra["touch_plane_shift_m"] = shift
            self._fit = self._fit_key = None  # the footprint fit was on the old plane
            height = cfg.grasp_height_m + cfg.touch_backoff_m
            if cfg.reservo_at_touch:
                self._servo_again(height)
            else:
                self._cartesian_move(
                    self.plane.basis.T @ self._hand().thumb,
                    height,
                    cfg.explore_timeout_s,
                    cfg.explore_settle_tol_m,
                    cfg.cart_speed_max,
                    cfg.descend_speed_max,
                    "backoff",
                    require=False,
                )
        hs = self._hand()
        self.extra["grasp_height_m"] = float(self.plane.height(hs.grasp))

    def _servo_again(self, height: float) -> None:
        """Paper 000's servo once more, in the plane corrected by the touch and ``height`` above
        it, where the image allows: the hand now hides much of the cube, so a lost blob or a
        servo that makes no progress ends it where it is (recorded, not a failure)."""
        saved = self.cfg
        self.cfg = dataclasses.replace(
            saved, lost_frames=saved.reservo_lost_frames, stall_s=saved.reservo_stall_s
        )
        try:
            self._servo(height, phase="reservo")
            self.extra["reservo"] = "converged"
        except _Outcome as o:
            if o.outcome == "timeout":
                raise
            self.extra["reservo"] = o.outcome
        finally:
            self.cfg = saved
        self.robot.set_velocities(ARM, np.zeros(len(ARM)))

    def _close(self) -> None:
        """Close the hand (1.2 s) and read its encoder: a hand that closes further than
        ``empty_hand_max`` holds nothing (``missed``, the method's own outcome; a real Nao's
        `RHand` sensor tells the same, ``check_hand``)."""
        self.phase = "close"
        self.robot.set_velocities(ARM, np.zeros(len(ARM)))
        self.robot.close_hand("R")
        for _ in range(max(1, int(round(self.cfg.close_s / self.dt)))):
            hs = self._hand()
            self._record(hs, hand=float(self.robot.hand_opening("R")))
            if self.ctx.video_frame is not None:
                blob = self._perceive()
                s, _, _ = self._virtual_thumb(hs)
                self._video(blob, hs, s)
            self._wait()
        opening = float(self.robot.hand_opening("R"))
        self.extra["hand_closed_at"] = opening
        if self.cfg.check_hand and opening < self.cfg.empty_hand_max:
            raise _Outcome(
                "missed", f"the hand closed to {opening:.2f} (< {self.cfg.empty_hand_max}): empty"
            )

    def _lift(self) -> None:
        assert self.plane is not None
        cfg = self.cfg
        self.phase = "lift"
        self.extra["grasp_time_s"] = self.robot.time  # time to grasp: trial start to lift start
        hs = self._hand()
        xy = self.plane.basis.T @ hs.thumb
        h = float(self.plane.height(hs.grasp)) + cfg.lift_m
        self._cartesian_move(
            xy,
            h,
            cfg.lift_timeout_s,
            cfg.position_tol_m,
            cfg.cart_speed_max,
            cfg.lift_speed_max,
            "lift",
            require=False,
        )
