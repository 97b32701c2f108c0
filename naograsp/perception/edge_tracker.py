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

Implementation: the arrays are small (a few dozen sites), so the cost is the number of numpy
calls, not arithmetic. Lines and the line-dependent parts of the interaction matrix are computed
once per model edge and gathered per site, per-corner / per-face work runs on Python floats, and
the moving-edge search works on raw integer Sobel sums; every such shortcut performs the same
IEEE operations as the straightforward formulation, so the results are bit-for-bit identical.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import cv2
import numpy as np
import pinocchio as pin

from naograsp.control.linalg import ErrState
from naograsp.perception.camera import CameraIntrinsics
from naograsp.perception.moving_edges import (
    clip_segments,
    gradient_of,
    sample_segments,
    search_normals,
    to_gray,
)

try:  # the gufunc behind np.linalg.solve, without its per-call checks (6x6 systems)
    from numpy.linalg._umath_linalg import solve1 as _gesv
except ImportError:  # pragma: no cover
    _gesv = None
_SOLVE_ERRORS = ErrState(invalid="raise", over="ignore", divide="ignore", under="ignore")

TUKEY_C = 4.6851
_ROT90 = np.array([-1.0, 1.0])  # (x, y) -> (-y, x) as (y, x) * _ROT90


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


_PERM1 = np.array([1, 2, 0])
_PERM2 = np.array([2, 0, 1])
_PERM12 = np.array([_PERM1, _PERM2])
# Per-edge D and N are kept with their components rotated 0, 2 and 1 times (in that order).
_ROTATION_ORDER = (0, 2, 1)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product along the last axis of broadcastable (..., 3) arrays (much faster than
    np.cross for small arrays; the same arithmetic per component)."""
    return a.take(_PERM1, axis=-1) * b.take(_PERM2, axis=-1) - a.take(_PERM2, axis=-1) * b.take(
        _PERM1, axis=-1
    )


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
    h = _line_gradient(l, norm, 1.0 / norm, uv, d) @ K_inv.T
    return d, _cross(h[:, None, :], np.stack((P2 - P1, N), axis=1)).reshape(len(d), 6)


def _line_gradient(l, norm, inv, uv, d) -> np.ndarray:
    """d(distance)/d(line) (n, 3) of the distances ``d`` of pixels ``uv`` to the lines ``l``
    (``norm = ||(l_0, l_1)||``, ``inv = 1 / norm``)."""
    g = np.empty((len(d), 3))
    nc = norm[:, None]
    g[:, :2] = (uv - d[:, None] * l[:, :2] / nc) / nc
    g[:, 2] = inv
    return g


def _median(x: np.ndarray):
    """``np.median`` of an array (the same value, bit for bit), without its overhead."""
    n = x.size
    if n == 0:
        return np.median(x)
    s = x.flatten()
    s.sort()
    if s[-1] != s[-1]:  # NaNs sort last
        return np.float64(np.nan)
    m = n // 2
    if n % 2:
        return s[m]
    return (s[m - 1] + s[m]) / 2.0


def _tukey_scale(residuals: np.ndarray, min_sigma: float):
    """Median, absolute deviations from it and robust scale (1.4826 MAD, floored at
    ``min_sigma``) of ``residuals``."""
    med = _median(residuals)
    dev = np.abs(residuals - med)
    return med, dev, max(1.4826 * float(_median(dev)), min_sigma)


def tukey_weights(residuals: np.ndarray, min_sigma: float, c: float = TUKEY_C):
    """Tukey biweight (ViSP vpRobust): scale = 1.4826 MAD, floored at ``min_sigma``.

    Returns ``(weights, sigma)``."""
    _, dev, sigma = _tukey_scale(residuals, min_sigma)
    u = np.fmin(dev / (c * sigma), 1.0)  # u >= 1 (or NaN): weight 0
    w = 1.0 - u * u
    return w * w, sigma


def _solve(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.linalg.solve(A, b)`` for a float64 square ``A`` and vector ``b`` (the same LAPACK
    call, error handling and result), with less overhead."""
    if _gesv is None:
        return np.linalg.solve(A, b)
    token = _SOLVE_ERRORS.enter()
    try:
        return _gesv(A, b, signature="dd->d")
    except FloatingPointError:
        raise np.linalg.LinAlgError("Singular matrix") from None
    finally:
        _SOLVE_ERRORS.exit(token)


def pose_distance(A: np.ndarray, B: np.ndarray) -> tuple[float, float]:
    """Translation (m) and rotation (deg) between two poses."""
    # (np.linalg.norm, np.trace and np.clip of a scalar, on the same operations)
    x = A[:3, 3] - B[:3, 3]
    dt = math.sqrt(x.dot(x))
    c = ((A[:3, :3] @ B[:3, :3].T).trace() - 1.0) / 2.0
    ang = float(np.rad2deg(np.arccos(max(min(c, 1.0), -1.0))))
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


