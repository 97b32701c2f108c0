"""The robot interface: the only door a controller has to the robot.

Shaped like NAOqi's ALMotion (getAngles / setAngles / setStiffnesses / openHand / closeHand) and
ALVideoDevice (getImageRemote at a resolution, with the camera's intrinsics). A controller sees
encoder readings and camera images, nothing else. The simulator's ground truth sits behind a
separate door (`naograsp.sim.world.GroundTruth`) used for scoring and the labelled `oracle`
perception mode only.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from naograsp.perception.camera import CameraIntrinsics

# The robot's constants, defined here once (issue 21); configs accept only these values.
CAMERAS = ("CameraTop", "CameraBottom")
# The resolutions this robot's video device offers, (width, height). NAOqi's ALVideoDevice also
# has 1280x960 (docs/nao-facts.md); neither paper uses it and the simulated cameras do not offer
# it, so a config asking for it is refused at validation.
RESOLUTIONS = {"160x120": (160, 120), "320x240": (320, 240), "640x480": (640, 480)}
CONTROL_RATE_HZ = 20.0  # the camera and control rate of both papers
CONTROL_PERIOD_S = 1.0 / CONTROL_RATE_HZ
# Joint groups (NAOqi's joint names): the head, and one arm's chain without the hand.
HEAD_JOINTS = ("HeadYaw", "HeadPitch")
ARM_CHAIN = ("ShoulderPitch", "ShoulderRoll", "ElbowYaw", "ElbowRoll", "WristYaw")


def arm_joints(side: str) -> tuple[str, ...]:
    """The arm's joints of `side` ("L" or "R"), shoulder to wrist (`ARM_CHAIN`)."""
    return tuple(f"{side}{j}" for j in ARM_CHAIN)


class NaoRobot(Protocol):
    """What a program running on Nao can do (a subset of NAOqi)."""

    joint_names: tuple[str, ...]
    control_period: float

    @property
    def time(self) -> float:
        """Robot clock (s) since the trial started."""

    def get_angles(self, names: tuple[str, ...] | None = None) -> np.ndarray:
        """Encoder readings (rad), ALMotion.getAngles(names, useSensors=True)."""

    def get_commands(self, names: tuple[str, ...] | None = None) -> np.ndarray:
        """Last commanded angles, ALMotion.getAngles(names, useSensors=False)."""

    def set_angles(
        self, names: tuple[str, ...], angles: np.ndarray, speed_fraction: float = 1.0
    ) -> None:
        """Move joints toward `angles`, at most speed_fraction x max joint speed (setAngles)."""

    def set_velocities(self, names: tuple[str, ...], velocities: np.ndarray) -> None:
        """Command joint velocities (rad/s) for the next control period, within speed limits."""

    def set_stiffness(self, names: tuple[str, ...], stiffness: float) -> None:
        """Motor stiffness 0..1 (setStiffnesses)."""

    def open_hand(self, side: str) -> None: ...

    def close_hand(self, side: str) -> None: ...

    def hand_opening(self, side: str) -> float:
        """Hand encoder reading, 0 closed … 1 open."""

    def get_image(self, camera: str = "CameraBottom", resolution: str = "320x240") -> np.ndarray:
        """RGB image (H, W, 3) uint8, taken at the current time."""

    def intrinsics(
        self, camera: str = "CameraBottom", resolution: str = "320x240"
    ) -> CameraIntrinsics:
        """The camera's nominal intrinsics (from its published field of view)."""

    def wait_cycle(self) -> None:
        """Block until the next control period (20 Hz): the robot moves meanwhile."""
