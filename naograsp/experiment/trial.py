"""One grasp trial: build the world, hand the robot to a method, score the outcome from truth.

`run_trial(settings)` is the library API a notebook calls; the CLI and the campaign workers call it
too. Worlds (MuJoCo models and renderers) are built once per process and reused across trials.
Its files (trial.json, trace.csv, plots, frames, video): ``naograsp.reports.trial_outputs``.
"""

from __future__ import annotations

import dataclasses
import json
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from naograsp.control.gains import DEFAULT_GAIN
from naograsp.kinematics.model import default_kinematics
from naograsp.methods.base import GraspMethod, MethodContext, MethodResult, Trace
from naograsp.robot.realism import RealismProfile, get_profile
from naograsp.sim.scene import SceneConfig
from naograsp.sim.sim_robot import SimNao
from naograsp.sim.world import GroundTruth, Mark, SimWorld

SimEvents = list[tuple[float, Callable[[SimWorld], None]]]


@dataclass(frozen=True)
class TrialSettings:
    """Everything that defines a trial; same settings and seed -> same result.

    ``scene`` is the one home of the table, the cube and where the cube lies (built once, by
    `experiment.config.trial_settings` from a config or by the caller); the realism profile's
    table tilt is drawn on top of it when the trial starts."""

    method: str = "virtual-thumb"
    scene: SceneConfig = field(default_factory=SceneConfig)
    seed: int = 0
    realism: str = "ideal"
    perception: str = "vision"
    gain: str = DEFAULT_GAIN  # mbt only
    sim_time_budget_s: float = 90.0
    hold_s: float = 2.0  # success: still held this long after the lift …
    lift_success_m: float = 0.03  # … with the cube's bottom at least this far above the table
    method_config: dict[str, Any] = field(default_factory=dict)  # the method's TOML section


def build_method(settings: TrialSettings):
    """The method named `settings.method` (the `naograsp.methods` entry points, or
    module:Class; naograsp.methods.registry), configured by `settings.method_config`."""
    from naograsp.methods.registry import build_method as build

    return build(settings)


_WORLDS: dict[tuple, SimWorld] = {}


def _world_for(scene: SceneConfig, start_joints: dict[str, float] | None = None) -> SimWorld:
    """One SimWorld per process and table/cube geometry, reset for each trial (from SitReady,
    with a method's `start_joints` over it)."""
    key = (dataclasses.replace(scene.table, tilt_deg=(0.0, 0.0)), scene.cube)
    if key not in _WORLDS:
        _WORLDS[key] = SimWorld(scene)
    w = _WORLDS[key]
    w.reset(scene, start_joints=start_joints)
    return w


@dataclass
class TrialOutput:
    record: dict[str, Any]
    trace: Trace
    frames: dict[str, np.ndarray]
    video: list[np.ndarray]


def run_trial(
    settings: TrialSettings,
    record_video: bool = False,
    method: GraspMethod | None = None,
    keep_frames: bool = True,
    sim_events: SimEvents | None = None,
) -> TrialOutput:
    """Run one trial. Never raises for a failure inside the trial: it becomes `sim_error`.

    `method` overrides settings.method with any object following the GraspMethod protocol
    (a custom controller from a notebook, say). `sim_events` (tests only): (robot time, fn)
    pairs, fn(world) run once between two control frames when the robot clock reaches the time
    (e.g. `SimWorld.carry_cube` to move the cube behind the controller's back)."""
    t_wall = time.perf_counter()
    rng = np.random.default_rng(settings.seed)
    profile = get_profile(settings.realism)
    tilt = _table_tilt(settings, profile, rng)
    scene = dataclasses.replace(
        settings.scene, table=dataclasses.replace(settings.scene.table, tilt_deg=tilt)
    )
    out = TrialOutput(_first_record(settings, tilt), Trace(), {}, [])
    try:
        method = method if method is not None else build_method(settings)
        _run(out, settings, method, scene, profile, rng, record_video, keep_frames, sim_events)
    except Exception as exc:  # a crash inside a trial is an outcome, not a lost campaign
        out.record.update(
            outcome="sim_error",
            success=False,
            error=f"{type(exc).__name__}: {exc}",
            traceback=traceback.format_exc(limit=8),
        )
    record, trace = out.record, out.trace
    record.setdefault("sim_time_s", float(trace.rows[-1]["t"]) if trace.rows else 0.0)
    record["run_wall_s"] = time.perf_counter() - t_wall  # every wall-clock field ends in _wall_s
    for k in ("converge_time_s", "final_error_px", "table_normal_error_deg"):
        record.setdefault(k, None)
    return out


