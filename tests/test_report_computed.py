"""The report is computed: built from constructed campaign data, its verdicts follow the data —
far from paper 000 it says so, close to it it says so — and Table II's theory follows eq. 6 / 7
with the campaign's own gains."""

import json
import math
import re

import numpy as np
import pandas as pd
import pytest

from naograsp.experiment.workspace import shoulder_xy
from naograsp.reports.report import build_report
from naograsp.reports.text import fmt_p

BIN_STARTS = (0.10, 0.15, 0.20, 0.25, 0.30)  # the report's 5 cm distance bins


def _positions():
    """50 cubes, nearest first: 10 per distance bin from the right shoulder, at distances
    lo + 5 mm + j 4 mm (j = 0..9, all distinct and inside the bin), spread over angles in front
    of the shoulder. The median distance falls between the 5th and 6th cube of the middle bin,
    so "nearer than the median" is exactly the 25 nearest cubes."""
    sx, sy = shoulder_xy()
    pos = []
    for lo in BIN_STARTS:
        for j, a in enumerate(np.linspace(-0.6, 0.9, 10)):  # rad from forward, to the left
            d = lo + 0.005 + 0.004 * j
            pos.append((sx + d * math.cos(a), sy + d * math.sin(a)))
    return pos


def _write_sweep(out, outcomes, extra=None):
    rows = [
        dict(
            trial_id=f"sweep-{i:05d}-r00",
            outcome=o,
            success=o == "success",
            cube_xy=json.dumps([round(x, 6), round(y, 6)]),
            reason="arm at its limits for 40 frames" if o == "unreachable" else None,
        )
        for i, ((x, y), o) in enumerate(zip(_positions(), outcomes, strict=True))
    ]
    (out / "sweep").mkdir(parents=True)
    pd.DataFrame(rows).to_csv(out / "sweep" / "trials.csv", index=False)
    if extra:
        (out / "sweep" / "summary.json").write_text(json.dumps(extra))


def _rate_sentence(report):
    return next(ln for ln in report.splitlines() if ln.startswith("Outcomes:"))


@pytest.fixture
def far_from_paper(tmp_path):
    # 10/50: the 10 nearest cubes succeed; every failure is farther out (missed in the middle
    # bins, unreachable in the two farthest).
    outcomes = ["success"] * 10 + ["missed"] * 20 + ["unreachable"] * 20
    _write_sweep(tmp_path, outcomes, extra={"reachable_share": 0.42})
    build_report(tmp_path)
    return tmp_path


@pytest.fixture
def close_to_paper(tmp_path):
    # 36/50: the 14 failures are the 14 cubes nearest to the shoulder.
    outcomes = ["unreachable"] * 10 + ["missed"] * 4 + ["success"] * 36
    _write_sweep(tmp_path, outcomes)
    build_report(tmp_path)
    return tmp_path


def test_far_from_the_paper_the_report_says_not_compatible(far_from_paper):
    report = (far_from_paper / "report.md").read_text()
    scipy_stats = pytest.importorskip("scipy.stats")
    p = scipy_stats.fisher_exact([[10, 40], [37, 13]])[1]
    line = _rate_sentence(report)
    assert "our success rate is **not compatible** with the paper's" in line
    assert f"p = {fmt_p(p)}" in line and "54 points below" in line
    # geography: the failures are far from the body, so the paper's geography is not claimed
    assert "the failure geography disagrees with paper 000's" in report
    assert "failure geography agrees" not in report
    assert "qualitatively" not in report
    # nearer than the median = the 25 nearest: 10 successes, 15 missed; farther: all 25 failed
    assert "nearer 15/25 = 60 % failed, farther 25/25 = 100 % failed" in report
    # per-bin counts (columns: success, unreachable, missed)
    assert "| 0.10–0.15 | 10 | 10 | 0 | 0 | 0 % |" in report
    assert "| 0.20–0.25 | 10 | 0 | 0 | 10 | 100 % |" in report
    assert "| 0.30–0.35 | 10 | 0 | 10 | 0 | 100 % |" in report
    # the reach share another study wrote into the summary is printed, and kept
    assert "The arm can reach 42 % of the sampled region" in report
    summary = json.loads((far_from_paper / "sweep" / "summary.json").read_text())
    assert summary["reachable_share"] == 0.42 and summary["k"] == 10
    # the README snippet carries the same verdicts
    snippet = (far_from_paper / "README_results.md").read_text()
    assert "**not compatible**" in snippet and "failure geography disagrees" in snippet


def test_close_to_the_paper_the_report_says_compatible(close_to_paper):
    report = (close_to_paper / "report.md").read_text()
    line = _rate_sentence(report)
    assert "our success rate is **compatible** with the paper's" in line
    assert "not compatible" not in line
    assert "the failure geography agrees with paper 000's" in report
    assert "failure geography disagrees" not in report
    assert "nearer 14/25 = 56 % failed, farther 0/25 = 0 % failed" in report
    assert "| 0.15–0.20 | 10 | 6 | 0 | 4 | 40 % |" in report
    assert "can reach" not in report  # no reach share recorded, none printed


