"""The model-based servo acts only on poses the image confirmed (issue 9).

* the click stand-in and PnP: exact clicks give the pose back; which corners are clickable is
  checked against the rendered image and the box's own geometry;
* real rendered trials (run_trial): a cube the camera cannot see at t = 0, or an image that shows
  nothing the tracker can lock on, ends ``lost_target`` with the robot unmoved; a cube carried
  10 cm away by the simulator after the tracker locked on is never grasped at its old place;
  the default trial confirms on its first image, coasts briefly, and the initial poses are
  scored against the simulator's truth.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pinocchio as pin
import pytest

from naograsp.experiment.trial import TrialSettings, build_method, run_trial
from naograsp.methods.mbt import MbtConfig, MbtMethod
from naograsp.perception.camera import CameraIntrinsics
from naograsp.perception.click_init import box_corners, click_points, pose_from_clicks
from naograsp.perception.edges import BoxModel, pose_distance
from naograsp.sim.scene import SceneConfig
from naograsp.sim.world import GroundTruth, SimWorld

CAM = CameraIntrinsics.nao(320, 240)
HEAD_ARM = (
    "HeadYaw",
    "HeadPitch",
    "RShoulderPitch",
    "RShoulderRoll",
    "RElbowYaw",
    "RElbowRoll",
    "RWristYaw",
)


# ------------------------------------------------------------------------------ clicks and PnP


def _pose(t, rotvec) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = pin.exp3(np.asarray(rotvec, dtype=float))
    T[:3, 3] = t
    return T


@pytest.mark.parametrize("which, n_solutions", [("corners", 1), ("top", 2)])
def test_pnp_on_exact_clicks_returns_the_pose_that_made_them(which, n_solutions):
    T = _pose([0.02, -0.01, 0.24], [2.1, -0.4, 0.3])  # a cube 24 cm away, seen from above
    P = click_points(0.03, which)
    uv = CAM.project(P @ T[:3, :3].T + T[:3, 3])
    sols = pose_from_clicks(P, uv, CAM)
    assert len(sols) == n_solutions  # the top face alone: both poses of the planar ambiguity
    dt, dr = pose_distance(sols[0].cMo, T)
    assert dt < 1e-6 and dr < 1e-4 and sols[0].reprojection_px < 1e-6
    if n_solutions == 2:
        assert sols[1].reprojection_px > sols[0].reprojection_px
    with pytest.raises(ValueError, match="at least 4"):
        pose_from_clicks(P[:3], uv[:3], CAM)


def test_clickable_corners_are_the_ones_the_rendered_image_shows():
    """At (-0.02, -0.14) the thumb hangs in front of one top corner. A corner is clickable iff a
    face it belongs to faces the camera (convex box: else the cube hides it) and the rendered
    pixel there is the cube's (else something else is in front)."""
    world = SimWorld(SceneConfig())
    head = MbtMethod(MbtConfig.default()).start_joints  # the mbt's view of the cube
    world.reset(SceneConfig(cube_xy=(-0.02, -0.14)), start_joints=head)
    truth = GroundTruth(world)
    img = world.render("CameraBottom", 320, 240).astype(int)
    uv, visible = truth.cube_points_in_image("CameraBottom", 320, 240, box_corners(0.03))
    box = BoxModel(0.03)
    front = box.face_cosines(truth.cube_in_camera("CameraBottom")) > 0.0

    def cube_coloured(px):  # the blue cube (the table is beige, the robot grey)
        return px[2] > 100 and px[2] > px[0] + 60

    hidden_by_other = 0
    for i, (p, vis) in enumerate(zip(uv, visible, strict=True)):
        faces_me = any(front[f] for f in range(6) if i in box.faces[f])
        u, v = np.round(p).astype(int)
        if not faces_me:
            assert not vis, f"corner {i} is behind the cube"
        elif vis:
            patch = img[v - 1 : v + 2, u - 1 : u + 2].reshape(-1, 3)
            assert any(cube_coloured(px) for px in patch), f"corner {i}"
        else:
            assert not cube_coloured(img[v, u]), f"corner {i}"
            hidden_by_other += 1
    assert hidden_by_other == 1  # the thumb's
    assert visible.sum() == 6


# ------------------------------------------------------------------------ closed-loop trials


def _mbt(**kw) -> TrialSettings:
    if "cube_xy" in kw:
        kw["scene"] = SceneConfig(cube_xy=kw.pop("cube_xy"))
    return TrialSettings(method="mbt", **kw)


@pytest.mark.parametrize("xy, n_clicks", [((0.0, 0.15), 0), ((0.0, -0.20), 3)])
def test_cube_the_camera_cannot_see_at_t0_is_lost_target_before_anything_moves(xy, n_clicks):
    # (0, 0.15): outside the bottom camera's view; (0, -0.20): at the edge of the frame, under
    # the hand: 3 corners visible (SoftBank's URDF hand, its straight open fingers, hides one
    # fewer than the earlier model's upturned ones did), fewer than PnP's 4
    rec = run_trial(_mbt(cube_xy=xy), keep_frames=False).record
    assert rec["outcome"] == "lost_target"
    assert rec["lost_reason"].startswith(f"initialisation: {n_clicks} of 8 model points")
    assert rec["init_clicks"] == n_clicks
    assert rec["steps"] == 0 and rec["sim_time_s"] == 0.0  # no control period ran at all


