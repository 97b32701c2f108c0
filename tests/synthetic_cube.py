"""Synthetic images of a texture-less box for the edge-tracker tests (OpenCV only, no MuJoCo).

The visible faces are filled with cv2.fillConvexPoly (LINE_AA) at ``supersample`` x the
resolution and the result is area-averaged down (cv2.INTER_AREA), which gives a close-to-exact
coverage antialiasing. cv2's LINE_AA fill dilates polygons by ~0.6 px, so polygons are shrunk
by that much at the high resolution; the residual edge bias is ~0.02 px at the output
resolution. Pixel centres follow OpenCV / ``CameraIntrinsics`` (pixel i's centre at i).

Images are RGB (like MuJoCo renders). ``python tests/synthetic_cube.py`` runs the benchmark.
"""

from __future__ import annotations

import cv2
import numpy as np
import pinocchio as pin

from naograsp.perception.camera import CameraIntrinsics
from naograsp.perception.edges import BoxModel

# Blue shades for the faces along x, y, z (opposite faces are never seen together), RGB.
FACE_COLORS = ((40, 60, 160), (70, 95, 195), (110, 135, 225))
TABLE_COLOR = (205, 195, 175)
AA_DILATION_PX = 0.63  # cv2 LINE_AA polygon dilation (0.57-0.70 px depending on orientation)


def _shrink_polygon(pts: np.ndarray, delta: float) -> np.ndarray:
    """Offset a convex polygon (n, 2) inwards by ``delta``."""
    n = len(pts)
    area2 = np.sum(pts[:, 0] * np.roll(pts[:, 1], -1) - np.roll(pts[:, 0], -1) * pts[:, 1])
    d = np.roll(pts, -1, axis=0) - pts
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    inward = np.stack([-d[:, 1], d[:, 0]], axis=1) * np.sign(area2)
    p = pts + delta * inward  # a point on each offset edge line
    out = np.empty_like(pts)
    for i in range(n):
        j = i - 1  # vertex i is the intersection of offset edges i-1 and i
        A = np.stack([d[j], -d[i]], axis=1)
        if abs(np.linalg.det(A)) < 1e-9:
            out[i] = pts[i] + delta * inward[i]
            continue
        s = np.linalg.solve(A, p[i] - p[j])
        out[i] = p[j] + s[0] * d[j]
    return out


