"""`naograsp reproduce`: the whole report — table-plane study, virtual-thumb success map,
compare-gains Table II — with the papers' numbers beside ours. `build_report` rebuilds every
table, figure and sentence from the CSVs alone."""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from naograsp.campaign import store
from naograsp.campaign.stats import _success_bool, compare_rates, fisher_exact, wilson_interval
from naograsp.campaign.store import write_json_atomic
from naograsp.experiment.config import NaograspConfig, trial_settings
from naograsp.experiment.figures import cube_positions
from naograsp.methods.base import OUTCOMES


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


# The campaign directories of a reproduction; `compare`: the mbt at the `sweep` cubes
# (naograsp.experiment.compare_methods.reproduce_comparison).
CAMPAIGNS = ("sweep", "sweep_ideal", "gains", "compare")


class ReportError(ValueError):
    """A report directory that holds no campaign, or a table that cannot be rebuilt."""


def _campaign_configs(cfg: NaograspConfig) -> dict[str, NaograspConfig]:
    # The papers ran on a real Nao: the `paper` realism profile is the faithful comparison; the
    # ideal robot's sweep shows what the method does without those errors.
    return {
        "sweep": _with_trial(cfg, method="virtual-thumb", realism="paper"),
        "sweep_ideal": _with_trial(cfg, method="virtual-thumb", realism="ideal"),
        "gains": _with_trial(cfg, method="mbt", realism="paper"),
        "compare": _with_trial(cfg, realism="paper"),
    }


def check_reproduction(
    cfg: NaograspConfig, out: Path, plan: ReproducePlan, resume: bool, seed: int = 0
) -> None:
    """Refuse, before the first trial, to run into campaign directories that hold other trials
    (CampaignError): the checks ``run_campaign`` would make at the start of each campaign."""
    from naograsp import campaign as camp
    from naograsp.experiment.studies import compare_gains_config, gain_specs, sweep_specs

    configs = _campaign_configs(cfg)
    for name in CAMPAIGNS:
        if not (out / name).is_dir():
            continue
        if name == "gains":
            specs = gain_specs(
                compare_gains_config(configs[name]), repeats=plan.gain_repeats, seed=seed
            )
        elif name == "compare":
            from naograsp.experiment.compare_methods import reproduce_specs

            specs = reproduce_specs(configs[name], plan.sweep_positions, seed)
        else:
            specs = sweep_specs(configs[name], plan.sweep_positions, seed=seed)
        camp.check_existing(out / name, specs, resume)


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

    configs = _campaign_configs(cfg)
    for name in ("sweep", "sweep_ideal"):
        sweep_grid(
            configs[name],
            out / name,
            positions=plan.sweep_positions,
            seed=seed,
            workers=workers,
            scheduler=scheduler,
            resume=resume,
            quiet=quiet,
        )
    mbt = configs["gains"]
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
    # Method comparison on the `sweep` cubes: its virtual-thumb trials, the mbt at the same cubes.
    from naograsp.experiment.compare_methods import reproduce_comparison

    paper = configs["compare"]
    reproduce_comparison(paper, out, plan.sweep_positions, seed, workers, scheduler, resume, quiet)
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


# ------------------------------------------------------------------------------------------------
# The computed report. Every sentence below is built from the campaign data under `out`: a claim
# about the data (compatible, clustered, faster, like for like) is made only when its stated rule
# holds, and the text says so when our numbers disagree with a paper.
# ------------------------------------------------------------------------------------------------

PAPER_K, PAPER_N = 37, 50  # paper 000: 37/50 successful grasps
ALPHA = 0.05  # level of every test in the report
DIST_BIN_M = 0.05  # distance bins (from the shoulder) of the failure geography
E0_TOLERANCE = 0.20  # "like for like": our median e0 within ±20 % of Table I's
README_RESULTS = "README_results.md"


def fmt_p(p: float) -> str:
    return f"{p:.1e}" if p < 1e-3 else f"{p:.3f}"


