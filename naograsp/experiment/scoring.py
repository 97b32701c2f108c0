"""Scoring a trial from the simulator's ground truth, after the method's run.

Only the simulator has these: whether the cube is still held and lifted after ``hold_s``
(the outcome), the initial pose's errors against the true pose at the user's click, and the
estimated table normal's error. The record is assembled from them by
``naograsp.experiment.trial_record.add_result``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from naograsp.experiment.trial_context import UserClicks
from naograsp.methods.base import MethodResult
from naograsp.perception.auto_init import cube_pose_distance

if TYPE_CHECKING:
    from naograsp.experiment.settings import TrialSettings
    from naograsp.sim.sim_robot import SimNao
    from naograsp.sim.world import GroundTruth


@dataclass
class Scoring:
    """The ground truth's fields of a record (``trial_record.add_result`` places them)."""

    pose_errors: dict[str, float] = field(default_factory=dict)
    # outcome, success, sim_time_s, cube_lift_m; {} when the method declared its outcome
    outcome: dict[str, Any] = field(default_factory=dict)
    table_normal_error_deg: float | None = None
    physics_wall_s: float = 0.0
    render_wall_s: float = 0.0
    noise_wall_s: float = 0.0


def score(
    settings: TrialSettings,
    robot: SimNao,
    truth: GroundTruth,
    result: MethodResult,
    clicks: UserClicks | None,
    hold_frame: Callable[[float], None] | None = None,
) -> Scoring:
    """Score the run: the initial pose against the truth at the click, then — unless the method
    declared its outcome — hold ``settings.hold_s`` and judge the grasp (`grasp_outcome`), and
    the table normal. `hold_frame(t)`: called after each control period of the hold (the
    video)."""
    out = Scoring(pose_errors=init_pose_errors(result, clicks))
    if result.declared_outcome is None:
        out.outcome = grasp_outcome(settings, robot, truth, hold_frame)
    out.physics_wall_s = robot.physics_wall_s
    out.render_wall_s = robot.render_wall_s
    out.noise_wall_s = getattr(robot, "noise_wall_s", 0.0)
    out.table_normal_error_deg = normal_error(result, truth)
    return out


def grasp_outcome(
    settings: TrialSettings,
    robot: SimNao,
    truth: GroundTruth,
    hold_frame: Callable[[float], None] | None = None,
) -> dict[str, Any]:
    """``success``: the cube is in the right hand with its bottom at least ``lift_success_m``
    above the table after ``hold_s`` more of holding; ``dropped``: it was so held (or is off the
    table) when the method returned but is no longer; else ``missed``."""
    lifted_held = (
        truth.cube_held("R") and truth.cube_height_above_table() >= settings.lift_success_m
    )
    for _ in range(int(round(settings.hold_s / robot.control_period))):
        robot.wait_cycle()
        if hold_frame is not None:
            hold_frame(robot.time)
    if not robot.world.check_finite():
        raise FloatingPointError("simulation diverged")
    held_now = truth.cube_held("R") and truth.cube_height_above_table() >= settings.lift_success_m
    if held_now:
        outcome = "success"
    elif lifted_held or truth.cube_height_above_table() > 0.01:
        outcome = "dropped"
    else:
        outcome = "missed"
    return {
        "outcome": outcome,
        "success": outcome == "success",
        "sim_time_s": robot.time,
        "cube_lift_m": truth.cube_height_above_table(),
    }


def init_pose_errors(result: MethodResult, clicks: UserClicks | None) -> dict[str, float]:
    """The method's initial poses (click + PnP or the automatic initialiser's, and the first
    pose the image confirmed, both reported as ^cM_o in ``extra``: ``init_cMo``,
    ``confirm_cMo``) against the true ^cM_o at the click (the robot does not move before the
    confirmation; without a click, ``clicks.cMo_true`` is the truth at the first image):
    translation (mm) and rotation angle (deg, from the trace of the relative rotation), up to the
    cube's symmetries (``auto_init.cube_pose_distance``: the automatic initialiser cannot tell
    the cube's faces apart; for errors below 45 deg -- every click pose -- it is the plain
    angle)."""
    out: dict[str, float] = {}
    if clicks is None or clicks.cMo_true is None:
        return out
    for key in ("init", "confirm"):
        M = result.extra.get(f"{key}_cMo")
        if M is None:
            continue
        dt, dr = cube_pose_distance(np.asarray(M, dtype=float), clicks.cMo_true)
        out[f"{key}_pose_error_mm"] = 1000.0 * dt
        out[f"{key}_pose_error_deg"] = dr
    return out


def normal_error(result: MethodResult, truth: GroundTruth) -> float | None:
    """Angle (deg) between the method's table normal (``extra["table_normal_torso"]``, torso
    frame) and the true one, as the table-plane study scores it (one transform:
    ``table_plane_study.table_normal_error_deg``); None when the method estimated none."""
    from naograsp.experiment.table_plane_study import table_normal_error_deg

    n_est = result.extra.get("table_normal_torso")
    return None if n_est is None else table_normal_error_deg(n_est, truth)
