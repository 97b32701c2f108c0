"""Model-based method (paper 001): grasp-target geometry, the 4-DOF control-frame Jacobian, the
wrist-roll secondary task, the config, the pose sources, and tracker failure / re-initialisation
inside the method's loop."""

import math
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pinocchio as pin
import pytest

from naograsp.control import XYZ_YAW, PoseFeature
from naograsp.control.solve import nullspace_correction
from naograsp.control.task import level_axis_task
from naograsp.kinematics.model import NaoKinematics
from naograsp.methods.mbt import MbtConfig, MbtMethod
from naograsp.methods.mbt import geometry as mt
from naograsp.robot.interface import arm_joints
from naograsp.robot.postures import posture

ARM = arm_joints("R")


@pytest.fixture(scope="module")
def kin():
    return NaoKinematics()


@pytest.fixture(scope="module")
def q_ready(kin):
    p = posture("SitReady")
    return np.array([p.get(n, 0.0) for n in kin.joint_names])


def _rz(deg):
    return pin.exp3(np.array([0.0, 0.0, math.radians(deg)]))


# ------------------------------------------------------------------------------ grasp target


def test_grasp_target_hand_computed():
    # Cube yawed by 30 deg on a level table at p (torso frame, z up). Its side directions are at
    # 30, 120, 210, 300 deg; turned by the 20 deg yaw offset: 50, 140, 230, 320 (= -40) deg.
    # Closest to the fingers' reference direction x_ref = +x (0 deg): -40 deg (cos 40 > cos 50).
    p = np.array([0.15, -0.10, -0.01])
    T_to = np.eye(4)
    T_to[:3, :3] = _rz(30.0)
    T_to[:3, 3] = p
    up = np.array([0.0, 0.0, 1.0])
    T_tD, n = mt.grasp_target(T_to, up, np.array([1.0, 0.0, 0.0]), math.radians(20.0), 0.012)
    c, s = math.cos(math.radians(-40.0)), math.sin(math.radians(-40.0))
    np.testing.assert_allclose(n, up, atol=1e-12)
    np.testing.assert_allclose(T_tD[:3, 0], [c, s, 0.0], atol=1e-12)  # fingers
    np.testing.assert_allclose(T_tD[:3, 1], [-s, c, 0.0], atol=1e-12)  # z x x
    np.testing.assert_allclose(T_tD[:3, 2], up, atol=1e-12)
    np.testing.assert_allclose(T_tD[:3, 3], p + [0.0, 0.0, 0.012], atol=1e-12)
    # Pre-grasp: 5 cm above along the normal, same orientation.
    T_pre = mt.raised(T_tD, n, 0.05)
    np.testing.assert_allclose(T_pre[:3, 3], p + [0.0, 0.0, 0.062], atol=1e-12)
    np.testing.assert_allclose(T_pre[:3, :3], T_tD[:3, :3], atol=1e-12)
    # The r_gripper pose that realises it: y up, z horizontal (fingers and thumb side by side),
    # x along the fingers, and the grasp point (0.037, 0, -0.005) on the target.
    gMC = mt.control_offset((0.037, 0.0, -0.005))
    T_tg = mt.gripper_target(T_tD, gMC)
    np.testing.assert_allclose(T_tg[:3, 0], [c, s, 0.0], atol=1e-12)
    np.testing.assert_allclose(T_tg[:3, 1], up, atol=1e-12)
    np.testing.assert_allclose(T_tg[:3, 2], [s, -c, 0.0], atol=1e-12)
    grasp_point = T_tg @ np.array([0.037, 0.0, -0.005, 1.0])
    np.testing.assert_allclose(grasp_point[:3], p + [0.0, 0.0, 0.012], atol=1e-12)