def _pct(k: int, n: int) -> str:
    return f"{k}/{n} = {100 * k / n:.0f} %" if n else f"{k}/{n}"


def rate_sentence(k: int, n: int) -> str:
    """Our success rate against the paper's 37/50 by the two-sided Fisher exact test."""
    c = compare_rates(k, n, PAPER_K, PAPER_N, ALPHA)
    diff = 100 * (k / n - PAPER_K / PAPER_N) if n else 0.0
    direction = "below" if diff < 0 else "above" if diff > 0 else "equal to"
    gap = f"{abs(diff):.0f} points {direction} the paper's 74 %" if diff else "equal to 74 %"
    head = (
        f"Fisher's exact test (two-sided) of {k}/{n} against the paper's {PAPER_K}/{PAPER_N}: "
        f"p = {fmt_p(c['p'])}. At the 5 % level our success rate is "
    )
    if c["compatible"]:
        return (
            head + f"**compatible** with the paper's (equal rates are not rejected; ours is {gap})."
        )
    return head + f"**not compatible** with the paper's: ours is {gap}."


# --------------------------------------------------------------------------- failure geography


def shoulder_distances(df: pd.DataFrame, shoulder: tuple[float, float]) -> np.ndarray:
    """Horizontal distance (m) of each trial's cube from the shoulder, in F_n."""
    xy = cube_positions(df)
    return np.hypot(xy[:, 0] - shoulder[0], xy[:, 1] - shoulder[1])


def _outcome_order(outcomes) -> list[str]:
    order = list(OUTCOMES)
    return sorted(set(outcomes), key=lambda o: (order.index(o) if o in order else len(order), o))


def geography(df: pd.DataFrame, shoulder: tuple[float, float]) -> dict:
    """Outcome counts per distance bin and the near/far rule of the report.

    Rule: the failures lie close to the body (paper 000) when the failure rate of the positions
    nearer to the shoulder than the median distance is higher than that of the others. The
    difference is tested by Fisher's exact test on (near, far) × (failed, succeeded)."""
    d = shoulder_distances(df, shoulder)
    ok = _success_bool(df["success"]).to_numpy()
    outcome = df["outcome"].fillna("missing").astype(str).to_numpy()
    b = np.floor(d / DIST_BIN_M + 1e-9).astype(int)
    cols = _outcome_order(outcome)
    bins = []
    for i in sorted(set(b.tolist())):
        m = b == i
        bins.append(
            dict(
                lo=i * DIST_BIN_M,
                hi=(i + 1) * DIST_BIN_M,
                n=int(m.sum()),
                counts={o: int((outcome[m] == o).sum()) for o in cols},
                failed=int((~ok[m]).sum()),
            )
        )
    med = float(np.median(d)) if len(d) else float("nan")
    near = d < med
    g: dict = dict(bins=bins, outcomes=cols, median_m=med, shoulder=shoulder, verdict=None)
    g["where"] = {
        o: (
            float(d[outcome == o].min()),
            float(np.median(d[outcome == o])),
            float(d[outcome == o].max()),
            int((outcome == o).sum()),
        )
        for o in cols
        if o != "success"
    }
    if ok.all() or not near.any() or near.all():
        return g
    fn, nn = int((~ok[near]).sum()), int(near.sum())
    ff, nf = int((~ok[~near]).sum()), int((~near).sum())
    _, p = fisher_exact([[fn, nn - fn], [ff, nf - ff]])
    rn, rf = fn / nn, ff / nf
    g.update(
        near=(fn, nn),
        far=(ff, nf),
        p=p,
        verdict="agrees" if rn > rf else "disagrees",
        side="near" if rn > rf else "far" if rn < rf else "equal",
    )
    return g


