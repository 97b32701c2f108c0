"""Why a grasp failed, from ground truth (scoring only: never a controller input).

``GraspWitness`` watches the simulated robot's hand command. When the hand starts to close it
reads, from the simulator's ground truth, the cube's offset from the grasp point in the hand's
frame -- along the fingers (the wrist x axis in the table plane), along the closing axis (the
horizontal perpendicular to it, wrist z side positive), and the grasp point's height above the
true table -- the cube's yaw to the closing axis (folded to 0-45 deg: the cube is symmetric by
90 deg), and, ``close_s`` later, how far the cube moved while the hand closed. A run that never
closes the hand is read at its end. With the method's table plane (``table_normal_torso``,
``table_offset_m``), the plane's error at the cube: estimated plane minus true table height
there (positive: the plane lies above the table).

``failure_cause`` names one cause per failed trial, by the first rule that applies:

1. ``reach``: the method declared ``unreachable``.
2. ``vision``: ``lost_target`` (the cube left the images, or the tracker lost it).
3. ``timeout``, ``sim_error``: the outcome itself.
4. ``along_fingers``, ``closing_axis``: the cube's offset along that axis outside its band
   (``ALONG_BAND_M``, ``CLOSING_BAND_M``; the larger overshoot, relative to its band, names it).
   First, because an offset in the plane also puts the descending hand on the cube's edge, which
   then reads as a grasp too high.
5. ``height``: the grasp point's height above the true table outside ``HEIGHT_BAND_M``.
6. ``pushed``: the cube moved more than ``PUSHED_M`` while the hand closed.
7. ``yaw``: the cube's yaw to the closing axis beyond ``YAW_BAND_DEG``.
8. ``other``: none of these (e.g. the cube slipped out during the lift).

The bands are the scripted grasp's (``bench/grasp_tolerance.py``, committed under
``results/grasp_tolerance``, ``summary.json``): through the nominal grasp point at the 22 mm
grasp height it held the cube at all four yaws 0-45 deg for offsets of -9..+6 mm along the fingers
(-9 is the scan's edge) and -3..+6 mm along the closing axis, and at every scanned grasp-point
height, 18-26 mm; each band reaches half a scan step (1.5 mm, 2 mm in height) beyond the
outermost held cells.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

HEIGHT_BAND_M = (0.016, 0.028)
ALONG_BAND_M = (-0.0105, 0.0075)
CLOSING_BAND_M = (-0.0045, 0.0075)
PUSHED_M = 0.010
YAW_BAND_DEG = 45.0  # every yaw 0-45 deg held at the nominal point: yaw alone is never a cause
CAUSES = (
    "reach",
    "vision",
    "timeout",
    "sim_error",
    "height",
    "along_fingers",
    "closing_axis",
    "pushed",
    "yaw",
    "other",
)


def hand_axes(R_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The hand's horizontal axes from the gripper's orientation (world frame, z up): along the
    fingers (wrist x in the table plane) and the closing axis (the horizontal perpendicular to
    it, on the wrist z side): the frame of the grasp tolerance and of the failure causes."""
    up = np.array([0.0, 0.0, 1.0])
    x = R_world[:, 0] - (R_world[:, 0] @ up) * up
    x = x / np.linalg.norm(x)
    z = np.cross(up, x)
    return x, (-z if z @ R_world[:, 2] < 0 else z)


@dataclass
class GraspWitness:
    """Ground truth at the hand's closing (``on_close``) and ``close_s`` later (``after_close``)."""

    truth: Any  # naograsp.sim.world.GroundTruth
    grasp_point: np.ndarray  # in r_gripper (the method's own)
    close_s: float = 1.2
    at_close: dict[str, float] | None = None
    _cube_xy: np.ndarray | None = field(default=None, repr=False)

    def read(self) -> dict[str, float]:
        """The cube in the hand's frame, now."""
        truth = self.truth
        T = truth.site_pose("r_gripper")
        g = T[:3, :3] @ self.grasp_point + T[:3, 3]
        up = np.array([0.0, 0.0, 1.0])
        x, z = hand_axes(T[:3, :3])
        C = truth.cube_pose()
        d = C[:3, 3] - g
        # the cube's yaw: its side axis nearest the horizontal, against the closing axis
        a = C[:3, 0] - (C[:3, 0] @ up) * up
        yaw = np.degrees(np.arctan2(np.cross(z, a) @ up, z @ a)) % 90.0
        return {
            "along_fingers_m": float(d @ x),
            "closing_axis_m": float(d @ z),
            "grasp_height_m": float(g[2] - truth.table_height_at((g[0], g[1]))),
            "yaw_to_closing_deg": float(min(yaw, 90.0 - yaw)),
        }

    def on_close(self, robot_time: float) -> None:
        if self.at_close is None:
            self.at_close = {"close_t_s": robot_time, **self.read()}
            self._cube_xy = self.truth.cube_pose()[:2, 3].copy()

    def after_close(self) -> None:
        if self.at_close is not None and self._cube_xy is not None:
            moved = self.truth.cube_pose()[:2, 3] - self._cube_xy
            self.at_close["cube_moved_m"] = float(np.linalg.norm(moved))

    def record(self, extra: dict[str, Any], torso_pose: np.ndarray) -> dict[str, Any]:
        """The ``gt_*`` fields of the trial record (the end of the run if the hand never
        closed), with the plane's error at the cube when the method has a plane."""
        snap = self.at_close if self.at_close is not None else {"close_t_s": None, **self.read()}
        out = {f"gt_{k}": v for k, v in snap.items()}
        out.setdefault("gt_cube_moved_m", None)
        n, off = extra.get("table_normal_torso"), extra.get("table_offset_m")
        out["gt_plane_error_m"] = None
        if n is not None and off is not None:
            p = self.truth.cube_pose()[:3, 3]
            table = np.array([p[0], p[1], self.truth.table_height_at((p[0], p[1]))])
            p_t = torso_pose[:3, :3].T @ (table - torso_pose[:3, 3])
            n = np.asarray(n, dtype=float)
            out["gt_plane_error_m"] = float(off - n @ p_t) / float(np.linalg.norm(n))
        return out


def _outside(v: float | None, band: tuple[float, float]) -> float:
    """How far ``v`` lies outside ``band``, in band half-widths (0 inside or unknown)."""
    if v is None:
        return 0.0
    lo, hi = band
    half = (hi - lo) / 2
    return max(lo - v, v - hi, 0.0) / half


def failure_cause(record: dict[str, Any]) -> str | None:
    """The cause of a failed trial by the module's rules (None for a success)."""
    outcome = record.get("outcome")
    if outcome == "success":
        return None
    fixed = {"unreachable": "reach", "lost_target": "vision", "timeout": "timeout"}
    if outcome in fixed:
        return fixed[outcome]
    if outcome == "sim_error" or "gt_grasp_height_m" not in record:
        return "sim_error" if outcome == "sim_error" else "other"
    a = _outside(record.get("gt_along_fingers_m"), ALONG_BAND_M)
    c = _outside(record.get("gt_closing_axis_m"), CLOSING_BAND_M)
    if a > 0 or c > 0:
        return "along_fingers" if a >= c else "closing_axis"
    if _outside(record.get("gt_grasp_height_m"), HEIGHT_BAND_M) > 0:
        return "height"
    moved = record.get("gt_cube_moved_m")
    if moved is not None and moved > PUSHED_M:
        return "pushed"
    yaw = record.get("gt_yaw_to_closing_deg")
    if yaw is not None and yaw > YAW_BAND_DEG:
        return "yaw"
    return "other"