def test_image_with_nothing_to_lock_on_is_lost_target_and_the_robot_never_moves():
    """The cube is where the clicks say (the simulator sees its corners) but the camera frames
    show nothing (a flat image): the tracker cannot confirm the click pose, the tasks never start,
    and after servo.confirm_timeout_s the trial is lost_target."""
    settings = _mbt()
    method = build_method(settings)
    method.image_hook = lambda t, img: np.full_like(img, int(img.mean()))
    out = run_trial(settings, method=method, keep_frames=False)
    rec, rows = out.record, out.trace.rows
    assert rec["outcome"] == "lost_target"
    assert rec["lost_reason"].startswith("no pose confirmed by the image within 1 s")
    assert rec["confirmed_at_s"] is None and rec["confirmed_share"] is None
    timeout = MbtConfig.default().servo.confirm_timeout_s
    assert rows[-1]["t"] == pytest.approx(timeout, abs=1e-6)
    assert not any(r["confirmed"] for r in rows)
    for name in HEAD_ARM:  # ideal encoders: the true angles
        q = [r[f"q_{name}"] for r in rows]
        assert max(q) - min(q) < 1e-3, name
    assert rec["tracker_lost_frames"] == rec["tracker_frames"] > 0


@pytest.mark.parametrize("t_move", [0.5, 2.5])
def test_cube_carried_away_after_lock_on_is_not_grasped_at_its_old_place(t_move):
    """Exponential gain: pre-grasp until ~1.9 s, then the grasp approach. At t_move the simulator
    carries the cube 10 cm away (still in view) between two frames."""
    moved = (0.10, -0.10)
    settings = _mbt(cube_xy=(0.0, -0.10), gain="exponential")
    events = [(t_move, lambda w: w.carry_cube(moved))]
    out = run_trial(settings, keep_frames=False, sim_events=events)
    rec, rows = out.record, out.trace.rows
    assert rec["confirmed_at_s"] == 0.0  # locked on before the move
    phase_at_move = next(r["phase"] for r in rows if r["t"] >= t_move)
    assert phase_at_move == ("pregrasp" if t_move < 1.0 else "grasp")
    # Never closed on the old place: lost_target, the hand still open.
    assert rec["outcome"] == "lost_target"
    assert rec["final_phase"] in ("pregrasp", "grasp")
    assert "no confirmed pose" in rec["lost_reason"]
    after = [r for r in rows if r["t"] >= t_move]
    assert not any(r["confirmed"] for r in after)
    bound = getattr(MbtConfig.default().servo, f"max_coast_{rec['final_phase']}_s")
    assert rows[-1]["t"] - t_move <= bound + 0.05 + 1e-6


def test_default_trial_confirms_on_its_first_image_and_scores_the_initial_poses():
    rec = run_trial(_mbt(), keep_frames=False).record
    assert rec["outcome"] == "success"
    assert rec["confirmed_at_s"] == 0.0
    assert rec["init_clicks"] == 7  # 4 top corners, 3 bottom ones in front
    sv = MbtConfig.default().servo
    assert rec["longest_coast_s"] <= max(sv.max_coast_grasp_s, sv.max_coast_hold_s)
    assert rec["longest_coast_s_pregrasp"] <= sv.max_coast_pregrasp_s
    assert 0.8 <= rec["confirmed_share"] <= 1.0
    # Click + PnP (1.5 px clicks) is a few mm / deg off; the tracker's refinement on the first
    # image brings it under 1 mm / 1 deg of the simulator's true pose.
    assert rec["init_pose_error_mm"] < 20.0 and rec["init_pose_error_deg"] < 10.0
    assert rec["confirm_pose_error_mm"] < 1.0 and rec["confirm_pose_error_deg"] < 1.0
    assert "init_cMo" not in rec and "confirm_cMo" not in rec  # scored, not recorded


def test_coasting_summary_of_a_campaign_table():
    import pandas as pd

    from naograsp.reports.coasting import coasting_note, coasting_table

    df = pd.DataFrame(
        {
            "gain": ["exponential"] * 3 + ["adaptive"] * 2,
            "outcome": ["success", "success", "lost_target", "success", "success"],
            "longest_coast_s": [0.0, 0.4, 2.05, 0.1, 0.3],
            "confirmed_share": [1.0, 0.9, 0.5, 0.95, 0.97],
        }
    )
    t = coasting_table(df).set_index(["gain", "outcome"])
    assert t.loc[("exponential", "success"), "n"] == 2
    assert t.loc[("exponential", "success"), "coast_median_s"] == pytest.approx(0.2)
    assert t.loc[("exponential", "success"), "coast_max_s"] == pytest.approx(0.4)
    assert t.loc[("exponential", "lost_target"), "confirmed_share_min"] == pytest.approx(0.5)
    assert t.loc[("adaptive", "success"), "coast_p90_s"] == pytest.approx(0.28)
    note = "\n".join(coasting_note(df))
    assert "4 successes" in note and "at most 0.40 s" in note and "90.0 %" in note
    assert coasting_note(df.drop(columns=["confirmed_share"])) == []
