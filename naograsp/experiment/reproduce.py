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
    from naograsp.experiment.studies import compare_gains, compare_gains_config, sweep_grid
    from naograsp.experiment.table_plane_study import table_plane_study

    out.mkdir(parents=True, exist_ok=True)
    values = table_plane_study(plan.table_plane_n, "paper", seed)
    pd.DataFrame(
        {"seed": range(seed, seed + plan.table_plane_n), "table_normal_error_deg": values}
    ).to_csv(out / "table_plane.csv", index=False)

    # The papers ran on a real Nao: the `paper` realism profile is the faithful comparison; the
    # ideal robot's sweep shows what the method does without those errors.
    for name, realism in (("sweep", "paper"), ("sweep_ideal", "ideal")):
        vt = _with_trial(cfg, method="virtual-thumb", realism=realism)
        sweep_grid(
            vt,
            out / name,
            positions=plan.sweep_positions,
            seed=seed,
            workers=workers,
            scheduler=scheduler,
            resume=resume,
            quiet=quiet,
        )
    mbt = _with_trial(cfg, method="mbt", realism="paper")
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
    write_example_traces(compare_gains_config(mbt), out / "gains" / "traces")
    return build_report(out)


def _with_trial(cfg: NaograspConfig, **trial) -> NaograspConfig:
    return cfg.model_copy(update={"trial": cfg.trial.model_copy(update=trial)})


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
        write_gain_outputs,
    )
    from naograsp.experiment.studies import STRATEGIES, TASKS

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

    # 2. success maps
    lines += ["## 2. Virtual-thumb grasping success map (paper 000, Fig. 1(c))", ""]
    for name, label in (("sweep", "`paper` realism"), ("sweep_ideal", "ideal robot")):
        lines += _sweep_section(out, name, label)
    if (out / "sweep" / "trials.csv").exists():
        lines += [
            "### Why the rates differ from the paper's",
            "",
            "- The sampled region is the whole part of the table the bottom camera sees, cut at "
            "x ≤ 0.10 m; the paper placed its 50 cubes by hand. The seated Nao's right hand, with "
            "fingers and thumb side by side above the table, reaches only a band of it: every "
            "`unreachable` row is a cube no arm pose can grasp this way (declared by the method "
            "from its own kinematics, before moving). Of the cubes it can reach, the ideal robot "
            "grasps nearly all.",
            "- Under `paper` realism most extra failures are `missed`: the plane estimated from "
            "the feet is off by ~5° (the calibrated table-plane error), so the virtual thumb lands "
            "millimetres to a centimetre away from where the image says, and the thumb closes on "
            "the cube's edge. This is the error source paper 000 measured, acting as it would.",
            "- The failure geography matches the paper's qualitatively: failures cluster at the "
            "near edge (close to the body, where the hand's freedom of motion runs out) and at "
            "the sides of the reachable band.",
            "",
        ]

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
        from naograsp.experiment.coasting import coasting_note

        lines += coasting_note(df)
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def _sweep_section(out: Path, name: str, label: str) -> list[str]:
    from naograsp.experiment.figures import plot_success_map
    from naograsp.experiment.studies import sweep_summary

    sw = out / name / "trials.csv"
    if not sw.exists():
        return []
    df = pd.read_csv(sw)
    manifest = _read_json(out / name / "manifest.json")
    cfg = NaograspConfig.model_validate(manifest["config"]) if manifest else NaograspConfig()
    plot_success_map(df, out / name / "success_map.png", cfg)
    summ = sweep_summary(df)
    write_json_atomic(out / name / "summary.json", summ)
    lo, hi = wilson_interval(37, 50)
    overlap = summ["ci_low"] <= hi and lo <= summ["ci_high"]
    verdict = (
        "statistically compatible with the paper's (the 95 % intervals overlap)"
        if overlap
        else "not compatible with the paper's (the 95 % intervals do not overlap)"
    )
    oc = ", ".join(f"{k}: {v}" for k, v in sorted(summ["outcome_counts"].items()))
    return [
        f"### {label}",
        "",
        f"![success map, {label}]({name}/success_map.png)",
        "",
        "| | ours | paper 000 (real Nao) |",
        "|---|---|---|",
        f"| successful grasps | {summ['k']}/{summ['n']} = {100 * summ['success_rate']:.0f} % "
        f"(95 % CI {100 * summ['ci_low']:.0f}–{100 * summ['ci_high']:.0f} %) | 37/50 = 74 % "
        f"(95 % CI {100 * lo:.0f}–{100 * hi:.0f} %) |",
        "",
        f"Outcomes: {oc}. The success rate is {verdict}.",
        "",
        *_failure_geography(df),
    ]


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


