"""Camera model vs the facts sheet and vs the renderer."""

import numpy as np
import pytest

from naograsp.perception.camera import CameraIntrinsics


@pytest.mark.parametrize("w,h,f", [(160, 120, 136.1), (320, 240, 272.2), (640, 480, 544.3)])
def test_focal_length_from_published_fov(w, h, f):
    assert CameraIntrinsics.nao(w, h).fx == pytest.approx(f, abs=0.5)


def test_rendered_fov_matches_intrinsics(world):
    m = world.model
    fovy = m.cam_fovy[m.camera("CameraBottom").id]
    fy = 120.0 / np.tan(np.deg2rad(fovy) / 2)  # MuJoCo: square pixels from fovy
    assert fy == pytest.approx(272.2, abs=0.5)


def test_known_point_lands_on_rendered_pixel(world):
    """Project the cube's centre (true pose) and find the rendered blue blob's centroid."""
    from naograsp.sim.world import GroundTruth

    world.reset()
    truth = GroundTruth(world)
    img = world.render("CameraBottom", 320, 240).astype(int)
    blue = (img[..., 2] > img[..., 0] + 40) & (img[..., 2] > img[..., 1] + 20)
    assert blue.sum() > 50, "cube not visible in the bottom camera at the default position"
    K = CameraIntrinsics.nao(320, 240)
    # the visible faces' centroid is biased toward the camera; compare the projected corner box
    cMo = truth.cube_in_camera("CameraBottom")
    s = world.cfg.cube.size / 2
    corners = np.array([[x, y, z] for x in (-s, s) for y in (-s, s) for z in (-s, s)])
    pc = corners @ cMo[:3, :3].T + cMo[:3, 3]
    uv = K.project(pc)
    vs, us = np.nonzero(blue)
    assert us.min() == pytest.approx(uv[:, 0].min(), abs=2.0)
    assert us.max() == pytest.approx(uv[:, 0].max(), abs=2.0)
    assert vs.min() == pytest.approx(uv[:, 1].min(), abs=2.0)
    assert vs.max() == pytest.approx(uv[:, 1].max(), abs=2.0)
