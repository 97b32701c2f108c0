"""Drawing helpers for annotated camera frames, in the style of paper 000's Fig. 1(b): the blob's
bounding box, the virtual thumb as an orange dot, the table normal as an orange line from it.

All functions take and return RGB uint8 images (the input is not modified)."""

from __future__ import annotations

import cv2
import numpy as np

from naograsp.perception.blob import Blob

ORANGE = (255, 140, 0)
GREEN = (40, 220, 40)
CYAN = (0, 230, 230)
WHITE = (255, 255, 255)
RED = (230, 30, 30)
YELLOW = (255, 255, 0)

# What each mark of `annotate_frame` means, for a legend beside the saved frames
# (``naograsp.reports.trial_outputs``): (mark, RGB colour, meaning).
VIRTUAL_THUMB_LEGEND: tuple[tuple[str, tuple[int, int, int], str], ...] = (
    ("box", GREEN, "blob's bounding box"),
    ("dot", RED, "centre of the box's bottom line"),
    ("cross", CYAN, "goal s* (servo phase)"),
    ("dot", ORANGE, "virtual thumb: thumb tip on the table plane"),
    ("line", ORANGE, "table normal from the feet (5 cm)"),
)


def _pt(uv: np.ndarray) -> tuple[int, int] | None:
    uv = np.asarray(uv, dtype=float)
    if not np.all(np.isfinite(uv)) or np.any(np.abs(uv) > 1e5):
        return None
    return int(round(float(uv[0]))), int(round(float(uv[1])))


def draw_bbox(img: np.ndarray, blob: Blob, color=GREEN) -> np.ndarray:
    out = img.copy()
    cv2.rectangle(out, (blob.x, blob.y), (blob.x + blob.w - 1, blob.y + blob.h - 1), color, 1)
    return out


def draw_point(img: np.ndarray, uv: np.ndarray, color=ORANGE, radius: int = 4) -> np.ndarray:
    out = img.copy()
    p = _pt(uv)
    if p is not None:
        cv2.circle(out, p, radius, color, -1, lineType=cv2.LINE_AA)
    return out


def draw_cross(img: np.ndarray, uv: np.ndarray, color=CYAN, size: int = 5) -> np.ndarray:
    out = img.copy()
    p = _pt(uv)
    if p is not None:
        cv2.drawMarker(out, p, color, cv2.MARKER_CROSS, 2 * size, 1, cv2.LINE_AA)
    return out


def draw_line(img: np.ndarray, uv0: np.ndarray, uv1: np.ndarray, color=ORANGE) -> np.ndarray:
    out = img.copy()
    p0, p1 = _pt(uv0), _pt(uv1)
    if p0 is not None and p1 is not None:
        cv2.line(out, p0, p1, color, 2, lineType=cv2.LINE_AA)
    return out


def draw_label(img: np.ndarray, text: str, color=WHITE) -> np.ndarray:
    out = img.copy()
    cv2.putText(out, text, (4, 12), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (0, 0, 0), 2, cv2.LINE_AA)
    cv2.putText(out, text, (4, 12), cv2.FONT_HERSHEY_SIMPLEX, 0.38, color, 1, cv2.LINE_AA)
    return out


def annotate_frame(
    img: np.ndarray,
    blob: Blob | None = None,
    virtual_thumb: np.ndarray | None = None,
    normal_tip: np.ndarray | None = None,
    goal: np.ndarray | None = None,
    bottom_centre: np.ndarray | None = None,
    label: str = "",
) -> np.ndarray:
    """Fig. 1(b): bounding box (green), bottom-line centre (red), goal s* (cyan cross), table
    normal (orange line from the virtual thumb to the image of a point 5 cm along the estimated
    normal), virtual thumb (orange dot), and a label (phase; ORACLE in oracle mode)."""
    out = img
    if blob is not None:
        out = draw_bbox(out, blob)
    if bottom_centre is not None:
        out = draw_point(out, bottom_centre, RED, 2)
    if virtual_thumb is not None and normal_tip is not None:
        out = draw_line(out, virtual_thumb, normal_tip)
    if goal is not None:
        out = draw_cross(out, goal)
    if virtual_thumb is not None:
        out = draw_point(out, virtual_thumb)
    if label:
        out = draw_label(out, label)
    return out if out is not img else img.copy()
