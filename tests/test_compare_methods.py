"""compare-methods end to end on a tiny campaign (the tests marked slow; tests/test_new_user.py
runs a smaller one in the default set): the two built-in methods and the installed
example plugin meet the same cubes with the same seeds (checked from the trial records), and
every output number follows from those records; sweep-grid runs the plugin as module:Class;
the reproduction's comparison reuses the sweep's virtual-thumb trials."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from plugin_site import PLUGIN, TARGET, installed
from scipy.stats import binomtest
from typer.testing import CliRunner

from naograsp.campaign.sampling import sample_positions, trial_seeds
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


def _assert_a_picture(path: Path, panels: int = 1) -> None:
    """A PNG with something drawn on it: decodable, of a plotted figure's size, many colours,
    and (one panel per method side by side) wider than tall in proportion."""
    import matplotlib.image as mpimg

    img = mpimg.imread(path)
    h, w = img.shape[:2]
    assert h >= 200 and w >= 200, (path.name, img.shape)
    colours = np.unique((img[..., :3] * 255).astype(np.uint8).reshape(-1, 3), axis=0)
    assert len(colours) > 20, (path.name, len(colours))  # not a blank canvas
    if panels > 1:
        assert w / h > 0.8 * panels, (path.name, w, h)


def _records(directory: Path) -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted((directory / "trials").glob("*.json"))]


def _stub_reach(monkeypatch):
    """A small reach grid instead of the 5 s kinematic one (sweep figures only)."""
    xs, ys = np.linspace(-0.1, 0.1, 5), np.linspace(-0.2, 0.1, 4)
    grid = ReachGrid(xs, ys, np.arange(20).reshape(4, 5) % 2 == 0)
    monkeypatch.setattr("naograsp.experiment.studies.sweep_reach", lambda cfg, region: grid)


@pytest.mark.slow  # real trials of three methods (~30 s): the slow set, run by CI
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


@pytest.mark.slow  # real trials of three methods (~30 s): the slow set, run by CI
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
        ci = binomtest(k, n).proportion_ci(0.95, method="wilson")  # scipy's, not ours
        assert (s["ci_low"], s["ci_high"]) == pytest.approx((ci.low, ci.high), abs=1e-6)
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
        # exact McNemar: b | b + c ~ Binomial(b + c, 1/2), two-sided (scipy's binomial test)
        expected = binomtest(b_, b_ + c_, 0.5).pvalue if b_ + c_ else 1.0
        assert p["p"] == pytest.approx(expected, rel=1e-12)
        assert f"| `{p['a']}` | `{p['b']}` | {N_POS} |" in md
    trials = pd.read_csv(out / "trials.csv")
    assert len(trials) == len(recs) and set(trials["method"]) == set(METHODS)
    for f, panels in (
        ("success_maps.png", len(METHODS)),
        ("grasp_time.png", 1),
        ("outcomes.png", 1),
    ):
        _assert_a_picture(out / f, panels)
    reach = json.loads((out / "reach.json").read_text())
    assert np.asarray(reach["mask"]).shape == (len(reach["ys"]), len(reach["xs"]))


@pytest.mark.slow  # real trials of three methods (~30 s): the slow set, run by CI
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


@pytest.mark.slow  # real trials of three methods (~30 s): the slow set, run by CI
def test_sweep_grid_runs_the_plugin_as_module_class_with_the_same_trials(
    comparison, tmp_path, monkeypatch
):
    """The same class by module:Class through sweep-grid on the comparison's region (the default
    method's view: a plugin without a head pose of its own would sweep the start posture's):
    the same cubes and seeds give the same trials as in the comparison (determinism by seed,
    whichever command runs them)."""
    from naograsp.experiment.compare_methods import comparison_geometry
    from naograsp.experiment.config import NaograspConfig

    _stub_reach(monkeypatch)
    region = comparison_geometry(NaograspConfig()).region
    toml = tmp_path / "region.toml"
    toml.write_text(f"[campaign]\nregion = {[[float(x), float(y)] for x, y in region]}\n")
    out = tmp_path / "s"
    args = ["sweep-grid", "--method", TARGET, "--positions", str(N_POS), "--workers", "1",
            "--config", str(toml)]  # fmt: skip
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


@pytest.mark.slow  # real trials of three methods (~30 s): the slow set, run by CI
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
    _assert_a_picture(tmp_path / "compare" / "success_maps.png", 2)


def test_the_comparisons_numbers_on_a_hand_made_table():
    """12 paired cubes, counted by hand: a succeeds on 9, b on 5; both 4, only a 5, only b 1,
    neither 2. Wilson's interval from scipy, McNemar's exact p by hand: 2 (C(6,0) + C(6,1)) / 2^6
    = 14/64; the paired median time difference over the 4 cubes both grasped."""
    from naograsp.experiment.compare_methods import comparison

    a_ok = [1, 1, 1, 1, 1, 1, 1, 1, 1, 0, 0, 0]
    b_ok = [1, 1, 1, 1, 0, 0, 0, 0, 0, 1, 0, 0]
    rows = []
    for m, ok, t0 in (("a", a_ok, 10.0), ("b", b_ok, 13.0)):
        for i, s in enumerate(ok):
            rows.append(
                dict(method=m, cube_xy=json.dumps([0.01 * i, -0.1]), repeat=0, seed=100 + i,
                     success=bool(s), outcome="success" if s else "missed",
                     grasp_time_s=t0 + i if s else np.nan)
            )  # fmt: skip
    res = comparison(pd.DataFrame(rows), ("a", "b"))
    for m, k in (("a", 9), ("b", 5)):
        ci = binomtest(k, 12).proportion_ci(0.95, method="wilson")
        s = res["per_method"][m]
        assert (s["k"], s["n"]) == (k, 12)
        assert (s["ci_low"], s["ci_high"]) == pytest.approx((ci.low, ci.high), abs=1e-6)
    (p,) = res["pairs"]
    assert (p["both"], p["a_only"], p["b_only"], p["neither"]) == (4, 5, 1, 2)
    assert p["p"] == pytest.approx(14 / 64, rel=1e-12)
    assert p["median_time_diff_s"] == pytest.approx(-3.0)  # a began the lift 3 s earlier
    assert p["a_faster"] == 4
