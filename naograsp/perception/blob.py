"""Colour blob detection of the foam cube (paper 000: "a blob detection algorithm [4] is used,
which provides a bounding box around the foam cube").

HSV threshold on the cube's blue, morphological opening (speckle noise) and closing (small gaps),
connected components (`cv2.connectedComponentsWithStats`), then the largest component above a
minimum area. Near the grasp the hand covers part of the cube and can cut its blob in two
(paper 000: "severe occlusion of the object"), so components whose bounding boxes lie within a
few pixels of the largest one are merged into its bounding box.

Pixel convention (OpenCV, as `CameraIntrinsics`): pixel i covers [i - 0.5, i + 0.5], so a box of
pixel columns x .. x + w - 1 spans u from x - 0.5 to x + w - 0.5.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class BlobConfig:
    """Thresholds of the blue blob detector (OpenCV HSV: H 0..179, S and V 0..255)."""

    # The cube's rgba (0.10, 0.25, 0.85) has hue 228 deg = 114 in OpenCV units; its shaded faces
    # keep the hue and lose value. +/- 14 keeps the table (hue ~ 20), the robot's grey shell
    # (low saturation) and the dark grey fingers (S ~ 55) out.
    hue_min: int = 100
    hue_max: int = 128
    sat_min: int = 120  # the cube's faces have S ~ 225; grey parts < 70
    val_min: int = 40  # the darkest (side) face under the scene's light has V ~ 110
    open_px: int = 3  # opening kernel: removes isolated noise pixels
    close_px: int = 3  # closing kernel: fills one-pixel gaps at face edges
    min_area_px: int = 25  # smaller blobs are noise or a sliver of cube: "lost"
    merge_gap_px: int = 6  # components within this gap of the largest belong to it (occlusion)
    merge_min_area_px: int = 4  # ... if at least this large


@dataclass(frozen=True)
class Blob:
    """A detected blob: bounding box in pixel indices, its area and how many components form it."""

    x: int
    y: int
    w: int
    h: int
    area: int
    n_components: int = 1

    @property
    def bbox(self) -> tuple[int, int, int, int]:
        return (self.x, self.y, self.w, self.h)

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(u_min, v_min, u_max, v_max) of the box's outer pixel edges, in image coordinates."""
        return (self.x - 0.5, self.y - 0.5, self.x + self.w - 0.5, self.y + self.h - 0.5)

    @property
    def bottom_centre(self) -> np.ndarray:
        """Centre of the bounding box's bottom line (paper 000's goal before the offset)."""
        u0, _, u1, v1 = self.extent
        return np.array([0.5 * (u0 + u1), v1])


def blue_mask(image_rgb: np.ndarray, cfg: BlobConfig = BlobConfig()) -> np.ndarray:
    """Binary mask (uint8 0/255) of the cube's colour, cleaned by opening then closing."""
    hsv = cv2.cvtColor(image_rgb, cv2.COLOR_RGB2HSV)
    lo = np.array([cfg.hue_min, cfg.sat_min, cfg.val_min], dtype=np.uint8)
    hi = np.array([cfg.hue_max, 255, 255], dtype=np.uint8)
    mask = cv2.inRange(hsv, lo, hi)
    if cfg.open_px > 1:
        k = cv2.getStructuringElement(cv2.MORPH_RECT, (cfg.open_px, cfg.open_px))
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, k)
    if cfg.close_px > 1:
        k = cv2.getStructuringElement(cv2.MORPH_RECT, (cfg.close_px, cfg.close_px))
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, k)
    return mask


def _gap(a: np.ndarray, b: np.ndarray) -> float:
    """Chebyshev gap (px) between two boxes (x, y, w, h); 0 if they touch or overlap."""
    dx = max(a[0] - (b[0] + b[2]), b[0] - (a[0] + a[2]), 0)
    dy = max(a[1] - (b[1] + b[3]), b[1] - (a[1] + a[3]), 0)
    return float(max(dx, dy))


def detect_blob(image_rgb: np.ndarray, cfg: BlobConfig = BlobConfig()) -> Blob | None:
    """The cube's blob in an RGB image, or None when there is none (target lost)."""
    mask = blue_mask(image_rgb, cfg)
    n, _, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if n <= 1:
        return None
    stats = stats[1:]  # drop the background
    areas = stats[:, cv2.CC_STAT_AREA]
    i = int(np.argmax(areas))
    if areas[i] < cfg.min_area_px:
        return None
    box = stats[i, :4].astype(int).copy()
    area = int(areas[i])
    used = {i}
    grown = True
    while grown:  # merge transitively: a split blob may come in several pieces
        grown = False
        for j in range(len(stats)):
            if j in used or areas[j] < cfg.merge_min_area_px:
                continue
            if _gap(box, stats[j, :4]) <= cfg.merge_gap_px:
                x0 = min(box[0], stats[j, 0])
                y0 = min(box[1], stats[j, 1])
                x1 = max(box[0] + box[2], stats[j, 0] + stats[j, 2])
                y1 = max(box[1] + box[3], stats[j, 1] + stats[j, 3])
                box = np.array([x0, y0, x1 - x0, y1 - y0])
                area += int(areas[j])
                used.add(j)
                grown = True
    return Blob(int(box[0]), int(box[1]), int(box[2]), int(box[3]), area, len(used))


def blob_from_points(uv: np.ndarray, width: int, height: int) -> Blob | None:
    """The box of the pixels a renderer would fill for a convex shape with these projected
    vertices (e.g. the cube's 8 corners, `oracle` mode): pixels whose centre lies within the
    points' extent, clipped to the image; None when the box is outside the image."""
    uv = np.asarray(uv, dtype=float).reshape(-1, 2)
    x0 = int(np.ceil(uv[:, 0].min()))
    y0 = int(np.ceil(uv[:, 1].min()))
    x1 = int(np.floor(uv[:, 0].max())) + 1  # exclusive
    y1 = int(np.floor(uv[:, 1].max())) + 1
    x0, y0 = max(x0, 0), max(y0, 0)
    x1, y1 = min(x1, width), min(y1, height)
    if x1 <= x0 or y1 <= y0:
        return None
    return Blob(x0, y0, x1 - x0, y1 - y0, (x1 - x0) * (y1 - y0), 1)
