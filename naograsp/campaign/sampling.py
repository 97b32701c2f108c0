"""Reproducible cube positions and per-trial seeds.

A *region* is one of

- a polygon: a sequence of ``k >= 3`` vertices ``[[x0, y0], [x1, y1], ...]`` (either
  orientation, implicitly closed, simple i.e. non-self-intersecting for a meaningful area);
- a rectangle as a mapping ``{"x": [xmin, xmax], "y": [ymin, ymax]}`` or
  ``{"xmin": .., "xmax": .., "ymin": .., "ymax": ..}``;
- a rectangle as two opposite corners ``[[xmin, ymin], [xmax, ymax]]``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

Region = Any


def region_vertices(region: Region) -> np.ndarray:
    """The region as polygon vertices, shape (k, 2) (a rectangle gives its 4 corners)."""
    if isinstance(region, Mapping):
        if "x" in region and "y" in region:
            (x0, x1), (y0, y1) = region["x"], region["y"]
        else:
            x0, x1, y0, y1 = (region[k] for k in ("xmin", "xmax", "ymin", "ymax"))
        return _rect(x0, x1, y0, y1)
    v = np.asarray(region, dtype=float)
    if v.ndim != 2 or v.shape[1] != 2:
        raise ValueError(f"region must be polygon vertices of shape (k, 2), got {v.shape}")
    if v.shape[0] == 2:
        return _rect(v[0, 0], v[1, 0], v[0, 1], v[1, 1])
    if v.shape[0] < 3:
        raise ValueError("a polygon region needs at least 3 vertices")
    return v


def _rect(x0: float, x1: float, y0: float, y1: float) -> np.ndarray:
    x0, x1 = sorted((float(x0), float(x1)))
    y0, y1 = sorted((float(y0), float(y1)))
    if not (x1 > x0 and y1 > y0):
        raise ValueError("rectangle region has zero area")
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])


def _is_axis_rect(v: np.ndarray) -> bool:
    if v.shape[0] != 4:
        return False
    xs, ys = np.unique(v[:, 0]), np.unique(v[:, 1])
    if xs.size != 2 or ys.size != 2:
        return False
    corners = {(float(x), float(y)) for x in xs for y in ys}
    return {(float(x), float(y)) for x, y in v} == corners and polygon_area(v) > 0


def polygon_area(vertices: np.ndarray) -> float:
    v = np.asarray(vertices, dtype=float)
    x, y = v[:, 0], v[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def crossing_edges(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Two edges of the closed polygon that touch or cross although they are not neighbours,
    as (2, 2) arrays of their end points; None for a simple polygon. Repeated consecutive
    vertices (a ring closed by repeating its first vertex, say) are dropped first.

    Orientation test of segment intersection (Cormen et al., *Introduction to Algorithms*,
    33.1, SEGMENTS-INTERSECT), collinear overlaps and touching end points included; O(k^2) on
    the few vertices of a campaign region."""
    v = np.asarray(vertices, dtype=float)
    v = v[np.any(v != np.roll(v, 1, axis=0), axis=1)] if len(v) > 1 else v
    k = len(v)

    def orient(a, b, c) -> float:
        return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))

    def on_segment(a, b, c) -> bool:  # c is collinear with a-b: is it within the segment?
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        return bool(np.all(lo <= c) and np.all(c <= hi))

    for i in range(k):
        p1, p2 = v[i], v[(i + 1) % k]
        for j in range(i + 2, k):
            if i == 0 and j == k - 1:  # the closing edge is the first edge's neighbour
                continue
            p3, p4 = v[j], v[(j + 1) % k]
            d1, d2 = orient(p3, p4, p1), orient(p3, p4, p2)
            d3, d4 = orient(p1, p2, p3), orient(p1, p2, p4)
            crossed = d1 * d2 < 0 and d3 * d4 < 0
            touched = any(
                d == 0 and on_segment(a, b, c)
                for d, a, b, c in ((d1, p3, p4, p1), (d2, p3, p4, p2), (d3, p1, p2, p3),
                                   (d4, p1, p2, p4))
            )  # fmt: skip
            if crossed or touched:
                return np.array([p1, p2]), np.array([p3, p4])
    return None


