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
from functools import lru_cache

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


@lru_cache(maxsize=8)
def _mask_params(
    cfg: BlobConfig,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
    """(HSV lower bound, upper bound, opening kernel, closing kernel) of a configuration."""
    lo = np.array([cfg.hue_min, cfg.sat_min, cfg.val_min], dtype=np.uint8)
    hi = np.array([cfg.hue_max, 255, 255], dtype=np.uint8)
    k_open = (
        cv2.getStructuringElement(cv2.MORPH_RECT, (cfg.open_px, cfg.open_px))
        if cfg.open_px > 1
        else None
    )
    k_close = (
        cv2.getStructuringElement(cv2.MORPH_RECT, (cfg.close_px, cfg.close_px))
        if cfg.close_px > 1
        else None
    )
    return lo, hi, k_open, k_close


def blue_mask(image_rgb: np.ndarray, cfg: BlobConfig = BlobConfig()) -> np.ndarray:
    """Binary mask (uint8 0/255) of the cube's colour, cleaned by opening then closing."""
    lo, hi, k_open, k_close = _mask_params(cfg)
    hsv = cv2.cvtColor(image_rgb, cv2.COLOR_RGB2HSV)
    mask = cv2.inRange(hsv, lo, hi)
    if k_open is not None:
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, k_open)
    if k_close is not None:
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, k_close)
    return mask


