"""Model-based edge tracker of a box (after ViSP's vpMbEdgeTracker), paper section III-B.

Per frame, from the previous pose ``cMo`` (object frame -> camera optical frame):

1. visibility: back-face culling of the box faces (ViSP-like appear/disappear angles);
   visible edges are the edges adjacent to a visible face (exact for a convex box), clipped to
   the near plane and to the image. Edges shared with a *thin* visible face (a few px wide,
   seen edge-on) are not sampled: they cannot be told from that face's silhouette;
2. moving edges (``moving_edges``, vpMe): sites every ``sample_step`` px along each projected
   edge, each searched along its normal (+-``search_range`` px) for the strongest gradients
   whose sign matches the one learnt for the edge (ViSP's contrast test), keeping up to
   ``n_candidates`` local maxima per site;
3. virtual visual servoing: Gauss-Newton / IRLS on the 6-DOF pose minimising eq. 8, the
   point-to-line distances (px) between edge points and projected model lines, with Tukey's
   biweight (scale from the MAD) and the exact interaction matrix of a point-to-line distance
   (``point_to_line_interaction``); the camera twist ``v = -gain (J^T W J)^-1 J^T W e`` gives
   ``cMo <- exp(v)^-1 cMo``. At every iteration each site is associated with its candidate
   nearest to the current model line, and a silhouette edge whose hidden neighbour face is
   near grazing uses the outermost of its line and that face's opposite edge (so that a face
   turning into view pulls the pose instead of being rejected as outliers);
4. tests: number / fraction of good sites (found, Tukey weight > ``good_weight``), robust RMS
   residual, pose jump, object centre in the image;
5. automatic re-initialisation "from the last poses" (paper section III-C-1): on failure the
   tracker re-tracks from the last accepted pose, a constant-velocity prediction from the last
   two, and older poses of the history, with a wider search and more passes; the first
   candidate that passes the (stricter) tests is accepted. While lost, this is retried on
   every frame.

The contrast (sign, mean magnitude) of each edge is learnt at an estimated pose: in ``init``
(sign-agnostic attempt) and after every accepted frame; an edge whose adjacent-face visibility
changed is searched sign-agnostic, left out of that frame's estimation, and learnt at the
estimated pose (like ViSP's new lines).

The tracker sees only images and intrinsics (no simulator access).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import cv2
import numpy as np
import pinocchio as pin

from naograsp.perception.camera import CameraIntrinsics
from naograsp.perception.moving_edges import (
    clip_segments,
    gradient_patch,
    sample_segments,
    search_normals,
    to_gray,
)

TUKEY_C = 4.6851


# --------------------------------------------------------------------------------------------
# Model
# --------------------------------------------------------------------------------------------


class BoxModel:
    """A box centred at the object-frame origin, axes along the object axes.

    Attributes (object frame, metres):
      ``size`` (3,), ``corners`` (8, 3) (corner ``i`` has sign ``+`` on axis ``k`` iff bit ``k``
      of ``i`` is set), ``edges`` (12, 2) corner indices, ``faces`` (6, 4) corner indices
      counter-clockwise seen from outside, ``normals`` (6, 3) outward unit normals,
      ``face_centers`` (6, 3), ``edge_faces`` (12, 2) the two faces adjacent to each edge,
      ``edge_opposite`` (12, 2) the edge opposite to each edge in each of those two faces.
      Faces are ordered +x, -x, +y, -y, +z, -z.
    """

    def __init__(self, size_xyz: float | tuple[float, float, float] | np.ndarray):
        size = np.broadcast_to(np.asarray(size_xyz, dtype=float), (3,)).copy()
        if np.any(size <= 0):
            raise ValueError(f"box size must be positive, got {size}")
        self.size = size
        half = size / 2.0
        bits = (np.arange(8)[:, None] >> np.arange(3)[None, :]) & 1
        self.corners = (2.0 * bits - 1.0) * half

        faces, normals = [], []
        for axis in range(3):
            b, c = (axis + 1) % 3, (axis + 2) % 3
            for s in (1, -1):
                base = (1 << axis) if s > 0 else 0
                # (b-, c-), (b+, c-), (b+, c+), (b-, c+): counter-clockwise about +axis.
                quad = [base, base | (1 << b), base | (1 << b) | (1 << c), base | (1 << c)]
                faces.append(quad if s > 0 else quad[::-1])
                n = np.zeros(3)
                n[axis] = s
                normals.append(n)
        self.faces = np.array(faces, dtype=np.int64)
        self.normals = np.array(normals)
        self.face_centers = self.normals * half

        edges, edge_faces = [], []
        for i in range(8):
            for axis in range(3):
                j = i | (1 << axis)
                if j == i:
                    continue
                edges.append((i, j))
                adj = [
                    2 * other + (0 if (i >> other) & 1 else 1)
                    for other in range(3)
                    if other != axis
                ]
                edge_faces.append(adj)
        self.edges = np.array(edges, dtype=np.int64)
        self.edge_faces = np.array(edge_faces, dtype=np.int64)
        index = {frozenset(map(int, e)): k for k, e in enumerate(self.edges)}
        opposite = np.zeros((12, 2), dtype=np.int64)
        for k, e in enumerate(self.edges):
            for side, f in enumerate(self.edge_faces[k]):
                quad = [int(c) for c in self.faces[f]]
                rest = [c for c in quad if c not in (int(e[0]), int(e[1]))]
                opposite[k, side] = index[frozenset(rest)]
        self.edge_opposite = opposite

    def face_cosines(self, cMo: np.ndarray) -> np.ndarray:
        """Cosine of the angle between each face's outward normal and the face-to-camera ray."""
        R, t = cMo[:3, :3], cMo[:3, 3]
        centers = self.face_centers @ R.T + t
        normals = self.normals @ R.T
        dist = np.linalg.norm(centers, axis=1)
        return -np.einsum("ij,ij->i", normals, centers) / np.maximum(dist, 1e-12)

    def visible_faces(self, cMo: np.ndarray, max_angle_deg: float = 89.0) -> np.ndarray:
        """Back-face culling: faces seen under less than ``max_angle_deg`` from their normal."""
        return self.face_cosines(cMo) > np.cos(np.deg2rad(max_angle_deg))

    def visible_edges(self, face_visible: np.ndarray) -> np.ndarray:
        """Edges adjacent to at least one visible face."""
        return face_visible[self.edge_faces].any(axis=1)


