"""The edge tracker on MuJoCo renders: accuracy on a static cube at 320x240 (issue target
<= 3 mm and <= 2 deg), expectations from the simulator's true pose."""

import numpy as np
import pinocchio as pin
import pytest

from naograsp.perception.camera import CameraIntrinsics
from naograsp.perception.edges import BoxModel, EdgeTracker, TrackerConfig, pose_distance
from naograsp.sim.scene import SceneConfig
from naograsp.sim.world import GroundTruth, SimWorld


def _perturbed(cMo, dt_m, dr_deg, rng):
    """cMo moved by dt_m along a random axis and rotated dr_deg about another."""
    a = rng.normal(size=3)
    b = rng.normal(size=3)
    M = np.eye(4)
    M[:3, :3] = pin.exp3(np.deg2rad(dr_deg) * b / np.linalg.norm(b))
    M[:3, 3] = dt_m * a / np.linalg.norm(a)
    out = cMo @ M
    return out


@pytest.mark.parametrize(
    "xy,yaw", [((0.0, -0.10), 0.0), ((0.03, -0.06), 0.4), ((-0.02, -0.14), -0.3)]
)
def test_static_cube_accuracy_on_rendered_images(xy, yaw):
    world = SimWorld(SceneConfig())
    # the model-based method's view (configs/mbt.toml [servo] start_head_rad)
    world.reset(
        SceneConfig(cube_xy=xy, cube_yaw=yaw), start_joints={"HeadYaw": -0.57, "HeadPitch": 0.11}
    )
    world.step(100)
    img = world.render("CameraBottom", 320, 240)
    cMo = GroundTruth(world).cube_in_camera("CameraBottom")
    rng = np.random.default_rng(3)
    worst_t, worst_r = 0.0, 0.0
    for _ in range(3):
        tracker = EdgeTracker(
            BoxModel(world.cfg.cube.size), CameraIntrinsics.nao(320, 240), TrackerConfig()
        )
        tracker.init(_perturbed(cMo, 0.005, 3.0, rng), img)
        for _ in range(5):
            res = tracker.track(img)
        assert res.ok
        dt, dr = pose_distance(res.cMo, cMo)
        worst_t, worst_r = max(worst_t, dt), max(worst_r, dr)
    assert worst_t <= 0.003
    assert worst_r <= 2.0
