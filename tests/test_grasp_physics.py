"""Grasp physics: a hand placed around the cube from ground truth (scripted) really holds it."""

import numpy as np
import pytest
from scipy.optimize import least_squares

from naograsp.robot.interface import arm_joints
from naograsp.robot.nao_model import PINCER_GRASP_POINT
from naograsp.sim.world import GroundTruth

GRASP_POINT = np.array([*PINCER_GRASP_POINT, 1.0])  # in r_gripper: where the closing hand holds it


def _ik(kin, T_w_t, q0, target, idx):
    """Arm angles putting the grasp point at `target` (world) with the wrist z axis horizontal."""

    def residual(x):
        q = q0.copy()
        q[idx] = x
        kin.update(q)
        T = T_w_t @ kin.pose("r_gripper")
        return np.r_[(T @ GRASP_POINT)[:3] - target, 0.1 * T[2, 2], 0.03 * T[2, 0]]

    sol = least_squares(residual, q0[idx], bounds=(kin.lower[idx], kin.upper[idx]))
    q = q0.copy()
    q[idx] = sol.x
    return q


def _drive(world, q_target, hand, seconds, names):
    act = {n: i for i, n in enumerate(world.actuator_names)}
    start = world.targets()
    goal = start.copy()
    for n in names:
        goal[act[n]] = q_target[world.joint_names.index(n)]
    goal[act["RHand"]] = hand
    steps = int(seconds / 0.05)
    for i in range(steps):
        a = min(1.0, (i + 1) / max(1, int(steps * 0.6)))
        world.set_targets(start + a * (goal - start))
        world.step(25)


def test_scripted_grasp_lifts_and_holds_cube(world, kin):
    world.reset()
    truth = GroundTruth(world)
    T_w_t = truth.torso_pose()
    idx = kin.index(arm_joints("R"))
    names = arm_joints("R")
    cube = truth.cube_pose()[:3, 3].copy()
    q = world.joint_positions()
    q_pre = _ik(kin, T_w_t, q, cube + [0, 0, 0.05], idx)
    _drive(world, q_pre, 1.0, 2.0, names)
    q_grasp = _ik(kin, T_w_t, q_pre, cube + [0, 0, 0.007], idx)  # the methods' grasp height
    _drive(world, q_grasp, 1.0, 2.0, names)
    _drive(world, q_grasp, 0.0, 1.5, names)  # close
    contacts = truth.hand_contacts("R")
    assert any("Finger" in c for c in contacts)
    assert any("Thumb" in c or "Palm" in c for c in contacts)  # the fingers close against them
    q_lift = _ik(kin, T_w_t, q_grasp, cube + [0, 0, 0.05], idx)
    _drive(world, q_lift, 0.0, 1.5, names)
    lifted = truth.cube_height_above_table()
    _drive(world, q_lift, 0.0, 2.0, names)  # hold 2 s
    assert truth.cube_held("R")
    assert truth.cube_height_above_table() >= 0.03
    assert truth.cube_height_above_table() == pytest.approx(lifted, abs=0.005)  # no slip


@pytest.mark.parametrize("yaw_deg", [0.0, 15.0, 30.0, 45.0])
def test_nominal_grasp_holds_the_cube_at_every_yaw(yaw_deg):
    """Issue 18: the scripted grasp at the nominal grasp point holds the cube, 2 s after a 5 cm
    lift, whatever its yaw to the closing axis (0-45 deg covers every yaw: the cube is symmetric
    by 90 deg and 45-90 mirrors 0-45); the RHand encoder then reads well open of an empty close."""
    from naograsp.experiment.grasp_tolerance import GraspProbe, ScriptedGrasp

    r = ScriptedGrasp().run(GraspProbe(cube_yaw_deg=yaw_deg))
    assert r.held
    assert r.lift_m >= 0.03
    assert r.pushed_m < 0.01  # the closing hand does not shove the cube away
    assert r.hand_closed > 0.35  # configs/virtual_thumb.toml empty_hand_max


def test_scripted_grasp_far_off_the_cube_closes_empty():
    """The same grasp 3 cm beside the cube holds nothing and the hand closes almost fully: what
    the virtual thumb's encoder check (empty_hand_max) tells apart."""
    from naograsp.experiment.grasp_tolerance import GraspProbe, ScriptedGrasp

    r = ScriptedGrasp().run(GraspProbe(closing_axis_m=-0.045))
    assert not r.held
    assert r.hand_closed < 0.35
