"""Per-method trial figures for `naograsp bench`: simulated vs wall time and the overhead of
control and perception over the floor set by physics and rendering."""

from __future__ import annotations

import statistics
import time
from typing import Any

import numpy as np

from naograsp.experiment.trial import TrialSettings, run_trial
from naograsp.robot.interface import CONTROL_PERIOD_S


def trial_figures(repeats: int = 3) -> dict[str, Any]:
    """Default trial of each method (seeds 0..repeats-1 after a warm-up); medians."""
    out: dict[str, Any] = {}
    for method in ("virtual-thumb", "mbt"):
        run_trial(TrialSettings(method=method))  # warm-up: models, renderer, imports
        rows = []
        for r in range(repeats):
            rec = run_trial(TrialSettings(method=method, seed=r)).record
            split = [rec.get(f"{part}_wall_s", 0.0) for part in FLOOR_PARTS]
            rows.append(
                (
                    rec["sim_time_s"],
                    rec["run_wall_s"],
                    sum(split),
                    rec["outcome"],
                    rec.get("tracker_frame_median_wall_s"),
                    [x / rec["sim_time_s"] for x in split],
                )
            )
        sim_s = statistics.median(r[0] for r in rows)
        wall_s = statistics.median(r[1] for r in rows)
        floor_s = statistics.median(r[2] for r in rows)
        out[method] = {
            "sim_s": round(sim_s, 2),
            "wall_s": round(wall_s, 3),
            "floor_s": round(floor_s, 3),
            "overhead_ratio": round(wall_s / floor_s, 3) if floor_s > 0 else None,
            "realtime_factor": round(sim_s / wall_s, 2) if wall_s > 0 else None,
            "outcome": rows[0][3],
            # the floor's split, wall seconds per simulated second (medians per part)
            **{
                f"{part}_s_per_sim_s": round(statistics.median(r[5][i] for r in rows), 4)
                for i, part in enumerate(FLOOR_PARTS)
            },
            # the floor per camera frame (20 Hz control, one frame per cycle), ms
            "floor_frame_ms": round(1e3 * floor_s / (FRAME_HZ * sim_s), 3) if sim_s > 0 else None,
        }
        frame = [r[4] for r in rows if r[4] is not None]
        if frame:  # the tracker inside a trial (moving camera and cube), not a static scene
            out[method]["tracker_frame_ms"] = round(1e3 * statistics.median(frame), 3)
    return out


FLOOR_PARTS = ("physics", "render", "noise")
"""The floor a trial cannot go below: the simulator's physics, its rendering, and the image
noise of the ``paper`` realism (0 in the ideal default trial), each recorded as ``<part>_wall_s``
(``sim.sim_robot.SimNao``)."""

FRAME_HZ = 1.0 / CONTROL_PERIOD_S
"""The control loop's rate (20 Hz): one camera frame per cycle."""


def control_ms(repeats: int = 5) -> float:
    """One control step of the model-based servo: kinematics, Jacobians of the camera and the
    gripper, features (eq. 9, 10) and the law (eq. 3) for the head and arm tasks."""
    from naograsp.control.features import XYZ_YAW, PointFeature, PoseFeature
    from naograsp.control.law import clip_joint_velocities, joint_velocities
    from naograsp.kinematics.model import default_kinematics
    from naograsp.robot.interface import HEAD_JOINTS, arm_joints
    from naograsp.robot.postures import posture

    kin = default_kinematics()
    q0 = np.array([posture("SitReady")[n] for n in kin.joint_names])
    arm = arm_joints("R")
    M = np.eye(4)
    M[:3, 3] = (0.02, -0.01, 0.05)

    def step() -> None:
        kin.update(q0)
        Jc = kin.jacobian("CameraBottom_optical_frame", HEAD_JOINTS)
        f = PointFeature.from_point(np.array([0.05, 0.02, 0.3]))
        joint_velocities(f.interaction_matrix(), Jc, -0.5 * f.error())
        Jg = kin.jacobian("r_gripper", arm)
        p = PoseFeature(M, dofs=XYZ_YAW)
        qd = joint_velocities(p.interaction_matrix(), Jg, -1.2 * p.error())
        clip_joint_velocities(qd, np.full(5, 7.0))

    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(200):
            step()
        times.append((time.perf_counter() - t) / 200)
    return 1e3 * statistics.median(times)
