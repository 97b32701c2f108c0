"""Where cubes go in a sweep: the part of the table that the bottom camera sees (paper 000,
Fig. 1(c): "the highlighted area marks the field of view of Nao's bottom camera"), with no cut the
paper does not make; the arm's reach inside it is drawn from the kinematics
(naograsp.experiment.reach), not used to cut it.

The camera's footprint needs a simulated world (its camera pose); a sweep computes it once
(`sweep_geometry`) and passes it to everything that needs it: its positions, the region, the map.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from matplotlib.path import Path as MplPath
from matplotlib.transforms import Bbox

from naograsp.experiment.config import NaograspConfig, scene_config
from naograsp.perception.camera import CameraIntrinsics


def camera_footprint(table_height: float, head: tuple[float, float] | None = None) -> np.ndarray:
    """Corners (x, y) in F_n of the bottom camera's 320x240 view on the table plane, at the
    start posture with the head at `head` = (yaw, pitch) if given. Uses the simulator's camera
    pose: for planning and plotting, never a controller input."""
    from naograsp.kinematics.model import default_kinematics
    from naograsp.robot.postures import posture
    from naograsp.sim.scene import SceneConfig
    from naograsp.sim.world import GroundTruth, SimWorld

    world = SimWorld(SceneConfig())
    kin = default_kinematics()
    q = posture("SitReady")
    if head is not None:
        q = q | {"HeadYaw": head[0], "HeadPitch": head[1]}
    kin.update(np.array([q.get(n, 0.0) for n in kin.joint_names]))
    T = GroundTruth(world).torso_pose() @ kin.pose("CameraBottom_optical_frame")
    K = CameraIntrinsics.nao(320, 240)
    pts = []
    for u, v in ((0, 0), (K.width, 0), (K.width, K.height), (0, K.height)):
        d = T[:3, :3] @ np.array([(u - K.cx) / K.fx, (v - K.cy) / K.fy, 1.0])
        dz = min(d[2], -1e-3)  # a ray above the horizon: cut it 0.6 m away
        s = min((table_height - T[2, 3]) / dz, 0.6 / max(np.linalg.norm(d[:2]), 1e-9))
        pts.append(T[:3, 3] + s * d)
    return np.array(pts)[:, :2]


def sweep_region(
    table_extent: tuple[float, float, float, float], cube_size: float, footprint: np.ndarray
) -> np.ndarray:
    """Polygon (x, y) of cube positions: camera footprint ∩ table (less half a cube)."""
    x0, x1, y0, y1 = table_extent
    m = cube_size / 2 + 0.005
    box = Bbox([[x0 + m, y0 + m], [x1 - m, y1 - m]])
    fp = footprint
    path = MplPath(np.vstack([fp, fp[:1]]), closed=True).clip_to_bbox(box)
    verts = path.vertices
    if len(verts) and np.allclose(verts[0], verts[-1]):
        verts = verts[:-1]
    return np.asarray(verts, dtype=float)


def method_head_pose(cfg: NaograspConfig) -> tuple[float, float] | None:
    """The head pose the method looks from while it finds the cube (None: the start posture;
    the method's own answer, ``methods.registry.head_pose``)."""
    from naograsp.experiment.config import method_section
    from naograsp.methods import registry

    name = cfg.trial.method
    return registry.head_pose(name, registry.load_config(name, method_section(cfg, name)))


def method_footprint(cfg: NaograspConfig) -> np.ndarray:
    """The bottom camera's view on the table from the method's head pose (`camera_footprint`)."""
    return camera_footprint(cfg.scene.table_height, method_head_pose(cfg))


def campaign_region(cfg: NaograspConfig, footprint: np.ndarray | None = None) -> np.ndarray:
    """The cube positions' polygon: ``[campaign] region``, else the method's view of the table
    (`sweep_region` of ``footprint``, computed here if not given)."""
    if cfg.campaign.region is not None:
        return np.asarray(cfg.campaign.region, dtype=float)
    scene = scene_config(cfg)
    if footprint is None:
        footprint = method_footprint(cfg)
    return sweep_region(scene.table.extent, scene.cube.size, footprint)


@dataclass(frozen=True)
class SweepGeometry:
    """What a sweep's positions and map are drawn from, computed once per sweep: the bottom
    camera's view on the table (`footprint`, corners in F_n) and the sampled `region`."""

    footprint: np.ndarray
    region: np.ndarray


def sweep_geometry(cfg: NaograspConfig) -> SweepGeometry:
    """The sweep's footprint (one simulated world) and the region cut from it."""
    footprint = method_footprint(cfg)
    return SweepGeometry(footprint, campaign_region(cfg, footprint))


@lru_cache(maxsize=2)
def shoulder_xy(side: str = "R") -> tuple[float, float]:
    """(x, y) in F_n of the shoulder joint (frame `<side>ShoulderPitch`) at the seated start.

    Kinematics only: the torso's pose in F_n from the Sit posture's soles (sim.scene.sit_torso_pose,
    the pose the simulator welds the torso at) and the shoulder in the torso frame from Pinocchio
    (fixed in the torso: no joint moves it)."""
    import pinocchio as pin

    from naograsp.kinematics.model import NaoKinematics
    from naograsp.sim.scene import sit_torso_pose

    p, quat = sit_torso_pose()  # quat as MuJoCo writes it: (w, x, y, z)
    R = pin.Quaternion(*map(float, quat)).normalized().toRotationMatrix()
    kin = NaoKinematics()  # a private instance: the shared one's configuration is left alone
    kin.update(np.zeros(kin.nq))
    xy = (R @ kin.pose(f"{side}ShoulderPitch")[:3, 3] + p)[:2]
    return float(xy[0]), float(xy[1])
