"""The report's section on the tuned gains (``naograsp tune`` studies under ``DIR/tune/*/``): per
study, the tuned gains against Table I's on the validation's fresh seeds, every sentence computed
from the study's ``summary.json`` and ``validation.json``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from naograsp.reports.sources import read_json

TUNE_DIR = "tune"
TASK_ORDER = ("visibility", "pregrasp", "grasp")
# The gain terms each strategy's row shows (eq. 5: λ0, λ1, e_lim; eq. 7: ViSP's λ(0), λ(∞), λ'(0))
GAIN_TERMS = {
    "switching": (("lam0", "λ0"), ("lam1", "λ1"), ("e_lim", "e_lim")),
    "adaptive": (("gain_at_zero", "λ(0)"), ("gain_at_inf", "λ(∞)"), ("slope_at_zero", "λ'(0)")),
}


def tune_studies(out: Path) -> list[dict[str, Any]]:
    """The finished studies under ``out/tune``: each directory with a ``summary.json`` and a
    ``validation.json`` (name, summary, validation), in Table II's task order."""
    root = Path(out) / TUNE_DIR
    if not root.is_dir():
        return []
    found = []
    for d in sorted(p for p in root.iterdir() if p.is_dir()):
        summary, validation = read_json(d / "summary.json"), read_json(d / "validation.json")
        if summary and validation:
            found.append({"name": d.name, "summary": summary, "validation": validation})
    rank = {t: i for i, t in enumerate(TASK_ORDER)}
    return sorted(found, key=lambda s: (rank.get(s["summary"]["task"], 9), s["name"]))


def _gains(summary: dict[str, Any]) -> str:
    g = summary.get("best_gains", {})
    terms = GAIN_TERMS.get(summary.get("strategy", ""), ())
    return ", ".join(f"{label} = {g[k]:.3g}" for k, label in terms if k in g)


def _row(s: dict[str, Any], prefix: str) -> str:
    sm, v = s["summary"], s["validation"]
    t, b = v["tuned"], v["table1"]
    lo, hi = (100 * x for x in v["improvement_rel_ci95"])
    link = f"[{s['name']}]({prefix}{TUNE_DIR}/{s['name']}/validation.md)"
    feasible = "" if sm.get("best_feasible", True) else " (no feasible trial)"
    return (
        f"| {link} | {sm['realism']} | {sm['n_complete']}{feasible} | {_gains(sm)} "
        f"| {t['mean_convergence_time_s']:.2f} / {b['mean_convergence_time_s']:.2f} "
        f"| {100 * v['improvement_rel']:.1f} [{lo:.1f}, {hi:.1f}] "
        f"| {t['n_lost_target']} / {b['n_lost_target']} "
        f"| {t['n_unconfirmed_clear_view']} / {b['n_unconfirmed_clear_view']} "
        f"| {t['n_converged']}/{t['n']} / {b['n_converged']}/{b['n']} |"
    )


def _verdict(s: dict[str, Any]) -> str:
    """One sentence per study: faster or not (its interval), what the validation lost against
    Table I's, and, when no candidate met every constraint, which ones the best broke."""
    sm, v = s["summary"], s["validation"]
    t, b = v["tuned"], v["table1"]
    lo, hi = v["improvement_s_ci95"]
    n_seeds = len(sm.get("tuning_seeds", ())) or "?"
    head = f"{s['name']} ({sm['task']}, {sm['strategy']}, {sm['realism']}, {n_seeds} tuning seeds)"
    if lo > 0:
        speed = f"the tuned gains are faster than Table I's ({v['improvement_s']:.2f} s, 95 % CI {lo:.2f} to {hi:.2f} s)"
    elif hi < 0:
        speed = f"the tuned gains are slower than Table I's ({-v['improvement_s']:.2f} s, 95 % CI {-hi:.2f} to {-lo:.2f} s)"
    else:
        speed = f"the difference from Table I's gains is not significant ({v['improvement_s']:.2f} s, 95 % CI {lo:.2f} to {hi:.2f} s)"
    lost, lost_b = t["n_lost_target"], b["n_lost_target"]
    if lost == 0:
        lost_s = f"no validation run lost the cube (Table I's: {lost_b})"
    else:
        more = "more than" if lost > lost_b else "as many as" if lost == lost_b else "fewer than"
        lost_s = f"{lost} of {t['n']} validation runs lost the cube, {more} Table I's {lost_b}"
    unconf, unconf_b = t["n_unconfirmed_clear_view"], b["n_unconfirmed_clear_view"]
    if unconf or unconf_b:
        lost_s += f"; an unconfirmed frame in the pre-grasp's clear view: {unconf} runs tuned, {unconf_b} Table I"
    broken = [k for k, x in sm.get("best_constraints", {}).items() if x > 0]
    if not sm.get("best_feasible", True):
        lost_s += (
            f"; no candidate met every constraint on the tuning seeds, the best broke "
            f"{', '.join(broken) or '?'} (the least violating is reported)"
        )
    return f"- {head}: {speed}; {lost_s}."  # fmt: skip


