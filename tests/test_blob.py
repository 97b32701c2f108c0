"""Blue blob detector: rendered cube against its true projected corners, occlusion, lost cases."""

import numpy as np
import pytest

from naograsp.perception.blob import (
    Blob,
    BlobConfig,
    BlobDetector,
    blob_from_points,
    blue_mask,
    detect_blob,
)
from naograsp.perception.camera import CameraIntrinsics
from naograsp.sim.scene import SceneConfig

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


# --- region of interest -------------------------------------------------------------------------
def _reference_detect(img: np.ndarray) -> Blob | None:
    """The detector as first written: connected components of the whole mask, the largest one,
    then the transitive merge of the pieces within ``merge_gap_px`` of its box."""
    import cv2

    cfg = BlobConfig()
    n, _, stats, _ = cv2.connectedComponentsWithStats(blue_mask(img, cfg), connectivity=8)
    if n <= 1:
        return None
    stats = stats[1:]
    areas = stats[:, cv2.CC_STAT_AREA]
    i = int(np.argmax(areas))
    if areas[i] < cfg.min_area_px:
        return None
    x0, y0, w, h = (int(v) for v in stats[i, :4])
    x1, y1, area, used = x0 + w, y0 + h, int(areas[i]), {i}
    grown = True
    while grown:
        grown = False
        for j, (sx, sy, sw, sh, sa) in enumerate(stats.tolist()):
            if j in used or sa < cfg.merge_min_area_px:
                continue
            if max(sx - x1, x0 - (sx + sw), sy - y1, y0 - (sy + sh), 0) <= cfg.merge_gap_px:
                x0, y0, x1, y1 = min(x0, sx), min(y0, sy), max(x1, sx + sw), max(y1, sy + sh)
                area += sa
                used.add(j)
                grown = True
    return Blob(x0, y0, x1 - x0, y1 - y0, area, len(used))


def _check_sequence(frames, min_roi_fraction: float = 0.0) -> BlobDetector:
    det = BlobDetector()
    for k, img in enumerate(frames):
        ref = _reference_detect(img)
        assert detect_blob(img) == ref, k
        assert det.detect(img) == ref, k
    assert det.roi_frames + det.full_frames == len(frames)
    assert det.roi_frames >= min_roi_fraction * len(frames)
    return det


@pytest.fixture(scope="module")
def trial_frames():
    """Every camera frame of two virtual-thumb trials (the cube alone, then approached, covered
    by the hand, grasped and lifted), one with the paper's realism (pixel noise)."""
    from naograsp.experiment.trial import TrialSettings, run_trial
    from naograsp.sim.sim_robot import SimNao

    get_image = SimNao.get_image
    out = []
    for settings in (
        TrialSettings(method="virtual-thumb"),
        TrialSettings(
            method="virtual-thumb",
            realism="paper",
            seed=3,
            scene=SceneConfig(cube_xy=(-0.02, -0.04)),
        ),
    ):
        frames: list[np.ndarray] = []

        def recording(self, *args, _frames=frames, **kwargs):
            img = get_image(self, *args, **kwargs)
            _frames.append(img.copy())
            return img

        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(SimNao, "get_image", recording)
            rec = run_trial(settings).record
        # the trial got to the grasp: its frames include the hand over the cube
        assert rec["outcome"] in ("success", "missed", "dropped"), rec["outcome"]
        assert rec.get("gt_close_t_s") is not None or rec.get("touched") is not None
        out.append(frames)
    return out


def test_roi_detection_equals_full_image_detection_on_rendered_trials(trial_frames):
    for frames in trial_frames:
        assert len(frames) > 20
        _check_sequence(frames, min_roi_fraction=0.5)


def _scene(
    cube_x: int, cube_y: int, size: int = 40, finger_x: int | None = None, finger_w: int = 5
) -> np.ndarray:
    img = np.full((240, 320, 3), TABLE_RGB, np.uint8)
    img[cube_y : cube_y + size, max(cube_x, 0) : cube_x + size] = CUBE_RGB
    if finger_x is not None:
        img[cube_y - 10 : cube_y + size + 10, finger_x : finger_x + finger_w] = (64, 69, 82)
    return img


def test_roi_follows_a_moving_split_blob():
    # The cube drifts across the image while a finger sweeps across it (one, then two pieces,
    # merged or, with the wider finger, not), and finally leaves through the left border.
    for finger_w in (5, 9):
        frames = [
            _scene(150 - 4 * k, 100 + k, finger_x=140 - 2 * k, finger_w=finger_w) for k in range(45)
        ]
        _check_sequence(frames, min_roi_fraction=0.5)


def test_roi_falls_back_when_a_piece_is_cut_by_its_border():
    first = _scene(100, 60, size=30)
    second = first.copy()
    second[102:140, 100:160] = CUBE_RGB  # 12 px below the box (not merged), crossing the ROI
    det = _check_sequence([first, second])
    assert det.full_frames == 2  # the first frame, then the cut piece
    # The bigger piece now wins, as in the full image.
    assert det.detect(second) == _reference_detect(second)
    assert det.detect(second).bbox == (100, 102, 60, 38)


def test_roi_lost_blob_and_jumps_search_the_whole_image():
    frames = [_scene(60, 60), _scene(60, 60), _scene(250, 180), np.full_like(_scene(0, 0), 200)]
    frames.append(_scene(10, 10))
    det = _check_sequence(frames)
    assert det.roi_frames == 1  # only the second frame; a jump, a loss and a reappearance


def test_roi_ties_go_to_the_full_image_labelling():
    img = np.full((240, 320, 3), TABLE_RGB, np.uint8)
    img[100:120, 100:120] = CUBE_RGB
    img[100:120, 140:160] = CUBE_RGB  # the same area, 20 px away: not merged
    det = _check_sequence([img, img, img])
    assert det.roi_frames == 0


def test_roi_sides_on_the_image_border_are_trusted():
    frames = [_scene(-10, 0), _scene(-9, 0), _scene(-8, 1)]  # cube cut by the image corner
    det = _check_sequence(frames)
    assert det.roi_frames == 2
