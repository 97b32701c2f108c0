"""One grasp trial on a NAOqi robot (a real Nao, or ``naograsp serve-naoqi``): the same method
code as in simulation, through ``naograsp.robot.naoqi.NaoqiRobot``, with the trial's parts
that need no simulator (``experiment.trial_context``, ``experiment.trial_record``).

1. The robot is put in the method's start pose (``trial_context.start_pose``: ``SitReady`` with
   the method's ``start_joints`` over it), head and arms only -- the legs stay as the robot sits
   -- in joint space at ``START_SPEED_FRACTION`` of the joints' speeds; the trial's clock starts
   when it is there (``START_TOLERANCE_RAD``; not there within ``START_TIMEOUT_S``: outcome
   ``start_failed``, the method does not run).
2. The method runs with ``trial_context.method_context``: the user's clicks from a file
   (`FileClicks`) if the method asks for them, no oracle.
3. No ground truth: the outcome is the method's own -- a failure it declares (unreachable,
   lost_target, timeout), else it closed the hand on the cube and lifted it -- checked against
   the hand's encoder (`hand_outcome`): after ``hold_s`` more with the arm still, a hand that
   the cube keeps open (``RHand`` >= ``HELD_MIN_OPENING``) holds it (``success``); a hand that was
   so held at the lift's end but closed since dropped it (``dropped``); else ``missed``.
4. The record says ``robot: naoqi`` and the address; a robot that stops answering makes the
   outcome ``robot_lost``, Ctrl-C / SIGTERM ``interrupted`` (the robot holds its arm and the
   camera is unsubscribed on the way out, ``NaoqiRobot.close``).
"""

from __future__ import annotations

import json
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from naograsp.experiment.trial import TrialOutput, TrialSettings, build_method
from naograsp.experiment.trial_context import method_context, start_pose
from naograsp.experiment.trial_record import (
    add_result,
    finish_record,
    first_record,
    sim_error_fields,
)
from naograsp.kinematics.model import default_kinematics
from naograsp.methods.base import GraspMethod, MethodResult, Trace
from naograsp.robot.interface import RESOLUTIONS
from naograsp.robot.nao_model import hand_joint_names
from naograsp.robot.naoqi import NaoqiRobot, RobotLost

# Measured in simulation (the served robot's own hand, URDF model): an empty right hand closes to
# RHand = 0.00 (ideal) .. 0.012 (paper realism's encoders), one holding the 3 cm cube stays at
# 0.77. Chosen between them, far from both: a real hand's sensor noise and a softer cube still
# fall on the right side.
HELD_MIN_OPENING = 0.15
# Chosen: 10 % of the joints' speeds (0.7-0.8 rad/s) moves an arm from Sit to the start pose in
# about 2 s, slowly enough for a hand on the robot to stop it.
START_SPEED_FRACTION = 0.1
START_TIMEOUT_S = 15.0
START_TOLERANCE_RAD = 0.05  # chosen: the encoders' few-hundredths-of-a-radian play and offsets
START_CHAINS = ("Head", "LArm", "RArm")  # moved to the start pose; the legs stay as seated
_CHAIN_PREFIX = {"Head": ("Head",), "LArm": ("LShoulder", "LElbow", "LWrist", "LHand")}
_CHAIN_PREFIX["RArm"] = ("RShoulder", "RElbow", "RWrist", "RHand")

_CORNER = re.compile(r"^([+-])x([+-])y([+-])z$")


class ClicksError(ValueError):
    """A clicks file that cannot be used (one line: what is wrong)."""