# --------------------------------------------------------------------------------------------
# Point-to-line distance and its interaction matrix
# --------------------------------------------------------------------------------------------


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (n, 3) arrays (much faster than np.cross for small n)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def point_to_line_residual(
    P1: np.ndarray, P2: np.ndarray, uv: np.ndarray, K_inv: np.ndarray
) -> np.ndarray:
    """Signed distance (px) from pixels ``uv`` (n, 2) to the projections of the 3D lines through
    camera-frame points ``P1``, ``P2`` (n, 3)."""
    return point_to_line_interaction(P1, P2, uv, K_inv, jacobian=False)[0]


def point_to_line_interaction(
    P1: np.ndarray, P2: np.ndarray, uv: np.ndarray, K_inv: np.ndarray, jacobian: bool = True
) -> tuple[np.ndarray, np.ndarray | None]:
    """Point-to-line distance (eq. 8) and its interaction matrix w.r.t. the camera twist.

    The projected line is ``l = K^-T (P1 x P2)`` (homogeneous pixel line; ``N = P1 x P2`` is the
    normal of the interpretation plane) and ``d = l . (u, v, 1) / ||(l_0, l_1)||``.
    For a camera twist ``(v, w)`` points move as ``dP/dt = -v - w x P``, hence
    ``dN/dt = D x v + N x w`` with ``D = P2 - P1``, and with ``h = K^-1 dd/dl``:
    ``dd/dv = h x D``, ``dd/dw = h x N``. Returns ``(d (n,), J (n, 6))`` with columns
    ``(v, w)``; ``J`` is ``None`` when ``jacobian=False``."""
    N = _cross(P1, P2)
    l = N @ K_inv
    norm = np.maximum(np.hypot(l[:, 0], l[:, 1]), 1e-300)
    d = (l[:, 0] * uv[:, 0] + l[:, 1] * uv[:, 1] + l[:, 2]) / norm
    if not jacobian:
        return d, None
    g = np.empty_like(l)
    g[:, 0] = (uv[:, 0] - d * l[:, 0] / norm) / norm
    g[:, 1] = (uv[:, 1] - d * l[:, 1] / norm) / norm
    g[:, 2] = 1.0 / norm
    h = g @ K_inv.T
    J = np.concatenate([_cross(h, P2 - P1), _cross(h, N)], axis=1)
    return d, J


