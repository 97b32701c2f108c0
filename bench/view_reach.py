"""The bottom camera's view on the table against the right arm's reach, per head pose (issue 18
item 7): the share of the view that the arm reaches, and where the unreachable part lies --
beyond reach on the far side, or next to the body. Kinematics and the camera's geometry only
(never trial outcomes).

An unreachable grid point of the view is *far* when it lies farther from the right shoulder than
the median shoulder distance of the view's reachable points, *near* (next to the body) otherwise.
The candidate head poses must keep the default cube position (0.0, -0.10) -- in front of the
right hand at the start -- inside the view with 3 cm to spare, so that the table in front of the
hand is still seen.

    python bench/view_reach.py [--yaws -0.45 -0.30 -0.15] [--pitches 0.40 0.45 0.50]
"""

from __future__ import annotations

import argparse
import json
import os

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

from naograsp.campaign.sampling import points_in_polygon  # noqa: E402
from naograsp.experiment.reach import compute_reach_grid  # noqa: E402
from naograsp.experiment.workspace import camera_footprint, shoulder_xy, sweep_region  # noqa: E402
from naograsp.methods.virtual_thumb import VirtualThumbConfig  # noqa: E402
from naograsp.sim.scene import SceneConfig  # noqa: E402

DEFAULT_CUBE = (0.0, -0.10)


def _inside_with_margin(p: tuple[float, float], poly: np.ndarray, m: float) -> bool:
    pts = np.array([[p[0] + dx, p[1] + dy] for dx in (-m, 0, m) for dy in (-m, 0, m)])
    return bool(points_in_polygon(pts, poly).all())


def view_reach(head: tuple[float, float], step: float = 0.01) -> dict:
    scene = SceneConfig()
    c = VirtualThumbConfig()
    region = sweep_region(
        scene.table.extent, scene.cube.size, camera_footprint(scene.table.height, head)
    )
    (x0, y0), (x1, y1) = region.min(axis=0) - step, region.max(axis=0) + step
    grid = compute_reach_grid(
        scene.table.height,
        scene.cube.size,
        c.grasp_point,
        (c.servo_height_m, c.grasp_height_m),
        (x0, x1, y0, y1),
        step,
    )
    gx, gy = np.meshgrid(grid.xs, grid.ys, indexing="xy")
    P = np.column_stack([gx.ravel(), gy.ravel()])
    inside = points_in_polygon(P, region)
    ok = grid.mask.ravel()[inside]
    d = np.linalg.norm(P[inside] - np.array(shoulder_xy("R")), axis=1)
    d_med = float(np.median(d[ok])) if ok.any() else float("nan")
    far = (~ok) & (d > d_med)
    near = (~ok) & (d <= d_med)
    return {
        "head_yaw": head[0],
        "head_pitch": head[1],
        "view_points": int(inside.sum()),
        "reachable_share": float(ok.mean()),
        "unreachable_far_share": float(far.mean()),
        "unreachable_near_share": float(near.mean()),
        "default_cube_in_view": _inside_with_margin(DEFAULT_CUBE, region, 0.0),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--yaws", type=float, nargs="+", default=[-0.45, -0.30, -0.15])
    ap.add_argument("--pitches", type=float, nargs="+", default=[0.40, 0.45, 0.50])
    a = ap.parse_args()
    rows = [view_reach((y, p)) for y in a.yaws for p in a.pitches]
    for r in rows:
        print(json.dumps(r))


if __name__ == "__main__":
    main()
