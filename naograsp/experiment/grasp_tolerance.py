"""The hand's grasp tolerance: a scripted grasp placed from ground truth, over offsets and yaws.

The scripted grasp is the hand's own test, not a method: the arm's pose comes from the kinematics
and the cube is put where the scan says, relative to the hand. The right hand, open, comes down
from 5 cm above onto the cube (fingers level, wrist z, the closing axis, horizontal), closes,
lifts the cube by 5 cm and holds it for 2 s. *Held* means the cube is touched by a finger and by
the thumb or the palm, off the table and at least 3 cm above it after the hold
(``GroundTruth.cube_held``).

The scan (``scan``) covers the cube's offset from the grasp point in the hand's frame -- along
the fingers (the wrist x axis in the table plane), along the closing axis (wrist z), the grasp
point's height above the table -- and the cube's yaw to the closing axis, 0-45 deg (the cube is
symmetric every 90 deg, and 45-90 mirrors 0-45). ``bench/grasp_tolerance.py`` writes the CSV and
the figure; the README quotes the band.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from naograsp.control.linalg import skew3
from naograsp.experiment.causes import hand_axes
from naograsp.kinematics.model import NaoKinematics, default_kinematics
from naograsp.robot.interface import arm_joints
from naograsp.robot.nao_model import PINCER_GRASP_POINT
from naograsp.robot.postures import posture

ARM = arm_joints("R")
PREGRASP_RISE_M = 0.05  # the open hand comes down from this far above the grasp pose
LIFT_M = 0.05
HOLD_S = 2.0
MIN_LIFT_M = 0.03  # held: at least this far above the table after the hold
NOMINAL_HEIGHT_M = 0.022  # grasp point above the table: the palm's lower face at the table top


@dataclass(frozen=True)
class GraspProbe:
    """Where the cube sits relative to the hand at the grasp pose."""

    along_fingers_m: float = 0.0  # cube centre - grasp point, along the fingers (in the plane)
    closing_axis_m: float = 0.0  # ... along the closing axis (wrist z, horizontal)
    height_m: float = NOMINAL_HEIGHT_M  # the grasp point's height above the table
    cube_yaw_deg: float = 0.0  # the cube's yaw to the closing axis (0: faces square to it)


@dataclass(frozen=True)
class GraspResult:
    probe: GraspProbe
    held: bool
    lift_m: float  # the cube's bottom above the table after the hold
    thumb_contact: bool
    finger_contact: bool
    pushed_m: float  # how far the cube moved in the table plane while the hand closed
    hand_closed: float  # the RHand encoder after closing (0 closed ... 1 open)

    def row(self) -> dict:
        return {**asdict(self.probe), **{k: v for k, v in asdict(self).items() if k != "probe"}}


def level_hand_ik(
    kin: NaoKinematics,
    q0: np.ndarray,
    target_t: np.ndarray,
    up_t: np.ndarray,
    grasp_point: np.ndarray,
    iterations: int = 100,
) -> np.ndarray:
    """Arm angles that put ``grasp_point`` (r_gripper) at ``target_t`` (torso frame) with the
    wrist z and x axes level (``. up_t = 0``): damped Gauss-Newton over the 5 arm joints."""
    idx = kin.index(ARM)
    lo, hi = kin.lower[idx], kin.upper[idx]
    w = np.array([1.0, 1.0, 1.0, 0.05, 0.015])
    q = q0.copy()
    for _ in range(iterations):
        kin.update(q)
        T = kin.pose("r_gripper")
        R, p = T[:3, :3], T[:3, 3]
        J = kin.jacobian("r_gripper", ARM, local=False)
        g = R @ grasp_point + p
        r = np.r_[g - target_t, R[:, 2] @ up_t, R[:, 0] @ up_t]
        A = np.vstack(
            [
                J[:3] - skew3(g - p) @ J[3:],
                np.cross(R[:, 2], up_t) @ J[3:],
                np.cross(R[:, 0], up_t) @ J[3:],
            ]
        )
        if np.linalg.norm(r[:3]) < 1e-5 and abs(r[3]) < 1e-4:
            break
        Aw, rw = w[:, None] * A, w * r
        dq = -np.linalg.solve(Aw.T @ Aw + 1e-6 * np.eye(len(idx)), Aw.T @ rw)
        step = float(np.max(np.abs(dq)))
        if step > 0.2:
            dq *= 0.2 / step
        q[idx] = np.clip(q[idx] + dq, lo, hi)
    return q


class ScriptedGrasp:
    """One world and kinematics, reused for many scripted grasps (``run``)."""

    def __init__(
        self,
        grasp_point: tuple[float, float, float] = PINCER_GRASP_POINT,
        cube_xy: tuple[float, float] = (0.0, -0.10),
        kin: NaoKinematics | None = None,
    ) -> None:
        from naograsp.sim.scene import SceneConfig
        from naograsp.sim.world import GroundTruth, SimWorld

        self.kin = kin or default_kinematics()
        self.world = SimWorld(SceneConfig(cube_xy=(0.0, 0.25)))
        self.truth = GroundTruth(self.world)
        self.grasp_point = np.asarray(grasp_point, dtype=float)
        self.cube_xy = cube_xy
        q = posture("SitReady")
        self.q0 = np.array([q.get(n, 0.0) for n in self.kin.joint_names])
        self._act = {n: i for i, n in enumerate(self.world.actuator_names)}

    def _drive(self, q_target: np.ndarray, hand: float, seconds: float) -> None:
        w = self.world
        start = w.targets()
        goal = start.copy()
        for n in ARM:
            goal[self._act[n]] = q_target[self.kin.joint_names.index(n)]
        goal[self._act["RHand"]] = hand
        steps = int(round(seconds / 0.05))
        ramp = max(1, int(steps * 0.6))
        for i in range(steps):
            a = min(1.0, (i + 1) / ramp)
            w.set_targets(start + a * (goal - start))
            w.step(25)

    def run(self, probe: GraspProbe) -> GraspResult:
        w, truth, kin = self.world, self.truth, self.kin
        w.reset()
        T_nt = truth.torso_pose()
        R_tn = T_nt[:3, :3].T
        up_t = R_tn @ np.array([0.0, 0.0, 1.0])
        table_z = truth.table_height_at(self.cube_xy)
        target_n = np.array([*self.cube_xy, table_z + probe.height_m])
        to_t = lambda p_n: R_tn @ (p_n - T_nt[:3, 3])  # noqa: E731
        q_grasp = level_hand_ik(kin, self.q0, to_t(target_n), up_t, self.grasp_point)
        kin.update(q_grasp)
        R_n = T_nt[:3, :3] @ kin.pose("r_gripper")[:3, :3]
        x_h, z_h = hand_axes(R_n)
        c_xy = (target_n + probe.along_fingers_m * x_h + probe.closing_axis_m * z_h)[:2]
        yaw = np.arctan2(z_h[1], z_h[0]) + np.radians(probe.cube_yaw_deg)
        w.place_cube((float(c_xy[0]), float(c_xy[1])), float(yaw))
        q_pre = level_hand_ik(
            kin, q_grasp, to_t(target_n + [0, 0, PREGRASP_RISE_M]), up_t, self.grasp_point
        )
        self._drive(q_pre, 1.0, 2.0)
        self._drive(q_grasp, 1.0, 2.0)
        before = truth.cube_pose()[:2, 3].copy()
        self._drive(q_grasp, 0.0, 1.5)
        pushed = float(np.linalg.norm(truth.cube_pose()[:2, 3] - before))
        contacts = truth.hand_contacts("R")
        hand = float(w.joint_positions()[w.joint_names.index("RHand")])
        q_lift = level_hand_ik(
            kin, q_grasp, to_t(target_n + [0, 0, LIFT_M]), up_t, self.grasp_point
        )
        self._drive(q_lift, 0.0, 1.5)
        self._drive(q_lift, 0.0, HOLD_S)
        lift = truth.cube_height_above_table()
        return GraspResult(
            probe=probe,
            held=bool(truth.cube_held("R") and lift >= MIN_LIFT_M),
            lift_m=float(lift),
            thumb_contact=any("Thumb" in c for c in contacts),
            finger_contact=any("Finger" in c for c in contacts),
            pushed_m=pushed,
            hand_closed=hand,
        )


def scan(
    along: np.ndarray,
    closing: np.ndarray,
    heights: np.ndarray,
    yaws_deg: np.ndarray,
    grasp_point: tuple[float, float, float] = PINCER_GRASP_POINT,
) -> list[GraspResult]:
    """The scripted grasp over the grid ``along x closing x heights x yaws``."""
    g = ScriptedGrasp(grasp_point)
    out = []
    for yaw in yaws_deg:
        for h in heights:
            for a in along:
                for c in closing:
                    out.append(g.run(GraspProbe(float(a), float(c), float(h), float(yaw))))
    return out
