"""Unit checks of small mechanisms: the group commit of trial files, the mbt's set-up before the
run (start_joints) and its "blocked short of e_inf" grasp rule."""

import os

import pytest

from naograsp.campaign import store
from naograsp.methods.mbt import ARM, HEAD, GraspConfig, MbtConfig, MbtMethod
from naograsp.methods.mbt.arm import grasp_settled


def test_group_commit_fsyncs_each_pending_file_once_and_the_directory_once(tmp_path, monkeypatch):
    calls = []
    real = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: calls.append(fd) or real(fd))
    commit = store.GroupCommit(tmp_path, interval_s=1e9)  # never on its own within the test
    paths = [store.write_trial(tmp_path, {"trial_id": f"t{i}"}, durable=False) for i in range(5)]
    for p in paths:
        commit.add(p)
    assert calls == []  # durable=False and nothing flushed yet
    assert all(store.read_json(p)["trial_id"] == p.stem for p in paths)  # readable at once
    commit.flush()
    assert len(calls) == 5 + 1  # each file, then its directory
    commit.flush()
    assert len(calls) == 6  # nothing pending: nothing synced again


def test_mbt_start_joints_are_the_start_head_plus_offset_and_the_arm_angles():
    arm = (0.33, -1.286, 0.644, 0.102, 1.149)
    cfg = MbtConfig.default().replace(
        servo={
            "start_head_rad": (-0.57, 0.11),
            "initial_head_offset_rad": (-0.31, 0.0),
            "initial_arm_angles": arm,
        }
    )
    sj = MbtMethod(cfg).start_joints
    assert sj[HEAD[0]] == pytest.approx(-0.88) and sj[HEAD[1]] == pytest.approx(0.11)
    assert [sj[j] for j in ARM] == list(arm)
    bad = MbtConfig.default().replace(
        servo={"start_head_rad": (), "initial_head_offset_rad": (-0.31, 0.0)}
    )
    with pytest.raises(ValueError, match="start_head_rad"):
        MbtMethod(bad).start_joints  # noqa: B018


@pytest.mark.parametrize(
    "hist, t, tn, grasp, expected",
    [
        ([(0.0, 0.0062), (1.0, 0.0061)], 3.0, 0.0060, {}, True),  # 0.2 mm in 2 s, within 8 mm
        ([(0.0, 0.0150), (1.0, 0.0120)], 3.0, 0.0060, {}, False),  # 6 mm better: converging
        ([(0.0, 0.0091), (1.0, 0.0091)], 3.0, 0.0090, {}, False),  # 9 mm: not close enough
        ([(0.0, 0.0062)], 1.5, 0.0060, {}, False),  # not settle_s into the phase yet
        ([(0.0, 0.0062), (1.0, 0.0061)], 3.0, 0.0060, {"settle_s": 0.0}, False),  # disabled
    ],
)
def test_grasp_settles_only_when_blocked_close_to_the_target(hist, t, tn, grasp, expected):
    assert grasp_settled(GraspConfig(**grasp), 0.0, hist, t, tn) is expected
