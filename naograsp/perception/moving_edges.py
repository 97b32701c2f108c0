"""Moving edges (after ViSP's vpMe / vpMeSite), vectorised over all sites of a frame.

A *site* is a point on a projected model edge together with the edge's unit normal in the image.
Tracking a site means searching along that normal, within +-``search_range`` px, for the
strongest intensity gradient along the normal whose sign matches the one remembered for the edge
(ViSP's contrast test: a dark-to-light edge must stay dark-to-light), optionally also requiring
the gradient magnitude to stay within a ratio of the remembered one. The search is one gather
over an (n_sites, 2 * search_range + 1) grid of bilinear samples of Sobel gradients, with a
parabolic sub-pixel refinement of the chosen peak.

The search may run on the raw (integer) Sobel sums of ``gradient_patch(..., raw=True)``: the
gradient scale is a power of two, so every comparison, the sub-pixel refinement and the returned
gradients are bit-for-bit those of the normalised gradients, only cheaper.

Pixel coordinates follow OpenCV (pixel ``i``'s centre at ``i``), like ``camera.CameraIntrinsics``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from naograsp.control.linalg import ErrState

_QUIET = ErrState(divide="ignore", invalid="ignore")


def to_gray(image: np.ndarray, rgb: bool = True) -> np.ndarray:
    """uint8 grayscale of an (H, W), (H, W, 3) or (H, W, 4) image (RGB order unless ``rgb=False``)."""
    if image.ndim == 2:
        return image if image.dtype == np.uint8 else np.clip(image, 0, 255).astype(np.uint8)
    if image.dtype != np.uint8:
        image = np.clip(image, 0, 255).astype(np.uint8)
    if image.shape[2] == 4:
        code = cv2.COLOR_RGBA2GRAY if rgb else cv2.COLOR_BGRA2GRAY
    else:
        code = cv2.COLOR_RGB2GRAY if rgb else cv2.COLOR_BGR2GRAY
    return cv2.cvtColor(image, code)


@dataclass
class GradientPatch:
    """Sobel gradients of the image rectangle [x0, x0+w) x [y0, y0+h).

    The gradient in grey levels per pixel is ``scale`` times the stored ``gx``, ``gy`` (``scale``
    is 1 for ``gradient_patch``'s normalised float32 gradients, a power of two for its raw
    integer ones)."""

    gx: np.ndarray
    gy: np.ndarray
    x0: int
    y0: int
    scale: float = 1.0
    _stacked: np.ndarray | None = field(default=None, init=False, repr=False, compare=False)

    @property
    def shape(self) -> tuple[int, int]:
        return self.gx.shape

    def stacked(self) -> np.ndarray:
        """``gx`` then ``gy``, flattened into one array (one gather samples both)."""
        if self._stacked is None:
            self._stacked = np.concatenate((self.gx.ravel(), self.gy.ravel()))
        return self._stacked


def gradient_patch(
    gray: np.ndarray, roi: tuple[int, int, int, int], ksize: int = 3, raw: bool = False
) -> GradientPatch:
    """Sobel gradients of ``gray`` over ``roi = (x0, y0, x1, y1)`` (exclusive upper bounds).

    Gradients are normalised to grey levels per pixel (a unit ramp gives 1); with ``raw=True``
    they are the raw Sobel sums (int16 for ``ksize=3``) and ``GradientPatch.scale`` normalises
    them (exactly: it is a power of two)."""
    x0, y0, x1, y1 = roi
    return gradient_of(gray[y0:y1, x0:x1], x0, y0, ksize, raw)


def gradient_of(sub: np.ndarray, x0: int, y0: int, ksize: int = 3, raw: bool = False):
    """``gradient_patch`` of an already cut-out image rectangle ``sub`` whose top-left pixel is
    (x0, y0) in the image (pixels outside ``sub`` are not used: the border is replicated)."""
    scale = 1.0 / float(2 ** (2 * ksize - 3))
    if raw and ksize == 3 and sub.dtype == np.uint8:
        gx, gy = cv2.spatialGradient(sub, ksize=3, borderType=cv2.BORDER_REPLICATE)
        return GradientPatch(gx, gy, x0, y0, scale)
    s = 1.0 if raw else scale
    gx = cv2.Sobel(sub, cv2.CV_32F, 1, 0, ksize=ksize, scale=s, borderType=cv2.BORDER_REPLICATE)
    gy = cv2.Sobel(sub, cv2.CV_32F, 0, 1, ksize=ksize, scale=s, borderType=cv2.BORDER_REPLICATE)
    return GradientPatch(gx, gy, x0, y0, scale if raw else 1.0)


def clip_segments(
    a: np.ndarray, b: np.ndarray, lo: tuple[float, float], hi: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Liang-Barsky clipping of segments a[i]-b[i] (n, 2) to the box [lo, hi].

    Returns the clipped ends and a mask of the segments that intersect the box."""
    d = b - a
    if (a >= lo).all() and (a <= hi).all() and (b >= lo).all() and (b <= hi).all():
        # Every segment inside (the general formula then gives t0 = 0 and t1 = 1 exactly).
        return a.copy(), a + d, np.ones(len(a), dtype=bool)
    p = np.stack([-d[:, 0], d[:, 0], -d[:, 1], d[:, 1]])
    q = np.stack([a[:, 0] - lo[0], hi[0] - a[:, 0], a[:, 1] - lo[1], hi[1] - a[:, 1]])
    with np.errstate(divide="ignore", invalid="ignore"):
        t = q / p
    t0 = np.max(np.where(p < 0, t, 0.0), axis=0, initial=0.0)
    t1 = np.min(np.where(p > 0, t, 1.0), axis=0, initial=1.0)
    parallel_out = np.any((p == 0) & (q < 0), axis=0)
    ok = (t0 <= t1) & ~parallel_out
    return a + t0[:, None] * d, a + t1[:, None] * d, ok


