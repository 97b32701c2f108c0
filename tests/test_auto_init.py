"""The automatic initial pose (perception.auto_init: blob -> visible corners -> PnP, accepted
through the tracker) on MuJoCo renders of the model-based method's start view; expected poses
from the simulator's truth, the cube's symmetries from their definition (rotations about one
axis by multiples of 90 deg)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from naograsp.experiment.trial import TrialSettings, run_trial
from naograsp.perception.auto_init import CUBE_SYMMETRIES, candidates, cube_pose_distance
from naograsp.perception.camera import CameraIntrinsics
from naograsp.perception.pose_source import InitialisationFailed, TrackerPoseSource
from naograsp.sim.scene import SceneConfig
from naograsp.sim.world import GroundTruth, SimWorld

INTR = CameraIntrinsics.nao(320, 240)
START = {"HeadYaw": -0.57, "HeadPitch": 0.11}  # configs/mbt.toml [servo] start_head_rad


def _view(world: SimWorld, xy, yaw) -> tuple[np.ndarray, np.ndarray]:
    world.reset(SceneConfig(cube_xy=xy, cube_yaw=yaw), start_joints=START)
    return world.render("CameraBottom", 320, 240), GroundTruth(world).cube_in_camera()


def _rot(axis, deg) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = pin.exp3(np.deg2rad(deg) * np.asarray(axis, float))
    return T


def test_cube_symmetries():
    assert len(CUBE_SYMMETRIES) == 24  # the rotation group of the cube
    A = np.eye(4)
    A[:3, 3] = (0.01, 0.02, 0.3)
    for axis in np.eye(3):
        assert cube_pose_distance(A, A @ _rot(axis, 90))[1] == pytest.approx(0.0, abs=1e-6)
        assert cube_pose_distance(A, A @ _rot(axis, 30))[1] == pytest.approx(30.0, abs=1e-6)
        assert cube_pose_distance(A, A @ _rot(axis, 60))[1] == pytest.approx(30.0, abs=1e-6)
    # 120 deg about a body diagonal maps the cube onto itself
    assert cube_pose_distance(A, A @ _rot(np.ones(3) / np.sqrt(3), 120))[1] < 1e-6
    B = A.copy()
    B[:3, 3] += (0.003, 0.0, 0.004)
    assert cube_pose_distance(A, B)[0] == pytest.approx(0.005)


@pytest.mark.parametrize(
    "xy,yaw",
    [((0.0, -0.10), 0.0), ((0.03, -0.12), 0.4), ((-0.02, -0.08), -0.6), ((0.0, -0.10), 0.78)],
)
def test_best_candidate_is_the_true_pose(world, xy, yaw):
    img, cMo = _view(world, xy, yaw)
    cands = candidates(img, INTR, 0.03)
    assert cands, "no candidate"
    dt, dr = cube_pose_distance(cands[0].cMo, cMo)
    assert dt <= 0.002 and dr <= 2.0  # the click initialisation's median: 2.3 mm / 2.5 deg
    assert cands[0].reprojection_px < 1.0
    assert len(cands[0].model_corners) == 6  # a hexagon silhouette


def test_nothing_blue_nothing_proposed():
    grey = np.full((240, 320, 3), 128, np.uint8)
    assert candidates(grey, INTR, 0.03) == []
    src = TrackerPoseSource(0.03, INTR, None, initialiser=lambda im: candidates(im, INTR, 0.03))
    with pytest.raises(InitialisationFailed, match="no pose fits"):
        src.start(grey)


def test_only_a_pose_the_tracker_accepts_is_taken(world):
    """A proposal far from the cube is refused by the tracker: no initial pose from it."""
    img, cMo = _view(world, (0.0, -0.10), 0.0)
    good = candidates(img, INTR, 0.03)
    M = cMo.copy()
    M[:3, 3] += (0.06, 0.04, 0.0)  # 7 cm aside
    far = dataclasses.replace(good[0], cMo=M)
    src = TrackerPoseSource(0.03, INTR, None, initialiser=lambda im: [far])
    with pytest.raises(InitialisationFailed, match="accepted none"):
        src.start(img)
    src = TrackerPoseSource(0.03, INTR, None, initialiser=lambda im: [far, good[0]])
    est = src.start(img)
    assert est.ok and src.init_info["init_choice"] == 1
    dt, dr = cube_pose_distance(est.cMo, cMo)
    assert dt <= 0.002 and dr <= 2.0


def test_mbt_trial_with_the_automatic_initialiser_is_scored_against_the_start_truth():
    st = TrialSettings(method="mbt", method_config={"tracker": {"init": "auto"}})
    rec = run_trial(st, keep_frames=False).record
    assert rec["init_mode"] == "auto"
    # scored against the truth at the first image (no click), up to the cube's symmetries
    assert rec["init_pose_error_mm"] <= 2.0 and rec["init_pose_error_deg"] <= 2.0
    assert rec["outcome"] != "lost_target"


def test_unknown_init_mode_is_refused():
    from naograsp.methods.mbt import MbtConfig

    with pytest.raises(ValueError, match="tracker.init"):
        MbtConfig.from_dict({"tracker": {"init": "guess"}})
