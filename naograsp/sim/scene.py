"""The scene: Nao seated in its Sit posture behind a table, a foam cube on the table.

Composed with MuJoCo's model-editing API (MjSpec) around the standalone scenes/nao.xml, so a trial
changes cube pose, table height or tilt without editing XML.

World frame = the papers' F_n: on the ground between the feet, x forward, y left, z up. The torso
is fixed in the world (base welded) in the orientation that puts the right sole flat on the ground
in the Sit posture, so "the table is parallel to the feet" (paper 000) holds exactly for a level
table.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from naograsp.paths import NAO_XML
from naograsp.robot.postures import posture


@dataclass(frozen=True)
class CubeConfig:
    # Chosen: a 3 cm foam cube. The papers give no size; 3 cm fits between Nao's open fingers and
    # thumb (4.4 cm gap where the cube sits) and what its short thumb can reach round.
    size: float = 0.03
    rgba: tuple[float, float, float, float] = (0.10, 0.25, 0.85, 1.0)  # blue, as in paper 000
    mass: float = 0.01  # chosen: a 3 cm cube of dense packaging foam (~370 kg/m^3)
    friction: float = 1.0  # foam on rubber fingertips
    # Soft contact for foam: 10 ms time constant, critically damped; solimp lets it sink ~1 mm.
    solref: tuple[float, float] = (0.01, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.95, 0.99, 0.001, 0.5, 2.0)


@dataclass(frozen=True)
class TableConfig:
    # Chosen: top at 16 cm, just above the seated Nao's knees (14.7 cm) so the legs go under it, and
    # low enough that the right hand reaches it with the fingers and thumb side by side (the grasp
    # needs the wrist's z axis horizontal); see docs in README "Scene".
    height: float = 0.16
    tilt_deg: tuple[float, float] = (0.0, 0.0)  # rotation about world x, then y
    # A tilted table pivots about this point of its top (F_n): the configured height is the height
    # measured where the robot works, in front of the right hand.
    tilt_pivot_xy: tuple[float, float] = (0.0, -0.10)
    # Top extent in F_n (x from, x to, y from, y to).
    extent: tuple[float, float, float, float] = (-0.09, 0.22, -0.30, 0.30)
    thickness: float = 0.012
    rgba: tuple[float, float, float, float] = (0.80, 0.68, 0.50, 1.0)
    friction: float = 0.8


@dataclass(frozen=True)
class SceneConfig:
    table: TableConfig = field(default_factory=TableConfig)
    cube: CubeConfig = field(default_factory=CubeConfig)
    cube_xy: tuple[float, float] = (0.0, -0.10)  # in front of the right hand
    cube_yaw: float = 0.0
    timestep: float = 0.002  # 500 Hz physics, 25 sub-steps per 20 Hz control cycle
    # Contact model chosen for holding a light cube in a weak pincer hand: elliptic cones with a
    # high impratio make friction as stiff as the normal direction (no slow slip out of the
    # fingers), condim 4 adds torsional friction so the cube does not spin about the finger axis,
    # and noslip iterations remove the residual creep of soft contacts.
    cone: str = "elliptic"
    impratio: float = 10.0
    noslip_iterations: int = 3
    condim: int = 4


def sit_torso_pose() -> tuple[np.ndarray, np.ndarray]:
    """World position and quaternion of the torso that seat Nao with its right sole on the ground.

    The torso's forward axis, projected on the ground, is world x; the midpoint of the two soles
    is at the world origin (x, y), the right sole at z = 0."""
    m = mujoco.MjModel.from_xml_path(str(NAO_XML))
    d = mujoco.MjData(m)
    q = posture("Sit")
    for i in range(m.njnt):
        d.qpos[m.jnt_qposadr[i]] = q.get(m.joint(i).name, 0.0)
    mujoco.mj_kinematics(m, d)
    r_sole, l_sole = m.site("r_sole").id, m.site("l_sole").id
    up = d.site_xmat[r_sole].reshape(3, 3)[:, 2]  # world up, in torso coordinates
    fwd = np.array([1.0, 0.0, 0.0]) - up[0] * up
    fwd /= np.linalg.norm(fwd)
    R_torso_world = np.column_stack([fwd, np.cross(up, fwd), up])
    R_world_torso = R_torso_world.T
    mid = 0.5 * (d.site_xpos[r_sole] + d.site_xpos[l_sole])
    p = -R_world_torso @ mid
    p[2] = -(R_world_torso @ d.site_xpos[r_sole])[2]
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, R_world_torso.flatten())
    return p, quat


def table_rotation(tilt_deg: tuple[float, float]) -> np.ndarray:
    ax, ay = np.deg2rad(tilt_deg)
    cx, sx, cy, sy = np.cos(ax), np.sin(ax), np.cos(ay), np.sin(ay)
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    return Rx @ Ry


def table_surface_z(cfg: TableConfig, xy: tuple[float, float]) -> float:
    """Height of the (possibly tilted) table top above the ground at (x, y) of F_n."""
    n = table_rotation(cfg.tilt_deg)[:, 2]
    px, py = cfg.tilt_pivot_xy
    # plane through (px, py, height) with normal n
    return cfg.height - (n[0] * (xy[0] - px) + n[1] * (xy[1] - py)) / n[2]


def table_pose(cfg: TableConfig) -> tuple[np.ndarray, np.ndarray]:
    """Position of the table top's centre and the table's quaternion, tilted about the pivot."""
    R = table_rotation(cfg.tilt_deg)
    x0, x1, y0, y1 = cfg.extent
    centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2, cfg.height])
    pivot = np.array([*cfg.tilt_pivot_xy, cfg.height])
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, R.flatten())
    return pivot + R @ (centre - pivot), quat


def on_table(cfg: SceneConfig, xy: tuple[float, float], margin: float | None = None) -> bool:
    m = cfg.cube.size / 2 if margin is None else margin
    x0, x1, y0, y1 = cfg.table.extent
    return x0 + m <= xy[0] <= x1 - m and y0 + m <= xy[1] <= y1 - m


def build_spec(cfg: SceneConfig) -> mujoco.MjSpec:
    """The scene: the robot model (scenes/nao.xml) seated on the floor, lights, the table, the
    cube and a third-person camera."""
    spec = mujoco.MjSpec.from_file(str(NAO_XML))
    spec.modelname = "nao_table_scene"
    _set_options(spec, cfg)
    pos, quat = sit_torso_pose()
    torso = spec.body("torso")
    torso.pos = pos
    torso.quat = quat
    wb = spec.worldbody
    _add_lights_and_floor(spec)
    R = _add_table(wb, cfg)
    _add_cube(wb, cfg, R)
    # Third-person camera looking at the robot and the table from the front-left.
    eye, target = np.array([0.42, 0.22, 0.42]), np.array([-0.06, -0.07, 0.17])
    wb.add_camera(name="overview", pos=eye, xyaxes=_look_at_xyaxes(eye, target), fovy=50)
    return spec


def _set_options(spec: mujoco.MjSpec, cfg: SceneConfig) -> None:
    """Solver and rendering options."""
    spec.option.timestep = cfg.timestep
    spec.option.cone = (
        mujoco.mjtCone.mjCONE_ELLIPTIC
        if cfg.cone == "elliptic"
        else mujoco.mjtCone.mjCONE_PYRAMIDAL
    )
    spec.option.impratio = cfg.impratio
    spec.option.noslip_iterations = cfg.noslip_iterations
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    spec.visual.quality.shadowsize = 0  # shadow maps dominate software-rendering cost
    spec.visual.quality.offsamples = 0  # no multisampling
    # Coarser tessellation of capsules and spheres: 2x the software-rendering rate, no visible
    # change at 320x240.
    spec.visual.quality.numslices = 12
    spec.visual.quality.numstacks = 6


def _add_lights_and_floor(spec: mujoco.MjSpec) -> None:
    """Two lights without shadows, the headlight and the floor plane."""
    wb = spec.worldbody
    wb.add_light(
        name="sun",
        pos=[0.3, 0.0, 1.5],
        dir=[-0.2, 0.0, -1.0],
        diffuse=[0.7, 0.7, 0.7],
        castshadow=False,
    )
    wb.add_light(
        name="fill",
        pos=[-0.5, 0.5, 1.0],
        dir=[0.5, -0.3, -1.0],
        diffuse=[0.3, 0.3, 0.3],
        castshadow=False,
    )
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.2, 0.2, 0.2]
    wb.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[2, 2, 0.1],
        rgba=[0.55, 0.57, 0.6, 1],
        contype=1,
        conaffinity=1,
    )


def _add_table(wb: mujoco.MjsBody, cfg: SceneConfig) -> np.ndarray:
    """The table top and legs; returns the top's rotation (its tilt)."""
    t = cfg.table
    R = table_rotation(t.tilt_deg)
    x0, x1, y0, y1 = t.extent
    centre_top = np.array([(x0 + x1) / 2, (y0 + y1) / 2, t.height])
    table_pos, tq = table_pose(t)
    table = wb.add_body(name="table", pos=table_pos, quat=tq)
    table.add_geom(
        name="table_top",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=[0, 0, -t.thickness / 2],
        size=[(x1 - x0) / 2, (y1 - y0) / 2, t.thickness / 2],
        rgba=list(t.rgba),
        friction=[t.friction, 0.005, 0.0001],
        contype=1,
        conaffinity=3,
        condim=cfg.condim,
    )
    for sx in (x0 + 0.02, x1 - 0.02):
        for sy in (y0 + 0.02, y1 - 0.02):
            leg_h = t.height - t.thickness
            table.add_geom(
                type=mujoco.mjtGeom.mjGEOM_BOX,
                pos=[sx - centre_top[0], sy - centre_top[1], -t.thickness - leg_h / 2],
                size=[0.012, 0.012, leg_h / 2],
                rgba=list(t.rgba),
                contype=0,
                conaffinity=0,
            )
    return R