def _table_tilt(
    settings: TrialSettings, profile: RealismProfile, rng: np.random.Generator
) -> tuple[float, float]:
    """The configured table tilt plus the realism profile's draw (the trial's first draw)."""
    tilt = settings.scene.table.tilt_deg
    if profile.table_tilt_bias_deg > 0 or profile.table_tilt_std_deg > 0:
        d = profile.draw_table_tilt(rng)
        tilt = (tilt[0] + d[0], tilt[1] + d[1])
    return tilt


def _first_record(settings: TrialSettings, tilt: tuple[float, float]) -> dict[str, Any]:
    return {
        "method": settings.method,
        "cube_xy": list(settings.scene.cube_xy),
        "seed": settings.seed,
        "realism": settings.realism,
        "perception": settings.perception,
        "gain": settings.gain if settings.method == "mbt" else None,
        "table_tilt_deg": list(tilt),
    }


def _run(
    out: TrialOutput,
    settings: TrialSettings,
    method: GraspMethod,
    scene: SceneConfig,
    profile: RealismProfile,
    rng: np.random.Generator,
    record_video: bool,
    keep_frames: bool,
    sim_events: SimEvents | None,
) -> None:
    """The method's run on the simulated robot, then the scoring, into ``out.record``."""
    world = _world_for(scene, getattr(method, "start_joints", None) or {})
    truth = GroundTruth(world)
    kin = default_kinematics()
    robot = SimNao(world, profile, rng)
    robot.events = sorted(sim_events or [], key=lambda e: e[0])
    clicks = UserClicks(truth, rng)
    ctx = _method_context(
        out, settings, method, world, truth, clicks, rng, record_video, keep_frames
    )
    result: MethodResult = method.run(robot, kin, ctx)
    record = out.record
    record.update(_init_pose_errors(result, clicks))
    record.update(_score(settings, robot, truth, result, record_video, out.video, world))
    record["physics_wall_s"] = robot.physics_wall_s
    record["render_wall_s"] = robot.render_wall_s
    record["noise_wall_s"] = robot.noise_wall_s
    record["table_normal_error_deg"] = _normal_error(result, truth)


def _method_context(
    out: TrialOutput,
    settings: TrialSettings,
    method: GraspMethod,
    world: SimWorld,
    truth: GroundTruth,
    clicks: UserClicks,
    rng: np.random.Generator,
    record_video: bool,
    keep_frames: bool,
) -> MethodContext:
    """What the method gets besides the robot and the kinematics (``MethodContext``)."""
    trace, frames, video = out.trace, out.frames, out.video

    def oracle() -> np.ndarray:
        return truth.cube_in_camera("CameraBottom")

    def video_frame(img: np.ndarray, scene_marks: dict | None = None) -> None:
        marks = _marks(truth.torso_pose(), scene_marks) if scene_marks else None
        frame = np.hstack([img, _third_person(world, img.shape, marks)])
        video.append(_phase_label(frame, img.shape[1], trace.rows[-1] if trace.rows else None))

    return MethodContext(
        config=method.config if hasattr(method, "config") else None,
        perception=settings.perception,
        table_height=settings.scene.table.height,
        cube_size=settings.scene.cube.size,
        sim_time_budget_s=settings.sim_time_budget_s,
        trace=trace,
        oracle_cube_in_camera=oracle if settings.perception == "oracle" else None,
        # The user's clicks initialising the model-based tracker: pixels, never a pose.
        click_model_points=clicks,
        save_frame=(lambda name, img: frames.__setitem__(name, img.copy()))
        if keep_frames
        else None,
        video_frame=video_frame if record_video else None,
        rng=rng,
    )


