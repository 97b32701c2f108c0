"""Nao H25 V5 facts and the generator of scenes/nao.xml — a standalone MJCF of Nao H25 V5 from docs/nao-facts.md.

Every number below is from the facts sheet (Aldebaran's published links, joints, masses, camera),
except where a comment says "chosen". The file is generated so that rotations are exact
quaternions; run `python -m naograsp.robot.nao_model` after editing and commit both files.

Pinocchio's MJCF reader loads the result as it is: one top-level body (`torso`), no <include>,
no default classes, orientations as quaternions only.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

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
ARM_BODIES = ["Shoulder", "Bicep", "Elbow", "ForeArm", "wrist"]
LEG_BODIES = ["Pelvis", "Hip", "Thigh", "Tibia", "AnklePitch", "ankle"]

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
# Chosen: inertia about the CoM as a solid sphere of the link's mass with this gyration radius
# (Aldebaran publishes inertia about the joint origin; the controllers use kinematics only).
GYRATION_RADIUS = {"torso": 0.05, "Head": 0.045, "Thigh": 0.035, "Tibia": 0.035}
DEFAULT_GYRATION = 0.02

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


def quat_from_R(R: np.ndarray) -> np.ndarray:
    w = np.sqrt(max(0.0, 1.0 + R[0, 0] + R[1, 1] + R[2, 2])) / 2.0
    if w > 1e-6:
        return np.array(
            [
                w,
                (R[2, 1] - R[1, 2]) / (4 * w),
                (R[0, 2] - R[2, 0]) / (4 * w),
                (R[1, 0] - R[0, 1]) / (4 * w),
            ]
        )
    # 180-degree rotations
    i = int(np.argmax(np.diag(R)))
    j, k = (i + 1) % 3, (i + 2) % 3
    q = np.zeros(4)
    q[i + 1] = np.sqrt(max(0.0, 1.0 + R[i, i] - R[j, j] - R[k, k])) / 2.0
    q[j + 1] = (R[i, j] + R[j, i]) / (4 * q[i + 1])
    q[k + 1] = (R[i, k] + R[k, i]) / (4 * q[i + 1])
    q[0] = (R[k, j] - R[j, k]) / (4 * q[i + 1])
    return q / np.linalg.norm(q)


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def fmt(v) -> str:
    return " ".join(f"{float(x):.10g}" for x in np.atleast_1d(v))


def mirror(v, side: str):
    v = np.array(v, dtype=float)
    if side == "R":
        v[1] = -v[1]
    return v


class Writer:
    def __init__(self) -> None:
        self.lines: list[str] = []
        self.depth = 0

    def open(self, tag: str, **attrs) -> None:
        self.lines.append("  " * self.depth + f"<{tag}{self._attrs(attrs)}>")
        self.depth += 1

    def close(self, tag: str) -> None:
        self.depth -= 1
        self.lines.append("  " * self.depth + f"</{tag}>")

    def leaf(self, tag: str, **attrs) -> None:
        self.lines.append("  " * self.depth + f"<{tag}{self._attrs(attrs)}/>")

    def comment(self, text: str) -> None:
        self.lines.append("  " * self.depth + f"<!-- {text} -->")

    @staticmethod
    def _attrs(attrs) -> str:
        out = []
        for k, v in attrs.items():
            if v is None:
                continue
            k = k.rstrip("_")
            out.append(f'{k}="{v if isinstance(v, str) else fmt(v)}"')
        return (" " + " ".join(out)) if out else ""


# Collision classes (contype / conaffinity bits): 1 = world (floor, table, cube), 2 = robot hand.
# The robot's hands and forearms collide with the world; nothing else of the robot collides, so the
# seated posture needs no contact with the floor (its base is fixed).
HAND_COLLISION = dict(contype="2", conaffinity="0")
NO_COLLISION = dict(contype="0", conaffinity="0")
ROBOT_RGBA = "0.92 0.92 0.94 1"
JOINT_RGBA = "0.35 0.38 0.45 1"
FINGER_RGBA = "0.25 0.27 0.32 1"
# Chosen: reflected rotor inertia and damping of Nao's geared motors (not published); they keep the
# position servos stable at the 2 ms physics step.
ARMATURE = {"arm": 0.004, "head": 0.004, "leg": 0.02, "hand": 0.0005}
DAMPING = {"arm": 0.05, "head": 0.05, "leg": 0.2, "hand": 0.002}


def inertial(w: Writer, name: str, side: str = "L") -> None:
    key = name
    m, com = MASS[key]
    r = GYRATION_RADIUS.get(key, DEFAULT_GYRATION)
    i = 0.4 * m * r * r
    w.leaf("inertial", pos=mirror(com, side), mass=m, diaginertia=(i, i, i))


def joint(w: Writer, name: str, axis, rng, group: str) -> None:
    w.leaf(
        "joint",
        name=name,
        type="hinge",
        axis=axis,
        range=rng,
        limited="true",
        armature=ARMATURE[group],
        damping=DAMPING[group],
    )


def write_head(w: Writer) -> None:
    (yaw, pos, axis, lim, _, _, _), (pitch, _, paxis, plim, _, _, _) = HEAD
    w.open("body", name="Neck", pos=pos, gravcomp="1")
    joint(w, yaw, axis, lim, "head")
    inertial(w, "Neck")
    w.leaf(
        "geom",
        type="cylinder",
        fromto=(0, 0, -0.02, 0, 0, 0.0),
        size=0.015,
        rgba=JOINT_RGBA,
        **NO_COLLISION,
    )
    w.open("body", name="Head", pos=(0, 0, 0), gravcomp="1")
    joint(w, pitch, paxis, plim, "head")
    inertial(w, "Head")
    # Head shell: the cameras sit just outside it so it never fills their view.
    w.leaf(
        "geom", type="sphere", pos=(-0.008, 0, 0.048), size=0.052, rgba=ROBOT_RGBA, **NO_COLLISION
    )
    for cam, (xyz, p) in CAMERAS.items():
        R = rot_y(p)
        w.leaf("site", name=cam, pos=xyz, quat=quat_from_R(R), size=0.004)
        # Optical frame: z forward, x right, y down = rpy(-pi/2, 0, -pi/2) of the camera frame.
        R_opt = R @ rot_z(-np.pi / 2) @ rot_x(-np.pi / 2)
        w.leaf("site", name=f"{cam}_optical_frame", pos=xyz, quat=quat_from_R(R_opt), size=0.002)
        # MuJoCo cameras look along -z with y up: x = optical x, y = -optical y.
        w.leaf(
            "camera",
            name=cam,
            pos=xyz,
            xyaxes=np.concatenate([R_opt[:, 0], -R_opt[:, 1]]),
            fovy=VFOV_DEG,
        )
    w.close("body")
    w.close("body")


def _phalanges(w: Writer, prefix: str, joints, curls, axis_y: float, length_last: float) -> str:
    """A chain of phalanx bodies; each turns about its local y (towards the opposing digit at
    Hand = 0 by its closed curl); returns the name of the last body."""
    n = len(curls)
    for j, (jname, curl) in enumerate(zip(joints, curls, strict=True)):
        seg = length_last if j == n - 1 else PHALANX
        w.open(
            "body",
            name=f"{prefix}{j + 1}",
            pos=(0, 0, 0) if j == 0 else (PHALANX, 0, 0),
            quat=quat_from_R(rot_y(axis_y * curl)),
            gravcomp="1",
        )
        joint(w, jname, (0, -axis_y, 0), (0, 1), "hand")
        w.leaf("inertial", pos=(seg / 2, 0, 0), mass=0.002, diaginertia=(3e-8, 3e-8, 3e-8))
        w.leaf(
            "geom",
            name=f"{prefix}{j + 1}_geom",
            type="capsule",
            fromto=(0, 0, 0, seg, 0, 0),
            size=FINGER_RADIUS,
            rgba=FINGER_RGBA,
            **HAND_COLLISION,
        )
    return f"{prefix}{n}"


def write_hand(w: Writer, side: str) -> None:
    """Two 3-phalanx fingers above and a 2-phalanx thumb below, opposing in the wrist's x-z plane;
    every joint coupled to the one `Hand` motor (the thumb's proximal joint carries its name)."""
    s = side
    sgn = 1.0 if side == "L" else -1.0
    w.leaf(
        "geom",
        name=f"{s}Palm",
        type="box",
        pos=(0.036, 0, -0.012),
        size=(0.024, 0.022, 0.016),
        rgba=ROBOT_RGBA,
        **HAND_COLLISION,
    )
    w.leaf("site", name=f"{s.lower()}_gripper", pos=(0.05775, 0, -0.01231), size=0.004)
    names = hand_joint_names(s)
    # thumb: curls up (+z) towards the fingers; opening turns it down.
    tx, tz = THUMB_BASE
    w.open("body", name=f"{s}ThumbBase", pos=(tx, 0, tz))
    thumb_joints = (names[0], *names[-(THUMB_PHALANGES - 1) :])
    _phalanges(w, f"{s}Thumb", thumb_joints, THUMB_CLOSED_CURL, -1.0, FINGERTIP)
    w.leaf("site", name=f"{s}Thumb_tip", pos=(FINGERTIP, 0, 0), size=0.003)
    for _ in range(THUMB_PHALANGES):
        w.close("body")
    w.close("body")
    fx, fz = FINGER_BASE
    for k, y in ((1, FINGER_BASE_Y * sgn), (2, -FINGER_BASE_Y * sgn)):
        w.open("body", name=f"{s}Finger{k}Base", pos=(fx, y, fz))
        joints = tuple(f"{s}Finger{k}{j}" for j in range(1, FINGER_PHALANGES + 1))
        _phalanges(w, f"{s}Finger{k}", joints, FINGER_CLOSED_CURL, 1.0, FINGERTIP)
        w.leaf("site", name=f"{s}Finger{k}_tip", pos=(FINGERTIP, 0, 0), size=0.003)
        for _ in range(FINGER_PHALANGES):
            w.close("body")
        w.close("body")


def write_arm(w: Writer, side: str) -> None:
    depth0 = 0
    for (jname, pos, axis, limL, limR, _, _), body in zip(ARM, ARM_BODIES, strict=True):
        bname = f"{side.lower()}_wrist" if body == "wrist" else f"{side}{body}"
        # Chosen: gravity compensation on the arms stands in for the stiffness of Nao's high-ratio
        # gearboxes, which keeps the sag of a held arm to a fraction of a degree.
        w.open("body", name=bname, pos=mirror(pos, side), gravcomp="1")
        depth0 += 1
        joint(w, f"{side}{jname}", axis, limL if side == "L" else limR, "arm")
        inertial(w, body, side)
        if body == "Shoulder":
            w.leaf("geom", type="sphere", size=0.028, rgba=JOINT_RGBA, **NO_COLLISION)
        elif body == "Bicep":
            w.leaf(
                "geom",
                type="capsule",
                fromto=(0.01, 0, 0, 0.095, mirror((0, 0.015, 0), side)[1], 0),
                size=0.024,
                rgba=ROBOT_RGBA,
                **NO_COLLISION,
            )
        elif body == "ForeArm":
            w.leaf(
                "geom",
                name=f"{side}ForeArm_geom",
                type="capsule",
                fromto=(0.0, 0, 0, 0.045, 0, 0),
                size=0.021,
                rgba=ROBOT_RGBA,
                **HAND_COLLISION,
            )
        elif body == "wrist":
            write_hand(w, side)
    for _ in range(depth0):
        w.close("body")


# Leg geometry (visual only: the seated legs touch nothing).
LEG_GEOMS = {
    "Thigh": dict(type="capsule", fromto=(0, 0, -0.01, 0, 0, -0.09), size=0.034),
    "Tibia": dict(type="capsule", fromto=(0, 0, -0.01, 0, 0, -0.095), size=0.032),
    "ankle": dict(type="box", pos=(0.029, 0, -0.038), size=(0.059, 0.038, 0.007)),
}


def write_leg(w: Writer, side: str) -> None:
    depth0 = 0
    for (jname, pos, axis, limL, limR, _, _), body in zip(LEG, LEG_BODIES, strict=True):
        bname = f"{side.lower()}_ankle" if body == "ankle" else f"{side}{body}"
        # Chosen: gravity compensation on the legs too — Nao's leg servos hold the seated
        # posture; without it the welded-torso legs sag ~2 deg and tilt the feet.
        w.open("body", name=bname, pos=mirror(pos, side), gravcomp="1")
        depth0 += 1
        if jname == "HipYawPitch":
            axis = (0, 0.70710678, -0.70710678) if side == "L" else (0, 0.70710678, 0.70710678)
        joint(w, f"{side}{jname}", axis, limL if side == "L" else limR, "leg")
        inertial(w, body, side)
        if body in LEG_GEOMS:
            w.leaf("geom", **LEG_GEOMS[body], rgba=ROBOT_RGBA, **NO_COLLISION)
        if body == "ankle":
            w.leaf("site", name=f"{side.lower()}_sole", pos=(0, 0, -0.04519), size=0.004)
    for _ in range(depth0):
        w.close("body")


def build() -> str:
    w = Writer()
    w.comment(
        "Nao H25 V5, generated by naograsp/robot/nao_model.py from docs/nao-facts.md. Do not edit by hand."
    )
    w.open("mujoco", model="nao_h25_v5")
    w.leaf("compiler", angle="radian", autolimits="true")
    w.open("worldbody")
    w.open("body", name="torso")
    inertial(w, "torso")
    w.leaf(
        "geom",
        name="torso_geom",
        type="box",
        pos=(-0.005, 0, 0.04),
        size=(0.045, 0.06, 0.07),
        rgba=ROBOT_RGBA,
        **NO_COLLISION,
    )
    write_head(w)
    write_arm(w, "L")
    write_arm(w, "R")
    write_leg(w, "L")
    write_leg(w, "R")
    w.close("body")
    w.close("worldbody")

    w.open("equality")
    w.comment(
        "One motor drives both hip yaw-pitch joints; one hand motor closes all three fingers."
    )
    w.leaf(
        "joint",
        name="HipYawPitch_coupling",
        joint1="RHipYawPitch",
        joint2="LHipYawPitch",
        polycoef=(0, 1, 0, 0, 0),
        solref="0.005 1",
    )
    for s in "LR":
        for jname in hand_joint_names(s)[1:]:
            w.leaf(
                "joint",
                name=f"{jname}_coupling",
                joint1=jname,
                joint2=f"{s}Hand",
                polycoef=(0, HAND_COUPLING, 0, 0, 0),
                solref="0.005 1",
            )
    w.close("equality")

    w.open("actuator")
    w.comment(
        "Position servos; kp is scaled by stiffness (0..1) at run time; forcerange = max torque."
    )
    names = [(HEAD[0][0], HEAD[0][6], "head"), (HEAD[1][0], HEAD[1][6], "head")]
    for s in "LR":
        names += [(f"{s}{j[0]}", j[6], "arm") for j in ARM]
        names += [(f"{s}Hand", HAND_TORQUE, "hand")]
    for s in "LR":
        if s == "R":
            names += [(f"{s}{j[0]}", j[6], "leg") for j in LEG[1:]]
        else:
            names += [(f"{s}{j[0]}", j[6], "leg") for j in LEG]
    kp = {"head": 20.0, "arm": 40.0, "leg": 60.0, "hand": 2.0}  # chosen (Nm/rad)
    kv = {"head": 0.4, "arm": 0.6, "leg": 2.0, "hand": 0.03}  # chosen (Nm s/rad)
    for n, tau, g in names:
        w.leaf("position", name=n, joint=n, kp=kp[g], kv=kv[g], forcerange=(-tau, tau))
    w.close("actuator")
    w.close("mujoco")
    return "\n".join(w.lines) + "\n"


# Max joint speeds (rad/s) by NAOqi name, for the robot interface.
def max_velocities() -> dict[str, float]:
    out = {HEAD[0][0]: HEAD[0][5], HEAD[1][0]: HEAD[1][5]}
    for s in "LR":
        out.update({f"{s}{j[0]}": j[5] for j in ARM + LEG})
        out[f"{s}Hand"] = HAND_VEL
    return out


if __name__ == "__main__":
    out = Path(__file__).resolve().parents[2] / "scenes" / "nao.xml"
    out.write_text(build())
    print(f"wrote {out}")
