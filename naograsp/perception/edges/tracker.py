"""The model-based edge tracker of a box (after ViSP's vpMbEdgeTracker), paper 001 section III-B,
with the automatic re-initialisation "from the last poses" of section III-C-1.

Per frame, from the previous pose ``cMo`` (object frame -> camera optical frame):

1. sites on the visible projected model edges (``edges.sites``);
2. moving edges: each site searched along its normal for the strongest gradients of the edge's
   learnt contrast, up to ``n_candidates`` hypotheses per site (``edges.moving_edges``);
3. virtual visual servoing: IRLS Gauss-Newton on the 6-DOF pose minimising eq. 8, the
   point-to-line distances between edge points and projected model lines, with Tukey's biweight
   (``edges.robust``), each site re-associated with its nearest hypothesis at every iteration
   (``edges.association``);
4. tests: number / fraction of good sites (found, Tukey weight > ``good_weight``), robust RMS
   residual, pose jump, object centre in the image;
5. re-initialisation: on failure the tracker re-tracks from the last accepted pose, a
   constant-velocity prediction from the last two, and older poses of the history, with a wider
   search and more passes; the first candidate that passes the (stricter) tests is accepted.
   While lost, this is retried on every frame.

The contrast (sign, mean magnitude) of each edge is learnt at an estimated pose: in ``init``
(sign-agnostic attempt) and after every accepted frame; an edge whose adjacent-face visibility
changed is searched sign-agnostic, left out of that frame's estimation, and learnt at the
estimated pose (like ViSP's new lines).

The tracker sees only images and intrinsics (no simulator access).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np
import pinocchio as pin

from naograsp.perception.camera import CameraIntrinsics
from naograsp.perception.edges.association import Associator, geometry_of
from naograsp.perception.edges.backend import fused_kernels, use_compiled
from naograsp.perception.edges.box import BoxModel
from naograsp.perception.edges.config import TrackerConfig
from naograsp.perception.edges.geometry import pose_distance
from naograsp.perception.edges.image import LazyGray, gradient_of
from naograsp.perception.edges.moving_edges import (
    EdgeContrast,
    SearchResult,
    search_rectangle,
    search_sites,
)
from naograsp.perception.edges.robust import vvs, weighted_rms, weights_at_scale_of
from naograsp.perception.edges.sites import Sites, SiteSampler

_UINT8 = np.dtype(np.uint8)


@dataclass
class TrackResult:
    """Outcome of one ``EdgeTracker.track`` call."""

    cMo: np.ndarray
    """Estimated pose (4x4); on failure, the last accepted pose."""
    ok: bool
    """The pose passed the tests (possibly after a re-initialisation)."""
    n_good: int
    """Sites with a found edge and Tukey weight > good_weight."""
    n_sites: int
    """Sites sampled on the visible projected edges whose contrast is known (all sites while
    the contrast is being learnt)."""
    residual_px: float
    """Robust (Tukey-weighted) RMS point-to-line distance, px."""
    iterations: int
    """VVS iterations of the attempt reported."""
    reinitialized: bool = False
    """This frame's pose comes from a re-initialisation."""
    reason: str = ""
    """Why the attempt failed ("" when ok)."""

    @classmethod
    def of_attempt(
        cls, cMo: np.ndarray, att: _Attempt, ok: bool, reinitialized: bool = False, reason: str = ""
    ) -> TrackResult:
        """The result reporting attempt ``att`` (its site counts, residual and iterations)."""
        return cls(
            cMo=cMo,
            ok=ok,
            n_good=att.n_good,
            n_sites=att.n_sites,
            residual_px=att.residual_px,
            iterations=att.iterations,
            reinitialized=reinitialized,
            reason=reason,
        )

    @property
    def good_fraction(self) -> float:
        return self.n_good / self.n_sites if self.n_sites else 0.0


@dataclass
class _Attempt:
    cMo: np.ndarray
    ok: bool
    n_good: int
    n_sites: int
    residual_px: float
    iterations: int
    reason: str
    sites: Sites | None = None
    found: np.ndarray | None = None
    good: np.ndarray | None = None
    gradient: np.ndarray | None = None


