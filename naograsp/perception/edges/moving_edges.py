"""Moving edges (after ViSP's vpMe / vpMeSite), vectorised over all sites of a frame, and the
per-edge contrast they are tested against.

Paper 001, section III-B (Comport / Marchand's model-based tracking): a *site* is a point on a
projected model edge with the edge's unit normal in the image (``edges.sites``). Tracking a
site means searching along that normal, within +-``search_range`` px, for the strongest
intensity gradients along the normal whose sign matches the one remembered for the edge
(ViSP's contrast test: a dark-to-light edge must stay dark-to-light), optionally also requiring
the gradient magnitude to stay within a ratio of the remembered one (ViSP's mu1 / mu2). The
search is one gather over an (2 * search_range + 1, n_sites) grid of bilinear samples of Sobel
gradients, with a parabolic sub-pixel refinement of the chosen peaks.

The search may run on the raw (integer) Sobel sums of ``gradient_patch(..., raw=True)``: the
gradient scale is a power of two, so every comparison, the sub-pixel refinement and the returned
gradients are bit-for-bit those of the normalised gradients, only cheaper.

The contrast (sign, mean magnitude) of each edge is learnt at an estimated pose; an edge whose
adjacent-face visibility changed since is searched sign-agnostic (like ViSP's new lines).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from naograsp.control.linalg import ErrState
from naograsp.perception.edges.backend import kernels, use_compiled
from naograsp.perception.edges.config import TrackerConfig
from naograsp.perception.edges.image import GradientPatch, LazyGray, gradient_of
from naograsp.perception.edges.sites import Sites

_QUIET = ErrState(divide="ignore", invalid="ignore")
_NEIGHBOURS = np.array([-1, 0, 1])[:, None, None]  # previous / same / next offset, (3, C, n)


@dataclass
class SearchResult:
    """Outcome of a moving-edge search: up to ``C`` candidate edge points per site, strongest
    first, stored candidate axis first (C, n) as the association reads them."""

    valid_cn: np.ndarray  # (C, n) bool: candidate exists
    offset_cn: np.ndarray  # (C, n) float: signed displacement along the normal (px), 0 if invalid
    gradient_cn: np.ndarray  # (C, n) float: gradient along the normal there, 0 if invalid

    @property
    def valid(self) -> np.ndarray:
        """(n, C) view of ``valid_cn``."""
        return self.valid_cn.T

    @property
    def offset(self) -> np.ndarray:
        """(n, C) view of ``offset_cn``."""
        return self.offset_cn.T

    @property
    def gradient(self) -> np.ndarray:
        """(n, C) view of ``gradient_cn``."""
        return self.gradient_cn.T

    @property
    def found(self) -> np.ndarray:
        """(n,) bool: at least one candidate edge point passed the tests."""
        return self.valid_cn[0]


_OFFSETS: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def offsets(search_range: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Offsets -range..range along the normal, which of them have two neighbours, and the
    offsets as a column (K, 1)."""
    out = _OFFSETS.get(search_range)
    if out is None:
        k = np.arange(-search_range, search_range + 1, dtype=float)
        inner = np.ones(len(k), dtype=bool)
        inner[0] = inner[-1] = False
        out = _OFFSETS[search_range] = (k, inner, k[:, None])
    return out


_NEIGHBOURHOODS: dict[tuple[int, int, int], np.ndarray] = {}


