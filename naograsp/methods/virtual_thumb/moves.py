"""The virtual-thumb arm's Cartesian moves: the thumb tip to an in-plane target and the grasp
point to a height above the estimated table, in the grasping orientation, through the arm's
solver (``arm.arm_velocities``); stopped at the target, when blocked, at a touch (``touch.py``)
or at a timeout. The approach, the exploratory moves, the descent and the lift are such moves."""

from __future__ import annotations

import time

import numpy as np

from naograsp.control.law import clip_norm
from naograsp.control.linalg import norm
from naograsp.methods.virtual_thumb.arm import ARM, HandState, arm_velocities, orientation_error_deg
from naograsp.methods.virtual_thumb.perception import Perception
from naograsp.methods.virtual_thumb.state import Outcome, RunSetup, RunState
from naograsp.methods.virtual_thumb.touch import TouchSensor
from naograsp.robot.interface import NaoRobot


class CartesianMoves:
    """The hand's moves in the plane of the run state (``RunState.plane``); each writes its
    trace rows and, where it stops early, the record's ``<name>_*`` field."""

    def __init__(
        self, setup: RunSetup, st: RunState, robot: NaoRobot, perception: Perception
    ) -> None:
        self.setup, self.st, self.robot, self.perception = setup, st, robot, perception
        self.cfg = setup.cfg

    def move(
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
        plane = self.st.plane
        assert plane is not None
        cfg, robot, sense, timing = self.cfg, self.robot, self.perception, self.st.timing
        t_end = robot.time + timeout_s
        E = plane.basis
        history: list[tuple[float, float]] = []  # (time, distance to target)
        first = True
        while True:
            t0 = time.perf_counter()
            hs = sense.hand()
            if touch is not None and self._touched(touch, hs, first, name):
                return hs
            first = False
            dxy = np.asarray(target_plane) - E.T @ hs.thumb
            h_grasp = float(plane.height(hs.grasp))
            dh = height - h_grasp
            ori = orientation_error_deg(hs, plane)
            done = norm(dxy) < pos_tol and abs(dh) < pos_tol and ori < cfg.orientation_tol_deg
            timing["control"].append(time.perf_counter() - t0)
            if done:
                return hs
            dist = float(np.hypot(norm(dxy), dh))
            if stop_when_blocked and self._blocked(history, dist, t_end - timeout_s):
                # Blocked (palm or finger on the table or the cube): stop pushing, and bring the
                # command back to the measured arm angles so that it does not wind up.
                robot.set_angles(ARM, hs.q_arm, 1.0)
                self.st.extra[f"{name}_blocked_m"] = dist
                return hs
            if robot.time > t_end:
                if require:
                    raise Outcome("unreachable", _not_there(name, timeout_s, dxy, dh, ori))
                return hs
            t0 = time.perf_counter()
            v = clip_norm(cfg.cart_gain * dxy, speed_max)
            cmd = arm_velocities(
                hs, plane, v, height, cfg, self.setup.limits, self.setup.dt, normal_speed_max
            )
            robot.set_velocities(ARM, cmd.qdot)
            timing["control"].append(time.perf_counter() - t0)
            sense.video_frame(hs)
            sense.record(hs, height_m=h_grasp, ori_deg=ori)
            sense.wait()

    def _touched(self, touch: TouchSensor, hs: HandState, first: bool, name: str) -> bool:
        """``touch`` started on the move's first reading, then asked; a touch stops the arm
        where it is (its command back to the measured angles)."""
        plane = self.st.plane
        assert plane is not None
        if first:
            touch.start(hs, plane)
            return False
        if touch.touched(hs, plane):
            self.robot.set_angles(ARM, hs.q_arm, 1.0)  # stop pushing, hold here
            self.st.extra[f"{name}_touch_lag_m"] = touch.last_lag
            return True
        return False

    def _blocked(self, history: list[tuple[float, float]], dist: float, t_start: float) -> bool:
        """The hand got less than ``blocked_m`` closer to its target over the last ``blocked_s``
        of a move that started at ``t_start`` (``history``: the move's (time, distance))."""
        cfg, now = self.cfg, self.robot.time
        history.append((now, dist))
        while history and history[0][0] < now - cfg.blocked_s:
            history.pop(0)
        return now > t_start + cfg.blocked_s and history[0][1] - dist < cfg.blocked_m


def _not_there(name: str, timeout_s: float, dxy: np.ndarray, dh: float, ori: float) -> str:
    return (
        f"{name}: hand not at target after {timeout_s} s "
        f"(in-plane {norm(dxy) * 1e3:.1f} mm, height {dh * 1e3:.1f} mm,"
        f" orientation {ori:.1f} deg)"
    )