def geography_lines(g: dict) -> list[str]:
    sx, sy = g["shoulder"]
    cols = g["outcomes"]
    lines = [
        "#### Failure geography: distance from the right shoulder",
        "",
        f"Horizontal distance d of each cube from the right shoulder (joint RShoulderPitch, at "
        f"(x, y) = ({sx:.3f}, {sy:.3f}) m in F_n from the kinematics at the start posture), in "
        f"{100 * DIST_BIN_M:.0f} cm bins (the dotted rings on the map):",
        "",
        "| d (m) | n | " + " | ".join(cols) + " | failure rate |",
        "|---|---|" + "---|" * len(cols) + "---|",
    ]
    for b in g["bins"]:
        cells = " | ".join(str(b["counts"][o]) for o in cols)
        lines.append(
            f"| {b['lo']:.2f}–{b['hi']:.2f} | {b['n']} | {cells} | "
            f"{100 * b['failed'] / b['n']:.0f} % |"
        )
    lines += [
        "",
        'Rule: the failures lie close to the body, as paper 000 reports ("most of the failures '
        "occurred in the red area close to Nao's body\"), when the failure rate of the positions "
        f"nearer to the shoulder than the median distance (d < {g['median_m']:.3f} m) is higher "
        "than that of the farther positions.",
    ]
    if g["verdict"] is None:
        why = "no trial failed" if not g["where"] else "the distances do not split"
        lines += ["", f"The rule does not apply here ({why}).", ""]
        return lines
    (fn, nn), (ff, nf) = g["near"], g["far"]
    sig = "" if g["p"] < ALPHA else "; the difference is not significant at the 5 % level"
    if g["side"] == "near":
        concl = "Failures are more frequent close to the body, so the failure geography agrees with paper 000's"
    elif g["side"] == "far":
        concl = "Failures are more frequent far from the body, so the failure geography disagrees with paper 000's"
    else:
        concl = "Failures are as frequent near the body as farther away, so the failure geography disagrees with paper 000's (no concentration close to the body)"
    lines += [
        "",
        f"Here: nearer {_pct(fn, nn)} failed, farther {_pct(ff, nf)} failed (Fisher's exact test, "
        f"two-sided p = {fmt_p(g['p'])}{sig}). {concl}.",
        "",
        "Where each failure outcome lies: "
        + "; ".join(
            f"`{o}` {c} at d = {lo:.2f}–{hi:.2f} m (median {md:.2f} m)"
            for o, (lo, md, hi, c) in g["where"].items()
        )
        + ".",
        "",
    ]
    return lines


# ------------------------------------------------------------------------------------ sweeps


def _load_sweep(out: Path, name: str):
    df = campaign_table(out / name)  # from the per-trial records, the source of truth
    if df is None:
        return None
    manifest = _read_json(out / name / "manifest.json")
    cfg = NaograspConfig.model_validate(manifest["config"]) if manifest else NaograspConfig()
    from naograsp.experiment.studies import sweep_summary

    summ = _read_json(out / name / "summary.json") or {}
    summ.update(sweep_summary(df))  # recomputed; keys others wrote (e.g. reachable_share) stay
    write_json_atomic(out / name / "summary.json", summ)
    return df, cfg, summ, manifest or {}


