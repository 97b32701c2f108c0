"""Robust pose estimation: Tukey's biweight M-estimator and the IRLS Gauss-Newton of the virtual
visual servoing (VVS) on the point-to-line distances of eq. 8 (paper 001, section III-B).

As in Comport / Marchand's model-based tracking (ViSP's vpMbEdgeTracker with vpRobust): the
residuals are weighted with Tukey's biweight, scale 1.4826 MAD floored at a minimum, and the
pose is updated by the camera twist ``v = -gain (J^T W J)^-1 J^T W e`` as
``cMo <- exp(v)^-1 cMo``.

The small helpers (``median``, the in-place weights of ``vvs``) perform the same IEEE operations
as their plain numpy formulations, bit for bit, with less per-call overhead.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from naograsp.control.linalg import solve
from naograsp.perception.edges.config import TrackerConfig

if TYPE_CHECKING:  # (association imports the search and the sites; robust needs neither)
    from naograsp.perception.edges.association import Geometry

TUKEY_C = 4.6851


def median(x: np.ndarray) -> np.float64:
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


def tukey_scale(residuals: np.ndarray, min_sigma: float) -> tuple[np.float64, np.ndarray, float]:
    """Median, absolute deviations from it and robust scale (1.4826 MAD, floored at
    ``min_sigma``) of ``residuals``."""
    med = median(residuals)
    dev = np.abs(residuals - med)
    return med, dev, max(1.4826 * float(median(dev)), min_sigma)


def tukey_weights(
    residuals: np.ndarray, min_sigma: float, c: float = TUKEY_C
) -> tuple[np.ndarray, float]:
    """Tukey biweight (ViSP vpRobust): scale = 1.4826 MAD, floored at ``min_sigma``.

    Returns ``(weights, sigma)``."""
    _, dev, sigma = tukey_scale(residuals, min_sigma)
    u = np.fmin(dev / (c * sigma), 1.0)  # u >= 1 (or NaN): weight 0
    w = 1.0 - u * u
    return w * w, sigma


def weights_at_scale_of(r: np.ndarray, ru: np.ndarray, min_sigma: float) -> np.ndarray:
    """Tukey weights of the residuals ``r`` with the median and robust scale of ``ru`` (the
    residuals of the sites the pose was estimated from)."""
    med, _, sigma = tukey_scale(ru, min_sigma)
    dev = np.abs(r - med) / (TUKEY_C * sigma)
    return np.where(dev < 1.0, (1.0 - dev * dev) ** 2, 0.0)


def weighted_rms(w: np.ndarray, r: np.ndarray) -> float:
    """Robust (weighted) RMS of the residuals ``r``."""
    return math.sqrt((w * r * r).sum() / max(w.sum(), 1e-12))


Associate = Callable[[np.ndarray, "Geometry", bool], tuple]


def vvs(
    cMo: np.ndarray, g: Geometry, associate: Associate, cfg: TrackerConfig
) -> tuple[np.ndarray, int]:
    """IRLS Gauss-Newton on the pose (virtual visual servoing), eq. 8.

    ``associate(M, g, True)`` gives the residuals and interaction matrix of the sites ``g`` at
    pose ``M`` (``edges.association``); each iteration re-associates each site with its
    candidate nearest to the current model line and re-weights with Tukey's biweight. Returns
    (cMo, iterations)."""
    gain, eps, min_sigma = cfg.gain, cfg.convergence_eps, cfg.min_sigma_px
    M = cMo.copy()
    iters = 0
    JW = np.empty((len(g.edge), 6))
    for _ in range(cfg.max_iterations):
        _, r, J = associate(M, g, True)
        # Tukey weights (``tukey_weights``, inlined; in place: the same operations).
        med = median(r)
        u = r - med
        np.absolute(u, out=u)
        u /= TUKEY_C * max(1.4826 * float(median(u)), min_sigma)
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
            x = solve(A, b)
        except np.linalg.LinAlgError:
            break
        # Camera twist v = -gain x; cMo <- exp(v)^-1 cMo = exp(-v) cMo.
        mv = x if gain == 1.0 else gain * x  # -v, exactly
        M = pin.exp6(mv).homogeneous @ M
        iters += 1
        if math.sqrt(mv.dot(mv)) < eps:  # = np.linalg.norm(v)
            break
    return M, iters
