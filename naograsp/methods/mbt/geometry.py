"""Geometry of the model-based method's arm tasks: the grasp control frame, its Jacobian, the grasp
and pre-grasp targets built from the tracked cube pose, and the level-hand grasp direction.

Frames (all poses in the torso frame ``t``, from encoders + ``NaoKinematics``):

* ``g``  = ``r_gripper`` (ALMotion's arm effector; x along the fingers, z from the thumb towards
  the fingers, y completing: it points up when the hand is held level, fingers and thumb side by
  side, as in the reference grasp).
* ``C``  = the **grasp control frame**, rigidly attached to ``g``: origin at the grasp point
  (``grasp_point_in_gripper``, where the cube's centre sits in a good grasp) and axes
  ``x_C = x_g`` (fingers), ``y_C = -z_g``, ``z_C = y_g`` (up when the hand is level). With this
  choice the paper's 4-DOF selection (x, y, z, yaw) = ``PoseFeature`` rows ``XYZ_YAW`` controls the
  position of the grasp point and the rotation about the *vertical* (theta-u_z of ``^CM_D``).
* ``D``  = the desired control frame: at grasp, origin on the cube centre raised by
  ``height_offset_m`` along the table normal ``n``, ``z_D = n``, ``x_D`` horizontal along one of the
  cube's four side directions turned by ``yaw_offset_deg`` about ``n``; the pre-grasp ``D`` is the
  same frame raised by ``pregrasp_height_m`` along ``n``.

The arm has 5 joints and the task 4 rows; the remaining DOF is used, in the null space of the
4-DOF task, to keep the wrist z axis horizontal (the "fingers and thumb side by side" condition of
the grasp: ``control.task.level_axis_task`` with ``z_g = -y_C``, solved as a secondary task by
``control.solve``). It does not change the regulation of the 4 task rows.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from naograsp.control.linalg import cross3, norm
from naograsp.control.task import level_axis_task
from naograsp.jit import jit
from naograsp.kinematics.model import NaoKinematics

GRIPPER_FRAME = "r_gripper"
# Columns: the control frame's axes in the gripper frame (x_C = x_g, y_C = -z_g, z_C = y_g).
R_GRIPPER_CONTROL = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def control_offset(grasp_point_in_gripper: Sequence[float]) -> pin.SE3:
    """``^gM_C``: the grasp control frame in the gripper frame."""
    return pin.SE3(R_GRIPPER_CONTROL.copy(), np.asarray(grasp_point_in_gripper, dtype=float))


def control_pose(kin: NaoKinematics, gMC: pin.SE3) -> pin.SE3:
    """``^tM_C`` at the configuration of the last ``kin.update``."""
    return kin.se3(GRIPPER_FRAME) * gMC


def control_jacobian(
    kin: NaoKinematics, joints: tuple[str, ...], gMC: pin.SE3 | np.ndarray
) -> np.ndarray:
    """LOCAL 6xk Jacobian ``(v, w)`` of the control frame C: ``J_C = Ad(^CM_g) J_g``.

    ``J_g`` is the LOCAL Jacobian of ``r_gripper``; ``Ad(^CM_g)`` (pinocchio's ``action`` of
    ``gMC^-1``) re-expresses a gripper-frame twist at C's origin in C's axes. ``gMC`` may also be
    given as that 6x6 adjoint itself (a loop that calls this every step computes it once)."""
    Ad = gMC.inverse().action if isinstance(gMC, pin.SE3) else gMC
    return Ad @ kin.jacobian(GRIPPER_FRAME, joints, local=True)


def _unit(v: np.ndarray) -> np.ndarray:
    n = norm(v)
    if n < 1e-12:
        raise ValueError("zero vector")
    return v / n


def cube_up_axis(R_to: np.ndarray, up_ref: np.ndarray) -> tuple[int, np.ndarray]:
    """The cube axis (signed column of ``R_to``) closest to ``up_ref``: (axis index, unit vector).

    A cube lies on one of its faces; whichever it is, its outward normal is the table normal."""
    d = R_to.T @ up_ref
    k = int(abs(d).argmax())
    return k, np.sign(d[k]) * R_to[:, k]


def rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    return pin.exp3(_unit(np.asarray(axis, dtype=float)) * angle)


def grasp_target(
    T_to: np.ndarray,
    up_ref: np.ndarray,
    x_ref: np.ndarray,
    yaw_offset: float = 0.0,
    height_offset: float = 0.0,
    normal: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Desired control frame ``^tM_D`` at grasp (4x4) and the table normal ``n`` used.

    ``T_to``: cube pose in the torso frame. ``up_ref``: a rough "up" (e.g. from the feet) that
    picks which cube axis is vertical. ``normal``: the table normal to use (default: that cube
    axis, i.e. measured by the tracker). ``x_ref``: the direction the fingers should stay closest
    to; among the four horizontal side directions of the cube turned by ``yaw_offset`` (rad) about
    ``n`` (the cube is symmetric by 90 deg), the one with the largest dot product with ``x_ref`` is
    chosen. The origin is the cube centre raised by ``height_offset`` along ``n``.

    Compiled (``_grasp_target_kernel``, one call a control period); the same steps in numpy:
    :func:`grasp_target_reference`.
    """
    f = np.ascontiguousarray
    given = normal is not None
    n_in = f(normal, dtype=float) if given else _NO_NORMAL
    return _grasp_target_kernel(
        f(T_to, dtype=float), f(up_ref, dtype=float), f(x_ref, dtype=float),
        float(yaw_offset), float(height_offset), n_in, given,
    )  # fmt: skip


