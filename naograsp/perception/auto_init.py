"""An automatic initial pose for the model-based tracker: blob -> the cube's visible corners ->
PnP, so that the tracker can start unattended (on a robot without a user to click; in
simulation, instead of the simulated clicks).

1. The cube's silhouette: the largest component of the blob detector's colour mask
   (``perception.blob.blue_mask``), its outer contour and convex hull.
2. Its corners: the hull simplified to a hexagon (``cv2.approxPolyDP``, the tolerance raised
   until 6 vertices remain; 5 or 4 if no tolerance gives 6), each side then re-fitted to the
   contour pixels along it (``cv2.fitLine``, moved out by half a pixel: contour pixels are
   inside the silhouette) and neighbouring sides intersected: sub-pixel corners.
3. Which cube corner each one is: a cube seen from above shows its top face and one or two side
   faces, and its silhouette is a hexagon of 3 top and 3 bottom corners (two side faces: the top
   corner nearest the camera is inside the silhouette) or of 4 top and 2 bottom corners (one side
   face: the top face's 4, the side face's 2 lower ones). Every cyclic assignment of the image
   corners to those sequences of model corners, in both directions, goes through PnP
   (``cv2.solvePnP`` SQPnP, refined by Levenberg-Marquardt); the cube's 4-fold symmetry about its
   vertical axis makes the choice of the first model corner irrelevant. Kept: poses in front of
   the camera whose top face faces it, with a reprojection error under ``max_rms_px``, best
   first.

The candidates are only proposals: ``perception.pose_source.TrackerPoseSource`` refines each on the
first image and starts from one only if the edge tracker accepts it (the tracker's confirmation;
none accepted: no initial pose).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import cv2
import numpy as np

from naograsp.perception.blob import BlobConfig, blue_mask
from naograsp.perception.camera import CameraIntrinsics
from naograsp.perception.click_init import box_corners

# Model corners (``box_corners`` order: bit k of the index = sign of axis k): the top face's ring
# counter-clockwise seen from above, and the bottom corner under each.
TOP = (4, 5, 7, 6)
BOTTOM = (0, 1, 3, 2)
# Silhouettes of a cube seen from above, as cyclic sequences of model corners.
SILHOUETTES: dict[int, tuple[tuple[int, ...], ...]] = {
    6: (
        (TOP[0], TOP[1], BOTTOM[1], BOTTOM[2], BOTTOM[3], TOP[3]),  # two side faces visible
        (TOP[0], TOP[1], TOP[2], BOTTOM[2], BOTTOM[3], TOP[3]),  # one side face visible
    ),
}
# One corner merged into a side (nearly straight): the hexagons with one corner left out.
SILHOUETTES[5] = tuple(s[:i] + s[i + 1 :] for s in SILHOUETTES[6] for i in range(6))
SILHOUETTES[4] = ((TOP[0], TOP[1], BOTTOM[2], BOTTOM[3]), TOP)  # seen face-on; from straight above


def _cube_symmetries() -> np.ndarray:
    """The 24 rotations that map a cube onto itself (signed permutation matrices, det +1)."""
    out = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            R = np.zeros((3, 3))
            R[range(3), perm] = signs
            if np.linalg.det(R) > 0:
                out.append(R)
    return np.array(out)


CUBE_SYMMETRIES = _cube_symmetries()


def cube_pose_distance(A: np.ndarray, B: np.ndarray) -> tuple[float, float]:
    """(translation m, rotation deg) between two cube poses, up to the cube's symmetries: a
    cube's pose is only defined up to them (the tracker's box model and the image have no face
    labels). For poses less than 45 deg apart it is the plain distance (the nearest other
    symmetric copy is 90 deg away)."""
    dt = float(np.linalg.norm(A[:3, 3] - B[:3, 3]))
    R = A[:3, :3].T @ B[:3, :3]  # B in A's frame
    c = np.einsum("kij,ij->k", CUBE_SYMMETRIES, R)  # trace(S^T R) for every symmetry S
    cos = np.clip((c.max() - 1.0) / 2.0, -1.0, 1.0)
    return dt, float(np.degrees(np.arccos(cos)))


@dataclass(frozen=True)
class AutoInitConfig:
    """The automatic initialiser's thresholds."""

    # Chosen: an assignment of the cube's own corners fits them to ~1 px (sub-pixel corners,
    # 320x240); a wrong one leaves several px. Below 4 px the tracker still converges from it.
    max_rms_px: float = 4.0
    max_candidates: int = 6  # poses handed to the tracker, best reprojection first
    min_area_px: int = 60  # a smaller silhouette has too few pixels per side for its corners
    blob: BlobConfig = BlobConfig()


@dataclass(frozen=True)
class Candidate:
    cMo: np.ndarray
    reprojection_px: float
    corners_px: np.ndarray  # the image corners, in the assignment's order
    model_corners: tuple[int, ...]


