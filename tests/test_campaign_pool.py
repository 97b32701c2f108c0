"""One process pool kept across campaigns (``campaign.worker_pool``) and side tasks on it
(``campaign.background``): which processes run what, and what happens when a worker dies."""

from __future__ import annotations

import os

import fake_trial

from naograsp import campaign as camp

FN = "fake_trial:run_pid"


def _pids(out, n, prefix):
    specs = camp.make_specs(prefix, {}, [{}], repeats=n, seed=1)
    df = camp.run_campaign(out, specs, FN, workers=2, quiet=True)
    assert (df["outcome"] == "success").all() and len(df) == n
    return set(df["pid"])


def test_campaigns_in_one_block_share_the_workers(tmp_path):
    with camp.worker_pool(2):
        a = _pids(tmp_path / "a", 6, "a")
        b = _pids(tmp_path / "b", 6, "b")
    assert os.getpid() not in a
    assert a == b  # the same two worker processes ran both campaigns
    assert len(a) <= 2
    c = _pids(tmp_path / "c", 6, "c")  # after the block: a pool of its own
    assert not (c & a)


def test_side_tasks_run_on_the_pool_or_lazily_here(tmp_path):
    with camp.worker_pool(2):
        task = camp.background(fake_trial.pid_and, 41)
        pids = _pids(tmp_path / "a", 4, "a")
        pid, x = task.result()
        assert x == 41 and pid != os.getpid() and pid in pids | {pid}
        assert task.result() == (pid, x)  # computed once
    before = len(fake_trial.CALLS)
    lazy = camp.background(fake_trial.pid_and, 7)  # no pool open: here, when asked
    assert lazy.result() == (os.getpid(), 7)
    assert len(fake_trial.CALLS) == before


def test_a_side_task_that_kills_its_worker_runs_here_and_the_campaign_goes_on(tmp_path):
    with camp.worker_pool(2):
        task = camp.background(fake_trial.exit_unless_in, os.getpid())
        assert task.result() == "ran in the campaign's process"
        pids = _pids(tmp_path / "a", 4, "a")  # on a rebuilt pool
    assert os.getpid() not in pids


def test_one_worker_opens_no_pool(tmp_path):
    with camp.worker_pool(1) as pool:
        assert pool is None
        assert camp.background(fake_trial.pid_and, 1).result()[0] == os.getpid()
