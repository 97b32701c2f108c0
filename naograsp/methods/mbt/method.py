"""The model-based method (``GraspMethod`` "mbt"): its gain laws, its pose source, the start
posture it asks for, and its run (``run.py``)."""

from __future__ import annotations

import numpy as np

from naograsp.kinematics.model import NaoKinematics
from naograsp.methods.base import MethodContext, MethodResult
from naograsp.methods.mbt.config import GAIN_KINDS, MbtConfig, gain_from_task_config
from naograsp.methods.mbt.run import MbtRun
from naograsp.methods.mbt.state import ARM, HEAD, PHASE_GRASP, PHASE_PREGRASP
from naograsp.perception.auto_init import Candidate
from naograsp.perception.auto_init import candidates as auto_candidates
from naograsp.perception.pose_source import OraclePoseSource, PoseSource, TrackerPoseSource
from naograsp.robot.interface import NaoRobot


class MbtMethod:
    """``GraspMethod`` "mbt": tracker (or oracle) + visibility, pre-grasp, grasp tasks, gain law
    ``gain_kind`` (exponential | switching | adaptive) on every task."""

    name = "mbt"

    def __init__(self, config: MbtConfig | None = None, gain_kind: str = "exponential") -> None:
        if gain_kind not in GAIN_KINDS:
            raise ValueError(f"unknown gain {gain_kind!r}; choose one of {', '.join(GAIN_KINDS)}")
        self.config = config or MbtConfig.default()
        self.gain_kind = gain_kind
        c = self.config
        self.gains = {
            "visibility": gain_from_task_config(gain_kind, c.visibility.gain_params()),
            PHASE_PREGRASP: gain_from_task_config(gain_kind, c.pregrasp.gain_params()),
            PHASE_GRASP: gain_from_task_config(gain_kind, c.grasp_task.gain_params()),
        }
        # Test hook: image_hook(t, image) -> image, applied to every camera frame before the pose
        # source sees it (e.g. to paint an occlusion). None in trials.
        self.image_hook = None

    def pose_source(self, robot: NaoRobot, ctx: MethodContext) -> PoseSource:
        s = self.config.servo
        intr = robot.intrinsics(s.camera, s.resolution)
        if ctx.perception == "oracle":
            if ctx.oracle_cube_in_camera is None:
                raise ValueError("perception 'oracle' needs ctx.oracle_cube_in_camera")
            return OraclePoseSource(ctx.cube_size, intr, ctx.oracle_cube_in_camera)
        if ctx.perception != "vision":
            raise ValueError(f"unknown perception {ctx.perception!r}")
        t = self.config.tracker
        if t.init == "auto":

            def initialiser(image: np.ndarray) -> list[Candidate]:
                return auto_candidates(image, intr, ctx.cube_size)

            return TrackerPoseSource(
                ctx.cube_size,
                intr,
                None,
                t.click_points,
                t.tracker_config(),
                initialiser=initialiser,
            )
        if ctx.click_model_points is None:
            raise ValueError("perception 'vision' needs ctx.click_model_points (the user's clicks)")

        def clicks(points_obj: np.ndarray) -> list[tuple[int, np.ndarray]]:
            return ctx.click_model_points(s.camera, s.resolution, points_obj, t.click_sigma_px)

        return TrackerPoseSource(ctx.cube_size, intr, clicks, t.click_points, t.tracker_config())

    @property
    def start_joints(self) -> dict[str, float]:
        """Joint angles the robot is put in before the run, over the start posture: the head
        looking at the cube (``start_head_rad``) turned by ``initial_head_offset_rad`` (Table I's
        visibility e0) and the arm in ``initial_arm_angles`` (Table I's pre-grasp e0) — the
        experimenter setting up the initial conditions, as the paper's 40 runs "with the same
        initial conditions" need."""
        sv = self.config.servo
        out: dict[str, float] = {}
        if sv.start_head_rad:
            head = np.asarray(sv.start_head_rad, dtype=float) + np.asarray(
                sv.initial_head_offset_rad, dtype=float
            )
            out.update(zip(HEAD, map(float, head), strict=True))
        elif any(sv.initial_head_offset_rad):
            raise ValueError("mbt.servo.initial_head_offset_rad needs start_head_rad")
        if sv.initial_arm_angles:
            out.update(zip(ARM, map(float, sv.initial_arm_angles), strict=True))
        return out

    def run(self, robot: NaoRobot, kin: NaoKinematics, ctx: MethodContext) -> MethodResult:
        return MbtRun(self, robot, kin, ctx).execute()