def silhouette(image_rgb: np.ndarray, cfg: AutoInitConfig = AutoInitConfig()) -> np.ndarray | None:
    """The outer contour (n, 2) of the largest blob component, or None below ``min_area_px``."""
    mask = blue_mask(image_rgb, cfg.blob)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if n < 2:
        return None
    i = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    if stats[i, cv2.CC_STAT_AREA] < cfg.min_area_px:
        return None
    comp = (labels == i).astype(np.uint8)
    contours, _ = cv2.findContours(comp, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    return max(contours, key=cv2.contourArea).reshape(-1, 2).astype(float)


def _polygon(contour: np.ndarray) -> np.ndarray | None:
    """The hull simplified to 6 vertices (else 5, else 4), counter-clockwise in the image."""
    hull = cv2.convexHull(contour.astype(np.float32))
    perim = cv2.arcLength(hull, True)
    found: dict[int, np.ndarray] = {}
    for frac in np.linspace(0.005, 0.12, 47):
        approx = cv2.approxPolyDP(hull, float(frac * perim), True).reshape(-1, 2)
        found.setdefault(len(approx), approx)
        if len(approx) < 4:
            break
    for k in (6, 5, 4):
        if k in found:
            return found[k].astype(float)
    return None


def _refine(poly: np.ndarray, contour: np.ndarray) -> np.ndarray:
    """Sub-pixel corners: each side's line fitted to the contour pixels along it (away from its
    ends), moved out by half a pixel, intersected with its neighbours'."""
    k = len(poly)
    centre = poly.mean(axis=0)
    lines = []
    for j in range(k):
        a, b = poly[j], poly[(j + 1) % k]
        d = b - a
        L = float(np.hypot(*d))
        u = d / L
        rel = contour - a
        s = rel @ u
        dist = np.abs(rel[:, 0] * u[1] - rel[:, 1] * u[0])
        sel = (dist < 2.0) & (s > 0.15 * L) & (s < 0.85 * L)
        p0, dirn = a, u
        if np.count_nonzero(sel) >= 3:
            vx, vy, x0, y0 = cv2.fitLine(
                contour[sel].astype(np.float32), cv2.DIST_HUBER, 0, 0.01, 0.01
            ).ravel()
            dirn, p0 = np.array([vx, vy]), np.array([x0, y0])
        nrm = np.array([dirn[1], -dirn[0]])
        if nrm @ (p0 - centre) < 0:
            nrm = -nrm
        lines.append((p0 + 0.5 * nrm, dirn))
    out = np.empty_like(poly)
    for j in range(k):
        (p1, d1), (p2, d2) = lines[j - 1], lines[j]
        A = np.column_stack([d1, -d2])
        if abs(np.linalg.det(A)) < 1e-6:
            out[j] = poly[j]
            continue
        t = np.linalg.solve(A, p2 - p1)
        out[j] = p1 + t[0] * d1
    return out


def image_corners(
    image_rgb: np.ndarray, cfg: AutoInitConfig = AutoInitConfig()
) -> np.ndarray | None:
    """The cube silhouette's corners (k, 2), k in 4..6, in the image's cyclic order; None if
    there is no blob or no polygon."""
    contour = silhouette(image_rgb, cfg)
    if contour is None:
        return None
    poly = _polygon(contour)
    if poly is None:
        return None
    return _refine(poly, contour)


def candidates(
    image_rgb: np.ndarray,
    intr: CameraIntrinsics,
    cube_size: float,
    cfg: AutoInitConfig = AutoInitConfig(),
) -> list[Candidate]:
    """Candidate cube poses ^cM_o from the image alone, best reprojection first (see the module
    docstring); [] when nothing fits."""
    corners = image_corners(image_rgb, cfg)
    if corners is None:
        return []
    k = len(corners)
    model = box_corners(cube_size)
    K, dist = intr.K, np.zeros(5)
    out: list[Candidate] = []
    for seq, shift, step in itertools.product(SILHOUETTES.get(k, ()), range(k), (1, -1)):
        order = [(shift + step * j) % k for j in range(k)]
        uv = np.ascontiguousarray(corners[order], dtype=np.float64)
        obj = np.ascontiguousarray(model[list(seq)], dtype=np.float64)
        ok, r, t = cv2.solvePnP(obj, uv, K, dist, flags=cv2.SOLVEPNP_SQPNP)
        if not ok:
            continue
        r, t = cv2.solvePnPRefineLM(obj, uv, K, dist, r, t)
        T = np.eye(4)
        T[:3, :3] = cv2.Rodrigues(r)[0]
        T[:3, 3] = t.ravel()
        P = obj @ T[:3, :3].T + T[:3, 3]
        if np.any(P[:, 2] <= 0) or T[:3, 2] @ -T[:3, 3] <= 0:  # behind, or top face turned away
            continue
        rms = float(np.sqrt(np.mean(np.sum((intr.project(P) - uv) ** 2, axis=1))))
        if rms <= cfg.max_rms_px:
            out.append(Candidate(T, rms, uv, seq))
    out.sort(key=lambda c: c.reprojection_px)
    # One candidate per physical pose: the 3 visible faces of a hexagon silhouette fit it
    # equally as "the top", and those labellings are the same cube (to within what
    # ``DISTINCT_*`` says).
    distinct: list[Candidate] = []
    for c in out:
        if all(_distinct(c.cMo, d.cMo) for d in distinct):
            distinct.append(c)
    return distinct[: cfg.max_candidates]


DISTINCT_M = 0.003  # chosen: poses closer than 3 mm and 5 deg (up to symmetry) are one pose
DISTINCT_DEG = 5.0


def _distinct(A: np.ndarray, B: np.ndarray) -> bool:
    dt, dr = cube_pose_distance(A, B)
    return dt > DISTINCT_M or dr > DISTINCT_DEG
