"""Grey levels and Sobel gradients of image cut-outs, for the moving-edge search.

Paper 001, section III-B: the moving edges (ViSP's vpMe) are searched on the image gradient
along the projected model edges' normals. Only the rectangle around a frame's sites, padded
beyond the search range (``moving_edges.search_sites``), is converted to grey levels and
differentiated.

Pixel coordinates follow OpenCV (pixel ``i``'s centre at ``i``), like ``camera.CameraIntrinsics``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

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
    """Sobel gradients of the image rectangle [x0, x0+w) x [y0, y0+h).

    The gradient in grey levels per pixel is ``scale`` times the stored ``gx``, ``gy`` (``scale``
    is 1 for ``gradient_patch``'s normalised float32 gradients, a power of two for its raw
    integer ones)."""

    gx: np.ndarray
    gy: np.ndarray
    x0: int
    y0: int
    scale: float = 1.0
    _stacked: np.ndarray | None = field(default=None, init=False, repr=False, compare=False)

    @property
    def shape(self) -> tuple[int, int]:
        return self.gx.shape

    def stacked(self) -> np.ndarray:
        """``gx`` then ``gy``, flattened into one float64 array: one gather samples both, and the
        (exact) conversion is made once instead of in every product of the samples."""
        if self._stacked is None:
            self._stacked = np.concatenate((self.gx.ravel(), self.gy.ravel()), dtype=np.float64)
        return self._stacked


def gradient_scale(ksize: int) -> float:
    """Grey levels per pixel of one unit of a raw ``ksize`` Sobel sum: ``2^-(2 ksize - 3)`` (a
    unit ramp sums to ``2^(2 ksize - 3)``; exact, a power of two)."""
    return 1.0 / float(2 ** (2 * ksize - 3))


def gradient_patch(
    gray: np.ndarray, roi: tuple[int, int, int, int], ksize: int = 3, raw: bool = False
) -> GradientPatch:
    """Sobel gradients of ``gray`` over ``roi = (x0, y0, x1, y1)`` (exclusive upper bounds).

    Gradients are normalised to grey levels per pixel (a unit ramp gives 1); with ``raw=True``
    they are the raw Sobel sums (int16 for ``ksize=3``) and ``GradientPatch.scale`` normalises
    them (exactly: it is a power of two)."""
    x0, y0, x1, y1 = roi
    return gradient_of(gray[y0:y1, x0:x1], x0, y0, ksize, raw)


def gradient_of(
    sub: np.ndarray, x0: int, y0: int, ksize: int = 3, raw: bool = False
) -> GradientPatch:
    """``gradient_patch`` of an already cut-out image rectangle ``sub`` whose top-left pixel is
    (x0, y0) in the image (pixels outside ``sub`` are not used: the border is replicated)."""
    scale = gradient_scale(ksize)
    if raw and ksize == 3 and sub.dtype == np.uint8:
        gx, gy = cv2.spatialGradient(sub, ksize=3, borderType=cv2.BORDER_REPLICATE)
        return GradientPatch(gx, gy, x0, y0, scale)
    s = 1.0 if raw else scale
    gx = cv2.Sobel(sub, cv2.CV_32F, 1, 0, ksize=ksize, scale=s, borderType=cv2.BORDER_REPLICATE)
    gy = cv2.Sobel(sub, cv2.CV_32F, 0, 1, ksize=ksize, scale=s, borderType=cv2.BORDER_REPLICATE)
    return GradientPatch(gx, gy, x0, y0, scale if raw else 1.0)


class LazyGray:
    """Grey levels of an image, converted only over the rectangles the searches read (the
    conversion is per pixel, so a cut-out is exactly the cut-out of the full conversion)."""

    def __init__(self, image: np.ndarray, rgb: bool) -> None:
        self.image = image
        self.rgb = rgb
        self.shape = image.shape[:2]
        self._full = image if image.ndim == 2 and image.dtype == np.uint8 else None
        self._roi: tuple[int, int, int, int] | None = None
        self._sub: np.ndarray | None = None

    def crop(self, x0: int, y0: int, x1: int, y1: int) -> np.ndarray:
        if self._full is not None:
            return self._full[y0:y1, x0:x1]
        if self._roi is None:
            self._roi = (x0, y0, x1, y1)
            # (a contiguous copy of the cut-out converts faster than the strided view)
            self._sub = to_gray(np.ascontiguousarray(self.image[y0:y1, x0:x1]), self.rgb)
            return self._sub
        a0, b0, a1, b1 = self._roi
        if a0 <= x0 and b0 <= y0 and x1 <= a1 and y1 <= b1:
            return self._sub[y0 - b0 : y1 - b0, x0 - a0 : x1 - a0]
        self._full = to_gray(self.image, self.rgb)  # several regions: convert it all once
        return self._full[y0:y1, x0:x1]
