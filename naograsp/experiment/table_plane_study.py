"""The table-plane study of paper 000: how far the plane estimated from the feet is from the
true table, over seeded trials (`naograsp table-plane`). It needs the simulator's truth, so it
lives with the experiments, not in perception."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pandas as pd

from naograsp.kinematics.model import default_kinematics
from naograsp.perception.table_plane import angle_between, estimate_table_plane
from naograsp.robot.realism import Realism, RealismProfile, get_profile
from naograsp.sim.scene import SceneConfig, TableConfig
from naograsp.sim.sim_robot import SimNao
from naograsp.sim.world import GroundTruth, SimWorld


def table_plane_study(
    n: int, realism: RealismProfile | str, seed: int, settle_s: float = 1.0
) -> list[float]:
    """Deviation (deg) between the estimated and the true table normal over ``n`` seeded trials.

    ``realism`` is a profile or its name. Trial ``i`` draws its effects as the trial runner
    does for seed ``seed + i`` (``Realism(profile, seed + i)``: each effect its own stream), so
    trial seed ``seed + i`` sees the same table tilt and encoder offsets. The robot sits in SitReady for ``settle_s``; the plane is estimated from one
    encoder reading (as the paper does) and compared with ``GroundTruth(world).table_normal()``
    expressed in the torso frame (``table_normal_error_deg``). The paper measures 4.8 deg +/- 1.6 deg."""
    if isinstance(realism, str):
        realism = get_profile(realism)
    kin = default_kinematics()
    world = SimWorld(SceneConfig())  # one world; each trial's tilt is applied at reset
    out: list[float] = []
    for i in range(n):
        effects = Realism(realism, seed + i)
        tilt = effects.table_tilt(TableConfig().tilt_deg)
        scene = SceneConfig(table=dataclasses.replace(TableConfig(), tilt_deg=tilt))
        world.reset(scene)
        robot = SimNao(world, effects)
        for _ in range(int(round(settle_s / robot.control_period))):
            robot.wait_cycle()
        q = kin.full_configuration(robot.joint_names, robot.get_angles())
        n_est, _ = estimate_table_plane(kin, q, scene.table.height)
        out.append(table_normal_error_deg(n_est, GroundTruth(world)))
    return out


def table_normal_error_deg(n_est_torso, truth: GroundTruth) -> float:
    """Angle (deg) between a table normal estimated in the torso frame (what a method sees) and
    the true table normal: the truth's world-frame normal expressed in the torso frame,
    ``R_wt^T n`` (``R_wt``: the torso's orientation in the world; the seated torso leans about
    18 deg, so a missing transpose is a 36 deg error). The one transform of the study and of every
    trial record (``experiment.trial``)."""
    R_wt = truth.torso_pose()[:3, :3]
    return angle_between(n_est_torso, R_wt.T @ truth.table_normal())


def write_table_plane_csv(values: list[float], seed: int, path: Path) -> None:
    """The study's deviations as a CSV: one row per seed (``seed``, ``table_normal_error_deg``)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    seeds = range(seed, seed + len(values))
    pd.DataFrame({"seed": seeds, "table_normal_error_deg": values}).to_csv(path, index=False)