def _morphology_reach(cfg: BlobConfig) -> int:
    """How far (px) the cleaning of :func:`blue_mask` reaches: opening and closing are two
    erosions/dilations each, every one spreading by half its kernel."""
    r = 0
    for k in (cfg.open_px, cfg.close_px):
        if k > 1:
            r += 2 * (k // 2)
    return r


def _components(mask: np.ndarray) -> np.ndarray:
    """Stats (x, y, w, h, area) of the mask's 8-connected components, background dropped."""
    _, _, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    return stats[1:]


def _select(stats: np.ndarray, cfg: BlobConfig) -> tuple[list[int], int, int, bool] | None:
    """The blob among components ``stats``: the largest one above ``min_area_px``, grown by the
    components within ``merge_gap_px`` of its box (transitively). Returns (box [x, y, w, h],
    area, number of components, whether the largest area was tied) or None."""
    if len(stats) == 0:
        return None
    areas = stats[:, cv2.CC_STAT_AREA]
    i = int(np.argmax(areas))
    if areas[i] < cfg.min_area_px:
        return None
    tied = bool(np.count_nonzero(areas == areas[i]) > 1)
    rows = stats.tolist()
    bx, by, bw, bh, area = rows[i]
    x0, y0, x1, y1 = bx, by, bx + bw, by + bh
    used = {i}
    gap, min_area = cfg.merge_gap_px, cfg.merge_min_area_px
    grown = len(rows) > 1
    while grown:  # merge transitively: a split blob may come in several pieces
        grown = False
        for j, (sx, sy, sw, sh, sa) in enumerate(rows):
            if j in used or sa < min_area:
                continue
            # Chebyshev gap between the boxes (0 if they touch or overlap).
            g = max(x0 - (sx + sw), sx - x1, y0 - (sy + sh), sy - y1, 0)
            if g <= gap:
                x0, y0 = min(x0, sx), min(y0, sy)
                x1, y1 = max(x1, sx + sw), max(y1, sy + sh)
                area += sa
                used.add(j)
                grown = True
    return [x0, y0, x1 - x0, y1 - y0], int(area), len(used), tied


def detect_blob(image_rgb: np.ndarray, cfg: BlobConfig = BlobConfig()) -> Blob | None:
    """The cube's blob in an RGB image, or None when there is none (target lost).

    The connected components are labelled inside the bounding rectangle of the mask's pixels
    only (the same components, at a fraction of the cost); when the largest area is tied the
    whole mask is labelled, so that the choice between equal pieces is the full labelling's."""
    mask = blue_mask(image_rgb, cfg)
    x0, y0, w, h = cv2.boundingRect(mask)
    if w == 0 or h == 0:
        return None
    sel = _select(_components(mask[y0 : y0 + h, x0 : x0 + w]), cfg)
    if sel is not None and sel[3]:
        x0 = y0 = 0
        sel = _select(_components(mask), cfg)
    if sel is None:
        return None
    (x, y, w, h), area, n, _ = sel
    return Blob(x + x0, y + y0, w, h, area, n)


class BlobDetector:
    """:func:`detect_blob` frame after frame, on a region of interest when it can.

    The cube moves little between two frames, so the colour conversion, the morphology and the
    connected components run on the previous blob's box grown by ``max(roi_margin_px, half its
    larger side)`` on each side. The answer is the full-image one because the ROI is only trusted
    when

    * it holds a blob (none, or only pieces below ``min_area_px``: the full image is searched);
    * no component comes within the morphology's reach (+1 px) of an ROI side that is not an
      image side (a component cut by the ROI, or one whose mask the cut changed, sends the frame
      to the full image);
    * the blob's box grown by ``merge_gap_px`` keeps the same distance from those sides (every
      piece the full image would merge into the blob is then inside the ROI, whole);
    * the largest area is not tied (the full image's choice between equal pieces follows its
      label order).

    What it cannot see is a bigger blue component entirely outside the ROI (the scene has one
    blue object, whose pieces stay within the margin of each other). ``roi_margin_px = None``
    always searches the full image. ``roi_frames`` / ``full_frames`` count the two paths.
    """

    def __init__(self, config: BlobConfig = BlobConfig(), roi_margin_px: int | None = 24) -> None:
        self.config = config
        self.roi_margin_px = roi_margin_px
        self._guard = _morphology_reach(config) + 1
        self._prev: Blob | None = None
        self.roi_frames = 0
        self.full_frames = 0

    def reset(self) -> None:
        """Forget the previous blob: the next frame is searched whole."""
        self._prev = None

    def detect(self, image_rgb: np.ndarray) -> Blob | None:
        blob = None
        if self._prev is not None and self.roi_margin_px is not None:
            blob = self._detect_roi(image_rgb, self._prev)
        if blob is None:
            blob = detect_blob(image_rgb, self.config)
            self.full_frames += 1
        else:
            self.roi_frames += 1
        self._prev = blob
        return blob

    def _detect_roi(self, image_rgb: np.ndarray, prev: Blob) -> Blob | None:
        """The blob from the ROI around ``prev``, or None when the ROI cannot be trusted."""
        cfg, guard = self.config, self._guard
        H, W = image_rgb.shape[:2]
        m = max(int(self.roi_margin_px), max(prev.w, prev.h) // 2)
        x0, y0 = max(prev.x - m, 0), max(prev.y - m, 0)
        x1, y1 = min(prev.x + prev.w + m, W), min(prev.y + prev.h + m, H)
        if x0 == 0 and y0 == 0 and x1 == W and y1 == H:
            return None  # the ROI is the image
        mask = blue_mask(image_rgb[y0:y1, x0:x1], cfg)
        # Trusted pixels, in ROI coordinates: [lx, hx) x [ly, hy). An ROI side on the image side
        # is exact (the same border as the full image's).
        big = 1 << 30
        lx = guard if x0 > 0 else -big
        ly = guard if y0 > 0 else -big
        hx = (x1 - x0) - guard if x1 < W else big
        hy = (y1 - y0) - guard if y1 < H else big
        # Every component inside the trusted part: the mask's bounding rectangle is.
        bx, by, bw, bh = cv2.boundingRect(mask)
        if bw == 0 or bx < lx or by < ly or bx + bw > hx or by + bh > hy:
            return None
        sel = _select(_components(mask[by : by + bh, bx : bx + bw]), cfg)
        if sel is None or sel[3]:
            return None
        (x, y, w, h), area, n, _ = sel
        x, y, g = x + bx, y + by, cfg.merge_gap_px
        if x - g < lx or y - g < ly or x + w + g > hx or y + h + g > hy:
            return None
        return Blob(x + x0, y + y0, w, h, area, n)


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
