"""One grasp trial on the simulator: set up the world, hand the robot to a method, score the
outcome from truth.

`run_trial(settings)` is the library API a notebook calls; the CLI and the campaign workers call it
too. Its three parts: the world's set-up (`set_up_world`, here), the method's context
(``naograsp.experiment.trial_context``, which a real robot reuses) and scoring from ground truth
(``naograsp.experiment.scoring``), assembled into the record by
``naograsp.experiment.trial_record``. Worlds (MuJoCo models and renderers) are built once per
process and reused across trials. Its files (trial.json, trace.csv, plots, frames, video):
``naograsp.reports.trial_outputs``.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from naograsp.experiment.causes import GraspWitness, failure_cause
from naograsp.experiment.scoring import score
from naograsp.experiment.settings import TrialSettings
from naograsp.experiment.trial_context import (
    START_POSTURE,
    UserClicks,
    method_context,
    start_joints,
)
from naograsp.experiment.trial_record import (
    add_result,
    finish_record,
    first_record,
    sim_error_fields,
)
from naograsp.kinematics.model import default_kinematics
from naograsp.methods.base import GraspMethod, MethodResult, Trace
from naograsp.robot.nao_model import PINCER_GRASP_POINT
from naograsp.robot.realism import Realism, get_profile, stream
from naograsp.sim.scene import SceneConfig
from naograsp.sim.sim_robot import SimNao
from naograsp.sim.world import GroundTruth, Mark, SimWorld

SimEvents = list[tuple[float, Callable[[SimWorld], None]]]


def build_method(settings: TrialSettings):
    """The method named `settings.method` (the `naograsp.methods` entry points, or
    module:Class; naograsp.methods.registry), configured by `settings.method_config`."""
    from naograsp.methods.registry import build_method as build

    return build(settings)


_WORLDS: dict[tuple, SimWorld] = {}


def _world_for(scene: SceneConfig, joints: dict[str, float] | None = None) -> SimWorld:
    """One SimWorld per process and table/cube geometry, reset for each trial (from SitReady,
    with a method's start joints `joints` over it)."""
    key = (dataclasses.replace(scene.table, tilt_deg=(0.0, 0.0)), scene.cube)
    if key not in _WORLDS:
        _WORLDS[key] = SimWorld(scene)
    w = _WORLDS[key]
    w.reset(scene, start_posture=START_POSTURE, start_joints=joints)
    return w


@dataclass
class TrialOutput:
    record: dict[str, Any]
    trace: Trace
    frames: dict[str, np.ndarray]
    video: list[np.ndarray]


@dataclass
class SimSetup:
    """The world's set-up (part 1 of a trial): the simulated world reset to the trial's scene
    and the method's start pose, its ground truth, and the simulated robot with the trial's
    realism."""

    world: SimWorld
    truth: GroundTruth
    robot: SimNao
    realism: Realism
    table_tilt_deg: tuple[float, float]


def trial_realism(settings: TrialSettings) -> Realism:
    """The trial's realism effects (``settings.realism``, each effect drawing from its stream of
    ``settings.seed``)."""
    return Realism(get_profile(settings.realism), settings.seed)


def set_up_world(
    settings: TrialSettings,
    method: GraspMethod,
    realism: Realism | None = None,
    table_tilt_deg: tuple[float, float] | None = None,
    sim_events: SimEvents | None = None,
) -> SimSetup:
    """Part 1: the world with the table tilted by `table_tilt_deg` (None: the configured tilt
    through `realism`'s tilt effect), the robot in the method's start pose
    (``trial_context.start_joints``), and a SimNao reading and moving through `realism` (None:
    `trial_realism`)."""
    realism = realism if realism is not None else trial_realism(settings)
    if table_tilt_deg is None:
        table_tilt_deg = realism.table_tilt(settings.scene.table.tilt_deg)
    table = dataclasses.replace(settings.scene.table, tilt_deg=table_tilt_deg)
    world = _world_for(dataclasses.replace(settings.scene, table=table), start_joints(method))
    robot = SimNao(world, realism)
    robot.events = sorted(sim_events or [], key=lambda e: e[0])
    return SimSetup(world, GroundTruth(world), robot, realism, table_tilt_deg)


def run_trial(
    settings: TrialSettings,
    record_video: bool = False,
    method: GraspMethod | None = None,
    keep_frames: bool = True,
    sim_events: SimEvents | None = None,
) -> TrialOutput:
    """Run one trial. Never raises for a failure inside the trial: it becomes `sim_error`.

    The world's set-up (`set_up_world`), the method's context (``trial_context``: its start
    pose and ``MethodContext``, the user's clicks simulated from ground truth), the run, then
    scoring from ground truth (``scoring.score``) into the record (``trial_record``).

    `method` overrides settings.method with any object following the GraspMethod protocol
    (a custom controller from a notebook, say). `sim_events` (tests only): (robot time, fn)
    pairs, fn(world) run once between two control frames when the robot clock reaches the time
    (e.g. `SimWorld.carry_cube` to move the cube behind the controller's back)."""
    t_wall = time.perf_counter()
    realism = trial_realism(settings)
    tilt = realism.table_tilt(settings.scene.table.tilt_deg)
    out = TrialOutput(first_record(settings, tilt), Trace(), {}, [])
    try:
        method = method if method is not None else build_method(settings)
        sim = set_up_world(settings, method, realism, tilt, sim_events)
        clicks = UserClicks(sim.truth, stream(settings.seed, "clicks"))
        ctx = method_context(
            settings,
            method,
            out.trace,
            click_model_points=clicks,
            oracle_cube_in_camera=lambda: sim.truth.cube_in_camera("CameraBottom"),
            save_frame=(lambda name, img: out.frames.__setitem__(name, img.copy()))
            if keep_frames
            else None,
            video_frame=_video_writer(sim, out) if record_video else None,
        )
        witness = _witness(sim)
        cMo_start = sim.truth.cube_in_camera("CameraBottom")
        result: MethodResult = method.run(sim.robot, default_kinematics(), ctx)
        if clicks.cMo_true is None and result.extra.get("init_mode") == "auto":
            # mbt's automatic initialisation: its pose is from the first image, taken before
            # the robot moves, so it is scored against the truth at the start
            clicks.cMo_true = cMo_start
        truth_at_grasp = witness.record(result.extra, sim.truth.torso_pose())
        hold = _hold_frame(sim, out.video) if record_video and out.video else None
        scoring = score(settings, sim.robot, sim.truth, result, clicks, hold)
        add_result(out.record, result, scoring, sim.robot.time)
        out.record.update(truth_at_grasp)
        out.record["failure_cause"] = failure_cause(out.record)
    except Exception as exc:  # a crash inside a trial is an outcome, not a lost campaign
        out.record.update(sim_error_fields(exc))
    finish_record(out.record, out.trace, time.perf_counter() - t_wall)
    return out


def _witness(sim: SimSetup) -> GraspWitness:
    """Ground truth at the right hand's closing and ``close_s`` later (``causes.py``), about
    the hand's nominal grasp point: scoring only."""
    witness = GraspWitness(sim.truth, np.asarray(PINCER_GRASP_POINT, dtype=float))
    robot = sim.robot

    def closing(side: str, t: float) -> None:
        if side == "R" and witness.at_close is None:
            witness.on_close(t)
            robot.events.append((t + witness.close_s, lambda _w: witness.after_close()))
            robot.events.sort(key=lambda e: e[0])

    robot.close_listeners.append(closing)
    return witness


def _video_writer(sim: SimSetup, out: TrialOutput) -> Callable[..., None]:
    """``MethodContext.video_frame``: the camera frame beside a third-person view."""

    def video_frame(img: np.ndarray, scene_marks: dict | None = None) -> None:
        marks = _marks(sim.truth.torso_pose(), scene_marks) if scene_marks else None
        frame = np.hstack([img, _third_person(sim.world, img.shape, marks)])
        rows = out.trace.rows
        out.video.append(_phase_label(frame, img.shape[1], rows[-1] if rows else None))

    return video_frame


def _hold_frame(sim: SimSetup, video: list[np.ndarray]) -> Callable[[float], None]:
    """The video's frames during the scoring's hold."""

    def hold_frame(t: float) -> None:
        img = sim.robot.get_image("CameraBottom", "320x240")
        frame = np.hstack([img, _third_person(sim.world, img.shape)])
        video.append(_phase_label(frame, img.shape[1], text=f"scoring: hold, t = {t:.2f} s"))

    return hold_frame


def _third_person(world: SimWorld, shape: tuple[int, ...], marks=None) -> np.ndarray:
    return world.render("overview", shape[1], shape[0], marks)


def _phase_label(frame: np.ndarray, x0: int, row: dict | None = None, text: str | None = None):
    """Video frame with the task phase (from the method's latest trace row) and its time written
    on the third-person half (columns x0:), which the method's own annotations leave free."""
    from naograsp.perception.overlay import draw_label

    if text is None:
        if not row or row.get("phase") is None:
            return frame
        t = row.get("t")
        text = f"phase: {row['phase']}" + ("" if t is None else f", t = {float(t):.2f} s")
    frame = frame.copy()
    frame[:, x0:] = draw_label(frame[:, x0:], text)
    return frame


def _marks(T_world_torso: np.ndarray, scene_marks: dict) -> list[Mark]:
    """Torso-frame decorations from a method -> world-frame marks (a picture, not a control input)."""
    R, p = T_world_torso[:3, :3], T_world_torso[:3, 3]
    out = []
    if "plane" in scene_marks:
        c, n, half = scene_marks["plane"]
        out.append(Mark.plane(R @ np.asarray(c) + p, R @ np.asarray(n), half))
    for pos, rgba in scene_marks.get("points", ()):
        out.append(Mark.point(R @ np.asarray(pos) + p, 0.006, rgba))
    return out
