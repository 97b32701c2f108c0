"""What the virtual-thumb run reads from the robot and writes for the record: encoders -> the
hand's state, a camera frame -> the blob (vision) or the cube's projected corners (the labelled
oracle), the virtual thumb (paper 000, "projecting the thumb onto the surface of the table"), the
robot's clock, the trace rows and the annotated frames."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from naograsp.kinematics.model import NaoKinematics
from naograsp.methods.base import MethodContext
from naograsp.methods.virtual_thumb.arm import ARM, HandState, hand_state
from naograsp.methods.virtual_thumb.geometry import CameraView, blob_from_oracle
from naograsp.methods.virtual_thumb.state import Outcome, RunSetup, RunState
from naograsp.perception.blob import Blob, BlobDetector
from naograsp.perception.overlay import annotate_frame
from naograsp.robot.interface import NaoRobot


class Perception:
    """The run's senses, trace and frames; it reads the run state's plane, phase and goal and
    writes its timing."""

    def __init__(
        self,
        setup: RunSetup,
        st: RunState,
        robot: NaoRobot,
        kin: NaoKinematics,
        ctx: MethodContext,
    ) -> None:
        self.setup, self.st, self.robot, self.kin, self.ctx = setup, st, robot, kin, ctx
        self.cfg = setup.cfg
        self.frame: np.ndarray | None = None  # the last camera frame (None: not rendered)
        self._detector = BlobDetector(self.cfg.blob)  # detect_blob's answers, on an ROI if it can
        self._view_hs: HandState | None = None  # the hand state self._view_cache was built for
        self._view_cache: CameraView | None = None

    def hand(self) -> HandState:
        """The right hand's state at this encoder reading."""
        q = self.kin.full_configuration(self.robot.joint_names, self.robot.get_angles())
        return hand_state(self.kin, q, self.cfg)

    def view(self, hs: HandState) -> CameraView:
        """The camera (kinematic pose + pinhole model) at the encoder reading of `hs`."""
        if hs is not self._view_hs:  # one camera view per encoder reading
            self._view_hs, self._view_cache = hs, CameraView(hs.T_cam, self.setup.K)
        assert self._view_cache is not None
        return self._view_cache

    def wait(self) -> None:
        """One control period; ``timeout`` once the sim time budget is spent."""
        t0 = time.perf_counter()
        self.robot.wait_cycle()
        self.st.timing["physics"].append(time.perf_counter() - t0)
        if self.robot.time > self.ctx.sim_time_budget_s:
            raise Outcome("timeout", f"sim time budget {self.ctx.sim_time_budget_s} s exceeded")

    def perceive(self) -> Blob | None:
        """One camera frame and its blob (vision) or the cube's projected corners (oracle)."""
        t0 = time.perf_counter()
        ctx, cfg = self.ctx, self.cfg
        if (
            ctx.perception == "oracle"
            and ctx.save_frame is None
            and ctx.video_frame is None
            and hasattr(self.robot, "skip_image")
        ):
            # The oracle's box does not need the image, and no frame is kept: not rendered (the
            # simulated camera still draws its noise: the same random stream).
            self.robot.skip_image(cfg.camera, cfg.resolution)
            img = None
        else:
            img = self.robot.get_image(cfg.camera, cfg.resolution)
        t1 = time.perf_counter()
        if ctx.perception == "oracle":
            if ctx.oracle_cube_in_camera is None:
                raise ValueError("perception 'oracle' needs ctx.oracle_cube_in_camera")
            blob = blob_from_oracle(ctx.oracle_cube_in_camera(), self.setup.K, ctx.cube_size)
        else:
            blob = self._detector.detect(img)
        t2 = time.perf_counter()
        self.st.timing["image"].append(t1 - t0)
        self.st.timing["perception"].append(t2 - t1)
        self.frame = img
        return blob

    def virtual_thumb(self, hs: HandState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(s, V_thumb, G): the virtual thumb's pixel and the table projections of the thumb tip
        and the grasp point."""
        plane = self.st.plane
        assert plane is not None
        vt = plane.project(hs.thumb)
        G = plane.project(hs.grasp)
        return self.view(hs).project(vt), vt, G

    def annotate(self, blob: Blob | None, hs: HandState, s: np.ndarray | None) -> np.ndarray:
        """The last frame with the blob, the virtual thumb, the table normal and (servo) the
        goal drawn on it."""
        st = self.st
        assert self.frame is not None and st.plane is not None
        view = self.view(hs)
        vt = st.plane.project(hs.thumb)
        tip = view.project(vt + 0.05 * st.plane.normal)
        return annotate_frame(
            self.frame,
            blob=blob,
            virtual_thumb=s,
            normal_tip=tip,
            goal=st.sstar if st.phase == "servo" else None,
            bottom_centre=None if blob is None else blob.bottom_centre,
            label=f"{st.phase}{'  ORACLE' if self.ctx.perception == 'oracle' else ''}",
        )

    def save(self, name: str, blob: Blob | None, hs: HandState, s: np.ndarray | None) -> None:
        """Keep the annotated frame as `name` (when the context keeps frames)."""
        if self.ctx.save_frame is not None:
            self.ctx.save_frame(name, self.annotate(blob, hs, s))

    def record(self, hs: HandState, **row: Any) -> None:
        """One trace row: time, phase, `row`, the arm's joint readings."""
        base = {"t": self.robot.time, "phase": self.st.phase}
        base.update(row)
        base.update(zip(ARM, hs.q_arm.tolist(), strict=True))
        self.ctx.trace.add(**base)

    def video(self, blob: Blob | None, hs: HandState, s: np.ndarray | None) -> None:
        """The annotated frame to the video (when one is recorded)."""
        plane = self.st.plane
        if self.ctx.video_frame is not None and self.frame is not None:
            marks = None
            if plane is not None:
                # Fig. 1(a): the plane the hand moves in (parallel to the table, through the
                # grasp point), the thumb (green) and the virtual thumb (orange).
                marks = {
                    "plane": (hs.grasp, plane.normal, 0.06),
                    "points": [
                        (hs.thumb, (0.1, 0.8, 0.1, 1.0)),
                        (plane.project(hs.thumb), (1.0, 0.55, 0.0, 1.0)),
                    ],
                }
            self.ctx.video_frame(self.annotate(blob, hs, s), marks)

    def video_frame(self, hs: HandState) -> None:
        """While a move or the closing runs: a new frame for the video, when one is recorded (no
        frame is taken otherwise)."""
        if self.ctx.video_frame is not None:
            blob = self.perceive()
            s, _, _ = self.virtual_thumb(hs)
            self.video(blob, hs, s)
