"""Faults around a campaign: its processes die with it, its lock goes with it, a failed start
leaves nothing, and what it writes has ordinary file modes."""

from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from naograsp import campaign as camp
from naograsp.campaign import make_specs, run_campaign, runner, store

FN = "fake_trial:run"
ROOT = Path(__file__).resolve().parents[1]


def _specs(n=3, **params):
    return make_specs(
        "f", {"k": 1}, [{"i": i, "sleep_s": 0.01, **params} for i in range(n)], seed=3
    )


def _children(pid: int) -> list[int]:
    """Direct children of ``pid`` (from /proc)."""
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(d.name))
    return out


def _alive(pid: int) -> bool:
    """Running (a zombie waiting for a reaper is dead)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


def _descendants(pid: int) -> list[int]:
    out = []
    for c in _children(pid):
        out += [c, *_descendants(c)]
    return out


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc (Linux)")
@pytest.mark.parametrize(
    "executor",
    [
        pytest.param([], id="pool"),
        # a Dask LocalCluster takes seconds to start and to be found: the slow set (CI runs it)
        pytest.param(["--scheduler", "local"], id="dask-local", marks=pytest.mark.slow),
    ],
)
def test_sigkill_of_a_sweep_leaves_no_orphan(tmp_path, executor):
    """SIGKILL of `naograsp sweep-grid --workers 2`'s main process only: its worker processes
    (process pool, or a Dask LocalCluster's) and multiprocessing's resource tracker are gone
    within a few seconds."""
    out = str(tmp_path / "sweep")
    args = ["sweep-grid", "--positions", "8", "--workers", "2", "--quiet", "--out", out]
    proc = subprocess.Popen(
        [sys.executable, "-m", "naograsp.cli", *args, *executor],
        cwd=tmp_path,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    kids: list[int] = []
    try:
        deadline = time.monotonic() + 90
        while len(kids) < 3:  # two workers and the resource tracker
            assert proc.poll() is None, "the sweep ended before its workers started"
            assert time.monotonic() < deadline, f"workers did not start: {kids}"
            time.sleep(0.1)
            kids = _descendants(proc.pid)
        time.sleep(0.5)  # the workers are running their initialiser and first trials
        kids = _descendants(proc.pid)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        deadline = time.monotonic() + 5.0
        while any(_alive(k) for k in kids) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not [k for k in kids if _alive(k)], "orphans left running"
    finally:
        for k in kids:  # only the processes this test started
            if _alive(k):
                os.kill(k, signal.SIGKILL)
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_lock_file_is_removed_when_the_campaign_ends(tmp_path):
    run_campaign(tmp_path / "ok", _specs(), FN, workers=1, quiet=True)
    assert not (tmp_path / "ok" / store.LOCK_FILE).exists()

    specs = _specs(3)
    specs[1] = camp.TrialSpec(
        specs[1].trial_id,
        {**specs[1].params, "interrupt": True},
        specs[1].config,
        specs[1].config_hash,
    )
    with pytest.raises(KeyboardInterrupt):
        run_campaign(tmp_path / "int", specs, FN, workers=1, quiet=True)
    assert len(store.load_done(tmp_path / "int")) == 1
    assert not (tmp_path / "int" / store.LOCK_FILE).exists()


def test_stale_lock_is_taken_over_with_a_message(tmp_path, capsys):
    """A lock file left by a SIGKILLed campaign (no process holds its flock any more)."""
    root = tmp_path / "c"
    root.mkdir()
    (root / store.LOCK_FILE).write_text("4194999 otherhost\n")
    df = run_campaign(root, _specs(), FN, workers=1, quiet=False, progress=False)
    assert len(df) == 3
    err = capsys.readouterr().err
    assert "stale lock" in err and "4194999" in err
    assert not (root / store.LOCK_FILE).exists()


def test_a_live_lock_refuses_a_second_campaign(tmp_path):
    root = tmp_path / "c"
    root.mkdir()
    fd = os.open(root / store.LOCK_FILE, os.O_RDWR | os.O_CREAT)
    try:
        os.write(fd, f"{os.getpid()} here\n".encode())
        fcntl.flock(fd, fcntl.LOCK_EX)
        with pytest.raises(store.CampaignLocked, match=str(os.getpid())):
            run_campaign(root, _specs(), FN, workers=1, quiet=True)
        assert not (root / "manifest.json").exists()
    finally:
        os.close(fd)


def test_failed_start_leaves_nothing(tmp_path, monkeypatch):
    """The executor fails before any trial finished (e.g. a scheduler gone after the check):
    the directories the campaign created and the files it wrote are removed again."""

    def broken(*a, **k):
        raise OSError("scheduler went away")

    monkeypatch.setattr(runner, "run_specs", broken)
    out = tmp_path / "a" / "b"
    with pytest.raises(OSError, match="went away"):
        run_campaign(out, _specs(), FN, workers=1, quiet=True)
    assert list(tmp_path.iterdir()) == []

    mine = tmp_path / "mine"  # a directory the user made, with a file of theirs
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    with pytest.raises(OSError):
        run_campaign(mine, _specs(), FN, workers=1, quiet=True)
    assert sorted(p.name for p in mine.iterdir()) == ["notes.txt"]


def test_written_files_have_the_mode_of_ordinary_files(tmp_path):
    old = os.umask(0o022)
    try:
        root = tmp_path / "c"
        run_campaign(root, _specs(), FN, workers=1, quiet=True)
        reference = root / "reference.txt"
        with open(reference, "w") as fh:  # what any other writer in this directory gets
            fh.write("x")
    finally:
        os.umask(old)
    mode = reference.stat().st_mode & 0o777
    assert mode == 0o644
    written = [root / "trials.csv", root / "manifest.json", root / "summary.json"]
    written += list(store.iter_trial_files(root))
    assert {p.name: p.stat().st_mode & 0o777 for p in written} == {p.name: mode for p in written}


def test_mujoco_warnings_do_not_write_a_log_in_the_working_directory(tmp_path):
    code = (
        "import naograsp.sim, mujoco, numpy as np\n"
        "m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><body><freejoint/>"
        '<geom size="0.1"/></body></worldbody></mujoco>\')\n'
        "d = mujoco.MjData(m); d.qvel[:] = np.nan; mujoco.mj_step(m, d)\n"
        "assert d.warning[mujoco.mjtWarning.mjWARN_BADQVEL].number == 1\n"
    )
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "MuJoCo warning" in r.stderr and "unstable" in r.stderr
    assert list(tmp_path.iterdir()) == []  # no MUJOCO_LOG.TXT