def points_in_polygon(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Even-odd (ray casting) inside test, vectorised over points; shape (m,) bool."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    v = np.asarray(vertices, dtype=float)
    x, y = p[:, 0:1], p[:, 1:2]  # (m, 1)
    x0, y0 = v[:, 0], v[:, 1]  # (k,)
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    crosses = (y0 > y) != (y1 > y)  # edge straddles the horizontal line through the point
    with np.errstate(divide="ignore", invalid="ignore"):
        x_at = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    hit = crosses & (x < x_at)
    return (np.count_nonzero(hit, axis=1) % 2) == 1


def sample_positions(n: int, region: Region, seed: int | None) -> np.ndarray:
    """``n`` points uniform in ``region``, shape (n, 2), reproducible from ``seed``.

    A rectangle is sampled directly; a polygon by rejection from its bounding box (batches
    of fixed size drawn from ``np.random.default_rng(seed)``, so the result depends only on
    ``n``, the region and the seed).
    """
    n = int(n)
    if n < 0:
        raise ValueError("n must be >= 0")
    v = region_vertices(region)
    rng = np.random.default_rng(seed)
    lo, hi = v.min(axis=0), v.max(axis=0)
    if _is_axis_rect(v):
        return rng.uniform(lo, hi, size=(n, 2))
    area = polygon_area(v)
    if area <= 0:
        raise ValueError("polygon region has zero area")
    frac = area / float(np.prod(hi - lo))
    out = np.empty((0, 2))
    for _ in range(10_000):
        if len(out) >= n:
            break
        m = max(64, int(np.ceil(1.2 * (n - len(out)) / frac)))
        cand = rng.uniform(lo, hi, size=(m, 2))
        out = np.vstack([out, cand[points_in_polygon(cand, v)]])
    else:  # pragma: no cover - only for absurdly thin polygons
        raise RuntimeError("rejection sampling did not converge")
    return out[:n].copy()


def grid_positions(nx: int, ny: int, region: Region) -> np.ndarray:
    """A regular ``nx`` × ``ny`` grid of cell centres over the region's bounding box.

    Shape (m, 2) with x varying fastest (row by row in y).  For a rectangle m = nx·ny and
    the points sit at the centres of equal cells (nx=1 gives the middle); for a polygon only
    the points inside it are kept, so m <= nx·ny.
    """
    nx, ny = int(nx), int(ny)
    if nx < 1 or ny < 1:
        raise ValueError("nx and ny must be >= 1")
    v = region_vertices(region)
    lo, hi = v.min(axis=0), v.max(axis=0)
    xs = lo[0] + (np.arange(nx) + 0.5) * (hi[0] - lo[0]) / nx
    ys = lo[1] + (np.arange(ny) + 0.5) * (hi[1] - lo[1]) / ny
    gx, gy = np.meshgrid(xs, ys, indexing="xy")
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    if _is_axis_rect(v):
        return pts
    return pts[points_in_polygon(pts, v)]


def trial_seeds(seed: int | None, n: int) -> list[int]:
    """``n`` independent per-trial seeds: ``SeedSequence(seed).spawn(n)[i].generate_state(1)[0]``.

    Each is a 32-bit int for ``np.random.default_rng``.  Child ``i`` depends only on
    ``(seed, i)``, so growing ``n`` keeps the first seeds.  (Being 32-bit, two of them
    coincide with probability ≈ n²/2³³, ~1e-4 for n = 1000.)
    """
    return [int(s.generate_state(1)[0]) for s in np.random.SeedSequence(seed).spawn(int(n))]