_NO_NORMAL = np.zeros(3)


@jit
def _unit3(v: np.ndarray) -> np.ndarray:
    n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if n < 1e-12:
        raise ValueError("zero vector")
    return v / n


@jit
def _dot3(a: np.ndarray, b: np.ndarray) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@jit
def _grasp_target_kernel(
    T_to: np.ndarray,
    up_ref: np.ndarray,
    x_ref: np.ndarray,
    yaw_offset: float,
    height_offset: float,
    normal: np.ndarray,
    given: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`grasp_target`'s steps: the cube axis nearest ``up_ref`` (:func:`cube_up_axis`),
    ``n``, the yaw rotation about ``n`` (Rodrigues, as :func:`rotation_about`), the best of the
    four side directions, the frame."""
    R = T_to[:3, :3]
    k, best_abs, d_k = 0, -1.0, 0.0
    for j in range(3):
        d = R[0, j] * up_ref[0] + R[1, j] * up_ref[1] + R[2, j] * up_ref[2]
        if abs(d) > best_abs:  # (the first largest, as argmax)
            k, best_abs, d_k = j, abs(d), d
    sign = 1.0 if d_k > 0.0 else (-1.0 if d_k < 0.0 else 0.0)
    n = _unit3(normal) if given else sign * R[:, k].copy()
    u = _unit3(n)
    c, s = math.cos(yaw_offset), math.sin(yaw_offset)
    Rz = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            Rz[i, j] = (c if i == j else 0.0) + (1.0 - c) * u[i] * u[j]
    Rz[0, 1] -= s * u[2]
    Rz[0, 2] += s * u[1]
    Rz[1, 0] += s * u[2]
    Rz[1, 2] -= s * u[0]
    Rz[2, 0] -= s * u[1]
    Rz[2, 1] += s * u[0]
    best = np.zeros(3)
    best_dot = -np.inf
    for j in range(3):
        if j == k:
            continue
        col = R[:, j].copy()
        h = _unit3(col - _dot3(col, n) * n)  # horizontal (exact when normal = the cube axis)
        a = np.array([_dot3(Rz[0], h), _dot3(Rz[1], h), _dot3(Rz[2], h)])
        dot = _dot3(a, x_ref)
        # the opposite side, -R[:, j], gives exactly (-a, -dot)
        if dot > best_dot:
            best, best_dot = a, dot
        if -dot > best_dot:
            best, best_dot = -a, -dot
    x = _unit3(best - _dot3(best, n) * n)
    T = np.eye(4)
    T[0, 0], T[1, 0], T[2, 0] = x[0], x[1], x[2]
    T[0, 1] = n[1] * x[2] - n[2] * x[1]
    T[1, 1] = n[2] * x[0] - n[0] * x[2]
    T[2, 1] = n[0] * x[1] - n[1] * x[0]
    T[0, 2], T[1, 2], T[2, 2] = n[0], n[1], n[2]
    for i in range(3):
        T[i, 3] = T_to[i, 3] + height_offset * n[i]
    return T, n


def grasp_target_reference(
    T_to: np.ndarray,
    up_ref: np.ndarray,
    x_ref: np.ndarray,
    yaw_offset: float = 0.0,
    height_offset: float = 0.0,
    normal: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`grasp_target` in numpy, step by step as its docstring states it: the reference the
    compiled kernel is tested against (``tests/test_mbt.py``)."""
    T_to = np.asarray(T_to, dtype=float)
    R = T_to[:3, :3]
    k, n_cube = cube_up_axis(R, np.asarray(up_ref, dtype=float))
    n = n_cube if normal is None else _unit(np.asarray(normal, dtype=float))
    Rz = rotation_about(n, yaw_offset)
    best, best_dot = None, -np.inf
    for j in range(3):
        if j == k:
            continue
        a = R[:, j] - np.dot(R[:, j], n) * n  # horizontal (exact when normal = the cube axis)
        a = Rz @ _unit(a)
        dot = float(np.dot(a, x_ref))
        # the opposite side, -R[:, j], gives exactly (-a, -dot): every step above is odd in it
        for side, side_dot in ((a, dot), (-a, -dot)):
            if side_dot > best_dot:
                best, best_dot = side, side_dot
    x = _unit(best - np.dot(best, n) * n)
    y = cross3(n, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = x, y, n
    T[:3, 3] = T_to[:3, 3] + height_offset * n
    return T, n


def raised(T: np.ndarray, n: np.ndarray, height: float) -> np.ndarray:
    """``T`` translated by ``height`` along ``n`` (the pre-grasp frame from the grasp frame)."""
    out = np.array(T, dtype=float, copy=True)
    out[:3, 3] += height * np.asarray(n, dtype=float)
    return out


def gripper_target(T_tD: np.ndarray, gMC: pin.SE3) -> np.ndarray:
    """The ``r_gripper`` pose (torso frame) that puts C on D: ``^tM_g = ^tM_D (^gM_C)^-1``."""
    return np.asarray(T_tD, dtype=float) @ gMC.inverse().homogeneous


def level_hand_direction(
    kin: NaoKinematics,
    q: np.ndarray,
    joints: tuple[str, ...],
    gMC: pin.SE3,
    target: np.ndarray,
    n: np.ndarray,
    iterations: int = 60,
) -> tuple[np.ndarray, float]:
    """The finger direction the arm can have with a *level* hand at ``target``.

    With 5 joints, putting the grasp point on ``target`` with the wrist z axis and the finger axis
    both horizontal (5 constraints) leaves no freedom: the yaw about the normal is set by the
    kinematics. Damped Gauss-Newton from ``q`` (full configuration; the solution on the branch of
    the current arm posture), joints kept inside their limits. Returns (horizontal unit finger
    direction, residual norm in m/rad). Restores ``kin`` to ``q`` before returning.
    """
    idx = kin.index(joints)
    lo, hi = kin.lower[idx], kin.upper[idx]
    x = np.array(q, dtype=float, copy=True)
    n = _unit(np.asarray(n, dtype=float))
    res = np.inf
    for _ in range(iterations):
        kin.update(x)
        M = control_pose(kin, gMC)
        J = control_jacobian(kin, joints, gMC)
        R = M.rotation
        # The wrist z axis (z_g = -y_C) and the finger axis level: the level-axis task's rows.
        level_z, ez = level_axis_task(-R[:, 1], n, J[3:], 0.0, R=R)
        level_x, ex = level_axis_task(R[:, 0], n, J[3:], 0.0, R=R)
        r = np.r_[M.translation - target, ez, ex]
        A = np.vstack([R @ J[:3], level_z.A, level_x.A])
        res = float(np.linalg.norm(r))
        if res < 1e-7:
            break
        G = A @ A.T + 1e-6 * np.eye(5)
        dq = -A.T @ np.linalg.solve(G, r)
        step = float(np.max(np.abs(dq)))
        if step > 0.2:
            dq *= 0.2 / step
        x[idx] = np.clip(x[idx] + dq, lo, hi)
    kin.update(x)
    d = control_pose(kin, gMC).rotation[:, 0]
    kin.update(q)
    d = d - np.dot(d, n) * n
    return _unit(d), res


def yaw_offset_to(T_to: np.ndarray, up_ref: np.ndarray, direction: np.ndarray) -> float:
    """Signed angle (rad, about the cube's vertical axis) from the cube side direction nearest to
    ``direction`` to ``direction`` itself, in [-pi/4, pi/4]: the grasp offset that puts the fingers
    along ``direction`` (see :func:`grasp_target`)."""
    R = np.asarray(T_to, dtype=float)[:3, :3]
    k, n = cube_up_axis(R, np.asarray(up_ref, dtype=float))
    d = _unit(direction - np.dot(direction, n) * n)
    best = np.inf
    for j in range(3):
        if j == k:
            continue
        for s in (1.0, -1.0):
            a = _unit(s * R[:, j] - np.dot(s * R[:, j], n) * n)
            phi = float(np.arctan2(np.dot(n, cross3(a, d)), np.dot(a, d)))
            if abs(phi) < abs(best):
                best = phi
    return best