def test_grasp_target_cube_lying_on_another_face_and_tilted_table():
    # Cube frame rotated 90 deg about x: its -y axis... its +y axis points down, z horizontal.
    R = pin.exp3(np.array([math.pi / 2, 0.0, 0.0]))
    T_to = np.eye(4)
    T_to[:3, :3] = R
    up = np.array([0.0, 0.0, 1.0])
    k, n = mt.cube_up_axis(R, up)
    assert k == 1
    np.testing.assert_allclose(n, up, atol=1e-12)
    T_tD, n = mt.grasp_target(T_to, up, np.array([0.0, 1.0, 0.0]), 0.0, 0.0)
    np.testing.assert_allclose(T_tD[:3, 0], [0.0, 1.0, 0.0], atol=1e-12)  # cube's z side
    # A tilted table (cube axis = table normal, 5 deg off the feet's "up"): the target follows
    # the cube's own normal and stays orthonormal.
    Rt = pin.exp3(np.array([math.radians(5.0), 0.0, 0.0])) @ _rz(10.0)
    T_to[:3, :3] = Rt
    T_tD, n = mt.grasp_target(T_to, up, np.array([1.0, 0.0, 0.0]), 0.0, 0.01)
    np.testing.assert_allclose(n, Rt[:, 2], atol=1e-12)
    np.testing.assert_allclose(T_tD[:3, :3].T @ T_tD[:3, :3], np.eye(3), atol=1e-12)
    assert abs(np.dot(T_tD[:3, 0], n)) < 1e-12
    np.testing.assert_allclose(T_tD[:3, 3], 0.01 * n, atol=1e-12)


# ------------------------------------------------------------------ Jacobians vs finite diffs


def _control_pose(kin, q, gMC):
    kin.update(q)
    return mt.control_pose(kin, gMC)


def test_control_frame_jacobian_matches_finite_differences(kin, q_ready):
    gMC = mt.control_offset((0.037, 0.0, -0.005))
    kin.update(q_ready)
    J = mt.control_jacobian(kin, ARM, gMC)
    M0 = _control_pose(kin, q_ready, gMC)
    eps = 1e-6
    for j, i in enumerate(kin.index(ARM)):
        dq = np.zeros_like(q_ready)
        dq[i] = eps
        Mp = _control_pose(kin, q_ready + dq, gMC)
        Mm = _control_pose(kin, q_ready - dq, gMC)
        fd = (pin.log6(M0.actInv(Mp)).vector - pin.log6(M0.actInv(Mm)).vector) / (2 * eps)
        np.testing.assert_allclose(J[:, j], fd, atol=1e-6)


def test_four_dof_task_jacobian_matches_finite_differences(kin, q_ready):
    """L (eq. 10, XYZ_YAW rows) times the control-frame Jacobian predicts the change of the
    4-DOF error (x, y, z, θu_z) of ^CM_D for a fixed target."""
    gMC = mt.control_offset((0.037, 0.0, -0.005))
    M0 = _control_pose(kin, q_ready, gMC)
    # A target 4 cm away, turned 25 deg about the vertical and 5 deg about x.
    T_tD = (
        M0.homogeneous
        @ pin.SE3(
            pin.exp3(np.array([math.radians(5.0), 0.0, math.radians(25.0)])),
            np.array([0.02, -0.01, -0.03]),
        ).homogeneous
    )

    def error(q):
        M = _control_pose(kin, q, gMC)
        return PoseFeature(M.inverse().homogeneous @ T_tD, XYZ_YAW).error()

    kin.update(q_ready)
    J = mt.control_jacobian(kin, ARM, gMC)
    feat = PoseFeature(M0.inverse().homogeneous @ T_tD, XYZ_YAW)
    A = feat.interaction_matrix() @ J
    assert A.shape == (4, 5)
    eps = 1e-6
    for j, i in enumerate(kin.index(ARM)):
        dq = np.zeros_like(q_ready)
        dq[i] = eps
        fd = (error(q_ready + dq) - error(q_ready - dq)) / (2 * eps)
        np.testing.assert_allclose(A[:, j], fd, atol=1e-6)


def _roll_task(M, J, n):
    """The mbt's wrist-roll row: the level-axis task of z_g = -y_C, J_C's angular rows in C's
    axes."""
    rows, e = level_axis_task(-M.rotation[:, 1], n, J[3:6], 1.0, R=M.rotation)
    return e, rows.A


