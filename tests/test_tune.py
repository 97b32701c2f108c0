"""`naograsp tune` (issue 20): the search space against its sources, the evaluation of a
candidate's runs, the storage (resume, a study of another search space, SIGKILL), the outputs
and bad input. Fast tests replace the simulated runs by a stub (``commands.tune(evaluate=)``);
the real runs are the slow-marked tests at the end."""

from __future__ import annotations

import contextlib
import math
import os
import re
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from cli_run import cli

optuna = pytest.importorskip("optuna")

from naograsp import campaign as camp  # noqa: E402
from naograsp import commands  # noqa: E402
from naograsp.control.gains import AdaptiveGain, SwitchingGain  # noqa: E402
from naograsp.experiment import tune as tn  # noqa: E402
from naograsp.experiment.config import ConfigError, load_config  # noqa: E402
from naograsp.experiment.tune import storage as tune_storage  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FACTS = (ROOT / "docs" / "nao-facts.md").read_text()


def _cfg():
    return load_config(None, {"trial": {"method": "mbt", "realism": "paper"}})


def _base(strategy="adaptive"):
    return tn.base_config(_cfg(), strategy)


# ------------------------------------------------------------------ search space vs sources


def test_rate_bounds_from_the_20_hz_period_and_the_task_time_limit():
    # 20 Hz (both papers): dt = 0.05 s, the Euler step 1 - λ dt >= 0 up to λ = 20 1/s.
    for task in tn.TASKS:
        s = tn.task_scale(_base(), task)
        assert s.rate_max == pytest.approx(20.0)
    vis = tn.task_scale(_base(), "visibility")
    # Table I: e0 = 0.3, e_inf = 0.005; the head is waited for 45 s (configs/mbt.toml)
    assert vis.rate_min == pytest.approx(math.log(0.3 / 0.005) / 45.0)
    pre = tn.task_scale(_base(), "pregrasp")
    assert pre.rate_min == pytest.approx(math.log(0.25 / 0.005) / 25.0)  # arm_phase_timeout_s
    grasp = tn.task_scale(_base(), "grasp")
    assert grasp.e0 == pytest.approx(0.02)  # configs/paper001.toml's pre-grasp height
    assert grasp.rate_min == pytest.approx(math.log(0.02 / 0.001) / 25.0)


def _facts_speed(joint: str) -> float:
    row = next(ln for ln in FACTS.splitlines() if ln.startswith(f"| {joint} |"))
    return float(row.split("|")[-3])


def test_velocity_bounds_from_the_published_joint_speeds_and_lengths():
    head = min(_facts_speed("HeadYaw"), _facts_speed("HeadPitch"))
    assert tn.head_speed_limit() == pytest.approx(head)
    # The facts sheet's official lengths (mm) and configs/mbt.toml's grasp point in r_gripper:
    # the grasp point's distance from each joint is at most the sum of the link lengths beyond
    # it (triangle inequality), the elbow's origin (UpperArmLength, ElbowOffsetY) and the grasp
    # point's (HandOffsetX + gx, 0, -HandOffsetZ + gz) taken as vectors.
    keys = ("UpperArmLength", "ElbowOffsetY", "LowerArmLength", "HandOffsetX", "HandOffsetZ")
    mm = dict(re.findall(r"(" + "|".join(keys) + r") ([\d.]+)", FACTS))
    up, ey, low, hx, hz = (float(mm[k]) / 1000 for k in keys)
    mbt_toml = (ROOT / "configs" / "mbt.toml").read_text()
    gx, gy, gz = (float(x) for x in re.search(r"grasp_point_in_gripper = \[([^\]]+)\]", mbt_toml).group(1).split(","))  # fmt: skip
    tool = math.sqrt((hx + gx) ** 2 + gy**2 + (gz - hz) ** 2)
    assert tool == pytest.approx(math.hypot(0.08575, 0.03631))  # (57.75 + 28, -12.31 - 24) mm
    shoulder, elbow = math.hypot(up, ey) + low + tool, low + tool
    speeds = {j: _facts_speed(f"L{j}") for j in ("ShoulderPitch", "ShoulderRoll", "ElbowYaw", "ElbowRoll", "WristYaw")}  # fmt: skip
    v = (
        (speeds["ShoulderPitch"] + speeds["ShoulderRoll"]) * shoulder
        + (speeds["ElbowYaw"] + speeds["ElbowRoll"]) * elbow
        + speeds["WristYaw"] * tool
    )
    cfg_point = tn.mbt_config(_base()).grasp.grasp_point_in_gripper
    assert tn.hand_speed_limit(cfg_point) == pytest.approx(v)
    assert tn.arm_levers(cfg_point)["RShoulderPitch"] == pytest.approx(shoulder)
    vis = tn.task_scale(_base(), "visibility")
    assert vis.rate_far_max == pytest.approx(min(20.0, head / 0.3))
    pre = tn.task_scale(_base(), "pregrasp")
    assert pre.rate_far_max == pytest.approx(min(20.0, v / 0.25))


