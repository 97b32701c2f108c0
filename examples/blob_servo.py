"""A controller of your own, beside the papers' two: a plain proportional image-space servo on the
blob (a baseline neither paper has).

Use it without installing anything, from the checkout's root directory:

    naograsp trial --method examples.blob_servo:BlobServo
    naograsp compare-methods --methods virtual-thumb,mbt,examples.blob_servo:BlobServo \\
        --positions 10 --out runs/cmp

or register it under a short name in your package's pyproject.toml:

    [project.entry-points."naograsp.methods"]
    blob-servo = "examples.blob_servo:BlobServo"

Its config section is ``[methods."examples.blob_servo:BlobServo"]`` (or ``[methods.blob-servo]``
when registered), validated by ``BlobServoConfig``; e.g. ``gain = 2.0``.

What it does, with the robot interface only (encoders, images, joint commands):

1. head to the grasping view, hand open; the table plane from the feet's encoders (paper 000's
   parallel-plane estimate, ``TablePlane.from_encoders``);
2. the grasp point to ``servo_height_m`` above the plane, hand level;
3. servo: s* = the centre of the bottom line of the blob's bounding box (the image of the cube's
   footprint point nearest the camera: the part of the cube the hand does not cover, and not cut
   by the image border); s = the image of the table point ``footprint_factor`` x cube size nearer
   the camera than the point below the grasp point (from the encoders and the kinematic model),
   so that s = s* puts the grasp point over the cube's middle (0.5 for a face seen square on,
   0.707 corner on; 0.65 as in the virtual-thumb method's "ray" goal model); ``v = -gain J^-1 (s - s*)`` in the
   table-parallel plane, J = ds/dx from the camera model at every frame (no exploratory moves, no
   fitted cube model: that is the baseline);
4. ||s - s*|| < converge_px for converge_frames frames: descend to the grasp height, close, lift.

The arm's Cartesian moves use the virtual-thumb method's level-hand weighted least-squares
controller (``arm_velocities``), a building block any controller may reuse.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from naograsp.kinematics.model import NaoKinematics
from naograsp.methods.base import MethodContext, MethodResult
from naograsp.methods.virtual_thumb import (
    CameraView,
    VirtualThumbConfig,
    arm_limits,
    arm_velocities,
    hand_state,
)
from naograsp.perception.blob import BlobDetector
from naograsp.perception.table_plane import TablePlane
from naograsp.robot.interface import NaoRobot, arm_joints

ARM = arm_joints("R")
HEAD = ("HeadYaw", "HeadPitch")


class BlobServoConfig(BaseModel):
    """Every parameter of the baseline (SI units, pixels of the 320x240 image)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    head_yaw: float = Field(-0.30, ge=-2.08, le=2.08)  # the virtual-thumb method's grasping view
    head_pitch: float = Field(0.50, ge=-0.67, le=0.51)
    settle_s: float = Field(1.0, ge=0.0, le=5.0)
    gain: float = Field(1.0, gt=0.0, le=10.0)  # 1/s, proportional gain of the image servo
    speed_max_m_s: float = Field(0.03, gt=0.0, le=0.1)  # hand speed cap in the table plane
    footprint_factor: float = Field(0.65, ge=0.0, le=1.0)  # see the module docstring, step 3
    converge_px: float = Field(3.0, gt=0.0)
    converge_frames: int = Field(5, ge=1)
    lost_frames: int = Field(10, ge=1)  # no blob this many frames in a row: lost_target
    servo_timeout_s: float = Field(20.0, gt=0.0)  # not converged by then: unreachable
    servo_height_m: float = Field(0.065, gt=0.03, le=0.15)  # grasp point above the plane
    grasp_height_m: float = Field(0.022, ge=0.0, le=0.05)
    lift_m: float = Field(0.05, gt=0.0, le=0.1)
    move_timeout_s: float = Field(6.0, gt=0.0)
    close_s: float = Field(1.2, gt=0.0)


class _Declared(Exception):
    def __init__(self, outcome: str, reason: str) -> None:
        super().__init__(reason)
        self.outcome, self.reason = outcome, reason


