"""Section 3 of the report: the gain comparison against paper 001's Table II — the tables, Fig. 5
and Fig. 1 from the example traces, what matches and what does not (our improvements against the
paper's and the theory's, initial errors, absolute times), the coasting table — and its README
lines."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from naograsp.experiment.studies import STRATEGIES, TASKS
from naograsp.paper_reference import TABLE1
from naograsp.reports.causes import cause_lines
from naograsp.reports.coasting import coasting_note
from naograsp.reports.plots import plot_error_curves, plot_gain_curves
from naograsp.reports.sources import read_csv, read_json
from naograsp.reports.sweeps import ordered_counts
from naograsp.reports.table2 import (
    TABLE2_FOOTNOTE,
    campaign_task_gains,
    e0_markdown,
    table2_markdown,
    theory_times,
    write_gain_outputs,
)

E0_TOLERANCE = 0.20  # "like for like": our median e0 within ±20 % of Table I's


def gains_section(out: Path, df: pd.DataFrame, prefix: str) -> tuple[list[str], list[str]]:
    """(report lines, README lines) from the gains campaign's trials `df`; rewrites its Table II
    files and draws Fig. 5 and Fig. 1 from the example traces in ``out/gains/traces``."""
    gm = read_json(out / "gains" / "manifest.json") or {}
    mbt_section = gm.get("config", {}).get("mbt", {})
    tasks_cfg = campaign_task_gains(mbt_section)
    t2 = write_gain_outputs(df, out / "gains", TASKS, STRATEGIES, mbt_section)
    _plot_example_traces(out / "gains")
    per = per_strategy(df)
    head = (
        f"Runs per strategy: {', '.join(f'{s} {int(c)}' for s, c in per.items())}; "
        "convergence time in s, improvement over the exponential law (eq. 4) in %."
    )
    tables = [
        table2_markdown(t2),
        "",
        "Initial errors:",
        "",
        e0_markdown(t2),
        "",
        TABLE2_FOOTNOTE,
    ]
    lines = [
        "## 3. Error regulation strategies (paper 001, Table II)",
        "",
        head,
        "",
        *tables,
        "",
        "![error curves](gains/error_curves.png)",
        "",
        "![gain curves](gains/gain_curves.png)",
        "",
    ]
    disc = gain_discussion(t2, df, tasks_cfg)
    lines += disc
    lines += coasting_note(df)
    lines += cause_lines(df, by="gain", what="runs")
    snippet = [
        f"**Paper 001 — Table II.** {head}",
        "",
        *tables,
        "",
        *[ln for ln in disc if ln.startswith("Summary:")],
        "",
        f"![error curves (Fig. 5)]({prefix}gains/error_curves.png)",
        "",
    ]
    return lines, snippet


def _plot_example_traces(gains: Path) -> None:
    """Fig. 5 (error curves) and Fig. 1 (gain curves) from the example traces, if any."""
    traces_dir = gains / "traces"
    traces = {
        s: read_csv(traces_dir / f"{s}.csv", ("t",))
        for s in STRATEGIES
        if (traces_dir / f"{s}.csv").exists()
    }
    if traces:
        plot_error_curves(traces, gains / "error_curves.png")
        plot_gain_curves(traces, gains / "gain_curves.png")


def _speed(imp: float) -> str:
    return f"{imp:.1f} % faster" if imp >= 0 else f"{-imp:.1f} % slower"


def _inside(v, lo, hi) -> bool:
    return v is not None and not pd.isna(v) and lo <= v <= hi


def per_strategy(runs: pd.DataFrame) -> pd.Series:
    """Runs per gain law, the three laws first in their order."""
    per = runs.groupby("gain").size()
    order = [s for s in STRATEGIES if s in per.index] + [
        s for s in per.index if s not in STRATEGIES
    ]
    return per.reindex(order)


def gain_discussion(t2: pd.DataFrame, runs: pd.DataFrame, tasks_cfg: dict) -> list[str]:
    """What matches and what does not: every improvement against the paper's and the theory's,
    then each task's initial error, gain and absolute time."""
    out = ["### What matches and what does not", ""]
    per = per_strategy(runs)
    oc = ", ".join(
        f"`{k}` {v}" for k, v in ordered_counts(runs["outcome"].value_counts().to_dict())
    )
    out += [
        f"{len(runs)} runs ({', '.join(f'{s} {int(c)}' for s, c in per.items())}); outcomes: {oc}. "
        "n in Table II counts the runs whose task converged (time below e_inf reached).",
        "",
    ]
    out += _improvement_lines(t2)
    out += ["", "Initial errors and absolute times, per task:", ""]
    for task, g in t2.groupby("task", sort=False):
        out.append(_task_line(task, g, tasks_cfg.get(task, {})))
    out.append("")
    return out


def _improvement_lines(t2: pd.DataFrame) -> list[str]:
    """One bullet per switching/adaptive cell, then how many of the paper's and the theory's
    improvements lie inside our 95 % intervals."""
    out = []
    cells = hits_paper = hits_theory = 0
    for _, r in t2.iterrows():
        if r["strategy"] == "exponential" or pd.isna(r["improvement_pct"]):
            continue
        text, has_ci, in_paper, in_theory = _improvement_bullet(r)
        cells += has_ci
        hits_paper += in_paper
        hits_theory += in_theory
        out.append(text)
    if cells:
        out += [
            "",
            f"Summary: the paper's improvement lies inside our 95 % interval in {hits_paper} of "
            f"{cells} cells, the theory from our e0 in {hits_theory} of {cells}.",
        ]
    return out