def test_every_sampled_point_is_a_valid_law_and_from_visp_round_trips():
    rng = np.random.default_rng(1)
    for task in tn.TASKS:
        for strategy in tn.TUNE_STRATEGIES:
            base = _base(strategy)
            space = tn.search_space(base, task, strategy)
            for _ in range(50):
                raw = {p.name: _draw(rng, p) for p in space}
                g = tn.physical_gains(base, task, strategy, raw)
                if strategy == "switching":
                    law = SwitchingGain(g["lam0"], g["lam1"], g["e_lim"])
                    assert law.lam0 <= law.lam1 <= 20.0 + 1e-9
                    continue
                law = AdaptiveGain(g["lam0"], g["a"], g["b"])
                assert law.gain(0.0) == pytest.approx(g["gain_at_zero"])
                assert law.gain(1e9) == pytest.approx(g["gain_at_inf"])
                # λ'(0) by a one-sided difference (ViSP: its magnitude): step well inside the
                # error scale 1/b (truncation b h / 2 = 5e-5 relative), rounding allowed for
                h = 1e-4 / max(g["b"], 1.0)
                slope = (law.gain(0.0) - law.gain(h)) / h
                rounding = 8 * np.finfo(float).eps * law.gain(0.0) / h
                assert slope == pytest.approx(g["slope_at_zero"], rel=1e-3, abs=rounding)
                values = tn.task_values(task, strategy, g, tn.task_table(base, task))
                tn.tuned_config(base, task, values)  # the config validates every law


def _draw(rng, p: tn.Param) -> float:
    if p.log:
        return float(np.exp(rng.uniform(np.log(p.low), np.log(p.high))))
    return float(rng.uniform(p.low, p.high))


def test_the_share_spans_far_field_rate_to_one_over_dt():
    base = _base()
    lo = tn.physical_gains(base, "visibility", "adaptive", {"gain_at_inf": 0.5, "gain_at_zero_share": 0.0, "slope_at_zero": 3.0})  # fmt: skip
    hi = tn.physical_gains(base, "visibility", "adaptive", {"gain_at_inf": 0.5, "gain_at_zero_share": 1.0, "slope_at_zero": 3.0})  # fmt: skip
    mid = tn.physical_gains(base, "visibility", "switching", {"lam0": 0.5, "lam1_share": 0.5, "e_lim": 0.05})  # fmt: skip
    assert lo["gain_at_zero"] == pytest.approx(0.5) and lo["a"] == 0.0
    assert hi["gain_at_zero"] == pytest.approx(20.0)
    assert mid["lam1"] == pytest.approx(math.sqrt(0.5 * 20.0))  # log-midpoint


def test_a_tuned_inf_rate_above_table_i_lam1_keeps_the_switching_law_valid():
    base = _base()
    table = tn.task_table(base, "visibility")
    g = {"lam0": 2.0, "a": 1.0, "b": 3.0}
    values = tn.task_values("visibility", "adaptive", g, table)
    assert values["lam1"] == 2.0 and table["lam1"] < 2.0
    tn.tuned_config(base, "visibility", values)


# ------------------------------------------------------------------ evaluation of runs


def test_objective_and_constraints_from_a_hand_made_campaign_table():
    df = pd.DataFrame(
        {
            "seed": [1, 2, 3],
            "outcome": ["success", "lost_target", "failure"],
            "success": [True, False, False],
            "converge_time_s.visibility": [2.0, None, 4.0],
            "longest_coast_s_pregrasp": [0.0, 0.1, 0.05],
            "longest_coast_s": [0.5, 2.1, 0.0],
            "confirmed_share": [1.0, 0.5, 0.9],
            "tune_overshoot": [0.1, 0.3, 0.2],
        }
    )
    ev = tn.evaluate_runs(df, "visibility", 45.0, "overshoot")
    assert ev.objective == pytest.approx((2.0 + 45.0 + 4.0) / 3)
    assert ev.constraints == {
        "lost_target": 1.0,
        "unconfirmed_clear_view_s": pytest.approx(0.15),
        "not_converged": 1.0,
        "sim_errors": 0.0,
    }
    assert ev.second == pytest.approx(0.2)


