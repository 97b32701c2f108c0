"""The virtual-thumb method's phases before the servo: start (head, hand, table plane: paper
000's "parallel planes recovered from joint sensor readings"), the approach to the servo height
and the exploratory moves that estimate the constant interaction matrix."""

from __future__ import annotations

import numpy as np

from naograsp.control.features import ConstantInteractionFeature
from naograsp.kinematics.model import NaoKinematics
from naograsp.methods.base import MethodContext
from naograsp.methods.virtual_thumb.moves import CartesianMoves
from naograsp.methods.virtual_thumb.perception import Perception
from naograsp.methods.virtual_thumb.state import Outcome, RunSetup, RunState
from naograsp.perception.table_plane import TablePlane
from naograsp.robot.interface import HEAD_JOINTS, NaoRobot

HEAD = HEAD_JOINTS


class StartPhases:
    """Start, approach and exploration; they write the run state's plane and feature."""

    def __init__(
        self,
        setup: RunSetup,
        st: RunState,
        robot: NaoRobot,
        kin: NaoKinematics,
        ctx: MethodContext,
        perception: Perception,
        moves: CartesianMoves,
    ) -> None:
        self.setup, self.st, self.robot, self.kin, self.ctx = setup, st, robot, kin, ctx
        self.perception, self.moves = perception, moves
        self.cfg = setup.cfg

    def start(self) -> None:
        """Head to the grasping view, hand open, settle; then the table plane (paper 000's
        parallel-planes estimate), averaged over the encoder readings of the last
        ``plane_samples`` control periods of the settling to reduce their noise."""
        cfg, robot, st, sense = self.cfg, self.robot, self.st, self.perception
        st.phase = "start"
        robot.set_angles(HEAD, np.array([cfg.head_yaw, cfg.head_pitch]), cfg.head_speed_fraction)
        robot.open_hand("R")
        n_settle = max(1, int(round(cfg.settle_s / self.setup.dt)))
        qs = []
        for i in range(n_settle):
            sense.wait()
            if i >= n_settle - max(1, cfg.plane_samples):  # one reading per control period
                qs.append(self.kin.full_configuration(robot.joint_names, robot.get_angles()))
        st.plane = TablePlane.from_encoders(self.kin, np.mean(qs, axis=0), self.ctx.table_height)
        st.feet_plane = st.plane  # paper 000's estimate, kept for the record
        hs = sense.hand()
        blob = sense.perceive()
        s, _, _ = sense.virtual_thumb(hs)
        sense.record(hs, s_u=s[0], s_v=s[1])
        sense.video(blob, hs, s)
        if blob is None:
            # Confirm over a few frames before giving up (the arm may be passing in front).
            for _ in range(cfg.lost_frames - 1):
                sense.wait()
                blob = sense.perceive()
                if blob is not None:
                    break
            if blob is None:
                raise Outcome("lost_target", "no blob in the start view")

    def approach(self) -> None:
        """From SitReady, bring the grasp point to the servo height above the estimated table
        plane, straight along its normal, in the grasping orientation (encoders + kinematics +
        plane only)."""
        assert self.st.plane is not None
        cfg = self.cfg
        self.st.phase = "approach"
        hs = self.perception.hand()
        xy = self.st.plane.basis.T @ hs.thumb
        self.moves.move(
            xy,
            cfg.servo_height_m,
            cfg.move_timeout_s,
            cfg.position_tol_m,
            cfg.cart_speed_max,
            cfg.cart_speed_max,
            "approach",
        )

    def explore(self) -> None:
        """Paper 000: "a constant interaction matrix, estimated by a few exploratory movements,
        observing the changes of s". Displacements of +/- explore_step along both in-plane axes;
        the displacements are measured (encoders) rather than assumed, and L is the least-squares
        fit ``ds = L dx`` over the centred samples (``ConstantInteractionFeature.estimate``)."""
        st = self.st
        assert st.plane is not None
        cfg = self.cfg
        st.phase = "explore"
        E = st.plane.basis
        hs = self.perception.hand()
        x0 = E.T @ hs.thumb
        d = cfg.explore_step_m
        X, S = [], []
        targets = [x0, x0 + [d, 0], x0 - [d, 0], x0, x0 + [0, d], x0 - [0, d], x0]
        for tgt in targets:
            hs = self.moves.move(
                tgt,
                cfg.servo_height_m,
                cfg.explore_timeout_s,
                cfg.explore_settle_tol_m,
                cfg.cart_speed_max,
                cfg.cart_speed_max,
                "explore",
                require=False,
            )
            s, _, _ = self.perception.virtual_thumb(hs)
            X.append(E.T @ hs.thumb)
            S.append(s)
        est = ConstantInteractionFeature.estimate(np.array(X), np.array(S), rank_tol=1e-3 * d)
        if est is None:
            raise Outcome("unreachable", "exploratory movements did not move the hand")
        st.feature, st.extra["explore_fit_rms_px"] = est
