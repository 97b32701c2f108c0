"""One execution of the virtual-thumb method (one trial): its state and its robot and
perception helpers (encoders -> hand state, camera frame -> blob, the virtual thumb, the trace
and the frames), shared by its phases (``phases.py``, ``servo.py``)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from naograsp.control.features import ConstantInteractionFeature
from naograsp.kinematics.model import NaoKinematics
from naograsp.methods.base import MethodContext
from naograsp.methods.virtual_thumb.arm import ARM, HandState, arm_limits, hand_state
from naograsp.methods.virtual_thumb.config import VirtualThumbConfig
from naograsp.methods.virtual_thumb.geometry import CameraView, blob_from_oracle
from naograsp.perception.blob import Blob, BlobDetector
from naograsp.perception.overlay import annotate_frame
from naograsp.perception.table_plane import TablePlane
from naograsp.robot.interface import NaoRobot


class _Outcome(Exception):
    """Internal: a declared failure ends the run."""

    def __init__(self, outcome: str, reason: str) -> None:
        super().__init__(reason)
        self.outcome = outcome
        self.reason = reason


class _RunBase:
    """State of one execution of the method (one trial) and its helpers."""

    def __init__(
        self, cfg: VirtualThumbConfig, robot: NaoRobot, kin: NaoKinematics, ctx: MethodContext
    ) -> None:
        self.cfg, self.robot, self.kin, self.ctx = cfg, robot, kin, ctx
        self.K = robot.intrinsics(cfg.camera, cfg.resolution)
        self.dt = robot.control_period
        iarm = kin.index(ARM)
        self.limits = arm_limits(cfg, kin.lower[iarm], kin.upper[iarm])
        self.plane: TablePlane | None = None  # the plane the hand moves in
        self.feet_plane: TablePlane | None = None  # the feet's estimate (before any touch)
        # The servo's feature: the virtual thumb with the constant L estimated by the
        # exploratory moves (phases.py, _explore).
        self.feature: ConstantInteractionFeature | None = None
        self.phase = "start"
        self.timing: dict[str, list[float]] = {
            "image": [],
            "perception": [],
            "goal": [],
            "control": [],
            "physics": [],
        }
        self.converge_time: float | None = None
        self.final_error: float | None = None
        self.extra: dict[str, Any] = {"perception": ctx.perception}
        self._sstar: np.ndarray | None = None
        self._servo_height = cfg.servo_height_m  # the servo's grasp-point height (servo.py)
        self._fit: tuple[np.ndarray, float, float] | None = None
        self._fit_key: tuple[int, int, int, int] | None = None
        self._fit_C: np.ndarray | None = None
        self._last_blob: Blob | None = None
        self._frame: np.ndarray | None = None
        self._detector = BlobDetector(cfg.blob)  # detect_blob's answers, on an ROI when it can
        self._view_hs: HandState | None = None  # the hand state self._view_cache was built for
        self._view_cache: CameraView | None = None

    @property
    def L_hat(self) -> np.ndarray | None:
        """The estimated constant interaction matrix (px per m of in-plane thumb motion)."""
        return None if self.feature is None else self.feature.L

    # -- robot helpers ----------------------------------------------------------------------
    def _hand(self) -> HandState:
        q = self.kin.full_configuration(self.robot.joint_names, self.robot.get_angles())
        return hand_state(self.kin, q, self.cfg)

    def _view(self, hs: HandState) -> CameraView:
        if hs is not self._view_hs:  # one camera view per encoder reading
            self._view_hs, self._view_cache = hs, CameraView(hs.T_cam, self.K)
        assert self._view_cache is not None
        return self._view_cache

    def _wait(self) -> None:
        t0 = time.perf_counter()
        self.robot.wait_cycle()
        self.timing["physics"].append(time.perf_counter() - t0)
        if self.robot.time > self.ctx.sim_time_budget_s:
            raise _Outcome("timeout", f"sim time budget {self.ctx.sim_time_budget_s} s exceeded")

    def _perceive(self) -> Blob | None:
        """One camera frame and its blob (vision) or the cube's projected corners (oracle)."""
        t0 = time.perf_counter()
        ctx = self.ctx
        if (
            ctx.perception == "oracle"
            and ctx.save_frame is None
            and ctx.video_frame is None
            and hasattr(self.robot, "skip_image")
        ):
            # The oracle's box does not need the image, and no frame is kept: not rendered (the
            # simulated camera still draws its noise: the same random stream).
            self.robot.skip_image(self.cfg.camera, self.cfg.resolution)
            img = None
        else:
            img = self.robot.get_image(self.cfg.camera, self.cfg.resolution)
        t1 = time.perf_counter()
        if self.ctx.perception == "oracle":
            if self.ctx.oracle_cube_in_camera is None:
                raise ValueError("perception 'oracle' needs ctx.oracle_cube_in_camera")
            blob = blob_from_oracle(self.ctx.oracle_cube_in_camera(), self.K, self.ctx.cube_size)
        else:
            blob = self._detector.detect(img)
        t2 = time.perf_counter()
        self.timing["image"].append(t1 - t0)
        self.timing["perception"].append(t2 - t1)
        self._frame = img
        return blob

    def _annotate(self, blob: Blob | None, hs: HandState, s: np.ndarray | None) -> np.ndarray:
        assert self._frame is not None and self.plane is not None
        view = self._view(hs)
        vt = self.plane.project(hs.thumb)
        tip = view.project(vt + 0.05 * self.plane.normal)
        return annotate_frame(
            self._frame,
            blob=blob,
            virtual_thumb=s,
            normal_tip=tip,
            goal=self._sstar if self.phase == "servo" else None,
            bottom_centre=None if blob is None else blob.bottom_centre,
            label=f"{self.phase}{'  ORACLE' if self.ctx.perception == 'oracle' else ''}",
        )

    def _record(self, hs: HandState, **row: Any) -> None:
        base = {"t": self.robot.time, "phase": self.phase}
        base.update(row)
        base.update(zip(ARM, hs.q_arm.tolist(), strict=True))
        self.ctx.trace.add(**base)

    def _video(self, blob: Blob | None, hs: HandState, s: np.ndarray | None) -> None:
        if self.ctx.video_frame is not None and self._frame is not None:
            marks = None
            if self.plane is not None:
                # Fig. 1(a): the plane the hand moves in (parallel to the table, through the
                # grasp point), the thumb (green) and the virtual thumb (orange).
                marks = {
                    "plane": (hs.grasp, self.plane.normal, 0.06),
                    "points": [
                        (hs.thumb, (0.1, 0.8, 0.1, 1.0)),
                        (self.plane.project(hs.thumb), (1.0, 0.55, 0.0, 1.0)),
                    ],
                }
            self.ctx.video_frame(self._annotate(blob, hs, s), marks)

    def _virtual_thumb(self, hs: HandState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(s, V_thumb, G): the virtual thumb's pixel and the table projections of the thumb tip
        and the grasp point."""
        assert self.plane is not None
        vt = self.plane.project(hs.thumb)
        G = self.plane.project(hs.grasp)
        return self._view(hs).project(vt), vt, G