def _add_cube(wb: mujoco.MjsBody, cfg: SceneConfig, R: np.ndarray) -> None:
    """The foam cube on the table top (tilted with it), free to move."""
    c = cfg.cube
    z = table_surface_z(cfg.table, cfg.cube_xy) + c.size / 2 + 1e-4
    cq = np.zeros(4)
    R_cube = R @ np.array(
        [
            [np.cos(cfg.cube_yaw), -np.sin(cfg.cube_yaw), 0],
            [np.sin(cfg.cube_yaw), np.cos(cfg.cube_yaw), 0],
            [0, 0, 1],
        ]
    )
    mujoco.mju_mat2Quat(cq, R_cube.flatten())
    cube = wb.add_body(name="cube", pos=[cfg.cube_xy[0], cfg.cube_xy[1], z], quat=cq)
    cube.add_freejoint(name="cube_free")
    cube.add_geom(
        name="cube_geom",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[c.size / 2] * 3,
        rgba=list(c.rgba),
        mass=c.mass,
        friction=[c.friction, 0.005, 0.0001],
        solref=list(c.solref),
        solimp=list(c.solimp),
        condim=cfg.condim,
        contype=1,
        conaffinity=3,
    )
    cube.add_site(name="cube_centre", size=[0.003] * 3)


def _look_at_xyaxes(eye: np.ndarray, target: np.ndarray) -> list[float]:
    fwd = target - eye
    fwd /= np.linalg.norm(fwd)
    x = np.cross(fwd, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(x, fwd)
    return [*x, *y]


def build_model(cfg: SceneConfig) -> mujoco.MjModel:
    return build_spec(cfg).compile()