def bilinear_stacked(
    G: np.ndarray, w: int, h: int, idx: np.ndarray, fx: np.ndarray, fy: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Bilinear samples of images ``G = concat(gx.ravel(), gy.ravel())`` (each h x w) at the
    pixels ``idx`` (flat index of the top-left neighbour) with fractions ``fx``, ``fy``: the
    four neighbours of both images in one gather."""
    key = (w, h, idx.ndim)
    off = _NEIGHBOURHOODS.get(key)
    if off is None:  # (gx, gy) x (top-left, top-right, bottom-left, bottom-right) offsets
        off = np.add.outer([0, h * w], [0, 1, w, w + 1]).reshape((2, 4) + (1,) * idx.ndim)
        _NEIGHBOURHOODS[key] = off
    ex = 1.0 - fx
    ey = 1.0 - fy
    v = G.take(idx + off)
    s = (ex * ey) * v[:, 0] + (fx * ey) * v[:, 1] + (ex * fy) * v[:, 2] + (fx * fy) * v[:, 3]
    return s[0], s[1]


def search_normals(
    patch: GradientPatch,
    uv: np.ndarray,
    normal: np.ndarray,
    sign: np.ndarray,
    ref_magnitude: np.ndarray,
    search_range: int,
    min_gradient: float,
    ratio_bounds: tuple[float, float] | None = (0.5, 2.0),
    subpixel: bool = True,
    image_size: tuple[int, int] | None = None,
    n_candidates: int = 1,
) -> SearchResult:
    """Search each site's normal for the strongest gradients of the expected sign.

    ``sign[i]`` in {-1, 0, +1}: required sign of the gradient along ``normal[i]`` (0 = either,
    the magnitude is used). ``ref_magnitude[i]`` > 0 enables the contrast-ratio test
    ``ratio_bounds[0] <= |g| / ref <= ratio_bounds[1]`` (ViSP's mu1/mu2). Candidates must be
    local maxima of the score along the normal, with ``|g| >= min_gradient`` and inside the image
    (``image_size = (W, H)``) and the gradient patch. The ``n_candidates`` strongest are kept
    (1 = ViSP's single maximum-likelihood point).

    The grid is laid out (offsets, sites), so that the per-site factors broadcast along rows
    (cheaper than along columns); every value is computed by the same operations as in the
    straightforward (sites, offsets) layout (``tests/edge_reference.py``, bit for bit:
    ``tests/test_edge_tracker.py``)."""
    n = len(uv)
    C = max(1, int(n_candidates))
    if n == 0:
        z = np.zeros((C, 0))
        return SearchResult(np.zeros((C, 0), dtype=bool), z, z)
    k, inner_k, kc = offsets(search_range)
    nx = normal[:, 0]
    ny = normal[:, 1]
    px = uv[:, 0] + kc * nx
    py = uv[:, 1] + kc * ny
    h, w = patch.shape
    idx, fx, fy, inside = _grid(px, py, patch, image_size)
    sx, sy = bilinear_stacked(patch.stacked(), w, h, idx, fx, fy)
    g = sx * nx
    sy *= ny
    g += sy
    # Score: the gradient times the expected sign, its magnitude where the sign is unknown.
    # Where the score is positive it is |g|, so the magnitude tests apply to the score.
    score = np.sign(sign) * g
    zero = sign == 0
    if zero.any():
        np.abs(g, out=score, where=zero)
    cand = _passing(score, ref_magnitude, min_gradient, ratio_bounds, patch.scale)
    if inside is not None:
        cand &= inside
    # Local maxima of the score along the normal (strict on one side to break plateaus).
    cand[1:] &= score[1:] > score[:-1]
    cand[:-1] &= score[:-1] >= score[1:]
    return _strongest(score, g, cand, k, inner_k, C, subpixel, patch.scale)


def _grid(
    px: np.ndarray, py: np.ndarray, patch: GradientPatch, image_size: tuple[int, int] | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """Bilinear sampling of the patch at the image points (``px``, ``py``) (K, n): flat index of
    the top-left neighbour, fractions, and the mask of the points inside the patch and the
    image (None: all inside)."""
    h, w = patch.shape
    x0, y0 = patch.x0, patch.y0
    lx = px - x0
    ly = py - y0
    # Coordinates are monotonic along each normal (k * n is, and so is adding a constant):
    # their extremes are those of the first and last samples.
    K = len(px)
    ends = slice(None, None, K - 1) if K > 1 else slice(None)
    ex, ey = lx[ends], ly[ends]
    if ex.min() >= 0.0 and ey.min() >= 0.0 and ex.max() < w - 1 and ey.max() < h - 1:
        # Every sample strictly inside the patch: the clamping below is a no-op, and the
        # samples are inside the image if the patch is.
        xf = np.floor(lx)
        yf = np.floor(ly)
        fx = lx - xf
        fy = ly - yf
        yf *= w
        yf += xf
        idx = yf.astype(np.int64)
        all_inside = image_size is None or (
            x0 >= 0 and y0 >= 0 and x0 + w <= image_size[0] and y0 + h <= image_size[1]
        )
        if not all_inside:
            ex, ey = px[ends], py[ends]
            all_inside = (
                ex.min() >= 0.0
                and ex.max() <= image_size[0] - 1
                and ey.min() >= 0.0
                and ey.max() <= image_size[1] - 1
            )
    else:
        xi = np.clip(np.floor(lx).astype(np.int64), 0, w - 2)
        yi = np.clip(np.floor(ly).astype(np.int64), 0, h - 2)
        fx = np.clip(lx - xi, 0.0, 1.0)
        fy = np.clip(ly - yi, 0.0, 1.0)
        idx = yi * w + xi
        all_inside = False
    if all_inside:
        return idx, fx, fy, None
    inside = (lx >= 0.0) & (lx <= w - 1) & (ly >= 0.0) & (ly <= h - 1)
    if image_size is not None:
        inside &= (px >= 0.0) & (px <= image_size[0] - 1) & (py >= 0.0) & (py <= image_size[1] - 1)
    return idx, fx, fy, inside


def _passing(
    score: np.ndarray,
    ref_magnitude: np.ndarray,
    min_gradient: float,
    ratio_bounds: tuple[float, float] | None,
    scale: float,
) -> np.ndarray:
    """Samples whose score passes the magnitude tests: ``>= min_gradient``, and within
    ``ratio_bounds`` of the edge's remembered magnitude where there is one."""
    # Thresholds in the patch's units (its scale is a power of two: exact).
    lo = min_gradient / scale
    if ratio_bounds is not None:
        ref = ref_magnitude / scale
        off = ref <= 0.0
        hi = np.where(off, np.inf, ratio_bounds[1] * ref)
        lo = np.where(off, lo, np.maximum(lo, ratio_bounds[0] * ref))
        cand = score >= lo
        cand &= score <= hi
    else:
        cand = score >= lo
    if not min_gradient > 0.0:
        cand &= score > 0.0
    return cand


def _strongest(
    score: np.ndarray,
    g: np.ndarray,
    cand: np.ndarray,
    k: np.ndarray,
    inner_k: np.ndarray,
    C: int,
    subpixel: bool,
    scale: float,
) -> SearchResult:
    """The ``C`` highest-scoring candidates of each site (column), strongest first, with their
    sub-pixel offsets and gradients."""
    K, n = score.shape
    neg = np.where(cand, score, -np.inf)
    np.negative(neg, out=neg)
    cols = np.arange(n)
    if C == 1:
        best = neg.argmin(axis=0)[None]
    elif C >= K:
        best = neg.argsort(axis=0)
    else:
        part = neg.argpartition(C - 1, axis=0)[:C]
        order = neg.take(part * n + cols).argsort(axis=0)
        best = part.take(order * n + cols)
    flat = best * n
    flat += cols
    valid = cand.take(flat)
    offset = k.take(best)
    if subpixel:
        # Score at the peak and its two neighbours (wrapped indices where the peak has no
        # neighbour, unused).
        s_m, s0, s_p = score.take(flat + _NEIGHBOURS * n, mode="wrap")
        denom = s_m - 2.0 * s0 + s_p
        token = _QUIET.enter()
        try:
            delta = np.where(inner_k.take(best) & (denom < 0.0), 0.5 * (s_m - s_p) / denom, 0.0)
        finally:
            _QUIET.exit(token)
        offset = offset + np.minimum(np.maximum(delta, -0.5), 0.5)
    offset = np.where(valid, offset, 0.0)
    gb = g.take(flat)
    if scale != 1.0:
        gb = gb * scale
    gradient = np.where(valid, gb, 0.0)
    return SearchResult(valid, offset, gradient)


class EdgeContrast:
    """Per model edge: the contrast sign and mean gradient magnitude along its normal (ViSP's
    contrast test), and each edge's visibility configuration when they were learnt."""

    def __init__(self, n_edges: int) -> None:
        self.sign = np.zeros(n_edges)
        self.ref = np.zeros(n_edges)
        self.config = np.zeros(n_edges, dtype=np.int64)

    def forget(self) -> None:
        """Nothing known (a new start)."""
        self.sign[:] = 0.0
        self.ref[:] = 0.0
        self.config[:] = 0

    def expected(self, sites: Sites, compiled: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Per site: the expected sign and magnitude (0: unknown, searched sign-agnostic, e.g.
        an edge whose visibility configuration changed since the contrast was learnt).
        ``compiled``: by ``compiled.expected_kernel`` (the same bits)."""
        if compiled:
            return kernels().expected_kernel(
                sites.edge, sites.edge_config, self.config, self.sign, self.ref
            )
        same = sites.edge_config == self.config
        sign = np.where(same, self.sign, 0.0)[sites.edge]
        ref = np.where(same, self.ref, 0.0)[sites.edge]
        return sign, ref

    def learn(
        self,
        sites: Sites,
        mask: np.ndarray,
        gradient: np.ndarray,
        reset: bool,
        compiled: bool = False,
    ) -> None:
        """Per-edge contrast sign and mean magnitude from the sites in ``mask`` (with
        ``reset``: everything learnt anew; else the sign is kept where known and the edge's
        visibility configuration unchanged). ``compiled``: by ``compiled.learn_kernel`` (the
        same bits)."""
        if compiled:
            if self.config.dtype != sites.edge_config.dtype:
                self.config = self.config.astype(sites.edge_config.dtype)
            kernels().learn_kernel(
                sites.edge,
                mask,
                gradient,
                sites.edge_config,
                self.sign,
                self.ref,
                self.config,
                reset,
            )
            return
        n_edges = len(self.sign)
        e = sites.edge[mask]
        g = gradient[mask]
        count = np.bincount(e, minlength=n_edges)
        s = np.bincount(e, weights=g, minlength=n_edges)
        mag = np.bincount(e, weights=np.abs(g), minlength=n_edges)
        enough = count >= 2
        if reset:
            self.sign[:] = 0.0
            self.ref[:] = 0.0
        else:
            changed = sites.edge_config != self.config
            if changed.any():
                self.sign[changed] = 0.0
                self.ref[changed] = 0.0
        unknown = enough & (self.sign == 0.0)
        self.sign[unknown] = np.sign(s[unknown])
        self.ref[enough] = mag[enough] / count[enough]
        # Edges no longer visible forget their contrast.
        hidden = sites.edge_config == 0
        self.sign[hidden] = 0.0
        self.ref[hidden] = 0.0
        self.config = sites.edge_config.copy()


def search_rectangle(
    uv: np.ndarray, search_range: int, sobel_ksize: int, W: int, H: int
) -> tuple[int, int, int, int]:
    """The rectangle [x0, x1) x [y0, y1) of the W x H image the search of the sites ``uv`` (n > 0)
    reads: their bounding box padded by the search range, the Sobel aperture's half and 3 pixels
    (bilinear samples and the border the gradient needs), clipped to the image."""
    pad = search_range + sobel_ksize // 2 + 3
    lo = uv.min(axis=0)
    hi = uv.max(axis=0)
    x0 = max(math.floor(lo[0]) - pad, 0)
    y0 = max(math.floor(lo[1]) - pad, 0)
    x1 = min(math.ceil(hi[0]) + pad + 1, W)
    y1 = min(math.ceil(hi[1]) + pad + 1, H)
    return x0, y0, x1, y1


def search_sites(
    gray: LazyGray, sites: Sites, contrast: EdgeContrast, search_range: int, cfg: TrackerConfig
) -> tuple[SearchResult, np.ndarray]:
    """Moving-edge search of all ``sites`` in the image ``gray``; returns (SearchResult, mask of
    the sites whose edge's contrast sign is known)."""
    H, W = gray.shape
    x0, y0, x1, y1 = search_rectangle(sites.uv, search_range, cfg.sobel_ksize, W, H)
    patch = gradient_of(gray.crop(x0, y0, x1, y1), x0, y0, cfg.sobel_ksize, raw=True)
    compiled = use_compiled(cfg)
    sign, ref = contrast.expected(sites, compiled)
    if compiled:
        return search_compiled(
            patch, sites.uv, sites.normal, sign, ref, search_range, cfg, (W, H)
        ), sign != 0.0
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


def search_compiled(
    patch: GradientPatch,
    uv: np.ndarray,
    normal: np.ndarray,
    sign: np.ndarray,
    ref_magnitude: np.ndarray,
    search_range: int,
    cfg: TrackerConfig,
    image_size: tuple[int, int],
) -> SearchResult:
    """``search_normals`` with ``cfg``'s thresholds, by the compiled kernel
    (``compiled.search_kernel``: the same operations, site by site)."""
    C = max(1, int(cfg.n_candidates))
    scale = patch.scale
    ratio = cfg.contrast_ratio
    valid, offset, gradient = kernels().search_kernel(
        patch.gx,
        patch.gy,
        int(patch.x0),
        int(patch.y0),
        np.ascontiguousarray(uv, dtype=np.float64),
        np.ascontiguousarray(normal, dtype=np.float64),
        np.ascontiguousarray(sign, dtype=np.float64),
        np.ascontiguousarray(ref_magnitude, dtype=np.float64),
        int(search_range),
        float(cfg.min_gradient / scale),
        float(ratio[0]) if ratio is not None else 0.0,
        float(ratio[1]) if ratio is not None else 0.0,
        ratio is not None,
        not cfg.min_gradient > 0.0,
        bool(cfg.subpixel),
        int(image_size[0]),
        int(image_size[1]),
        C,
        float(scale),
    )
    return SearchResult(valid, offset, gradient)
