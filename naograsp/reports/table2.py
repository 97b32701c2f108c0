"""Paper 001's Table II from a compare-gains campaign: our convergence times and improvements
beside the paper's and beside the theory (eq. 6 for the switching law, the integral of eq. 7 for
the adaptive one) from Table I's e0 and from ours; ``table2.csv``, ``table2.md``, ``runs.csv``."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path
from typing import Any

import pandas as pd

from naograsp.campaign.stats import improvement_interval
from naograsp.control.gains import continuous_convergence_time
from naograsp.experiment.studies import STRATEGIES
from naograsp.methods.mbt.config import DEFAULT_TOML, _merge, gain_from_task_config
from naograsp.paper_reference import TABLE1, TABLE2
from naograsp.reports.files import write_csv, write_text

# The norm each task's gain law uses (methods.mbt: PointFeature error norm for the head,
# PoseFeature.regulation_norm = translation norm for the arm) and its unit.
GAIN_NORM = {
    "visibility": ("‖s − s*‖ of the cube centre, normalised image coordinates", ""),
    "pregrasp": ("‖t‖, translation of the gripper to the pre-grasp pose", " m"),
    "grasp": ("‖t‖, translation of the gripper to the grasp pose", " m"),
}
E0_COLUMNS = {"visibility": "visibility_e0", "pregrasp": "pregrasp_e0_m", "grasp": "grasp_e0_m"}


def campaign_task_gains(mbt_section: dict[str, Any] | None) -> dict[str, dict[str, Any]]:
    """The `[tasks]` gain tables a campaign ran with: configs/mbt.toml with the campaign's `[mbt]`
    section (as recorded in its manifest.json) merged over it, as MbtConfig.from_dict does."""
    base = tomllib.loads(DEFAULT_TOML.read_text())
    return _merge(base, mbt_section or {}).get("tasks", {})


def _get(c: dict[str, Any], key: str) -> float:
    return float(c[key] if key in c else c[f"{key}_m"])


def theory_times(task_cfg: dict[str, Any], e0: float) -> dict[str, float]:
    """Continuous-time convergence time (s) of each law from e0 to the task's e_inf: ln(e0/e_inf)/λ
    (eq. 4), eq. 5's two segments (whose ratio is eq. 6), the integral of eq. 7. 0 s if
    e0 <= e_inf; e0 <= e_lim runs the switching law at λ1 throughout."""
    e_inf = _get(task_cfg, "e_inf")
    return {
        s: continuous_convergence_time(gain_from_task_config(s, task_cfg), e0, e_inf)
        for s in STRATEGIES
    }


def theory_improvement(
    task_cfg: dict[str, Any] | None, strategy: str, e0: float | None
) -> float | None:
    """100 (1 − t/t_exp) (%) from `theory_times`; None for the exponential law itself, without a
    config or e0, or when e0 <= e_inf (both laws take 0 s)."""
    if not task_cfg or strategy == "exponential" or e0 is None or not math.isfinite(e0) or e0 <= 0:
        return None
    t = theory_times(task_cfg, e0)
    if t["exponential"] <= 0.0:
        return None
    return 100.0 * (1.0 - t[strategy] / t["exponential"])


def _r(v: float | None, d: int) -> float | None:
    return None if v is None or not math.isfinite(v) else round(float(v), d)


def table2(df: pd.DataFrame, tasks, strategies, mbt_tasks_config: dict) -> pd.DataFrame:
    """Rows task × strategy: n, mean and std of the convergence time, improvement over the
    exponential law with its 95 % interval (delta method), theory (eq. 6 for switching, the
    integral of eq. 7 for adaptive, with the campaign's gains) from Table I's e0 and from the
    median e0 measured in the runs, Table II's mean time and improvement, and the two e0."""
    rows = []
    for task in tasks:
        rows += _task_rows(df, task, strategies, mbt_tasks_config.get(task))
    return pd.DataFrame(rows)


def _numbers(df: pd.DataFrame, col: str | None) -> pd.Series:
    """The column's numeric values (none if it is missing)."""
    if col in df:
        return pd.to_numeric(df[col], errors="coerce").dropna()
    return pd.Series([], dtype=float)


def _task_rows(df: pd.DataFrame, task: str, strategies, c: dict | None) -> list[dict[str, Any]]:
    """Table II's rows of one task (its gain table `c` from the campaign's config)."""
    e0s = _numbers(df, E0_COLUMNS.get(task))
    e0 = float(e0s.median()) if len(e0s) else None
    e0_t1 = TABLE1.get(task, {}).get("e0")
    t_t1 = theory_times(c, e0_t1) if c and e0_t1 else {}
    t_me = theory_times(c, e0) if c and e0 else {}
    base: tuple[float, float, int] | None = None
    rows = []
    for s in strategies:
        t = _numbers(df[df["gain"] == s], f"converge_time_s.{task}")
        mean = float(t.mean()) if len(t) else float("nan")
        std = float(t.std(ddof=1)) if len(t) > 1 else float("nan")
        if s == "exponential":
            base = (mean, std, len(t))
        imp, iv = _improvement(mean, std, len(t), base, s)
        paper = TABLE2.get((task, s), (None, None))
        rows.append(
            dict(
                task=task,
                strategy=s,
                n=int(len(t)),
                mean_s=_r(mean, 3),
                std_s=_r(std, 3),
                improvement_pct=_r(imp, 1),
                improvement_ci_low=_r(iv[1], 1) if iv else None,
                improvement_ci_high=_r(iv[2], 1) if iv else None,
                theory_table1_e0_pct=_r(theory_improvement(c, s, e0_t1), 1),
                theory_our_e0_pct=_r(theory_improvement(c, s, e0), 1),
                theory_time_table1_e0_s=_r(t_t1.get(s), 3) if t_t1 else None,
                theory_time_our_e0_s=_r(t_me.get(s), 3) if t_me else None,
                paper_mean_s=paper[0],
                paper_improvement_pct=paper[1],
                e0_table1=e0_t1,
                e0_ours_median=_r(e0, 4),
                e0_n=int(len(e0s)),
            )
        )
    return rows


def _improvement(
    mean: float, std: float, n: int, base: tuple[float, float, int] | None, strategy: str
) -> tuple[float | None, tuple[float, float, float] | None]:
    """100 (1 − mean/mean_exp) and its delta-method interval; (None, None) for the exponential
    law itself or before its row."""
    if base is None or strategy == "exponential":
        return None, None
    iv = improvement_interval(mean, std, n, *base)
    imp = 100 * (1 - mean / base[0]) if base[0] > 0 else None
    return imp, iv


def _f(v, d: int = 1, signed: bool = False) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)) or pd.isna(v):
        return "–"
    return f"{v:+.{d}f}" if signed else f"{v:.{d}f}"