def _sweep_section(out: Path, name: str, label: str, shoulder) -> tuple[list[str], dict]:
    from naograsp.experiment.figures import plot_success_map

    loaded = _load_sweep(out, name)
    if loaded is None:
        return [], {}
    df, cfg, summ, _ = loaded
    from naograsp.experiment.studies import load_reach

    plot_success_map(df, out / name / "success_map.png", cfg, reach=load_reach(out / name))
    lo, hi = wilson_interval(PAPER_K, PAPER_N)
    oc = ", ".join(f"`{k}` {v}" for k, v in _ordered_counts(summ["outcome_counts"]))
    g = geography(df, shoulder)
    rate = rate_sentence(summ["k"], summ["n"])
    lines = [
        f"### {label}",
        "",
        f"![success map, {label}]({name}/success_map.png)",
        "",
        "| | ours | paper 000 (real Nao) |",
        "|---|---|---|",
        f"| successful grasps | {summ['k']}/{summ['n']} = {100 * summ['success_rate']:.0f} % "
        f"(95 % CI {100 * summ['ci_low']:.0f}–{100 * summ['ci_high']:.0f} %) | "
        f"{PAPER_K}/{PAPER_N} = 74 % (95 % CI {100 * lo:.0f}–{100 * hi:.0f} %) |",
        "",
        f"Outcomes: {oc}. {rate}",
        "",
    ]
    if summ.get("reachable_share") is not None:
        lines += [
            f"The arm can reach {100 * float(summ['reachable_share']):.0f} % of the sampled region "
            "(kinematic reach computation; its boundary is drawn on the map).",
            "",
        ]
    lines += geography_lines(g)
    return lines, dict(df=df, summ=summ, geo=g, rate=rate, label=label, name=name)


def _ordered_counts(counts: dict[str, int]) -> list[tuple[str, int]]:
    return [(o, counts[o]) for o in _outcome_order(counts)]


def _reasons(df: pd.DataFrame, outcome: str) -> str:
    if "reason" not in df:
        return ""
    r = df.loc[df["outcome"] == outcome, "reason"].dropna().astype(str)
    r = r.map(lambda s: re.sub(r"\s*\([^)]*\)", "", s).strip())
    return ", ".join(f'"{k}" {v}' for k, v in r.value_counts().items())


def _why_rates_differ(real: dict, ideal: dict, manifest: dict) -> list[str]:
    """Bullets built from both sweeps: where the cubes were, what the method declared
    unreachable, what the `paper` realism changes at the same positions."""
    sweeps = [s for s in (real, ideal) if s]
    if not sweeps:
        return []
    out = ["### Why the rates differ from the paper's", ""]
    first = sweeps[0]["df"]
    xy = cube_positions(first)
    args = manifest.get("arguments", {})
    how = (
        f"on a {args['grid'][0]}×{args['grid'][1]} grid"
        if args.get("grid")
        else "uniformly at random"
    )
    n_pos = len({(round(a, 5), round(b, 5)) for a, b in xy})
    out.append(
        f"- Cube positions: {n_pos} placed {how} over the sampled region (dashed on the maps), "
        f"spanning x = {xy[:, 0].min():.3f}…{xy[:, 0].max():.3f} m and y = "
        f"{xy[:, 1].min():.3f}…{xy[:, 1].max():.3f} m in F_n. Paper 000 placed its cube by "
        'hand "at various positions" (Fig. 1(c) shows areas, not a list), so its 50 positions '
        "are not ours."
    )
    for s in sweeps:
        df = s["df"]
        ok = _success_bool(df["success"])
        unr = df["outcome"] == "unreachable"
        n_unr = int(unr.sum())
        if not n_unr:
            out.append(f"- {s['label']}: no position was declared `unreachable`.")
            continue
        k, n = int(ok[~unr].sum()), int((~unr).sum())
        reasons = _reasons(df, "unreachable")
        cmp = compare_rates(k, n, PAPER_K, PAPER_N, ALPHA) if n else None
        verdict = (
            ""
            if cmp is None
            else f" (Fisher p = {fmt_p(cmp['p'])} against 37/50: "
            + ("compatible" if cmp["compatible"] else "still not compatible")
            + ")"
        )
        out.append(
            f"- {s['label']}: {n_unr} of {len(df)} trials were declared `unreachable` by the "
            f"method" + (f" (its reasons: {reasons})" if reasons else "") + ". "
            f"Without them the success rate is {_pct(k, n)}{verdict}."
        )
    if real and ideal:
        out += _realism_bullet(real["df"], ideal["df"])
    out.append("")
    return out