def render_cube(
    intrinsics: CameraIntrinsics,
    cMo: np.ndarray,
    size: float | tuple[float, float, float] = 0.04,
    *,
    face_colors=FACE_COLORS,
    background=TABLE_COLOR,
    noise_std: float = 2.0,
    texture_amplitude: float = 6.0,
    occluder: tuple[int, int, int, int] | None = None,
    occluder_color=(120, 110, 100),
    supersample: int = 4,
    seed: int = 0,
) -> np.ndarray:
    """RGB uint8 image of the box at ``cMo`` (object -> camera optical frame).

    ``occluder = (x0, y0, x1, y1)`` paints a rectangle in front of the box."""
    W, H, S = intrinsics.width, intrinsics.height, supersample
    rng = np.random.default_rng(seed)
    bg = np.empty((H, W, 3), np.float32)
    bg[:] = np.asarray(background, np.float32)
    if texture_amplitude > 0:
        blotches = rng.normal(0.0, 1.0, (H // 16 + 1, W // 16 + 1)).astype(np.float32)
        blotches = cv2.resize(blotches, (W, H), interpolation=cv2.INTER_CUBIC)
        bg += texture_amplitude * blotches[:, :, None]
    img8 = np.clip(np.round(bg), 0, 255).astype(np.uint8)
    model = BoxModel(size)
    R, t = cMo[:3, :3], cMo[:3, 3]
    corners_c = model.corners @ R.T + t
    if np.all(corners_c[:, 2] > 1e-3):
        uv = intrinsics.project(corners_c)
        # Only the box's bounding rectangle is rendered at the high resolution.
        x0 = int(np.clip(np.floor(uv[:, 0].min()) - 2, 0, W))
        y0 = int(np.clip(np.floor(uv[:, 1].min()) - 2, 0, H))
        x1 = int(np.clip(np.ceil(uv[:, 0].max()) + 3, 0, W))
        y1 = int(np.clip(np.ceil(uv[:, 1].max()) + 3, 0, H))
        if x1 > x0 and y1 > y0:
            roi = img8[y0:y1, x0:x1]
            hi = cv2.resize(roi, None, fx=S, fy=S, interpolation=cv2.INTER_NEAREST)
            for f in np.flatnonzero(model.visible_faces(cMo, 89.9)):
                poly = (uv[model.faces[f]] - [x0, y0] + 0.5) * S - 0.5
                poly = _shrink_polygon(poly, AA_DILATION_PX)
                color = tuple(int(c) for c in face_colors[f // 2])
                pts = np.round(np.clip(poly, -1e5, 1e5) * 16).astype(np.int32)
                cv2.fillConvexPoly(hi, pts, color, lineType=cv2.LINE_AA, shift=4)
            img8[y0:y1, x0:x1] = cv2.resize(hi, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
    img = img8.astype(np.float32)
    if occluder is not None:
        x0, y0, x1, y1 = occluder
        img[max(y0, 0) : max(y1, 0), max(x0, 0) : max(x1, 0)] = occluder_color
    if noise_std > 0:
        img += rng.normal(0.0, noise_std, img.shape).astype(np.float32)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def rot(axis, angle_deg: float) -> np.ndarray:
    a = np.asarray(axis, dtype=float)
    return pin.exp3(a / np.linalg.norm(a) * np.deg2rad(angle_deg))


def table_pose(
    distance: float = 0.25,
    elevation_deg: float = 35.0,
    yaw_deg: float = 30.0,
    offset_xy: tuple[float, float] = (0.0, 0.0),
) -> np.ndarray:
    """cMo of a box on a table seen from ``elevation_deg`` above, turned by ``yaw_deg`` about
    its vertical axis (three faces visible), ``distance`` m in front of the camera."""
    # Object x right, y away from the camera, z up (= -y of the optical frame).
    R0 = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    R = rot([1, 0, 0], elevation_deg) @ R0 @ rot([0, 0, 1], yaw_deg)
    M = np.eye(4)
    M[:3, :3] = R
    M[:3, 3] = [offset_xy[0], offset_xy[1], distance]
    return M


def perturb(cMo: np.ndarray, dt_m: float, dr_deg: float, rng: np.random.Generator) -> np.ndarray:
    """cMo with a translation error of exactly ``dt_m`` and a rotation error of ``dr_deg``
    (about the object centre), in random directions."""
    u = rng.normal(size=3)
    u *= dt_m / np.linalg.norm(u)
    a = rng.normal(size=3)
    M = cMo.copy()
    M[:3, :3] = rot(a, dr_deg) @ cMo[:3, :3]
    M[:3, 3] = cMo[:3, 3] + u
    return M


def pose_error(A: np.ndarray, B: np.ndarray) -> tuple[float, float]:
    """(translation error in mm, rotation error in deg)."""
    dt = float(np.linalg.norm(A[:3, 3] - B[:3, 3])) * 1000.0
    dr = float(np.rad2deg(np.linalg.norm(pin.log3(A[:3, :3] @ B[:3, :3].T))))
    return dt, dr


def moving_sequence(n: int, start: np.ndarray, step_m: float = 0.002, step_deg: float = 1.0):
    """Poses translating ``step_m`` and rotating ``step_deg`` (about a fixed axis through the
    object centre) per frame."""
    v = np.array([1.0, 0.4, -0.3])
    v *= step_m / np.linalg.norm(v)
    dR = rot([0.3, 1.0, 0.2], step_deg)
    poses = [start.copy()]
    for _ in range(n - 1):
        M = poses[-1].copy()
        M[:3, :3] = dR @ M[:3, :3]
        M[:3, 3] = M[:3, 3] + v
        poses.append(M)
    return poses


def benchmark(n_frames: int = 100) -> None:
    """Median per-frame track() time at 320x240 on a moving 4 cm cube at 0.25 m."""
    import time

    from naograsp.perception.edges import EdgeTracker

    cam = CameraIntrinsics.nao(320, 240)
    poses = moving_sequence(n_frames, table_pose(0.25), step_m=0.0005, step_deg=0.3)
    images = [render_cube(cam, M, seed=i) for i, M in enumerate(poses)]
    tracker = EdgeTracker(BoxModel(0.04), cam)
    tracker.init(poses[0], images[0])
    times, errs, res = [], [], None
    for M, img in zip(poses, images, strict=True):
        t0 = time.perf_counter()
        res = tracker.track(img)
        times.append(time.perf_counter() - t0)
        errs.append(pose_error(res.cMo, M))
    e = np.array(errs)
    print(
        f"{n_frames} frames: median {1000 * np.median(times):.2f} ms/frame "
        f"(p90 {1000 * np.percentile(times, 90):.2f}), sites {res.n_sites}, "
        f"iterations {res.iterations}, max error {e[:, 0].max():.2f} mm / {e[:, 1].max():.2f} deg, "
        f"stats {tracker.stats()}"
    )


if __name__ == "__main__":
    benchmark()
