"""Issue 18: the virtual thumb's grasp with what a real Nao senses (touch from commanded vs sensed
angles, the RHand encoder), and why a failure failed, from ground truth."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from naograsp.experiment.causes import (
    ALONG_BAND_M,
    CLOSING_BAND_M,
    HEIGHT_BAND_M,
    GraspWitness,
    failure_cause,
)
from naograsp.experiment.trial import TrialSettings, run_trial


def _trial(**scene_changes):
    s = TrialSettings(method="virtual-thumb")
    if scene_changes:
        s = dataclasses.replace(s, scene=dataclasses.replace(s.scene, **scene_changes))
    return s


def test_witness_reads_the_offsets_the_scripted_grasp_put_the_cube_at():
    """The ground-truth reading of the cube in the hand's frame gives back the offsets the
    scripted grasp placed the cube at (an independent placement: the scan's own geometry), at the
    moment the hand starts to close."""
    from naograsp.experiment.grasp_tolerance import GraspProbe, ScriptedGrasp
    from naograsp.robot.nao_model import PINCER_GRASP_POINT

    g = ScriptedGrasp()
    probe = GraspProbe(along_fingers_m=0.004, closing_axis_m=-0.003, cube_yaw_deg=20.0)
    # run the placement and the descent only: the witness reads before the hand closes
    w = GraspWitness(g.truth, np.asarray(PINCER_GRASP_POINT))
    orig = g._drive
    calls = []

    def drive(q, hand, seconds):
        if hand == 0.0 and not calls:
            calls.append(w.read())
        orig(q, hand, seconds)

    g._drive = drive
    g.run(probe)
    r = calls[0]
    assert r["along_fingers_m"] == pytest.approx(0.004, abs=0.0015)
    assert r["closing_axis_m"] == pytest.approx(-0.003, abs=0.0015)
    assert r["grasp_height_m"] == pytest.approx(probe.height_m, abs=0.002)
    assert r["yaw_to_closing_deg"] == pytest.approx(20.0, abs=1.5)


def test_failure_cause_rule_by_hand():
    base = {"outcome": "missed", "gt_grasp_height_m": 0.022, "gt_along_fingers_m": 0.0,
            "gt_closing_axis_m": 0.0, "gt_cube_moved_m": 0.001, "gt_yaw_to_closing_deg": 10.0}  # fmt: skip
    assert failure_cause({"outcome": "success"}) is None
    assert failure_cause({"outcome": "unreachable"}) == "reach"
    assert failure_cause({"outcome": "lost_target"}) == "vision"
    assert failure_cause(base) == "other"
    assert failure_cause(base | {"gt_grasp_height_m": HEIGHT_BAND_M[1] + 0.001}) == "height"
    assert failure_cause(base | {"gt_grasp_height_m": HEIGHT_BAND_M[0] - 0.001}) == "height"
    assert failure_cause(base | {"gt_along_fingers_m": ALONG_BAND_M[1] + 0.001}) == "along_fingers"
    assert failure_cause(base | {"gt_closing_axis_m": CLOSING_BAND_M[0] - 0.001}) == "closing_axis"
    # both outside: the larger overshoot in band half-widths names it (1 mm / 9 mm vs 3 mm / 6 mm)
    both = base | {"gt_along_fingers_m": ALONG_BAND_M[1] + 0.001,
                   "gt_closing_axis_m": CLOSING_BAND_M[1] + 0.003}  # fmt: skip
    assert failure_cause(both) == "closing_axis"
    # an offset outside its band names the cause before a height outside its band
    assert failure_cause(both | {"gt_grasp_height_m": 0.04}) == "closing_axis"
    assert failure_cause(base | {"gt_cube_moved_m": 0.02}) == "pushed"


def test_default_trial_records_truth_at_the_grasp_and_no_plane_error_on_the_ideal_robot():
    rec = run_trial(_trial(), keep_frames=False).record
    assert rec["outcome"] == "success" and rec["failure_cause"] is None
    assert rec["touched"] is True
    assert HEIGHT_BAND_M[0] < rec["gt_grasp_height_m"] < HEIGHT_BAND_M[1]
    assert abs(rec["gt_plane_error_m"]) < 0.003  # the feet give the true table on the ideal robot
    assert abs(rec["gt_along_fingers_m"]) < 0.006 and abs(rec["gt_closing_axis_m"]) < 0.006
    assert rec["hand_closed_at"] > 0.35  # the cube keeps the hand open


class _ToldWrongTableHeight:
    """The virtual-thumb method, told a table height off by ``error_m`` (the feet-based plane's
    offset then misses the true table by that much); everything else delegated."""

    def __init__(self, error_m: float) -> None:
        from naograsp.methods.virtual_thumb import VirtualThumbMethod

        self.inner, self.error_m = VirtualThumbMethod(), error_m

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def run(self, robot, kin, ctx):
        ctx = dataclasses.replace(ctx, table_height=ctx.table_height + self.error_m)
        return self.inner.run(robot, kin, ctx)


@pytest.mark.parametrize("error_m", [0.006, -0.005])
def test_touch_finds_the_table_where_the_feet_based_plane_is_off(error_m):
    """The plane from the feet off by 6 mm (above) or 5 mm (below the table): the record's
    plane error at the cube says so (ground truth); the touch moves the plane by minus that error
    (within 3 mm) and the hand closes inside the held height band, and the grasp holds. (A
    larger offset also moves the servo's goal along the viewing ray, by about error / tan of the
    ray's elevation, ~1.7 x the error here: past ~10 mm the descending hand lands on the cube and
    the touch then reads the cube, not the table.)"""
    rec = run_trial(_trial(), method=_ToldWrongTableHeight(error_m), keep_frames=False).record
    assert rec["gt_plane_error_m"] == pytest.approx(error_m, abs=0.002)
    assert rec["touched"] is True
    assert rec["touch_plane_shift_m"] == pytest.approx(-error_m, abs=0.003)
    assert HEIGHT_BAND_M[0] < rec["gt_grasp_height_m"] < HEIGHT_BAND_M[1]
    assert rec["outcome"] == "success"


def test_an_empty_hand_is_the_methods_own_missed():
    """The cube carried away by the simulator just before the hand closes: the RHand encoder
    reads an empty close and the method declares missed (not the scorer)."""
    s = _trial()
    rec = run_trial(s, keep_frames=False).record
    t_close = rec["gt_close_t_s"]
    out = run_trial(
        s, keep_frames=False, sim_events=[(t_close - 0.1, lambda w: w.carry_cube((0.2, 0.25)))]
    )
    rec2 = out.record
    assert rec2["outcome"] == "missed"
    assert "empty" in rec2["reason"]
    assert rec2["hand_closed_at"] < 0.35


@pytest.mark.slow
@pytest.mark.parametrize("method", ["virtual-thumb", "mbt"])
@pytest.mark.parametrize("yaw_deg", [0.0, 30.0, 45.0, 60.0])
def test_default_trials_succeed_with_the_cube_at_any_yaw(method, yaw_deg):
    """Issue 18: each method's default trial (ideal robot, vision) grasps the cube put down at
    any yaw (the cube is symmetric by 90 deg: 0-60 covers both sides of its 45 deg diagonal)."""
    import math

    s = TrialSettings(method=method)
    s = dataclasses.replace(s, scene=dataclasses.replace(s.scene, cube_yaw=math.radians(yaw_deg)))
    rec = run_trial(s, keep_frames=False).record
    assert rec["outcome"] == "success", (rec["outcome"], rec.get("failure_cause"))


def test_a_retry_grasps_the_cube_moved_away_before_the_close():
    """``retries = 1`` (beyond paper 000, off by default): the cube carried 4 cm + 4 cm away on
    the table just before the hand closes (the 3 cm cube then lies 5.7 cm from the closing
    fingers), the RHand encoder reads an empty close, the method retreats, servos on the cube
    where the image now shows it and grasps it at the second attempt; with the default (no
    retry) the same trial is the method's own missed, and its record has no retry fields."""
    from naograsp.methods.virtual_thumb import VirtualThumbMethod
    from naograsp.methods.virtual_thumb.config import VirtualThumbConfig

    s = _trial()
    t_close = run_trial(s, keep_frames=False).record["gt_close_t_s"]
    x0, y0 = s.scene.cube_xy
    moved = [(t_close - 0.1, lambda w: w.carry_cube((x0 + 0.04, y0 + 0.04)))]
    once = run_trial(s, keep_frames=False, sim_events=moved).record
    assert once["outcome"] == "missed" and "empty" in once["reason"]
    assert "grasp_attempts" not in once and "missed_reasons" not in once
    retry = VirtualThumbMethod(dataclasses.replace(VirtualThumbConfig(), retries=1))
    rec = run_trial(s, method=retry, keep_frames=False, sim_events=moved).record
    assert rec["outcome"] == "success", (rec["outcome"], rec.get("reason"))
    assert rec["grasp_attempts"] == 2
    assert len(rec["missed_reasons"]) == 1 and "empty" in rec["missed_reasons"][0]
    assert rec["hand_closed_at"] > 0.35 and rec["hand_after_lift"][-1] > 0.35  # held, and kept