class _Geometry:
    """Per-site inputs of the VVS: the site's model edge (``edge``) and alternative silhouette
    edge (``alt``, -1 if none), the candidate edge points ``q`` (n, C, 2) and their validity
    ``qv``, the sampled point and the outward direction."""

    __slots__ = (
        "edge",
        "alt",
        "q",
        "qv",
        "uv_ref",
        "outward",
        "alt_sites",
        "alt_e0",
        "alt_a0",
        "alt_ref",
        "alt_out",
        "qflat",
        "q0",
        "q1",
        "q0t",
        "q1t",
        "qxy",
        "qinvalid",
        "rows",
        "cols",
        "_work",
    )

    def __init__(self, edge, alt, q, qv, uv_ref, outward):
        self.edge = edge
        self.alt = alt
        self.q = q
        self.qv = qv
        self.uv_ref = uv_ref
        self.outward = outward
        alt_sites = (alt >= 0).nonzero()[0]
        if len(alt_sites):
            self.alt_sites = alt_sites
            self.alt_e0 = edge.take(alt_sites)
            self.alt_a0 = alt.take(alt_sites)
            self.alt_ref = uv_ref.take(alt_sites, axis=0).T  # (2, k)
            self.alt_out = outward.take(alt_sites, axis=0).T
        else:
            self.alt_sites = None
        n, C = q.shape[:2]
        self.qflat = q.reshape(-1, 2)
        self.rows = np.arange(n) * C
        # Site axis last (``EdgeTracker._associate``): the candidates' x and y (C, n), both
        # flattened as rows of qxy (2, C n) (with one candidate: the (2, n) points).
        self.q0 = q[..., 0] if C > 1 else None
        self.q1 = q[..., 1] if C > 1 else None
        if C > 1:
            qt = q.transpose(2, 1, 0)
            self.q0t = np.ascontiguousarray(qt[0])
            self.q1t = np.ascontiguousarray(qt[1])
            self.qxy = qt.reshape(2, C * n)
            self.qinvalid = np.ascontiguousarray(~qv.T)
        else:
            self.q0t = self.q1t = self.qinvalid = None
            self.qxy = np.ascontiguousarray(q[:, 0].T)
        self.cols = np.arange(n)
        self._work: _Work | None = None  # EdgeTracker._associate's buffers

    def subset(self, mask: np.ndarray) -> _Geometry:
        return _Geometry(
            self.edge[mask],
            self.alt[mask],
            self.q[mask],
            self.qv[mask],
            self.uv_ref[mask],
            self.outward[mask],
        )


class _Work:
    """Per-site buffers of ``EdgeTracker._associate`` for n sites with C candidates each (site
    axis last), and the views of them it uses (made once)."""

    __slots__ = ("ET", "l01", "EDN", "num", "tmp", "G", "G2", "P", "J", "J3")

    def __init__(self, n: int, C: int) -> None:
        ET = self.ET = np.empty((23, n))  # the per-edge table's columns of the sites' edges
        self.l01 = ET[0:2]
        self.EDN = ET[5:].reshape(2, 3, 3, n)[:, 1:]
        self.num = np.empty((C, n))
        self.tmp = np.empty((C, n))
        self.G = np.empty((3, n))
        self.G2 = self.G[0:2]
        self.P = np.empty((2, 2, 3, n))
        self.J = np.empty((n, 6))  # C order, as the VVS's products expect it
        self.J3 = self.J.T.reshape(2, 3, n)
        assert np.shares_memory(self.J3, self.J)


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


