"""The NAOqi robot (naograsp.robot.naoqi) over LibQi's real transport: a recording ALMotion and
ALVideoDevice registered in a qi.Session listening on loopback, in this process. What reaches the
services is what the robot sent over the wire.

Expected values: the joint limits and speeds are the facts sheet's (docs/nao-facts.md, typed here
again, not read from nao_model); the wire format is NAOqi 2.8's (subscribeCamera's arguments for
the bottom camera at kQVGA in kRGBColorSpace at 20 fps are (name, 1, 1, 11, 20))."""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest

qi = pytest.importorskip("qi")

from naograsp.robot.naoqi import (  # noqa: E402
    JOINTS,
    NaoqiRobot,
    RobotLost,
    RobotUnreachable,
    decode_image,
    parse_url,
    silence_qi_log,
)

silence_qi_log()
T = 0.05
W, H = 320, 240


def _pattern(k: int) -> bytes:
    """A 320x240 RGB frame whose pixels say which frame it is (independent of the robot)."""
    img = np.zeros((H, W, 3), np.uint8)
    img[..., 0] = np.arange(W, dtype=np.uint16)[None, :] % 256
    img[..., 1] = np.arange(H, dtype=np.uint16)[:, None] % 256
    img[..., 2] = k % 256
    return img.tobytes()


class Motion:
    def __init__(self) -> None:
        self.angles = {n: 0.1 for n in JOINTS}
        self.angles["RElbowRoll"] = 1.0
        self.sent: list[tuple[list[str], list[float], float]] = []
        self.stiff: list[tuple[list[str], list[float]]] = []
        self.delay_s = 0.0

    @qi.bind(qi.List(qi.Float), (qi.Dynamic, qi.Bool))
    def getAngles(self, names, useSensors):  # noqa: N802,N803
        time.sleep(self.delay_s)
        return [self.angles[n] for n in names]

    @qi.bind(qi.Void, (qi.Dynamic, qi.Dynamic, qi.Float))
    def setAngles(self, names, angles, fraction):  # noqa: N802
        self.sent.append((list(names), list(angles), fraction))

    @qi.bind(qi.Void, (qi.Dynamic, qi.Dynamic))
    def setStiffnesses(self, names, values):  # noqa: N802
        self.stiff.append((list(names), list(values)))


class Video:
    def __init__(self) -> None:
        self.subscribed: list[tuple] = []
        self.unsubscribed: list[str] = []
        self.released = 0
        self.frame = 0

    @qi.bind(qi.String, (qi.String, qi.Int32, qi.Int32, qi.Int32, qi.Int32))
    def subscribeCamera(self, name, cam, res, space, fps):  # noqa: N802
        self.subscribed.append((name, cam, res, space, fps))
        return name + "_0"

    @qi.bind(qi.Bool, (qi.String,))
    def unsubscribe(self, handle):
        self.unsubscribed.append(handle)
        return True

    @qi.bind("(iiiiiiriffff)", (qi.String,))
    def getImageRemote(self, handle):  # noqa: N802
        self.frame += 1
        return [W, H, 3, 11, 1000, 250000, _pattern(self.frame), 1, 0.53, 0.41, -0.53, -0.41]

    @qi.bind(qi.Void, (qi.String,))
    def releaseImage(self, handle):  # noqa: N802
        self.released += 1


class UnboundVideo(Video):
    """getImageRemote without a bound signature: the pixels go as a Python bytes in a list."""

    def getImageRemote(self, handle):  # noqa: N802
        return [W, H, 3, 11, 1000, 0, _pattern(0), 1, 0.53, 0.41, -0.53, -0.41]


@pytest.fixture
def served():
    motion, video = Motion(), Video()
    s = qi.Session()
    s.listenStandalone("tcp://127.0.0.1:0")
    s.registerService("ALMotion", motion)
    s.registerService("ALVideoDevice", video)
    yield s, s.endpoints()[0], motion, video
    s.close()


def test_parse_url():
    assert parse_url("tcp://127.0.0.1:9600") == "tcp://127.0.0.1:9600"
    assert parse_url("127.0.0.1") == "tcp://127.0.0.1:9559"
    assert parse_url("nao.local:9559") == "tcp://nao.local:9559"
    for bad in ("http://127.0.0.1:9559", "tcp://127.0.0.1:0", "tcp://:9559", "a b", "x:99999"):
        with pytest.raises(ValueError):
            parse_url(bad)


