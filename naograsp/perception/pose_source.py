"""Where the model-based method gets the cube's pose ``^cM_o`` from, frame by frame.

Two sources with one interface (:class:`PoseSource`):

* :class:`TrackerPoseSource` (``perception = "vision"``): the model-based edge tracker
  (``perception.edges``, paper section III-B) on the camera images. Its first pose comes
  from the **simulated manual initialisation** ("we initialize the tracker manually"), as ViSP's
  ``initClick`` does it: the user clicks known model points in the first image
  (``MethodContext.click_model_points``: noisy pixels of the points the camera sees, never a
  pose) and the pose comes from PnP on those clicks with the camera's intrinsics
  (``perception.click_init``). Fewer than 4 clicks: :class:`InitialisationFailed`. The tracker
  then refines that pose on the first image; every PnP solution (two for the planar case) is
  refined and the one the image's edges confirm best is kept. Every later pose comes from the
  images alone.
  With an ``initialiser`` instead of clicks (``perception.auto_init``: blob -> the cube's
  visible corners -> PnP), the first pose comes from the image alone: every candidate pose it
  proposes is refined on the first image and the tracker starts from the one it accepts with the
  most good sites; none accepted: :class:`InitialisationFailed`.
* :class:`OraclePoseSource` (``perception = "oracle"``, labelled as such in every record): the true
  ``^cM_o`` every frame, through ``MethodContext.oracle_cube_in_camera``. No image is needed.

Both return a :class:`PoseEstimate`; ``ok = False`` means "no valid pose this frame" (the tracker
failed its tests and could not re-initialise); ``cMo`` is then the last accepted pose (before any
accepted pose: the click pose).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from naograsp.perception.auto_init import Candidate
from naograsp.perception.camera import CameraIntrinsics
from naograsp.perception.click_init import MIN_CLICKS, click_points, pose_from_clicks
from naograsp.perception.edges import BoxModel, EdgeTracker, TrackerConfig, pose_distance


class InitialisationFailed(Exception):
    """No initial pose: fewer than 4 model points could be clicked, or PnP found none."""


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

    def update(
        self, image: np.ndarray | None, hint: np.ndarray | None = None, restart: bool = False
    ) -> PoseEstimate:
        """Pose in a new frame. ``hint``: where the caller predicts the object (e.g. the last
        confirmed pose carried through the robot's kinematics), used to re-initialise a lost
        tracker; ``restart``: re-initialise from ``hint`` even if the tracker is not lost (the
        caller rejected its last pose)."""

    def draw(self, image: np.ndarray, est: PoseEstimate) -> np.ndarray:
        """Overlay the projected model at ``est.cMo`` on ``image`` (in place; returns it)."""

    def stats(self) -> dict[str, float | int]: ...


class _Drawer:
    """Projects the box model for overlays (shared by both sources)."""

    def __init__(self, tracker: EdgeTracker) -> None:
        self._tracker = tracker

    def draw(self, image: np.ndarray, est: PoseEstimate) -> np.ndarray:
        color = (0, 255, 0) if est.ok else (255, 0, 0)  # RGB: green tracked, red lost
        return self._tracker.draw(image, est.cMo, color=color)


class TrackerPoseSource(_Drawer):
    """The edge tracker, initialised from simulated clicks and PnP (see the module docstring).

    ``clicks(points_obj) -> [(i, (u, v)), ...]``: the user's clicks of the model points (cube
    frame) the camera sees, e.g. ``MethodContext.click_model_points`` bound to a camera, a
    resolution and a click error. ``click_set``: which model points are offered for clicking
    (``click_init.CLICK_POINT_SETS``). ``initialiser(image) -> [Candidate, ...]``
    (``auto_init.candidates`` bound to the intrinsics and the cube): the automatic
    initialisation instead of the clicks."""

    label = "vision"
    needs_image = True

    def __init__(
        self,
        cube_size: float,
        intrinsics: CameraIntrinsics,
        clicks: Callable[[np.ndarray], list[tuple[int, np.ndarray]]] | None,
        click_set: str = "corners",
        config: TrackerConfig | None = None,
        refine_frames: int = 5,
        initialiser: Callable[[np.ndarray], list[Candidate]] | None = None,
    ) -> None:
        if clicks is None and initialiser is None:
            raise ValueError("the tracker needs the user's clicks or an automatic initialiser")
        self.tracker = EdgeTracker(BoxModel(cube_size), intrinsics, config)
        self.cube_size = cube_size
        self.intrinsics = intrinsics
        self.refine_frames = refine_frames
        super().__init__(self.tracker)
        self._clicks = clicks
        self._initialiser = initialiser
        self.click_set = click_set
        self.init_cMo: np.ndarray | None = None
        self.init_info: dict[str, float | int] = {}
        self._costs: list[float] = []
        self._banked = {"failures": 0, "reinits": 0, "frames": 0, "lost_frames": 0}
        self.hint_reinits = 0
        self._spurious = 0

    def start(self, image: np.ndarray | None) -> PoseEstimate:
        if image is None:
            raise ValueError("the vision pose source needs an image")
        if self._initialiser is not None:
            return self._start_auto(image)
        assert self._clicks is not None
        pts = click_points(self.cube_size, self.click_set)
        clicked = self._clicks(pts)
        self.init_info = {"init_clicks": len(clicked), "init_click_points": len(pts)}
        if len(clicked) < MIN_CLICKS:
            raise InitialisationFailed(
                f"{len(clicked)} of {len(pts)} model points visible to click "
                f"(PnP needs {MIN_CLICKS})"
            )
        idx = [i for i, _ in clicked]
        uv = np.array([c for _, c in clicked], dtype=float)
        sols = pose_from_clicks(pts[idx], uv, self.intrinsics)
        if not sols:
            raise InitialisationFailed("PnP found no pose in front of the camera")
        self.init_cMo = sols[0].cMo
        self.init_info.update(
            init_pnp_solutions=len(sols), init_reprojection_px=sols[0].reprojection_px
        )
        # Like ViSP's initClick followed by the first track: refine the click pose on the first
        # image (a few track() calls, including the tracker's own re-initialisation passes), then
        # restart the tracker from the refined pose so that its failure / re-initialisation
        # counters only count what happens afterwards. With two PnP solutions (planar
        # ambiguity) each is refined and the image decides: the one the tracker accepts with
        # the most good sites (then the lowest residual); none accepted: the lower reprojection
        # error.
        t0 = time.perf_counter()
        best: tuple[int, object] | None = None
        for k, sol in enumerate(sols):
            r = self._refine(sol.cMo, image)
            if r.ok and (
                best is None or (r.n_good, -r.residual_px) > (best[1].n_good, -best[1].residual_px)
            ):
                best = (k, r)
        self.init_info["init_choice"] = best[0] if best is not None else -1
        self.tracker.init(best[1].cMo if best is not None else sols[0].cMo, image)
        return self._track(image, t0)

    def _start_auto(self, image: np.ndarray) -> PoseEstimate:
        """The automatic initialisation: the candidates refined on the first image, the one the
        tracker accepts with the most good sites (then the lowest residual) kept."""
        assert self._initialiser is not None
        t0 = time.perf_counter()
        cands = self._initialiser(image)
        self.init_info = {"init_mode": "auto", "init_candidates": len(cands)}
        if not cands:
            raise InitialisationFailed("automatic initialisation: no pose fits the blob's corners")
        best: tuple[int, object] | None = None
        for k, c in enumerate(cands):
            r = self._refine(c.cMo, image)
            if r.ok and (
                best is None or (r.n_good, -r.residual_px) > (best[1].n_good, -best[1].residual_px)
            ):
                best = (k, r)
        if best is None:
            raise InitialisationFailed(
                f"automatic initialisation: the tracker accepted none of {len(cands)} poses"
            )
        chosen = cands[best[0]]
        self.init_cMo = chosen.cMo
        self.init_info.update(
            init_choice=best[0],
            init_reprojection_px=chosen.reprojection_px,
            init_corners=len(chosen.model_corners),
        )
        self.tracker.init(best[1].cMo, image)
        return self._track(image, t0)

    def _refine(self, cMo: np.ndarray, image: np.ndarray):
        self.tracker.init(cMo, image)
        r, prev = None, cMo
        for _ in range(self.refine_frames):
            r = self.tracker.track(image)
            dt, dr = pose_distance(r.cMo, prev)
            prev = r.cMo
            if r.ok and dt < 1e-4 and dr < 0.05:
                break
        return r

    def update(
        self, image: np.ndarray | None, hint: np.ndarray | None = None, restart: bool = False
    ) -> PoseEstimate:
        if image is None:
            raise ValueError("the vision pose source needs an image")
        t0 = time.perf_counter()
        r = None
        if not (restart and hint is not None):
            r = self.tracker.track(image)  # includes its re-initialisation from its last poses
        # restart: the caller rejected the tracker's last pose (e.g. far from where the static
        # cube must be: the tracker slid onto the occluding hand); start again from the caller's
        # prediction instead of tracking on from the rejected pose.
        if (r is None or not r.ok) and hint is not None:
            # Lost (or rejected): restart from the caller's prediction (the camera may have moved
            # since the tracker's last poses were recorded), as at the start.
            self._bank()
            self.tracker.init(np.asarray(hint, dtype=float), image)
            r2 = self.tracker.track(image)
            if r2.ok:
                self.hint_reinits += 1
                r = dataclasses.replace(r2, reinitialized=True)
            else:
                # The fresh instance counted this frame as a new failure: if the old one had
                # already failed on it, it is the same one.
                self._spurious = int(r is not None)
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
            # per-frame cost of the tracker: wall clock, so named *_wall_s (s)
            "tracker_frame_median_wall_s": float(np.median(c)),
            "tracker_frame_p90_wall_s": float(np.percentile(c, 90)),
            "tracker_frame_max_wall_s": float(c.max()),
            **self.init_info,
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

    def update(
        self, image: np.ndarray | None, hint: np.ndarray | None = None, restart: bool = False
    ) -> PoseEstimate:
        self._frames += 1
        return PoseEstimate(cMo=np.array(self._oracle(), dtype=float), ok=True)

    def stats(self) -> dict[str, float | int]:
        return {"tracker_failures": 0, "tracker_reinits": 0, "tracker_frames": self._frames}
