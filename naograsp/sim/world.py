"""The simulated world: MuJoCo model and data, physics stepping, rendering, ground truth.

The simulator knows nothing of controllers. A controller reaches the robot only through
`naograsp.sim.sim_robot.SimNao` (the robot interface); scoring and the labelled `oracle`
perception mode read `GroundTruth`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import mujoco
import numpy as np

from naograsp.robot.postures import posture
from naograsp.sim.render import Mark, Renderers
from naograsp.sim.scene import SceneConfig, build_model, table_pose, table_rotation, table_surface_z


@dataclass(frozen=True)
class _ModelKey:
    table: object
    cube: object
    timestep: float
    cone: str
    impratio: float
    noslip_iterations: int
    condim: int


@dataclass(frozen=True)
class _Built:
    """A compiled model, its renderers, and its actuators' gains and biases as compiled: the
    worlds of one model write stiffness into those arrays (``set_stiffness``), so a world made
    later must not take them from the model."""

    model: mujoco.MjModel
    renderers: Renderers
    kp: np.ndarray
    bias: np.ndarray


_MODEL_CACHE: dict[_ModelKey, _Built] = {}


def _model_for(cfg: SceneConfig) -> _Built:
    """Models and renderers are built once per process for each table/cube/physics setting; the
    cube's pose changes through qpos, not recompilation."""
    level = dataclasses.replace(cfg.table, tilt_deg=(0.0, 0.0))  # tilt is applied at reset
    key = _ModelKey(
        level, cfg.cube, cfg.timestep, cfg.cone, cfg.impratio, cfg.noslip_iterations, cfg.condim
    )
    if key not in _MODEL_CACHE:
        model = build_model(dataclasses.replace(cfg, table=level))
        kp, bias = model.actuator_gainprm[:, 0].copy(), model.actuator_biasprm[:, :3].copy()
        kp.setflags(write=False)
        bias.setflags(write=False)
        _MODEL_CACHE[key] = _Built(model, Renderers(model), kp, bias)
    return _MODEL_CACHE[key]


