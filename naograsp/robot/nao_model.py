"""Nao H25 V5's published facts: joints, masses, cameras and hand, from docs/nao-facts.md.

Every number below is from the facts sheet (Aldebaran's published links, joints, masses, camera),
except where a comment says "chosen". The robot interface, the simulator and the mbt method use
the joint speeds (``max_velocities``), the config validation the head's limits, the postures the
hand coupling; ``naograsp.modelgen.nao_xml`` writes all of them into ``scenes/nao.xml`` (run
``python -m naograsp.modelgen.nao_xml`` after editing and commit both files), which the simulator
and the kinematics load.
"""

from __future__ import annotations

# --- joints: name, parent->child origin (left side), axis, limits L, limits R, max vel, torque ---
HEAD = [
    ("HeadYaw", (0, 0, 0.1265), (0, 0, 1), (-2.0857, 2.0857), None, 8.27, 1.55),
    ("HeadPitch", (0, 0, 0), (0, 1, 0), (-0.6720, 0.5149), None, 7.19, 1.53),
]
ARM = [  # left side; right mirrors y and swaps roll limits
    (
        "ShoulderPitch",
        (0, 0.098, 0.100),
        (0, 1, 0),
        (-2.0857, 2.0857),
        (-2.0857, 2.0857),
        8.27,
        1.33,
    ),
    ("ShoulderRoll", (0, 0, 0), (0, 0, 1), (-0.3142, 1.3265), (-1.3265, 0.3142), 7.19, 1.78),
    ("ElbowYaw", (0.105, 0.015, 0), (1, 0, 0), (-2.0857, 2.0857), (-2.0857, 2.0857), 8.27, 1.55),
    ("ElbowRoll", (0, 0, 0), (0, 0, 1), (-1.5446, -0.0349), (0.0349, 1.5446), 7.19, 1.53),
    ("WristYaw", (0.05595, 0, 0), (1, 0, 0), (-1.8239, 1.8239), (-1.8239, 1.8239), 24.6, 0.41),
]
LEG = [
    ("HipYawPitch", (0, 0.050, -0.085), None, (-1.1453, 0.7407), (-1.1453, 0.7407), 4.16, 3.35),
    ("HipRoll", (0, 0, 0), (1, 0, 0), (-0.3794, 0.7905), (-0.7905, 0.3794), 4.16, 3.35),
    ("HipPitch", (0, 0, 0), (0, 1, 0), (-1.5359, 0.4840), (-1.5359, 0.4840), 6.40, 3.02),
    ("KneePitch", (0, 0, -0.100), (0, 1, 0), (-0.0923, 2.1126), (-0.1031, 2.1202), 6.40, 3.02),
    ("AnklePitch", (0, 0, -0.1029), (0, 1, 0), (-1.1894, 0.9226), (-1.1863, 0.9320), 6.40, 3.02),
    ("AnkleRoll", (0, 0, 0), (1, 0, 0), (-0.3978, 0.7690), (-0.7690, 0.3978), 4.16, 3.35),
]
HAND_VEL, HAND_TORQUE = 8.33, 0.29

# --- masses (kg) and CoM (m, left side; right mirrors y) ---
MASS = {
    "torso": (1.0496, (-0.0041, 0, 0.0434)),
    "Neck": (0.0784, (0, 0, -0.0274)),
    "Head": (0.6053, (-0.0011, 0, 0.0526)),
    "Shoulder": (0.0930, (-0.0017, 0.0266, 0.0001)),
    "Bicep": (0.1578, (0.0246, 0.0056, 0.0033)),
    "Elbow": (0.0648, (-0.0274, 0, -0.0001)),
    "ForeArm": (0.0776, (0.0256, 0.0028, 0.0008)),
    "wrist": (0.1853, (0.0343, 0, 0.0031)),
    "Pelvis": (0.0698, (-0.0078, 0.0111, 0.0266)),
    "Hip": (0.1405, (-0.0155, 0, -0.0052)),
    "Thigh": (0.3897, (0.0014, 0.0022, -0.0537)),
    "Tibia": (0.3014, (0.0045, 0.0023, -0.0494)),
    "AnklePitch": (0.1342, (0.0005, 0, 0.0069)),
    "ankle": (0.1718, (0.0254, 0.0033, -0.0324)),
}