def _median(runs: pd.DataFrame, col: str) -> float | None:
    if col not in runs:
        return None
    v = pd.to_numeric(runs[col], errors="coerce").dropna()
    return float(v.median()) if len(v) else None


def _gain_discussion(t2: pd.DataFrame, runs: pd.DataFrame) -> list[str]:
    out = ["### What matches and what does not, and why", ""]
    for _, r in t2.iterrows():
        if r["strategy"] == "exponential" or pd.isna(r["improvement_pct"]):
            continue
        th, pa, me = r["theory_improvement_pct"], r["paper_improvement_pct"], r["improvement_pct"]
        gap = "" if th is None or pd.isna(th) else f"; {me - th:+.1f} points from theory"
        out.append(
            f"- {r['task']}, {r['strategy']}: {me:.1f} % faster than exponential "
            f"(theory {th} %, paper {pa} %{gap})."
        )
    n_ok = int(runs["success"].astype(bool).sum())
    e0v, e0p, e0g = (_median(runs, c) for c in ("visibility_e0", "pregrasp_e0_m", "grasp_e0_m"))
    fmt = lambda v, d=3: "n/a" if v is None else f"{v:.{d}f}"  # noqa: E731
    out += [
        "",
        f"Grasps completed in {n_ok}/{len(runs)} runs.",
        "",
        f"- **Visibility task** — started from Table I's initial error (measured median e0 = "
        f"{fmt(e0v)} normalised units vs 0.3), with λ = 0.156 s⁻¹ fitted to the paper's 26.3 s "
        "exponential time (Table I's printed 0.02 would take 205 s; `configs/mbt.toml`). This is the "
        "like-for-like comparison: the measured improvements should sit on eq. 6 and the eq. 7 "
        "integral (theory column), and near Table II.",
        f"- **Pre-grasp task** — the arm starts {fmt(e0p)} m from the pre-grasp pose (median), not "
        "Table I's 0.25 m and 180°: the seated Nao's reach around a cube on the table is a few "
        "centimetres, so a 25 cm approach does not exist in this scene. With e0 below or near "
        "e_lim = 0.05 m the switching law runs at λ1 almost from the start, hence larger "
        "improvements than the paper's; the theory column, computed from the measured e0, "
        "predicts them.",
        f"- **Grasp task** — starts {fmt(e0g)} m away (the 5 cm descent from pre-grasp), far above "
        "Table I's e0 = e_lim = 5 mm, so most of the motion happens at λ0 for both new laws and the "
        "theoretical gain is small; the last millimetres depend on the arm servos' lag, the "
        "tracker's noise once the thumb covers the cube, and contact with the cube, which is why "
        "the measured spread is large and runs that never settle below e_inf are left out of n.",
        "- **Realism** — with the `paper` profile (encoder offsets, joint play, image noise, "
        "stiffness loss) the errors near e_inf are noisier than in the continuous theory, which "
        "delays the last entry below e_inf most for the fast laws: measured improvements of the "
        "visibility task fall a few points below eq. 6 and eq. 7.",
        "- Absolute arm times are shorter than Table II's because λ0 = 1.2 s⁻¹ is used as "
        "printed and the simulated servos do not saturate; the real robot's arm evidently moved "
        "slower (ln 50 / 10.96 s = 0.36 s⁻¹ effective).",
        "",
    ]
    return out


def _read_json(p: Path):
    try:
        return json.loads(p.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None