class _LazyGray:
    """Grey levels of an image, converted only over the rectangles the searches read (the
    conversion is per pixel, so a cut-out is exactly the cut-out of the full conversion)."""

    def __init__(self, image: np.ndarray, rgb: bool):
        self.image = image
        self.rgb = rgb
        self.shape = image.shape[:2]
        self._full = image if image.ndim == 2 and image.dtype == np.uint8 else None
        self._roi: tuple[int, int, int, int] | None = None
        self._sub: np.ndarray | None = None

    def crop(self, x0: int, y0: int, x1: int, y1: int) -> np.ndarray:
        if self._full is not None:
            return self._full[y0:y1, x0:x1]
        if self._roi is None:
            self._roi = (x0, y0, x1, y1)
            # (a contiguous copy of the cut-out converts faster than the strided view)
            self._sub = to_gray(np.ascontiguousarray(self.image[y0:y1, x0:x1]), self.rgb)
            return self._sub
        a0, b0, a1, b1 = self._roi
        if a0 <= x0 and b0 <= y0 and x1 <= a1 and y1 <= b1:
            return self._sub[y0 - b0 : y1 - b0, x0 - a0 : x1 - a0]
        self._full = to_gray(self.image, self.rgb)  # several regions: convert it all once
        return self._full[y0:y1, x0:x1]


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
        self._thresholds: tuple = (None, None, None)  # (_face_visible, cosines, thresholds)
        self._last_sites: _Sites | None = None
        self._last_found: np.ndarray | None = None
        self._last_good: np.ndarray | None = None
        # Per-frame constants.
        self._f2 = np.array([intrinsics.fx, intrinsics.fy], dtype=float)
        self._c2 = np.array([intrinsics.cx, intrinsics.cy], dtype=float)
        self._frame_points = np.concatenate([model.corners, model.face_centers, model.normals])
        self._e0 = model.edges[:, 0].copy()
        self._e1 = model.edges[:, 1].copy()
        self._e0_list = self._e0.tolist()
        self._e1_list = self._e1.tolist()
        self._faces_list = model.faces.tolist()
        self._edge_faces_list = model.edge_faces.tolist()
        self._fxy_cxy = tuple(
            float(x) for x in (intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy)
        )
        # Camera-frame corners (flattened) followed by a 1, and the gather indices giving the
        # factors of DN = X0 * X1 - X2 * X3 (see ``_associate``): for rotation k of the
        # components (c -> c + k), D = P2 - P1 as P2 * 1 - P1 * 1 and N = P1 x P2.
        n_corners = len(model.corners)
        self._corner_buf = np.ones(3 * n_corners + 1)
        self._corner_view = self._corner_buf[:-1].reshape(-1, 3)  # (a view)
        one = 3 * n_corners
        c3 = np.arange(3)
        idx = np.empty((4, n_edges, 2, 3, 3), dtype=np.int64)
        for slot, k in enumerate(_ROTATION_ORDER):
            rot = [(c3 + k + j) % 3 for j in range(3)]  # components rotated k, k+1, k+2 times
            a = [3 * model.edges[:, 0, None] + r_ for r_ in rot]
            b = [3 * model.edges[:, 1, None] + r_ for r_ in rot]
            idx[0, :, 0, slot], idx[1, :, 0, slot] = b[0], one
            idx[2, :, 0, slot], idx[3, :, 0, slot] = a[0], one
            idx[0, :, 1, slot], idx[1, :, 1, slot] = a[1], b[2]
            idx[2, :, 1, slot], idx[3, :, 1, slot] = a[2], b[1]
        self._dn_index = idx
        self._rotations = np.array([(c3 + k) % 3 for k in _ROTATION_ORDER])  # (slot, xyz)
        # ``_associate``'s per-edge buffers, edge axis last: the gathered factors X0..X3 of DN
        # (from ``_dn_index_t``), and the table TT (23, edges) of the line l (3 rows), 1 / norm,
        # norm and DN (18 rows, as (D/N, rotation slot, xyz)), those four as views of it; then
        # the unclamped norm and a temporary.
        self._dn_index_t = np.ascontiguousarray(idx.transpose(0, 2, 3, 4, 1))
        self._K_inv_t = self.K_inv.T
        gathered = np.empty(self._dn_index_t.shape)
        table = np.empty((23, n_edges))
        dn = table[5:].reshape(2, 3, 3, n_edges)
        assert np.shares_memory(dn, table)
        self._dn_gather = gathered
        # Per-site buffers by (sites, candidates): at most two geometries are in use at once
        # (an attempt's sites and the subset its VVS runs on), and they differ in size.
        self._works: dict[tuple[int, int], _Work] = {}
        self._edge_work = (
            *gathered,
            dn,
            table,
            table[0:3],
            np.empty(n_edges),
            table[4],
            table[3],
            np.empty(dn.shape),
        )
        self._faces_next = np.roll(model.faces, -1, axis=1)
        self._constants_key: tuple | None = None
        self._constants_val: tuple[float, float, float] = (0.0, 0.0, 0.0)
        # Per visible-face set (bit f = face f visible): each edge's visibility configuration
        # and, for silhouette edges, the hidden / visible adjacent faces and the hidden face's
        # opposite edge.
        n_faces = len(model.faces)
        self._pow2 = 1 << np.arange(n_faces, dtype=np.int64)
        rows = np.arange(n_edges)
        self._edge_config_table = []
        self._edge_config_list = []
        self._sampled_edges = []
        self._visible_faces_list = []
        self._visible_face_corners = []
        self._silhouette_table = []
        for mask in range(1 << n_faces):
            vis = ((mask >> np.arange(n_faces)) & 1).astype(bool)
            fv = vis[model.edge_faces]
            conf = fv[:, 0].astype(np.int64) | (fv[:, 1].astype(np.int64) << 1)
            hidden_side = np.where(conf == 1, 1, 0)
            self._edge_config_table.append(conf)
            self._edge_config_list.append(conf.tolist())
            self._sampled_edges.append(np.flatnonzero(conf).tolist())
            self._visible_faces_list.append(np.flatnonzero(vis).tolist())
            self._visible_face_corners.append(
                [(f, tuple(self._faces_list[f])) for f in np.flatnonzero(vis).tolist()]
            )
            self._silhouette_table.append(
                (
                    (conf == 1) | (conf == 2),
                    model.edge_faces[rows, hidden_side],
                    model.edge_faces[rows, 1 - hidden_side],
                    model.edge_opposite[rows, hidden_side],
                )
            )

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
        gray = _LazyGray(image, cfg.rgb)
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
        gray = _LazyGray(image, cfg.rgb)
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
        a = Pa[:, :2] / z_a * self._f2 + self._c2
        b = Pb[:, :2] / z_b * self._f2 + self._c2
        return a, b, ok

    def _constants(self) -> tuple[float, float, float]:
        """Cosine thresholds of the face (dis)appearance and of the silhouette look-ahead."""
        cfg = self.config
        key = (
            cfg.face_angle_disappear_deg,
            cfg.face_angle_appear_deg,
            cfg.silhouette_lookahead_deg,
        )
        if key != self._constants_key:
            self._constants_key = key
            self._constants_val = (
                np.cos(np.deg2rad(cfg.face_angle_disappear_deg)),
                np.cos(np.deg2rad(cfg.face_angle_appear_deg)),
                -np.sin(np.deg2rad(cfg.silhouette_lookahead_deg)),
            )
        return self._constants_val

    def _sample_sites(self, cMo: np.ndarray) -> _Sites:
        cfg = self.config
        model = self.model
        cos_disappear, cos_appear, cos_lookahead = self._constants()
        R, t = cMo[:3, :3], cMo[:3, 3]
        # Corners, face centres and face normals in the camera frame (one product).
        Y = self._frame_points @ R.T
        Y[:14] += t
        Pc = Y[:8]
        centers = Y[8:14]
        normals = Y[14:]
        dist = np.sqrt(np.add.reduce(centers * centers, axis=1))  # = np.linalg.norm(axis=1)
        cos = -np.einsum("ij,ij->i", normals, centers) / np.maximum(dist, 1e-12)
        # (the thresholds depend on the faces visible at the last accepted pose: made once each)
        fv = self._face_visible
        cache = self._thresholds
        if cache[0] is not fv or cache[1] != (cos_disappear, cos_appear):
            cache = self._thresholds = (
                fv,
                (cos_disappear, cos_appear),
                np.where(fv, cos_disappear, cos_appear),
            )
        face_visible = cos > cache[2]
        vis_mask = int(face_visible @ self._pow2)
        edge_config = self._edge_config_table[vis_mask].copy()
        sites = None
        P = Pc.tolist()
        near = cfg.near_z
        if all(p[2] > near for p in P):
            sites = self._sample_sites_in_front(P, vis_mask)
        if sites is None:
            uv, normal, edge = self._sample_sites_general(cMo, Pc, face_visible, edge_config)
        else:
            uv, normal, edge = sites
        # Silhouette edges (one adjacent face visible) whose hidden face F is nearly visible:
        # the silhouette may in fact be F's opposite edge (if F is turning into view), so the
        # VVS uses whichever of the two lines is outermost -- continuous across F's appearance.
        alt = np.empty(len(edge), dtype=np.int64)
        alt.fill(-1)
        outward = np.zeros(normal.shape)
        if cfg.silhouette_lookahead_deg > 0 and len(edge):
            sil, hidden, visible, opposite = self._silhouette_table[vis_mask]
            use_edge = sil & (cos[hidden] > cos_lookahead)
            if use_edge.any():
                use = use_edge[edge]
                if use.any():
                    eu = edge[use]
                    alt[use] = opposite[eu]
                    # (per-site product, as the rows of a 1-row product can differ)
                    cv = model.face_centers[visible[eu]] @ R.T + t
                    cv_uv = self.cam.project(cv)
                    nu = normal[use]
                    side = np.sign(np.einsum("ij,ij->i", nu, uv[use] - cv_uv))
                    outward[use] = side[:, None] * nu
        return _Sites(uv, normal, edge, face_visible, edge_config, alt, outward)

    def _sample_sites_in_front(self, P: list, vis_mask: int):
        """Sites of the sampled edges when every corner is in front of the near plane and every
        projected sampled edge inside the image (else None: ``_sample_sites_general``).

        The few corners / faces / edges are handled on Python floats: the same IEEE operations
        as the element-wise numpy ones of ``_sample_sites_general``, ``clip_segments`` and
        ``sample_segments`` (so the same sites, bit for bit), without the per-call overhead."""
        cfg = self.config
        fx, fy, cx, cy = self._fxy_cxy
        uvf = [(p[0] / p[2] * fx, p[1] / p[2] * fy) for p in P]
        edges = self._sampled_edges[vis_mask]
        if cfg.thin_face_px > 0:
            thin = self._thin_faces(uvf, vis_mask, cfg.thin_face_px)
            if thin:
                # An edge between two visible faces, one of them thin, lies within a few pixels
                # of the thin face's silhouette: ambiguous, not sampled (the silhouette is).
                ef = self._edge_faces_list
                edges = [
                    e
                    for e in edges
                    if not (ef[e][0] in thin or ef[e][1] in thin)
                    or self._edge_config_list[vis_mask][e] != 3
                ]
        m = cfg.image_margin
        hx = self.cam.width - 1 - m
        hy = self.cam.height - 1 - m
        uvc = [(x + cx, y + cy) for x, y in uvf]  # (the same sums as per edge end)
        E0, E1 = self._e0_list, self._e1_list
        ca, d = [], []
        for e in edges:
            ax, ay = a = uvc[E0[e]]
            bx, by = uvc[E1[e]]
            if not (m <= ax <= hx and m <= ay <= hy and m <= bx <= hx and m <= by <= hy):
                return None  # clipped: general path
            # Clipping (t0 = 0, t1 = 1) gives cb = a + (b - a); sampling uses cb - a.
            ca.append(a)
            d.append((ax + (bx - ax) - ax, ay + (by - ay) - ay))
        if not edges:
            return None
        step, margin = cfg.sample_step, cfg.end_margin
        dd = np.array(d)
        lengths = np.hypot(dd[:, 0], dd[:, 1]).tolist()
        tab, counts, total = [], [], 0
        for (ax, ay), (dx, dy), length in zip(ca, d, lengths, strict=True):
            usable = length - 2.0 * margin
            count = math.floor(usable / step) + 1 if usable >= 0.0 else 0
            if length < 1e-9:
                count = 0
            start = margin + 0.5 * (usable - (count - 1) * step)
            div = max(length, 1e-12)
            tab.append((ax, ay, dx / div, dy / div, start, total))
            counts.append(count)
            total += count
        if total == 0:
            return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, dtype=np.int64)
        seg = np.arange(len(edges)).repeat(counts)
        ts = np.array(tab)[seg]
        s = ts[:, 4] + (np.arange(total) - ts[:, 5]) * step
        ds = ts[:, 2:4]
        uv = ts[:, :2] + s[:, None] * ds
        normal = ds[:, ::-1] * _ROT90
        return uv, normal, np.array(edges)[seg]

    def _thin_faces(self, uvf: list, vis_mask: int, thin_px: float) -> set:
        """Visible faces whose projected width (area / longest side, px) is below ``thin_px``
        (``_face_thickness`` on Python floats: the shoelace sum from 0 in corner order, the four
        side lengths, NaN if any side is NaN; unrolled)."""
        thin = set()
        sqrt = math.sqrt
        for f, (c0, c1, c2, c3) in self._visible_face_corners[vis_mask]:
            x0, y0 = uvf[c0]
            x1, y1 = uvf[c1]
            x2, y2 = uvf[c2]
            x3, y3 = uvf[c3]
            area = 0.0
            area += x0 * y1 - x1 * y0
            area += x1 * y2 - x2 * y1
            area += x2 * y3 - x3 * y2
            area += x3 * y0 - x0 * y3
            dx = x1 - x0
            dy = y1 - y0
            s0 = sqrt(dx * dx + dy * dy)
            dx = x2 - x1
            dy = y2 - y1
            s1 = sqrt(dx * dx + dy * dy)
            dx = x3 - x2
            dy = y3 - y2
            s2 = sqrt(dx * dx + dy * dy)
            dx = x0 - x3
            dy = y0 - y3
            s3 = sqrt(dx * dx + dy * dy)
            if s0 != s0 or s1 != s1 or s2 != s2 or s3 != s3:
                longest = math.nan
            else:
                longest = max(s0, s1, s2, s3)
            if 0.5 * abs(area) / max(longest, 1e-12) < thin_px:
                thin.add(f)
        return thin

    def _face_thickness(self, uvf: np.ndarray | None) -> np.ndarray:
        """Projected width (px) of each face: area / longest side (inf if behind the camera).

        ``uvf``: the corners' (x/z fx, y/z fy), None if a corner is behind the near plane."""
        if uvf is None:
            return np.full(len(self.model.faces), np.inf)
        q = uvf[self.model.faces]  # (6, 4, 2)
        qn = uvf[self._faces_next]
        area = 0.5 * np.abs(np.sum(q[..., 0] * qn[..., 1] - qn[..., 0] * q[..., 1], axis=1))
        longest = np.max(np.linalg.norm(qn - q, axis=2), axis=1)
        return area / np.maximum(longest, 1e-12)

    def _sample_sites_general(self, cMo, Pc, face_visible, edge_config):
        cfg = self.config
        model = self.model
        sampled = edge_config != 0
        in_front = bool((Pc[:, 2] > cfg.near_z).all())
        uvf = Pc[:, :2] / Pc[:, 2:3] * self._f2 if in_front else None
        if cfg.thin_face_px > 0:
            thin = face_visible & (self._face_thickness(uvf) < cfg.thin_face_px)
            if thin.any():
                ft = thin[model.edge_faces]
                sampled &= ~((edge_config == 3) & (ft[:, 0] | ft[:, 1]))
        vis_idx = np.flatnonzero(sampled)
        if in_front:
            uv_corners = uvf + self._c2
            a = uv_corners[self._e0[vis_idx]]
            b = uv_corners[self._e1[vis_idx]]
            ok = np.ones(len(vis_idx), dtype=bool)
        else:
            a, b, ok = self._project_edges(cMo, model.edges[vis_idx])
        m = cfg.image_margin
        lo = np.array([m, m])
        hi = np.array([self.cam.width - 1 - m, self.cam.height - 1 - m])
        ca, cb, inside = clip_segments(a, b, lo, hi)
        keep = ok & inside
        # Keep the original orientation a->b (clipping preserves it).
        uv, normal, seg = sample_segments(ca[keep], cb[keep], cfg.sample_step, cfg.end_margin)
        return uv, normal, vis_idx[keep][seg]

    def _search(self, gray: _LazyGray, sites: _Sites, search_range: int):
        """Moving-edge search of all sites; returns (SearchResult, sign-known mask)."""
        cfg = self.config
        pad = search_range + cfg.sobel_ksize // 2 + 3
        H, W = gray.shape
        lo = sites.uv.min(axis=0)
        hi = sites.uv.max(axis=0)
        x0 = max(math.floor(lo[0]) - pad, 0)
        y0 = max(math.floor(lo[1]) - pad, 0)
        x1 = min(math.ceil(hi[0]) + pad + 1, W)
        y1 = min(math.ceil(hi[1]) + pad + 1, H)
        patch = gradient_of(gray.crop(x0, y0, x1, y1), x0, y0, cfg.sobel_ksize, raw=True)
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
        """Point-to-line residuals at pose ``M``: ``_associate_reference``'s answers, bit for
        bit, with fewer and cheaper numpy calls.

        The per-edge table (line, 1 / norm, norm, DN) and the per-site arrays are kept with the
        site (edge) axis last, so that the per-site factors broadcast along rows instead of
        columns, and are written into buffers made once (per tracker, per geometry). The same
        elementwise operations run in the same order; the matrix products are the same BLAS
        products on transposed operands (``K_inv^T N^T = (N K_inv)^T`` and
        ``K_inv G^T = (G K_inv^T)^T``, equal bit for bit: ``tests/test_edge_tracker.py``), and
        ``J`` is written into a C-ordered (n, 6) array as before. The rare case of a single
        silhouette site with an alternative line (a 13th line) goes to the reference."""
        hs = g.alt_sites
        if hs is not None and len(hs) == 1:
            return self._associate_reference(M, g, jacobian)
        np.add(self.model.corners @ M[:3, :3].T, M[:3, 3], out=self._corner_view)
        X0, X1, X2, X3, DN, TT, lT, hyp, norm, inv, tmp = self._edge_work
        self._corner_buf.take(self._dn_index_t, out=self._dn_gather, mode="clip")
        np.multiply(X0, X1, out=DN)
        np.multiply(X2, X3, out=tmp)
        np.subtract(DN, tmp, out=DN)
        np.matmul(self._K_inv_t, DN[1, 0], out=lT)
        np.hypot(lT[0], lT[1], out=hyp)
        np.maximum(hyp, 1e-300, out=norm)
        np.divide(1.0, norm, out=inv)
        ee = g.edge
        if hs is not None:
            e0 = g.alt_e0
            a0 = g.alt_a0
            l0 = lT.take(e0, axis=1)
            l1 = lT.take(a0, axis=1)
            n0 = hyp.take(e0)
            ref = g.alt_ref
            d0 = (l0[0] * ref[0] + l0[1] * ref[1] + l0[2]) / n0
            p = ref - d0 * (l0[:2] / n0)  # reference point on line 0
            o = g.alt_out
            num = l1[0] * p[0] + l1[1] * p[1] + l1[2]
            den = l1[0] * o[0] + l1[1] * o[1]
            with np.errstate(divide="ignore", invalid="ignore"):
                t1 = -num / den
            outer = np.isfinite(t1) & (t1 > 0.0)
            if outer.any():
                ee = ee.copy()
                ee[hs[outer]] = a0[outer]
        w = g._work
        if w is None:  # per-site buffers, shared by the geometries with as many sites
            key = g.q.shape[:2]
            w = g._work = self._works.get(key) or self._works.setdefault(key, _Work(*key))
        ET = TT.take(ee, axis=1, out=w.ET, mode="clip")
        ns = ET[4]
        if g.q0t is not None:
            num, d = w.num, w.tmp
            np.multiply(ET[0], g.q0t, out=num)
            np.multiply(ET[1], g.q1t, out=d)
            np.add(num, d, out=num)
            np.add(num, ET[2], out=num)
            np.multiply(num, ET[3], out=d)
            np.absolute(d, out=d)
            np.copyto(d, np.inf, where=g.qinvalid)
            choice = d.argmin(axis=0)
            flat = choice * len(ee)
            flat += g.cols
            r = num.take(flat) / ns
            uv = g.qxy.take(flat, axis=1)
        else:
            choice = np.zeros(len(ee), dtype=np.int64)
            uv = g.qxy
            r = (ET[0] * uv[0] + ET[1] * uv[1] + ET[2]) / ns
        if not jacobian:
            return choice, r, None
        G, G2 = w.G, w.G2
        np.multiply(r, w.l01, out=G2)
        np.divide(G2, ns, out=G2)
        np.subtract(uv, G2, out=G2)
        np.divide(G2, ns, out=G2)
        np.copyto(G[2], ET[3])
        h = self.K_inv @ G  # = (_line_gradient(...) @ K_inv.T)^T
        # J = (h x D, h x N) = h' * (D'', N'') - h'' * (D', N') (' = components rotated once):
        # one product of (h', h'') with ((D'', D'), (N'', N')).
        P = w.P
        np.multiply(h.take(_PERM12, axis=0), w.EDN, out=P)
        np.subtract(P[:, 0], P[:, 1], out=w.J3)
        return choice, r, w.J

    def _associate_reference(self, M: np.ndarray, g: _Geometry, jacobian: bool):
        """Point-to-line residuals at pose ``M``.

        For silhouette sites with an alternative line (``g.alt``), the outermost of the two
        lines along ``g.outward`` is the model line. Each site is then associated with its
        candidate edge point nearest to the model line. Returns (choice (n,), residual (n,),
        J (n, 6) or None).

        The lines (and the pieces of the interaction matrix that depend only on the line) are
        computed once per model edge and gathered per site."""
        R, t = M[:3, :3], M[:3, 3]
        # Per edge (ends P1, P2): D = P2 - P1 and N = P1 x P2, each also with its components
        # rotated twice and once (for the cross products of the interaction matrix), from one
        # gather of the corners: DN (edges, D/N, rotations 0/2/1, xyz).
        buf = self._corner_buf
        np.add(self.model.corners @ R.T, t, out=self._corner_view)
        X = buf[self._dn_index]
        DN = X[0] * X[1] - X[2] * X[3]
        l = DN[:, 1, 0] @ self.K_inv
        hyp = np.hypot(l[:, 0], l[:, 1])
        norm = np.maximum(hyp, 1e-300)
        inv = 1.0 / norm
        ee = g.edge
        extra = None
        if g.alt_sites is not None:
            hs = g.alt_sites
            e0 = ee[hs]
            a0 = g.alt[hs]
            l0 = l[e0]
            if len(hs) == 1:
                # numpy's product of a single row by R^T can differ in the last bit from the
                # same row of a larger product: the alternative line from its own product
                # (as computed per site).
                corners = self.model.corners
                A1 = corners[self._e0[a0]] @ R.T + t
                A2 = corners[self._e1[a0]] @ R.T + t
                Na = _cross(A1, A2)
                l1 = Na @ self.K_inv
                extra = (A1, A2, Na, l1)
            else:
                l1 = l[a0]
            n0 = hyp[e0]
            ref = g.uv_ref[hs]
            d0 = (l0[:, 0] * ref[:, 0] + l0[:, 1] * ref[:, 1] + l0[:, 2]) / n0
            p = ref - d0[:, None] * (l0[:, :2] / n0[:, None])  # reference point on line 0
            o = g.outward[hs]
            num = l1[:, 0] * p[:, 0] + l1[:, 1] * p[:, 1] + l1[:, 2]
            den = l1[:, 0] * o[:, 0] + l1[:, 1] * o[:, 1]
            with np.errstate(divide="ignore", invalid="ignore"):
                t1 = -num / den
            outer = np.isfinite(t1) & (t1 > 0.0)
            if outer.any():
                ee = ee.copy()
                if extra is None:
                    ee[hs[outer]] = a0[outer]
                else:  # a 13th "edge": the alternative line of the single site
                    A1, A2, Na, l1 = extra
                    Da = A2 - A1
                    ha = np.hypot(l1[:, 0], l1[:, 1])
                    l = np.concatenate((l, l1))
                    norm = np.concatenate((norm, np.maximum(ha, 1e-300)))
                    inv = 1.0 / norm
                    if jacobian:
                        rot = self._rotations
                        dn = np.stack((Da[:, rot], Na[:, rot]), axis=1)  # (1, 2, 3, 3)
                        DN = np.concatenate((DN, dn))
                    ee[hs] = len(l) - 1
        # Per edge: line (3), 1 / norm, norm (and DN); one gather per site.
        n = len(ee)
        if jacobian:
            E = np.concatenate((l, inv[:, None], norm[:, None], DN.reshape(-1, 18)), axis=1)[ee]
        else:
            E = np.concatenate((l, inv[:, None], norm[:, None]), axis=1)[ee]
        ns = E[:, 4]
        if g.q0 is not None:
            num = E[:, 0:1] * g.q0 + E[:, 1:2] * g.q1 + E[:, 2:3]
            d = num * E[:, 3:4]
            choice = np.where(g.qv, np.abs(d), np.inf).argmin(axis=1)
            flat = g.rows + choice
            uv = g.qflat[flat]
            r = num.ravel()[flat] / ns
        else:
            choice = np.zeros(n, dtype=np.int64)
            uv = g.q[:, 0]
            r = (E[:, 0] * uv[:, 0] + E[:, 1] * uv[:, 1] + E[:, 2]) / ns
        if not jacobian:
            return choice, r, None
        nc = ns[:, None]
        G = np.concatenate(((uv - r[:, None] * E[:, :2] / nc) / nc, E[:, 3:4]), axis=1)
        h = G @ self.K_inv.T  # = _line_gradient(...) @ K_inv.T
        # J = (h x D, h x N) = h' * (D'', N'') - h'' * (D', N') (' = components rotated once):
        # one product of (h', h'') with ((D'', D'), (N'', N')).
        P = h.take(_PERM12, axis=1)[:, None] * E[:, 5:].reshape(n, 2, 3, 3)[:, :, 1:]
        return choice, r, (P[:, :, 0] - P[:, :, 1]).reshape(n, 6)

    def _vvs(self, cMo: np.ndarray, g: _Geometry):
        """IRLS Gauss-Newton on the pose (virtual visual servoing), eq. 8.

        Each iteration re-associates each site with its candidate nearest to the current model
        line and re-weights with Tukey's biweight. Returns (cMo, iterations)."""
        cfg = self.config
        gain, eps, min_sigma = cfg.gain, cfg.convergence_eps, cfg.min_sigma_px
        M = cMo.copy()
        iters = 0
        JW = np.empty((len(g.edge), 6))
        for _ in range(cfg.max_iterations):
            _, r, J = self._associate(M, g, True)
            # Tukey weights (``tukey_weights``, inlined; in place: the same operations).
            med = _median(r)
            u = r - med
            np.absolute(u, out=u)
            u /= TUKEY_C * max(1.4826 * float(_median(u)), min_sigma)
            np.fmin(u, 1.0, out=u)
            u *= u
            w = np.subtract(1.0, u, out=u)
            w *= w
            np.multiply(J, w[:, None], out=JW)
            A = JW.T @ J
            b = JW.T @ r
            diag = A.ravel()[::7]
            diag += 1e-12 * (A.trace() + 1e-12)
            try:
                x = _solve(A, b)
            except np.linalg.LinAlgError:
                break
            # Camera twist v = -gain x; cMo <- exp(v)^-1 cMo = exp(-v) cMo.
            mv = x if gain == 1.0 else gain * x  # -v, exactly
            M = pin.exp6(mv).homogeneous @ M
            iters += 1
            if math.sqrt(mv.dot(mv)) < eps:  # = np.linalg.norm(v)
                break
        return M, iters

    def _attempt(
        self,
        gray: _LazyGray,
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
            fi = found.nonzero()[0]
            geom = self._geometry(sites, fi, res)
            u = used[fi]
            all_used = bool(u.all())
            M, it = self._vvs(M, geom if all_used else geom.subset(u))
            iters += it
            # Final association / weights of all found sites at the estimated pose, with the
            # robust scale of the sites used in the estimation.
            choice, r, _ = self._associate(M, geom, False)
            ru = r if all_used else r[u]
            med, _, sigma = _tukey_scale(ru, cfg.min_sigma_px)
            dev = np.abs(r - med) / (TUKEY_C * sigma)
            w = np.where(dev < 1.0, (1.0 - dev * dev) ** 2, 0.0)
            grad = np.zeros(len(sites.uv))
            grad[fi] = res.gradient[fi, choice]
            good = np.zeros(len(sites.uv), dtype=bool)
            good[fi] = w > cfg.good_weight
            n_good = int(np.count_nonzero(good & known))
            wu = w if all_used else w[u]
            residual = math.sqrt((wu * ru * ru).sum() / max(wu.sum(), 1e-12))
        reason = self._check(start, M, n_sites, n_good, residual, min_good_fraction)
        return _Attempt(
            M, reason == "", n_good, n_sites, residual, iters, reason, sites, found, good, grad
        )

    def _geometry(self, sites: _Sites, idx: np.ndarray, res) -> _Geometry:
        """VVS inputs for sites ``idx``."""
        uv = sites.uv.take(idx, axis=0)
        q = (
            uv[:, None, :]
            + res.offset.take(idx, axis=0)[:, :, None] * sites.normal.take(idx, axis=0)[:, None]
        )
        return _Geometry(
            sites.edge.take(idx),
            sites.alt.take(idx),
            q,
            res.valid.take(idx, axis=0),
            uv,
            sites.outward.take(idx, axis=0),
        )

    def _check(self, start, M, n_sites, n_good, residual, min_good_fraction) -> str:
        cfg = self.config
        if not np.isfinite(M).all():
            return "non-finite pose"
        if n_good < cfg.min_good_sites:
            return f"too few good sites ({n_good})"
        if n_good < min_good_fraction * n_sites:
            return f"good fraction {n_good / n_sites:.2f} < {min_good_fraction:.2f}"
        if residual > cfg.max_residual_px:
            return f"residual {residual:.2f} px > {cfg.max_residual_px:.2f}"
        # pose_distance(M, start), on the same operations with less overhead
        x = M[:3, 3] - start[:3, 3]
        dt = math.sqrt(x.dot(x))
        c = ((M[:3, :3] @ start[:3, :3].T).trace() - 1.0) / 2.0
        dr = float(np.rad2deg(np.arccos(max(min(c, 1.0), -1.0))))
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
