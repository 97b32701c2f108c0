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

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pinocchio as pin

from naograsp.perception.camera import CameraIntrinsics
from naograsp.perception.edge_tracker import BoxModel, EdgeTracker, TrackerConfig, pose_distance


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

    def update(self, image: np.ndarray | None, hint: np.ndarray | None = None) -> PoseEstimate:
        """Pose in a new frame. ``hint``: where the caller predicts the object (e.g. the last valid
        pose carried through the robot's kinematics), used to re-initialise a lost tracker."""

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
        refine_frames: int = 5,
    ) -> None:
        self.tracker = EdgeTracker(BoxModel(cube_size), intrinsics, config)
        self.refine_frames = refine_frames
        super().__init__(self.tracker)
        self._initial_pose = initial_pose
        self._rng = rng
        self.init_error_m = init_error_m
        self.init_error_deg = init_error_deg
        self.init_cMo: np.ndarray | None = None
        self._costs: list[float] = []
        self._banked = {"failures": 0, "reinits": 0, "frames": 0, "lost_frames": 0}
        self.hint_reinits = 0
        self._spurious = 0

    def start(self, image: np.ndarray | None) -> PoseEstimate:
        if image is None:
            raise ValueError("the vision pose source needs an image")
        # The stand-in click: truth at t = 0 (read once) plus the configured error.
        self.init_cMo = perturb_pose(
            self._initial_pose(), self._rng, self.init_error_m, self.init_error_deg
        )
        # Like ViSP's initClick followed by the first track: refine the rough pose on the first
        # image (a few track() calls, including the tracker's own re-initialisation passes), then
        # restart the tracker from the refined pose so that its failure / re-initialisation
        # counters only count what happens while servoing.
        t0 = time.perf_counter()
        self.tracker.init(self.init_cMo, image)
        r, prev = None, self.init_cMo
        for _ in range(self.refine_frames):
            r = self.tracker.track(image)
            dt, dr = pose_distance(r.cMo, prev)
            prev = r.cMo
            if r.ok and dt < 1e-4 and dr < 0.05:
                break
        if r is not None and r.ok:
            self.tracker.init(r.cMo, image)
        return self._track(image, t0)

    def update(self, image: np.ndarray | None, hint: np.ndarray | None = None) -> PoseEstimate:
        if image is None:
            raise ValueError("the vision pose source needs an image")
        t0 = time.perf_counter()
        r = self.tracker.track(image)  # includes its re-initialisation from its last poses
        if not r.ok and hint is not None:
            # Still lost: restart from the caller's prediction (the camera may have moved since the
            # tracker's last poses were recorded), as at the start.
            self._bank()
            self.tracker.init(np.asarray(hint, dtype=float), image)
            r2 = self.tracker.track(image)
            if r2.ok:
                self.hint_reinits += 1
                r = dataclasses.replace(r2, reinitialized=True)
            else:
                # The fresh instance counted this frame as a new failure: it is the same one.
                self._spurious = 1
                r = r2
        return self._result(r, t0)

    def _bank(self) -> None:
        """Keep the counters of the tracker instance about to be re-initialised."""
        self._banked["failures"] += self.tracker.failures - self._spurious
        self._spurious = 0
        self._banked["reinits"] += self.tracker.reinits
        self._banked["frames"] += self.tracker.frames
        self._banked["lost_frames"] += self.tracker.lost_frames

    def _track(self, image: np.ndarray, t0: float) -> PoseEstimate:
        return self._result(self.tracker.track(image), t0)

    def _result(self, r, t0: float) -> PoseEstimate:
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
        b, t = self._banked, self.tracker
        return {
            "tracker_failures": int(b["failures"] + t.failures - self._spurious),
            "tracker_reinits": int(b["reinits"] + t.reinits + self.hint_reinits),
            "tracker_hint_reinits": int(self.hint_reinits),
            "tracker_frames": int(b["frames"] + t.frames),
            "tracker_lost_frames": int(b["lost_frames"] + t.lost_frames),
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

    def update(self, image: np.ndarray | None, hint: np.ndarray | None = None) -> PoseEstimate:
        self._frames += 1
        return PoseEstimate(cMo=np.array(self._oracle(), dtype=float), ok=True)

    def stats(self) -> dict[str, float | int]:
        return {"tracker_failures": 0, "tracker_reinits": 0, "tracker_frames": self._frames}