def test_peak_speed_and_overshoot_from_a_hand_made_trace():
    # the head yaw at 2 rad/s for 0.25 s then still, the error past the goal by 0.03 at the end
    yaw = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.5, 0.5]
    ex = [0.3, 0.2, 0.1, 0.05, 0.0, -0.01, -0.03, -0.02]
    rows = [
        {"t": 0.05 * i, "vis_ex": e, "vis_ey": 0.0, "q_HeadYaw": y, "q_HeadPitch": 0.0}
        for i, (y, e) in enumerate(zip(yaw, ex, strict=True))
    ]
    rows.append({"t": 0.4, "phase": "lift"})  # no visibility columns: not the task's row
    m = tn.task_motion(rows, "visibility")
    assert tn.SPEED_SPAN_FRAMES == 5
    assert m["tune_peak_joint_speed"] == pytest.approx(0.5 / 0.25)
    assert m["tune_overshoot"] == pytest.approx(0.03 / 0.3)


def test_paired_bootstrap_interval_of_the_improvement():
    seeds = list(range(10))
    tb = np.linspace(10.0, 14.0, 10)
    ta = tb - 3.0 + 0.1 * np.sin(np.arange(10))

    def df(t):
        return pd.DataFrame({"seed": seeds, "outcome": "success", "success": True, "converge_time_s.visibility": t})  # fmt: skip

    s = tn.validation_stats(df(ta), df(tb), "visibility", 45.0, seed=0)
    d = tb - ta
    assert s["improvement_s"] == pytest.approx(d.mean())
    lo, hi = s["improvement_s_ci95"]
    assert d.min() <= lo <= d.mean() <= hi <= d.max()
    assert s["improvement_rel"] == pytest.approx(1 - ta.mean() / tb.mean())


def test_validation_seeds_are_disjoint_from_the_tuning_seeds():
    tune = tn.tuning_seeds(0, 5)
    val = tn.validation_seeds(0, 40, tune)
    assert len(val) == 40 == len(set(val)) and not set(val) & set(tune)
    # the tuning seeds are SeedSequence(seed)'s first children, as the campaigns' (sampling.py)
    assert tune == [int(c.generate_state(1)[0]) for c in np.random.SeedSequence(0).spawn(5)]


# ------------------------------------------------------------------ the study with a stub


def stub_evaluate(cfg, seeds, number):
    """Deterministic in the candidate: the adaptive law's continuous convergence time from e0 =
    0.3 to 0.005; λ(0) above 10 1/s "loses the target"."""
    from naograsp.control.gains import continuous_convergence_time

    t = cfg.mbt["tasks"]["visibility"]
    law = AdaptiveGain(t["lam0"], t["adaptive_a"], t["adaptive_b"])
    return tn.Evaluation(
        continuous_convergence_time(law, 0.3, 0.005),
        {"lost_target": float(law.gain(0.0) > 10.0)},
        None,
        {"seed": list(seeds)},
    )


def _run_stub(out: Path, trials: int, resume: bool = False, **kw):
    req = tn.TuneRequest(trials=trials, seeds=2, validation_seeds=0, **kw)
    return commands.tune(_cfg(), camp.RunOptions(out, resume=resume, quiet=True), req, evaluate=stub_evaluate)  # fmt: skip


def _load(out: Path, name="mbt-visibility-adaptive-paper"):
    return optuna.load_study(study_name=name, storage=f"sqlite:///{out / 'tune.db'}")


