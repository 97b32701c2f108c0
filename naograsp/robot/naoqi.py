"""A NAOqi robot over LibQi (``qi``): the robot interface (`naograsp.robot.interface.NaoRobot`)
on a real Nao, or on anything that serves NAOqi 2.8's ``ALMotion`` and ``ALVideoDevice``
(``naograsp serve-naoqi``, the simulator served as a robot).

What goes over the wire (NAOqi 2.8's signatures and units: radians, seconds, fractions of a
joint's maximum speed, 0..1 stiffness and hand opening):

* encoders: ``ALMotion.getAngles(names, True)``; the angles being commanded (the motion's current
  set-points): ``getAngles(names, False)``;
* a position goal: ``ALMotion.setAngles(names, angles, fractionMaxSpeed)`` (non-blocking);
* a velocity command for one control period becomes a position increment: the goal moves by
  ``q̇ T`` (T = 50 ms, the papers' 20 Hz), sent with ``setAngles`` at the fraction of the maximum
  speed that covers the way there in one period (``velocity_fraction``); a controller that stops
  talking leaves the joints at most about one increment from where they were;
* stiffness: ``ALMotion.setStiffnesses(names, stiffnesses)``;
* the hand: the ``RHand`` / ``LHand`` angle through ``setAngles`` (1 open, 0 closed), not the
  blocking ``openHand`` / ``closeHand``, which would stall the 20 Hz loop for the hand's travel;
* images: ``ALVideoDevice.subscribeCamera(name, camera, resolution, kRGBColorSpace, 20)`` once per
  camera and resolution (the bottom camera at kQVGA: ``(name, 1, 1, 11, 20)``), then
  ``getImageRemote(handle)`` per frame, whose 12 fields are width, height, layers, colour space,
  seconds, microseconds, the pixels, the camera's index and its field of view (left, top, right,
  bottom angles); each image is released (``releaseImage``) and every subscription is
  unsubscribed on the way out (``close``; the robot is a context manager, and SIGTERM is turned
  into the same exit path as Ctrl-C while it is open).

Before anything leaves the process a command is made safe: angles clipped to the joint limits and
velocities to the joint speeds of Nao's published facts (``nao_model``), non-finite values
refused (``ValueError``, nothing sent), speed fractions within (0, 1].

Time: ``time`` is this process's monotonic clock since the robot was opened (or since
``restart_clock``: a trial's start), and ``wait_cycle`` sleeps to the next 50 ms tick of it. An
image's time is its own timestamp (the robot's clock), mapped onto ``time`` by the smallest
receive-minus-stamp offset seen so far (the clocks' offset plus the least transport delay):
``image_time``; ``image_age_s`` is how much older than that the last image was when it arrived
(0 for the freshest one seen: the camera's period and the transport's jitter).

A lost robot -- the session disconnected, or a call unanswered within ``call_timeout_s`` -- raises
``RobotLost`` from whichever call noticed it; closing then skips the calls that cannot reach the
robot. Otherwise ``close`` (on every way out: end of the ``with`` block, an exception, Ctrl-C)
holds the joints this process commanded at their current command (the arm stops where it is,
stiffness kept) and unsubscribes the camera.
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
from types import FrameType
from typing import Any

import numpy as np

from naograsp.perception.camera import CameraIntrinsics
from naograsp.robot.interface import CAMERAS, CONTROL_PERIOD_S, RESOLUTIONS
from naograsp.robot.naoqi_protocol import (  # noqa: F401  (re-exported)
    CAMERA_FPS,
    CAMERA_INDEX,
    DEFAULT_PORT,
    JOINTS,
    K_RGB_COLORSPACE,
    MIN_SPEED_FRACTION,
    RESOLUTION_INDEX,
    VELOCITY_FRACTION_MARGIN,
    JointTable,
    decode_image,
    joint_limits,
    parse_url,
    velocity_fraction,
)

# Chosen: a robot on the LAN answers in milliseconds; 2 s keeps `trial --robot` at an address
# where nothing NAOqi answers under 5 s to its exit 2, start-up included.
CONNECT_TIMEOUT_S = 2.0
CALL_TIMEOUT_S = 1.0  # chosen: a round trip takes ~1 ms; 1 s unanswered is a robot gone


class RobotUnreachable(ConnectionError):
    """No NAOqi robot at the address (nothing listening, not NAOqi, services missing)."""


class RobotLost(ConnectionError):
    """The robot stopped answering during the run (disconnected, or a call timed out)."""


def _qi():
    """LibQi, loaded before Pinocchio's collision library (see `check_load_order`)."""
    check_load_order()
    try:
        import qi
    except ImportError as e:  # pragma: no cover - depends on the install
        raise ImportError(
            "the NAOqi robot needs LibQi's Python bindings: pip install 'naograsp[naoqi]'"
        ) from e
    return qi