def tune_section(out: Path, prefix: str = "", number: int = 6) -> tuple[list[str], list[str]]:
    """(the report's lines, the README's lines) on the tuning studies; ([], []) without any."""
    studies = tune_studies(out)
    if not studies:
        return [], []
    n_val = {len(s["validation"]["seeds"]) for s in studies}
    head = [
        "| study | realism | trials | tuned gains (rates 1/s; e_lim in the task's error unit, λ'(0) 1/s per unit) "
        "| mean time (s): tuned / Table I | improvement (%) [95 % CI] | lost the cube: tuned / Table I "
        "| unconfirmed in clear view: tuned / Table I | task converged: tuned / Table I |",
        "|---|---|---|---|---|---|---|---|---|",
        *[_row(s, prefix) for s in studies],
    ]  # fmt: skip
    method = studies[0]["validation"]["ci_method"]
    lines = [
        f"## {number}. Tuned gains (`naograsp tune`)",
        "",
        "Each study searched one task's gain law with Optuna for the fastest mean convergence over "
        "its tuning seeds, under the constraints that no run loses the cube or the tracker's "
        'confirmation in clear view and every run\'s task converges (README, "Tuning the gains"). '
        f"The best gains and Table I's then ran the same {', '.join(map(str, sorted(n_val)))} "
        f"fresh seeds; a run whose task did not converge counts at the task's time limit (the "
        f"objective's rule); the interval is a {method}.",
        "",
        *head,
        "",
        *[_verdict(s) for s in studies],
        "",
    ]
    fast = [s for s in studies if _near_goal_rate(s["summary"]) * _dt(s) > 0.25]
    if fast:
        names = ", ".join(s["name"] for s in fast)
        lines += [
            f"In {names} the tuned near-goal rate exceeds 0.25/dt: the simulated loop has no "
            "image latency, and with one frame of delay a rate λ gives a non-oscillating response "
            "only for λ dt ≤ 0.25 (the roots of z² − z + λ dt); these gains are fast in this "
            "simulation, not a recommendation for a real Nao without measuring its latency.",
            "",
        ]
    snippet = [
        "**Tuned gains** (`naograsp tune`, Optuna; the best gains against Table I's on fresh "
        f"seeds; [`{prefix}report.md`]({prefix}report.md) section {number}):",
        "",
        *head,
        "",
        *[_verdict(s) for s in studies],
        "",
    ]
    return lines, snippet


def _dt(s: dict[str, Any]) -> float:
    """The control period the study's rate bound was stated for (1 / its upper rate bound)."""
    rate_max = s["summary"].get("task_scale", {}).get("rate_max")
    return 1.0 / rate_max if rate_max else 0.05


def _near_goal_rate(summary: dict[str, Any]) -> float:
    """The law's largest rate, near the goal: eq. 7's λ(0), eq. 5's λ1 (1/s)."""
    g = summary.get("best_gains", {})
    return float(g.get("gain_at_zero", g.get("lam1", 0.0)))
