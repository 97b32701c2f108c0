"""The simulated Nao served as a NAOqi robot: ``ALMotion`` and ``ALVideoDevice`` over LibQi.

Any NAOqi client (``naograsp.robot.naoqi.NaoqiRobot``, or a script written for a real Nao) drives
the simulator as it would drive the robot: the same service names, method signatures, units and
image format as NAOqi 2.8 for the subset below. The simulation runs in real time in its own
thread: one control period (the 20 Hz of the papers' camera) at a time -- the commands approach
their goals at Nao's joint speeds (`SimNao`), the physics runs the period's sub-steps, then every
subscribed camera renders one frame -- each period started on a wall-clock deadline. A client sees a
robot's timing: its calls arrive while the physics runs, and it gets the latest frame.

The subset served (NAOqi 2.8's signatures; names may be a joint, a chain -- ``Head``, ``LArm``,
``RArm``, ``LLeg``, ``RLeg``, ``Body`` -- or a list of them, as NAOqi takes them):

* ALMotion: ``getAngles(names, useSensors)`` (encoders through the realism profile's model, or
  the angles being commanded), ``setAngles(names, angles, fractionMaxSpeed)``,
  ``changeAngles(names, changes, fractionMaxSpeed)``, ``setStiffnesses(names, stiffnesses)``,
  ``getStiffnesses(names)``, ``openHand(hand)`` / ``closeHand(hand)`` (blocking until the hand
  stops; unlike NAOqi they keep the motor's stiffness, since the simulated hand, unlike the real
  one's non-back-drivable gear, would let go of the cube), ``getLimits(name)``,
  ``getBodyNames(name)``, ``wakeUp()``, ``robotIsWakeUp()``.
* ALVideoDevice: ``subscribeCamera(name, cameraIndex, resolution, colorSpace, fps)`` (kQQVGA,
  kQVGA, kVGA; kRGBColorSpace 11 or kBGRColorSpace 13), ``getImageRemote(handle)`` (the 12
  fields, the pixels as raw bytes: bound to ``(iiiiiiriffff)``; a Python ``bytes`` inside a
  plain list would arrive as its repr string), ``releaseImage(handle)``, ``unsubscribe(handle)``,
  ``getSubscribers()``. A frame's timestamp is the robot's clock when it was rendered: the
  server's wall-clock time at the simulation's start plus the simulated time.

The ground truth stays here. The scored outcome (the trial runner's rule: the cube held by the
thumb and a finger, off the table, its bottom at least ``lift_success_m`` above it -> success;
lifted while held at some point, or still above the table, but not now -> dropped; else missed)
is logged as a ``truth {json}`` line whenever the last camera subscription ends (a client's trial
ends by unsubscribing) and when the server stops (SIGINT, SIGTERM, ``duration_s``).
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
import qi

from naograsp.robot.interface import RESOLUTIONS
from naograsp.robot.nao_model import ARM, HAND_TORQUE, HAND_VEL, HEAD, LEG, max_velocities
from naograsp.robot.naoqi import CAMERA_INDEX, K_RGB_COLORSPACE, RESOLUTION_INDEX, joint_limits
from naograsp.sim.sim_robot import SimNao
from naograsp.sim.world import GroundTruth

K_BGR_COLORSPACE = 13
COLOR_SPACES = (K_RGB_COLORSPACE, K_BGR_COLORSPACE)
RESOLUTION_SIZE = {i: RESOLUTIONS[r] for r, i in RESOLUTION_INDEX.items()}
CAMERA_NAME = {i: c for c, i in CAMERA_INDEX.items()}
# Chosen: a served robot more than 0.5 s behind the wall clock (a machine too busy to keep up)
# restarts its clock rather than racing through 10 periods unseen.
CATCH_UP_S = 0.5

_ARM_NAMES = tuple(j[0] for j in ARM) + ("Hand",)
CHAINS: dict[str, tuple[str, ...]] = {
    "Head": tuple(j[0] for j in HEAD),
    "LArm": tuple(f"L{n}" for n in _ARM_NAMES),
    "LLeg": tuple(f"L{j[0]}" for j in LEG),
    "RLeg": tuple(f"R{j[0]}" for j in LEG),
    "RArm": tuple(f"R{n}" for n in _ARM_NAMES),
}
# NAOqi's body order: head, left arm, left leg, right leg, right arm (26 joints on the H25).
BODY = CHAINS["Head"] + CHAINS["LArm"] + CHAINS["LLeg"] + CHAINS["RLeg"] + CHAINS["RArm"]
for _alias in ("Body", "JointActuators", "Joints", "Actuators"):
    CHAINS[_alias] = BODY
# The second hip yaw-pitch joint is the first one's motor (read: its angle; commands: ignored).
_MIRRORED = {"RHipYawPitch": "LHipYawPitch"}


def expand_names(names: Any) -> list[str]:
    """NAOqi names (a joint, a chain, or a list of them) -> joint names; ValueError if unknown."""
    items = [names] if isinstance(names, str) else list(names)
    out: list[str] = []
    for n in items:
        if not isinstance(n, str):
            raise ValueError(f"joint names must be strings, not {type(n).__name__}")
        if n in CHAINS:
            out.extend(CHAINS[n])
        elif n in BODY:
            out.append(n)
        else:
            raise ValueError(f"unknown joint or chain {n!r}")
    return out


def _values(values: Any, n: int) -> np.ndarray:
    """One value per joint: a number or a list of 1 (for all of them) or n numbers."""
    v = np.atleast_1d(np.asarray(values, dtype=float)).ravel()
    if len(v) == 1:
        v = np.repeat(v, n)
    if len(v) != n:
        raise ValueError(f"{len(v)} values for {n} joints")
    if not np.all(np.isfinite(v)):
        raise ValueError("non-finite value")
    return v


@dataclass
class _Subscriber:
    camera: str
    resolution: str
    color_space: int
    fps: int


class SimNaoServer:
    """The state shared by the services and the real-time loop (one lock for the simulation)."""

    def __init__(
        self,
        robot: SimNao,
        truth: GroundTruth,
        lift_success_m: float = 0.03,
        log: Callable[[str], None] = print,
    ) -> None:
        self.robot, self._truth, self.lift_success_m = robot, truth, lift_success_m
        self.log = log
        self.lock = threading.RLock()
        self.epoch = time.time()  # the robot clock at simulated time 0
        self.subscribers: dict[str, _Subscriber] = {}
        self.frames: dict[tuple[str, str], tuple[bytes, float]] = {}
        self.cycles = 0
        self.late_cycles = 0  # periods started after their deadline had passed by > one period
        self.clipped_commands = 0  # received angles beyond a joint limit (clipped here)
        self.ever_held_lifted = False
        self.diverged = False
        self.stop_event = threading.Event()
        self.wall_start: float | None = None
        self.wall_end: float | None = None
        self._limits = joint_limits()
        self._acts = set(robot.joint_names)

    # --- the simulation ---------------------------------------------------------------------
    def cycle(self) -> None:
        """One control period: commands and physics, the truth's bookkeeping (under the lock),
        then the frames (outside it: only this thread writes the simulation's state, and the
        images draw their noise from a stream of their own, so the services' calls need not wait
        for the renderer)."""
        with self.lock:
            if self.diverged:
                return
            self.robot.wait_cycle()
            self.cycles += 1
            if not self.robot.world.check_finite():
                self.diverged = True
                self.log("serve-naoqi: the simulation diverged; the robot stops here")
                return
            if self._held_lifted():
                self.ever_held_lifted = True
            wanted = {(s.camera, s.resolution) for s in self.subscribers.values()}
            stamp = self.epoch + self.robot.time
        for cam, res in wanted:
            img = self.robot.get_image(cam, res)
            self.frames[(cam, res)] = (np.ascontiguousarray(img).tobytes(), stamp)

    def warm_up(self, camera: str = "CameraBottom", resolution: str = "320x240") -> None:
        """Make the renderer of a camera's resolution now (its GL context takes a few tenths of a
        second), in the thread that will render, before the clock starts."""
        w, h = RESOLUTIONS[resolution]
        self.robot.world.render(camera, w, h)

    def run(self, duration_s: float | None = None) -> None:
        """Step in real time until ``stop_event`` (or ``duration_s`` of wall time). A period that
        starts late is caught up by the next ones, run back to back, unless it is more than
        ``CATCH_UP_S`` late (then the clock restarts from now: ``late_cycles``)."""
        T = self.robot.control_period
        self.wall_start = start = time.monotonic()
        deadline = start
        try:
            while not self.stop_event.is_set():
                if duration_s is not None and time.monotonic() - start >= duration_s:
                    break
                self.cycle()
                deadline += T
                delay = deadline - time.monotonic()
                if delay > 0:
                    self.stop_event.wait(delay)
                elif delay < -CATCH_UP_S:  # too far behind to catch up: real time from now on
                    self.late_cycles += 1
                    deadline = time.monotonic()
                # (behind by less: the next periods run back to back until it has caught up)
        finally:
            self.wall_end = time.monotonic()

    def real_time_factor(self) -> float | None:
        """Simulated time over wall time since the loop started."""
        if self.wall_start is None:
            return None
        wall = (self.wall_end or time.monotonic()) - self.wall_start
        return self.robot.time / wall if wall > 0 else None

    # --- the ground truth -------------------------------------------------------------------
    def _held_lifted(self) -> bool:
        t = self._truth
        return t.cube_held("R") and t.cube_height_above_table() >= self.lift_success_m

    def truth(self) -> dict[str, Any]:
        """The scored outcome now (see the module docstring)."""
        with self.lock:
            t = self._truth
            lift = t.cube_height_above_table()
            if self.diverged:
                outcome = "sim_error"
            elif self._held_lifted():
                outcome = "success"
            elif self.ever_held_lifted or lift > 0.01:
                outcome = "dropped"
            else:
                outcome = "missed"
            return {
                "outcome": outcome,
                "success": outcome == "success",
                "cube_lift_m": float(lift),
                "cube_held": bool(t.cube_held("R")),
                "cube_xy": [float(x) for x in t.cube_pose()[:2, 3]],
                "sim_time_s": float(self.robot.time),
            }

    def log_truth(self, why: str) -> dict[str, Any]:
        out = {"why": why, **self.truth()}
        self.log(f"serve-naoqi: truth {json.dumps(out)}")
        return out

    # --- ALMotion's work --------------------------------------------------------------------
    def angles(self, names: Any, use_sensors: bool) -> list[float]:
        joints = expand_names(names)
        acts = tuple(_MIRRORED.get(n, n) for n in joints)
        with self.lock:
            q = self.robot.get_angles(acts) if use_sensors else self.robot.setpoints(acts)
        return [float(x) for x in q]

    def _commandable(self, joints: list[str], values: np.ndarray) -> tuple[tuple[str, ...], Any]:
        keep = [i for i, n in enumerate(joints) if n in self._acts]
        return tuple(joints[i] for i in keep), values[keep]

    def set_angles(self, names: Any, angles: Any, fraction: float, relative: bool = False) -> None:
        joints = expand_names(names)
        values = _values(angles, len(joints))
        if not np.isfinite(fraction):
            raise ValueError("non-finite fractionMaxSpeed")
        acts, values = self._commandable(joints, values)
        with self.lock:
            if relative:  # changeAngles: from the angles being commanded now
                values = values + self.robot.setpoints(acts)
            for n, v in zip(acts, values, strict=True):
                lo, hi = self._limits[n]
                self.clipped_commands += int(v < lo - 1e-9 or v > hi + 1e-9)
            self.robot.set_angles(acts, values, float(fraction))  # clipped by SimNao

    def set_stiffnesses(self, names: Any, stiffnesses: Any) -> None:
        joints = expand_names(names)
        acts, values = self._commandable(joints, _values(stiffnesses, len(joints)))
        with self.lock:
            for n, v in zip(acts, values, strict=True):
                self.robot.set_stiffness((n,), float(v))

    def stiffnesses(self, names: Any) -> list[float]:
        joints = [_MIRRORED.get(n, n) for n in expand_names(names)]
        with self.lock:
            s = self.robot._stiffness  # the commanded stiffness, actuator order
            idx = self.robot._index(tuple(joints))
            return [float(x) for x in s[idx]]

    def move_hand(self, hand: str, opening: float, timeout_s: float = 2.0) -> None:
        """openHand / closeHand: the hand's goal, then wait until it stops (or ``timeout_s``)."""
        if hand not in ("LHand", "RHand"):
            raise ValueError(f"unknown hand {hand!r}: LHand or RHand")
        with self.lock:
            self.robot.set_angles((hand,), np.array([opening]), 1.0)
        t_end = time.monotonic() + timeout_s
        last = None
        while time.monotonic() < t_end and not self.stop_event.is_set():
            time.sleep(self.robot.control_period)
            q = self.angles(hand, True)[0]
            if abs(q - opening) < 0.02 or (last is not None and abs(q - last) < 1e-4):
                return
            last = q

    # --- ALVideoDevice's work ---------------------------------------------------------------
    def subscribe(self, name: str, camera: int, resolution: int, space: int, fps: int) -> str:
        if camera not in CAMERA_NAME:
            raise ValueError(f"camera index {camera}: 0 (top) or 1 (bottom)")
        if resolution not in RESOLUTION_SIZE:
            raise ValueError(f"resolution {resolution}: 0 (kQQVGA), 1 (kQVGA) or 2 (kVGA)")
        if space not in COLOR_SPACES:
            raise ValueError(f"colour space {space}: 11 (kRGBColorSpace) or 13 (kBGRColorSpace)")
        if not 1 <= fps <= 30:
            raise ValueError(f"fps {fps}: 1 .. 30")
        res = f"{RESOLUTION_SIZE[resolution][0]}x{RESOLUTION_SIZE[resolution][1]}"
        with self.lock:
            handle, k = name, 0
            while handle in self.subscribers:
                handle, k = f"{name}_{k}", k + 1
            self.subscribers[handle] = _Subscriber(CAMERA_NAME[camera], res, space, fps)
        self.log(f"serve-naoqi: {handle} subscribed to {CAMERA_NAME[camera]} {res}")
        return handle

    def unsubscribe(self, handle: str) -> bool:
        with self.lock:
            found = self.subscribers.pop(handle, None) is not None
            last = found and not self.subscribers
        if found:
            self.log(f"serve-naoqi: {handle} unsubscribed")
        if last:
            self.log_truth("last camera subscription ended")
        return found

    def image(self, handle: str, wait_s: float = 0.5) -> list[Any] | None:
        """The subscriber's latest frame as ``getImageRemote``'s 12 fields. A new subscription's
        first frame comes with the next period (the simulation's thread renders: its GL context
        is current there), so this waits up to ``wait_s`` for it; None if none came."""
        t_end = time.monotonic() + wait_s
        while True:
            with self.lock:
                sub = self.subscribers.get(handle)
                if sub is None:
                    raise ValueError(f"no subscriber {handle!r}")
                frame = self.frames.get((sub.camera, sub.resolution))
            if frame is not None or time.monotonic() >= t_end or self.stop_event.is_set():
                break
            time.sleep(0.005)
        if frame is None:
            return None
        data, stamp = frame
        w, h = RESOLUTIONS[sub.resolution]
        if sub.color_space == K_BGR_COLORSPACE:
            data = np.frombuffer(data, np.uint8).reshape(h, w, 3)[:, :, ::-1].tobytes()
        sec = int(stamp)
        usec = int(round((stamp - sec) * 1e6))
        intr = self.robot.intrinsics(sub.camera, sub.resolution)
        half_h = float(np.arctan((w / 2) / intr.fx))
        half_v = float(np.arctan((h / 2) / intr.fy))
        cam = CAMERA_INDEX[sub.camera]
        return [w, h, 3, sub.color_space, sec, usec, data, cam, half_h, half_v, -half_h, -half_v]


