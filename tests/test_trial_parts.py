"""run_trial's three parts (issue 21): the world's set-up, the method's context, scoring -- and a
robot without ground truth reusing the context and the record without the scoring.

A probe method stands in for a controller: it reads its start encoders, waits three control
periods (3 x 50 ms by the robot's control rate) and declares ``unreachable``."""

from __future__ import annotations

import numpy as np
import pytest

from naograsp.experiment.trial import TrialSettings, run_trial, set_up_world
from naograsp.experiment.trial_context import START_POSTURE, method_context, start_pose
from naograsp.experiment.trial_record import add_result, finish_record, first_record
from naograsp.methods.base import MethodResult
from naograsp.robot.postures import posture

JOINTS = ("HeadYaw", "RElbowRoll", "LKneePitch")


class Probe:
    name = "probe"
    config = None
    start_joints = {"HeadYaw": 0.3, "RElbowRoll": 1.0}

    def run(self, robot, kin, ctx):
        self.start_angles = robot.get_angles(JOINTS)
        self.ctx = ctx
        for _ in range(3):
            robot.wait_cycle()
        ctx.trace.add(t=robot.time, phase="probe")
        extra = {"init_cMo": np.eye(4), "n": 3, "not_json": object()}
        return MethodResult("unreachable", converge_time_s=0.1, final_error_px=2.0, extra=extra)


def test_the_world_starts_in_the_start_pose_a_real_robot_is_put_in():
    probe = Probe()
    pose = start_pose(probe)
    assert pose["HeadYaw"] == 0.3 and pose["RElbowRoll"] == 1.0
    assert pose["LKneePitch"] == posture(START_POSTURE)["LKneePitch"]
    sim = set_up_world(TrialSettings(), probe)  # ideal: encoders read the true angles
    np.testing.assert_allclose(sim.robot.get_angles(JOINTS), [pose[j] for j in JOINTS], atol=1e-12)
    assert sim.table_tilt_deg == (0.0, 0.0)


def test_a_declared_outcome_is_recorded_with_the_methods_fields_only():
    probe = Probe()
    rec = run_trial(TrialSettings(seed=4), method=probe, keep_frames=False).record
    assert rec["outcome"] == "unreachable" and rec["success"] is False
    assert rec["sim_time_s"] == pytest.approx(3 * 0.05)
    assert rec["converge_time_s"] == 0.1 and rec["final_error_px"] == 2.0 and rec["n"] == 3
    # scored extras and what JSON cannot hold stay out; no click, so no pose error
    assert not {"init_cMo", "not_json", "init_pose_error_mm", "cube_lift_m"} & set(rec)
    assert rec["table_normal_error_deg"] is None and "physics_wall_s" in rec
    assert list(rec)[:7] == list(first_record(TrialSettings(seed=4), (0.0, 0.0)))


def test_the_methods_stream_does_not_depend_on_the_realism():
    draws = []
    for realism in ("ideal", "paper", "paper:tilt"):
        probe = Probe()
        run_trial(TrialSettings(seed=9, realism=realism), method=probe, keep_frames=False)
        draws.append(probe.ctx.rng.random(3))
    np.testing.assert_array_equal(draws[0], draws[1])
    np.testing.assert_array_equal(draws[0], draws[2])


def test_a_robot_without_ground_truth_reuses_the_context_and_the_record():
    """As a NAOqi runner would: no set_up_world, no clicks simulated from truth, no scoring."""
    settings = TrialSettings(method="probe", seed=2)
    probe = Probe()
    ctx = method_context(settings, probe)
    assert ctx.click_model_points is None and ctx.oracle_cube_in_camera is None
    assert ctx.table_height == settings.scene.table.height
    assert ctx.cube_size == settings.scene.cube.size
    sim = set_up_world(settings, probe)  # only as the robot here; its truth is not used
    result = probe.run(sim.robot, None, ctx)
    record = first_record(settings, None)
    add_result(record, result, None, sim.robot.time)
    finish_record(record, ctx.trace, 0.5)
    assert record["outcome"] == "unreachable" and record["table_tilt_deg"] is None
    assert record["sim_time_s"] == pytest.approx(0.15) and record["run_wall_s"] == 0.5
    assert not {"physics_wall_s", "cube_lift_m", "init_pose_error_mm"} & set(record)
    assert record["table_normal_error_deg"] is None


def test_oracle_perception_needs_the_simulators_truth():
    with pytest.raises(ValueError, match="ground truth"):
        method_context(TrialSettings(perception="oracle"), Probe())
