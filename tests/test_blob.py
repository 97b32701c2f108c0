"""Blue blob detector: rendered cube against its true projected corners, occlusion, lost cases."""

import numpy as np
import pytest

from naograsp.perception.blob import Blob, BlobConfig, blob_from_points, blue_mask, detect_blob
from naograsp.perception.camera import CameraIntrinsics

CUBE_RGB = (26, 64, 217)  # rgba (0.10, 0.25, 0.85)
TABLE_RGB = (204, 173, 128)


def _corners_px(truth, K, size=0.03):
    M = truth.cube_in_camera("CameraBottom")
    h = size / 2
    c = np.array([[x, y, z] for x in (-h, h) for y in (-h, h) for z in (-h, h)])
    return K.project(c @ M[:3, :3].T + M[:3, 3])


@pytest.fixture(scope="module")
def world():
    from naograsp.sim.world import SimWorld

    return SimWorld()


@pytest.mark.parametrize("xy", [(0.0, -0.10), (-0.03, -0.12), (0.02, -0.05)])
def test_bbox_matches_projected_corners(world, xy):
    from naograsp.sim.sim_robot import SimNao
    from naograsp.sim.world import GroundTruth

    world.reset()
    world.place_cube(xy, 0.0)
    robot = SimNao(world)
    robot.set_angles(("HeadYaw", "HeadPitch"), np.array([-0.5, 0.15]), 1.0)
    for _ in range(8):
        robot.wait_cycle()
    img = robot.get_image("CameraBottom", "320x240")
    K = robot.intrinsics("CameraBottom", "320x240")
    uv = _corners_px(GroundTruth(world), K)
    blob = detect_blob(img)
    assert blob is not None and blob.n_components == 1
    u0, v0, u1, v1 = blob.extent
    # the bottom of the cube is in view; its top can be hidden by the raised arm at some positions
    np.testing.assert_allclose(
        [u0, u1, v1], [uv[:, 0].min(), uv[:, 0].max(), uv[:, 1].max()], atol=2.0
    )
    assert v0 >= uv[:, 1].min() - 2.0


def test_split_blob_is_merged():
    img = np.full((240, 320, 3), TABLE_RGB, np.uint8)
    img[100:160, 100:160] = CUBE_RGB
    img[100:160, 127:133] = (64, 69, 82)  # a dark grey finger across the cube
    blob = detect_blob(img)
    assert blob is not None
    assert blob.n_components == 2
    assert blob.bbox == (100, 100, 60, 60)
    np.testing.assert_allclose(blob.bottom_centre, [129.5, 159.5])


def test_largest_blob_wins_and_far_pieces_are_not_merged():
    img = np.full((240, 320, 3), TABLE_RGB, np.uint8)
    img[100:150, 100:150] = CUBE_RGB
    img[10:20, 250:260] = CUBE_RGB  # another blue thing, far away
    blob = detect_blob(img)
    assert blob is not None and blob.bbox == (100, 100, 50, 50) and blob.n_components == 1


def test_no_blob_and_noise():
    img = np.full((240, 320, 3), TABLE_RGB, np.uint8)
    assert detect_blob(img) is None
    img[50:53, 50:53] = CUBE_RGB  # 9 px: below min_area and removed by the opening
    assert detect_blob(img) is None
    rng = np.random.default_rng(0)
    table = np.full((240, 320, 3), TABLE_RGB, np.uint8)
    noisy = np.clip(table + rng.normal(0, 3.0, img.shape), 0, 255).astype(np.uint8)
    assert blue_mask(noisy).sum() == 0


def test_thresholds_are_configurable():
    img = np.full((240, 320, 3), TABLE_RGB, np.uint8)
    img[100:110, 100:110] = CUBE_RGB
    assert detect_blob(img) is not None
    assert detect_blob(img, BlobConfig(min_area_px=200)) is None


def test_blob_from_points_clips_to_image():
    K = CameraIntrinsics.nao()
    b = blob_from_points(np.array([[-10.0, 20.2], [30.4, 40.6]]), K.width, K.height)
    # pixel i is filled when its centre i lies inside: columns 0..30, rows 21..40
    assert b == Blob(0, 21, 31, 20, 31 * 20, 1)
    assert blob_from_points(np.array([[400.0, 20.0], [420.0, 40.0]]), K.width, K.height) is None