def tukey_weights(residuals: np.ndarray, min_sigma: float, c: float = TUKEY_C):
    """Tukey biweight (ViSP vpRobust): scale = 1.4826 MAD, floored at ``min_sigma``.

    Returns ``(weights, sigma)``."""
    med = np.median(residuals)
    dev = np.abs(residuals - med)
    sigma = max(1.4826 * float(np.median(dev)), min_sigma)
    u = dev / (c * sigma)
    w = np.where(u < 1.0, (1.0 - u * u) ** 2, 0.0)
    return w, sigma


def pose_distance(A: np.ndarray, B: np.ndarray) -> tuple[float, float]:
    """Translation (m) and rotation (deg) between two poses."""
    dt = float(np.linalg.norm(A[:3, 3] - B[:3, 3]))
    dR = A[:3, :3] @ B[:3, :3].T
    ang = float(np.rad2deg(np.arccos(np.clip((np.trace(dR) - 1.0) / 2.0, -1.0, 1.0))))
    return dt, ang


# --------------------------------------------------------------------------------------------
# Tracker
# --------------------------------------------------------------------------------------------


@dataclass
class TrackerConfig:
    """Thresholds of the edge tracker (defaults tuned for 320x240 and a ~40 px object)."""

    # Moving edges (vpMe).
    sample_step: float = 5.0
    """Distance (px) between two sites along a projected edge (vpMe::setSampleStep)."""
    search_range: int = 10
    """Half-length (px) of the search along the edge normal (vpMe::setRange)."""
    end_margin: float = 3.0
    """No site closer than this (px) to an edge's projected ends (corners are ambiguous)."""
    image_margin: float = 2.0
    """Sites closer than this (px) to the image border are dropped."""
    min_gradient: float = 8.0
    """Minimum |dI/dn| (grey levels / px) of an edge candidate (vpMe::setThreshold)."""
    contrast_ratio: tuple[float, float] | None = (0.4, 2.5)
    """Allowed ratio of a candidate's |gradient| to the edge's remembered one (ViSP mu1/mu2
    contrast test); ``None`` disables it (the sign test is always applied)."""
    n_candidates: int = 3
    """Edge-point hypotheses kept per site (strongest local maxima); the VVS re-associates each
    site with its hypothesis nearest to the current projected line at every iteration.
    1 = ViSP's single maximum-likelihood point."""
    subpixel: bool = True
    """Parabolic sub-pixel refinement of the gradient peak along the normal."""
    sobel_ksize: int = 3
    """Aperture of cv2.Sobel."""
    face_angle_appear_deg: float = 89.0
    """A hidden face becomes visible when seen under less than this angle from its normal."""
    face_angle_disappear_deg: float = 89.7
    """A visible face is dropped when seen under more than this angle (hysteresis)."""
    thin_face_px: float = 6.0
    """A visible face narrower than this (px) is *thin*: its edges shared with other visible
    faces are not sampled (they cannot be told from the thin face's silhouette). 0 disables."""
    silhouette_lookahead_deg: float = 10.0
    """A hidden face seen up to this angle beyond grazing (90 deg) offers an alternative
    silhouette line to its edge with the visible face (see ``EdgeTracker._associate``); makes
    the pose estimation continuous when a face turns into view. 0 disables."""
    near_z: float = 0.01
    """Near clipping plane (m)."""
    rgb: bool = True
    """Colour images are RGB (MuJoCo); set False for OpenCV BGR images."""

    # Virtual visual servoing.
    max_iterations: int = 10
    """Gauss-Newton / IRLS iterations per moving-edge pass."""
    gain: float = 1.0
    """lambda in cMo <- exp(-lambda v) cMo (1 = plain Gauss-Newton)."""
    convergence_eps: float = 1e-6
    """Stop iterating when ||twist|| (m, rad) falls below this."""
    min_sigma_px: float = 0.3
    """Floor on the robust scale (px), so that sub-pixel noise is not treated as outliers."""
    me_passes: int = 1
    """Moving-edge searches per frame (search, VVS, search again from the new pose, ...)."""
    predict: bool = False
    """Start each frame from a constant-velocity prediction instead of the last pose."""

    # Failure tests.
    good_weight: float = 0.5
    """A site is good if an edge was found and its final Tukey weight exceeds this."""
    min_good_fraction: float = 0.5
    """Fail when good sites / sampled sites is below this."""
    min_good_sites: int = 12
    """Fail when fewer good sites."""
    max_residual_px: float = 1.5
    """Fail when the robust RMS point-to-line residual (px) exceeds this."""
    max_jump_m: float = 0.03
    """Fail when the pose moved by more than this (m) in one frame."""
    max_jump_deg: float = 20.0
    """Fail when the pose rotated by more than this (deg) in one frame."""

    # Re-initialisation from the last poses.
    history: int = 10
    """Number of accepted poses remembered."""
    reinit_search_scale: float = 1.5
    """Search range multiplier for re-initialisation attempts."""
    reinit_passes: int = 3
    """Moving-edge passes per re-initialisation candidate."""
    reinit_min_good_fraction: float = 0.6
    """Stricter good-site fraction required to accept a re-initialisation."""
    max_reinit_candidates: int = 3
    """Candidates tried per frame: last pose, constant-velocity prediction, older poses."""
    max_extrapolation_frames: int = 5
    """Cap on the number of frames the constant-velocity prediction extrapolates over."""
    min_candidate_separation: tuple[float, float] = (0.002, 1.0)
    """Candidates closer than (m, deg) to an already listed one are skipped."""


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

    @property
    def good_fraction(self) -> float:
        return self.n_good / self.n_sites if self.n_sites else 0.0