def check_load_order() -> None:
    """RuntimeError if Pinocchio's collision library ``coal`` was loaded before LibQi: then a
    session's failed connect is never reported and closing it hangs for ever (qi 3.1.5 with the
    cmeel pin wheels). ``import naograsp`` loads qi first; a program that imports pinocchio
    itself must import naograsp (or qi) before it."""
    mods = list(sys.modules)  # in import order
    if "coal" in sys.modules and ("qi" not in sys.modules or mods.index("coal") < mods.index("qi")):
        raise RuntimeError(
            "LibQi (qi) was loaded after pinocchio: import naograsp (or qi) before pinocchio"
        )


def silence_qi_log(level: str = "SILENT") -> None:
    """LibQi logs to stderr (e.g. a warning whenever a Session is made outside a qi.Application);
    a client keeps its stderr for its own one-line messages."""
    import qi.logging

    qi.logging.setLevel(getattr(qi.logging, level))


class NaoqiRobot:
    """The robot interface over a ``qi.Session`` to ``tcp://HOST:PORT`` (see the module
    docstring). Use as a context manager::

        with NaoqiRobot("tcp://127.0.0.1:9559") as robot:
            method.run(robot, kin, ctx)
    """

    def __init__(
        self,
        url: str,
        control_period: float = CONTROL_PERIOD_S,
        connect_timeout_s: float = CONNECT_TIMEOUT_S,
        call_timeout_s: float = CALL_TIMEOUT_S,
        subscriber: str = "naograsp",
        quiet_qi: bool = True,
    ) -> None:
        qi = _qi()
        if quiet_qi:
            silence_qi_log()
        self.url = parse_url(url)
        self.control_period = control_period
        self.call_timeout_s = call_timeout_s
        self.subscriber = subscriber
        self.joint_names: tuple[str, ...] = JOINTS
        self._index = {n: i for i, n in enumerate(JOINTS)}
        self.limits = JointTable.nao()
        self._lost: str | None = None
        self._closed = False
        self._commanded: set[str] = set()
        self._vel_goal = np.zeros(len(JOINTS))  # goal of each joint's last velocity command
        self._vel_time = np.full(len(JOINTS), -np.inf)  # ... and when it was sent
        self._subs: dict[tuple[str, str], str] = {}
        self._intrinsics = {r: CameraIntrinsics.nao(*wh) for r, wh in RESOLUTIONS.items()}
        self._offset: float | None = None  # min(receive time - image stamp)
        self.image_stamp: float | None = None
        self.image_time: float | None = None
        self.image_age_s: float | None = None
        self.image_ages: list[float] = []
        self.overruns = 0  # control periods the caller overran (wait_cycle found the tick gone)
        self.calls = 0
        self._old_sigterm: Any = None
        self.session = qi.Session()
        try:
            self.session.connect(self.url, _async=True).value(int(connect_timeout_s * 1000))
            self.motion = self._service("ALMotion", connect_timeout_s)
            self.video = self._service("ALVideoDevice", connect_timeout_s)
        except RuntimeError as e:
            self._close_session()
            raise RobotUnreachable(f"no NAOqi robot at {self.url}: {_first_line(e)}") from None
        self.session.disconnected.connect(self._on_disconnected)
        self._t0 = time.monotonic()
        self._tick = self._t0 + control_period

    def _service(self, name: str, timeout_s: float) -> Any:
        try:
            return self.session.service(name, _async=True).value(int(timeout_s * 1000))
        except RuntimeError as e:
            raise RuntimeError(f"service {name}: {_first_line(e)}") from None

    def _on_disconnected(self, reason: Any = None) -> None:
        if self._lost is None:
            self._lost = f"connection to {self.url} lost ({reason or 'disconnected'})"

    # --- context manager and clean-up ----------------------------------------------------------
    def __enter__(self) -> NaoqiRobot:
        if threading.current_thread() is threading.main_thread():
            self._old_sigterm = signal.signal(signal.SIGTERM, _sigterm_as_interrupt)
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            self.close()
        finally:
            if self._old_sigterm is not None:
                signal.signal(signal.SIGTERM, self._old_sigterm)
                self._old_sigterm = None

    def close(self) -> None:
        """Hold the commanded joints where they are now, unsubscribe the cameras, close the
        session (each step skipped once the robot is lost; never raises)."""
        if self._closed:
            return
        self._closed = True
        if self._lost is None:
            self._hold()
        for handle in list(self._subs.values()):
            if self._lost is None:
                try:
                    self._call(self.video, "unsubscribe", handle)
                except (RobotLost, RuntimeError):
                    pass
        self._subs.clear()
        self._close_session()

    def _hold(self) -> None:
        names = [n for n in JOINTS if n in self._commanded]
        if not names:
            return
        try:
            cmd = self._call(self.motion, "getAngles", names, False)
            self._call(self.motion, "setAngles", names, [float(x) for x in cmd], 1.0)
        except (RobotLost, RuntimeError):
            pass

    def _close_session(self) -> None:
        try:
            self.session.close()
        except RuntimeError:
            pass

    @property
    def lost(self) -> str | None:
        """Why the robot is lost (None while it answers)."""
        return self._lost

    # --- transport -------------------------------------------------------------------------
    def _call(self, service: Any, method: str, *args: Any) -> Any:
        """One call, answered within ``call_timeout_s`` or ``RobotLost``; an error the robot
        reports while the session stays up is a RuntimeError naming the call."""
        if self._lost is not None:
            raise RobotLost(self._lost)
        self.calls += 1
        try:
            return getattr(service, method)(*args, _async=True).value(
                int(self.call_timeout_s * 1000)
            )
        except RuntimeError as e:
            msg = _first_line(e)
            if self._lost is None and (not self.session.isConnected() or "timeout" in msg.lower()):
                self._lost = f"{self.url} did not answer {method} ({msg})"
            if self._lost is not None:
                raise RobotLost(self._lost) from None
            raise RuntimeError(f"{method}: {msg}") from None

    def _idx(self, names: tuple[str, ...]) -> np.ndarray:
        try:
            return np.array([self._index[n] for n in names], dtype=int)
        except KeyError as e:
            raise ValueError(f"unknown joint {e.args[0]!r}") from None

    # --- ALMotion ----------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return time.monotonic() - self._t0

    def restart_clock(self) -> None:
        """``time`` from 0 now (a trial's start, after the robot was put in its start pose)."""
        self._t0 = time.monotonic()
        self._tick = self._t0 + self.control_period
        self._vel_time[:] = -np.inf

    def get_angles(self, names: tuple[str, ...] | None = None) -> np.ndarray:
        return np.array(self._call(self.motion, "getAngles", list(names or JOINTS), True))

    def get_commands(self, names: tuple[str, ...] | None = None) -> np.ndarray:
        return np.array(self._call(self.motion, "getAngles", list(names or JOINTS), False))

    def safe_angles(self, names: tuple[str, ...], angles: np.ndarray) -> np.ndarray:
        """``angles`` within the joints' limits; ValueError if any is not finite."""
        i = self._idx(names)
        a = np.asarray(angles, dtype=float).reshape(len(i))
        if not np.all(np.isfinite(a)):
            raise ValueError(f"non-finite joint angle for {names}: nothing sent")
        return np.clip(a, self.limits.lower[i], self.limits.upper[i])

    def safe_velocities(self, names: tuple[str, ...], velocities: np.ndarray) -> np.ndarray:
        """``velocities`` within the joints' maximum speeds; ValueError if any is not finite."""
        i = self._idx(names)
        v = np.asarray(velocities, dtype=float).reshape(len(i))
        if not np.all(np.isfinite(v)):
            raise ValueError(f"non-finite joint velocity for {names}: nothing sent")
        return np.clip(v, -self.limits.vmax[i], self.limits.vmax[i])

    def set_angles(
        self, names: tuple[str, ...], angles: np.ndarray, speed_fraction: float = 1.0
    ) -> None:
        a = self.safe_angles(names, angles)
        if not math.isfinite(speed_fraction):
            raise ValueError("non-finite speed fraction: nothing sent")
        f = min(1.0, max(MIN_SPEED_FRACTION, float(speed_fraction)))
        self._vel_time[self._idx(names)] = -np.inf  # a position goal ends a chain of increments
        self._commanded.update(names)
        self._call(self.motion, "setAngles", list(names), a.tolist(), f)

    def set_velocities(self, names: tuple[str, ...], velocities: np.ndarray) -> None:
        """The goal moves by ``q̇ T``, within the limits, sent at the speed fraction that covers
        the way from the current command (``getAngles(names, False)``) to it in one period.

        From where: the goal of the joint's previous velocity command if it was sent within the
        last 1.5 periods (a chain of increments: the robot's clock and ours are not in phase, so
        two commands may reach it within one of its periods, and an increment taken from the
        command would then be lost), kept within one period's travel at full speed of the
        current command; otherwise the current command."""
        v = self.safe_velocities(names, velocities)
        i = self._idx(names)
        T = self.control_period
        cmd = np.array(self._call(self.motion, "getAngles", list(names), False))
        now = self.time
        lo, hi, vmax = self.limits.lower[i], self.limits.upper[i], self.limits.vmax[i]
        chained = now - self._vel_time[i] < 1.5 * T
        base = np.where(chained, np.clip(self._vel_goal[i], cmd - vmax * T, cmd + vmax * T), cmd)
        goal = np.clip(base + v * T, lo, hi)
        self._vel_goal[i], self._vel_time[i] = goal, now
        self._commanded.update(names)
        frac = velocity_fraction(goal - cmd, vmax, T)
        self._call(self.motion, "setAngles", list(names), goal.tolist(), frac)

    def set_stiffness(self, names: tuple[str, ...], stiffness: float) -> None:
        self._idx(names)
        if not math.isfinite(stiffness):
            raise ValueError("non-finite stiffness: nothing sent")
        s = min(1.0, max(0.0, float(stiffness)))
        self._call(self.motion, "setStiffnesses", list(names), [s] * len(names))

    def get_stiffnesses(self, names: tuple[str, ...]) -> np.ndarray:
        return np.array(self._call(self.motion, "getStiffnesses", list(names)))

    def open_hand(self, side: str) -> None:
        self.set_angles((f"{side}Hand",), np.array([1.0]), 1.0)

    def close_hand(self, side: str) -> None:
        self.set_angles((f"{side}Hand",), np.array([0.0]), 1.0)

    def hand_opening(self, side: str) -> float:
        return float(self.get_angles((f"{side}Hand",))[0])

    def move_to(
        self, angles: dict[str, float], speed_fraction: float, timeout_s: float, tol: float = 0.02
    ) -> float:
        """Joint-space move to ``angles`` at ``speed_fraction``, waiting (control periods) until
        every encoder is within ``tol`` rad of its goal or ``timeout_s``; the largest remaining
        error (rad)."""
        names = tuple(angles)
        goal = self.safe_angles(names, np.array([angles[n] for n in names]))
        self.set_angles(names, goal, speed_fraction)
        t_end = self.time + timeout_s
        while True:
            err = float(np.max(np.abs(self.get_angles(names) - goal)))
            if err <= tol or self.time >= t_end:
                return err
            self.wait_cycle()

    # --- ALVideoDevice -----------------------------------------------------------------------
    def intrinsics(
        self, camera: str = "CameraBottom", resolution: str = "320x240"
    ) -> CameraIntrinsics:
        return self._intrinsics[resolution]

    def _subscription(self, camera: str, resolution: str) -> str:
        key = (camera, resolution)
        if key not in self._subs:
            if camera not in CAMERAS:
                raise ValueError(f"unknown camera {camera!r}")
            if resolution not in RESOLUTION_INDEX:
                raise ValueError(f"unknown resolution {resolution!r}")
            self._subs[key] = str(
                self._call(
                    self.video,
                    "subscribeCamera",
                    f"{self.subscriber}_{camera}_{resolution}",
                    CAMERA_INDEX[camera],
                    RESOLUTION_INDEX[resolution],
                    K_RGB_COLORSPACE,
                    CAMERA_FPS,
                )
            )
        return self._subs[key]

    def get_image(self, camera: str = "CameraBottom", resolution: str = "320x240") -> np.ndarray:
        """The camera's latest frame (RGB); waits up to ``call_timeout_s`` for a first one."""
        handle = self._subscription(camera, resolution)
        t_end = time.monotonic() + self.call_timeout_s
        while True:
            fields = self._call(self.video, "getImageRemote", handle)
            if fields is not None or time.monotonic() >= t_end:
                break
            time.sleep(0.005)
        received = self.time
        img, stamp, _ = decode_image(fields)
        try:  # the pixels are ours now; nothing to wait for
            self.video.releaseImage(handle, _async=True)
        except RuntimeError:
            pass
        w, h = RESOLUTIONS[resolution]
        if img.shape[:2] != (h, w):
            raise ValueError(f"asked for {resolution}, got {img.shape[1]}x{img.shape[0]}")
        off = received - stamp
        if self._offset is None or off < self._offset:
            self._offset = off
        self.image_stamp = stamp
        self.image_time = stamp + self._offset
        self.image_age_s = received - self.image_time
        self.image_ages.append(self.image_age_s)
        return img

    # --- time --------------------------------------------------------------------------------
    def wait_cycle(self) -> None:
        """Sleep to the next control tick (a caller that overran it starts a new period now)."""
        if self._lost is not None:
            raise RobotLost(self._lost)
        now = time.monotonic()
        if now < self._tick:
            time.sleep(self._tick - now)
            self._tick += self.control_period
        else:
            self.overruns += 1
            self._tick = now + self.control_period
        if self._lost is not None:
            raise RobotLost(self._lost)

    def stats(self) -> dict[str, Any]:
        """Transport figures for the trial record."""
        ages = np.array(self.image_ages) if self.image_ages else None
        return {
            "robot_calls": self.calls,
            "robot_overruns": self.overruns,
            "image_age_median_s": None if ages is None else float(np.median(ages)),
            "image_age_max_s": None if ages is None else float(ages.max()),
        }


def _sigterm_as_interrupt(signum: int, frame: FrameType | None) -> None:
    """SIGTERM takes Ctrl-C's way out (the ``with`` block's clean-up runs)."""
    raise KeyboardInterrupt(f"signal {signum}")


def _first_line(e: BaseException) -> str:
    s = str(e).strip()
    return s.splitlines()[0] if s else type(e).__name__
