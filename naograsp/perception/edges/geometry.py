"""Image-line geometry of the model edges: the point-to-line distance of eq. 8 (paper 001) and
its interaction matrix, the distance between two poses, and segment clipping (Liang-Barsky).

The virtual visual servoing (``edges.robust``) minimises the distances (px) between the edge
points found in the image and the projected model lines; the interaction matrix of such a
distance with respect to the camera twist is the one of Comport / Marchand's model-based
tracking (the point-to-line feature of ViSP's vpMbEdgeTracker).
"""

from __future__ import annotations

import math

import numpy as np

try:  # np.einsum without its Python wrapper (which, without ``optimize``, calls it as is)
    from numpy._core.multiarray import c_einsum as _einsum
except ImportError:  # pragma: no cover
    _einsum = np.einsum

PERM1 = np.array([1, 2, 0])
PERM2 = np.array([2, 0, 1])
PERM12 = np.array([PERM1, PERM2])


def cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product along the last axis of broadcastable (..., 3) arrays (much faster than
    np.cross for small arrays; the same arithmetic per component)."""
    return a.take(PERM1, axis=-1) * b.take(PERM2, axis=-1) - a.take(PERM2, axis=-1) * b.take(
        PERM1, axis=-1
    )


def row_dots(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot products of two (n, k) arrays: ``np.einsum("ij,ij->i", a, b)``."""
    return _einsum("ij,ij->i", a, b)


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
    N = cross_rows(P1, P2)
    l = N @ K_inv
    norm = np.maximum(np.hypot(l[:, 0], l[:, 1]), 1e-300)
    d = (l[:, 0] * uv[:, 0] + l[:, 1] * uv[:, 1] + l[:, 2]) / norm
    if not jacobian:
        return d, None
    h = _line_gradient(l, norm, 1.0 / norm, uv, d) @ K_inv.T
    return d, cross_rows(h[:, None, :], np.stack((P2 - P1, N), axis=1)).reshape(len(d), 6)


def _line_gradient(
    l: np.ndarray, norm: np.ndarray, inv: np.ndarray, uv: np.ndarray, d: np.ndarray
) -> np.ndarray:
    """d(distance)/d(line) (n, 3) of the distances ``d`` of pixels ``uv`` to the lines ``l``
    (``norm = ||(l_0, l_1)||``, ``inv = 1 / norm``)."""
    g = np.empty((len(d), 3))
    nc = norm[:, None]
    g[:, :2] = (uv - d[:, None] * l[:, :2] / nc) / nc
    g[:, 2] = inv
    return g


def pose_distance(A: np.ndarray, B: np.ndarray) -> tuple[float, float]:
    """Translation (m) and rotation (deg) between two poses."""
    # (np.linalg.norm, np.trace and np.clip of a scalar, on the same operations)
    x = A[:3, 3] - B[:3, 3]
    dt = math.sqrt(x.dot(x))
    c = ((A[:3, :3] @ B[:3, :3].T).trace() - 1.0) / 2.0
    ang = float(np.rad2deg(np.arccos(max(min(c, 1.0), -1.0))))
    return dt, ang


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