def test_nothing_listening_is_unreachable_fast():
    s = qi.Session()
    s.listenStandalone("tcp://127.0.0.1:0")
    url = s.endpoints()[0]
    s.close()  # the port was free a moment ago and nothing listens there now
    t0 = time.monotonic()
    with pytest.raises(RobotUnreachable):
        NaoqiRobot(url)
    assert time.monotonic() - t0 < 5.0


def test_angles_clipped_to_the_published_limits(served):
    _, url, motion, _ = served
    with NaoqiRobot(url) as robot:
        robot.set_angles(("RElbowRoll", "RShoulderRoll", "RHand"), np.array([3.0, -3.0, 2.0]), 7.0)
        robot.set_angles(("HeadPitch",), np.array([-1.0]), -1.0)
    names, angles, frac = motion.sent[0]
    assert names == ["RElbowRoll", "RShoulderRoll", "RHand"]
    # facts sheet: RElbowRoll 0.0349 .. 1.5446, RShoulderRoll -1.3265 .. 0.3142, hand 0 .. 1
    assert angles == pytest.approx([1.5446, -1.3265, 1.0], abs=1e-6)
    assert frac == pytest.approx(1.0)  # a fraction above 1 is 1
    names, angles, frac = motion.sent[1]
    assert angles == pytest.approx([-0.6720], abs=1e-6) and frac == pytest.approx(0.01)


def test_velocity_becomes_a_clipped_increment(served):
    _, url, motion, _ = served
    with NaoqiRobot(url) as robot:
        robot.set_velocities(("RElbowRoll", "HeadYaw"), np.array([-100.0, 1.0]))
    names, goal, frac = motion.sent[0]
    # RElbowRoll at 1.0 rad, asked -100 rad/s: the facts sheet's 7.19 rad/s for 50 ms; HeadYaw
    # at 0.1 rad by 1 rad/s x 50 ms. The speed fraction covers the larger share of its maximum
    # speed (7.19 of 7.19) with the margin: capped at 1.
    assert goal == pytest.approx([1.0 - 7.19 * T, 0.1 + 1.0 * T], abs=1e-6)
    assert frac == pytest.approx(1.0)


def test_velocity_fraction_covers_the_increment(served):
    _, url, motion, _ = served
    with NaoqiRobot(url) as robot:
        robot.set_velocities(("HeadYaw",), np.array([0.827]))  # 10 % of 8.27 rad/s
    _, goal, frac = motion.sent[0]
    assert goal == pytest.approx([0.1 + 0.827 * T], abs=1e-6)
    assert frac == pytest.approx(1.25 * 0.1, rel=1e-5)  # 10 % of the speed, with the 1.25 margin


def test_velocity_increments_chain_from_the_previous_goal(served):
    """Two commands before the robot moved: the second goes on from the first goal (the robot's
    command still reads 0.1), so no increment is lost."""
    _, url, motion, _ = served
    with NaoqiRobot(url) as robot:
        robot.set_velocities(("HeadYaw",), np.array([1.0]))
        robot.set_velocities(("HeadYaw",), np.array([1.0]))
        robot.set_angles(("HeadYaw",), np.array([0.1]), 0.5)
        robot.set_velocities(("HeadYaw",), np.array([1.0]))  # after a position goal: afresh
    goals = [g[0] for n, g, f in motion.sent[:4]]
    assert goals == pytest.approx([0.1 + T, 0.1 + 2 * T, 0.1, 0.1 + T], abs=1e-6)


def test_non_finite_commands_never_leave(served):
    _, url, motion, _ = served
    with NaoqiRobot(url) as robot:
        with pytest.raises(ValueError):
            robot.set_angles(("HeadYaw",), np.array([np.nan]))
        with pytest.raises(ValueError):
            robot.set_velocities(("HeadYaw",), np.array([np.inf]))
        with pytest.raises(ValueError):
            robot.set_stiffness(("HeadYaw",), float("nan"))
        with pytest.raises(ValueError):
            robot.set_angles(("NoSuchJoint",), np.array([0.0]))
    assert motion.sent == []  # nothing was commanded, so nothing is held at the exit either


def test_stiffness_within_0_1(served):
    _, url, motion, _ = served
    with NaoqiRobot(url) as robot:
        robot.set_stiffness(("RShoulderPitch", "RElbowRoll"), 1.7)
    assert motion.stiff == [(["RShoulderPitch", "RElbowRoll"], [1.0, 1.0])]