def test_stub_study_writes_its_files_resumes_to_the_total_and_refuses_a_rerun(tmp_path):
    out = tmp_path / "t"
    s = _run_stub(out, 6)
    for f in ("best.toml", "tune.db", "trials.csv", "summary.json", "optimization_history.png"):
        assert (out / f).is_file(), f
    study = _load(out)
    done = [t for t in study.trials if t.state.name == "COMPLETE"]
    assert len(done) == 6
    first = {t.number: (t.params, t.values) for t in done}
    with pytest.raises(ConfigError, match="--resume"):
        _run_stub(out, 9)
    _run_stub(out, 9, resume=True)
    study = _load(out)
    done = [t for t in study.trials if t.state.name == "COMPLETE"]
    assert len(done) == 9 and sorted(t.number for t in done) == list(range(9))
    for t in done:
        if t.number in first:
            assert (t.params, t.values) == first[t.number]
    # resumed: not the first run's random start-up points again
    assert {tuple(t.params.values()) for t in done if t.number >= 6}.isdisjoint(
        {tuple(p.values()) for p, _ in first.values()}
    )
    # the best is feasible, and best.toml loads with its values in the keys mbt.toml uses
    best = min((t for t in done if t.constraints["lost_target"] <= 0), key=lambda t: t.value)
    s = _run_stub(out, 9, resume=True)  # nothing to add: the outputs again
    assert s["n_run_now"] == 0 and s["best_trial"] == best.number
    cfg = load_config(out / "best.toml")
    vis = cfg.mbt["tasks"]["visibility"]
    assert vis["lam0"] == pytest.approx(best.user_attrs["gain_at_inf"])
    assert vis["adaptive_a"] == pytest.approx(best.user_attrs["gain_at_zero"] - best.user_attrs["gain_at_inf"])  # fmt: skip
    assert cfg.trial.gain == "adaptive" and cfg.mbt["servo"]["initial_head_offset_rad"] == [-0.31, 0.0]  # fmt: skip
    csv = pd.read_csv(out / "trials.csv")
    assert len(csv) == 9 and {"user_attrs_gain_at_zero", "user_attrs_b", "params_slope_at_zero"} <= set(csv.columns)  # fmt: skip
    assert study.user_attrs["search_space"] == tn.space_record(tn.search_space(_base(), "visibility", "adaptive"))  # fmt: skip


def test_fresh_studies_with_the_same_seed_sample_the_same_points(tmp_path):
    _run_stub(tmp_path / "a", 4)
    _run_stub(tmp_path / "b", 4)
    pa = [t.params for t in _load(tmp_path / "a").trials]
    pb = [t.params for t in _load(tmp_path / "b").trials]
    assert pa == pb


def test_a_second_objective_gives_a_pareto_front(tmp_path):
    def ev(cfg, seeds, number):
        e = stub_evaluate(cfg, seeds, number)
        t = cfg.mbt["tasks"]["visibility"]
        return tn.Evaluation(e.objective, e.constraints, t["lam0"] + t["adaptive_a"], e.per_seed)

    req = tn.TuneRequest(trials=6, seeds=2, validation_seeds=0, second_objective="peak_joint_speed")
    s = commands.tune(_cfg(), camp.RunOptions(tmp_path, quiet=True), req, evaluate=ev)
    assert s["study"] == "mbt-visibility-adaptive-paper-peak_joint_speed"
    assert (tmp_path / "pareto_front.png").is_file() and len(s["best_values"]) == 2


# ------------------------------------------------------------------ bad input


def _refused(r, *needles):
    lines = r.error_lines()
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert len(lines) == 1, lines
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


@pytest.mark.parametrize(
    "args,needle",
    [
        (["--task", "reach"], "--task"),
        (["--strategy", "exponential"], "--strategy"),
        (["--method", "virtual-thumb"], "--method"),
        (["--trials", "0"], "--trials"),
        (["--seeds", "0"], "--seeds"),
        (["--second-objective", "energy"], "--second-objective"),
        (["--storage", "nosuchdb://x"], "--storage"),
        (["--storage", "sqlite:////nonexistent-dir/sub/x.db"], "--storage"),
        (["--realism", "rough"], "realism"),
    ],
)
def test_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path, args, needle):
    _refused(cli(["tune", *args, "--out", tmp_path / "o"], tmp_path), needle)
    assert list(tmp_path.iterdir()) == []


def test_an_existing_study_without_resume_or_with_another_space_exits_2(tmp_path):
    out = tmp_path / "t"
    _run_stub(out, 2, study="S")
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*")}
    _refused(cli(["tune", "--study", "S", "--trials", "3", "--out", out], tmp_path), "--resume")
    r = cli(["tune", "--study", "S", "--strategy", "switching", "--resume", "--out", out], tmp_path)
    _refused(r, "search space")
    r = cli(["tune", "--study", "S", "--seeds", "3", "--resume", "--out", out], tmp_path)
    _refused(r, "tuning seeds")
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*")} == before


