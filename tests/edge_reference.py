"""Slow, readable formulations of the edge tracker's vectorised kernels: the oracles the fast
versions are tested against, bit for bit (``tests/test_edge_tracker.py``).

- ``search_normals_reference``: ``naograsp.perception.edges.moving_edges.search_normals`` in the
  straightforward (sites, offsets) layout.
"""

from __future__ import annotations

import numpy as np

from naograsp.perception.edges.image import GradientPatch
from naograsp.perception.edges.moving_edges import SearchResult, bilinear_stacked, offsets

_NEIGHBOURS = np.array([-1, 0, 1])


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
    """``search_normals`` in the straightforward (sites, offsets) layout.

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
    k, inner_k, _ = offsets(search_range)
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
    sx, sy = bilinear_stacked(patch.stacked(), w, h, idx, fx, fy)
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