def table2_markdown(t2: pd.DataFrame) -> str:
    """Table II as the reader compares it: time ours / paper; improvement ours [95 % CI] / theory
    from Table I's e0 / theory from our e0 / paper."""
    rows = [
        "| task | strategy | n | mean time (s): ours / paper | improvement over eq. 4 (%): "
        "ours [95 % CI] / theory, Table I e0 / theory, our e0 / paper |",
        "|---|---|---|---|---|",
    ]
    for _, r in t2.iterrows():
        if r["strategy"] == "exponential":
            imp = "(reference)"
        else:
            ci = (
                f" [{_f(r['improvement_ci_low'])}, {_f(r['improvement_ci_high'])}]"
                if not pd.isna(r["improvement_ci_low"])
                else ""
            )
            imp = (
                f"{_f(r['improvement_pct'])}{ci} / {_f(r['theory_table1_e0_pct'])} / "
                f"{_f(r['theory_our_e0_pct'])} / {_f(r['paper_improvement_pct'])}"
            )
        rows.append(
            f"| {r['task']} | {r['strategy']} | {r['n']} | {_f(r['mean_s'], 2)} / "
            f"{_f(r['paper_mean_s'], 2)} | {imp} |"
        )
    return "\n".join(rows)


def e0_markdown(t2: pd.DataFrame) -> str:
    """Initial errors: Table I's e0 beside the median measured in the runs, per task."""
    rows = [
        "| task | error norm the gain law uses | Table I e0 | our e0 (median over runs) | ours / Table I |",
        "|---|---|---|---|---|",
    ]
    for task, g in t2.groupby("task", sort=False):
        r = g.iloc[0]
        name, unit = GAIN_NORM.get(task, ("?", ""))
        ratio = (
            r["e0_ours_median"] / r["e0_table1"]
            if not pd.isna(r["e0_ours_median"]) and r["e0_table1"]
            else None
        )
        rows.append(
            f"| {task} | {name} | {_f(r['e0_table1'], 3)}{unit} | "
            f"{_f(r['e0_ours_median'], 3)}{unit} (n = {r['e0_n']}) | {_f(ratio, 2)} |"
        )
    return "\n".join(rows)


TABLE2_FOOTNOTE = (
    "Theory: eq. 6 (switching) and the integral of eq. 7 (adaptive) over the exponential law's "
    "ln(e0/e_inf)/λ, continuous time, with the campaign's gains (configs/mbt.toml with the "
    "campaign's `[mbt]` section from manifest.json) and e_inf, e_lim of each task; once from Table "
    "I's e0 and once from the median e0 measured in our runs. Eq. 6 and 7 are about the norm the "
    "gain is scheduled on: for the visibility task the image-error norm (normalised coordinates), "
    "for pre-grasp and grasp the translation norm ‖t‖ in metres; the orientation part of Table I's "
    "e0 (180° and 15°) does not enter them (a measured arm task converges when both ‖t‖ ≤ e_inf "
    "and the yaw ≤ e_inf_deg). With e0 ≤ e_lim the switching law runs at λ1 from the start (t1/tf "
    "= λ0/λ1); with e0 ≤ e_inf both laws take 0 s and there is no theory (–). The 95 % interval of "
    "our improvement is the delta-method interval of 1 − mean/mean_exp; n counts the runs whose task "
    "converged."
)


def write_gain_outputs(
    df: pd.DataFrame, out: Path, tasks, strategies, mbt_section: dict[str, Any] | None = None
) -> pd.DataFrame:
    """table2.csv / table2.md (and runs.csv) of a compare-gains campaign in `out`. The theory uses
    the campaign's own gains: `mbt_section`, else the `[mbt]` section of out/manifest.json."""
    if mbt_section is None:
        try:
            mbt_section = json.loads((out / "manifest.json").read_text())["config"].get("mbt", {})
        except (FileNotFoundError, json.JSONDecodeError, KeyError):
            mbt_section = {}
    t2 = table2(df, tasks, strategies, campaign_task_gains(mbt_section))
    write_csv(t2, out / "table2.csv")
    write_text(
        out / "table2.md",
        table2_markdown(t2) + "\n\n" + e0_markdown(t2) + "\n\n" + TABLE2_FOOTNOTE + "\n",
    )
    write_csv(df, out / "runs.csv")
    return t2
