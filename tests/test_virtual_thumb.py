"""Virtual-thumb method (paper 000): geometry with hand-computed expectations, the estimated
interaction matrix against a numerical Jacobian of the true projection, and whole trials (grasp,
lost target, unreachable) scored from ground truth."""

import dataclasses
import tomllib

import numpy as np
import pytest

from naograsp.kinematics.model import default_kinematics
from naograsp.methods.base import MethodContext
from naograsp.methods.virtual_thumb import (
    CameraView,
    VirtualThumbConfig,
    VirtualThumbMethod,
    arm_limits,
    arm_velocities,
    blob_from_oracle,
    fit_footprint,
    footprint_centre,
    hand_state,
)
from naograsp.methods.virtual_thumb.geometry import _cube_corners
from naograsp.methods.virtual_thumb.run import VirtualThumbRun
from naograsp.paths import CONFIGS_DIR
from naograsp.perception.blob import blob_from_points, detect_blob
from naograsp.perception.camera import CameraIntrinsics
from naograsp.perception.table_plane import TablePlane
from naograsp.robot.realism import IDEAL


@pytest.fixture(scope="module")
def world():
    from naograsp.sim.world import SimWorld

    return SimWorld()


@pytest.fixture(scope="module")
def kin():
    return default_kinematics()


def _fresh(world, xy):
    from naograsp.sim.sim_robot import SimNao
    from naograsp.sim.world import GroundTruth

    world.reset()
    world.place_cube(xy, 0.0)
    truth = GroundTruth(world)
    return SimNao(world, IDEAL, np.random.default_rng(0)), truth


def _ctx(truth, perception="vision", frames=None):
    frames = {} if frames is None else frames
    return MethodContext(
        config=None,
        perception=perception,
        table_height=0.16,
        cube_size=0.03,
        sim_time_budget_s=60.0,
        oracle_cube_in_camera=(lambda: truth.cube_in_camera()) if perception == "oracle" else None,
        save_frame=lambda name, img: frames.__setitem__(name, img),
    )


# --- configuration ------------------------------------------------------------------------------
def test_toml_mirrors_dataclass():
    data = tomllib.loads((CONFIGS_DIR / "virtual_thumb.toml").read_text())
    names = {f.name for f in dataclasses.fields(VirtualThumbConfig)}
    assert set(data) == names
    assert VirtualThumbConfig(**data) == VirtualThumbConfig()
    assert VirtualThumbConfig.from_toml() == VirtualThumbConfig()
    with pytest.raises(ValueError):
        VirtualThumbConfig(goal_model="nope")


# --- geometry -----------------------------------------------------------------------------------
def test_pinhole_projection_by_hand():
    K = CameraIntrinsics.nao(320, 240)
    f = 160.0 / np.tan(np.deg2rad(60.9) / 2)  # 272.2 px
    T = np.eye(4)
    T[:3, 3] = (0.1, 0.0, 0.0)  # camera 10 cm along torso x, axes aligned with the torso's
    view = CameraView(T, K)
    uv = view.project(np.array([0.2, 0.05, 1.0]))  # (0.1, 0.05, 1.0) in the camera
    np.testing.assert_allclose(uv, [159.5 + f * 0.1, 119.5 + f * 0.05], atol=1e-9)
    o, d = view.ray(uv)
    np.testing.assert_allclose(o + d * (1.0 / d[2]), [0.2, 0.05, 1.0], atol=1e-9)


def test_footprint_from_bottom_line_of_a_synthetic_cube():
    # Camera 30 cm above a level plane, looking 45 deg down: the fit recovers the cube's position
    K = CameraIntrinsics.nao(320, 240)
    a = np.deg2rad(45)
    R = np.array([[0, -np.sin(a), np.cos(a)], [-1, 0, 0], [0, -np.cos(a), -np.sin(a)]])
    T = np.eye(4)
    T[:3, :3] = R  # optical z forward-down, x right (-y torso), y down
    T[:3, 3] = (0.0, 0.0, 0.3)
    view = CameraView(T, K)
    plane = TablePlane(np.array([0.0, 0.0, 1.0]), 0.0)
    for xy, psi in [((0.3, 0.0), 0.0), ((0.25, 0.05), 0.3), ((0.35, -0.06), 0.7)]:
        blob = blob_from_points(
            view.project(_cube_corners(np.array(xy), psi, plane, 0.03)), K.width, K.height
        )
        C0 = footprint_centre(blob.bottom_centre, view, plane, 0.03, 0.65)
        assert np.linalg.norm(C0[:2] - xy) < 0.012  # the simple ray estimate: within ~1 cm
        fit = fit_footprint(blob, view, plane, 0.03, plane.basis.T @ C0)
        assert fit is not None and fit[2] < 1.0
        C = plane.basis @ fit[0]
        assert np.linalg.norm(C[:2] - xy) < 0.002


