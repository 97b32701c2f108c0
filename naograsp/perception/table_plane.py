"""The table plane from joint sensor readings (paper 000, "Parallel planes recovered from joint
sensor readings").

The paper assumes the table is parallel to the ground, and the ground is measured by the 3D
orientation of Nao's feet: with ``T_T^R`` the transform from the torso to the right foot (from the
encoders, through the kinematic model), the ground normal is the sole's z axis expressed in the
torso frame, and the table plane is that plane shifted by the table's height along it. Everything
here is computed from encoder readings and the kinematic model only; the ground truth enters only
`table_plane_study`, which measures how wrong the estimate is (the paper's 4.8 deg +/- 1.6 deg).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from naograsp.control.linalg import cross3
from naograsp.kinematics.model import NaoKinematics

SOLE_FRAME = "r_sole"


def estimate_table_plane(
    kin: NaoKinematics, q: np.ndarray, table_height: float
) -> tuple[np.ndarray, float]:
    """Paper 000: the table plane parallel to the right sole, ``table_height`` above it.

    ``q`` is the full model configuration (``kin.full_configuration(names, encoder readings)``).
    Returns ``(n, d)`` in the torso frame: the unit normal ``n`` (the sole's z axis, pointing up)
    and the offset ``d`` such that the table plane is ``{p : n . p = d}``."""
    kin.update(q)
    T = kin.pose(SOLE_FRAME)  # ^T T_R: the right sole in the torso frame
    n = T[:3, 2] / np.linalg.norm(T[:3, 2])
    d = float(n @ T[:3, 3]) + float(table_height)
    return n, d


def angle_between(n1: np.ndarray, n2: np.ndarray) -> float:
    """Angle between two vectors in degrees (the paper's ``angle(n_gr, n_tb)``)."""
    a, b = np.asarray(n1, dtype=float), np.asarray(n2, dtype=float)
    c = float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


@dataclass(frozen=True)
class TablePlane:
    """The estimated table plane ``{p : n . p = d}`` in the torso frame, with an in-plane basis.

    ``e1`` is the torso's x axis (forward) projected onto the plane, ``e2 = n x e1`` (left): the
    2D coordinates of the hand motion "in the plane parallel to the table" (paper 000, cyan
    plane of Fig. 1(a))."""

    normal: np.ndarray
    offset: float

    @classmethod
    def from_encoders(cls, kin: NaoKinematics, q: np.ndarray, table_height: float) -> TablePlane:
        n, d = estimate_table_plane(kin, q, table_height)
        return cls(n, d)

    @cached_property
    def basis(self) -> np.ndarray:
        """3x2 matrix [e1 e2] of orthonormal in-plane directions (torso frame); computed once (the
        plane does not change after its estimation) and read-only."""
        n = self.normal
        e1 = np.array([1.0, 0.0, 0.0]) - n[0] * n
        e1 /= np.linalg.norm(e1)
        E = np.column_stack([e1, cross3(n, e1)])
        E.setflags(write=False)
        return E

    def height(self, p: np.ndarray) -> np.ndarray:
        """Signed height of point(s) ``p`` (..., 3) above the plane (m)."""
        return np.asarray(p, dtype=float) @ self.normal - self.offset

    def project(self, p: np.ndarray) -> np.ndarray:
        """Orthogonal projection of point(s) onto the plane (the paper's virtual thumb for the
        thumb tip)."""
        p = np.asarray(p, dtype=float)
        return p - self.height(p)[..., None] * self.normal

    def intersect_ray(self, origin: np.ndarray, direction: np.ndarray) -> np.ndarray | None:
        """Where the ray ``origin + t direction`` (t > 0) meets the plane, or None."""
        denom = float(self.normal @ direction)
        if abs(denom) < 1e-9:
            return None
        t = (self.offset - float(self.normal @ origin)) / denom
        if t <= 0:
            return None
        return np.asarray(origin, dtype=float) + t * np.asarray(direction, dtype=float)