CAMERAS = {  # Head frame: xyz, pitch about y
    "CameraTop": ((0.05871, 0, 0.06364), 0.0209),
    "CameraBottom": ((0.05071, 0, 0.01774), 0.6929),
}
VFOV_DEG = 47.59  # chosen: 2 atan(120 / 272.2) so that f = 272.2 px at 320x240 (HFOV 60.9 deg)

# --- hand: one actuated DOF (NAOqi `RHand`/`LHand`, 0 closed … 1 open) ---
# SoftBank's published hand (nao-facts.md "Hand"): two 3-phalanx fingers and a 2-phalanx thumb,
# joints 14.4 mm apart, every finger joint turning by ~1.0 x Hand. Finger = 2 joint pitches + the
# tip beyond the last joint (sheet: "choose ~15 mm") = 43.8 mm; thumb = 1 pitch + tip = 29.4 mm.
FINGER_BASE_Y = 0.0116
FINGER_BASE = (0.0691, -0.0030)  # (x, z) in the wrist frame
THUMB_BASE = (0.0490, -0.0264)
PHALANX = 0.0144  # joint-to-joint pitch
FINGERTIP = 0.015  # beyond the last joint (chosen, as the sheet suggests)
FINGER_PHALANGES = 3
THUMB_PHALANGES = 2
FINGER_LEN = (FINGER_PHALANGES - 1) * PHALANX + FINGERTIP
THUMB_LEN = (THUMB_PHALANGES - 1) * PHALANX + FINGERTIP
HAND_COUPLING = 1.0  # rad of each finger joint per unit of Hand (sheet: ~1.0 x Hand, 0 … 57 deg)
# Measured, not published: the point of r_gripper (m) where the closing pincer holds a cube, between
# the finger tips and the thumb tip (session 2's scripted grasps over a grid of points: it holds
# within about +/- 4 mm of it). Both methods' grasp points default to it.
PINCER_GRASP_POINT = (0.038, 0.0, -0.012)
FINGER_RADIUS = 0.0055  # chosen: Nao's fingers are ~11 mm thick
# Chosen: curl of each joint towards the opposing digit at Hand = 0 (closed); opening turns every
# joint back by HAND_COUPLING x Hand. At Hand = 1 the proximal joints are splayed away from each
# other (fingers up 0.42 rad, thumb down 0.63 rad) and the distal ones straight, leaving a mouth
# of ~50 mm between finger and thumb in front of the finger bases; closed, the tips cross.
FINGER_CLOSED_CURL = (0.58, 1.0, 1.0)
THUMB_CLOSED_CURL = (0.37, 1.0)


def hand_joint_names(side: str) -> tuple[str, ...]:
    """Every joint of one hand; the first, NAOqi's `RHand`/`LHand`, is the actuated one (the
    thumb's proximal joint) and the others are coupled to it 1:1 by equality constraints."""
    s = side
    fingers = tuple(f"{s}Finger{k}{j}" for k in (1, 2) for j in range(1, FINGER_PHALANGES + 1))
    thumb = tuple(f"{s}Thumb{j}" for j in range(2, THUMB_PHALANGES + 1))
    return (f"{s}Hand", *fingers, *thumb)


# Max joint speeds (rad/s) by NAOqi name, for the robot interface.
def max_velocities() -> dict[str, float]:
    out = {HEAD[0][0]: HEAD[0][5], HEAD[1][0]: HEAD[1][5]}
    for s in "LR":
        out.update({f"{s}{j[0]}": j[5] for j in ARM + LEG})
        out[f"{s}Hand"] = HAND_VEL
    return out