def test_arm_velocities_realise_the_planar_command(world, kin):
    robot, _ = _fresh(world, (0.0, -0.10))
    cfg = VirtualThumbConfig()
    q = kin.full_configuration(robot.joint_names, robot.get_angles())
    plane = TablePlane.from_encoders(kin, q, 0.16)
    hs = hand_state(kin, q, cfg)
    iarm = kin.index(("RShoulderPitch", "RShoulderRoll", "RElbowYaw", "RElbowRoll", "RWristYaw"))
    v = np.array([0.01, -0.02])
    h = float(plane.height(hs.grasp))
    limits = arm_limits(cfg, kin.lower[iarm], kin.upper[iarm])
    cmd = arm_velocities(hs, plane, v, h, cfg, limits, 0.05)
    assert not cmd.at_limit
    # the thumb's in-plane velocity is the command (orientation rows compete only a little)
    np.testing.assert_allclose(plane.basis.T @ hs.J_thumb @ cmd.qdot, v, atol=2e-3)
    assert abs(plane.normal @ hs.J_grasp @ cmd.qdot) < 3e-3


def test_oracle_blob_agrees_with_vision(world):
    robot, truth = _fresh(world, (0.0, -0.10))
    robot.set_angles(("HeadYaw", "HeadPitch"), np.array([-0.5, 0.15]), 1.0)
    for _ in range(8):
        robot.wait_cycle()
    K = robot.intrinsics()
    b_vis = detect_blob(robot.get_image())
    b_ora = blob_from_oracle(truth.cube_in_camera(), K, 0.03)
    assert b_vis is not None and b_ora is not None
    np.testing.assert_allclose(b_vis.bottom_centre, b_ora.bottom_centre, atol=1.5)


# --- interaction matrix ---------------------------------------------------------------------------
def test_interaction_matrix_matches_numerical_jacobian(world, kin):
    robot, truth = _fresh(world, (0.0, -0.10))
    run = VirtualThumbRun(VirtualThumbConfig(), robot, kin, _ctx(truth))
    run.start.start()
    run.start.approach()
    run.start.explore()
    L_hat = run.st.L_hat
    # Numerical Jacobian of the true projection: virtual thumb pixel w.r.t. a displacement of the
    # thumb in the table-parallel plane, at the servo start (kinematics + camera model).
    hs = run.perception.hand()
    plane = run.st.plane
    view = CameraView(hs.T_cam, robot.intrinsics())
    V = plane.project(hs.thumb)
    E = plane.basis
    h = 1e-4
    L_num = np.column_stack(
        [(view.project(V + h * E[:, i]) - view.project(V - h * E[:, i])) / (2 * h) for i in (0, 1)]
    )
    rel = np.linalg.norm(L_hat - L_num) / np.linalg.norm(L_num)
    assert rel < 0.05
    assert run.st.extra["explore_fit_rms_px"] < 1.0


# --- whole trials -------------------------------------------------------------------------------
def test_grasps_and_lifts_the_default_cube(world, kin):
    robot, truth = _fresh(world, (0.0, -0.10))
    frames: dict = {}
    result = VirtualThumbMethod().run(robot, kin, _ctx(truth, frames=frames))
    assert result.declared_outcome is None, result.extra.get("reason")
    for _ in range(40):
        robot.wait_cycle()
    assert truth.cube_height_above_table() >= 0.03
    assert truth.cube_held("R")
    assert result.final_error_px < 3.0 and result.converge_time_s > 0
    assert {"servo_start", "servo_end"} <= set(frames)
    assert len(result.extra["table_normal_torso"]) == 3
    np.testing.assert_allclose(np.shape(result.extra["L_hat"]), (2, 2))