@dataclass(frozen=True)
class FileClicks:
    """The user's clicks of the cube's visible corners, from a file (ViSP ``initClick`` done
    beforehand): ``MethodContext.click_model_points``.

    The file (JSON)::

        {"camera": "CameraBottom", "resolution": "320x240",
         "corners": {"+x+y+z": [u, v], "-x+y+z": [u, v], ...}}

    names each clicked corner by the signs of its coordinates in a cube frame of the user's
    choosing (right-handed, z up: the top face's corners end in ``+z``, e.g. ``+x+y+z``,
    ``-x+y+z``, ``-x-y+z``, ``+x-y+z`` counter-clockwise seen from above, and the corners under
    them in ``-z``), at the pixel (u, v) of the first image from the start pose (``naograsp
    snapshot``). At least 4 corners, not all on one face unless the method's click set is
    ``top``."""

    camera: str
    resolution: str
    corners: dict[str, tuple[float, float]]

    @classmethod
    def load(cls, path: Path) -> FileClicks:
        try:
            data = json.loads(Path(path).read_text())
        except (OSError, json.JSONDecodeError) as e:
            raise ClicksError(f"--clicks: cannot read {path}: {e}") from None
        if not isinstance(data, dict) or not isinstance(data.get("corners"), dict):
            raise ClicksError(f"--clicks: {path} has no 'corners' table")
        camera = data.get("camera", "CameraBottom")
        resolution = data.get("resolution", "320x240")
        if resolution not in RESOLUTIONS:
            raise ClicksError(f"--clicks: unknown resolution {resolution!r}")
        w, h = RESOLUTIONS[resolution]
        corners: dict[str, tuple[float, float]] = {}
        for name, uv in data["corners"].items():
            if not _CORNER.match(name):
                raise ClicksError(f"--clicks: corner {name!r} is not named like '+x-y+z'")
            try:
                u, v = (float(c) for c in uv)
            except (TypeError, ValueError):
                raise ClicksError(f"--clicks: corner {name}: expected [u, v]") from None
            if not (0.0 <= u <= w - 1 and 0.0 <= v <= h - 1):
                raise ClicksError(f"--clicks: corner {name} at ({u}, {v}) is outside {resolution}")
            corners[name] = (u, v)
        if len(corners) < 4:
            raise ClicksError(f"--clicks: {len(corners)} corners; PnP needs at least 4")
        return cls(camera, resolution, corners)

    def __call__(
        self, camera: str, resolution: str, points_obj: np.ndarray, sigma_px: float
    ) -> list[tuple[int, np.ndarray]]:
        """The clicked pixels of those requested model points that are cube corners in the
        file (a corner named by the signs of its coordinates)."""
        if (camera, resolution) != (self.camera, self.resolution):
            raise ClicksError(
                f"--clicks: clicked in {self.camera} {self.resolution}, the method looks through "
                f"{camera} {resolution}"
            )
        out = []
        for i, p in enumerate(np.asarray(points_obj, dtype=float).reshape(-1, 3)):
            name = "".join(f"{'+' if c > 0 else '-'}{a}" for c, a in zip(p, "xyz", strict=True))
            if name in self.corners:
                out.append((i, np.array(self.corners[name])))
        return out


def needs_clicks(method: GraspMethod, settings: TrialSettings) -> bool:
    """Whether the method will ask for the user's clicks (mbt, vision, initialised by clicks)."""
    cfg = getattr(method, "config", None)
    tracker = getattr(cfg, "tracker", None)
    return settings.perception == "vision" and getattr(tracker, "init", None) == "clicks"


def start_angles(method: GraspMethod) -> dict[str, float]:
    """The start pose's head and arm joints (``START_CHAINS``), finger joints left out (NAOqi
    drives them through the hand)."""
    fingers = set(hand_joint_names("L")[1:]) | set(hand_joint_names("R")[1:])
    prefixes = tuple(p for c in START_CHAINS for p in _CHAIN_PREFIX[c])
    return {
        n: float(v)
        for n, v in start_pose(method).items()
        if n.startswith(prefixes) and n not in fingers
    }