def _realism_bullet(real: pd.DataFrame, ideal: pd.DataFrame) -> list[str]:
    def keyed(df):
        xy = cube_positions(df)
        return df.assign(_x=np.round(xy[:, 0], 5), _y=np.round(xy[:, 1], 5))

    r, i = keyed(real), keyed(ideal)
    if r.duplicated(["_x", "_y"]).any() or i.duplicated(["_x", "_y"]).any():
        r = r.drop_duplicates(["_x", "_y"])  # with repeats: compare the first repeat at each
        i = i.drop_duplicates(["_x", "_y"])
    m = r.merge(i, on=["_x", "_y"], suffixes=("_r", "_i"))
    if not len(m):
        return []
    ok_r, ok_i = _success_bool(m["success_r"]), _success_bool(m["success_i"])
    lost = m[ok_i & ~ok_r]
    gained = int((ok_r & ~ok_i).sum())
    vc = lost["outcome_r"].value_counts()
    detail = ", ".join(f"`{o}` {c}" for o, c in vc.items())
    line = (
        f"- `paper` realism against the ideal robot at the same {len(m)} positions: the ideal "
        f"robot succeeded and `paper` realism failed at {len(lost)}"
        + (f" ({detail})" if len(lost) else "")
        + f"; the reverse at {gained}."
    )
    if len(lost):
        top, c = vc.index[0], int(vc.iloc[0])
        if 2 * c > len(lost):
            line += f" Most of these extra failures are `{top}`."
        else:
            line += " No single outcome makes up most of these extra failures."
    if "table_normal_error_deg_r" in m and len(lost):
        e_all = pd.to_numeric(m["table_normal_error_deg_r"], errors="coerce").dropna()
        e_lost = pd.to_numeric(lost["table_normal_error_deg_r"], errors="coerce").dropna()
        if len(e_all) and len(e_lost):
            larger = e_lost.median() > e_all.median()
            line += (
                f" Table plane from the feet under `paper` realism: median error "
                f"{e_all.median():.1f}° over these trials, {e_lost.median():.1f}° in the "
                f"{len(lost)} extra failures"
                + (
                    " (larger in the extra failures)."
                    if larger
                    else " (not larger in the extra failures: these numbers do not single out "
                    "the table-plane error as their cause)."
                )
            )
    return [line]


# ------------------------------------------------------------------------------------- gains


def _speed(imp: float) -> str:
    return f"{imp:.1f} % faster" if imp >= 0 else f"{-imp:.1f} % slower"


def _inside(v, lo, hi) -> bool:
    return v is not None and not pd.isna(v) and lo <= v <= hi


def _per_strategy(runs: pd.DataFrame) -> pd.Series:
    from naograsp.experiment.studies import STRATEGIES

    per = runs.groupby("gain").size()
    order = [s for s in STRATEGIES if s in per.index] + [
        s for s in per.index if s not in STRATEGIES
    ]
    return per.reindex(order)