def test_oracle_perception_grasps_too(world, kin):
    robot, truth = _fresh(world, (-0.03, -0.12))
    result = VirtualThumbMethod().run(robot, kin, _ctx(truth, perception="oracle"))
    assert result.declared_outcome is None
    assert result.extra["perception"] == "oracle"
    assert truth.cube_height_above_table() >= 0.03 and truth.cube_held("R")


def test_cube_out_of_view_is_lost_target(world, kin):
    robot, truth = _fresh(world, (0.2, 0.25))  # far left on the table: the head looks right
    result = VirtualThumbMethod().run(robot, kin, _ctx(truth))
    assert result.declared_outcome == "lost_target"


def test_cube_out_of_reach_is_unreachable(world, kin):
    robot, truth = _fresh(world, (0.06, 0.0))  # in view, beyond the reach grid (reach.py)
    result = VirtualThumbMethod().run(robot, kin, _ctx(truth))
    assert result.declared_outcome == "unreachable", result.extra.get("reason")
    assert truth.cube_height_above_table() < 0.005


def test_sim_time_budget_is_timeout(world, kin):
    robot, truth = _fresh(world, (0.0, -0.10))
    ctx = dataclasses.replace(_ctx(truth), sim_time_budget_s=3.0)  # ends during exploration
    result = VirtualThumbMethod().run(robot, kin, ctx)
    assert result.declared_outcome == "timeout"
    assert robot.time <= 3.0 + 0.06


def test_servo_acts_on_detected_blobs_only_and_a_cube_carried_out_of_view_is_lost_target():
    """Through the runner: the default trial servos on a blob every frame (longest stretch
    without one 0 s, share 1); the same trial with the cube carried out of view (far left) by the
    simulator 0.5 s into the servo ends lost_target after lost_frames, the hand never lowered."""
    from naograsp.experiment.trial import TrialSettings, run_trial

    settings = TrialSettings(method="virtual-thumb")
    rec = run_trial(settings, keep_frames=False).record
    assert rec["outcome"] == "success"
    assert rec["longest_coast_s"] == 0.0 and rec["confirmed_share"] == 1.0
    t_move = rec["servo_start_s"] + 0.5
    out = run_trial(
        settings, keep_frames=False, sim_events=[(t_move, lambda w: w.carry_cube((0.2, 0.25)))]
    )
    rec, rows = out.record, out.trace.rows
    assert rec["outcome"] == "lost_target"
    cfg = VirtualThumbMethod().config
    assert rec["longest_coast_s"] == pytest.approx(cfg.lost_frames * 0.05)
    assert rows[-1]["phase"] == "servo"
    assert not any(r["phase"] == "descend" for r in rows)
    # While no blob is seen the hand holds still in the table plane (no goal update).
    after = [r for r in rows if r["t"] > t_move + 0.1]
    assert all(r["blob_area"] is None for r in after)
    assert max(r["s_u"] for r in after) - min(r["s_u"] for r in after) < 1.0


def test_cube_corners_are_the_per_corner_sums():
    """``_cube_corners`` (all corners at once) gives the per-corner sums bit for bit."""
    from naograsp.perception.table_plane import TablePlane

    rng = np.random.default_rng(12)
    for _ in range(500):
        nrm = rng.normal(size=3) * [0.1, 0.1, 1.0]
        plane = TablePlane(nrm / np.linalg.norm(nrm), float(rng.normal()) * 0.1)
        xy, psi, a = rng.normal(size=2) * 0.1, float(rng.uniform(-1, 1)), 0.03
        E, n = plane.basis, plane.normal
        centre = plane.offset * n + E @ xy
        ax = E @ np.array([np.cos(psi), np.sin(psi)]) * (a / 2)
        ay = E @ np.array([-np.sin(psi), np.cos(psi)]) * (a / 2)
        ref = np.array(
            [centre + i * ax + j * ay + k * a * n for i in (-1, 1) for j in (-1, 1) for k in (0, 1)]
        )
        assert _cube_corners(xy, psi, plane, a).tobytes() == ref.tobytes()