def _score(settings, robot, truth, result, record_video, video, world) -> dict[str, Any]:
    out: dict[str, Any] = {
        "converge_time_s": result.converge_time_s,
        "final_error_px": result.final_error_px,
    }
    out.update({k: v for k, v in result.extra.items() if _jsonable(v)})
    if result.declared_outcome is not None:
        out.update(outcome=result.declared_outcome, success=False, sim_time_s=robot.time)
        return out
    lifted_held = (
        truth.cube_held("R") and truth.cube_height_above_table() >= settings.lift_success_m
    )
    n_hold = int(round(settings.hold_s / robot.control_period))
    for _ in range(n_hold):
        robot.wait_cycle()
        if record_video and video:
            img = robot.get_image("CameraBottom", "320x240")
            frame = np.hstack([img, _third_person(world, img.shape)])
            video.append(
                _phase_label(frame, img.shape[1], text=f"scoring: hold, t = {robot.time:.2f} s")
            )
    if not world.check_finite():
        raise FloatingPointError("simulation diverged")
    held_now = truth.cube_held("R") and truth.cube_height_above_table() >= settings.lift_success_m
    if held_now:
        outcome = "success"
    elif lifted_held or truth.cube_height_above_table() > 0.01:
        outcome = "dropped"
    else:
        outcome = "missed"
    out.update(
        outcome=outcome,
        success=outcome == "success",
        sim_time_s=robot.time,
        cube_lift_m=truth.cube_height_above_table(),
    )
    return out


def _normal_error(result: MethodResult, truth: GroundTruth) -> float | None:
    n_est = result.extra.get("table_normal_torso")
    if n_est is None:
        return None
    R_wt = truth.torso_pose()[:3, :3]
    n_true = R_wt.T @ truth.table_normal()
    c = float(np.dot(n_est, n_true) / (np.linalg.norm(n_est) * np.linalg.norm(n_true)))
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


class UserClicks:
    """The user who initialises the model-based tracker by clicking model points in the first
    image (ViSP initClick), simulated: ``MethodContext.click_model_points``.

    Of the requested cube-frame points, those the camera sees now are clicked
    (``GroundTruth.cube_points_in_image``: in front of the camera, inside the frame, and not
    occluded, by a ray cast from the camera to the point), each at its exact image position plus
    a click error ~ N(0, sigma_px) per axis from the trial's generator (drawn for every requested
    point, visible or not, so the stream of draws does not depend on visibility), clipped to the
    frame. Only those pixels go back to the method. One call per trial. The true pose at the
    click is kept here (the runner's side) to score the initial pose afterwards."""

    def __init__(self, truth: GroundTruth, rng: np.random.Generator) -> None:
        self._truth, self._rng = truth, rng
        self.cMo_true: np.ndarray | None = None

    def __call__(
        self, camera: str, resolution: str, points_obj: np.ndarray, sigma_px: float
    ) -> list[tuple[int, np.ndarray]]:
        if self.cMo_true is not None:
            raise RuntimeError("the model points were already clicked (one initialisation)")
        from naograsp.robot.interface import RESOLUTIONS

        w, h = RESOLUTIONS[resolution]
        P = np.asarray(points_obj, dtype=float).reshape(-1, 3)
        uv, visible = self._truth.cube_points_in_image(camera, w, h, P)
        noise = self._rng.normal(0.0, float(sigma_px), (len(P), 2))
        self.cMo_true = self._truth.cube_in_camera(camera)
        out = []
        for i in np.flatnonzero(visible):
            c = np.clip(uv[i] + noise[i], [0.0, 0.0], [w - 1.0, h - 1.0])
            out.append((int(i), c))
        return out


def _init_pose_errors(result: MethodResult, clicks: UserClicks) -> dict[str, Any]:
    """Scoring: the method's initial poses (click + PnP, and the first pose the image confirmed,
    both reported as ^cM_o in ``extra``) against the true ^cM_o at the click (the robot does not
    move before the confirmation)."""
    out: dict[str, Any] = {}
    if clicks.cMo_true is None:
        for key in ("init", "confirm"):
            result.extra.pop(f"{key}_cMo", None)
        return out
    for key in ("init", "confirm"):
        M = result.extra.pop(f"{key}_cMo", None)  # scored here, not copied into the record
        if M is None:
            continue
        M = np.asarray(M, dtype=float)
        dt = float(np.linalg.norm(M[:3, 3] - clicks.cMo_true[:3, 3]))
        dR = M[:3, :3] @ clicks.cMo_true[:3, :3].T
        c = float(np.clip((np.trace(dR) - 1.0) / 2.0, -1.0, 1.0))
        out[f"{key}_pose_error_mm"] = 1000.0 * dt
        out[f"{key}_pose_error_deg"] = float(np.degrees(np.arccos(c)))
    return out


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


def _jsonable(v: Any) -> bool:
    try:
        json.dumps(v)
        return True
    except TypeError:
        return False
