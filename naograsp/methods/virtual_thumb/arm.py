"""Paper 000's arm: the right hand's state at one encoder reading and the arm's tasks (thumb
velocity in the table-parallel plane, grasp-point height, grasping orientation), solved by the
one joint-limited weighted solver of ``control.solve``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from naograsp.control.limits import HOLD, JointLimits
from naograsp.control.linalg import skew3
from naograsp.control.solve import JointCommand, solve_joint_velocities
from naograsp.control.task import TaskRows, level_axis_task
from naograsp.kinematics.model import NaoKinematics
from naograsp.methods.virtual_thumb.config import VirtualThumbConfig
from naograsp.perception.table_plane import TablePlane
from naograsp.robot.interface import arm_joints

ARM = arm_joints("R")
GRIPPER_FRAME = "r_gripper"
CAMERA_FRAME = "CameraBottom_optical_frame"


@dataclass
class HandState:
    """Right-hand quantities at one encoder reading (torso frame)."""

    q: np.ndarray  # full model configuration
    thumb: np.ndarray  # thumb tip
    grasp: np.ndarray  # grasp point
    R: np.ndarray  # r_gripper orientation (wrist axes as columns)
    J_thumb: np.ndarray  # 3x5 linear Jacobian of the thumb tip
    J_grasp: np.ndarray  # 3x5 linear Jacobian of the grasp point
    J_w: np.ndarray  # 3x5 angular Jacobian
    q_arm: np.ndarray
    T_cam: np.ndarray  # bottom camera's optical frame


def hand_state(kin: NaoKinematics, q: np.ndarray, cfg: VirtualThumbConfig) -> HandState:
    """Forward kinematics and point Jacobians of the thumb tip and the grasp point."""
    kin.update(q)
    Tg = kin.pose(GRIPPER_FRAME)
    Jg = kin.jacobian(GRIPPER_FRAME, ARM, local=False)  # torso axes, at the frame origin
    Tt = kin.pose(cfg.thumb_frame)
    Jt = kin.jacobian(cfg.thumb_frame, ARM, local=False)
    grasp = Tg[:3, :3] @ np.asarray(cfg.grasp_point) + Tg[:3, 3]
    J_grasp = Jg[:3] - skew3(grasp - Tg[:3, 3]) @ Jg[3:]
    return HandState(
        q=q.copy(),
        thumb=Tt[:3, 3].copy(),
        grasp=grasp,
        R=Tg[:3, :3].copy(),
        J_thumb=Jt[:3].copy(),
        J_grasp=J_grasp,
        J_w=Jg[3:].copy(),
        q_arm=q[kin.index(ARM)],  # fancy indexing: already a copy
        T_cam=kin.pose(CAMERA_FRAME),  # pose() returns a fresh array
    )


def arm_limits(cfg: VirtualThumbConfig, lower: np.ndarray, upper: np.ndarray) -> JointLimits:
    """The arm's joint limits: held ``joint_limit_margin`` inside ``lower``/``upper`` (the
    "hold" policy: a joint that would pass its limit within one period is held at the margin,
    the others re-solved) and the speed limit ``joint_speed_max``."""
    return JointLimits(lower, upper, cfg.joint_limit_margin, HOLD, cfg.joint_speed_max)


def arm_tasks(
    hs: HandState,
    plane: TablePlane,
    v_plane: np.ndarray,
    height_target: float,
    cfg: VirtualThumbConfig,
    v_normal_max: float | None = None,
) -> list[TaskRows]:
    """The arm's rows: the thumb's velocity ``v_plane`` (2D, in the table-parallel plane's basis),
    the grasp point's height regulated to ``height_target`` along the table normal (gain
    ``height_gain``, speed capped at ``v_normal_max``, default ``cart_speed_max``), and the
    grasping orientation (``control.task.level_axis_task``: wrist z . n = 0 holds the fingers and
    the thumb side by side, weight ``wrist_z_weight``; x . n = 0, softer, keeps the fingers
    pointing level, ``wrist_x_weight``; both in metres through ``orientation_length_m``)."""
    n = plane.normal
    R = hs.R
    h = float(hs.grasp @ n) - plane.offset  # plane.height(hs.grasp)
    vn = cfg.height_gain * (height_target - h)
    vmax = cfg.cart_speed_max if v_normal_max is None else v_normal_max
    vn = float(min(max(vn, -vmax), vmax))
    L, k = cfg.orientation_length_m, cfg.orientation_gain
    z, _ = level_axis_task(R[:, 2], n, hs.J_w, k, scale=L, weight=cfg.wrist_z_weight)
    x, _ = level_axis_task(R[:, 0], n, hs.J_w, k, scale=L, weight=cfg.wrist_x_weight)
    return [
        TaskRows(plane.basis.T @ hs.J_thumb, np.asarray(v_plane, dtype=float)),
        TaskRows((n @ hs.J_grasp).reshape(1, -1), np.array([vn])),
        z,
        x,
    ]


def arm_velocities(
    hs: HandState,
    plane: TablePlane,
    v_plane: np.ndarray,
    height_target: float,
    cfg: VirtualThumbConfig,
    limits: JointLimits,
    dt: float,
    v_normal_max: float | None = None,
) -> JointCommand:
    """Right-arm joint velocities for the rows of :func:`arm_tasks`: weighted damped least
    squares over the 5 arm joints (``control.solve``, ``"normal"`` path, damping ``damping``),
    ``qdot = argmin sum_i w_i (a_i qdot - b_i)^2 + mu^2 |qdot|^2``, then the joint limits
    ``limits`` (:func:`arm_limits`: a joint that would pass its limit within one period ``dt`` is
    held at the limit's margin and the others re-solved) and the speed limit (direction kept)."""
    tasks = arm_tasks(hs, plane, v_plane, height_target, cfg, v_normal_max)
    return solve_joint_velocities(tasks, hs.q_arm, dt, limits, cfg.damping)


def orientation_error_deg(hs: HandState, plane: TablePlane) -> float:
    """Largest tilt of the wrist z or x axis out of the table-parallel plane (deg)."""
    n = plane.normal
    return float(np.degrees(np.arcsin(min(1.0, max(abs(hs.R[:, 2] @ n), abs(hs.R[:, 0] @ n))))))