# ------------------------------------------------------------------------------------ Table II


def _write_gains(out, times, e0, mbt=None):
    """The campaign's trials.csv with the given convergence times per strategy and task; e0 per
    task (no per-trial records: the report reads an intact trials.csv)."""
    rows = []
    for s, per_task in times.items():
        for r, vals in enumerate(zip(*per_task.values(), strict=True)):
            row = dict(trial_id=f"gains-{s}-{r}", outcome="success", success=True, gain=s)
            row.update({f"converge_time_s.{t}": v for t, v in zip(per_task, vals, strict=True)})
            row.update(visibility_e0=e0[0], pregrasp_e0_m=e0[1], grasp_e0_m=e0[2])
            rows.append(row)
    (out / "gains").mkdir(parents=True)
    pd.DataFrame(rows).to_csv(out / "gains" / "trials.csv", index=False)
    if mbt is not None:
        (out / "gains" / "manifest.json").write_text(json.dumps({"config": {"mbt": mbt}}))


def _eq6(lam0, lam1, e0, e_lim, e_inf):
    r = lam0 / lam1
    return 100 * (1 - (r + (1 - r) * math.log(e0 / e_lim) / math.log(e0 / e_inf)))


def test_table2_theory_uses_table1_e0_and_the_campaigns_own_gains(tmp_path):
    n = 5
    spread = np.linspace(-0.1, 0.1, n)
    times = {
        "exponential": {"visibility": 26 + spread, "pregrasp": 2 + spread, "grasp": 4 + spread},
        "switching": {
            "visibility": 16 + spread,
            "pregrasp": 0.4 + spread / 10,
            "grasp": 5 + spread,
        },
        "adaptive": {"visibility": 14 + spread, "pregrasp": 0.7 + spread / 10, "grasp": 3 + spread},
    }
    # The campaign overrode the visibility λ1 (10 λ0 instead of configs/mbt.toml's 5 λ0).
    _write_gains(
        tmp_path, times, e0=(0.3, 0.05, 0.05), mbt={"tasks": {"visibility": {"lam1": 1.56}}}
    )
    build_report(tmp_path)
    t2 = pd.read_csv(tmp_path / "gains" / "table2.csv").set_index(["task", "strategy"])
    # eq. 6 with Table I's e0 = 0.3, e_lim = 0.05, e_inf = 0.005 and the campaign's λ1 = 1.56
    assert t2.loc[("visibility", "switching"), "theory_table1_e0_pct"] == pytest.approx(
        _eq6(0.156, 1.56, 0.3, 0.05, 0.005), abs=0.05
    )
    # grasp: Table I's e0 = e_lim = 0.005 -> eq. 6 is λ0/λ1 = 1.2/2.4 -> 50 %
    assert t2.loc[("grasp", "switching"), "theory_table1_e0_pct"] == pytest.approx(50.0, abs=0.05)
    # pre-grasp from our e0 = e_lim = 0.05: again λ0/λ1 (1.2/6.0) -> 80 %
    assert t2.loc[("pregrasp", "switching"), "theory_our_e0_pct"] == pytest.approx(80.0, abs=0.05)
    # ours = 1 - mean/mean_exp
    assert t2.loc[("visibility", "switching"), "improvement_pct"] == pytest.approx(
        100 * (1 - 16 / 26), abs=0.05
    )
    report = (tmp_path / "report.md").read_text()
    # grasp switching took 5 s against 4 s: slower, never a negative "faster"
    assert "grasp, switching: ours 25.0 % slower than exponential" in report
    assert not re.search(r"-\d[\d.]* % faster", report)
    # like-for-like rule on e0
    assert "**visibility** — starts like for like" in report
    assert (
        "**pregrasp** — does not start like for like: our median e0 = 0.050 m is 0.20 ×" in report
    )
    assert "| 0.300 | 0.300 (n = 15) | 1.00 |" in report  # Table I e0 beside ours


def test_theory_without_nan_when_e0_is_at_or_below_e_inf():
    from naograsp.reports.table2 import campaign_task_gains, theory_improvement

    tasks = campaign_task_gains({})
    assert theory_improvement(tasks["grasp"], "switching", 0.001) is None  # e0 = e_inf: 0 s
    assert theory_improvement(tasks["grasp"], "adaptive", 0.0005) is None
    v = theory_improvement(tasks["grasp"], "switching", 0.003)  # e_inf < e0 < e_lim: λ0/λ1
    assert v == pytest.approx(100 * (1 - 1.2 / 2.4))
