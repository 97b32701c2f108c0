"""What a grasp method is, and what it hands back to the trial runner.

A method drives the robot through the robot interface only (encoders and images) from the start
posture to "cube grasped and lifted", then returns. The trial runner scores the outcome from
ground truth; a method only declares the failures it can see itself (target lost, unreachable,
out of time).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from naograsp.kinematics.model import NaoKinematics
from naograsp.robot.interface import NaoRobot

OUTCOMES = ("success", "unreachable", "lost_target", "timeout", "missed", "dropped", "sim_error")


class Trace:
    """Per-control-step rows (time, phase, features, errors, joint angles); CSV at the edge."""

    def __init__(self) -> None:
        self.rows: list[dict[str, Any]] = []

    def add(self, **row: Any) -> None:
        self.rows.append(row)


@dataclass
class MethodContext:
    """Everything a method may use besides the robot and the kinematic model."""

    config: Any  # the method's own config dataclass / pydantic model
    perception: str  # "vision" | "oracle"
    table_height: float  # configured table height above the floor (m), as a user would measure
    cube_size: float  # configured cube edge (m), the tracker's model
    sim_time_budget_s: float
    trace: Trace = field(default_factory=Trace)
    # Labelled oracle door: returns ^cM_o (cube pose in the bottom camera's optical frame).
    # None unless perception == "oracle".
    oracle_cube_in_camera: Callable[[], np.ndarray] | None = None
    # Stand-in for the user who clicks model points in the first image to initialise the
    # model-based tracker (ViSP initClick): click_model_points(camera, resolution, points, sigma_px)
    # with points (n, 3) in the cube's frame returns [(i, (u, v)), ...], the noisy pixel clicks
    # (error ~ N(0, sigma_px) per axis, from the trial's generator) of the points the camera sees
    # now (inside the frame, not occluded), never a pose. One call per trial (the first image).
    click_model_points: Callable[..., list[tuple[int, np.ndarray]]] | None = None
    # Called with (name, annotated RGB image) for frames worth saving (Fig. 1(b)-style).
    save_frame: Callable[[str, np.ndarray], None] | None = None
    # Called with every annotated camera frame when a video is recorded (else None). The optional
    # second argument asks the third-person view to draw things known in the torso frame:
    # {"plane": (centre, normal, half_size), "points": [(position, rgba), ...]}.
    video_frame: Callable[..., None] | None = None
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))


@dataclass
class MethodResult:
    # None: the method closed the hand on the cube and lifted; the runner scores the grasp.
    # Otherwise one of "unreachable", "lost_target", "timeout".
    declared_outcome: str | None
    converge_time_s: float | dict[str, float | None] | None = None
    final_error_px: float | None = None
    extra: dict[str, Any] = field(default_factory=dict)


class GraspMethod(Protocol):
    name: str

    def run(self, robot: NaoRobot, kin: NaoKinematics, ctx: MethodContext) -> MethodResult: ...