def test_roll_task_row_and_nullspace(kin, q_ready):
    gMC = mt.control_offset((0.037, 0.0, -0.005))
    n = kin.transform(q_ready, "torso", "r_sole")[:3, 2]
    kin.update(q_ready)
    J = mt.control_jacobian(kin, ARM, gMC)
    M0 = mt.control_pose(kin, gMC)
    e0, row = _roll_task(M0, J, n)
    assert e0 == pytest.approx(M0.rotation[:, 1] @ -n)  # z_g . n, z_g = -y_C
    eps = 1e-6
    for j, i in enumerate(kin.index(ARM)):
        dq = np.zeros_like(q_ready)
        dq[i] = eps
        ep, _ = _roll_task(_control_pose(kin, q_ready + dq, gMC), J, n)
        em, _ = _roll_task(_control_pose(kin, q_ready - dq, gMC), J, n)
        assert row[0, j] == pytest.approx((ep - em) / (2 * eps), abs=1e-6)
    # The correction leaves the 4 primary rows untouched and moves the roll as asked.
    T_tD = M0.homogeneous @ pin.SE3(np.eye(3), np.array([0.0, 0.0, -0.03])).homogeneous
    A1 = PoseFeature(M0.inverse().homogeneous @ T_tD, XYZ_YAW).interaction_matrix() @ J
    qd1 = np.linalg.pinv(A1) @ np.array([0.01, 0.0, 0.0, 0.0])
    dq = nullspace_correction(A1, qd1, row, np.array([-0.05]), damping=0.0)
    np.testing.assert_allclose(A1 @ dq, 0.0, atol=1e-10)
    assert (row @ (qd1 + dq))[0] == pytest.approx(-0.05, abs=1e-9)


# ------------------------------------------------------------------------------ config, sources


def test_config_mirrors_toml_and_merges_overrides():
    import tomllib

    from naograsp.paths import CONFIGS_DIR

    raw = tomllib.loads((CONFIGS_DIR / "mbt.toml").read_text())
    cfg = MbtConfig.default()
    assert cfg.visibility.lam1 == raw["tasks"]["visibility"]["lam1"]
    assert cfg.grasp_task.e_inf_deg == raw["tasks"]["grasp"]["e_inf_deg"]
    assert cfg.grasp.grasp_point_in_gripper == tuple(raw["grasp"]["grasp_point_in_gripper"])
    c2 = MbtConfig.from_dict({"servo": {"saturate": False}, "tracker": {"config": {"gain": 0.8}}})
    assert c2.servo.saturate is False and c2.visibility == cfg.visibility
    assert c2.tracker.tracker_config().gain == 0.8
    with pytest.raises(ValueError, match="unknown"):
        MbtConfig.from_dict({"servo": {"saturation": False}})
    with pytest.raises(ValueError, match="unknown"):
        MbtConfig.from_dict({"tracker": {"config": {"nope": 1}}})
    m = MbtMethod(cfg, "adaptive")
    assert m.name == "mbt" and m.gains["visibility"].gain(0.0) == pytest.approx(0.78)
    with pytest.raises(ValueError):
        MbtMethod(cfg, "linear")


# ------------------------------------------------------------- tracker failure in the loop


def _short_run(image_hook, budget_s, servo=None):
    from naograsp.experiment.trial import UserClicks
    from naograsp.methods.base import MethodContext
    from naograsp.robot.realism import IDEAL
    from naograsp.sim.scene import SceneConfig
    from naograsp.sim.sim_robot import SimNao
    from naograsp.sim.world import GroundTruth, SimWorld

    world = SimWorld(SceneConfig())
    truth = GroundTruth(world)
    rng = np.random.default_rng(0)
    cfg = MbtConfig.default()
    if servo:
        cfg = cfg.replace(servo=servo)
    method = MbtMethod(cfg, "exponential")
    world.reset(start_joints=method.start_joints)
    robot = SimNao(world, IDEAL, rng)
    method.image_hook = image_hook
    ctx = MethodContext(
        config=cfg,
        perception="vision",
        table_height=0.16,
        cube_size=0.03,
        sim_time_budget_s=budget_s,
        click_model_points=UserClicks(truth, rng),
        rng=rng,
    )
    res = method.run(robot, NaoKinematics(), ctx)
    return res, ctx.trace.rows


def _occlude(t0, t1):
    def hook(t, img):
        if t0 <= t < t1:
            img = img.copy()
            img[:] = img.mean(axis=(0, 1)).astype(np.uint8)  # the camera sees nothing
        return img

    return hook


def test_occlusion_fails_the_tracker_and_it_reinitialises_while_the_robot_coasts():
    res, rows = _short_run(_occlude(0.3, 0.5), budget_s=1.0)
    assert res.declared_outcome == "timeout"  # the short budget, nothing else
    assert res.extra["tracker_failures"] >= 1
    assert res.extra["tracker_reinits"] >= 1
    lost = [r for r in rows if not r["track_ok"]]
    assert lost and all(0.3 <= r["t"] < 0.55 for r in lost)
    assert all(r["coasting"] for r in lost)
    assert rows[-1]["track_ok"]
    # Coasting: the arm keeps servoing on the last valid cube pose (the cube is static).
    i = rows.index(lost[-1])
    assert abs(rows[i]["q_RElbowRoll"] - rows[i - 1]["q_RElbowRoll"]) > 1e-3


