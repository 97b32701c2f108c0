"""The virtual-thumb method's grasp after the servo: the descent (to the touch, which corrects
the table plane, or paper 000's blind descent), the servo again at the touch height, closing the
hand with the check of its encoder, and the lift."""

from __future__ import annotations

import numpy as np

from naograsp.kinematics.model import NaoKinematics
from naograsp.methods.virtual_thumb.arm import ARM
from naograsp.methods.virtual_thumb.moves import CartesianMoves
from naograsp.methods.virtual_thumb.perception import Perception
from naograsp.methods.virtual_thumb.servo import Servo
from naograsp.methods.virtual_thumb.state import Outcome, RunSetup, RunState
from naograsp.methods.virtual_thumb.touch import TouchSensor
from naograsp.perception.table_plane import TablePlane
from naograsp.robot.interface import NaoRobot


class GraspPhases:
    """Descent, re-servo, closing and lift; the descent writes the run state's plane (moved by
    the touch)."""

    def __init__(
        self,
        setup: RunSetup,
        st: RunState,
        robot: NaoRobot,
        kin: NaoKinematics,
        perception: Perception,
        moves: CartesianMoves,
        servo: Servo,
    ) -> None:
        self.setup, self.st, self.robot, self.kin = setup, st, robot, kin
        self.perception, self.moves, self.servo = perception, moves, servo
        self.cfg = setup.cfg

    def descend(self) -> None:
        """Descend along the estimated table normal, the in-plane position held. With
        ``descend_to_touch`` (default): aim ``touch_probe_m`` below the grasp height and stop at
        the touch (``touch.py``: the hand's lowest part, the palm, is then on the table and the
        grasp point at the grasp height above the *true* table, whatever the feet-based plane's
        error); then back off by ``touch_backoff_m``. A touch more than ``cube_top_margin_m``
        above the grasp height is the hand landing on the cube: ``missed`` (nothing closes).
        Without it: paper 000's blind descent to ``grasp_height_m`` above the estimated plane,
        stopped early if the hand is blocked."""
        st, cfg = self.st, self.cfg
        assert st.plane is not None
        st.phase = "descend"
        hs = self.perception.hand()
        xy = st.plane.basis.T @ hs.thumb
        if not cfg.descend_to_touch:
            hs = self.moves.move(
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
            st.extra["grasp_height_m"] = float(st.plane.height(hs.grasp))
            return
        touch = TouchSensor(self.kin, self.robot, cfg.touch_lag_m, cfg.touch_arm_m, cfg)
        hs = self.moves.move(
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
        h_touch = float(st.plane.height(hs.grasp))
        st.extra["touched"] = touch.fired
        st.extra["touch_height_m"] = h_touch
        if touch.fired and h_touch > cfg.grasp_height_m + cfg.cube_top_margin_m:
            raise Outcome(
                "missed",
                f"the hand touched down {h_touch * 1e3:.0f} mm above the plane: on the cube",
            )
        if touch.fired:
            self._after_touch(h_touch)
        hs = self.perception.hand()
        st.extra["grasp_height_m"] = float(st.plane.height(hs.grasp))

    def _after_touch(self, h_touch: float) -> None:
        """The palm rests on the table: the true table lies grasp_height_m below the grasp point
        here. The plane keeps its normal and moves to pass through that point; then the servo
        again at the touch height (``reservo_at_touch``) or a back-off by ``touch_backoff_m``."""
        st, cfg = self.st, self.cfg
        assert st.plane is not None
        shift = h_touch - cfg.grasp_height_m
        st.plane = TablePlane(st.plane.normal, st.plane.offset + shift)
        st.extra["touch_plane_shift_m"] = shift
        self.servo.forget_footprint()  # the footprint fit was on the old plane
        height = cfg.grasp_height_m + cfg.touch_backoff_m
        if cfg.reservo_at_touch:
            self._servo_again(height)
        else:
            self.moves.move(
                st.plane.basis.T @ self.perception.hand().thumb,
                height,
                cfg.explore_timeout_s,
                cfg.explore_settle_tol_m,
                cfg.cart_speed_max,
                cfg.descend_speed_max,
                "backoff",
                require=False,
            )

    def _servo_again(self, height: float) -> None:
        """Paper 000's servo once more, in the plane corrected by the touch and ``height`` above
        it, where the image allows: the hand now hides much of the cube, so a lost blob
        (``reservo_lost_frames``) or a servo that makes no progress (``reservo_stall_s``) ends it
        where it is (recorded, not a failure)."""
        cfg = self.cfg
        try:
            self.servo.run(
                height,
                phase="reservo",
                lost_frames=cfg.reservo_lost_frames,
                stall_s=cfg.reservo_stall_s,
            )
            self.st.extra["reservo"] = "converged"
        except Outcome as o:
            if o.outcome == "timeout":
                raise
            self.st.extra["reservo"] = o.outcome
        self.robot.set_velocities(ARM, np.zeros(len(ARM)))

    def close(self) -> None:
        """Close the hand (1.2 s) and read its encoder: a hand that closes further than
        ``empty_hand_max`` holds nothing (``missed``, the method's own outcome; a real Nao's
        `RHand` sensor tells the same, ``check_hand``)."""
        cfg, robot = self.cfg, self.robot
        self.st.phase = "close"
        robot.set_velocities(ARM, np.zeros(len(ARM)))
        robot.close_hand("R")
        self._while_the_hand_moves()
        opening = float(robot.hand_opening("R"))
        self.st.extra["hand_closed_at"] = opening
        if cfg.check_hand and opening < cfg.empty_hand_max:
            raise Outcome(
                "missed", f"the hand closed to {opening:.2f} (< {cfg.empty_hand_max}): empty"
            )

    def _while_the_hand_moves(self) -> None:
        """The arm still for ``close_s`` while the hand closes or opens, each frame recorded with
        the hand's encoder."""
        robot, sense = self.robot, self.perception
        for _ in range(max(1, int(round(self.cfg.close_s / self.setup.dt)))):
            hs = sense.hand()
            sense.record(hs, hand=float(robot.hand_opening("R")))
            sense.video_frame(hs)
            sense.wait()

    def dropped(self) -> bool:
        """After the lift (with ``retries``): the ``RHand`` encoder again, as after the close. A
        cube that slipped out lets the hand close (below ``empty_hand_max``)."""
        opening = float(self.robot.hand_opening("R"))
        self.st.extra.setdefault("hand_after_lift", []).append(opening)
        return self.cfg.check_hand and opening < self.cfg.empty_hand_max

    def retreat(self) -> None:
        """After a ``missed`` attempt (``retries``): open the hand and rise to the servo height,
        the in-plane position held, and take the feet's plane back (a touch before a miss may
        have been on the cube's edge, which moves the plane up: the next descent's touch measures
        it again), for the servo to find the cube again."""
        st, cfg, robot, sense = self.st, self.cfg, self.robot, self.perception
        assert st.plane is not None and st.feet_plane is not None
        st.phase = "retreat"
        st.plane = st.feet_plane
        robot.set_velocities(ARM, np.zeros(len(ARM)))
        robot.open_hand("R")
        self._while_the_hand_moves()
        self.moves.move(
            st.plane.basis.T @ sense.hand().thumb,
            cfg.servo_height_m,
            cfg.move_timeout_s,
            cfg.position_tol_m,
            cfg.cart_speed_max,
            cfg.lift_speed_max,
            "retreat",
            require=False,
        )
        self.servo.forget_footprint()
        st.sstar = None  # the next servo's goal comes from a new image

    def lift(self) -> None:
        """Lift the grasp point ``lift_m`` along the normal, the in-plane position held."""
        st, cfg = self.st, self.cfg
        assert st.plane is not None
        st.phase = "lift"
        st.extra["grasp_time_s"] = self.robot.time  # time to grasp: trial start to lift start
        hs = self.perception.hand()
        xy = st.plane.basis.T @ hs.thumb
        h = float(st.plane.height(hs.grasp)) + cfg.lift_m
        self.moves.move(
            xy,
            h,
            cfg.lift_timeout_s,
            cfg.position_tol_m,
            cfg.cart_speed_max,
            cfg.lift_speed_max,
            "lift",
            require=False,
        )
