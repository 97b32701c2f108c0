"""compare-methods end to end on a tiny campaign: the two built-in methods and the installed
example plugin meet the same cubes with the same seeds (checked from the trial records), and
every output number follows from those records; sweep-grid runs the plugin as module:Class;
the reproduction's comparison reuses the sweep's virtual-thumb trials."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from plugin_site import PLUGIN, TARGET, installed
from typer.testing import CliRunner

from naograsp.campaign.sampling import sample_positions, trial_seeds
from naograsp.campaign.stats import mcnemar_exact, wilson_interval
from naograsp.cli import app
from naograsp.experiment.config import load_config
from naograsp.experiment.reach import ReachGrid
from naograsp.experiment.workspace import campaign_region

METHODS = ("virtual-thumb", "mbt", PLUGIN)
N_POS = 2


@pytest.fixture(scope="module")
def plugin(tmp_path_factory):
    with installed(tmp_path_factory.mktemp("site")) as site:
        yield site


@pytest.fixture(scope="module")
def comparison(plugin, tmp_path_factory):
    out = tmp_path_factory.mktemp("cmp") / "c"
    args = ["compare-methods", "--methods", ",".join(METHODS), "--positions", str(N_POS)]
    r = CliRunner().invoke(app, [*args, "--workers", "1", "--quiet", "--out", str(out)])
    assert r.exit_code == 0, r.output + r.stderr
    return out, r.output


def _records(directory: Path) -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted((directory / "trials").glob("*.json"))]


def _stub_reach(monkeypatch):
    """A small reach grid instead of the 5 s kinematic one (sweep figures only)."""
    xs, ys = np.linspace(-0.1, 0.1, 5), np.linspace(-0.2, 0.1, 4)
    grid = ReachGrid(xs, ys, np.arange(20).reshape(4, 5) % 2 == 0)
    monkeypatch.setattr("naograsp.experiment.studies.sweep_reach", lambda cfg, region: grid)


def test_every_method_meets_the_same_cubes_and_seeds(comparison):
    out, _ = comparison
    recs = _records(out)
    assert len(recs) == len(METHODS) * N_POS
    by_method: dict[str, set] = {}
    for r in recs:
        key = (round(r["cube_xy"][0], 5), round(r["cube_xy"][1], 5), r["repeat"], r["seed"])
        by_method.setdefault(r["method"], set()).add(key)
    assert sorted(by_method) == sorted(METHODS)
    sets = list(by_method.values())
    assert all(s == sets[0] for s in sets)
    # ... and they are the cubes and seeds a virtual-thumb sweep with this seed would use
    xy = sample_positions(N_POS, campaign_region(load_config(None)), 0)
    expected = {
        (round(float(x), 5), round(float(y), 5), 0, s)
        for (x, y), s in zip(xy, trial_seeds(0, N_POS), strict=True)
    }
    assert sets[0] == expected


def test_outputs_follow_from_the_trial_records(comparison):
    out, stdout = comparison
    recs = pd.DataFrame(_records(out))
    res = json.loads((out / "compare.json").read_text())
    md = (out / "compare.md").read_text()
    assert res["methods"] == list(METHODS)
    ok = {m: recs.set_index(["seed"])[recs["method"].to_numpy() == m]["success"] for m in METHODS}
    for m in METHODS:
        k, n = int(ok[m].sum()), len(ok[m])
        s = res["per_method"][m]
        assert (s["k"], s["n"]) == (k, n)
        assert (s["ci_low"], s["ci_high"]) == pytest.approx(wilson_interval(k, n))
        assert f"| `{m}` | {k}/{n} = {100 * k / n:.0f} %" in md
        assert f"{m}: {k}/{n}" in stdout
        sub = recs[(recs["method"] == m) & recs["success"]]
        t = res["per_method"][m]["grasp_time_s"]
        assert t["n"] == len(sub)
        if len(sub):  # time to grasp: from the records' grasp_time_s
            assert t["median"] == pytest.approx(float(np.median(sub["grasp_time_s"])))
            assert (sub["grasp_time_s"] < sub["sim_time_s"]).all()
    assert len(res["pairs"]) == 3
    for p in res["pairs"]:
        a, b = ok[p["a"]], ok[p["b"]].reindex(ok[p["a"]].index)  # paired by seed
        b_, c_ = int((a & ~b).sum()), int((~a & b).sum())
        assert (p["a_only"], p["b_only"]) == (b_, c_)
        assert p["p"] == mcnemar_exact(b_, c_)
        assert f"| `{p['a']}` | `{p['b']}` | {N_POS} |" in md
    trials = pd.read_csv(out / "trials.csv")
    assert len(trials) == len(recs) and set(trials["method"]) == set(METHODS)
    for f in ("success_maps.png", "grasp_time.png", "outcomes.png", "reach.json"):
        assert (out / f).stat().st_size > 0, f


def test_resume_runs_nothing_and_rewrites_the_same_report(comparison):
    out, _ = comparison
    before = (out / "compare.md").read_text()
    args = ["compare-methods", "--methods", ",".join(METHODS), "--positions", str(N_POS)]
    r = CliRunner().invoke(app, [*args, "--workers", "1", "--quiet", "--out", str(out)])
    assert r.exit_code == 2 and "--resume" in r.stderr  # a finished campaign is not overwritten
    r = CliRunner().invoke(app, [*args, "--workers", "1", "--quiet", "--resume", "--out", str(out)])
    assert r.exit_code == 0, r.stderr
    assert json.loads((out / "summary.json").read_text())["n_run"] == 0
    assert (out / "compare.md").read_text() == before


def test_sweep_grid_runs_the_plugin_as_module_class_with_the_same_trials(
    comparison, tmp_path, monkeypatch
):
    """The same class by module:Class through sweep-grid: the same cubes and seeds give the same
    trials as in the comparison (determinism by seed, whichever command runs them)."""
    _stub_reach(monkeypatch)
    out = tmp_path / "s"
    args = ["sweep-grid", "--method", TARGET, "--positions", str(N_POS), "--workers", "1"]
    r = CliRunner().invoke(app, [*args, "--quiet", "--out", str(out)])
    assert r.exit_code == 0, r.output + r.stderr
    sweep = {r["seed"]: r for r in _records(out)}
    assert all(t.startswith("sweep-examples.blob_servo_BlobServo-") for t in
               (r["trial_id"] for r in sweep.values()))  # fmt: skip
    cmp_recs = {r["seed"]: r for r in _records(comparison[0]) if r["method"] == PLUGIN}
    assert sorted(sweep) == sorted(cmp_recs)
    for seed, rec in sweep.items():
        other = cmp_recs[seed]
        assert rec["method"] == TARGET
        for k in ("cube_xy", "outcome", "sim_time_s", "grasp_time_s", "servo_converged_s"):
            assert rec.get(k) == other.get(k), (k, rec.get(k), other.get(k))


def test_reproduce_comparison_reuses_the_sweep_trials(tmp_path, monkeypatch):
    """reproduce: the virtual-thumb trials of its sweep, the mbt run at the same cubes only."""
    from naograsp.campaign import RunOptions
    from naograsp.commands import sweep_grid
    from naograsp.experiment import workspace
    from naograsp.experiment.compare_methods import reproduce_comparison
    from naograsp.reports.comparison import comparison_section

    _stub_reach(monkeypatch)
    footprints = []  # each one builds a simulated world: once per sweep, once per comparison
    real_footprint = workspace.camera_footprint
    monkeypatch.setattr(
        workspace, "camera_footprint", lambda *a: footprints.append(a) or real_footprint(*a)
    )
    cfg = load_config(None)  # ideal realism here: the pairing, not the rates, is under test
    sweep_grid(cfg, RunOptions(tmp_path / "sweep", quiet=True), positions=N_POS)
    assert len(footprints) == 1  # positions, region and map of the sweep from one footprint
    df = reproduce_comparison(cfg, RunOptions(tmp_path, quiet=True), N_POS)
    assert set(df["method"]) == {"mbt"} and len(df) == N_POS
    assert len(footprints) == 2
    lines = comparison_section(tmp_path)
    assert len(footprints) == 3  # the comparison's region and maps from one footprint
    assert footprints[0] == footprints[1] == footprints[2]  # the virtual thumb's view, each time
    text = "\n".join(lines)
    assert lines[0].startswith("## 4. Method comparison")
    assert "same configuration but for the method" in text
    res = json.loads((tmp_path / "compare" / "compare.json").read_text())
    assert res["n_pairs"] == N_POS and res["methods"] == ["virtual-thumb", "mbt"]
    vt = pd.read_csv(tmp_path / "sweep" / "trials.csv")
    assert res["per_method"]["virtual-thumb"]["k"] == int(vt["success"].sum())
    assert (tmp_path / "compare" / "success_maps.png").stat().st_size > 0
