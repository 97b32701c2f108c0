"""NAOqi 2.8's side of the wire, as the robot and the served simulation both speak it: the joints
a program addresses, ALVideoDevice's constants, the address form, the joint limits and speeds
from Nao's published facts, the speed fraction of a velocity command, and the decoding of
``getImageRemote``'s 12 fields (``naoqi.py``'s robot, ``sim/naoqi_server.py``'s server)."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from naograsp.robot.nao_model import ARM, HEAD, LEG, max_velocities

DEFAULT_PORT = 9559  # NAOqi's port
# The joints a program on Nao addresses (NAOqi's body joints; RHipYawPitch is driven by the same
# motor as LHipYawPitch and left out, as the simulator's actuators do), in the simulator's order.
JOINTS: tuple[str, ...] = (
    "HeadYaw", "HeadPitch",
    "LShoulderPitch", "LShoulderRoll", "LElbowYaw", "LElbowRoll", "LWristYaw", "LHand",
    "RShoulderPitch", "RShoulderRoll", "RElbowYaw", "RElbowRoll", "RWristYaw", "RHand",
    "LHipYawPitch", "LHipRoll", "LHipPitch", "LKneePitch", "LAnklePitch", "LAnkleRoll",
    "RHipRoll", "RHipPitch", "RKneePitch", "RAnklePitch", "RAnkleRoll",
)  # fmt: skip

# ALVideoDevice's constants (alvisiondefinitions.h): camera indices, resolutions, colour spaces.
CAMERA_INDEX = {"CameraTop": 0, "CameraBottom": 1}
RESOLUTION_INDEX = {"160x120": 0, "320x240": 1, "640x480": 2}  # kQQVGA, kQVGA, kVGA
K_RGB_COLORSPACE = 11
CAMERA_FPS = 20  # the papers' camera rate

# Chosen: a velocity command's speed fraction covers its increment in 1/1.25 of the period, so
# that NAOqi's interpolation (which ramps up to the speed) still ends inside the period.
VELOCITY_FRACTION_MARGIN = 1.25
MIN_SPEED_FRACTION = 0.01  # NAOqi refuses 0; the simulated robot uses the same floor


_URL = re.compile(r"^(?:tcp://)?(\[[0-9a-fA-F:.]+\]|[A-Za-z0-9_.-]+)(?::(\d{1,5}))?$")


def parse_url(url: str) -> str:
    """``tcp://HOST:PORT`` (``HOST`` or ``HOST:PORT`` alone are accepted; the port defaults to
    NAOqi's 9559); ValueError for anything else."""
    m = _URL.match(url.strip())
    if m is None:
        raise ValueError(f"not a NAOqi address {url!r}: expected tcp://HOST:PORT")
    port = int(m.group(2)) if m.group(2) else DEFAULT_PORT
    if not 1 <= port <= 65535:
        raise ValueError(f"port {port} of {url!r} is not in 1..65535")
    return f"tcp://{m.group(1)}:{port}"


def joint_limits() -> dict[str, tuple[float, float]]:
    """Position limits (rad; hands 0..1) of every joint by NAOqi name, from ``nao_model``'s
    tables (Aldebaran's published limits, nao-facts.md)."""
    out = {HEAD[0][0]: HEAD[0][3], HEAD[1][0]: HEAD[1][3]}
    for s, k in (("L", 3), ("R", 4)):
        for j in ARM + LEG:
            out[f"{s}{j[0]}"] = j[k]
    out["LHand"] = out["RHand"] = (0.0, 1.0)
    return out


@dataclass(frozen=True)
class JointTable:
    """Limits and maximum speeds of the joints, in ``JOINTS`` order."""

    lower: np.ndarray
    upper: np.ndarray
    vmax: np.ndarray

    @classmethod
    def nao(cls) -> JointTable:
        lim, vmax = joint_limits(), max_velocities()
        return cls(
            np.array([lim[n][0] for n in JOINTS]),
            np.array([lim[n][1] for n in JOINTS]),
            np.array([vmax[n] for n in JOINTS]),
        )


def velocity_fraction(travel: np.ndarray, vmax: np.ndarray, period: float) -> float:
    """The ``fractionMaxSpeed`` that covers ``travel`` (rad, per joint) in one ``period``: the
    largest share of its joint's maximum speed any joint needs, with
    ``VELOCITY_FRACTION_MARGIN``, within [MIN_SPEED_FRACTION, 1]."""
    r = float(np.max(np.abs(travel) / (vmax * period))) if len(travel) else 0.0
    return min(1.0, max(MIN_SPEED_FRACTION, VELOCITY_FRACTION_MARGIN * r))


def decode_image(fields: Any) -> tuple[np.ndarray, float, int]:
    """(RGB image (H, W, 3) uint8, timestamp in s, camera index) of ``getImageRemote``'s answer;
    ValueError if it is not a 12-field RGB image of consistent size."""
    if fields is None:
        raise ValueError("no image (getImageRemote returned None)")
    if len(fields) != 12:
        raise ValueError(f"getImageRemote returned {len(fields)} fields, not 12")
    w, h, layers, space, sec, usec, data, cam = (fields[i] for i in range(8))
    if layers != 3 or space != K_RGB_COLORSPACE:
        raise ValueError(f"image with {layers} layers in colour space {space}, not RGB (11)")
    if not isinstance(data, bytes | bytearray | memoryview):
        raise ValueError(f"image pixels arrived as {type(data).__name__}, not raw bytes")
    if len(data) != w * h * 3:
        raise ValueError(f"image of {len(data)} bytes, not {w}x{h}x3")
    img = np.frombuffer(data, dtype=np.uint8).reshape(h, w, 3).copy()
    return img, float(sec) + 1e-6 * float(usec), int(cam)
