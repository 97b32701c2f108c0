"""One run of the model-based method: its phases, what the run derives once (`RunSetup`), the
state its parts share (`RunState`: written by the perception, the head task and the arm phases,
``perception.py``, ``head.py``, ``arm.py``; read by the loop, ``run.py``), and the per-task logs
the convergence times come from. Every field of a run is declared here."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from naograsp.control import convergence_time
from naograsp.control.limits import STOP, JointLimits
from naograsp.kinematics.model import NaoKinematics
from naograsp.methods.mbt import geometry as mt
from naograsp.methods.mbt.config import MbtConfig
from naograsp.perception.pose_source import PoseEstimate
from naograsp.robot.interface import HEAD_JOINTS, NaoRobot, arm_joints
from naograsp.robot.nao_model import max_velocities

PHASE_PREGRASP, PHASE_GRASP, PHASE_HOLD = "pregrasp", "grasp", "hold"
PHASE_CLOSE, PHASE_LIFT = "close", "lift"
SERVO_PHASES = (PHASE_PREGRASP, PHASE_GRASP, PHASE_HOLD)
HEAD = HEAD_JOINTS
ARM = arm_joints("R")
LIFT_LIMIT_MARGIN = 0.02  # rad: a lift joint is stopped this far inside its limit


# Trace columns of the arm tasks, per prefix: the error rows, the translation norm and the gain.
ARM_ROW_KEYS = {
    p: tuple(f"{p}_{c}" for c in ("ex", "ey", "ez", "eyaw", "norm_m", "lam"))
    for p in ("pre", "grasp")
}


class TaskLog:
    """Times and error norms of one task, from its start to its end (for convergence times)."""

    def __init__(self) -> None:
        self.t: list[float] = []
        self.norm: list[float] = []  # visibility: ‖(x, y)‖; arm: translation norm (m)
        self.ang: list[float] = []  # arm: |θu_z| (rad)

    @property
    def t_start(self) -> float | None:
        return self.t[0] if self.t else None

    def add(self, t: float, norm: float, ang: float = 0.0) -> None:
        self.t.append(t)
        self.norm.append(norm)
        self.ang.append(ang)

    def convergence(self, e_inf: float, e_inf_ang: float | None = None) -> float | None:
        """``control.convergence_time`` relative to the task start; with an angle criterion, the
        later of the two."""
        if not self.t:
            return None
        tc = convergence_time(self.t, self.norm, e_inf)
        if tc is not None and e_inf_ang is not None:
            ta = convergence_time(self.t, self.ang, e_inf_ang)
            tc = None if ta is None else max(tc, ta)
        return None if tc is None else tc - self.t[0]


class RunSetup:
    """What one run derives once from the config, the robot and the kinematics (read only)."""

    def __init__(self, cfg: MbtConfig, robot: NaoRobot, kin: NaoKinematics) -> None:
        self.cfg = cfg
        sv, gc = cfg.servo, cfg.grasp
        vmax = max_velocities()
        self.qmax_head = sv.velocity_limit_fraction * np.array([vmax[n] for n in HEAD])
        self.qmax_arm = sv.velocity_limit_fraction * np.array([vmax[n] for n in ARM])
        pos = {n: i for i, n in enumerate(robot.joint_names)}
        self.i_head = [pos[n] for n in HEAD]
        self.i_arm = [pos[n] for n in ARM]
        self.q_keys = [f"q_{n}" for n in HEAD + ARM]  # trace columns of the joint readings
        self.i_head_arm = np.array(self.i_head + self.i_arm)  # (their positions in a reading)
        self.cam_frame = f"{sv.camera}_optical_frame"
        self.intr = robot.intrinsics(sv.camera, sv.resolution)
        self.gMC = mt.control_offset(gc.grasp_point_in_gripper)
        self.Ad_Cg = self.gMC.inverse().action  # Ad(^CM_g), for the control-frame Jacobian
        self.pregrasp_yaw = math.radians(gc.pregrasp_yaw_offset_deg)
        self.e_inf = {
            PHASE_PREGRASP: (cfg.pregrasp.e_inf_m, math.radians(cfg.pregrasp.e_inf_deg)),
            PHASE_GRASP: (cfg.grasp_task.e_inf_m, math.radians(cfg.grasp_task.e_inf_deg)),
        }
        self.i_q_arm = i = kin.index(ARM)  # the arm's entries of the model configuration
        self.lift_limits = JointLimits(kin.lower[i], kin.upper[i], LIFT_LIMIT_MARGIN, STOP)


class RunState:
    """The state of one run (one trial) its parts share; which part writes a field is noted."""

    def __init__(self, cfg: MbtConfig) -> None:
        # --- the loop (run.py): the clock, this frame's readings
        self.t_start = 0.0
        self.steps = 0
        self.q = np.zeros(0)  # this frame's model configuration (encoders)
        self.img: np.ndarray | None = None  # this frame's image (None: not needed)
        self.declared: str | None = None  # a failure the method declares (any part)
        self.done = False  # the lift has ended (arm)
        self.logs = {k: TaskLog() for k in ("visibility", PHASE_PREGRASP, PHASE_GRASP)}
        self.saturated = {"head": 0, "arm": 0}
        # --- phases (arm): the phase, its start, the decisions' times
        self.phase = PHASE_PREGRASP
        self.phase_t0 = 0.0
        self.vis_logging = True  # until the hand starts closing (the cube is static until then)
        self.grasp_converged_t: float | None = None
        self.grasp_settled = False
        self.close_t0 = 0.0
        self.lift_t0: float | None = None  # trial start to lift start: the grasp time
        # --- perception (perception.py): confirmation by the image, coasting, the acting pose
        self.est: PoseEstimate | None = None  # this frame's estimate
        self.tMc = pin.SE3.Identity()  # the camera in the torso frame (encoders + kinematics)
        self.cMo = np.eye(4)  # the cube pose the tasks act on (camera frame)
        self.T_to = np.eye(4)  # last valid cube pose, torso frame
        self.lost_run = 0
        self.coast_frames = 0
        self.confirmed_once = False
        self.t_confirm: float | None = None
        self.t_last_confirmed = 0.0
        self.coast_s = 0.0  # current stretch without a confirmed pose (s)
        self.longest_coast = dict.fromkeys(SERVO_PHASES, 0.0)
        self.servo_frames = 0
        self.confirmed_frames = 0
        self.rejected = False  # the last frame's tracked pose was rejected by the gate
        self.confirmed_now = False  # this frame's pose was confirmed by the image
        self.coasting = False  # this frame acts on the last confirmed pose
        self.active = False  # the tasks act this frame
        self.confirm_cMo: np.ndarray | None = None
        self.lost_reason: str | None = None
        self.gated_frames = 0
        # --- the arm (arm.py): its frames this frame, its target, the grasp's geometry
        self.tMC = pin.SE3.Identity()  # the grasp control frame, torso frame
        self.J_C = np.zeros((6, len(ARM)))  # its Jacobian
        self.up_feet = np.array([0.0, 0.0, 1.0])  # the feet's normal, torso frame
        self.yaw_off = math.radians(cfg.grasp.yaw_offset_deg)
        self.x_ref: np.ndarray | None = None  # finger direction the target yaw stays closest to
        self.T_tD: np.ndarray | None = None  # current arm target (control frame), torso frame
        self.normal: np.ndarray | None = None
        self.lift_start: np.ndarray | None = None
        self.q_pregrasp: np.ndarray | None = None  # arm joints when the pre-grasp converged
        self.T_ref: np.ndarray | None = None  # cube pose (torso) when the pre-grasp converged
        self.reach_residual: float | None = None
        self.arm_hist: list[tuple[float, float]] = []
