"""Campaign engine end to end with the fake trial (tests/fake_trial.py)."""

import dataclasses
import json
import multiprocessing
import time

import fake_trial
import pandas as pd
import pytest

from naograsp.campaign import (
    CampaignError,
    TrialSpec,
    hash_config,
    make_row,
    make_specs,
    run_campaign,
    store,
)
from naograsp.campaign.executors import run_specs
from naograsp.campaign.worker import TrialTimeout, call_with_timeout, execute_spec

FN = "fake_trial:run"
CONFIG = {"sim": {"dt": 0.002}, "camera": "bottom"}


def specs_for(n, campaign="c", seed=11, **extra):
    params = [
        {"method": "thumb", "sleep_s": 0.02, "cube_xy": [0.1 + 0.01 * i, 0.0], **extra}
        for i in range(n)
    ]
    return make_specs(campaign, CONFIG, params, seed=seed)


def with_params(spec, **kw):
    return dataclasses.replace(spec, params={**spec.params, **kw})


def expected_columns(spec):
    """What the fake trial returns for ``spec``, computed by calling it directly."""
    rec = fake_trial.run(TrialSpec(spec.trial_id, {**spec.params, "sleep_s": 0}, {}, ""))
    return {
        "outcome": rec["outcome"],
        "success": rec["success"],
        "final_error_m": rec["final_error_m"],
        "n_steps": rec["n_steps"],
        "converge_time_s.visibility": rec["converge_time_s"]["visibility"],
        "err_xyz": [float(v) for v in rec["err_xyz"]],
    }


def check_against_expectation(df, specs):
    assert list(df["trial_id"]) == sorted(s.trial_id for s in specs)
    by_id = {s.trial_id: s for s in specs}
    for _, row in df.iterrows():
        spec = by_id[row["trial_id"]]
        if spec.params.get("explode"):
            assert row["outcome"] == "sim_error"
            continue
        if spec.params["sleep_s"] > 1:
            assert row["outcome"] == "timeout" and row["trial_wall_s"] < 2.0
            continue
        exp = expected_columns(spec)
        assert row["outcome"] == exp["outcome"]
        assert bool(row["success"]) == exp["success"]
        assert row["final_error_m"] == exp["final_error_m"]
        assert row["n_steps"] == exp["n_steps"]
        assert row["converge_time_s.visibility"] == exp["converge_time_s.visibility"]
        xyz = row["err_xyz"]
        assert (json.loads(xyz) if isinstance(xyz, str) else xyz) == exp["err_xyz"]
        assert row["seed"] == spec.params["seed"]
        assert row["config_hash"] == hash_config(CONFIG)


def deterministic_part(df):
    return df[[c for c in df.columns if not c.endswith("_wall_s")]].reset_index(drop=True)


def test_specs_ids_and_seeds_are_deterministic():
    a, b = specs_for(3), specs_for(3)
    assert a == b
    assert [s.trial_id for s in a] == ["c-00000-r00", "c-00001-r00", "c-00002-r00"]
    assert len({s.params["seed"] for s in a}) == 3
    r = make_specs("d", CONFIG, [{"x": 1}], repeats=2, seed=5)
    assert [s.trial_id for s in r] == ["d-00000-r00", "d-00000-r01"]
    assert r[0].params["seed"] != r[1].params["seed"]
    assert hash(r[0]) == hash("d-00000-r00")


def test_make_row_flattens_and_resolves_collisions():
    spec = TrialSpec("x-1", {"seed": 1, "perception": {"noise": 0.5}}, {}, "h")
    row = make_row(
        spec,
        {"success": True, "seed": 2, "converge_time_s": {"visibility": 1.2}, "trial_wall_s": 0.1},
    )
    assert row["outcome"] == "success" and row["error"] is None
    assert row["perception.noise"] == 0.5
    assert row["converge_time_s.visibility"] == 1.2
    assert row["seed"] == 1 and row["result.seed"] == 2
    assert list(row)[:5] == ["trial_id", "config_hash", "outcome", "success", "error"]
    assert list(row)[-1] == "trial_wall_s"


