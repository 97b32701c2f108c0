"""The robot interface: speed limits, encoder model, and the boundary between controller and sim."""

import ast
from pathlib import Path

import numpy as np
import pytest

from naograsp.robot.realism import IDEAL, PAPER, RealismProfile
from naograsp.sim.sim_robot import SimNao

PKG = Path(__file__).resolve().parents[1] / "naograsp"


def test_controller_side_never_imports_mujoco():
    """Perception, control, kinematics, methods and the robot interface talk to a robot, not to
    the simulator: no module there imports mujoco or naograsp.sim."""
    offenders = []
    for sub in ("control", "perception", "kinematics", "methods", "robot"):
        for f in (PKG / sub).rglob("*.py"):
            tree = ast.parse(f.read_text())
            for node in ast.walk(tree):
                names = []
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.module:
                    names = [node.module]
                for n in names:
                    if n.split(".")[0] == "mujoco" or n.startswith("naograsp.sim"):
                        offenders.append(f"{f.relative_to(PKG)}: {n}")
    assert offenders == []


def test_set_angles_respects_max_joint_speed(world):
    world.reset()
    robot = SimNao(world, IDEAL, np.random.default_rng(0))
    start = robot.get_commands(("HeadYaw",))[0]
    robot.set_angles(("HeadYaw",), np.array([start + 2.0]), speed_fraction=0.5)
    robot.wait_cycle()
    moved = robot.get_commands(("HeadYaw",))[0]
    assert moved == pytest.approx(start + 2.0)  # the goal is stored as asked
    # the commanded angle moves by at most 0.5 x 8.27 rad/s (facts sheet) x 50 ms per cycle
    assert robot._command[robot._index(("HeadYaw",))][0] - start == pytest.approx(
        0.5 * 8.27 * 0.05, rel=1e-9
    )


def test_velocity_command_is_clipped_to_facts_limits(world):
    world.reset()
    robot = SimNao(world, IDEAL, np.random.default_rng(0))
    names = ("RElbowRoll",)
    before = robot._command[robot._index(names)][0]
    robot.set_velocities(names, np.array([-100.0]))
    assert robot.get_commands(names)[0] == pytest.approx(before - 7.19 * 0.05)


def test_ideal_encoders_read_true_angles(world):
    world.reset()
    robot = SimNao(world, IDEAL, np.random.default_rng(0))
    for _ in range(3):
        robot.wait_cycle()
    q_true = world.joint_positions()
    idx = [world.joint_names.index(n) for n in robot.joint_names]
    np.testing.assert_array_equal(robot.get_angles(), q_true[idx])


def test_encoder_quantisation_is_12_bit(world):
    world.reset()
    prof = RealismProfile(name="q", encoder_quantization_rad=2 * np.pi / 4096)
    robot = SimNao(world, prof, np.random.default_rng(0))
    q = robot.get_angles()
    counts = q / (2 * np.pi / 4096)
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-9)


def test_paper_profile_offsets_are_seeded(world):
    a = SimNao(world, PAPER, np.random.default_rng(7)).offsets
    b = SimNao(world, PAPER, np.random.default_rng(7)).offsets
    c = SimNao(world, PAPER, np.random.default_rng(8)).offsets
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 0


def test_image_resolutions_and_intrinsics(world):
    robot = SimNao(world, IDEAL, np.random.default_rng(0))
    for res, (w, h) in (("160x120", (160, 120)), ("320x240", (320, 240)), ("640x480", (640, 480))):
        img = robot.get_image("CameraBottom", res)
        assert img.shape == (h, w, 3) and img.dtype == np.uint8
        K = robot.intrinsics("CameraBottom", res)
        assert K.fx == pytest.approx((w / 2) / np.tan(np.deg2rad(60.9) / 2))


def test_hand_closes_and_opens(world):
    world.reset()
    robot = SimNao(world, IDEAL, np.random.default_rng(0))
    robot.close_hand("R")
    for _ in range(20):
        robot.wait_cycle()
    assert robot.hand_opening("R") < 0.05
    robot.open_hand("R")
    for _ in range(20):
        robot.wait_cycle()
    assert robot.hand_opening("R") > 0.95


@pytest.mark.parametrize(
    "toml, key",
    [
        ('[virtual_thumb]\nresolution = "1280x960"\n', "virtual_thumb.resolution"),
        ('[mbt.servo]\nresolution = "1280x960"\n', "mbt.servo.resolution"),
        ('[mbt.servo]\ncamera = "CameraLeft"\n', "mbt.servo.camera"),
    ],
)
def test_a_config_asks_only_for_what_the_robot_offers(tmp_path, toml, key):
    """1280x960 is NAOqi's k4VGA but not one of the robot interface's resolutions: refused at
    validation (exit 2, one line naming the key), before any trial runs (issue 21)."""
    import os
    import subprocess
    import sys

    from naograsp.robot.interface import RESOLUTIONS

    assert "1280x960" not in RESOLUTIONS
    cfg = tmp_path / "bad.toml"
    cfg.write_text(toml)
    out = tmp_path / "out"
    r = subprocess.run(
        [sys.executable, "-m", "naograsp.cli", "trial", "--config", str(cfg), "--out", str(out)],
        capture_output=True,
        text=True,
        env=dict(os.environ, COLUMNS="200"),
        timeout=120,
    )
    assert r.returncode == 2, r.stderr
    assert key in r.stderr and "Traceback" not in r.stderr
    assert not out.exists()


def test_the_joint_groups_are_the_interfaces(world):
    """The groups name joints the simulated robot has, in NAOqi's chain order; the kinematics
    keeps no copy of them (they live once, in the robot interface)."""
    import naograsp.kinematics.model as km
    from naograsp.robot.interface import HEAD_JOINTS, arm_joints

    assert not hasattr(km, "arm_joints")
    assert arm_joints("R") == (
        "RShoulderPitch",
        "RShoulderRoll",
        "RElbowYaw",
        "RElbowRoll",
        "RWristYaw",
    )
    assert HEAD_JOINTS == ("HeadYaw", "HeadPitch")
    assert set(HEAD_JOINTS + arm_joints("R") + arm_joints("L")) <= set(world.actuator_names)
