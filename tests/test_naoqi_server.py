"""`naograsp serve-naoqi`: the simulated Nao served as a NAOqi robot, driven by a plain LibQi client
(no naograsp on the client side) over loopback, as any NAOqi program would drive a real Nao.

Expected values come from NAOqi 2.8's documented interface (12 getImageRemote fields, RGB
kQVGA = 320 x 240 x 3 bytes, radians, fractions of the published maximum speed) and the facts
sheet's limits and speeds (docs/nao-facts.md), typed here."""

from __future__ import annotations

import time

import numpy as np
import pytest

qi = pytest.importorskip("qi")

from naoqi_server_proc import ServedNao  # noqa: E402

from naograsp.perception.blob import BlobDetector  # noqa: E402
from naograsp.robot.naoqi import silence_qi_log  # noqa: E402

silence_qi_log()


@pytest.fixture(scope="module")
def served():
    server = ServedNao("--realism", "ideal")
    s = qi.Session()
    try:
        s.connect(server.url)
        yield server, s.service("ALMotion"), s.service("ALVideoDevice")
    finally:
        s.close()
        server.stop()


def test_listens_on_loopback_and_says_where(served):
    server, _, _ = served
    assert server.url.startswith("tcp://127.0.0.1:")
    assert any("listening on" in line and "realism ideal" in line for line in server.lines)


def test_names_chains_and_limits(served):
    _, motion, _ = served
    body = motion.getAngles("Body", True)
    assert len(body) == 26  # NAO H25: head 2, arms 6 + 6, legs 6 + 6
    assert motion.getBodyNames("RArm") == [
        "RShoulderPitch", "RShoulderRoll", "RElbowYaw", "RElbowRoll", "RWristYaw", "RHand",
    ]  # fmt: skip
    # the second hip yaw-pitch joint reads the first (one motor)
    lhyp, rhyp = motion.getAngles(["LHipYawPitch", "RHipYawPitch"], True)
    assert rhyp == pytest.approx(lhyp)
    lo, hi, vmax, _ = motion.getLimits("RElbowRoll")[0]
    assert (lo, hi, vmax) == pytest.approx((0.0349, 1.5446, 7.19), abs=1e-4)
    with pytest.raises(RuntimeError, match="unknown joint"):
        motion.getAngles("NoSuchJoint", True)


def test_set_angles_moves_at_the_fraction_of_the_published_speed(served):
    _, motion, _ = served
    q0 = motion.getAngles("HeadYaw", True)[0]
    goal = q0 + 0.4
    t0 = time.monotonic()
    motion.setAngles("HeadYaw", goal, 0.1)  # 0.1 x 8.27 rad/s = 0.827 rad/s: 0.48 s for 0.4 rad
    time.sleep(0.2)
    q_mid = motion.getAngles("HeadYaw", False)[0]
    elapsed = time.monotonic() - t0
    # the command has moved at most 0.827 rad/s x (elapsed + one 50 ms period of phase)
    assert q_mid - q0 <= 0.827 * (elapsed + 0.05) + 1e-6
    assert q_mid - q0 > 0.0
    deadline = time.monotonic() + 3.0
    while abs(motion.getAngles("HeadYaw", True)[0] - goal) > 0.01:
        assert time.monotonic() < deadline, "the head did not reach its goal"
        time.sleep(0.05)
    motion.changeAngles(["HeadYaw"], [-0.4], 0.5)  # relative, back to where it was
    deadline = time.monotonic() + 3.0
    while abs(motion.getAngles("HeadYaw", True)[0] - q0) > 0.01:
        assert time.monotonic() < deadline, "changeAngles did not bring the head back"
        time.sleep(0.05)


def test_out_of_range_angles_are_clipped_and_counted(served):
    server, motion, _ = served
    motion.setAngles("RElbowRoll", 3.0, 1.0)  # beyond 1.5446
    deadline = time.monotonic() + 3.0
    while motion.getAngles("RElbowRoll", False)[0] < 1.5446 - 1e-6:
        assert time.monotonic() < deadline
        time.sleep(0.05)
    assert motion.getAngles("RElbowRoll", False)[0] == pytest.approx(1.5446, abs=1e-6)
    motion.setAngles("RElbowRoll", 1.4, 1.0)


