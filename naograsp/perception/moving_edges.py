"""Moving edges (after ViSP's vpMe / vpMeSite), vectorised over all sites of a frame.

A *site* is a point on a projected model edge together with the edge's unit normal in the image.
Tracking a site means searching along that normal, within +-``search_range`` px, for the
strongest intensity gradient along the normal whose sign matches the one remembered for the edge
(ViSP's contrast test: a dark-to-light edge must stay dark-to-light), optionally also requiring
the gradient magnitude to stay within a ratio of the remembered one. The search is one gather
over an (n_sites, 2 * search_range + 1) grid of bilinear samples of Sobel gradients, with a
parabolic sub-pixel refinement of the chosen peak.

Pixel coordinates follow OpenCV (pixel ``i``'s centre at ``i``), like ``camera.CameraIntrinsics``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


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
    """Sobel gradients (grey levels per pixel) of the image rectangle [x0, x0+w) x [y0, y0+h)."""

    gx: np.ndarray
    gy: np.ndarray
    x0: int
    y0: int

    @property
    def shape(self) -> tuple[int, int]:
        return self.gx.shape


def gradient_patch(
    gray: np.ndarray, roi: tuple[int, int, int, int], ksize: int = 3
) -> GradientPatch:
    """Sobel gradients of ``gray`` over ``roi = (x0, y0, x1, y1)`` (exclusive upper bounds).

    Gradients are normalised to grey levels per pixel (a unit ramp gives 1)."""
    x0, y0, x1, y1 = roi
    sub = gray[y0:y1, x0:x1]
    scale = 1.0 / float(2 ** (2 * ksize - 3))
    gx = cv2.Sobel(sub, cv2.CV_32F, 1, 0, ksize=ksize, scale=scale, borderType=cv2.BORDER_REPLICATE)
    gy = cv2.Sobel(sub, cv2.CV_32F, 0, 1, ksize=ksize, scale=scale, borderType=cv2.BORDER_REPLICATE)
    return GradientPatch(gx, gy, x0, y0)


def clip_segments(
    a: np.ndarray, b: np.ndarray, lo: tuple[float, float], hi: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Liang-Barsky clipping of segments a[i]-b[i] (n, 2) to the box [lo, hi].

    Returns the clipped ends and a mask of the segments that intersect the box."""
    d = b - a
    p = np.stack([-d[:, 0], d[:, 0], -d[:, 1], d[:, 1]])
    q = np.stack([a[:, 0] - lo[0], hi[0] - a[:, 0], a[:, 1] - lo[1], hi[1] - a[:, 1]])
    with np.errstate(divide="ignore", invalid="ignore"):
        t = q / p
    t0 = np.max(np.where(p < 0, t, 0.0), axis=0, initial=0.0)
    t1 = np.min(np.where(p > 0, t, 1.0), axis=0, initial=1.0)
    parallel_out = np.any((p == 0) & (q < 0), axis=0)
    ok = (t0 <= t1) & ~parallel_out
    return a + t0[:, None] * d, a + t1[:, None] * d, ok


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
    first = np.cumsum(count) - count
    j = np.arange(total) - first[seg]
    start = end_margin + 0.5 * (usable - (count - 1) * step)
    s = start[seg] + j * step
    direction = d / np.maximum(length, 1e-12)[:, None]
    uv = a[seg] + s[:, None] * direction[seg]
    normal = np.stack([-direction[seg, 1], direction[seg, 0]], axis=1)
    return uv, normal, seg


def _bilinear2(gx: np.ndarray, gy: np.ndarray, x: np.ndarray, y: np.ndarray):
    """Bilinear samples of two same-shape images at float coordinates (clamped inside)."""
    h, w = gx.shape
    xf = np.floor(x)
    yf = np.floor(y)
    xi = np.clip(xf.astype(np.int64), 0, w - 2)
    yi = np.clip(yf.astype(np.int64), 0, h - 2)
    fx = np.clip(x - xi, 0.0, 1.0)
    fy = np.clip(y - yi, 0.0, 1.0)
    idx = yi * w + xi
    gxf = gx.ravel()
    gyf = gy.ravel()
    w00 = (1.0 - fx) * (1.0 - fy)
    w01 = fx * (1.0 - fy)
    w10 = (1.0 - fx) * fy
    w11 = fx * fy
    sx = w00 * gxf[idx] + w01 * gxf[idx + 1] + w10 * gxf[idx + w] + w11 * gxf[idx + w + 1]
    sy = w00 * gyf[idx] + w01 * gyf[idx + 1] + w10 * gyf[idx + w] + w11 * gyf[idx + w + 1]
    return sx, sy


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
    (1 = ViSP's single maximum-likelihood point)."""
    n = len(uv)
    C = max(1, int(n_candidates))
    if n == 0:
        z = np.zeros((0, C))
        return SearchResult(np.zeros((0, C), dtype=bool), z, z)
    k = np.arange(-search_range, search_range + 1, dtype=float)
    K = len(k)
    px = uv[:, 0:1] + k[None, :] * normal[:, 0:1]
    py = uv[:, 1:2] + k[None, :] * normal[:, 1:2]
    h, w = patch.shape
    lx = px - patch.x0
    ly = py - patch.y0
    inside = (lx >= 0.0) & (lx <= w - 1) & (ly >= 0.0) & (ly <= h - 1)
    if image_size is not None:
        inside &= (px >= 0.0) & (px <= image_size[0] - 1) & (py >= 0.0) & (py <= image_size[1] - 1)
    sx, sy = _bilinear2(patch.gx, patch.gy, lx, ly)
    g = sx * normal[:, 0:1] + sy * normal[:, 1:2]
    mag = np.abs(g)
    score = np.where(sign[:, None] == 0, mag, sign[:, None] * g)
    cand = inside & (mag >= min_gradient) & (score > 0.0)
    if ratio_bounds is not None:
        ref = ref_magnitude[:, None]
        ratio_ok = (mag >= ratio_bounds[0] * ref) & (mag <= ratio_bounds[1] * ref)
        cand &= (ref <= 0.0) | ratio_ok
    # Local maxima of the score along the normal (strict on one side to break plateaus).
    cand[:, 1:] &= score[:, 1:] > score[:, :-1]
    cand[:, :-1] &= score[:, :-1] >= score[:, 1:]
    masked = np.where(cand, score, -np.inf)
    if C == 1:
        best = np.argmax(masked, axis=1)[:, None]
    elif C >= K:
        best = np.argsort(-masked, axis=1)
    else:
        part = np.argpartition(-masked, C - 1, axis=1)[:, :C]
        order = np.argsort(-np.take_along_axis(masked, part, axis=1), axis=1)
        best = np.take_along_axis(part, order, axis=1)
    valid = np.isfinite(np.take_along_axis(masked, best, axis=1))
    offset = k[best]
    if subpixel:
        inner = (best > 0) & (best < K - 1)
        s0 = np.take_along_axis(score, best, axis=1)
        s_m = np.take_along_axis(score, np.clip(best - 1, 0, K - 1), axis=1)
        s_p = np.take_along_axis(score, np.clip(best + 1, 0, K - 1), axis=1)
        denom = s_m - 2.0 * s0 + s_p
        with np.errstate(divide="ignore", invalid="ignore"):
            delta = np.where(inner & (denom < 0.0), 0.5 * (s_m - s_p) / denom, 0.0)
        offset = offset + np.clip(np.nan_to_num(delta), -0.5, 0.5)
    offset = np.where(valid, offset, 0.0)
    gradient = np.where(valid, np.take_along_axis(g, best, axis=1), 0.0)
    return SearchResult(valid, offset, gradient)