def _limits_row(name: str) -> list[float]:
    """[min, max, max velocity, max torque] of one joint (getLimits), from nao_model."""
    lo, hi = joint_limits()[name]
    torque = {f"{s}Hand": HAND_TORQUE for s in "LR"} | {j[0]: j[6] for j in HEAD}
    for s in "LR":
        torque.update({f"{s}{j[0]}": j[6] for j in ARM + LEG})
    vmax = max_velocities() | {"LHand": HAND_VEL, "RHand": HAND_VEL}
    return [float(lo), float(hi), float(vmax[name]), float(torque[name])]


class ALMotion:
    """NAOqi 2.8's ``ALMotion``, the subset the grasp methods use (see the module docstring)."""

    def __init__(self, server: SimNaoServer) -> None:
        self._s = server

    @qi.bind(qi.List(qi.Float), (qi.Dynamic, qi.Bool))
    def getAngles(self, names: Any, useSensors: bool) -> list[float]:  # noqa: N802,N803
        return self._s.angles(names, bool(useSensors))

    @qi.bind(qi.Void, (qi.Dynamic, qi.Dynamic, qi.Float))
    def setAngles(self, names: Any, angles: Any, fractionMaxSpeed: float) -> None:  # noqa: N802,N803
        self._s.set_angles(names, angles, fractionMaxSpeed)

    @qi.bind(qi.Void, (qi.Dynamic, qi.Dynamic, qi.Float))
    def changeAngles(self, names: Any, changes: Any, fractionMaxSpeed: float) -> None:  # noqa: N802,N803
        self._s.set_angles(names, changes, fractionMaxSpeed, relative=True)

    @qi.bind(qi.Void, (qi.Dynamic, qi.Dynamic))
    def setStiffnesses(self, names: Any, stiffnesses: Any) -> None:  # noqa: N802
        self._s.set_stiffnesses(names, stiffnesses)

    @qi.bind(qi.List(qi.Float), (qi.Dynamic,))
    def getStiffnesses(self, jointName: Any) -> list[float]:  # noqa: N802,N803
        return self._s.stiffnesses(jointName)

    @qi.bind(qi.Void, (qi.String,))
    def openHand(self, handName: str) -> None:  # noqa: N802,N803
        self._s.move_hand(handName, 1.0)

    @qi.bind(qi.Void, (qi.String,))
    def closeHand(self, handName: str) -> None:  # noqa: N802,N803
        self._s.move_hand(handName, 0.0)

    @qi.bind(qi.List(qi.List(qi.Float)), (qi.Dynamic,))
    def getLimits(self, name: Any) -> list[list[float]]:  # noqa: N802
        return [_limits_row(n) for n in expand_names(name)]

    @qi.bind(qi.List(qi.String), (qi.String,))
    def getBodyNames(self, name: str) -> list[str]:  # noqa: N802
        return expand_names(name)

    @qi.bind(qi.Void, ())
    def wakeUp(self) -> None:  # noqa: N802
        self._s.set_stiffnesses("Body", 1.0)

    @qi.bind(qi.Bool, ())
    def robotIsWakeUp(self) -> bool:  # noqa: N802
        return min(self._s.stiffnesses("Body")) > 0.0


