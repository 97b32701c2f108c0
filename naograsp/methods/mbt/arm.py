"""The model-based method's arm: the pre-grasp and grasp tasks (4 DOF, eq. 3, with the wrist roll
in their null space), the phase decisions (switch to grasp, grasp converged or settled, close the
hand), the grasp yaw, and the Cartesian lift; every arm solve through ``control.solve``."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from naograsp.control import XYZ_YAW, GainLaw, PoseFeature, Task
from naograsp.control.law import clip_norm
from naograsp.control.linalg import norm
from naograsp.control.solve import PINV, solve_joint_velocities
from naograsp.control.task import TaskRows, level_axis_task
from naograsp.kinematics.model import NaoKinematics
from naograsp.methods.base import MethodContext
from naograsp.methods.mbt import geometry as mt
from naograsp.methods.mbt.config import GraspConfig
from naograsp.methods.mbt.state import (
    ARM,
    ARM_ROW_KEYS,
    PHASE_CLOSE,
    PHASE_GRASP,
    PHASE_HOLD,
    PHASE_LIFT,
    PHASE_PREGRASP,
    SERVO_PHASES,
    RunSetup,
    RunState,
)
from naograsp.robot.interface import NaoRobot


class ArmPhases:
    """The arm's tasks and phases, on the pose the perception confirmed (``RunState``); it
    writes the run state's arm and phase fields. `gains`: the pre-grasp and grasp tasks' gain
    laws; `annotate`: the annotated camera frame (``Perception.annotate``), saved when the hand
    closes."""

    def __init__(
        self,
        setup: RunSetup,
        st: RunState,
        robot: NaoRobot,
        kin: NaoKinematics,
        ctx: MethodContext,
        gains: dict[str, GainLaw],
        annotate: Callable[[], np.ndarray],
    ) -> None:
        self.setup, self.st, self.robot, self.kin, self.ctx = setup, st, robot, kin, ctx
        self.cfg = setup.cfg
        self.annotate = annotate
        damping = self.cfg.servo.damping
        self.tasks = {k: Task(gains[k], damping=damping) for k in (PHASE_PREGRASP, PHASE_GRASP)}

    def step(self, t: float, row: dict[str, Any]) -> np.ndarray:
        """This frame's arm joint velocities (before the speed limit)."""
        gc, st, kin = self.cfg.grasp, self.st, self.kin
        st.tMC = mt.control_pose(kin, self.setup.gMC)
        st.J_C = mt.control_jacobian(kin, ARM, self.setup.Ad_Cg)
        st.up_feet = kin.pose("r_sole")[:3, 2]
        if st.phase in SERVO_PHASES:
            if not st.confirmed_once:  # the arm tasks start on a confirmed pose
                return np.zeros(len(ARM))
            return self._servo_arm(t, row)
        if st.phase == PHASE_CLOSE:
            if t - st.close_t0 >= gc.close_time_s:
                st.phase, st.lift_t0 = PHASE_LIFT, t
                st.lift_start = st.tMC.translation.copy()
            else:
                return np.zeros(len(ARM))
        return self._lift(t, row)

    def _lift(self, t: float, row: dict[str, Any]) -> np.ndarray:
        """PHASE_LIFT: Cartesian move of the control point along the normal, yaw kept."""
        gc, st = self.cfg.grasp, self.st
        assert st.lift_start is not None and st.lift_t0 is not None  # set on entering the lift
        n = st.normal if st.normal is not None else st.up_feet
        err = st.lift_start + gc.lift_height_m * n - st.tMC.translation
        row["lift_err_m"] = err_m = norm(err)
        if err_m < 0.002 or t - st.lift_t0 > gc.lift_timeout_s:
            st.done = True
            return np.zeros(len(ARM))
        v = clip_norm(2.0 * err, gc.lift_speed_m_s)
        # 4 rows (position + yaw) through the control-frame Jacobian; the remaining DOF pulls the
        # arm towards the configuration it had at the pre-grasp pose (5 cm above the grasp, same
        # orientation: a known-feasible end of the lift); joints about to cross a limit stopped.
        q = st.q[self.setup.i_q_arm]
        rows = TaskRows(st.J_C[list(XYZ_YAW)], np.append(st.tMC.rotation.T @ v, 0.0))
        posture = None
        if st.q_pregrasp is not None:
            posture = -gc.lift_posture_gain * (q - st.q_pregrasp)
        cmd = solve_joint_velocities(
            [rows],
            q,
            self.robot.control_period,
            self.setup.lift_limits,
            numerics=PINV,
            posture=posture,
        )
        row["lift_locked"] = int(cmd.limited.sum())
        row.update({f"lift_qd{j}": float(x) for j, x in enumerate(cmd.qdot)})
        return cmd.qdot

    def _servo_arm(self, t: float, row: dict[str, Any]) -> np.ndarray:
        """The pre-grasp or grasp task this frame (nothing in hold), its trace, its decisions."""
        st = self.st
        phase = st.phase
        normal = st.up_feet if self.cfg.grasp.normal_source == "feet" else None
        if st.x_ref is None:
            self._choose_grasp_yaw(normal)
            if st.declared is not None:
                return np.zeros(len(ARM))
        feat, n = self._arm_feature(phase, normal)
        e = feat.error()
        tn, yn = feat.translation_norm(), feat.rotation_norm()
        key = PHASE_GRASP if phase == PHASE_HOLD else phase
        p = "pre" if key == PHASE_PREGRASP else "grasp"
        task = self.tasks[key]
        keys = ARM_ROW_KEYS[p]
        row.update(zip(keys[:4], e.tolist(), strict=True))  # (the error rows x, y, z, yaw)
        row[keys[4]], row[keys[5]] = tn, task.gain.gain(tn)
        qd = np.zeros(len(ARM))
        if st.active and phase != PHASE_HOLD:
            # (hold: the grasp has converged and the arm stays still until the hand closes; a
            # servo that kept following the tracked cube would push it with the open fingers)
            qd = self._arm_command(task.rows(feat, st.J_C, t), n, row)
        if phase != PHASE_HOLD:
            st.logs[phase].add(t, tn, yn)
            st.arm_hist.append((t, tn))
        self._arm_decisions(t, phase, key, tn, yn, row)
        return qd

    def _arm_feature(self, phase: str, normal: np.ndarray | None) -> tuple[PoseFeature, np.ndarray]:
        """(the 4-DOF feature ``^CM_D`` of this phase's target, the table normal used)."""
        gc, sv, st = self.cfg.grasp, self.cfg.servo, self.st
        T_cube = st.T_to
        if st.T_ref is not None and sv.freeze_orientation_in_grasp:
            # Grasp: the cube's orientation as estimated with a clear view (end of pre-grasp);
            # its position still follows the tracker.
            T_cube = st.T_ref.copy()
            T_cube[:3, 3] = st.T_to[:3, 3]
        T_tD, n = mt.grasp_target(
            T_cube, st.up_feet, st.x_ref, st.yaw_off, gc.height_offset_m, normal
        )
        st.x_ref = T_tD[:3, 0]
        st.normal = n
        if phase == PHASE_PREGRASP:
            T_tD = mt.raised(T_tD, n, gc.pregrasp_height_m)
            if gc.pregrasp_yaw_offset_deg:
                T_tD = T_tD.copy()
                T_tD[:3, :3] = mt.rotation_about(n, self.setup.pregrasp_yaw) @ T_tD[:3, :3]
        st.T_tD = T_tD
        return PoseFeature(st.tMC.inverse().homogeneous @ T_tD, XYZ_YAW), n

    def _arm_command(self, rows: TaskRows, n: np.ndarray, row: dict[str, Any]) -> np.ndarray:
        """Eq. 3 for the task rows ``(L J_C, ė)`` (``control.solve``, ``"pinv"`` path, damped by
        ``servo.damping``) and the wrist roll (``control.task.level_axis_task``: the wrist z axis
        ``z_g = -y_C`` level, gain ``roll_gain``) as a secondary task in their null space."""
        sv, st = self.cfg.servo, self.st
        roll = None
        if sv.roll_gain > 0:
            R = st.tMC.rotation
            roll, row["roll_err"] = level_axis_task(-R[:, 1], n, st.J_C[3:6], sv.roll_gain, R=R)
        q = st.q[self.setup.i_q_arm]
        cmd = solve_joint_velocities(
            [rows],
            q,
            self.robot.control_period,
            damping=sv.damping,
            numerics=PINV,
            secondary=roll,
            secondary_damping=sv.roll_damping,
        )
        return cmd.qdot

    def _arm_decisions(
        self, t: float, phase: str, key: str, tn: float, yn: float, row: dict[str, Any]
    ) -> None:
        """Switch to grasp, grasp converged (or settled short of e_inf), close the hand; or the
        phase's timeout."""
        sv, st = self.cfg.servo, self.st
        e_inf = self.setup.e_inf[key]
        # Decisions (switch to grasp, grasp converged, close the hand) only on a frame whose pose
        # the image confirmed; coasting only carries the motion on.
        converged = st.confirmed_now and tn <= e_inf[0] and yn <= e_inf[1]
        if phase == PHASE_PREGRASP and converged:
            st.phase, st.phase_t0, st.arm_hist = PHASE_GRASP, t, []
            st.q_pregrasp = st.q[self.setup.i_q_arm].copy()
            st.T_ref = st.T_to.copy()
        elif phase == PHASE_GRASP and converged:
            st.phase, st.grasp_converged_t = PHASE_HOLD, t
        elif (
            phase == PHASE_GRASP
            and st.confirmed_now
            and grasp_settled(self.cfg.grasp, st.phase_t0, st.arm_hist, t, tn)
        ):
            # Blocked short of e_inf (the palm or a finger on the table, the encoders' offsets
            # putting the measured error a few mm off): close the hand where it is. The grasp
            # task's convergence time stays undefined (it never reached e_inf).
            st.phase, st.grasp_converged_t, st.grasp_settled = PHASE_HOLD, t, True
        if st.phase == PHASE_HOLD:
            assert st.grasp_converged_t is not None  # set on entering hold
            vis_ok = (
                not sv.wait_for_visibility
                or row.get("vis_norm", np.inf) <= self.cfg.visibility.e_inf
                or t - st.grasp_converged_t >= sv.visibility_wait_max_s
            )
            if vis_ok and st.confirmed_now:
                st.phase, st.close_t0, st.vis_logging = PHASE_CLOSE, t, False
                self.robot.close_hand("R")
                if self.ctx.save_frame is not None:
                    self.ctx.save_frame("grasp", self.annotate())
        elif t - st.phase_t0 > sv.arm_phase_timeout_s:
            st.declared = self._stalled()

    def _choose_grasp_yaw(self, normal: np.ndarray | None) -> None:
        """Fix the grasp offset's yaw once, from the first cube pose.

        ``yaw_rule = "level"``: the finger direction the arm reaches with a level hand at the grasp
        target (``geometry.level_hand_direction``, the robot's own kinematic model): with 5 joints
        the level-hand grasp leaves no yaw freedom, so the yaw offset from the nearest cube side is
        whatever that direction makes (within +-45 deg; the cube is symmetric by 90 deg). If the
        level hand cannot reach the target (residual > ``reach_tolerance_m``): unreachable.
        ``yaw_rule = "cube"``: the configured ``yaw_offset_deg`` from the cube side nearest the
        current finger direction."""
        gc, st = self.cfg.grasp, self.st
        x_now = st.tMC.rotation[:, 0]
        if gc.yaw_rule == "cube":
            st.x_ref = x_now
            return
        _, n_cube = mt.cube_up_axis(st.T_to[:3, :3], st.up_feet)
        n = n_cube if normal is None else normal
        target = st.T_to[:3, 3] + gc.height_offset_m * n
        d, res = mt.level_hand_direction(self.kin, st.q, ARM, self.setup.gMC, target, n)
        st.reach_residual = res
        st.yaw_off = mt.yaw_offset_to(st.T_to, st.up_feet, d)
        st.x_ref = d
        if gc.reach_tolerance_m > 0 and res > gc.reach_tolerance_m:
            st.declared = "unreachable"

    def _stalled(self) -> str:
        """An arm task did not converge in time: 'unreachable' if the arm sits at a joint limit or
        the error has stopped decreasing (< 10 % over the last 5 s), else 'timeout'."""
        q = self.robot.get_angles(ARM)
        i = self.setup.i_q_arm
        at_limit = bool(np.any((q - self.kin.lower[i] < 0.02) | (self.kin.upper[i] - q < 0.02)))
        hist = self.st.arm_hist
        stalled = True
        if hist:
            old = [e for (tt, e) in hist if tt <= hist[-1][0] - 5.0]
            stalled = bool(old) and hist[-1][1] > 0.9 * old[-1]
        return "unreachable" if (at_limit or stalled) else "timeout"


def grasp_settled(
    gc: GraspConfig, phase_t0: float, arm_hist: list[tuple[float, float]], t: float, tn: float
) -> bool:
    """The grasp error ``tn`` is within ``settle_error_m`` and has improved by less than 0.5 mm
    over the last ``settle_s`` of ``arm_hist`` ((t, error) of the phase that began at
    ``phase_t0``): the arm is blocked, not converging."""
    if gc.settle_s <= 0 or tn > gc.settle_error_m or t - phase_t0 < gc.settle_s:
        return False
    old = [e for (tt, e) in arm_hist if tt <= t - gc.settle_s]
    return bool(old) and old[-1] - tn < 0.0005
