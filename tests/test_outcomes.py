"""Every trial ends in exactly one outcome; each is reachable by a constructed case. The runner
scores from ground truth: success = cube >= 3 cm above the table and held 2 s after the lift."""

import numpy as np
import pytest

from naograsp.experiment.trial import TrialSettings, run_trial
from naograsp.methods.base import OUTCOMES, MethodResult
from naograsp.methods.virtual_thumb import VirtualThumbConfig, VirtualThumbMethod
from naograsp.sim.scene import SceneConfig


class _Then:
    """The real method, then something else before handing back to the runner."""

    name = "virtual-thumb-then"

    def __init__(self, after):
        self.inner = VirtualThumbMethod(VirtualThumbConfig())
        self.config = self.inner.config
        self.after = after

    def run(self, robot, kin, ctx):
        res = self.inner.run(robot, kin, ctx)
        self.after(robot)
        return res


class _CloseInTheAir:
    name = "close-in-the-air"
    config = None

    def run(self, robot, kin, ctx):
        robot.close_hand("R")
        for _ in range(30):
            robot.wait_cycle()
        return MethodResult(declared_outcome=None)


class _Raises:
    name = "raises"
    config = None

    def run(self, robot, kin, ctx):
        raise RuntimeError("controller bug")


def _open_and_wait(robot):
    robot.open_hand("R")


def _run(**kw):
    method = kw.pop("method", None)
    if "cube_xy" in kw:
        kw["scene"] = SceneConfig(cube_xy=kw.pop("cube_xy"))
    return run_trial(TrialSettings(**kw), method=method).record


def test_success_by_the_default_trial():
    rec = _run()
    assert rec["outcome"] == "success" and rec["success"] is True
    assert rec["cube_lift_m"] >= 0.03
    # ideal robot, level table: the feet-parallel plane is the table (issue 22: a transform that
    # missed its transpose was 36 deg off here and no test saw it)
    assert 0.0 <= rec["table_normal_error_deg"] < 0.01
    assert rec["grasp_time_s"] < rec["sim_time_s"] - 2.0  # the lift began before the 2 s hold


def test_dropped_when_the_hand_opens_after_the_lift():
    rec = _run(method=_Then(_open_and_wait))
    assert rec["outcome"] == "dropped" and rec["success"] is False


def test_missed_when_the_hand_closes_on_nothing():
    rec = _run(method=_CloseInTheAir())
    assert rec["outcome"] == "missed"
    assert rec["cube_lift_m"] == pytest.approx(0.0, abs=0.002)


def test_sim_error_when_the_controller_raises():
    rec = _run(method=_Raises())
    assert rec["outcome"] == "sim_error" and "controller bug" in rec["error"]


@pytest.mark.parametrize(
    "kw,outcome",
    [
        ({"cube_xy": (0.06, 0.0)}, "unreachable"),  # in view, beyond reach (bench/view_reach.py)
        ({"cube_xy": (0.2, 0.25)}, "lost_target"),
        ({"sim_time_budget_s": 3.0}, "timeout"),
    ],
)
def test_declared_outcomes_through_the_runner(kw, outcome):
    assert _run(**kw)["outcome"] == outcome


def test_outcome_list_is_the_issue_list():
    assert set(OUTCOMES) == {
        "success",
        "unreachable",
        "lost_target",
        "timeout",
        "missed",
        "dropped",
        "sim_error",
    }


def test_same_seed_same_record():
    a = _run(realism="paper", seed=3)
    b = _run(realism="paper", seed=3)
    strip = lambda r: {k: v for k, v in r.items() if not k.endswith("_wall_s")}  # noqa: E731
    assert strip(a) == strip(b)
    assert {k for k in a if "wall" in k or "timing" in k} <= {k for k in a if k.endswith("_wall_s")}
    # The table's own tilt (drawn first from the trial's generator) dominates the error of the
    # feet-parallel plane; the leg encoders' offsets (0.5 deg each, six joints) move it by at most
    # a few degrees. The table-plane study of the same seed sees the same table and offsets from
    # one reading: the same error but for the readings' noise.
    from naograsp.experiment.table_plane_study import table_plane_study

    ta, tb = (np.radians(t) for t in a["table_tilt_deg"])
    tilt = float(np.degrees(np.arccos(np.cos(ta) * np.cos(tb))))
    assert tilt > 1.0 and abs(a["table_normal_error_deg"] - tilt) < 3.0
    assert a["table_normal_error_deg"] == pytest.approx(
        table_plane_study(1, "paper", 3)[0], abs=0.2
    )


def test_every_wall_clock_field_of_an_mbt_record_ends_in_wall_s():
    """The tracker's per-frame cost is wall clock too: no `*_ms*` timing keys left in a record."""
    from naograsp.experiment.trial import TrialSettings, run_trial

    rec = run_trial(TrialSettings(method="mbt", sim_time_budget_s=1.0), keep_frames=False).record
    timing = {k for k in rec if "wall" in k or "timing" in k or "_ms" in k}
    assert timing and timing <= {k for k in rec if k.endswith("_wall_s")}
    assert {"tracker_frame_median_wall_s", "run_wall_s"} <= timing