def test_same_rows_serial_pool_and_dask(tmp_path):
    specs = specs_for(5)
    specs[2] = with_params(specs[2], explode=True)
    specs[4] = with_params(specs[4], sleep_s=5.0)  # → timeout, enforced inside each worker
    kw = dict(quiet=True, timeout_wall_s=0.4)
    t0 = time.perf_counter()
    serial = run_campaign(tmp_path / "serial", specs, FN, workers=1, **kw)
    pool = run_campaign(tmp_path / "pool", specs, FN, workers=2, **kw)
    t1 = time.perf_counter()
    dask = run_campaign(tmp_path / "dask", specs, FN, workers=2, scheduler="local", **kw)
    print(f"serial+pool {t1 - t0:.1f} s, dask {time.perf_counter() - t1:.1f} s")
    frames = {k: store.read_trials_csv(tmp_path / k) for k in ("serial", "pool", "dask")}
    for name, df in frames.items():
        assert len(df) == 5, name
        check_against_expectation(df, specs)
        pd.testing.assert_frame_equal(deterministic_part(df), deterministic_part(frames["serial"]))
    # the returned frame is the table that was written
    assert list(serial.columns) == list(frames["serial"].columns)
    assert list(serial["trial_id"]) == list(frames["serial"]["trial_id"])
    assert list(serial["outcome"]) == list(frames["serial"]["outcome"])
    assert len(pool) == len(dask) == 5
    summary = json.loads((tmp_path / "dask" / "summary.json").read_text())
    assert summary["n"] == 5 and summary["outcome_counts"]["sim_error"] == 1
    assert summary["outcome_counts"]["timeout"] == 1


def test_raising_trial_is_a_sim_error_and_the_campaign_goes_on(tmp_path):
    specs = specs_for(4)
    specs[1] = with_params(specs[1], explode=True)
    df = run_campaign(tmp_path, specs, FN, workers=1, quiet=True)
    assert len(df) == 4
    bad = df.set_index("trial_id").loc[specs[1].trial_id]
    assert bad["outcome"] == "sim_error" and not bool(bad["success"])
    assert bad["error"] == f"RuntimeError: boom in {specs[1].trial_id}"
    stored = store.load_done(tmp_path)[specs[1].trial_id]
    assert "RuntimeError" in stored["_traceback"]  # full traceback kept in the JSON only
    assert "_traceback" not in df.columns
    check_against_expectation(df, specs)


def test_timeout_outcome_and_next_trial_unaffected(tmp_path):
    specs = specs_for(2)
    slow = with_params(specs[0], sleep_s=5.0)
    df = run_campaign(tmp_path, [slow, specs[1]], FN, workers=1, quiet=True, timeout_wall_s=0.3)
    rows = df.set_index("trial_id")
    assert rows.loc[slow.trial_id, "outcome"] == "timeout"
    assert "0.3 s" in rows.loc[slow.trial_id, "error"]
    assert rows.loc[slow.trial_id, "trial_wall_s"] < 2.0
    assert rows.loc[specs[1].trial_id, "outcome"] == expected_columns(specs[1])["outcome"]


def test_call_with_timeout_never_leaks_the_async_exception():
    def work(d):
        t = time.perf_counter() + d
        while time.perf_counter() < t:
            pass
        return "ok"

    outcomes = set()
    for _ in range(60):  # deadline and completion race each other
        try:
            outcomes.add(call_with_timeout(work, 0.004, 0.004))
        except TrialTimeout:
            outcomes.add("timeout")
        for _ in range(2000):  # a pending exception would surface here
            pass
    assert outcomes <= {"ok", "timeout"}
    assert call_with_timeout(work, 0.0, 5.0) == "ok"


def test_execute_spec_records_bad_return_and_bad_path():
    spec = specs_for(1)[0]
    rec = execute_spec("builtins:repr", spec)  # returns a str, not a dict
    assert rec["outcome"] == "sim_error" and "expected a dict" in rec["error"]
    with pytest.raises(ModuleNotFoundError):
        run_campaign("/nonexistent/never", [spec], "no_such_module:run", quiet=True)


def test_worker_crash_is_isolated_in_the_pool(tmp_path):
    specs = specs_for(4)
    specs[1] = with_params(specs[1], crash=True)
    df = run_campaign(tmp_path, specs, FN, workers=2, quiet=True)
    rows = df.set_index("trial_id")
    assert len(rows) == 4
    assert rows.loc[specs[1].trial_id, "outcome"] == "sim_error"
    assert "worker process died" in rows.loc[specs[1].trial_id, "error"]
    for s in (specs[0], specs[2], specs[3]):
        assert rows.loc[s.trial_id, "outcome"] == expected_columns(s)["outcome"]
    assert not multiprocessing.active_children()


