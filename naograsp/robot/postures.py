"""NAOqi postures (rad) from nao-facts.md; finger joints follow the hand value (they are coupled)."""

from __future__ import annotations

from naograsp.robot.nao_model import HAND_COUPLING, hand_joint_names

_ORDER = (
    ["HeadYaw", "HeadPitch"]
    + [
        f"L{j}"
        for j in ("ShoulderPitch", "ShoulderRoll", "ElbowYaw", "ElbowRoll", "WristYaw", "Hand")
    ]
    + [
        f"L{j}"
        for j in ("HipYawPitch", "HipRoll", "HipPitch", "KneePitch", "AnklePitch", "AnkleRoll")
    ]
    + [
        f"R{j}"
        for j in ("HipYawPitch", "HipRoll", "HipPitch", "KneePitch", "AnklePitch", "AnkleRoll")
    ]
    + [
        f"R{j}"
        for j in ("ShoulderPitch", "ShoulderRoll", "ElbowYaw", "ElbowRoll", "WristYaw", "Hand")
    ]
)

_VALUES = {
    "Sit": (
        -0.046, -0.040,
        0.882, 0.260, -0.452, -1.190, -0.017, 0.289,
        -0.607, 0.273, -1.532, 1.390, 0.839, -0.012,
        -0.607, -0.259, -1.536, 1.402, 0.848, 0.023,
        0.938, -0.319, 0.527, 1.232, 0.006, 0.292,
    ),
    "Crouch": (
        0.0, 0.100,
        1.397, 0.160, -0.792, -1.074, 0.150, 0.0,
        -0.25, -0.08, -0.70, 2.11, -1.18, 0.077,
        -0.25, 0.08, -0.70, 2.11, -1.18, -0.077,
        1.397, -0.160, 0.792, 1.074, -0.150, 0.0,
    ),
    "StandInit": (
        0.0, 0.0,
        1.40, 0.30, -1.39, -1.01, 0.0, 0.25,
        0.0, 0.0, -0.45, 0.70, -0.35, 0.0,
        0.0, 0.0, -0.45, 0.70, -0.35, 0.0,
        1.40, -0.30, 1.39, 1.01, 0.0, 0.25,
    ),
}  # fmt: skip


# Chosen: "SitReady" is Sit with both arms lifted off the table (found by IK within the facts'
# joint limits): the right hand's grasp point 6 cm above the table, behind and to the right of the
# default cube position, fingers and thumb side by side (wrist z horizontal); the left arm folded
# out of the camera's view. The head is pitched down (0.50 of the 0.5149 rad limit) and turned
# right (yaw -0.30) so that the bottom camera's view on the table is the region in front of the
# right hand (paper 000, Fig. 1(b)/(c)): 65 % of that view is within the arm's reach
# (naograsp.experiment.reach) and its unreachable part is the strip next to the body, where the
# paper's failures are. Seated on the floor, the camera is only 0.10 m above the table top, so a
# hand raised to the servo height (6.5 cm) is above the top edge of this view: the hand enters the
# image only when it descends onto the cube (measured: the thumb tip at the start projects ~100 px
# above the 240 px image). Every trial starts from it.
_READY_ARMS = {
    "HeadYaw": -0.30, "HeadPitch": 0.50,
    "RShoulderPitch": 0.972, "RShoulderRoll": -1.074, "RElbowYaw": 0.722, "RElbowRoll": 1.413,
    "RWristYaw": 1.298, "RHand": 1.0,
    "LShoulderPitch": 0.205, "LShoulderRoll": 1.151, "LElbowYaw": 0.03, "LElbowRoll": -1.545,
    "LWristYaw": -1.575, "LHand": 0.3,
}  # fmt: skip


def posture(name: str) -> dict[str, float]:
    """Joint angles of a named posture, including the coupled finger joints."""
    if name == "SitReady":
        q = dict(zip(_ORDER, _VALUES["Sit"], strict=True)) | _READY_ARMS
    elif name in _VALUES:
        q = dict(zip(_ORDER, _VALUES[name], strict=True))
    else:
        raise KeyError(f"unknown posture {name!r}; known: {', '.join(POSTURES)}")
    for s in "LR":
        for j in hand_joint_names(s)[1:]:
            q[j] = HAND_COUPLING * q[f"{s}Hand"]
    return q


POSTURES = (*_VALUES, "SitReady")