_ROT90 = np.array([-1.0, 1.0])


def sample_segments(
    a: np.ndarray, b: np.ndarray, step: float, end_margin: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sites every ``step`` px along segments a[i]-b[i], keeping ``end_margin`` px from the ends.

    Returns ``(uv (n, 2), normal (n, 2), segment index (n,))``; the normal is the segment
    direction a->b rotated by +90 deg, so its orientation is tied to the edge's orientation."""
    d = b - a
    length = np.hypot(d[:, 0], d[:, 1])
    usable = length - 2.0 * end_margin
    count = np.where(usable >= 0.0, np.floor(usable / step).astype(np.int64) + 1, 0)
    count[length < 1e-9] = 0
    total = int(count.sum())
    if total == 0:
        empty = np.zeros((0, 2))
        return empty, empty, np.zeros(0, dtype=np.int64)
    seg = np.repeat(np.arange(len(a)), count)
    # Per segment: a (2), direction (2), start (1), first site index (1); one gather per site.
    tab = np.empty((len(a), 6))
    tab[:, :2] = a
    np.divide(d, np.maximum(length, 1e-12)[:, None], out=tab[:, 2:4])
    tab[:, 4] = end_margin + 0.5 * (usable - (count - 1) * step)
    tab[:, 5] = np.cumsum(count) - count
    ts = tab[seg]
    s = ts[:, 4] + (np.arange(total) - ts[:, 5]) * step
    ds = ts[:, 2:4]
    uv = ts[:, :2] + s[:, None] * ds
    normal = ds[:, ::-1] * _ROT90
    return uv, normal, seg


def _bilinear_stacked(G, w, h, idx, fx, fy):
    """Bilinear samples of images ``G = concat(gx.ravel(), gy.ravel())`` (each h x w) at the
    pixels ``idx`` (flat index of the top-left neighbour) with fractions ``fx``, ``fy``."""
    ex = 1.0 - fx
    ey = 1.0 - fy
    w00 = ex * ey
    w01 = fx * ey
    w10 = ex * fy
    w11 = fx * fy
    i = idx[None] + np.array([0, h * w]).reshape((2,) + (1,) * idx.ndim)
    s = w00 * G[i] + w01 * G[i + 1] + w10 * G[i + w] + w11 * G[i + (w + 1)]
    return s[0], s[1]


@dataclass
class SearchResult:
    """Outcome of a moving-edge search: up to ``C`` candidate edge points per site, strongest
    first."""

    valid: np.ndarray  # (n, C) bool: candidate exists
    offset: np.ndarray  # (n, C) float: signed displacement along the normal (px), 0 if invalid
    gradient: np.ndarray  # (n, C) float: gradient along the normal at the candidate, 0 if invalid

    @property
    def found(self) -> np.ndarray:
        """(n,) bool: at least one candidate edge point passed the tests."""
        return self.valid[:, 0]


_OFFSETS: dict[int, tuple[np.ndarray, np.ndarray]] = {}
_NEIGHBOURS = np.array([-1, 0, 1])


_OFFSETS_COLUMN: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def _offsets_column(search_range: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``_offsets`` and the offsets as a column (K, 1)."""
    out = _OFFSETS_COLUMN.get(search_range)
    if out is None:
        k, inner = _offsets(search_range)
        out = _OFFSETS_COLUMN[search_range] = (k, inner, k[:, None])
    return out


def _offsets(search_range: int) -> tuple[np.ndarray, np.ndarray]:
    """Offsets -range..range along the normal, and which of them have two neighbours."""
    out = _OFFSETS.get(search_range)
    if out is None:
        k = np.arange(-search_range, search_range + 1, dtype=float)
        inner = np.ones(len(k), dtype=bool)
        inner[0] = inner[-1] = False
        out = _OFFSETS[search_range] = (k, inner)
    return out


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
    (cheaper than along columns); every value is computed by the same operations as in
    ``search_normals_reference`` (bit for bit, ``tests/test_edge_tracker.py``)."""
    n = len(uv)
    C = max(1, int(n_candidates))
    if n == 0:
        z = np.zeros((0, C))
        return SearchResult(np.zeros((0, C), dtype=bool), z, z)
    k, inner_k, kc = _offsets_column(search_range)
    K = len(k)
    nx = normal[:, 0]
    ny = normal[:, 1]
    px = uv[:, 0] + kc * nx
    py = uv[:, 1] + kc * ny
    h, w = patch.shape
    x0, y0 = patch.x0, patch.y0
    lx = px - x0
    ly = py - y0
    # Coordinates are monotonic along each normal (k * n is, and so is adding a constant):
    # their extremes are those of the first and last samples.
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
    sx, sy = _bilinear_stacked(patch.stacked(), w, h, idx, fx, fy)
    g = sx * nx
    sy *= ny
    g += sy
    # Score: the gradient times the expected sign, its magnitude where the sign is unknown.
    # Where the score is positive it is |g|, so the magnitude tests apply to the score.
    score = np.sign(sign) * g
    zero = sign == 0
    if zero.any():
        np.abs(g, out=score, where=zero)
    # Thresholds in the patch's units (its scale is a power of two: exact).
    lo = min_gradient / patch.scale
    if ratio_bounds is not None:
        ref = ref_magnitude / patch.scale
        off = ref <= 0.0
        hi = np.where(off, np.inf, ratio_bounds[1] * ref)
        lo = np.where(off, lo, np.maximum(lo, ratio_bounds[0] * ref))
        cand = score >= lo
        cand &= score <= hi
    else:
        cand = score >= lo
    if not min_gradient > 0.0:
        cand &= score > 0.0
    if not all_inside:
        inside = (lx >= 0.0) & (lx <= w - 1) & (ly >= 0.0) & (ly <= h - 1)
        if image_size is not None:
            inside &= (
                (px >= 0.0) & (px <= image_size[0] - 1) & (py >= 0.0) & (py <= image_size[1] - 1)
            )
        cand &= inside
    # Local maxima of the score along the normal (strict on one side to break plateaus).
    cand[1:] &= score[1:] > score[:-1]
    cand[:-1] &= score[:-1] >= score[1:]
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
        s3 = score.take(flat[..., None] + _NEIGHBOURS * n, mode="wrap")
        s_m, s0, s_p = s3[..., 0], s3[..., 1], s3[..., 2]
        denom = s_m - 2.0 * s0 + s_p
        token = _QUIET.enter()
        try:
            delta = np.where(inner_k.take(best) & (denom < 0.0), 0.5 * (s_m - s_p) / denom, 0.0)
        finally:
            _QUIET.exit(token)
        offset = offset + np.minimum(np.maximum(delta, -0.5), 0.5)
    offset = np.where(valid, offset, 0.0)
    gb = g.take(flat)
    if patch.scale != 1.0:
        gb = gb * patch.scale
    gradient = np.where(valid, gb, 0.0)
    return SearchResult(valid.T.copy(), offset.T.copy(), gradient.T.copy())


def search_normals_reference(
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
    """``search_normals`` in the straightforward (sites, offsets) layout: the reference the
    fast version is tested against (bit for bit).

    Search each site's normal for the strongest gradients of the expected sign.

    ``sign[i]`` in {-1, 0, +1}: required sign of the gradient along ``normal[i]`` (0 = either,
    the magnitude is used). ``ref_magnitude[i]`` > 0 enables the contrast-ratio test
    ``ratio_bounds[0] <= |g| / ref <= ratio_bounds[1]`` (ViSP's mu1/mu2). Candidates must be
    local maxima of the score along the normal, with ``|g| >= min_gradient`` and inside the image
    (``image_size = (W, H)``) and the gradient patch. The ``n_candidates`` strongest are kept
    (1 = ViSP's single maximum-likelihood point)."""
    n = len(uv)
    C = max(1, int(n_candidates))
    if n == 0:
        z = np.zeros((0, C))
        return SearchResult(np.zeros((0, C), dtype=bool), z, z)
    k, inner_k = _offsets(search_range)
    K = len(k)
    nx = normal[:, 0:1]
    ny = normal[:, 1:2]
    px = uv[:, 0:1] + k * nx
    py = uv[:, 1:2] + k * ny
    h, w = patch.shape
    x0, y0 = patch.x0, patch.y0
    lx = px - x0
    ly = py - y0
    # Coordinates are monotonic along each normal (k * n is, and so is adding a constant):
    # their extremes are those of the first and last samples.
    ends = slice(None, None, K - 1) if K > 1 else slice(None)
    ex, ey = lx[:, ends], ly[:, ends]
    if ex.min() >= 0.0 and ey.min() >= 0.0 and ex.max() < w - 1 and ey.max() < h - 1:
        # Every sample strictly inside the patch: the clamping below is a no-op, and the
        # samples are inside the image if the patch is.
        xf = np.floor(lx)
        yf = np.floor(ly)
        fx = lx - xf
        fy = ly - yf
        idx = (yf * w + xf).astype(np.int64)
        all_inside = image_size is None or (
            x0 >= 0 and y0 >= 0 and x0 + w <= image_size[0] and y0 + h <= image_size[1]
        )
        if not all_inside:
            ex, ey = px[:, ends], py[:, ends]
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
    sx, sy = _bilinear_stacked(patch.stacked(), w, h, idx, fx, fy)
    g = sx * nx + sy * ny
    # Score: the gradient times the expected sign, its magnitude where the sign is unknown.
    # Where the score is positive it is |g|, so the magnitude tests apply to the score.
    score = np.sign(sign)[:, None] * g
    zero = sign == 0
    if zero.any():
        np.abs(g, out=score, where=zero[:, None])
    # Thresholds in the patch's units (its scale is a power of two: exact).
    lo = min_gradient / patch.scale
    if ratio_bounds is not None:
        ref = ref_magnitude / patch.scale
        off = ref <= 0.0
        hi = np.where(off, np.inf, ratio_bounds[1] * ref)[:, None]
        lo = np.where(off, lo, np.maximum(lo, ratio_bounds[0] * ref))[:, None]
        cand = (score >= lo) & (score <= hi)
    else:
        cand = score >= lo
    if not min_gradient > 0.0:
        cand &= score > 0.0
    if not all_inside:
        inside = (lx >= 0.0) & (lx <= w - 1) & (ly >= 0.0) & (ly <= h - 1)
        if image_size is not None:
            inside &= (
                (px >= 0.0) & (px <= image_size[0] - 1) & (py >= 0.0) & (py <= image_size[1] - 1)
            )
        cand &= inside
    # Local maxima of the score along the normal (strict on one side to break plateaus).
    cand[:, 1:] &= score[:, 1:] > score[:, :-1]
    cand[:, :-1] &= score[:, :-1] >= score[:, 1:]
    neg = np.where(cand, score, -np.inf)
    np.negative(neg, out=neg)
    rows = np.arange(n)[:, None]
    if C == 1:
        best = neg.argmin(axis=1)[:, None]
    elif C >= K:
        best = neg.argsort(axis=1)
    else:
        part = neg.argpartition(C - 1, axis=1)[:, :C]
        order = neg.ravel()[rows * K + part].argsort(axis=1)
        best = part.ravel()[rows * C + order]
    flat = rows * K + best
    valid = cand.ravel()[flat]
    offset = k[best]
    if subpixel:
        # Score at the peak and its two neighbours (wrapped indices where the peak has no
        # neighbour, unused).
        s3 = score.ravel().take(flat[..., None] + _NEIGHBOURS, mode="wrap")
        s_m, s0, s_p = s3[..., 0], s3[..., 1], s3[..., 2]
        denom = s_m - 2.0 * s0 + s_p
        with np.errstate(divide="ignore", invalid="ignore"):
            delta = np.where(inner_k[best] & (denom < 0.0), 0.5 * (s_m - s_p) / denom, 0.0)
        offset = offset + np.minimum(np.maximum(delta, -0.5), 0.5)
    offset = np.where(valid, offset, 0.0)
    gb = g.ravel()[flat]
    if patch.scale != 1.0:
        gb = gb * patch.scale
    gradient = np.where(valid, gb, 0.0)
    return SearchResult(valid, offset, gradient)