# ------------------------------------------------------------------ SIGKILL, then resume

_KILL_SCRIPT = """
import sys, time
sys.path.insert(0, {tests!r})
from naograsp import campaign as camp, commands
from naograsp.experiment import tune as tn
from naograsp.experiment.config import load_config
import test_tune

def slow(cfg, seeds, number):
    time.sleep(0.4)
    return test_tune.stub_evaluate(cfg, seeds, number)

cfg = load_config(None, {{"trial": {{"method": "mbt", "realism": "paper"}}}})
req = tn.TuneRequest(trials=50, seeds=2, validation_seeds=0)
commands.tune(cfg, camp.RunOptions({out!r}, quiet=True), req, evaluate=slow)
"""


def _complete(out: Path) -> list:
    if not (out / "tune.db").exists():
        return []
    try:
        return [t for t in _load(out).trials if t.state.name == "COMPLETE"]
    except Exception:  # the study not created yet, or the database busy
        return []


def _kill_mid_study_url(url: str, script: str, k: int, timeout: float = 120) -> list:
    def complete():
        try:
            st = optuna.load_study(study_name="mbt-visibility-adaptive-paper", storage=url)
            return [t for t in st.trials if t.state.name == "COMPLETE"]
        except Exception:
            return []

    def running_beat() -> bool:
        """A RUNNING trial has its first heartbeat row: Optuna fails a stale trial only from
        its heartbeats (a trial killed before its first one stays RUNNING), so the kill waits."""
        try:
            with contextlib.closing(sqlite3.connect(url.removeprefix("sqlite:///"))) as con:
                q = (
                    "select count(*) from trials t join trial_heartbeats h"
                    " on h.trial_id = t.trial_id where t.state = 'RUNNING'"
                )
                return con.execute(q).fetchone()[0] > 0
        except sqlite3.Error:  # the tables not created yet, or the database busy
            return False

    return _kill(script, complete, k, timeout, ready=running_beat)


def _kill_mid_study(out: Path, script: str, k: int, timeout: float) -> list:
    return _kill(script, lambda: _complete(out), k, timeout)


def _kill(script: str, complete, k: int, timeout: float, ready=None) -> list:
    """SIGKILL the study ``script`` once ``k`` trials are complete (and ``ready()``, when given,
    holds: e.g. the next trial's first heartbeat written); the complete trials it left."""
    proc = subprocess.Popen(
        [sys.executable, "-c", script], start_new_session=True,
        env=dict(os.environ, PYTHONPATH=str(ROOT)),
    )  # fmt: skip
    t0 = time.monotonic()
    try:
        while len(complete()) < k or (ready is not None and not ready()):
            assert proc.poll() is None, "the tune ended before it was killed"
            assert time.monotonic() - t0 < timeout, "no trial completed in time"
            time.sleep(0.05)
        time.sleep(0.2)  # into the next trial's evaluation
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    # The finished trials as the killed process left them. Read until a read succeeds: a read
    # that fails (the database busy, e.g. a journal the kill left behind) returns [], and at
    # least k trials were complete before the kill.
    deadline = time.monotonic() + 30
    while len(done := complete()) < k:
        assert time.monotonic() < deadline, "the study cannot be read after the kill"
        time.sleep(0.1)
    return done


def test_a_sigkilled_stub_study_resumes_without_losing_or_repeating_a_trial(tmp_path):
    out = tmp_path / "t"
    script = _KILL_SCRIPT.format(tests=str(ROOT / "tests"), out=str(out))
    before = {t.number: (t.params, t.values) for t in _kill_mid_study(out, script, 2, 120)}
    assert len(before) >= 2
    n_target = len(before) + 3
    killed = [t.number for t in _load(out).trials if t.state.name == "RUNNING"]
    _run_stub(out, n_target, resume=True)  # default storage: its RUNNING trials are FAIL now
    trials = _load(out).trials
    done = {t.number: (t.params, t.values) for t in trials if t.state.name == "COMPLETE"}
    assert len(done) == n_target
    assert all(done[n] == v for n, v in before.items())
    numbers = [t.number for t in trials]
    assert len(numbers) == len(set(numbers))
    assert not [t for t in trials if t.state.name == "RUNNING"]
    assert all(trials[n].state.name == "FAIL" for n in killed)