class EdgeTracker:
    """Model-based edge tracker of a ``BoxModel`` in images of a pinhole camera.

    ``init(cMo, image)`` once, then ``track(image)`` per frame. Counters: ``frames`` (track
    calls), ``failures`` (times the tracking of a tracked object failed its tests; not counted
    again while lost), ``reinits`` (successful re-initialisations; ``failures - reinits`` is 1
    while lost, else 0), ``lost_frames`` (frames returned with ``ok=False``)."""

    def __init__(
        self,
        model: BoxModel,
        intrinsics: CameraIntrinsics,
        config: TrackerConfig | None = None,
    ) -> None:
        self.model = model
        self.cam = intrinsics
        self.config = config or TrackerConfig()
        self.K = intrinsics.K
        self.K_inv = np.linalg.inv(self.K)
        self.cMo: np.ndarray | None = None
        self.lost = False
        self.frames = 0
        self.failures = 0
        self.reinits = 0
        self.lost_frames = 0
        self._history: deque[tuple[int, np.ndarray]] = deque(maxlen=max(2, self.config.history))
        self.contrast = EdgeContrast(len(model.edges))
        self._face_visible = np.zeros(len(model.faces), dtype=bool)
        self.sites = SiteSampler(model, intrinsics, self.config)
        self.associator = Associator(model, self.K_inv)
        # The compiled hot path's constant inputs (``edges.compiled_attempt``).
        self._corners = np.ascontiguousarray(model.corners, dtype=np.float64)
        self._e0 = np.ascontiguousarray(model.edges[:, 0], dtype=np.int64)
        self._e1 = np.ascontiguousarray(model.edges[:, 1], dtype=np.int64)
        self._alt_none = np.zeros(0, dtype=np.int64)
        self._outward_none = np.zeros((0, 2))
        self._numba: bool | None = None  # numba is installed (asked on the first compiled call)
        self._params_of: dict | None = None  # the config the parameters below were made from
        self._sample_params = self._attempt_params = self._attempt_ints = np.zeros(0)

    # ---------------------------------------------------------------- public API

    def init(self, cMo: np.ndarray, image: np.ndarray) -> None:
        """Start tracking from pose ``cMo`` (object -> camera optical frame) in ``image``.

        Resets the counters and the pose history. The edges' contrast signs / magnitudes are
        learnt from ``image`` at the pose refined by a sign-agnostic tracking attempt; the given
        ``cMo`` stays the current pose (the first ``track()`` refines it)."""
        cMo = np.array(cMo, dtype=float, order="C")
        if cMo.shape != (4, 4):
            raise ValueError("cMo must be 4x4")
        cfg = self.config
        self.cMo = cMo
        self.lost = False
        self.frames = self.failures = self.reinits = self.lost_frames = 0
        self._history.clear()
        self._history.append((0, cMo.copy()))
        self.contrast.forget()
        self._face_visible = self.model.visible_faces(cMo, cfg.face_angle_appear_deg)
        # Learn the edges' contrast (sign, magnitude) at a refined pose: a sign-agnostic tracking
        # attempt from cMo; the given pose is kept as the current one. If the attempt fails its
        # tests, nothing is learnt and the first accepted track() learns the contrast.
        gray = LazyGray(image, cfg.rgb)
        compiled = self._compiled
        attempt = self._compiled_path() if compiled else self._attempt
        att = attempt(gray, cMo, cfg.me_passes, cfg.search_range, cfg.min_good_fraction)
        if att.ok:
            self.contrast.learn(att.sites, att.good, att.gradient, reset=True, compiled=compiled)
            self._face_visible = att.sites.face_visible.copy()

    def track(self, image: np.ndarray) -> TrackResult:
        """Track the object in a new image (RGB, BGR with ``config.rgb=False``, or grey).

        Returns the new pose with ``ok=True``, or ``ok=False`` with the last accepted pose
        (the diagnostics are those of the primary attempt, else of the best re-init attempt,
        and ``reason`` says which test failed)."""
        if self.cMo is None:
            raise RuntimeError("call init(cMo, image) first")
        cfg = self.config
        self.frames += 1
        gray = LazyGray(image, cfg.rgb)
        compiled = self._compiled  # (read once a frame)
        attempt = self._compiled_path() if compiled else self._attempt
        first: _Attempt | None = None
        if not self.lost:
            start = self._predict(1) if cfg.predict else self.cMo
            att = attempt(gray, start, cfg.me_passes, cfg.search_range, cfg.min_good_fraction)
            if att.ok:
                return self._accept(att, False, compiled)
            first = att
            self.failures += 1
            self.lost = True
        scaled_range = int(round(cfg.search_range * cfg.reinit_search_scale))
        best_fail = first
        for cand in self._reinit_candidates():
            att = attempt(gray, cand, cfg.reinit_passes, scaled_range, cfg.reinit_min_good_fraction)
            if att.ok:
                self.reinits += 1
                self.lost = False
                return self._accept(att, True, compiled)
            if best_fail is None or att.n_good > best_fail.n_good:
                best_fail = att
        self.lost_frames += 1
        assert best_fail is not None
        reason = first.reason if first is not None else best_fail.reason
        return TrackResult.of_attempt(self.cMo.copy(), best_fail, ok=False, reason=reason)

    def stats(self) -> dict[str, int]:
        return {"failures": self.failures, "reinits": self.reinits, "frames": self.frames}

    def draw(
        self,
        image: np.ndarray,
        cMo: np.ndarray | None = None,
        color: tuple[int, int, int] = (0, 255, 0),
        thickness: int = 1,
    ) -> np.ndarray:
        """Draw the visible edges of the model at ``cMo`` (default: current pose) on ``image``,
        in place (BGR or RGB, the colour is used as given); returns ``image``."""
        cMo = self.cMo if cMo is None else np.asarray(cMo, dtype=float)
        if cMo is None:
            return image
        vis = self.model.visible_faces(cMo, self.config.face_angle_disappear_deg)
        edges = self.model.edges[self.model.visible_edges(vis)]
        if len(edges) == 0:
            return image
        a, b, ok = self.sites.project_edges(cMo, edges)
        scale = 16.0
        for pa, pb in zip(a[ok], b[ok], strict=True):
            p1 = tuple(int(v) for v in np.round(np.clip(pa, -1e5, 1e5) * scale))
            p2 = tuple(int(v) for v in np.round(np.clip(pb, -1e5, 1e5) * scale))
            cv2.line(image, p1, p2, color, thickness, cv2.LINE_AA, shift=4)
        return image

    # ---------------------------------------------------------------- internals

    @property
    def _compiled(self) -> bool:
        """The compiled hot path is used (``config.backend``, read at every call like the other
        fields, and numba installed: asked once)."""
        if self.config.backend != "numba":
            return False
        if self._numba is None:
            self._numba = use_compiled(self.config)
        return self._numba

    def _attempt(
        self,
        gray: LazyGray,
        start: np.ndarray,
        passes: int,
        search_range: int,
        min_good_fraction: float,
    ) -> _Attempt:
        """Moving-edge search(es) + VVS from ``start``, then the tests (the numpy reference;
        ``_attempt_compiled`` is the compiled path).

        Sites of edges whose contrast is not known yet (newly visible) are searched sign-agnostic
        and, when enough sites of known edges exist, left out of the pose estimation (like
        ViSP's new lines, they are initialised at the estimated pose and used from the next
        frame); they count neither in ``n_sites`` nor in ``n_good``."""
        cfg = self.config
        M = start.copy()
        iters = 0
        for _ in range(max(1, passes)):
            sites = self.sites.sample(M, self._face_visible)
            if len(sites.uv) == 0:
                return _Attempt(start, False, 0, 0, float("inf"), iters, "no visible site")
            res, known = search_sites(gray, sites, self.contrast, search_range, cfg)
            found = res.found
            if np.count_nonzero(known) < cfg.min_good_sites:
                known = np.ones_like(known)  # (re)learning everything: use all sites
            n_sites = int(np.count_nonzero(known))
            used = found & known
            nu = int(np.count_nonzero(used))
            if nu < max(6, cfg.min_good_sites):
                return _Attempt(
                    start, False, 0, n_sites, float("inf"), iters, f"too few edge points ({nu})"
                )
            # The found sites, those used in the estimation first (each part in site order):
            # the estimation runs on a prefix of their geometry.
            fi = found.nonzero()[0]
            if nu < len(fi):
                u = used[fi]
                fi = np.concatenate((fi[u], fi[~u]))
            geom = geometry_of(sites, fi, res)
            estimated = geom if nu == len(fi) else geom.prefix(nu)
            M, it = vvs(M, estimated, self.associator.associate, cfg)
            iters += it
        # (an earlier pass only moves the pose: the last one is scored, after the final
        # association at the estimated pose)
        choice, r, _ = self.associator.associate(M, geom, False)
        n_good, residual, good, grad = self._score(choice, r, sites, res, known, fi, nu)
        reason = self._check(start, M, n_sites, n_good, residual, min_good_fraction)
        return _Attempt(
            M, reason == "", n_good, n_sites, residual, iters, reason, sites, found, good, grad
        )

    def _compiled_path(self) -> Callable[..., _Attempt]:
        """``_attempt_compiled``, its parameters made from the config if it changed (the config
        is read at every frame, as by the numpy path)."""
        cfg = self.config
        if vars(cfg) != self._params_of:
            fused = fused_kernels()
            self._sample_params = fused.sample_params(cfg, self.sites._constants())
            self._attempt_params, self._attempt_ints = fused.attempt_params(cfg, self.cam)
            self._params_of = dict(vars(cfg))
        return self._attempt_compiled

    def _attempt_compiled(
        self,
        gray: LazyGray,
        start: np.ndarray,
        passes: int,
        search_range: int,
        min_good_fraction: float,
    ) -> _Attempt:
        """``_attempt`` by the compiled kernels (``compiled_attempt``), one call per moving-edge
        pass (``pass_kernel``: the sites, the grey levels and gradients of the rectangle their
        search reads, the search, the VVS and, on the last pass, the score and the tests), or,
        when the compiled sampler hands over to the numpy one or the image is not 8-bit RGB /
        BGR / grey, that pass in parts (``_pass_in_parts``). ``_check`` writes the reason of a
        failure (and decides a pose jump at its thresholds)."""
        fused = fused_kernels()
        image = self._kernel_image(gray.image)
        rgb = self.config.rgb
        c = self.contrast
        t = self.sites.kernel_tables()
        M = start
        iters = 0
        n_passes = max(1, passes)
        for p in range(n_passes):
            final = p == n_passes - 1
            out = None
            if image is not None:
                out = fused.pass_kernel(
                    image, rgb, M, start, t.frame_points, self._face_visible, self._sample_params,
                    *t.sampler, c.config, c.sign, c.ref, self._corners, self.K_inv,
                    self._attempt_params, self._attempt_ints, search_range, min_good_fraction,
                    final,
                )  # fmt: skip
            if out is None or out[0] == fused.SAMPLE_IN_PYTHON:
                kernel_sites = out is None  # (else the compiled sampler just handed over)
                out = self._pass_in_parts(
                    gray, image, M, start, search_range, min_good_fraction, final, kernel_sites
                )
            status, M, it, n_sites, nu, n_good, residual, found, good, grad = out[:10]
            if status == fused.NO_SITES:
                return _Attempt(start, False, 0, 0, float("inf"), iters, "no visible site")
            if status == fused.TOO_FEW_POINTS:
                reason = f"too few edge points ({nu})"
                return _Attempt(start, False, 0, n_sites, float("inf"), iters, reason)
            iters += it
        uv, normal, edge, edge_config, face_visible, alt, outward, any_alt = out[10:]
        reason = ""
        if status != fused.PASSED:
            reason = self._check(start, M, n_sites, n_good, residual, min_good_fraction)
        if not any_alt:
            alt = outward = None
        sites = Sites(uv, normal, edge, face_visible, edge_config, alt, outward)
        return _Attempt(
            M, reason == "", n_good, n_sites, residual, iters, reason, sites, found, good, grad
        )

    def _kernel_image(self, image: np.ndarray) -> np.ndarray | None:
        """``image`` as ``compiled_attempt.pass_kernel`` reads it, (H, W, 3) or (H, W, 1) uint8,
        C-contiguous; None when it cannot (another type or layout, 4 channels, a Sobel aperture
        other than 3): then OpenCV converts and differentiates (``_pass_in_parts``)."""
        if image.dtype != _UINT8 or not image.flags.c_contiguous or self.config.sobel_ksize != 3:
            return None
        if image.ndim == 3:
            return image if image.shape[2] == 3 else None
        return image.reshape(image.shape[0], image.shape[1], 1) if image.ndim == 2 else None

    def _pass_in_parts(
        self,
        gray: LazyGray,
        image: np.ndarray | None,
        M: np.ndarray,
        start: np.ndarray,
        search_range: int,
        min_good_fraction: float,
        final: bool,
        kernel_sites: bool,
    ) -> tuple:
        """``pass_kernel``'s outputs by separate calls: the sites (``_sites_compiled``, with
        ``kernel_sites`` first by the compiled sampler), the rectangle's gradients
        (``gradient_kernel`` of ``image``, else OpenCV on ``gray``) and ``attempt_kernel``."""
        fused = fused_kernels()
        H, W = gray.shape
        sites = self._sites_compiled(M, search_range, W, H, kernel_sites)
        uv, normal, edge, edge_config, face_visible, alt, outward, any_alt, x0, y0, x1, y1 = sites
        n = len(uv)
        if n == 0:
            no = np.zeros(0, dtype=bool)
            return (fused.NO_SITES, start, 0, 0, 0, 0, float("inf"), no, no, np.zeros(0))
        if image is not None:
            gx, gy = fused.gradient_kernel(image, self.config.rgb, x0, y0, x1, y1)
        else:
            patch = gradient_of(gray.crop(x0, y0, x1, y1), x0, y0, self.config.sobel_ksize, True)
            gx, gy = patch.gx, patch.gy
        c = self.contrast
        out = fused.attempt_kernel(
            gx, gy, x0, y0, W, H, uv, normal, edge, edge_config, alt, outward,
            c.config, c.sign, c.ref, M, start, self._corners, self._e0, self._e1, self.K_inv,
            self._attempt_params, self._attempt_ints, search_range, min_good_fraction, final,
        )  # fmt: skip
        return out + sites[:8]

    def _sites_compiled(
        self, M: np.ndarray, search_range: int, W: int, H: int, kernel: bool = True
    ) -> tuple:
        """The sites at pose ``M`` and the rectangle [x0, x1) x [y0, y1) of the W x H image
        their search reads (with ``kernel``, ``compiled_attempt.sample_kernel``; the numpy
        sampler and ``moving_edges.search_sites``' rectangle when it hands over). Returns (uv,
        normal, edge, edge_config, face_visible, alt, outward, any_alt, x0, y0, x1, y1), ``alt``
        -1 and ``outward`` 0 where a site has no alternative."""
        out = None
        if kernel:
            t = self.sites.kernel_tables()
            out = fused_kernels().sample_kernel(
                M, t.frame_points, self._face_visible, self._sample_params, *t.sampler,
                search_range, W, H,
            )  # fmt: skip
        if out is not None and out[0]:
            return out[1:]
        s = self.sites.sample_numpy(M, self._face_visible)
        n = len(s.uv)
        x0, y0, x1, y1 = (
            search_rectangle(s.uv, search_range, self.config.sobel_ksize, W, H) if n else (0,) * 4
        )
        any_alt = s.alt is not None
        return (
            np.ascontiguousarray(s.uv, dtype=np.float64),
            np.ascontiguousarray(s.normal, dtype=np.float64),
            np.ascontiguousarray(s.edge, dtype=np.int64),
            np.ascontiguousarray(s.edge_config, dtype=np.int64),
            s.face_visible,
            np.ascontiguousarray(s.alt, dtype=np.int64) if any_alt else self._no_alt(n),
            np.ascontiguousarray(s.outward, dtype=np.float64) if any_alt else self._no_outward(n),
            any_alt,
            x0,
            y0,
            x1,
            y1,
        )

    def _no_alt(self, n: int) -> np.ndarray:
        if len(self._alt_none) < n:
            self._alt_none = np.full(2 * n, -1, dtype=np.int64)
        return self._alt_none[:n]

    def _no_outward(self, n: int) -> np.ndarray:
        if len(self._outward_none) < n:
            self._outward_none = np.zeros((2 * n, 2))
        return self._outward_none[:n]

    def _score(
        self,
        choice: np.ndarray,
        r: np.ndarray,
        sites: Sites,
        res: SearchResult,
        known: np.ndarray,
        fi: np.ndarray,
        nu: int,
    ) -> tuple[int, float, np.ndarray, np.ndarray]:
        """Weights of the found sites ``fi`` (the ``nu`` used in the estimation first) from their
        final association at the estimated pose (``choice``, residuals ``r``), with the robust
        scale of the used ones. Returns (good sites of known edges, robust RMS residual of the
        used ones, good mask and gradient at the associated candidate per site)."""
        cfg = self.config
        all_used = nu == len(fi)
        ru = r if all_used else r[:nu]
        w = weights_at_scale_of(r, ru, cfg.min_sigma_px)
        grad = np.zeros(len(sites.uv))
        grad[fi] = res.gradient_cn[choice, fi]
        good = np.zeros(len(sites.uv), dtype=bool)
        good[fi] = w > cfg.good_weight
        n_good = int(np.count_nonzero(good & known))
        wu = w if all_used else w[:nu]
        return n_good, weighted_rms(wu, ru), good, grad

    def _check(
        self,
        start: np.ndarray,
        M: np.ndarray,
        n_sites: int,
        n_good: int,
        residual: float,
        min_good_fraction: float,
    ) -> str:
        cfg = self.config
        if not np.isfinite(M).all():
            return "non-finite pose"
        if n_good < cfg.min_good_sites:
            return f"too few good sites ({n_good})"
        if n_good < min_good_fraction * n_sites:
            return f"good fraction {n_good / n_sites:.2f} < {min_good_fraction:.2f}"
        if residual > cfg.max_residual_px:
            return f"residual {residual:.2f} px > {cfg.max_residual_px:.2f}"
        dt, dr = pose_distance(M, start)
        if dt > cfg.max_jump_m or dr > cfg.max_jump_deg:
            return f"pose jump {dt * 1000:.1f} mm / {dr:.1f} deg"
        x, y, z = M[0, 3], M[1, 3], M[2, 3]
        if z <= cfg.near_z:
            return "object behind the camera"
        cam = self.cam  # cam.in_image(cam.project(centre)), on scalars
        u = cam.fx * x / z + cam.cx
        v = cam.fy * y / z + cam.cy
        if not (u >= 0.0 and u <= cam.width and v >= 0.0 and v <= cam.height):
            return "object centre out of the image"
        return ""

    def _accept(self, att: _Attempt, reinitialized: bool, compiled: bool) -> TrackResult:
        """Take the attempt's pose (the attempt's arrays are its own: the tracker keeps them,
        the caller gets a copy), learn the contrast at it."""
        self.cMo = att.cMo
        self._history.append((self.frames, self.cMo))
        sites = att.sites
        assert sites is not None and att.good is not None and att.gradient is not None
        self.contrast.learn(sites, att.good, att.gradient, reset=False, compiled=compiled)
        self._face_visible = sites.face_visible
        return TrackResult.of_attempt(self.cMo.copy(), att, ok=True, reinitialized=reinitialized)

    def _predict(self, n_frames: int) -> np.ndarray:
        """Constant-velocity prediction ``n_frames`` after the last accepted pose."""
        # The init pose (frame 0) is a user guess, not a tracked pose: no velocity from it.
        if len(self._history) < 2 or self._history[-2][0] == 0:
            return self.cMo.copy()
        (f1, M1), (f2, M2) = self._history[-2], self._history[-1]
        step = max(f2 - f1, 1)
        delta = pin.log6(pin.SE3(M2 @ np.linalg.inv(M1))).vector / step
        n = min(n_frames, self.config.max_extrapolation_frames)
        return pin.exp6(delta * n).homogeneous @ M2

    def _reinit_candidates(self) -> list[np.ndarray]:
        cfg = self.config
        last_frame, last = self._history[-1]
        cands = [last, self._predict(self.frames - last_frame)]
        for _, M in reversed(list(self._history)[:-1]):
            cands.append(M)
        sep_t, sep_r = cfg.min_candidate_separation

        def distinct(M: np.ndarray, O: np.ndarray) -> bool:
            dt, dr = pose_distance(M, O)
            return dt > sep_t or dr > sep_r

        out: list[np.ndarray] = []
        for M in cands:
            if all(distinct(M, O) for O in out):
                out.append(M)
            if len(out) >= cfg.max_reinit_candidates:
                break
        return out
