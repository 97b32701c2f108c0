"""Where the model-based method gets the cube's pose ``^cM_o`` from, frame by frame.

Two sources with one interface (:class:`PoseSource`):

* :class:`TrackerPoseSource` (``perception = "vision"``): the model-based edge tracker
  (``perception.edge_tracker``, paper section III-B) on the camera images. Its first pose is the
  **stand-in for the paper's manual click initialisation** ("we initialize the tracker manually"):
  the true ``^cM_o`` at t = 0 handed in by the runner (``MethodContext.initial_cube_in_camera_hint``)
  perturbed by a fixed-magnitude error in a random direction drawn from the trial's generator
  (:func:`perturb_pose`, default 5 mm and 3 deg). That single call is the only place where the
  vision mode touches the simulator's truth; every later pose comes from the images.
* :class:`OraclePoseSource` (``perception = "oracle"``, labelled as such in every record): the true
  ``^cM_o`` every frame, through ``MethodContext.oracle_cube_in_camera``. No image is needed.

Both return a :class:`PoseEstimate`; ``ok = False`` means "no valid pose this frame" (the tracker
failed its tests and could not re-initialise); ``cMo`` is then the last accepted pose.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pinocchio as pin

from naograsp.perception.camera import CameraIntrinsics
from naograsp.perception.edge_tracker import BoxModel, EdgeTracker, TrackerConfig


@dataclass(frozen=True)
class PoseEstimate:
    """One frame's answer of a pose source."""

    cMo: np.ndarray
    """Cube pose in the camera optical frame (4x4); the last accepted one when ``ok`` is False."""
    ok: bool
    reinitialized: bool = False
    """The tracker recovered from a failure on this frame."""
    n_good: int = 0
    n_sites: int = 0
    residual_px: float = 0.0
    reason: str = ""
    cost_s: float = 0.0
    """Wall time spent estimating this pose (s)."""


class PoseSource(Protocol):
    label: str  # "vision" | "oracle"
    needs_image: bool

    def start(self, image: np.ndarray | None) -> PoseEstimate:
        """First pose (t = 0)."""

    def update(self, image: np.ndarray | None) -> PoseEstimate:
        """Pose in a new frame."""

    def draw(self, image: np.ndarray, est: PoseEstimate) -> np.ndarray:
        """Overlay the projected model at ``est.cMo`` on ``image`` (in place; returns it)."""

    def stats(self) -> dict[str, float | int]: ...


def perturb_pose(
    cMo: np.ndarray, rng: np.random.Generator, trans_m: float, rot_deg: float
) -> np.ndarray:
    """``cMo`` with a translation error of exactly ``trans_m`` (camera frame) and a rotation error of
    exactly ``rot_deg`` about the object's centre, both in uniformly random directions."""
    u = rng.normal(size=3)
    u *= trans_m / max(np.linalg.norm(u), 1e-12)
    a = rng.normal(size=3)
    a *= np.deg2rad(rot_deg) / max(np.linalg.norm(a), 1e-12)
    M = np.array(cMo, dtype=float, copy=True)
    M[:3, :3] = pin.exp3(a) @ M[:3, :3]
    M[:3, 3] = M[:3, 3] + u
    return M


class _Drawer:
    """Projects the box model for overlays (shared by both sources)."""

    def __init__(self, tracker: EdgeTracker) -> None:
        self._tracker = tracker

    def draw(self, image: np.ndarray, est: PoseEstimate) -> np.ndarray:
        color = (0, 255, 0) if est.ok else (255, 0, 0)  # RGB: green tracked, red lost
        return self._tracker.draw(image, est.cMo, color=color)


class TrackerPoseSource(_Drawer):
    """The edge tracker, initialised from the click stand-in (see the module docstring)."""

    label = "vision"
    needs_image = True

    def __init__(
        self,
        cube_size: float,
        intrinsics: CameraIntrinsics,
        initial_pose: Callable[[], np.ndarray],
        rng: np.random.Generator,
        init_error_m: float = 0.005,
        init_error_deg: float = 3.0,
        config: TrackerConfig | None = None,
    ) -> None:
        self.tracker = EdgeTracker(BoxModel(cube_size), intrinsics, config)
        super().__init__(self.tracker)
        self._initial_pose = initial_pose
        self._rng = rng
        self.init_error_m = init_error_m
        self.init_error_deg = init_error_deg
        self.init_cMo: np.ndarray | None = None
        self._costs: list[float] = []

    def start(self, image: np.ndarray | None) -> PoseEstimate:
        if image is None:
            raise ValueError("the vision pose source needs an image")
        # The stand-in click: truth at t = 0 (read once) plus the configured error.
        self.init_cMo = perturb_pose(
            self._initial_pose(), self._rng, self.init_error_m, self.init_error_deg
        )
        t0 = time.perf_counter()
        self.tracker.init(self.init_cMo, image)
        est = self._track(image, t0)
        return est

    def update(self, image: np.ndarray | None) -> PoseEstimate:
        if image is None:
            raise ValueError("the vision pose source needs an image")
        return self._track(image, time.perf_counter())

    def _track(self, image: np.ndarray, t0: float) -> PoseEstimate:
        r = self.tracker.track(image)
        cost = time.perf_counter() - t0
        self._costs.append(cost)
        return PoseEstimate(
            cMo=r.cMo,
            ok=r.ok,
            reinitialized=r.reinitialized,
            n_good=r.n_good,
            n_sites=r.n_sites,
            residual_px=r.residual_px,
            reason=r.reason,
            cost_s=cost,
        )

    def stats(self) -> dict[str, float | int]:
        c = np.array(self._costs) if self._costs else np.zeros(1)
        s = self.tracker.stats()
        return {
            "tracker_failures": int(s["failures"]),
            "tracker_reinits": int(s["reinits"]),
            "tracker_frames": int(s["frames"]),
            "tracker_lost_frames": int(self.tracker.lost_frames),
            "tracker_ms_median": float(1000 * np.median(c)),
            "tracker_ms_p90": float(1000 * np.percentile(c, 90)),
            "tracker_ms_max": float(1000 * c.max()),
        }


class OraclePoseSource(_Drawer):
    """The true ``^cM_o`` every frame (labelled ``oracle``): the perception upper bound."""

    label = "oracle"
    needs_image = False

    def __init__(
        self, cube_size: float, intrinsics: CameraIntrinsics, oracle: Callable[[], np.ndarray]
    ) -> None:
        super().__init__(EdgeTracker(BoxModel(cube_size), intrinsics))  # used for drawing only
        self._oracle = oracle
        self._frames = 0

    def start(self, image: np.ndarray | None) -> PoseEstimate:
        return self.update(image)

    def update(self, image: np.ndarray | None) -> PoseEstimate:
        self._frames += 1
        return PoseEstimate(cMo=np.array(self._oracle(), dtype=float), ok=True)

    def stats(self) -> dict[str, float | int]:
        return {"tracker_failures": 0, "tracker_reinits": 0, "tracker_frames": self._frames}