def test_a_shared_storage_fails_a_dead_trial_once_its_heartbeat_is_stale(tmp_path, monkeypatch):
    url = f"sqlite:///{tmp_path / 'shared.db'}"
    out = tmp_path / "t"
    script = _KILL_SCRIPT.format(tests=str(ROOT / "tests"), out=str(out)).replace(
        "validation_seeds=0)", f"validation_seeds=0, storage={url!r})"
    )
    monkeypatch.setattr(tune_storage, "HEARTBEAT_S", 1)
    done = _kill_mid_study_url(url, script, 1)
    monkeypatch.setattr(tune_storage, "GRACE_S", 1)
    # the killed trial's heartbeat stale now: older than GRACE_S even in SQLite's whole seconds
    # (CURRENT_TIMESTAMP against the stored beat: 1.5 s can floor to 1 s, not > 1)
    time.sleep(2.5)
    req = tn.TuneRequest(trials=len(done) + 1, seeds=2, validation_seeds=0, storage=url)
    commands.tune(_cfg(), camp.RunOptions(out, resume=True, quiet=True), req, evaluate=stub_evaluate)  # fmt: skip
    trials = optuna.load_study(study_name="mbt-visibility-adaptive-paper", storage=url).trials
    assert not [t for t in trials if t.state.name == "RUNNING"]
    assert sum(t.state.name == "COMPLETE" for t in trials) == len(done) + 1


# ------------------------------------------------------------------ real runs (slow)


@pytest.mark.slow
def test_acceptance_tune_resume_then_a_trial_with_best_toml(tmp_path):
    d = tmp_path / "D"
    base = ["tune", "--task", "visibility", "--strategy", "adaptive", "--seeds", "2",
            "--workers", "1", "--validation-seeds", "2", "--quiet", "--out", d]  # fmt: skip
    r = cli([*base, "--trials", "6"], tmp_path)
    assert r.returncode == 0, r.stderr
    assert (d / "best.toml").is_file() and (d / "validation.md").is_file()
    assert len(_complete(d)) == 6
    r = cli([*base, "--trials", "9", "--resume"], tmp_path)
    assert r.returncode == 0, r.stderr
    assert len(_complete(d)) == 9 and len(_load(d).trials) == 9
    r = cli(["trial", "--method", "mbt", "--gain", "adaptive", "--config", d / "best.toml", "--out", tmp_path / "tr"], tmp_path)  # fmt: skip
    assert r.returncode == 0, r.stderr
    # the trial ran the tuned law: the trace's visibility gain is eq. 7 with best.toml's values
    vis = load_config(d / "best.toml").mbt["tasks"]["visibility"]
    law = AdaptiveGain(vis["lam0"], vis["adaptive_a"], vis["adaptive_b"])
    tr = pd.read_csv(tmp_path / "tr" / "trace.csv").dropna(subset=["vis_lam"])
    expect = [law.gain(e) for e in tr["vis_norm"]]
    assert np.allclose(tr["vis_lam"], expect, rtol=1e-9)


_REAL_KILL_SCRIPT = """
import sys
from naograsp.cli import main
sys.exit(main(["tune", "--task", "visibility", "--strategy", "adaptive", "--trials", "40",
               "--seeds", "1", "--workers", "1", "--validation-seeds", "0", "--quiet",
               "--out", {out!r}]))
"""


@pytest.mark.slow
def test_a_sigkilled_real_tune_resumes_without_losing_or_repeating_a_trial(tmp_path):
    out = tmp_path / "t"
    before = {t.number: (t.params, t.values) for t in _kill_mid_study(out, _REAL_KILL_SCRIPT.format(out=str(out)), 2, 600)}  # fmt: skip
    target = len(before) + 2
    r = cli(["tune", "--task", "visibility", "--strategy", "adaptive", "--trials", target, "--seeds", "1",
             "--workers", "1", "--validation-seeds", "0", "--quiet", "--resume", "--out", out], tmp_path)  # fmt: skip
    assert r.returncode == 0, r.stderr
    trials = _load(out).trials
    done = {t.number: (t.params, t.values) for t in trials if t.state.name == "COMPLETE"}
    assert len(done) == target and all(done[n] == v for n, v in before.items())
    assert len({t.number for t in trials}) == len(trials)