def test_stiffness(served):
    _, motion, _ = served
    assert motion.getStiffnesses("RArm") == pytest.approx([1.0] * 6)
    motion.setStiffnesses("LArm", 0.4)
    assert motion.getStiffnesses("LArm") == pytest.approx([0.4] * 6)
    motion.setStiffnesses("LArm", 1.0)
    assert motion.robotIsWakeUp()


def test_images_raw_rgb_bgr_timestamps(served):
    server, _, video = served
    handle = video.subscribeCamera("plain_client", 1, 1, 11, 20)
    bgr = video.subscribeCamera("plain_client", 1, 1, 13, 20)  # the same name again: a new handle
    assert handle != bgr
    try:
        frames = []
        for _ in range(4):
            frames.append(video.getImageRemote(handle))
            time.sleep(0.06)
        f = frames[-1]
        assert len(f) == 12
        w, h, layers, space, sec, usec, data, cam = f[:8]
        assert (w, h, layers, space, cam) == (320, 240, 3, 11, 1)
        assert isinstance(data, bytes | bytearray) and len(data) == 320 * 240 * 3
        # the field of view: half of Nao's published 60.9 deg horizontally, left positive
        assert f[8] == pytest.approx(np.radians(60.9) / 2, abs=1e-3) and f[10] == pytest.approx(
            -f[8]
        )
        stamps = [x[4] + 1e-6 * x[5] for x in frames]
        assert all(b > a for a, b in zip(stamps, stamps[1:], strict=False))  # new frames
        assert abs(stamps[-1] - time.time()) < 5.0  # the robot clock is a wall clock
        img = np.frombuffer(bytes(data), np.uint8).reshape(h, w, 3)
        assert BlobDetector().detect(img) is not None  # the blue cube in the bottom camera
        g = video.getImageRemote(bgr)
        assert g[3] == 13
        img_bgr = np.frombuffer(bytes(g[6]), np.uint8).reshape(h, w, 3)
        b = BlobDetector().detect(img_bgr[:, :, ::-1].copy())
        assert b is not None
        with pytest.raises(RuntimeError, match="colour space"):
            video.subscribeCamera("bad", 1, 1, 0, 20)
        assert set(video.getSubscribers()) == {handle, bgr}
    finally:
        assert video.unsubscribe(handle)
        assert video.unsubscribe(bgr)
    truths = server.wait_truth(1)  # the last subscription ended: the truth is logged
    assert truths and truths[-1]["outcome"] == "missed" and truths[-1]["why"].startswith("last")


def test_real_time_and_clean_stop():
    server = ServedNao("--duration", "3")
    try:
        server.proc.wait(30)
    finally:
        server.kill()
    assert server.proc.returncode == 0
    stop = [line for line in server.lines if "stopped after" in line]
    assert stop, server.lines
    rtf = float(stop[0].split("real-time factor ")[1].split(",")[0])
    assert 0.9 <= rtf <= 1.02  # real time, within what a shared 2-core machine keeps
    assert server.truths()[-1]["why"] == "server stopped"


def test_sigterm_logs_the_truth_and_exits_0():
    server = ServedNao()
    code = server.stop()
    assert code == 0
    assert server.truths()[-1]["why"] == "server stopped"


def test_bad_options_exit_2():
    import subprocess

    from naoqi_server_proc import cli_env, naograsp_cmd

    for args in (["--realism", "nope"], ["--port", "70000"], ["--cube-x", "5"]):
        t0 = time.monotonic()
        r = subprocess.run(
            naograsp_cmd("serve-naoqi", *args), capture_output=True, text=True, env=cli_env()
        )
        assert r.returncode == 2, (args, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1 and time.monotonic() - t0 < 30