class ALVideoDevice:
    """NAOqi 2.8's ``ALVideoDevice``, remote images only (see the module docstring)."""

    def __init__(self, server: SimNaoServer) -> None:
        self._s = server

    @qi.bind(qi.String, (qi.String, qi.Int32, qi.Int32, qi.Int32, qi.Int32))
    def subscribeCamera(  # noqa: N802
        self,
        name: str,
        cameraIndex: int,  # noqa: N803
        resolution: int,
        colorSpace: int,  # noqa: N803
        fps: int,
    ) -> str:
        return self._s.subscribe(name, cameraIndex, resolution, colorSpace, fps)

    @qi.bind(qi.Bool, (qi.String,))
    def unsubscribe(self, nameId: str) -> bool:  # noqa: N803
        return self._s.unsubscribe(nameId)

    # The pixels as a raw field ('r'): a Python bytes in an unbound list would travel as a string.
    @qi.bind("(iiiiiiriffff)", (qi.String,))
    def getImageRemote(self, name: str) -> list[Any] | None:  # noqa: N802
        return self._s.image(name)

    @qi.bind(qi.Void, (qi.String,))
    def releaseImage(self, name: str) -> None:  # noqa: N802
        return None  # remote images are copies: nothing is locked

    @qi.bind(qi.List(qi.String), ())
    def getSubscribers(self) -> list[str]:  # noqa: N802
        with self._s.lock:
            return list(self._s.subscribers)


def serve(server: SimNaoServer, url: str) -> tuple[Any, str]:
    """A listening ``qi.Session`` at ``url`` (``tcp://HOST:PORT``; port 0: a free one) with the
    services registered; (the session, the address it listens on)."""
    session = qi.Session()
    session.listenStandalone(url)
    session.registerService("ALMotion", ALMotion(server))
    session.registerService("ALVideoDevice", ALVideoDevice(server))
    endpoints: Iterable[str] = session.endpoints()
    return session, next(iter(endpoints), url)
