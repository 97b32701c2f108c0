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
# SoftBank's URDF of Nao (softbankrobotics-research/qibullet, qibullet/robot_data/nao_V40/nao.urdf;
# nao-facts.md "Hand"), joint by joint. Each digit joint: (name without side, parent (None = the
# wrist), origin xyz (m), origin rpy (rad)); it turns about its own z by HAND_MIMIC x Hand. Both
# hands have the same table in the URDF. At Hand = 1 the fingers point straight ahead and the
# thumb 60 deg down; at Hand = 0 every digit joint is at its origin's rotation (the distal ones
# bent by -0.999899 rad each), and the fingers curl down over the thumb.
HAND_MIMIC = 0.999899  # URDF <mimic multiplier> of every finger and thumb joint
URDF_HAND = (
    ("Finger11", None, (0.06907, 0.01157, -0.00304), (1.8862, 0.976662, 0.264067)),
    ("Finger12", "Finger11", (0.01436, 0.0, 0.0), (0.0, 0.0, -0.999899)),
    ("Finger13", "Finger12", (0.01436, 0.0, 0.0), (0.0, 0.0, -0.999899)),
    ("Finger21", None, (0.06907, -0.01157, -0.00304), (1.25539, 0.976662, -0.264067)),
    ("Finger22", "Finger21", (0.01436, 0.0, 0.0), (0.0, 0.0, -0.999899)),
    ("Finger23", "Finger22", (0.01436, 0.0, 0.0), (0.0, 0.0, -0.999899)),
    ("Thumb1", None, (0.04895, 0.0, -0.02638), (-1.5708, 0.0472984, -3.26826e-08)),
    ("Thumb2", "Thumb1", (0.01436, 0.0, 0.0), (0.0, 0.0, -0.999899)),
)
PHALANX = 0.01436  # URDF joint-to-joint pitch (the origins above)
# Chosen: the URDF gives digit shapes only as meshes. A tip of 15 mm beyond each last joint (the
# facts sheet's estimate from the meshes) and capsules 11 mm thick (Nao's fingers are ~11 mm).
FINGERTIP = 0.015
FINGER_RADIUS = 0.0055
FINGER_PHALANGES = 3
THUMB_PHALANGES = 2
FINGER_LEN = (FINGER_PHALANGES - 1) * PHALANX + FINGERTIP
THUMB_LEN = (THUMB_PHALANGES - 1) * PHALANX + FINGERTIP
# r_wrist -> r_gripper (l_ likewise), ALMotion's arm effector (the tool frame): Aldebaran's
# HandOffsetX 57.75 mm, HandOffsetZ 12.31 mm (nao-facts.md "Frames worth a site"), identity rotation.
GRIPPER_ORIGIN = (0.05775, 0, -0.01231)
# The model's `Hand` joint is the thumb's proximal joint (URDF `RThumb1`); every other digit joint
# follows it by HAND_MIMIC. (The URDF's `RHand` joint is a phantom that rolls the r_gripper frame;
# the model keeps r_gripper fixed.) So the model's thumb turns by Hand, the URDF's by 0.999899 Hand:
# 1e-4 rad apart at Hand = 1.
HAND_COUPLING = HAND_MIMIC
# Measured, not published: the point of r_gripper (m) where the closing hand holds the cube. The
# scripted grasp (``bench/grasp_tolerance.py``, README "Grasp tolerance"), scanned around
# (25, 0, -23) mm, held the cube at all four cube yaws (0, 15, 30, 45 deg) at the 22 mm grasp height
# for offsets -3..+9 mm along the fingers and -6..+3 mm along the closing axis: this is the middle of
# that band (rounded to 1 mm). Both methods' grasp points default to it.
PINCER_GRASP_POINT = (0.028, 0.0, -0.024)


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