def test_occlusion_without_coasting_stops_the_robot_until_reinitialised():
    res, rows = _short_run(_occlude(0.3, 0.5), budget_s=1.0, servo={"coast_in_pregrasp": False})
    assert res.extra["tracker_failures"] >= 1 and res.extra["tracker_reinits"] >= 1
    lost = [r for r in rows if not r["track_ok"]]
    assert lost and not any(r["coasting"] for r in lost)
    i = rows.index(lost[-1])
    assert rows[i]["q_RElbowRoll"] == pytest.approx(rows[i - 1]["q_RElbowRoll"], abs=2e-4)
    assert rows[-1]["track_ok"]


def test_long_occlusion_in_pregrasp_is_lost_target():
    res, rows = _short_run(_occlude(0.2, 9.0), budget_s=3.0, servo={"max_coast_pregrasp_s": 0.3})
    assert res.declared_outcome == "lost_target"
    assert res.extra["lost_reason"].startswith("pregrasp: no confirmed pose")
    assert res.extra["tracker_failures"] == 1 and res.extra["tracker_reinits"] == 0
    # Frames from t = 0.2 s are unconfirmed; the stretch passes 0.3 s on the one at 0.2 + 0.3 s
    # (measured from the last confirmed frame, 0.15 s).
    assert rows[-1]["t"] == pytest.approx(0.15 + 0.35, abs=1e-6)
    assert res.extra["longest_coast_s_pregrasp"] == pytest.approx(0.35, abs=1e-6)


def test_pose_jump_fails_the_tracker_and_the_hint_reinitialises_it():
    """Tracker-level, on synthetic images: the cube jumps 2.5 cm between two frames (beyond the
    moving-edge search range); the tracker's own re-initialisation from its last poses cannot
    follow, the caller's hint (where the cube is predicted to be) can."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from synthetic_cube import pose_error, render_cube, table_pose

    from naograsp.perception.camera import CameraIntrinsics
    from naograsp.perception.pose_source import TrackerPoseSource

    cam = CameraIntrinsics.nao(320, 240)
    A = table_pose(0.2, offset_xy=(0.0, 0.0))
    B = table_pose(0.2, offset_xy=(0.025, 0.0))
    from naograsp.perception.click_init import box_corners

    rng = np.random.default_rng(1)

    def clicks(points):  # every corner in front of the camera, 1.5 px click error
        P = points @ A[:3, :3].T + A[:3, 3]
        return [(i, uv + rng.normal(0.0, 1.5, 2)) for i, uv in enumerate(cam.project(P))]

    src = TrackerPoseSource(0.03, cam, clicks, "top")
    assert len(box_corners(0.03)) == 8
    est = src.start(render_cube(cam, A, 0.03, seed=0))
    assert est.ok and pose_error(est.cMo, A)[0] < 1.0  # the click + PnP error refined
    assert src.init_info["init_clicks"] == 4 and src.init_info["init_pnp_solutions"] == 2
    assert src.update(render_cube(cam, A, 0.03, seed=1)).ok
    img_b = render_cube(cam, B, 0.03, seed=2)
    lost = src.update(img_b)
    assert not lost.ok
    st = src.stats()
    assert st["tracker_failures"] == 1 and st["tracker_reinits"] == 0
    assert not src.update(render_cube(cam, B, 0.03, seed=3)).ok  # still lost, counted once
    assert src.stats()["tracker_failures"] == 1
    assert not src.update(render_cube(cam, B, 0.03, seed=5), hint=A).ok  # a wrong hint
    assert not src.update(render_cube(cam, B, 0.03, seed=6), hint=A).ok
    assert src.stats()["tracker_failures"] == 1
    back = src.update(render_cube(cam, B, 0.03, seed=4), hint=B)
    assert back.ok and back.reinitialized and pose_error(back.cMo, B)[0] < 1.0
    st = src.stats()
    assert st["tracker_failures"] == 1 and st["tracker_reinits"] == 1
    assert st["tracker_hint_reinits"] == 1
