"""Paper 000's geometry between the table plane and the image: the camera's view of table points,
the cube's footprint centre ``C(b)`` from the bounding box's bottom line (``"ray"`` and
``"fit"`` goal models), and the oracle's box."""

from __future__ import annotations

import numpy as np

from naograsp.control.linalg import inv, norm
from naograsp.perception.blob import Blob, blob_from_points
from naograsp.perception.camera import CameraIntrinsics
from naograsp.perception.table_plane import TablePlane


class CameraView:
    """The bottom camera's kinematic pose (torso frame) and intrinsics: table points -> pixels."""

    def __init__(self, T_torso_cam: np.ndarray, K: CameraIntrinsics) -> None:
        self.T = np.asarray(T_torso_cam, dtype=float)
        self.T_inv = inv(self.T)
        self.K = K

    def project(self, p_torso: np.ndarray) -> np.ndarray:
        """Pixels (u, v) of torso-frame point(s) (..., 3)."""
        p = np.asarray(p_torso, dtype=float)
        pc = p @ self.T_inv[:3, :3].T + self.T_inv[:3, 3]
        return self.K.project(pc)

    def ray(self, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Origin and unit direction (torso frame) of the viewing ray through pixel ``uv``."""
        xy = self.K.to_normalized(np.asarray(uv, dtype=float))
        d = self.T[:3, :3] @ np.array([xy[0], xy[1], 1.0])
        return self.T[:3, 3].copy(), d / norm(d)


def footprint_centre(
    b: np.ndarray, view: CameraView, plane: TablePlane, cube_size: float, factor: float
) -> np.ndarray | None:
    """``C(b)``: the table point under the cube's centre, from the bounding box's bottom-line
    centre ``b``. The bottom line is the image of the footprint's point nearest the camera (a
    camera above the table sees higher points higher in the image); the centre lies
    ``factor x cube_size`` beyond it along the horizontal viewing direction (0.5 for a face
    seen square on, 0.707 for a corner; 0.65 covers the cube yaws of a trial with an error
    below 2 mm)."""
    o, d = view.ray(b)
    B = plane.intersect_ray(o, d)
    if B is None:
        return None
    dh = d - (d @ plane.normal) * plane.normal
    dh /= norm(dh)
    return B + factor * cube_size * dh


_CORNER_I = np.repeat([-1.0, 1.0], 4)[:, None]
_CORNER_J = np.tile(np.repeat([-1.0, 1.0], 2), 2)[:, None]
_CORNER_K = np.tile([0.0, 1.0], 4)[:, None]


def _cube_corners(xy: np.ndarray, psi: float, plane: TablePlane, cube_size: float) -> np.ndarray:
    """The 8 corners (torso frame) of a cube of edge ``cube_size`` resting on the plane, its
    footprint centre at in-plane coordinates ``xy`` and yawed by ``psi`` about the normal."""
    E, n = plane.basis, plane.normal
    centre = plane.offset * n + E @ np.asarray(xy, dtype=float)
    c, s_ = np.cos(psi), np.sin(psi)
    h = cube_size / 2.0
    ax = E @ np.array([c, s_]) * h
    ay = E @ np.array([-s_, c]) * h
    # = [centre + i * ax + j * ay + k * cube_size * n for i in (-1, 1) for j in (-1, 1)
    #    for k in (0, 1)]: the same sums, all corners at once
    out = centre + _CORNER_I * ax
    out += _CORNER_J * ay
    out += (_CORNER_K * cube_size) * n
    return out


def predicted_extent(
    xy: np.ndarray, psi: float, plane: TablePlane, view: CameraView, cube_size: float
) -> np.ndarray:
    """(u_min, u_max, v_min, v_max) of the image of such a cube."""
    uv = view.project(_cube_corners(xy, psi, plane, cube_size))
    lo, hi = uv.min(axis=0), uv.max(axis=0)
    return np.array([lo[0], hi[0], lo[1], hi[1]])


def fit_footprint(
    blob: Blob,
    view: CameraView,
    plane: TablePlane,
    cube_size: float,
    guess: np.ndarray,
    psi_guesses: tuple[float, ...] = (0.0, np.pi / 8, np.pi / 4, 3 * np.pi / 8),
    iterations: int = 8,
) -> tuple[np.ndarray, float, float] | None:
    """The footprint centre of the cube consistent with the bounding box's *bottom line*.

    The bottom line's two ends and height, ``(u_min, u_max, v_max)``, are three measurements;
    a cube of known edge resting on the estimated plane has three unknowns, its in-plane
    position and its yaw. Gauss-Newton on them (a few yaw starts: the box is nearly the same for
    ``psi`` and ``-psi`` and has period 90 deg). The top line is not used: near the grasp the hand
    covers the cube's top first. A side touching the image border is clipped and dropped; with
    fewer than three sides the yaw is held at its guess; with the bottom clipped the top line
    stands in. Returns (in-plane centre, yaw, rms residual px) or None."""
    K = view.K
    u0, v0, u1, v1 = blob.extent
    meas = np.array([u0, u1, v0, v1])
    valid = np.array([blob.x > 0, blob.x + blob.w < K.width, False, blob.y + blob.h < K.height])
    if not valid[3]:
        valid[2] = blob.y > 0  # bottom clipped: the top line is all there is
    if valid.sum() < 2:
        return None
    fit_psi = valid.sum() >= 3
    best: tuple[np.ndarray, float, float] | None = None
    for psi0 in psi_guesses if fit_psi else psi_guesses[:1]:
        th = np.array([guess[0], guess[1], psi0])
        for _ in range(iterations):
            r = predicted_extent(th[:2], th[2], plane, view, cube_size)[valid] - meas[valid]
            J = np.zeros((int(valid.sum()), 3))
            for k, hstep in enumerate((1e-4, 1e-4, 1e-3)):
                d = np.zeros(3)
                d[k] = hstep
                rk = predicted_extent(th[:2] + d[:2], th[2] + d[2], plane, view, cube_size)
                J[:, k] = (rk[valid] - meas[valid] - r) / hstep
            if not fit_psi:
                J[:, 2] = 0.0
            H = J.T @ J + np.diag([1e-2, 1e-2, 1e-1 if fit_psi else 1e6])
            step = np.linalg.solve(H, -J.T @ r)
            step[:2] = np.clip(step[:2], -0.02, 0.02)
            th = th + step
            if norm(step[:2]) < 1e-5:
                break
        r = predicted_extent(th[:2], th[2], plane, view, cube_size)[valid] - meas[valid]
        rms = float(np.sqrt(np.mean(r**2)))
        if best is None or rms < best[2]:
            best = (th[:2].copy(), float(th[2]), rms)
    return best


def blob_from_oracle(cMo: np.ndarray, K: CameraIntrinsics, cube_size: float) -> Blob | None:
    """ORACLE: the blob's box is the box of the cube's 8 true corners projected in the image."""
    h = cube_size / 2.0
    c = np.array([[x, y, z] for x in (-h, h) for y in (-h, h) for z in (-h, h)])
    pc = c @ cMo[:3, :3].T + cMo[:3, 3]
    if np.any(pc[:, 2] <= 1e-3):
        return None
    return blob_from_points(K.project(pc), K.width, K.height)