class SimWorld:
    """One MuJoCo world; `reset` starts a new trial with the cube at a new pose."""

    def __init__(self, cfg: SceneConfig | None = None) -> None:
        self.cfg = cfg or SceneConfig()
        built = _model_for(self.cfg)
        self.model, self.renderers = built.model, built.renderers
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.joint_names: tuple[str, ...] = tuple(
            m.joint(i).name for i in range(m.njnt) if m.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE
        )
        self._qadr = np.array([m.joint(n).qposadr[0] for n in self.joint_names])
        self._dadr = np.array([m.joint(n).dofadr[0] for n in self.joint_names])
        self.actuator_names: tuple[str, ...] = tuple(m.actuator(i).name for i in range(m.nu))
        self._act_joint = np.array([self.joint_names.index(n) for n in self.actuator_names])
        self._kp0, self._bias0 = built.kp, built.bias  # as compiled (``_Built``)
        self._cube_body = m.body("cube").id
        self._cube_qadr = m.joint("cube_free").qposadr[0]
        self._cube_geom = m.geom("cube_geom").id
        self._table_geom = m.geom("table_top").id
        self._table_body = m.body("table").id
        hand_geoms = {"R": [], "L": []}
        for g in range(m.ngeom):
            name = m.geom(g).name
            for s in "RL":
                if name.startswith((f"{s}Palm", f"{s}Thumb", f"{s}Finger", f"{s}ForeArm")):
                    hand_geoms[s].append(g)
        self._hand_geoms = {s: np.array(v) for s, v in hand_geoms.items()}
        self._body_part_geoms: list[int] | None = None
        self.reset()

    # --- trial lifecycle -------------------------------------------------------------------
    def reset(
        self,
        cfg: SceneConfig | None = None,
        start_posture: str = "SitReady",
        start_joints: dict[str, float] | None = None,
    ) -> None:
        """Start a trial. A new cfg may change the cube's pose and the table's tilt (applied to the
        compiled model); changing the table's size or the cube needs a new SimWorld."""
        if cfg is not None:
            self.cfg = cfg
        m, d = self.model, self.data
        pos, quat = table_pose(self.cfg.table)
        m.body_pos[self._table_body] = pos
        m.body_quat[self._table_body] = quat
        mujoco.mj_resetData(m, d)
        q = posture(start_posture) | (start_joints or {})
        for name, adr in zip(self.joint_names, self._qadr, strict=True):
            d.qpos[adr] = q.get(name, 0.0)
        for a, name in enumerate(self.actuator_names):
            d.ctrl[a] = q.get(name, 0.0)
        self.set_stiffness(np.ones(m.nu))
        self.place_cube(self.cfg.cube_xy, self.cfg.cube_yaw)
        mujoco.mj_forward(m, d)

    def arm_pose_collides(
        self,
        angles: dict[str, float],
        side: str = "R",
        table_tolerance: float = 0.002,
        body_parts: tuple[str, ...] = ("torso", "RThigh", "LThigh", "RHip", "RTibia"),
    ) -> bool:
        """Does a static arm pose (joint angles by name, over the current ones) put the hand or
        forearm into the table (by more than ``table_tolerance``) or into the torso, hips,
        thighs or shins? Those body geoms are visual in the physics, not for the real robot's
        arm, so their distances are checked here (``mj_geomDistance``). Changes the state: for
        planning worlds, not a running trial."""
        m, d = self.model, self.data
        for name, adr in zip(self.joint_names, self._qadr, strict=True):
            if name in angles:
                d.qpos[adr] = angles[name]
        mujoco.mj_forward(m, d)
        if self._body_part_geoms is None:
            self._body_part_geoms = [
                g for g in range(m.ngeom) if m.body(m.geom_bodyid[g]).name in body_parts
            ]
        fromto = np.zeros(6)
        for g in self._hand_geoms[side]:
            if mujoco.mj_geomDistance(m, d, g, self._table_geom, 0.05, fromto) < -table_tolerance:
                return True
            for b in self._body_part_geoms:
                if mujoco.mj_geomDistance(m, d, g, b, 0.05, fromto) < 0.0:
                    return True
        return False

    def place_cube(self, xy: tuple[float, float], yaw: float = 0.0) -> None:
        t = self.cfg.table
        z = table_surface_z(t, xy) + self.cfg.cube.size / 2 + 1e-4
        R = table_rotation(t.tilt_deg) @ np.array(
            [[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]]
        )
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, R.flatten())
        a = self._cube_qadr
        self.data.qpos[a : a + 3] = (xy[0], xy[1], z)
        self.data.qpos[a + 3 : a + 7] = quat
        self.data.qvel[m_dof(self.model, "cube_free") : m_dof(self.model, "cube_free") + 6] = 0.0

    def carry_cube(self, xy: tuple[float, float], yaw: float = 0.0) -> None:
        """Tests: put the cube, at rest, at a new place on the table now (between two frames)."""
        self.place_cube(xy, yaw)
        mujoco.mj_forward(self.model, self.data)

    # --- physics ---------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)

    def step(self, n: int = 1) -> None:
        mujoco.mj_step(self.model, self.data, nstep=n)

    def joint_positions(self) -> np.ndarray:
        return self.data.qpos[self._qadr]  # (an index array: a copy)

    def joint_velocities(self) -> np.ndarray:
        return self.data.qvel[self._dadr]

    def set_targets(self, targets_by_actuator: np.ndarray) -> None:
        self.data.ctrl[:] = targets_by_actuator

    def targets(self) -> np.ndarray:
        return self.data.ctrl.copy()

    def set_stiffness(self, stiffness: np.ndarray) -> None:
        """Scale each position servo's gain (NAOqi stiffness 0..1)."""
        s = np.clip(np.asarray(stiffness, dtype=float), 0.0, 1.0)
        self.model.actuator_gainprm[:, 0] = self._kp0 * s
        self.model.actuator_biasprm[:, 1] = self._bias0[:, 1] * s
        self.model.actuator_biasprm[:, 2] = self._bias0[:, 2] * np.maximum(s, 0.2)

    def render(
        self, camera: str, width: int, height: int, marks: list[Mark] | None = None
    ) -> np.ndarray:
        """RGB image (H, W, 3) uint8 from a named MuJoCo camera, with optional decorations."""
        return self.renderers.render(self.data, camera, width, height, marks)

    def check_finite(self) -> bool:
        return bool(np.all(np.isfinite(self.data.qpos)) and np.all(np.isfinite(self.data.qvel)))

    def first_hits(
        self, origin: np.ndarray, points: np.ndarray, body_exclude: str | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Cast a ray from ``origin`` towards each of ``points`` (world frame, (n, 3)) with
        ``mujoco.mj_ray`` over the geoms the cameras render (the renderer's geom groups; fully
        transparent geoms are skipped by mj_ray). Returns, per point, the distance to the first
        surface met as a fraction of the distance to the point (inf: nothing met) and that
        geom's id (-1). ``body_exclude``: a body whose geoms are ignored (the camera's own head,
        which the ray starts inside of)."""
        m, d = self.model, self.data
        groups = np.asarray(self.renderers.option.geomgroup, dtype=np.uint8)
        excl = -1 if body_exclude is None else m.body(body_exclude).id
        o = np.asarray(origin, dtype=float)
        frac = np.full(len(points), np.inf)
        gid = np.full(len(points), -1, dtype=np.int64)
        hit = np.zeros(1, dtype=np.int32)
        for k, p in enumerate(np.asarray(points, dtype=float)):
            x = mujoco.mj_ray(m, d, o, p - o, groups, 1, excl, hit)
            if x >= 0:
                frac[k], gid[k] = x, int(hit[0])
        return frac, gid


def m_dof(model: mujoco.MjModel, joint: str) -> int:
    return int(model.joint(joint).dofadr[0])


class GroundTruth:
    """The simulator's truth, for scoring and the explicit `oracle` perception mode only.

    Never handed to the vision pipeline."""

    def __init__(self, world: SimWorld) -> None:
        self._w = world

    @staticmethod
    def _pose(xmat: np.ndarray, xpos: np.ndarray) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = xmat.reshape(3, 3)
        T[:3, 3] = xpos
        return T

    def site_pose(self, name: str) -> np.ndarray:
        i = self._w.model.site(name).id
        return self._pose(self._w.data.site_xmat[i], self._w.data.site_xpos[i])

    def body_pose(self, name: str) -> np.ndarray:
        i = self._w.model.body(name).id
        return self._pose(self._w.data.xmat[i], self._w.data.xpos[i])

    def cube_pose(self) -> np.ndarray:
        """4x4 pose of the cube's centre in the world frame F_n."""
        return self.body_pose("cube")

    def torso_pose(self) -> np.ndarray:
        return self.body_pose("torso")

    def cube_points_in_image(
        self,
        camera: str,
        width: int,
        height: int,
        points_obj: np.ndarray,
        tol_m: float = 1e-3,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Where points of the cube (cube frame, (n, 3)) appear in the camera's image, and whether
        the camera sees them.

        ``uv`` (n, 2): the exact pinhole projection (``CameraIntrinsics.nao(width, height)``, the
        intrinsics the renderer uses: fovy and principal point match). ``visible`` (n,): in front
        of the camera, inside the frame (0 <= u <= W - 1, 0 <= v <= H - 1), and not occluded: a
        ray from the camera's optical centre towards the point (``SimWorld.first_hits``, every
        rendered geom but the camera's own head) meets no surface more than ``tol_m`` before it.
        This covers the cube hiding its own far corners and the hand or arm hiding the cube; a
        corner seen edge-on is at the tolerance's mercy either way."""
        from naograsp.perception.camera import CameraIntrinsics

        w = self._w
        P_w = np.asarray(points_obj, dtype=float) @ self.cube_pose()[:3, :3].T
        P_w += self.cube_pose()[:3, 3]
        T_wc = self.site_pose(f"{camera}_optical_frame")
        P_c = (P_w - T_wc[:3, 3]) @ T_wc[:3, :3]
        intr = CameraIntrinsics.nao(width, height)
        z = P_c[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = intr.project(P_c)
        front = z > 1e-3
        inside = (
            front
            & (uv[:, 0] >= 0.0)
            & (uv[:, 0] <= width - 1)
            & (uv[:, 1] >= 0.0)
            & (uv[:, 1] <= height - 1)
        )
        cam_body = w.model.body(w.model.site(f"{camera}_optical_frame").bodyid[0]).name
        frac, _ = w.first_hits(T_wc[:3, 3], P_w, body_exclude=cam_body)
        dist = np.linalg.norm(P_w - T_wc[:3, 3], axis=1)
        clear = frac * dist >= dist - tol_m
        return uv, inside & clear

    def cube_in_camera(self, camera: str = "CameraBottom") -> np.ndarray:
        """^cM_o: the cube's pose in the camera's optical frame (what a perfect tracker returns)."""
        return np.linalg.inv(self.site_pose(f"{camera}_optical_frame")) @ self.cube_pose()

    def table_normal(self) -> np.ndarray:
        return table_rotation(self._w.cfg.table.tilt_deg)[:, 2]

    def table_height_at(self, xy: tuple[float, float]) -> float:
        return table_surface_z(self._w.cfg.table, xy)

    def cube_height_above_table(self) -> float:
        """Height of the cube's bottom above the table surface below it (m)."""
        p = self.cube_pose()[:3, 3]
        return float(p[2] - self._w.cfg.cube.size / 2 - self.table_height_at((p[0], p[1])))

    def hand_contacts(self, side: str = "R") -> set[str]:
        """Names of the hand geoms touching the cube."""
        w = self._w
        d, m = w.data, w.model
        hand = set(w._hand_geoms[side].tolist())
        out = set()
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            if w._cube_geom in (g1, g2):
                other = g2 if g1 == w._cube_geom else g1
                if other in hand:
                    out.add(m.geom(other).name)
        return out

    def cube_held(self, side: str = "R") -> bool:
        """Held = touched by a finger and by what the fingers close against -- the thumb or the
        palm (SoftBank's URDF curls the closed fingers back over the palm, to 56 mm from the
        wrist: a cube can be held between fingers and palm as well as in the pinch) -- and not
        resting on the table."""
        c = self.hand_contacts(side)
        opposed = any(n.startswith((f"{side}Thumb", f"{side}Palm")) for n in c)
        finger = any(n.startswith(f"{side}Finger") for n in c)
        return opposed and finger and not self.cube_touches_table()

    def cube_touches_table(self) -> bool:
        w = self._w
        d = w.data
        for i in range(d.ncon):
            c = d.contact[i]
            if {int(c.geom1), int(c.geom2)} == {w._cube_geom, w._table_geom}:
                return True
        return False