def test_image_subscription_format_release_and_unsubscribe(served):
    _, url, _, video = served
    with NaoqiRobot(url) as robot:
        img = robot.get_image("CameraBottom", "320x240")
        img2 = robot.get_image("CameraBottom", "320x240")
        assert robot.image_stamp == pytest.approx(1000.25)
    assert video.subscribed == [("naograsp_CameraBottom_320x240", 1, 1, 11, 20)]
    expected = np.frombuffer(_pattern(1), np.uint8).reshape(H, W, 3)
    assert img.shape == (H, W, 3) and img.dtype == np.uint8
    assert np.array_equal(img, expected)
    assert img2[0, 0, 2] == 2  # the next frame
    deadline = time.monotonic() + 2.0
    while video.released < 2 and time.monotonic() < deadline:  # released asynchronously
        time.sleep(0.01)
    assert video.released == 2
    assert video.unsubscribed == ["naograsp_CameraBottom_320x240_0"]


def test_bytes_in_an_unbound_list_do_not_arrive_as_pixels():
    """The pitfall: without a raw field in the signature the pixels arrive as a string; the
    robot refuses them rather than reading text as an image."""
    s = qi.Session()
    s.listenStandalone("tcp://127.0.0.1:0")
    s.registerService("ALMotion", Motion())
    s.registerService("ALVideoDevice", UnboundVideo())
    try:
        with NaoqiRobot(s.endpoints()[0]) as robot:
            with pytest.raises(ValueError, match="not raw bytes|bytes, not"):
                robot.get_image()
    finally:
        s.close()


def test_decode_image_checks_the_fields():
    ok = [2, 1, 3, 11, 5, 500000, b"\x01" * 6, 1, 0.5, 0.4, -0.5, -0.4]
    img, stamp, cam = decode_image(ok)
    assert img.shape == (1, 2, 3) and stamp == pytest.approx(5.5) and cam == 1
    with pytest.raises(ValueError):
        decode_image(ok[:11])
    with pytest.raises(ValueError):
        decode_image([*ok[:3], 13, *ok[4:]])  # BGR is not what was asked
    with pytest.raises(ValueError):
        decode_image([*ok[:6], b"\x01" * 5, *ok[7:]])


def test_exception_and_ctrl_c_hold_the_arm_and_unsubscribe(served):
    _, url, motion, video = served
    for exc in (RuntimeError("method crashed"), KeyboardInterrupt()):
        motion.sent.clear()
        video.unsubscribed.clear()
        with pytest.raises(type(exc)):
            with NaoqiRobot(url) as robot:
                robot.get_image()
                robot.set_velocities(("RElbowRoll",), np.array([1.0]))
                raise exc
        # the commanded joint held at its current command (1.0 here), at full speed
        assert motion.sent[-1] == (["RElbowRoll"], [pytest.approx(1.0)], pytest.approx(1.0))
        assert video.unsubscribed == ["naograsp_CameraBottom_320x240_0"]


def test_sigterm_takes_the_same_way_out(served):
    _, url, motion, video = served
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(KeyboardInterrupt):
        with NaoqiRobot(url) as robot:
            robot.get_image()
            robot.set_angles(("HeadYaw",), np.array([0.2]))
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(1.0)  # the handler interrupts this
    assert video.unsubscribed == ["naograsp_CameraBottom_320x240_0"]
    assert motion.sent[-1][0] == ["HeadYaw"]
    assert signal.getsignal(signal.SIGTERM) is before  # restored


def test_lost_connection_raises_robot_lost_fast(served):
    session, url, _, _ = served
    robot = NaoqiRobot(url)
    robot.get_angles()
    session.close()
    t0 = time.monotonic()
    with pytest.raises(RobotLost):
        for _ in range(100):  # bounded: the loss is seen on the first call or the next ones
            robot.get_angles()
            robot.wait_cycle()
    assert time.monotonic() - t0 < 5.0
    robot.close()  # never raises once lost


def test_unanswered_call_is_robot_lost(served):
    _, url, motion, _ = served
    robot = NaoqiRobot(url, call_timeout_s=0.3)
    motion.delay_s = 1.0
    t0 = time.monotonic()
    with pytest.raises(RobotLost, match="did not answer getAngles"):
        robot.get_angles()
    assert time.monotonic() - t0 < 1.0
    motion.delay_s = 0.0
    robot.close()


def test_wait_cycle_keeps_20_hz(served):
    _, url, _, _ = served
    with NaoqiRobot(url) as robot:
        t0 = robot.time
        for _ in range(10):
            robot.wait_cycle()
        dt = robot.time - t0
    assert 10 * T - 0.01 <= dt <= 10 * T + 0.05