@dataclass
class _Sites:
    uv: np.ndarray
    normal: np.ndarray
    edge: np.ndarray  # index into model.edges
    face_visible: np.ndarray
    edge_config: np.ndarray  # per model edge: bit 0/1 = adjacent face 0/1 visible
    alt: np.ndarray  # per site: opposite edge of the nearly visible hidden face (-1: none)
    outward: np.ndarray  # per site: image direction away from the visible face (silhouettes)


@dataclass
class _Geometry:
    """Per-site inputs of the VVS: object-frame ends of the site's edge (``P1o``, ``P2o``) and of
    its alternative silhouette edge (``A1o``, ``A2o``, for the sites in ``has_alt``), the
    candidate edge points ``q`` (n, C, 2) and their validity ``qv``, the sampled point and
    the outward direction."""

    P1o: np.ndarray
    P2o: np.ndarray
    q: np.ndarray
    qv: np.ndarray
    uv_ref: np.ndarray
    outward: np.ndarray
    has_alt: np.ndarray | None = None
    A1o: np.ndarray | None = None
    A2o: np.ndarray | None = None

    def subset(self, mask: np.ndarray) -> _Geometry:
        g = _Geometry(
            self.P1o[mask],
            self.P2o[mask],
            self.q[mask],
            self.qv[mask],
            self.uv_ref[mask],
            self.outward[mask],
        )
        if self.has_alt is not None:
            keep = mask[self.has_alt]
            if np.any(keep):
                g.has_alt = self.has_alt[mask]
                g.A1o = self.A1o[keep]
                g.A2o = self.A2o[keep]
        return g


