"""`naograsp reproduce`: the whole report — table-plane study, virtual-thumb success map,
compare-gains Table II — with the papers' numbers beside ours. `build_report` rebuilds every
table and figure from the CSVs alone."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from naograsp.experiment.config import NaograspConfig, trial_settings
from naograsp.experiment.stats import wilson_interval
from naograsp.experiment.store import write_json_atomic


@dataclass(frozen=True)
class ReproducePlan:
    table_plane_n: int
    sweep_positions: int
    gain_repeats: int

    @classmethod
    def full(cls) -> ReproducePlan:
        return cls(50, 50, 40)  # the papers' own counts

    @classmethod
    def quick(cls) -> ReproducePlan:
        return cls(20, 12, 3)


def reproduce(
    cfg: NaograspConfig,
    out: Path,
    plan: ReproducePlan,
    workers: int = 1,
    scheduler: str | None = None,
    resume: bool = False,
    quiet: bool = False,
    seed: int = 0,
) -> Path:
    from naograsp.experiment.studies import compare_gains, sweep_grid
    from naograsp.experiment.table_plane_study import table_plane_study

    out.mkdir(parents=True, exist_ok=True)
    values = table_plane_study(plan.table_plane_n, "paper", seed)
    pd.DataFrame(
        {"seed": range(seed, seed + plan.table_plane_n), "table_normal_error_deg": values}
    ).to_csv(out / "table_plane.csv", index=False)

    vt = cfg.model_copy(update={"trial": cfg.trial.model_copy(update={"method": "virtual-thumb"})})
    sweep_grid(
        vt,
        out / "sweep",
        positions=plan.sweep_positions,
        seed=seed,
        workers=workers,
        scheduler=scheduler,
        resume=resume,
        quiet=quiet,
    )
    mbt = cfg.model_copy(update={"trial": cfg.trial.model_copy(update={"method": "mbt"})})
    compare_gains(
        mbt,
        out / "gains",
        repeats=plan.gain_repeats,
        seed=seed,
        workers=workers,
        scheduler=scheduler,
        resume=resume,
        quiet=quiet,
    )
    write_example_traces(mbt, out / "gains" / "traces")
    return build_report(out)


def write_example_traces(cfg: NaograspConfig, directory: Path, seed: int = 0) -> None:
    """One trial per strategy with its full trace, for Fig. 1 and Fig. 5."""
    from naograsp.experiment.studies import STRATEGIES
    from naograsp.experiment.trial import run_trial

    directory.mkdir(parents=True, exist_ok=True)
    for s in STRATEGIES:
        c = cfg.model_copy(update={"trial": cfg.trial.model_copy(update={"gain": s, "seed": seed})})
        res = run_trial(trial_settings(c))
        pd.DataFrame(res.trace.rows).to_csv(directory / f"{s}.csv", index=False)


def build_report(out: Path) -> Path:
    """Rebuild figures and tables from the CSVs under `out`, then write report.md."""
    from naograsp.experiment.figures import (
        markdown_table,
        plot_error_curves,
        plot_gain_curves,
        plot_success_map,
        write_gain_outputs,
    )
    from naograsp.experiment.studies import STRATEGIES, TASKS, sweep_summary

    lines = ["# naograsp reproduction report", ""]
    manifest = _read_json(out / "sweep" / "manifest.json")
    if manifest:
        lines += [
            f"naograsp git revision `{manifest.get('git', {}).get('revision', '?')}`; "
            f"package versions in each campaign's `manifest.json`.",
            "",
        ]

    # 1. table plane
    tp = out / "table_plane.csv"
    if tp.exists():
        v = pd.read_csv(tp)["table_normal_error_deg"].to_numpy()
        m, s = float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else 0.0
        lines += [
            "## 1. Table plane from the feet (paper 000)",
            "",
            "| | ours | paper 000 |",
            "|---|---|---|",
            f"| angle between estimated and true table normal | {m:.2f}° ± {s:.2f}° (n = {len(v)}) | 4.8° ± 1.6° |",
            "",
            "The `paper` realism profile was calibrated to this figure (README, *Realism*): it is "
            "an input we matched, not an independent result. Its sources are a table that is not "
            "parallel to the floor and leg-encoder offsets.",
            "",
        ]

    # 2. success map
    sw = out / "sweep" / "trials.csv"
    if sw.exists():
        df = pd.read_csv(sw)
        cfg = (
            NaograspConfig.model_validate(manifest["config"])
            if manifest and "config" in manifest
            else NaograspConfig()
        )
        plot_success_map(df, out / "sweep" / "success_map.png", cfg)
        summ = sweep_summary(df)
        write_json_atomic(out / "sweep" / "summary.json", summ)
        lo, hi = wilson_interval(37, 50)
        overlap = summ["ci_low"] <= hi and lo <= summ["ci_high"]
        oc = ", ".join(f"{k}: {v}" for k, v in sorted(summ["outcome_counts"].items()))
        lines += [
            "## 2. Virtual-thumb grasping success map (paper 000, Fig. 1(c))",
            "",
            "![success map](sweep/success_map.png)",
            "",
            "| | ours | paper 000 |",
            "|---|---|---|",
            f"| successful grasps | {summ['k']}/{summ['n']} = {100 * summ['success_rate']:.0f} % "
            f"(95 % CI {100 * summ['ci_low']:.0f}–{100 * summ['ci_high']:.0f} %) | 37/50 = 74 % "
            f"(95 % CI {100 * lo:.0f}–{100 * hi:.0f} %) |",
            "",
            f"Outcomes: {oc}.",
            "",
            f"The two success rates are {'statistically compatible (the 95 % intervals overlap)' if overlap else 'not compatible (the 95 % intervals do not overlap)'}.",
            "",
        ]
        lines += _failure_geography(df)

    # 3. Table II
    runs = out / "gains" / "runs.csv"
    if runs.exists():
        df = pd.read_csv(runs)
        t2 = write_gain_outputs(df, out / "gains", TASKS, STRATEGIES)
        traces_dir = out / "gains" / "traces"
        traces = {
            s: pd.read_csv(traces_dir / f"{s}.csv")
            for s in STRATEGIES
            if (traces_dir / f"{s}.csv").exists()
        }
        if traces:
            plot_error_curves(traces, out / "gains" / "error_curves.png")
            plot_gain_curves(traces, out / "gains" / "gain_curves.png")
        lines += [
            "## 3. Error regulation strategies (paper 001, Table II)",
            "",
            markdown_table(t2),
            "",
            "![error curves](gains/error_curves.png)",
            "",
            "![gain curves](gains/gain_curves.png)",
            "",
        ]
        lines += _gain_discussion(t2, df)
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def _failure_geography(df: pd.DataFrame) -> list[str]:
    xy = df["cube_xy"].map(lambda v: json.loads(v) if isinstance(v, str) else v)
    x = xy.map(lambda v: v[0]).to_numpy()
    ok = df["success"].astype(bool).to_numpy()
    if ok.all() or (~ok).all():
        return []
    near = x < np.median(x)
    return [
        f"Success close to the body (x < {np.median(x):.3f} m): {ok[near].mean() * 100:.0f} %; "
        f"farther: {ok[~near].mean() * 100:.0f} %. Paper 000: most failures close to the body, "
        "from the hand's restricted freedom of motion.",
        "",
    ]


def _gain_discussion(t2: pd.DataFrame, runs: pd.DataFrame) -> list[str]:
    out = ["### What matches and what does not", ""]
    for _, r in t2.iterrows():
        if r["strategy"] == "exponential" or pd.isna(r["improvement_pct"]):
            continue
        out.append(
            f"- {r['task']}, {r['strategy']}: {r['improvement_pct']:.1f} % faster than exponential "
            f"(theory {r['theory_improvement_pct']} %, paper {r['paper_improvement_pct']} %)."
        )
    n_ok = int(runs["success"].astype(bool).sum())
    out += [
        "",
        f"Grasps completed in {n_ok}/{len(runs)} runs.",
        "Absolute times differ from the paper's because Table I's gains are used as documented in "
        "`configs/mbt.toml` (visibility λ fitted to the paper's 26.3 s; arm λ0 = 1.2 s⁻¹ as "
        "printed), while the improvements are properties of the regulation laws and can be "
        "compared directly.",
        "",
    ]
    return out


def _read_json(p: Path):
    try:
        return json.loads(p.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None