class BlobServo:
    """``run(robot, kin, ctx) -> MethodResult``: the whole method protocol."""

    name = "blob-servo"
    config_model = BlobServoConfig  # the registry validates the config section with it
    trial_options = frozenset({"oracle"})  # honours --perception oracle; no --gain law

    def __init__(self, config: BlobServoConfig | None = None) -> None:
        self.config = config or BlobServoConfig()
        self.arm = VirtualThumbConfig()  # gains and limits of the reused arm controller

    def run(self, robot: NaoRobot, kin: NaoKinematics, ctx: MethodContext) -> MethodResult:
        self.robot, self.kin, self.ctx = robot, kin, ctx
        self.phase, self.extra = "start", {}
        i = kin.index(ARM)
        self.limits = arm_limits(self.arm, kin.lower[i], kin.upper[i])
        self.K = robot.intrinsics("CameraBottom", "320x240")
        self.detector = BlobDetector()
        try:
            self._grasp()
            outcome = None
        except _Declared as d:
            outcome, self.extra["reason"] = d.outcome, d.reason
        return MethodResult(outcome, self.extra.get("servo_converged_s"), None, self.extra)

    # -- helpers ------------------------------------------------------------------------------
    def _wait(self) -> None:
        self.robot.wait_cycle()
        if self.robot.time > self.ctx.sim_time_budget_s:
            raise _Declared("timeout", f"sim time budget {self.ctx.sim_time_budget_s} s exceeded")

    def _hand(self):
        q = self.kin.full_configuration(self.robot.joint_names, self.robot.get_angles())
        return hand_state(self.kin, q, self.arm)

    def _blob(self):
        img = self.robot.get_image("CameraBottom", "320x240")
        if self.ctx.perception == "oracle":  # labelled ground truth: the true cube's box
            from naograsp.methods.virtual_thumb import blob_from_oracle

            b = blob_from_oracle(self.ctx.oracle_cube_in_camera(), self.K, self.ctx.cube_size)
        else:
            b = self.detector.detect(img)
        return None if b is None else b.bottom_centre

    def _move(self, xy, height: float, timeout_s: float, speed: float, require: bool) -> None:
        """Thumb tip to in-plane coordinates ``xy``, grasp point to ``height``, hand level."""
        t_end = self.robot.time + timeout_s
        E = self.plane.basis
        while True:
            hs = self._hand()
            d = np.asarray(xy) - E.T @ hs.thumb
            dh = height - float(self.plane.height(hs.grasp))
            self.ctx.trace.add(t=self.robot.time, phase=self.phase, height_err_m=dh)
            if np.hypot(np.linalg.norm(d), dh) < 0.003:
                return
            if self.robot.time > t_end:
                if require:
                    raise _Declared("unreachable", f"{self.phase}: hand not there in {timeout_s} s")
                return
            v = self.arm.cart_gain * d
            if np.linalg.norm(v) > speed:
                v *= speed / np.linalg.norm(v)
            cmd = arm_velocities(hs, self.plane, v, height, self.arm, self.limits, 0.05, speed)
            self.robot.set_velocities(ARM, cmd.qdot)
            self._wait()

    # -- the method ---------------------------------------------------------------------------
    def _grasp(self) -> None:
        c, robot = self.config, self.robot
        robot.set_angles(HEAD, np.array([c.head_yaw, c.head_pitch]), 0.15)
        robot.open_hand("R")
        for _ in range(max(1, round(c.settle_s / robot.control_period))):
            self._wait()
        q = self.kin.full_configuration(robot.joint_names, robot.get_angles())
        self.plane = TablePlane.from_encoders(self.kin, q, self.ctx.table_height)
        self.extra["table_normal_torso"] = [float(v) for v in self.plane.normal]

        self.phase = "approach"
        E = self.plane.basis
        xy = E.T @ self._hand().thumb
        self._move(xy, c.servo_height_m, c.move_timeout_s, c.speed_max_m_s, require=True)

        self.phase = "servo"
        t0, lost, below = robot.time, 0, 0
        while below < c.converge_frames:
            hs = self._hand()
            goal = self._blob()
            lost = 0 if goal is not None else lost + 1
            if lost >= c.lost_frames:
                raise _Declared("lost_target", f"no blob for {lost} frames")
            if robot.time - t0 > c.servo_timeout_s:
                raise _Declared("unreachable", f"servo not converged in {c.servo_timeout_s} s")
            v = np.zeros(2)
            if goal is not None:
                view = CameraView(hs.T_cam, self.K)
                # the table point below the grasp point, moved towards the camera
                G = self.plane.project(hs.grasp)
                d = G - self.plane.project(hs.T_cam[:3, 3])
                P = G - c.footprint_factor * self.ctx.cube_size * d / np.linalg.norm(d)
                s = view.project(P)
                J = np.column_stack([(view.project(P + 1e-3 * E[:, k]) - s) / 1e-3 for k in (0, 1)])
                e = s - goal
                below = below + 1 if np.linalg.norm(e) < c.converge_px else 0
                v = -c.gain * np.linalg.solve(J, e)
                if np.linalg.norm(v) > c.speed_max_m_s:
                    v *= c.speed_max_m_s / np.linalg.norm(v)
                self.ctx.trace.add(t=robot.time, phase="servo", e_u=e[0], e_v=e[1])
            cmd = arm_velocities(hs, self.plane, v, c.servo_height_m, self.arm, self.limits, 0.05)
            robot.set_velocities(ARM, cmd.qdot)
            self._wait()
        self.extra["servo_converged_s"] = robot.time - t0

        self.phase = "descend"
        xy = E.T @ self._hand().thumb
        self._move(xy, c.grasp_height_m, c.move_timeout_s, 0.02, require=False)
        self.phase = "close"
        robot.set_velocities(ARM, np.zeros(len(ARM)))
        robot.close_hand("R")
        for _ in range(max(1, round(c.close_s / robot.control_period))):
            self._wait()
        self.phase = "lift"
        self.extra["grasp_time_s"] = robot.time  # the common "time to grasp": start to lift
        hs = self._hand()
        h = float(self.plane.height(hs.grasp)) + c.lift_m
        self._move(E.T @ hs.thumb, h, 3.0, 0.03, require=False)
