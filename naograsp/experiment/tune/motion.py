"""The tuned task's motion in a run's trace (``task_motion``): its peak joint speed and its
overshoot, the second objectives a tune may minimise."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from naograsp.robot.interface import HEAD_JOINTS, arm_joints

# The peak joint speed is measured over 5 frames (0.25 s): from one frame to the next the
# encoders' 0.1 deg noise and 12-bit steps (configs/realism.toml, `paper`) alone make up to
# 0.15 rad/s of a head at rest (measured on the default adaptive trial's trace); over 5 frames
# that is ~0.01 rad/s, while a task converging in 0.25 s still shows most of its speed.
SPEED_SPAN_FRAMES = 5
# The trace's columns of each task: its error components (translation only for the arm) and
# the joints it moves.
TASK_ERROR_COLUMNS = {
    "visibility": ("vis_ex", "vis_ey"),
    "pregrasp": ("pre_ex", "pre_ey", "pre_ez"),
    "grasp": ("grasp_ex", "grasp_ey", "grasp_ez"),
}
TASK_JOINTS = {
    "visibility": HEAD_JOINTS,
    "pregrasp": arm_joints("R"),
    "grasp": arm_joints("R"),
}


def task_motion(rows: Sequence[dict[str, Any]], task: str) -> dict[str, float | None]:
    """From a run's trace: ``tune_peak_joint_speed`` (rad/s), the largest encoder-measured speed
    of the task's joints while the task runs (differences over ``SPEED_SPAN_FRAMES``), and
    ``tune_overshoot``, how far the task's error went past the goal along its initial direction,
    as a fraction of its initial norm (0: never past)."""
    cols, joints = TASK_ERROR_COLUMNS[task], [f"q_{j}" for j in TASK_JOINTS[task]]
    rs = [r for r in rows if all(_finite(r.get(c)) for c in (*cols, *joints))]
    if len(rs) < 2:
        return {"tune_peak_joint_speed": None, "tune_overshoot": None}
    t = np.array([float(r["t"]) for r in rs])
    q = np.array([[float(r[j]) for j in joints] for r in rs])
    e = np.array([[float(r[c]) for c in cols] for r in rs])
    k = min(SPEED_SPAN_FRAMES, len(t) - 1)
    dt = t[k:] - t[:-k]
    ok = dt > 0
    speed = np.abs(q[k:] - q[:-k])[ok] / dt[ok, None]
    n0 = float(np.linalg.norm(e[0]))
    over = float(max(0.0, float(np.max(-(e @ (e[0] / n0))))) / n0) if n0 > 0 else 0.0
    return {
        "tune_peak_joint_speed": float(speed.max()) if speed.size else None,
        "tune_overshoot": over,
    }


def _finite(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