@dataclass
class _Attempt:
    cMo: np.ndarray
    ok: bool
    n_good: int
    n_sites: int
    residual_px: float
    iterations: int
    reason: str
    sites: _Sites | None = None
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
    ):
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
        self.last_result: TrackResult | None = None
        self._history: deque[tuple[int, np.ndarray]] = deque(maxlen=max(2, self.config.history))
        n_edges = len(model.edges)
        self._sign = np.zeros(n_edges)
        self._ref = np.zeros(n_edges)
        self._config = np.zeros(n_edges, dtype=np.int64)
        self._face_visible = np.zeros(len(model.faces), dtype=bool)
        self._last_sites: _Sites | None = None
        self._last_found: np.ndarray | None = None
        self._last_good: np.ndarray | None = None

    # ---------------------------------------------------------------- public API

    def init(self, cMo: np.ndarray, image: np.ndarray) -> None:
        """Start tracking from pose ``cMo`` (object -> camera optical frame) in ``image``.

        Resets the counters and the pose history. The edges' contrast signs / magnitudes are
        learnt from ``image`` at the pose refined by a sign-agnostic tracking attempt; the given
        ``cMo`` stays the current pose (the first ``track()`` refines it)."""
        cMo = np.array(cMo, dtype=float)
        if cMo.shape != (4, 4):
            raise ValueError("cMo must be 4x4")
        cfg = self.config
        self.cMo = cMo
        self.lost = False
        self.frames = self.failures = self.reinits = self.lost_frames = 0
        self._history.clear()
        self._history.append((0, cMo.copy()))
        self._sign[:] = 0.0
        self._ref[:] = 0.0
        self._face_visible = self.model.visible_faces(cMo, cfg.face_angle_appear_deg)
        self._config[:] = 0
        # Learn the edges' contrast (sign, magnitude) at a refined pose: a sign-agnostic tracking
        # attempt from cMo; the given pose is kept as the current one. If the attempt fails its
        # tests, nothing is learnt and the first accepted track() learns the contrast.
        gray = to_gray(image, cfg.rgb)
        att = self._attempt(gray, cMo, cfg.me_passes, cfg.search_range, cfg.min_good_fraction)
        if att.ok:
            self._learn_contrast(att.sites, att.good, att.gradient, reset=True)
            self._config = att.sites.edge_config.copy()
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
        gray = to_gray(image, cfg.rgb)
        first: _Attempt | None = None
        if not self.lost:
            start = self._predict(1) if cfg.predict else self.cMo
            att = self._attempt(gray, start, cfg.me_passes, cfg.search_range, cfg.min_good_fraction)
            if att.ok:
                return self._accept(att, reinitialized=False)
            first = att
            self.failures += 1
            self.lost = True
        scaled_range = int(round(cfg.search_range * cfg.reinit_search_scale))
        best_fail = first
        for cand in self._reinit_candidates():
            att = self._attempt(
                gray, cand, cfg.reinit_passes, scaled_range, cfg.reinit_min_good_fraction
            )
            if att.ok:
                self.reinits += 1
                self.lost = False
                return self._accept(att, reinitialized=True)
            if best_fail is None or att.n_good > best_fail.n_good:
                best_fail = att
        self.lost_frames += 1
        assert best_fail is not None
        reason = first.reason if first is not None else best_fail.reason
        result = TrackResult(
            cMo=self.cMo.copy(),
            ok=False,
            n_good=best_fail.n_good,
            n_sites=best_fail.n_sites,
            residual_px=best_fail.residual_px,
            iterations=best_fail.iterations,
            reinitialized=False,
            reason=reason,
        )
        self.last_result = result
        return result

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
        a, b, ok = self._project_edges(cMo, edges)
        scale = 16.0
        for pa, pb in zip(a[ok], b[ok], strict=True):
            p1 = tuple(int(v) for v in np.round(np.clip(pa, -1e5, 1e5) * scale))
            p2 = tuple(int(v) for v in np.round(np.clip(pb, -1e5, 1e5) * scale))
            cv2.line(image, p1, p2, color, thickness, cv2.LINE_AA, shift=4)
        return image

    def last_sites(self) -> dict[str, np.ndarray] | None:
        """Sites of the last accepted frame (for debugging / overlays): ``uv``, ``normal``,
        ``edge``, ``found``, ``good``."""
        if self._last_sites is None:
            return None
        s = self._last_sites
        return {
            "uv": s.uv,
            "normal": s.normal,
            "edge": s.edge,
            "found": self._last_found,
            "good": self._last_good,
        }

    # ---------------------------------------------------------------- internals

    def _project_edges(self, cMo: np.ndarray, edges: np.ndarray):
        """Near-plane clipped projected ends of ``edges`` (m, 2) and a validity mask."""
        R, t = cMo[:3, :3], cMo[:3, 3]
        Pa = self.model.corners[edges[:, 0]] @ R.T + t
        Pb = self.model.corners[edges[:, 1]] @ R.T + t
        near = self.config.near_z
        za, zb = Pa[:, 2], Pb[:, 2]
        ok = (za > near) | (zb > near)
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.clip((near - za) / (zb - za), 0.0, 1.0)
        Pn = Pa + s[:, None] * (Pb - Pa)
        Pa = np.where((za < near)[:, None], Pn, Pa)
        Pb = np.where((zb < near)[:, None], Pn, Pb)
        z_a = np.maximum(Pa[:, 2:3], near)
        z_b = np.maximum(Pb[:, 2:3], near)
        a = Pa[:, :2] / z_a * [self.cam.fx, self.cam.fy] + [self.cam.cx, self.cam.cy]
        b = Pb[:, :2] / z_b * [self.cam.fx, self.cam.fy] + [self.cam.cx, self.cam.cy]
        return a, b, ok

    def _sample_sites(self, cMo: np.ndarray) -> _Sites:
        cfg = self.config
        model = self.model
        cos = model.face_cosines(cMo)
        thresh = np.where(
            self._face_visible,
            np.cos(np.deg2rad(cfg.face_angle_disappear_deg)),
            np.cos(np.deg2rad(cfg.face_angle_appear_deg)),
        )
        face_visible = cos > thresh
        fv = face_visible[model.edge_faces]
        edge_config = fv[:, 0].astype(np.int64) | (fv[:, 1].astype(np.int64) << 1)
        sampled = edge_config != 0
        if cfg.thin_face_px > 0:
            thin = face_visible & (self._face_thickness(cMo) < cfg.thin_face_px)
            # An edge between two visible faces, one of them thin, lies within a few pixels of
            # the thin face's silhouette: ambiguous, not sampled (the silhouette is).
            ft = thin[model.edge_faces]
            sampled &= ~((edge_config == 3) & (ft[:, 0] | ft[:, 1]))
        vis_idx = np.flatnonzero(sampled)
        a, b, ok = self._project_edges(cMo, model.edges[vis_idx])
        m = cfg.image_margin
        lo = (m, m)
        hi = (self.cam.width - 1 - m, self.cam.height - 1 - m)
        ca, cb, inside = clip_segments(a, b, lo, hi)
        keep = ok & inside
        # Keep the original orientation a->b (clipping preserves it).
        uv, normal, seg = sample_segments(ca[keep], cb[keep], cfg.sample_step, cfg.end_margin)
        edge = vis_idx[keep][seg]
        # Silhouette edges (one adjacent face visible) whose hidden face F is nearly visible:
        # the silhouette may in fact be F's opposite edge (if F is turning into view), so the
        # VVS uses whichever of the two lines is outermost -- continuous across F's appearance.
        alt = np.full(len(edge), -1, dtype=np.int64)
        outward = np.zeros_like(normal)
        if cfg.silhouette_lookahead_deg > 0 and len(edge):
            conf = edge_config[edge]
            sil = (conf == 1) | (conf == 2)
            hidden_side = np.where(conf == 1, 1, 0)
            hidden = model.edge_faces[edge, hidden_side]
            visible = model.edge_faces[edge, 1 - hidden_side]
            near = cos[hidden] > -np.sin(np.deg2rad(cfg.silhouette_lookahead_deg))
            use = sil & near
            if np.any(use):
                alt[use] = model.edge_opposite[edge[use], hidden_side[use]]
                R, t = cMo[:3, :3], cMo[:3, 3]
                cv = model.face_centers[visible[use]] @ R.T + t
                cv_uv = self.cam.project(cv)
                side = np.sign(np.einsum("ij,ij->i", normal[use], uv[use] - cv_uv))
                outward[use] = side[:, None] * normal[use]
        return _Sites(uv, normal, edge, face_visible, edge_config, alt, outward)

    def _face_thickness(self, cMo: np.ndarray) -> np.ndarray:
        """Projected width (px) of each face: area / longest side (inf if behind the camera)."""
        R, t = cMo[:3, :3], cMo[:3, 3]
        P = self.model.corners @ R.T + t
        if np.any(P[:, 2] <= self.config.near_z):
            return np.full(len(self.model.faces), np.inf)
        uv = P[:, :2] / P[:, 2:3] * [self.cam.fx, self.cam.fy]
        q = uv[self.model.faces]  # (6, 4, 2)
        qn = np.roll(q, -1, axis=1)
        area = 0.5 * np.abs(np.sum(q[..., 0] * qn[..., 1] - qn[..., 0] * q[..., 1], axis=1))
        longest = np.max(np.linalg.norm(qn - q, axis=2), axis=1)
        return area / np.maximum(longest, 1e-12)

    def _search(self, gray: np.ndarray, sites: _Sites, search_range: int):
        """Moving-edge search of all sites; returns (SearchResult, sign-known mask)."""
        cfg = self.config
        pad = search_range + cfg.sobel_ksize // 2 + 3
        H, W = gray.shape
        x0 = max(int(np.floor(sites.uv[:, 0].min())) - pad, 0)
        y0 = max(int(np.floor(sites.uv[:, 1].min())) - pad, 0)
        x1 = min(int(np.ceil(sites.uv[:, 0].max())) + pad + 1, W)
        y1 = min(int(np.ceil(sites.uv[:, 1].max())) + pad + 1, H)
        patch = gradient_patch(gray, (x0, y0, x1, y1), cfg.sobel_ksize)
        # Edges whose visibility configuration changed since the contrast was learnt: either sign.
        same = sites.edge_config == self._config
        sign = np.where(same, self._sign, 0.0)[sites.edge]
        ref = np.where(same, self._ref, 0.0)[sites.edge]
        res = search_normals(
            patch,
            sites.uv,
            sites.normal,
            sign,
            ref,
            search_range,
            cfg.min_gradient,
            cfg.contrast_ratio,
            cfg.subpixel,
            (W, H),
            cfg.n_candidates,
        )
        return res, sign != 0.0

    def _associate(self, M: np.ndarray, g: _Geometry, jacobian: bool):
        """Point-to-line residuals at pose ``M``.

        For silhouette sites with an alternative line (``g.alt``), the outermost of the two
        lines along ``g.outward`` is the model line. Each site is then associated with its
        candidate edge point nearest to the model line. Returns (choice (n,), residual (n,),
        J (n, 6) or None)."""
        R, t = M[:3, :3], M[:3, 3]
        P1 = g.P1o @ R.T + t
        P2 = g.P2o @ R.T + t
        if g.has_alt is not None:
            A1 = g.A1o @ R.T + t
            A2 = g.A2o @ R.T + t
            l0 = _cross(P1[g.has_alt], P2[g.has_alt]) @ self.K_inv
            l1 = _cross(A1, A2) @ self.K_inv
            n0 = np.hypot(l0[:, 0], l0[:, 1])
            ref = g.uv_ref[g.has_alt]
            d0 = (l0[:, 0] * ref[:, 0] + l0[:, 1] * ref[:, 1] + l0[:, 2]) / n0
            p = ref - d0[:, None] * (l0[:, :2] / n0[:, None])  # reference point on line 0
            o = g.outward[g.has_alt]
            num = l1[:, 0] * p[:, 0] + l1[:, 1] * p[:, 1] + l1[:, 2]
            den = l1[:, 0] * o[:, 0] + l1[:, 1] * o[:, 1]
            with np.errstate(divide="ignore", invalid="ignore"):
                t1 = -num / den
            outer = np.isfinite(t1) & (t1 > 0.0)
            if np.any(outer):
                idx = np.flatnonzero(g.has_alt)[outer]
                P1 = P1.copy()
                P2 = P2.copy()
                P1[idx] = A1[outer]
                P2[idx] = A2[outer]
        q, qv = g.q, g.qv
        n = len(q)
        if q.shape[1] > 1:
            N = _cross(P1, P2) @ self.K_inv
            inv = 1.0 / np.maximum(np.hypot(N[:, 0], N[:, 1]), 1e-300)
            d = (N[:, None, 0] * q[..., 0] + N[:, None, 1] * q[..., 1] + N[:, None, 2]) * inv[
                :, None
            ]
            choice = np.argmin(np.where(qv, np.abs(d), np.inf), axis=1)
        else:
            choice = np.zeros(n, dtype=np.int64)
        r, J = point_to_line_interaction(P1, P2, q[np.arange(n), choice], self.K_inv, jacobian)
        return choice, r, J

    def _vvs(self, cMo: np.ndarray, g: _Geometry):
        """IRLS Gauss-Newton on the pose (virtual visual servoing), eq. 8.

        Each iteration re-associates each site with its candidate nearest to the current model
        line and re-weights with Tukey's biweight. Returns (cMo, iterations)."""
        cfg = self.config
        M = cMo.copy()
        iters = 0
        for _ in range(cfg.max_iterations):
            _, r, J = self._associate(M, g, True)
            w, _ = tukey_weights(r, cfg.min_sigma_px)
            JW = J * w[:, None]
            A = JW.T @ J
            b = JW.T @ r
            A[np.diag_indices(6)] += 1e-12 * (np.trace(A) + 1e-12)
            try:
                v = -cfg.gain * np.linalg.solve(A, b)
            except np.linalg.LinAlgError:
                break
            M = pin.exp6(-v).homogeneous @ M
            iters += 1
            if np.linalg.norm(v) < cfg.convergence_eps:
                break
        return M, iters

    def _attempt(
        self,
        gray: np.ndarray,
        start: np.ndarray,
        passes: int,
        search_range: int,
        min_good_fraction: float,
    ) -> _Attempt:
        """Moving-edge search(es) + VVS from ``start``, then the tests.

        Sites of edges whose contrast is not known yet (newly visible) are searched sign-agnostic
        and, when enough sites of known edges exist, left out of the pose estimation (like
        ViSP's new lines, they are initialised at the estimated pose and used from the next
        frame); they count neither in ``n_sites`` nor in ``n_good``."""
        cfg = self.config
        M = start.copy()
        iters = 0
        sites = None
        found = good = grad = None
        n_sites = n_good = 0
        residual = float("inf")
        for _ in range(max(1, passes)):
            sites = self._sample_sites(M)
            if len(sites.uv) == 0:
                return _Attempt(start, False, 0, 0, float("inf"), iters, "no visible site")
            res, known = self._search(gray, sites, search_range)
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
            fi = np.flatnonzero(found)
            geom = self._geometry(sites, fi, res)
            u = used[fi]
            M, it = self._vvs(M, geom.subset(u))
            iters += it
            # Final association / weights of all found sites at the estimated pose, with the
            # robust scale of the sites used in the estimation.
            choice, r, _ = self._associate(M, geom, False)
            _, sigma = tukey_weights(r[u], cfg.min_sigma_px)
            dev = np.abs(r - np.median(r[u])) / (TUKEY_C * sigma)
            w = np.where(dev < 1.0, (1.0 - dev * dev) ** 2, 0.0)
            grad = np.zeros(len(sites.uv))
            grad[fi] = res.gradient[fi, choice]
            good = np.zeros(len(sites.uv), dtype=bool)
            good[fi] = w > cfg.good_weight
            n_good = int(np.count_nonzero(good & known))
            wu, ru = w[u], r[u]
            residual = float(np.sqrt(np.sum(wu * ru * ru) / max(np.sum(wu), 1e-12)))
        reason = self._check(start, M, n_sites, n_good, residual, min_good_fraction)
        return _Attempt(
            M, reason == "", n_good, n_sites, residual, iters, reason, sites, found, good, grad
        )

    def _geometry(self, sites: _Sites, idx: np.ndarray, res) -> _Geometry:
        """VVS inputs for sites ``idx``."""
        corners = self.model.corners
        e = self.model.edges[sites.edge[idx]]
        alt = sites.alt[idx]
        has_alt = alt >= 0
        q = sites.uv[idx, None, :] + res.offset[idx, :, None] * sites.normal[idx, None]
        g = _Geometry(
            P1o=corners[e[:, 0]],
            P2o=corners[e[:, 1]],
            q=q,
            qv=res.valid[idx],
            uv_ref=sites.uv[idx],
            outward=sites.outward[idx],
        )
        if np.any(has_alt):
            ea = self.model.edges[alt[has_alt]]
            g.has_alt = has_alt
            g.A1o = corners[ea[:, 0]]
            g.A2o = corners[ea[:, 1]]
        return g

    def _check(self, start, M, n_sites, n_good, residual, min_good_fraction) -> str:
        cfg = self.config
        if not np.all(np.isfinite(M)):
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
        c = M[:3, 3]
        if c[2] <= cfg.near_z:
            return "object behind the camera"
        uv = self.cam.project(c)
        if not self.cam.in_image(uv):
            return "object centre out of the image"
        return ""

    def _accept(self, att: _Attempt, reinitialized: bool) -> TrackResult:
        self.cMo = att.cMo.copy()
        self._history.append((self.frames, self.cMo.copy()))
        sites = att.sites
        assert sites is not None and att.good is not None and att.gradient is not None
        changed = sites.edge_config != self._config
        self._learn_contrast(sites, att.good, att.gradient, reset=False, changed=changed)
        self._config = sites.edge_config.copy()
        self._face_visible = sites.face_visible.copy()
        self._last_sites, self._last_found, self._last_good = sites, att.found, att.good
        result = TrackResult(
            cMo=self.cMo.copy(),
            ok=True,
            n_good=att.n_good,
            n_sites=att.n_sites,
            residual_px=att.residual_px,
            iterations=att.iterations,
            reinitialized=reinitialized,
        )
        self.last_result = result
        return result

    def _learn_contrast(self, sites, mask, gradient, reset: bool, changed=None) -> None:
        """Per-edge contrast sign and mean magnitude from the sites in ``mask``."""
        n_edges = len(self.model.edges)
        e = sites.edge[mask]
        g = gradient[mask]
        count = np.bincount(e, minlength=n_edges)
        s = np.bincount(e, weights=g, minlength=n_edges)
        mag = np.bincount(e, weights=np.abs(g), minlength=n_edges)
        enough = count >= 2
        if reset:
            self._sign[:] = 0.0
            self._ref[:] = 0.0
        if changed is not None:
            self._sign[changed] = 0.0
            self._ref[changed] = 0.0
        unknown = enough & (self._sign == 0.0)
        self._sign[unknown] = np.sign(s[unknown])
        self._ref[enough] = mag[enough] / count[enough]
        # Edges no longer visible forget their contrast.
        self._sign[sites.edge_config == 0] = 0.0
        self._ref[sites.edge_config == 0] = 0.0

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