def _gain_discussion(t2: pd.DataFrame, runs: pd.DataFrame, tasks_cfg: dict) -> list[str]:
    from naograsp.experiment.figures import TABLE1, theory_times

    out = ["### What matches and what does not", ""]
    per = _per_strategy(runs)
    oc = ", ".join(
        f"`{k}` {v}" for k, v in _ordered_counts(runs["outcome"].value_counts().to_dict())
    )
    out += [
        f"{len(runs)} runs ({', '.join(f'{s} {int(c)}' for s, c in per.items())}); outcomes: {oc}. "
        "n in Table II counts the runs whose task converged (time below e_inf reached).",
        "",
    ]
    cells = hits_paper = hits_theory = 0
    for _, r in t2.iterrows():
        if r["strategy"] == "exponential" or pd.isna(r["improvement_pct"]):
            continue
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
        if has_ci:
            cells += 1
            verdicts = []
            if not pd.isna(pa):
                inside = _inside(pa, lo, hi)
                hits_paper += inside
                verdicts.append(
                    "the paper's value is inside our interval"
                    if inside
                    else f"the paper's value is outside our interval (ours {me - pa:+.1f} points)"
                )
            if not pd.isna(thm):
                inside = _inside(thm, lo, hi)
                hits_theory += inside
                verdicts.append(
                    "theory from our e0 is inside it"
                    if inside
                    else f"theory from our e0 is outside it (ours {me - thm:+.1f} points)"
                )
            if verdicts:
                text += " " + "; ".join(verdicts).capitalize() + "."
        out.append(text)
    if cells:
        out += [
            "",
            f"Summary: the paper's improvement lies inside our 95 % interval in {hits_paper} of "
            f"{cells} cells, the theory from our e0 in {hits_theory} of {cells}.",
        ]
    out += ["", "Initial errors and absolute times, per task:", ""]
    for task, g in t2.groupby("task", sort=False):
        r = g.iloc[0]
        c = tasks_cfg.get(task, {})
        t1 = TABLE1.get(task, {})
        e0, e0_t1 = r["e0_ours_median"], r["e0_table1"]
        unit = "" if task == "visibility" else " m"
        parts = []
        if pd.isna(e0) or not e0_t1:
            parts.append("no initial error was recorded")
        else:
            ratio = e0 / e0_t1
            if abs(ratio - 1) <= E0_TOLERANCE:
                parts.append(
                    f"starts like for like: our median e0 = {e0:.3f}{unit} is within "
                    f"±{100 * E0_TOLERANCE:.0f} % of Table I's {e0_t1}{unit}"
                )
            else:
                parts.append(
                    f"does not start like for like: our median e0 = {e0:.3f}{unit} is "
                    f"{ratio:.2f} × Table I's {e0_t1}{unit} (rule: within ±{100 * E0_TOLERANCE:.0f} "
                    "%), so the theory from our e0, not Table II, is the reference for our "
                    "improvements"
                )
        lam = c.get("lam")
        if lam is not None and t1.get("lam0") is not None and not math.isclose(lam, t1["lam0"]):
            t_print = theory_times({**c, "lam": t1["lam0"]}, e0_t1)["exponential"]
            parts.append(
                f"the campaign's λ = {lam:g} s⁻¹ is not Table I's printed {t1['lam0']:g} s⁻¹, with "
                f"which the exponential law would take {t_print:.1f} s from Table I's e0"
            )
        ex = g[g["strategy"] == "exponential"]
        if len(ex) and not pd.isna(ex.iloc[0]["mean_s"]):
            x = ex.iloc[0]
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
            parts.append(s)
        out.append(f"- **{task}** — " + "; ".join(parts) + ".")
    out.append("")
    return out


# ------------------------------------------------------------------------------------ report


def campaign_table(directory: Path) -> pd.DataFrame | None:
    """A campaign's trials table, from its per-trial records (``trials/*.json``, the source of
    truth): ``trials.csv`` is regenerated from them whatever state it is in (cut short, empty,
    deleted). Without records, an intact ``trials.csv`` is used; None: no campaign here."""
    if any(store.iter_trial_files(directory)):
        store.write_trials_csv(directory)
        return store.read_trials_csv(directory)
    if (directory / store.TRIALS_CSV).exists():
        return _read_csv(directory / store.TRIALS_CSV, ("trial_id", "success"))
    return None


def _read_csv(path: Path, columns: tuple[str, ...]) -> pd.DataFrame:
    """A CSV that has no per-trial records behind it; ReportError if it is damaged."""
    try:
        df = pd.read_csv(path)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, OSError) as e:
        raise ReportError(
            f"{path}: damaged ({str(e).splitlines()[0]}); rerun the command that wrote it"
        ) from None
    missing = [c for c in columns if c not in df.columns]
    if missing:
        raise ReportError(
            f"{path}: damaged (no column {', '.join(missing)}); rerun the command that wrote it"
        )
    return df


