"""Model-based method, closed loop in the simulator (~15 s in all; part of the CI set).

* eq. 6: with perception oracle and no saturation, t_switching / t_exponential of the visibility
  task matches eq. 6 (with the measured e0) within 3 %. Start: SitReady + a head-yaw offset of
  -0.31 rad from the head centred on the cube ([servo] start_head_rad), which puts it at e0 ~ 0.30 (Table I).
* the default trial (cube at (0.0, -0.10), vision, ideal) grasps and lifts with every gain.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from naograsp.control import switching_time_ratio
from naograsp.experiment.trial import UserClicks
from naograsp.kinematics.model import default_kinematics
from naograsp.methods.base import MethodContext
from naograsp.methods.mbt import MbtConfig, MbtMethod
from naograsp.robot.realism import IDEAL
from naograsp.sim.scene import SceneConfig
from naograsp.sim.sim_robot import SimNao
from naograsp.sim.world import GroundTruth, SimWorld

HEAD_OFFSET_E0_03 = (-0.31, 0.0)


def _trial(gain, perception, servo=None, seed=0):
    world = SimWorld(SceneConfig())
    truth = GroundTruth(world)
    rng = np.random.default_rng(seed)
    cfg = MbtConfig.default()
    if servo:
        cfg = cfg.replace(servo=servo)
    method = MbtMethod(cfg, gain)
    world.reset(start_joints=method.start_joints)  # the head (and arm) set up before the run
    robot = SimNao(world, IDEAL, rng)
    oracle = lambda: truth.cube_in_camera("CameraBottom")  # noqa: E731
    ctx = MethodContext(
        config=cfg,
        perception=perception,
        table_height=0.16,
        cube_size=0.03,
        sim_time_budget_s=90.0,
        oracle_cube_in_camera=oracle if perception == "oracle" else None,
        click_model_points=UserClicks(truth, rng) if perception == "vision" else None,
        rng=rng,
    )
    res = method.run(robot, default_kinematics(), ctx)
    return res, robot, truth, cfg


def test_oracle_visibility_switching_ratio_matches_eq6():
    servo = {"saturate": False, "initial_head_offset_rad": HEAD_OFFSET_E0_03}
    r_exp, _, _, cfg = _trial("exponential", "oracle", servo)
    r_sw, _, _, _ = _trial("switching", "oracle", servo)
    v = cfg.visibility
    e0 = r_exp.extra["visibility_e0"]
    assert e0 == pytest.approx(0.30, abs=0.01)
    assert r_sw.extra["visibility_e0"] == pytest.approx(e0, rel=1e-6)
    for r in (r_exp, r_sw):
        assert r.declared_outcome is None
        assert r.extra["saturated_steps"] == 0  # no limit would even have been hit
    measured = r_sw.converge_time_s["visibility"] / r_exp.converge_time_s["visibility"]
    theory = switching_time_ratio(v.lam0, v.lam1, e0, v.e_lim, v.e_inf)
    assert measured == pytest.approx(theory, rel=0.03)


@pytest.mark.parametrize("gain", ["exponential", "switching", "adaptive"])
def test_default_trial_vision_grasps_and_lifts(gain):
    res, robot, truth, _ = _trial(gain, "vision")
    assert res.declared_outcome is None
    for _ in range(40):  # the runner's 2 s hold
        robot.wait_cycle()
    assert truth.cube_height_above_table() >= 0.03
    assert truth.cube_held("R")
    conv = res.converge_time_s
    assert all(conv[k] is not None for k in ("visibility", "pregrasp", "grasp"))
