"""The method's context: what a method is given for one trial, on any robot.

A trial has three parts (``naograsp.experiment.trial.run_trial`` runs them on the simulator):

1. the world's set-up (``trial.set_up_world``: the simulated world and the realism; simulator
   only);
2. the method's context, here: its config, the start pose the experimenter sets, the
   ``MethodContext`` (budget, table height and cube size as a user measures them, the trace,
   the callbacks, the method's random stream);
3. scoring from ground truth at the end (``naograsp.experiment.scoring``; simulator only), and
   the record (``naograsp.experiment.trial_record``, ground truth or not).

Another robot (NAOqi's) builds the method with ``trial.build_method``, puts the robot in
`start_pose`, gets its context from `method_context` — passing its own ``click_model_points``
(a real user's clicks) and no oracle — runs ``method.run(robot, kin, ctx)`` and records the
result with ``trial_record`` without the ground-truth fields. `UserClicks` is the simulator's
stand-in for the user; it needs the ground truth (``sim.world.GroundTruth``), so a real robot
leaves it out.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from naograsp.methods.base import GraspMethod, MethodContext, Trace
from naograsp.robot.interface import RESOLUTIONS
from naograsp.robot.postures import posture
from naograsp.robot.realism import stream

if TYPE_CHECKING:
    from naograsp.experiment.settings import TrialSettings
    from naograsp.sim.world import GroundTruth

START_POSTURE = "SitReady"  # both papers start seated in front of the table


def start_joints(method: GraspMethod) -> dict[str, float]:
    """The joint angles the method asks for before its run, over `START_POSTURE` (its
    ``start_joints``, e.g. mbt's head and arm for Table I's e0; none: {})."""
    return dict(getattr(method, "start_joints", None) or {})


def start_pose(method: GraspMethod) -> dict[str, float]:
    """Every joint's start angle: `START_POSTURE` with the method's `start_joints` over it (what
    the experimenter sets up on a real robot; the simulator resets its world to it)."""
    return posture(START_POSTURE) | start_joints(method)


def method_context(
    settings: TrialSettings,
    method: GraspMethod,
    trace: Trace | None = None,
    *,
    click_model_points: Callable[..., list[tuple[int, np.ndarray]]] | None = None,
    oracle_cube_in_camera: Callable[[], np.ndarray] | None = None,
    save_frame: Callable[[str, np.ndarray], None] | None = None,
    video_frame: Callable[..., None] | None = None,
) -> MethodContext:
    """What the method gets besides the robot and the kinematics (``MethodContext``), from the
    trial's settings: the method's config, the perception mode, the configured table height and
    cube size, the time budget, and the ``method`` stream of the trial's seed
    (``robot.realism.stream``). The callbacks are the caller's: the user's clicks
    (`UserClicks` on the simulator), the labelled oracle (simulator only, perception
    ``oracle``), saving frames, the video."""
    if settings.perception == "oracle" and oracle_cube_in_camera is None:
        raise ValueError("perception 'oracle' needs the simulator's ground truth")
    return MethodContext(
        config=getattr(method, "config", None),
        perception=settings.perception,
        table_height=settings.scene.table.height,
        cube_size=settings.scene.cube.size,
        sim_time_budget_s=settings.sim_time_budget_s,
        trace=trace if trace is not None else Trace(),
        oracle_cube_in_camera=oracle_cube_in_camera if settings.perception == "oracle" else None,
        click_model_points=click_model_points,
        save_frame=save_frame,
        video_frame=video_frame,
        rng=stream(settings.seed, "method"),
    )


class UserClicks:
    """The user who initialises the model-based tracker by clicking model points in the first
    image (ViSP initClick), simulated: ``MethodContext.click_model_points``.

    Of the requested cube-frame points, those the camera sees now are clicked
    (``GroundTruth.cube_points_in_image``: in front of the camera, inside the frame, and not
    occluded, by a ray cast from the camera to the point), each at its exact image position plus
    a click error ~ N(0, sigma_px) per axis from `rng` (the trial's ``clicks`` stream; drawn for
    every requested point, visible or not, so the stream of draws does not depend on
    visibility), clipped to the frame. Only those pixels go back to the method. One call per
    trial. The true pose at the click is kept here (the runner's side) to score the initial
    pose afterwards (``scoring.init_pose_errors``)."""

    def __init__(self, truth: GroundTruth, rng: np.random.Generator) -> None:
        self._truth, self._rng = truth, rng
        self.cMo_true: np.ndarray | None = None

    def __call__(
        self, camera: str, resolution: str, points_obj: np.ndarray, sigma_px: float
    ) -> list[tuple[int, np.ndarray]]:
        if self.cMo_true is not None:
            raise RuntimeError("the model points were already clicked (one initialisation)")
        w, h = RESOLUTIONS[resolution]
        P = np.asarray(points_obj, dtype=float).reshape(-1, 3)
        uv, visible = self._truth.cube_points_in_image(camera, w, h, P)
        noise = self._rng.normal(0.0, float(sigma_px), (len(P), 2))
        self.cMo_true = self._truth.cube_in_camera(camera)
        out: list[tuple[int, Any]] = []
        for i in np.flatnonzero(visible):
            c = np.clip(uv[i] + noise[i], [0.0, 0.0], [w - 1.0, h - 1.0])
            out.append((int(i), c))
        return out
