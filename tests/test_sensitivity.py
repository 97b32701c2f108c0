"""The sensitivity study (`naograsp sensitivity`): the same cubes and seeds for every effect as
the ideal sweep, its CSVs against scipy and hand-computed values, bad input, and the report's
sentences following the data."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.stats import binomtest

from naograsp.campaign import RunOptions
from naograsp.experiment.config import NaograspConfig, with_trial
from naograsp.experiment.sensitivity import (
    COLUMNS,
    EFFECTS,
    SensitivityError,
    cause_table,
    sensitivity_configs,
    sensitivity_rows,
    sensitivity_specs,
    sensitivity_table,
)
from naograsp.experiment.studies import sweep_specs
from naograsp.robot.realism import EFFECT_NAMES, get_profile

FN = "fake_sensitivity_trial:run"


@pytest.fixture(scope="module")
def region():
    from naograsp.experiment.workspace import sweep_geometry

    return sweep_geometry(with_trial(NaograspConfig(), realism="ideal")).region


def test_every_effect_has_the_ideal_sweeps_cubes_and_seeds():
    cfg = NaograspConfig()
    specs = sensitivity_specs(cfg, 5, seed=7)
    # the ideal sweep as `naograsp sweep-grid --realism ideal --positions 5 --seed 7` makes it
    ideal = sweep_specs(with_trial(cfg, method="virtual-thumb", realism="ideal"), 5, seed=7)
    assert set(specs) == set(EFFECTS) == {"ideal", "paper", *EFFECT_NAMES}
    want = [(s.trial_id, s.params["cube_xy"], s.params["seed"]) for s in ideal]
    assert len({tuple(w[1]) for w in want}) == 5  # five distinct cubes
    for e, sp in specs.items():
        assert [(s.trial_id, s.params["cube_xy"], s.params["seed"]) for s in sp] == want, e
    # each row's realism is the paper profile with only that effect on
    cfgs = sensitivity_configs(cfg)
    for e in EFFECT_NAMES:
        assert get_profile(cfgs[e].trial.realism).effects == (e,)
    assert get_profile(cfgs["paper"].trial.realism).effects == EFFECT_NAMES
    assert get_profile(cfgs["ideal"].trial.realism).effects == ()
    assert len({s[0].config_hash for s in specs.values()}) == len(EFFECTS)


def _records(d: Path) -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted((d / "trials").glob("*.json"))]


def test_tiny_run_csv_values_against_scipy_and_the_records(tmp_path, region):
    from naograsp.experiment.sensitivity import run_sensitivity
    from naograsp.reports.sensitivity import write_sensitivity_outputs

    out = tmp_path / "sens"
    cfg = NaograspConfig()
    tables = run_sensitivity(
        cfg, RunOptions(out, seed=3, quiet=True), 12, region=region, trial_fn=FN
    )
    write_sensitivity_outputs(out, tables)
    df = pd.read_csv(out / "sensitivity.csv")
    assert tuple(df.columns) == COLUMNS
    assert list(df["effect"]) == list(EFFECTS)
    ref = {r["trial_id"]: r["success"] for r in _records(out / "ideal")}
    assert len(ref) == 12
    rates = set()
    for _, row in df.iterrows():
        recs = _records(out / row["effect"])
        ok = {r["trial_id"]: r["success"] for r in recs}
        assert set(ok) == set(ref)  # the same trials, paired by id
        k, n = sum(ok.values()), len(ok)
        assert (row["n"], row["successes"]) == (n, k)
        assert row["rate"] == pytest.approx(k / n)
        ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
        assert (row["ci_low"], row["ci_high"]) == pytest.approx((ci.low, ci.high), abs=1e-6)
        b = sum(ref[t] and not ok[t] for t in ref)
        c = sum(ok[t] and not ref[t] for t in ref)
        if row["effect"] == "ideal":
            assert np.isnan(row["mcnemar_p_vs_ideal"])
        else:
            want = binomtest(b, b + c, 0.5).pvalue if b + c else 1.0
            assert row["mcnemar_p_vs_ideal"] == pytest.approx(want, rel=1e-9)
        rates.add(k)
    assert len(rates) > 2  # the fake's rows differ: the test compares something
    causes = pd.read_csv(out / "sensitivity_causes.csv")
    assert tuple(causes.columns) == ("effect", "cause", "count")
    for e in EFFECTS:
        got = causes[causes["effect"] == e].set_index("cause")["count"]
        want = pd.Series([r["failure_cause"] for r in _records(out / e)]).value_counts()
        assert {c: int(v) for c, v in got.items() if v} == {c: int(v) for c, v in want.items()}
        assert got.sum() == 12 - int(df.loc[df["effect"] == e, "successes"].iloc[0])
    assert (out / "sensitivity.png").stat().st_size > 10_000
    # resumable: with one trial file gone, a run with resume runs that trial only
    files = sorted(out.glob("*/trials/*.json"))
    assert len(files) == 12 * len(EFFECTS)
    stamps = {f: f.stat().st_mtime_ns for f in files}
    files[0].unlink()
    run_sensitivity(
        cfg, RunOptions(out, seed=3, resume=True, quiet=True), 12, region=region, trial_fn=FN
    )
    assert files[0].exists()
    assert all(f.stat().st_mtime_ns == t for f, t in stamps.items() if f != files[0])


def _table(successes: list[bool], seeds=None) -> pd.DataFrame:
    n = len(successes)
    return pd.DataFrame(
        dict(
            trial_id=[f"sweep-virtual-thumb-{i:05d}-r00" for i in range(n)],
            cube_xy=[json.dumps([0.1 + 0.01 * i, -0.1]) for i in range(n)],
            seed=seeds if seeds is not None else list(range(100, 100 + n)),
            success=successes,
            outcome=["success" if s else "missed" for s in successes],
            failure_cause=[None if s else "height" for s in successes],
        )
    )


def test_hand_computed_wilson_and_mcnemar():
    # ideal 8/10; encoders fails at 5 of the ideal's successes and wins none: b = 5, c = 0
    ideal = [True] * 8 + [False] * 2
    enc = [True] * 3 + [False] * 7
    t = sensitivity_table({"ideal": _table(ideal), "encoders": _table(enc)})
    r = t.set_index("effect").loc["encoders"]
    assert (r["n"], r["successes"], r["rate"]) == (10, 3, 0.3)
    # Wilson 95 % for 3/10, by hand: centre (0.3 + z²/20)/(1 + z²/10), z = 1.96 -> 0.1078, 0.6032
    assert (r["ci_low"], r["ci_high"]) == pytest.approx((0.1078, 0.6032), abs=1e-4)
    assert r["mcnemar_p_vs_ideal"] == pytest.approx(2 / 2**5)  # 2 * P(b = 0 | 5 pairs)
    c = cause_table({"ideal": _table(ideal), "encoders": _table(enc)})
    assert int(c[(c.effect == "encoders") & (c.cause == "height")]["count"].iloc[0]) == 7


def test_other_seeds_or_trials_are_refused():
    ideal = _table([True, False, True])
    with pytest.raises(SensitivityError, match="seed"):
        sensitivity_table({"ideal": ideal, "tilt": _table([True, True, True], seeds=[100, 1, 102])})
    with pytest.raises(SensitivityError, match="partner"):
        sensitivity_table({"ideal": ideal, "tilt": _table([True, True])})


def _lines(tables):
    from naograsp.reports.sensitivity import sensitivity_lines

    return sensitivity_lines(sensitivity_rows(tables), cause_table(tables))


def test_report_sentences_follow_the_data():
    ideal = [True] * 10 + [False] * 2
    # encoders loses 6 (p = 2/64 = 0.031: significant); tilt loses 1 (p = 1: not significant)
    a = {
        "ideal": _table(ideal),
        "encoders": _table([False] * 6 + [True] * 4 + [False] * 2),
        "tilt": _table([False] + [True] * 9 + [False] * 2),
    }
    text = "\n".join(_lines(a))
    enc = next(ln for ln in text.splitlines() if ln.startswith("- `encoders` alone"))
    assert "4/12 = 33 %" in enc and "6 grasps fewer than the ideal robot" in enc
    assert "failed at 6 where the ideal robot grasped and grasped at 0 where" in enc
    assert "p = 0.031" in enc and "significant at the 5 % level" in enc and "not signif" not in enc
    tilt = next(ln for ln in text.splitlines() if ln.startswith("- `tilt` alone"))
    assert "p = 1.000" in tilt and "not significant at the 5 % level" in tilt
    assert "The single effect that costs most grasps is `encoders`: 6 grasps fewer" in text
    assert "is significant at the 5 % level" in text
    # change the data: now tilt loses most, and not significantly
    b = {
        "ideal": _table(ideal),
        "encoders": _table(ideal),
        "tilt": _table([False] * 3 + [True] * 7 + [False] * 2),
    }
    text = "\n".join(_lines(b))
    assert "The single effect that costs most grasps is `tilt`: 3 grasps fewer" in text
    assert "not significant at the 5 % level" in text.split("costs most")[1]
    enc = next(ln for ln in text.splitlines() if ln.startswith("- `encoders` alone"))
    assert "as many grasps as the ideal robot" in enc and "p = 1.000" in enc
    # no effect costs anything
    c = {"ideal": _table(ideal), "encoders": _table(ideal)}
    assert "No single effect costs grasps" in "\n".join(_lines(c))


def test_report_builds_the_section_from_the_records(tmp_path, region):
    from naograsp.experiment.sensitivity import run_sensitivity
    from naograsp.reports.report import build_report

    cfg = NaograspConfig()
    run_sensitivity(cfg, RunOptions(tmp_path / "sensitivity", seed=1, quiet=True), 6, region=region, trial_fn=FN)  # fmt: skip
    report = build_report(tmp_path).read_text()
    assert "## 5. Which of the robot's errors cost grasps" in report
    df = pd.read_csv(tmp_path / "sensitivity" / "sensitivity.csv")
    ideal = df.set_index("effect").loc["ideal"]
    assert f"{int(ideal['successes'])}/6 = " in report
    assert (tmp_path / "sensitivity" / "sensitivity.png").exists()


ROOT = Path(__file__).resolve().parents[1]


def _run(args, cwd):
    env = dict(os.environ, COLUMNS="200", PYTHONPATH=str(ROOT))
    return subprocess.run(
        [sys.executable, "-m", "naograsp.cli", *args],
        capture_output=True, text=True, cwd=cwd, timeout=120, env=env,
    )  # fmt: skip


@pytest.mark.parametrize(
    "args,needle",
    [
        (["--positions", "0"], "--positions"),
        (["--positions", "many"], "--positions"),
        (["--seed", "-1"], "--seed"),
        (["--out", "{file}"], "--out"),
        (["--workers", "2", "--scheduler", "tcp://h:1"], "--workers"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, args, needle):
    f = tmp_path / "afile.txt"
    f.write_text("x")
    out = tmp_path / "out"
    argv = ["sensitivity", *[a.replace("{file}", str(f)) for a in args]]
    if "--out" not in args:
        argv += ["--out", str(out)]
    r = _run(argv, tmp_path)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and len(lines) == 1 and needle in r.stderr, r.stderr
    assert "Traceback" not in r.stderr and r.stdout == ""
    assert not out.exists() and f.read_text() == "x"


def test_an_existing_study_without_resume_is_refused(tmp_path, region):
    from naograsp.experiment.sensitivity import run_sensitivity

    out = tmp_path / "s"
    run_sensitivity(NaograspConfig(), RunOptions(out, quiet=True), 2, region=region, trial_fn=FN)
    before = sorted(p.relative_to(out).as_posix() for p in out.rglob("*"))
    r = _run(["sensitivity", "--positions", "2", "--out", str(out)], tmp_path)
    assert r.returncode == 2 and "--resume" in r.stderr, r.stderr
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*")) == before


def test_reuse_reads_the_reproductions_sweeps_and_refuses_other_trials(tmp_path, region):
    from naograsp import campaign as camp
    from naograsp.experiment.reproduction import ReproducePlan, sensitivity_reuse
    from naograsp.experiment.sensitivity import load_sensitivity, run_sensitivity

    cfg = NaograspConfig()
    for name, realism in (("sweep_ideal", "ideal"), ("sweep", "paper")):
        c = with_trial(cfg, method="virtual-thumb", realism=realism)
        specs = sweep_specs(c, 4, seed=0, region=region)
        camp.run_campaign(tmp_path / name, specs, FN, quiet=True, progress=False)
    plan = ReproducePlan(2, 4, 1, 4)
    reuse = sensitivity_reuse(tmp_path, plan)
    assert set(reuse) == {"ideal", "paper"}
    assert sensitivity_reuse(tmp_path, ReproducePlan(2, 4, 1, 3)) == {}
    d = tmp_path / "sensitivity"
    run_sensitivity(cfg, RunOptions(d, quiet=True), 4, region=region, reuse=reuse, trial_fn=FN)
    assert not (d / "ideal").exists() and not (d / "paper").exists() and (d / "tilt").is_dir()
    src = json.loads((d / "sensitivity.json").read_text())["effects"]
    assert src["ideal"] == "../sweep_ideal" and src["tilt"] == "tilt"
    tables = load_sensitivity(d)
    assert set(tables) == set(EFFECTS)
    t = sensitivity_table(tables).set_index("effect")
    ideal = [
        json.loads(p.read_text())["success"]
        for p in (tmp_path / "sweep_ideal").glob("trials/*.json")
    ]
    assert t.loc["ideal", "successes"] == sum(ideal)
    # reused sweeps of other cubes (4 positions, not 5) are refused before any row runs
    with pytest.raises(SensitivityError, match="missing"):
        run_sensitivity(cfg, RunOptions(tmp_path / "s2", quiet=True), 5, region=region, reuse=reuse, trial_fn=FN)  # fmt: skip
    assert not (tmp_path / "s2" / "tilt").exists()
