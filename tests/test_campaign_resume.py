"""A campaign SIGKILLed mid-run (parent and its pool workers) resumes without loss or duplicates."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import fake_trial

from naograsp.campaign import TrialSpec, make_specs, run_campaign, store

ROOT = Path(__file__).resolve().parents[1]
N = 20
SLEEP_S = 0.2

CHILD = f"""
import sys
from naograsp.campaign import make_specs, run_campaign

if __name__ == "__main__":
    params = [{{"sleep_s": {SLEEP_S!r}, "i": i}} for i in range({N})]
    specs = make_specs("kill", {{"k": 1}}, params, seed=7)
    run_campaign(sys.argv[1], specs, "fake_trial:run", workers=2, quiet=True)
"""


def the_specs():
    return make_specs("kill", {"k": 1}, [{"sleep_s": SLEEP_S, "i": i} for i in range(N)], seed=7)


def test_resume_after_sigkill(tmp_path):
    out = tmp_path / "camp"
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), str(ROOT / "tests"), env.get("PYTHONPATH", "")])
    proc = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(out)],
        env=env,
        cwd=tmp_path,
        start_new_session=True,  # its own process group: the kill takes its workers too
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    try:
        deadline = time.monotonic() + 40
        while len(list(store.iter_trial_files(out))) < 5:
            if proc.poll() is not None:
                raise AssertionError(f"campaign exited early: {proc.stderr.read().decode()}")
            assert time.monotonic() < deadline, "campaign made no progress"
            time.sleep(0.02)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        proc.stdout.close()
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL

    # Every final file is complete JSON for a real trial; nothing was half-written.
    files = list(store.iter_trial_files(out))
    assert 5 <= len(files) < N
    ids = {s.trial_id for s in the_specs()}
    for p in files:
        rec = json.loads(p.read_text())
        assert rec["trial_id"] == p.stem and p.stem in ids
        for key in (
            "config_hash",
            "outcome",
            "success",
            "seed",
            "final_error_m",
            "trial_start_wall_s",
            "trial_wall_s",
        ):
            assert key in rec, (p.name, key)
    assert (out / "manifest.json").exists()
    assert not (out / "trials.csv").exists()  # the run never reached its end
    before = {p.stem: p.read_bytes() for p in files}

    # A torn file and a leftover temp file (as a crash during a write would leave)
    # must not count as done.
    missing = sorted(ids - set(before))
    torn = missing[0]
    (store.trials_dir(out) / f"{torn}.json").write_text('{"trial_id": "' + torn + '", "outc')
    (store.trials_dir(out) / f".{missing[1]}.json.x1y2.tmp").write_text("{}")

    fake_trial.CALLS.clear()
    df = run_campaign(out, the_specs(), "fake_trial:run", workers=1, resume=True, quiet=True)

    assert sorted(fake_trial.CALLS) == missing  # only the unfinished trials ran
    assert len(df) == N and df["trial_id"].is_unique
    csv = store.read_trials_csv(out)
    assert sorted(csv["trial_id"]) == sorted(ids) and csv["trial_id"].is_unique
    for tid, raw in before.items():  # pre-kill records untouched, not re-run
        assert (store.trials_dir(out) / f"{tid}.json").read_bytes() == raw
        start = json.loads(raw)["trial_start_wall_s"]
        assert csv.set_index("trial_id").loc[tid, "trial_start_wall_s"] == start
    # killed-run and resumed-run records agree with the trial function itself
    for spec in the_specs()[:3] + the_specs()[-3:]:
        exp = fake_trial.run(TrialSpec(spec.trial_id, {**spec.params, "sleep_s": 0}, {}, ""))
        row = csv.set_index("trial_id").loc[spec.trial_id]
        assert row["final_error_m"] == exp["final_error_m"]
        assert row["outcome"] == exp["outcome"]
    assert not list(store.trials_dir(out).glob(".*.tmp"))
    manifest = json.loads((out / "manifest.json").read_text())
    assert [r["n_todo"] for r in manifest["runs"]] == [N, N - len(before)]
