"""Pinhole camera model in the optical-frame convention (z forward, x right, y down).

Nao's V5 cameras (MT9M114): HFOV 60.9 deg, principal point at the image centre, square pixels,
f = (W/2) / tan(HFOV/2) -> 272.2 px at 320x240 (nao-facts.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

NAO_HFOV_DEG = 60.9
RESOLUTIONS = {(160, 120), (320, 240), (640, 480)}


@dataclass(frozen=True)
class CameraIntrinsics:
    """Intrinsics of an undistorted pinhole camera, in pixels."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def nao(cls, width: int = 320, height: int = 240) -> CameraIntrinsics:
        """Nao's camera at a given resolution: f from the published HFOV, centred principal point."""
        f = (width / 2.0) / np.tan(np.deg2rad(NAO_HFOV_DEG) / 2.0)
        # Pixel indices follow OpenCV (pixel i's centre at i): a symmetric frustum's axis is at
        # (W-1)/2, (H-1)/2.
        return cls(width, height, f, f, (width - 1) / 2.0, (height - 1) / 2.0)

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def vfov_deg(self) -> float:
        return float(np.rad2deg(2.0 * np.arctan((self.height / 2.0) / self.fy)))

    def project(self, points_c: np.ndarray) -> np.ndarray:
        """Pixel coordinates (u, v) of 3D points given in the optical frame, shape (..., 3) -> (..., 2).

        Pixels follow OpenCV: u = fx x/z + cx, v = fy y/z + cy;
        so the image centre (W/2, H/2) is the optical axis, as in OpenCV."""
        p = np.asarray(points_c, dtype=float)
        if p.shape == (3,):  # one point: the same operations on Python floats
            x, y, z = p.tolist()
            if z != 0.0:
                return np.array([self.fx * x / z + self.cx, self.fy * y / z + self.cy])
        z = p[..., 2]
        out = np.empty(p.shape[:-1] + (2,))
        out[..., 0] = self.fx * p[..., 0] / z + self.cx
        out[..., 1] = self.fy * p[..., 1] / z + self.cy
        return out

    def to_normalized(self, uv: np.ndarray) -> np.ndarray:
        """Normalised image-plane coordinates (x, y) = (X/Z, Y/Z) of pixels (u, v)."""
        uv = np.asarray(uv, dtype=float)
        return np.stack([(uv[..., 0] - self.cx) / self.fx, (uv[..., 1] - self.cy) / self.fy], -1)

    def to_pixels(self, xy: np.ndarray) -> np.ndarray:
        """Pixels (u, v) of normalised image-plane coordinates (x, y)."""
        xy = np.asarray(xy, dtype=float)
        return np.stack([self.fx * xy[..., 0] + self.cx, self.fy * xy[..., 1] + self.cy], -1)

    def in_image(self, uv: np.ndarray, margin: float = 0.0) -> np.ndarray:
        uv = np.asarray(uv, dtype=float)
        return (
            (uv[..., 0] >= margin)
            & (uv[..., 0] <= self.width - margin)
            & (uv[..., 1] >= margin)
            & (uv[..., 1] <= self.height - margin)
        )