def _improvement_bullet(r: pd.Series) -> tuple[str, bool, bool, bool]:
    """(bullet, has an interval, the paper's value inside it, the theory's from our e0 inside)."""
    me = float(r["improvement_pct"])
    lo, hi = r["improvement_ci_low"], r["improvement_ci_high"]
    has_ci = not pd.isna(lo)
    th1, thm, pa = r["theory_table1_e0_pct"], r["theory_our_e0_pct"], r["paper_improvement_pct"]
    text = f"- {r['task']}, {r['strategy']}: ours {_speed(me)} than exponential"
    if has_ci:
        text += f" (95 % CI {lo:.1f} to {hi:.1f} %)"
    ref = []
    if not pd.isna(th1):
        ref.append(f"theory from Table I's e0 {th1:.1f} %")
    if not pd.isna(thm):
        ref.append(f"theory from our e0 {thm:.1f} %")
    if not pd.isna(pa):
        ref.append(f"paper {pa:.1f} %")
    text += "; " + ", ".join(ref) + "." if ref else "."
    in_paper = in_theory = False
    if has_ci:
        verdicts = []
        if not pd.isna(pa):
            in_paper = _inside(pa, lo, hi)
            verdicts.append(
                "the paper's value is inside our interval"
                if in_paper
                else f"the paper's value is outside our interval (ours {me - pa:+.1f} points)"
            )
        if not pd.isna(thm):
            in_theory = _inside(thm, lo, hi)
            verdicts.append(
                "theory from our e0 is inside it"
                if in_theory
                else f"theory from our e0 is outside it (ours {me - thm:+.1f} points)"
            )
        if verdicts:
            text += " " + "; ".join(verdicts).capitalize() + "."
    return text, has_ci, in_paper, in_theory


def _task_line(task: str, g: pd.DataFrame, c: dict) -> str:
    """One task: like for like or not (e0 against Table I's), the campaign's λ against Table I's,
    and the exponential law's mean time against the paper's and the theory's."""
    r = g.iloc[0]
    t1 = TABLE1.get(task, {})
    e0, e0_t1 = r["e0_ours_median"], r["e0_table1"]
    unit = "" if task == "visibility" else " m"
    parts = [_e0_part(e0, e0_t1, unit)]
    lam = c.get("lam")
    if lam is not None and t1.get("lam0") is not None and not math.isclose(lam, t1["lam0"]):
        t_print = theory_times({**c, "lam": t1["lam0"]}, e0_t1)["exponential"]
        parts.append(
            f"the campaign's λ = {lam:g} s⁻¹ is not Table I's printed {t1['lam0']:g} s⁻¹, with "
            f"which the exponential law would take {t_print:.1f} s from Table I's e0"
        )
    ex = g[g["strategy"] == "exponential"]
    if len(ex) and not pd.isna(ex.iloc[0]["mean_s"]):
        parts.append(_exponential_part(ex.iloc[0], lam, e0_t1, t1))
    return f"- **{task}** — " + "; ".join(parts) + "."


def _e0_part(e0, e0_t1, unit: str) -> str:
    if pd.isna(e0) or not e0_t1:
        return "no initial error was recorded"
    ratio = e0 / e0_t1
    if abs(ratio - 1) <= E0_TOLERANCE:
        return (
            f"starts like for like: our median e0 = {e0:.3f}{unit} is within "
            f"±{100 * E0_TOLERANCE:.0f} % of Table I's {e0_t1}{unit}"
        )
    return (
        f"does not start like for like: our median e0 = {e0:.3f}{unit} is "
        f"{ratio:.2f} × Table I's {e0_t1}{unit} (rule: within ±{100 * E0_TOLERANCE:.0f} "
        "%), so the theory from our e0, not Table II, is the reference for our "
        "improvements"
    )


def _exponential_part(x: pd.Series, lam, e0_t1, t1: dict) -> str:
    s = f"exponential mean time: ours {x['mean_s']:.2f} s"
    if not pd.isna(x["theory_time_our_e0_s"]):
        s += f" (continuous theory from our e0: {x['theory_time_our_e0_s']:.2f} s)"
    if not pd.isna(x["paper_mean_s"]):
        s += f", paper {x['paper_mean_s']:.2f} s"
        if not pd.isna(x["theory_time_table1_e0_s"]) and lam is not None:
            e_inf = t1["e_inf"]  # Table I's, like the paper's time
            rate = math.log(e0_t1 / e_inf) / x["paper_mean_s"] if e0_t1 > e_inf else None
            s += f" (theory from Table I's e0 with λ = {lam:g} s⁻¹: {x['theory_time_table1_e0_s']:.2f} s"
            s += (
                f"; from Table I's e0 the paper's time means an effective rate of {rate:.3f} s⁻¹)"
                if rate
                else ")"
            )
    return s
