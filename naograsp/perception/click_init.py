"""The model-based tracker's initial pose from clicked model points (ViSP ``initClick``).

On a real robot the user clicks, in the first image, the points of the object model listed in
the tracker's ``.init`` file; the pose comes from PnP on those 2D-3D pairs. Here the clicks come
from ``MethodContext.click_model_points`` (the trial runner's stand-in for the user: the image
positions of the listed points that are visible, each with a click error) and the pose from
``cv2.solvePnP`` with the camera's intrinsics (:func:`pose_from_clicks`).

Which points (``CLICK_POINT_SETS``): a box's corners, named by the signs of their object
coordinates. ``"top"``: the 4 corners of the +z face (the face up on the table); ``"corners"``:
all 8 (only the visible ones can be clicked, usually the top 4 and the 2-3 bottom corners in
front).

PnP: coplanar points (the top face only) -> ``SOLVEPNP_IPPE``, which returns the two poses of
the planar ambiguity (a plane seen from the front or mirrored about the line of sight); they are
ranked by reprojection error and both are returned, so that the caller can let the image decide
(the tracker refines each and the one the image's edges confirm wins). Non-coplanar points ->
``SOLVEPNP_SQPNP`` (globally optimal for n >= 3) refined by Levenberg-Marquardt.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from naograsp.perception.camera import CameraIntrinsics

MIN_CLICKS = 4
"""Fewer clicked points than this: no initial pose (PnP needs 4 for a unique planar pose)."""


def box_corners(size: float | tuple[float, float, float]) -> np.ndarray:
    """The 8 corners of a box centred at the origin, in ``BoxModel`` order (corner ``i`` has
    sign ``+`` on axis ``k`` iff bit ``k`` of ``i`` is set)."""
    half = np.broadcast_to(np.asarray(size, dtype=float), (3,)) / 2.0
    bits = (np.arange(8)[:, None] >> np.arange(3)[None, :]) & 1
    return (2.0 * bits - 1.0) * half


CLICK_POINT_SETS = {
    "top": (4, 5, 7, 6),  # +z face, as a closed polygon (for IPPE_SQUARE-style ordering)
    "corners": tuple(range(8)),
}


def click_points(size: float, which: str) -> np.ndarray:
    """Object-frame model points of the named set (``CLICK_POINT_SETS``)."""
    if which not in CLICK_POINT_SETS:
        raise ValueError(
            f"unknown click point set {which!r}; choose one of {', '.join(CLICK_POINT_SETS)}"
        )
    return box_corners(size)[list(CLICK_POINT_SETS[which])]


@dataclass(frozen=True)
class PnpSolution:
    cMo: np.ndarray
    """Object pose in the camera optical frame (4x4)."""
    reprojection_px: float
    """RMS reprojection error of the clicked points (px)."""


def _homogeneous(rvec: np.ndarray, tvec: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(np.asarray(rvec, dtype=float).reshape(3, 1))[0]
    T[:3, 3] = np.asarray(tvec, dtype=float).ravel()
    return T


def _rms(obj: np.ndarray, uv: np.ndarray, T: np.ndarray, intr: CameraIntrinsics) -> float:
    P = obj @ T[:3, :3].T + T[:3, 3]
    if np.any(P[:, 2] <= 0):
        return float("inf")
    return float(np.sqrt(np.mean(np.sum((intr.project(P) - uv) ** 2, axis=1))))


def coplanar(points: np.ndarray, tol: float = 1e-9) -> bool:
    """The points lie on one plane (smallest singular value of the centred set ~ 0)."""
    P = np.asarray(points, dtype=float)
    if len(P) < 4:
        return True
    s = np.linalg.svd(P - P.mean(axis=0), compute_uv=False)
    return bool(s[-1] <= tol * max(s[0], 1e-12) or s[-1] < 1e-9)


def pose_from_clicks(
    points_obj: np.ndarray, uv: np.ndarray, intr: CameraIntrinsics
) -> list[PnpSolution]:
    """Poses of the object from clicked 2D-3D pairs, best reprojection first (see the module
    docstring: two for a coplanar set, one otherwise; only poses with every point in front of
    the camera). Raises ValueError for fewer than ``MIN_CLICKS`` points."""
    obj = np.ascontiguousarray(points_obj, dtype=np.float64).reshape(-1, 3)
    img = np.ascontiguousarray(uv, dtype=np.float64).reshape(-1, 2)
    if len(obj) != len(img):
        raise ValueError("points and clicks differ in number")
    if len(obj) < MIN_CLICKS:
        raise ValueError(f"{len(obj)} clicked points; PnP needs at least {MIN_CLICKS}")
    K = intr.K
    dist = np.zeros(5)
    sols: list[np.ndarray] = []
    if coplanar(obj):
        n, rvecs, tvecs, _ = cv2.solvePnPGeneric(obj, img, K, dist, flags=cv2.SOLVEPNP_IPPE)
        for r, t in zip(rvecs[:n], tvecs[:n], strict=True):
            sols.append(_homogeneous(r, t))
    else:
        ok, r, t = cv2.solvePnP(obj, img, K, dist, flags=cv2.SOLVEPNP_SQPNP)
        if ok:
            r, t = cv2.solvePnPRefineLM(obj, img, K, dist, r, t)
            sols.append(_homogeneous(r, t))
    out = [PnpSolution(T, _rms(obj, img, T, intr)) for T in sols]
    out = [s for s in out if np.isfinite(s.reprojection_px)]
    return sorted(out, key=lambda s: s.reprojection_px)