def test_interrupt_keeps_finished_trials(tmp_path):
    specs = specs_for(4)
    specs[2] = with_params(specs[2], interrupt=True)
    with pytest.raises(KeyboardInterrupt):
        run_campaign(tmp_path, specs, FN, workers=1, quiet=True)
    assert sorted(store.load_done(tmp_path)) == [s.trial_id for s in specs[:2]]
    assert len(store.read_trials_csv(tmp_path)) == 2


def test_pool_stops_cleanly_when_the_parent_is_interrupted():
    seen = []

    def on_result(spec, rec):
        seen.append(spec.trial_id)
        if len(seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_specs(specs_for(8, sleep_s=0.1), FN, workers=2, on_result=on_result)
    assert 2 <= len(seen) < 8
    assert not multiprocessing.active_children()


def test_existing_directory_rules(tmp_path):
    specs = specs_for(3)
    run_campaign(tmp_path, specs[:2], FN, quiet=True)
    with pytest.raises(CampaignError, match="resume"):
        run_campaign(tmp_path, specs[:2], FN, quiet=True)
    other = make_specs("c", {"other": 1}, [s.params for s in specs])
    with pytest.raises(CampaignError, match="config"):
        run_campaign(tmp_path, other, FN, quiet=True)
    with pytest.raises(CampaignError) as e:  # each differing setting, before and now
        run_campaign(tmp_path, other, FN, quiet=True, resume=True)
    assert "camera 'bottom' before, (not set) now" in str(e.value)
    assert "other (not set) before, 1 now" in str(e.value)
    assert "sim.dt 0.002 before, (not set) now" in str(e.value)
    (tmp_path / "manifest.json").unlink()  # without the stored config: the two hashes
    with pytest.raises(CampaignError, match=f"config_hash {hash_config(CONFIG)} before"):
        run_campaign(tmp_path, other, FN, quiet=True, resume=True)
    reseeded = specs_for(3, seed=99)
    with pytest.raises(CampaignError, match="seed"):
        run_campaign(tmp_path, reseeded, FN, quiet=True, resume=True)
    with pytest.raises(CampaignError, match="not part of this campaign"):
        run_campaign(tmp_path, specs[1:], FN, quiet=True, resume=True)
    with pytest.raises(ValueError, match="duplicate"):
        run_campaign(tmp_path / "dup", [specs[0], specs[0]], FN, quiet=True)


def test_resume_runs_only_missing_and_retries_on_request(tmp_path):
    specs = specs_for(4)
    specs[3] = with_params(specs[3], explode=True)
    run_campaign(tmp_path, specs[:2], FN, quiet=True, manifest={"seed": 11, "cli": "test"})
    before = store.load_done(tmp_path)
    fake_trial.CALLS.clear()
    df = run_campaign(tmp_path, specs, FN, quiet=True, resume=True)
    assert fake_trial.CALLS == [specs[2].trial_id, specs[3].trial_id]
    assert len(df) == 4 and df["trial_id"].is_unique
    after = store.load_done(tmp_path)
    for tid, rec in before.items():
        assert after[tid] == rec  # untouched
    fake_trial.CALLS.clear()
    run_campaign(tmp_path, specs, FN, quiet=True, resume=True)
    assert fake_trial.CALLS == []
    run_campaign(tmp_path, specs, FN, quiet=True, resume=True, retry_outcomes=["sim_error"])
    assert fake_trial.CALLS == [specs[3].trial_id]
    m = json.loads((tmp_path / "manifest.json").read_text())
    assert m["seed"] == 11 and m["cli"] == "test" and m["config"] == CONFIG
    assert m["config_hash"] == hash_config(CONFIG) and m["fn_path"] == FN
    assert [r["n_todo"] for r in m["runs"]] == [2, 2, 0, 1]
    assert set(m["packages"]) >= {"numpy", "mujoco", "pin", "opencv-python-headless", "dask"}
    assert m["python"].count(".") == 2
    assert "revision" in m["git"]


def test_progress_output_and_quiet(tmp_path, capfd):
    specs = specs_for(3)
    run_campaign(tmp_path / "loud", specs, FN, progress=True, quiet=False)
    out, err = capfd.readouterr()
    assert "3/3" in out + err and "3 trials (3 run now)" in err
    run_campaign(tmp_path / "quiet", specs, FN, progress=True, quiet=True)
    assert capfd.readouterr() == ("", "")