def build_report(out: Path) -> Path:
    """Rebuild figures and tables from the per-trial records under `out` (and the table-plane
    CSV), then write report.md. ReportError if `out` holds no campaign."""
    from naograsp.experiment.figures import (
        TABLE2_FOOTNOTE,
        campaign_task_gains,
        e0_markdown,
        plot_error_curves,
        plot_gain_curves,
        table2_markdown,
        write_gain_outputs,
    )
    from naograsp.experiment.studies import STRATEGIES, TASKS
    from naograsp.experiment.workspace import shoulder_xy

    tables = {name: campaign_table(out / name) for name in CAMPAIGNS}
    tp = out / "table_plane.csv"
    if all(t is None for t in tables.values()) and not tp.exists():
        raise ReportError(
            f"{out} holds no campaign (no trials under {', '.join(c + '/' for c in CAMPAIGNS)} "
            "and no table_plane.csv); point it at a `naograsp reproduce --out` directory"
        )
    lines = ["# naograsp reproduction report", ""]
    snippet = ["## Results", ""]
    manifest = _read_json(out / "sweep" / "manifest.json")
    if manifest:
        lines += [
            f"naograsp git revision `{manifest.get('git', {}).get('revision', '?')}`; "
            f"package versions in each campaign's `manifest.json`. Every number and every "
            "verdict below is computed from the CSVs in this directory (`naograsp report DIR`).",
            "",
        ]
    prefix = _link_prefix(out)
    snippet += [
        f"Computed by `naograsp report` from the campaign data in `{prefix.rstrip('/') or '.'}`; "
        f"full report: [`{prefix}report.md`]({prefix}report.md).",
        "",
    ]

    # 1. table plane
    if tp.exists():
        v = (
            pd.to_numeric(
                _read_csv(tp, ("table_normal_error_deg",))["table_normal_error_deg"],
                errors="coerce",
            )
            .dropna()
            .to_numpy()
        )
        if len(v) == 0:
            raise ReportError(f"{tp}: damaged (no value); rerun naograsp table-plane or reproduce")
        m, s = float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else 0.0
        tp_line = f"{m:.2f}° ± {s:.2f}° (n = {len(v)})"
        lines += [
            "## 1. Table plane from the feet (paper 000)",
            "",
            "| | ours | paper 000 |",
            "|---|---|---|",
            f"| angle between estimated and true table normal | {tp_line} | 4.8° ± 1.6° |",
            "",
            f"Ours differs from the paper's mean by {m - 4.8:+.2f}°. The `paper` realism profile "
            "(table tilt and leg-encoder offsets) was calibrated to the paper's figure (README, "
            "*Realism*), so this is an input we matched, not an independent result.",
            "",
        ]
        snippet += [
            f"**Paper 000 — table plane from the feet:** {tp_line} under the `paper` realism "
            "profile (paper: 4.8° ± 1.6°; the profile was calibrated to it).",
            "",
        ]

    # 2. success maps
    shoulder = shoulder_xy()
    lines += ["## 2. Virtual-thumb grasping success map (paper 000, Fig. 1(c))", ""]
    sweeps = {}
    for name, label in (("sweep", "`paper` realism"), ("sweep_ideal", "ideal robot")):
        sec, facts = _sweep_section(out, name, label, shoulder)
        lines += sec
        sweeps[name] = facts
    lines += _why_rates_differ(sweeps["sweep"], sweeps["sweep_ideal"], manifest or {})
    snippet += _snippet_sweeps(sweeps, prefix)

    # 3. Table II
    df = tables["gains"]
    if df is not None:
        gm = _read_json(out / "gains" / "manifest.json") or {}
        mbt_section = gm.get("config", {}).get("mbt", {})
        tasks_cfg = campaign_task_gains(mbt_section)
        t2 = write_gain_outputs(df, out / "gains", TASKS, STRATEGIES, mbt_section)
        traces_dir = out / "gains" / "traces"
        traces = {
            s: _read_csv(traces_dir / f"{s}.csv", ("t",))
            for s in STRATEGIES
            if (traces_dir / f"{s}.csv").exists()
        }
        if traces:
            plot_error_curves(traces, out / "gains" / "error_curves.png")
            plot_gain_curves(traces, out / "gains" / "gain_curves.png")
        per = _per_strategy(df)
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
        lines += [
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
        disc = _gain_discussion(t2, df, tasks_cfg)
        lines += disc
        from naograsp.experiment.coasting import coasting_note

        lines += coasting_note(df)
        snippet += [
            f"**Paper 001 — Table II.** {head}",
            "",
            *tables,
            "",
            *[ln for ln in disc if ln.startswith("Summary:")],
            "",
            f"![error curves (Fig. 5)]({prefix}gains/error_curves.png)",
            "",
        ]
    from naograsp.experiment.compare_methods import comparison_section

    cmp_lines = comparison_section(out)  # 4. both methods on paper 000's region (its CSVs)
    lines += cmp_lines
    snippet += _snippet_comparison(out, prefix) if cmp_lines else []
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    (out / README_RESULTS).write_text("\n".join(snippet) + "\n")
    return path


def _snippet_comparison(out: Path, prefix: str) -> list[str]:
    """The comparison's headline from the compare.json that `comparison_section` just wrote."""
    from naograsp.experiment.compare_methods import REPRODUCE_DIR, pair_sentence

    res = _read_json(out / REPRODUCE_DIR / "compare.json")
    if not res:
        return []
    rates = "; ".join(
        f"`{m}` {r['k']}/{r['n']} = {100 * r['success_rate']:.0f} % (95 % CI "
        f"{100 * r['ci_low']:.0f}–{100 * r['ci_high']:.0f} %)"
        for m, r in res["per_method"].items()
    )
    return [
        f"**Both methods on paper 000's region** (the same {res['n_positions']} cubes and seeds, "
        f"`{res['realism']}` realism): {rates}.",
        "",
        *[f"- {pair_sentence(p, res['alpha'])}" for p in res["pairs"]],
        "",
        f"![success maps, both methods]({prefix}{REPRODUCE_DIR}/success_maps.png)",
        "",
    ]


def _snippet_sweeps(sweeps: dict, prefix: str) -> list[str]:
    have = [s for s in sweeps.values() if s]
    if not have:
        return []
    head = " | ".join(
        f"{s['label']}: {s['summ']['k']}/{s['summ']['n']} = {100 * s['summ']['success_rate']:.0f} % "
        f"(95 % CI {100 * s['summ']['ci_low']:.0f}–{100 * s['summ']['ci_high']:.0f} %)"
        for s in have
    )
    imgs = " | ".join(
        f"![success map, {s['label']}]({prefix}{s['name']}/success_map.png)" for s in have
    )
    out = [
        f"**Paper 000 — virtual-thumb success map** ({have[0]['summ']['n']} cube positions; one "
        "marker per outcome, legend on the map). Paper 000: 37/50 = 74 % with hand-placed cubes.",
        "",
        f"| {head} |",
        "|" + "---|" * len(have),
        f"| {imgs} |",
        "",
    ]
    for s in have:
        g = s["geo"]
        geo = ""
        if g["verdict"] is not None:
            (fn, nn), (ff, nf) = g["near"], g["far"]
            geo = (
                f" Failure rate nearer to the shoulder than the median distance "
                f"{100 * fn / nn:.0f} %, farther {100 * ff / nf:.0f} %: the failure geography "
                f"{g['verdict']} with paper 000's (failures close to the body)."
            )
        out += [f"- {s['label']}: {s['rate']}{geo}"]
    out.append("")
    return out


def _link_prefix(out: Path) -> str:
    """How README.md (at the current directory) links into `out`."""
    try:
        rel = out.resolve().relative_to(Path.cwd().resolve())
    except ValueError:
        return f"{out.resolve()}/"
    return "" if str(rel) == "." else f"{rel.as_posix()}/"


def _read_json(p: Path):
    try:
        return json.loads(p.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None