def hand_outcome(settings: TrialSettings, robot: NaoqiRobot) -> dict[str, Any]:
    """The grasp judged by the hand's encoder (module docstring, 3.): the method stopped the arm
    and returned after its lift."""
    at_lift = robot.hand_opening("R")
    for _ in range(int(round(settings.hold_s / robot.control_period))):
        robot.wait_cycle()
    after = robot.hand_opening("R")
    if after >= HELD_MIN_OPENING:
        outcome = "success"
    elif at_lift >= HELD_MIN_OPENING:
        outcome = "dropped"
    else:
        outcome = "missed"
    return {
        "outcome": outcome,
        "success": outcome == "success",
        "outcome_source": "hand encoder",
        "hand_at_lift": at_lift,
        "hand_after_hold": after,
        "robot_time_s": robot.time,
    }


def first_robot_record(settings: TrialSettings, url: str) -> dict[str, Any]:
    """The trial's definition on a robot: no simulated cube position, realism or table tilt."""
    rec = first_record(settings, None)
    rec.update(cube_xy=None, realism=None, robot="naoqi", robot_url=url)
    return rec


def run_robot_trial(
    settings: TrialSettings,
    robot: NaoqiRobot,
    clicks: FileClicks | None = None,
    method: GraspMethod | None = None,
    keep_frames: bool = True,
) -> TrialOutput:
    """One trial on an open robot (module docstring). Never raises for what happens in the
    trial: it becomes an outcome (``robot_lost``, ``interrupted`` for Ctrl-C / SIGTERM,
    ``error``)."""
    t_wall = time.perf_counter()
    out = TrialOutput(first_robot_record(settings, robot.url), Trace(), {}, [])
    rec = out.record
    try:
        method = method if method is not None else build_method(settings)
        ctx = method_context(
            settings,
            method,
            out.trace,
            click_model_points=clicks,
            save_frame=(lambda name, img: out.frames.__setitem__(name, img.copy()))
            if keep_frames
            else None,
        )
        err = robot.move_to(start_angles(method), START_SPEED_FRACTION, START_TIMEOUT_S)
        rec["start_pose_error_rad"] = err
        if err > START_TOLERANCE_RAD:
            rec.update(outcome="start_failed", success=False, robot_time_s=robot.time)
            rec["error"] = f"start pose not reached: {err:.3f} rad off after {START_TIMEOUT_S} s"
        else:
            robot.restart_clock()
            result: MethodResult = method.run(robot, default_kinematics(), ctx)
            add_result(rec, result, None, robot.time)
            if result.declared_outcome is None:
                rec.update(hand_outcome(settings, robot))
    except RobotLost as e:
        rec.update(outcome="robot_lost", success=False, error=str(e), robot_time_s=robot.time)
    except KeyboardInterrupt:
        rec.update(outcome="interrupted", success=False, error="interrupted (Ctrl-C or SIGTERM)")
        rec["robot_time_s"] = robot.time
    except Exception as exc:  # the method or the robot failed: the record says how
        rec.update(sim_error_fields(exc), outcome="error", robot_time_s=robot.time)
    rec.update(robot.stats())
    if "sim_time_s" in rec:  # a declared outcome's time is the robot's
        rec["robot_time_s"] = rec.pop("sim_time_s")
    rec.setdefault("robot_time_s", float(out.trace.rows[-1]["t"]) if out.trace.rows else 0.0)
    finish_record(rec, out.trace, time.perf_counter() - t_wall)
    rec.pop("sim_time_s", None)  # (finish_record's default; a robot's time is robot_time_s)
    return out


def robot_summary(r: dict[str, Any]) -> str:
    """One line: method, robot, outcome, time, and any error."""
    g = f"/{r['gain']}" if r.get("gain") else ""
    line = (
        f"{r['method']}{g} on {r['robot_url']} [{r['perception']}]: {r['outcome'].upper()} in "
        f"{r.get('robot_time_s', 0.0):.1f} s robot time ({r['run_wall_s']:.1f} s wall)"
    )
    if r.get("outcome_source"):
        line += f"; hand {r['hand_after_hold']:.2f} after the hold ({r['outcome_source']})"
    return line + (f"; {r['error']}" if r.get("error") else "")
