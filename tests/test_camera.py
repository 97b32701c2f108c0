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
    from naograsp.sim.scene import SceneConfig
    from naograsp.sim.world import GroundTruth

    # A cube wholly inside the start view (the default position is at its top edge): the first
    # position on a 2 cm grid whose projected corners are all >= 15 px inside the image.
    cfg, K = world.cfg, CameraIntrinsics.nao(320, 240)
    s = cfg.cube.size / 2
    corners = np.array([[x, y, z] for x in (-s, s) for y in (-s, s) for z in (-s, s)])
    for xy in ((x, y) for x in np.arange(-0.06, 0.06, 0.02) for y in np.arange(-0.12, 0.04, 0.02)):
        world.reset(SceneConfig(table=cfg.table, cube=cfg.cube, cube_xy=xy))
        truth = GroundTruth(world)
        cMo = truth.cube_in_camera("CameraBottom")
        uv = K.project(corners @ cMo[:3, :3].T + cMo[:3, 3])
        if uv.min() >= 15 and (uv[:, 0].max() <= 305) and (uv[:, 1].max() <= 225):
            break
    else:
        pytest.fail("no position on the grid shows the whole cube")
    img = world.render("CameraBottom", 320, 240).astype(int)
    world.reset(SceneConfig(table=cfg.table, cube=cfg.cube))  # the shared world back to default
    blue = (img[..., 2] > img[..., 0] + 40) & (img[..., 2] > img[..., 1] + 20)
    assert blue.sum() > 50, "cube not visible in the bottom camera"
    vs, us = np.nonzero(blue)
    assert us.min() == pytest.approx(uv[:, 0].min(), abs=2.0)
    assert us.max() == pytest.approx(uv[:, 0].max(), abs=2.0)
    assert vs.min() == pytest.approx(uv[:, 1].min(), abs=2.0)
    assert vs.max() == pytest.approx(uv[:, 1].max(), abs=2.0)


def test_projection_of_one_point_is_the_vectorised_one():
    """The one-point fast path of ``project`` gives the array path's pixels, bit for bit."""
    import numpy as np

    from naograsp.perception.camera import CameraIntrinsics

    cam = CameraIntrinsics.nao(320, 240)
    rng = np.random.default_rng(11)
    P = rng.normal(size=(500, 3)) * [0.1, 0.1, 0.3] + [0.0, 0.0, 0.4]
    many = cam.project(P)
    for p, uv in zip(P, many, strict=True):
        assert np.array_equal(cam.project(p), uv)
    with np.errstate(divide="ignore", invalid="ignore"):
        assert np.all(~np.isfinite(cam.project(np.array([1.0, 2.0, 0.0]))))
