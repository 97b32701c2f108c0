"""Section 2 of the report: the virtual-thumb sweeps against paper 000 (success map, rate and
Fisher's test against 37/50, failure geography, why the rates differ), and their README lines."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd

from naograsp.campaign.stats import ALPHA, compare_rates, success_bool, wilson_interval
from naograsp.campaign.store import write_json_atomic
from naograsp.experiment.config import NaograspConfig
from naograsp.experiment.records import cube_positions, outcome_order
from naograsp.experiment.studies import load_reach, sweep_summary
from naograsp.experiment.workspace import sweep_geometry
from naograsp.paper_reference import PAPER000_GRASPS, PAPER000_SUCCESSES, paper000_rate_text
from naograsp.reports.causes import cause_lines
from naograsp.reports.geography import geography, geography_lines
from naograsp.reports.sources import campaign_table, read_json
from naograsp.reports.success_map import plot_success_map
from naograsp.reports.text import fmt_p, pct

PAPER_K, PAPER_N = PAPER000_SUCCESSES, PAPER000_GRASPS
SWEEPS = (("sweep", "`paper` realism"), ("sweep_ideal", "ideal robot"))  # directory, label


def rate_sentence(k: int, n: int) -> str:
    """Our success rate against the paper's 37/50 by the two-sided Fisher exact test."""
    c = compare_rates(k, n, PAPER_K, PAPER_N, ALPHA)
    diff = 100 * (k / n - PAPER_K / PAPER_N) if n else 0.0
    direction = "below" if diff < 0 else "above" if diff > 0 else "equal to"
    paper_pct = f"{100 * PAPER_K / PAPER_N:.0f} %"
    gap = (
        f"{abs(diff):.0f} points {direction} the paper's {paper_pct}"
        if diff
        else f"equal to {paper_pct}"
    )
    head = (
        f"Fisher's exact test (two-sided) of {k}/{n} against the paper's {PAPER_K}/{PAPER_N}: "
        f"p = {fmt_p(c['p'])}. At the 5 % level our success rate is "
    )
    if c["compatible"]:
        return (
            head + f"**compatible** with the paper's (equal rates are not rejected; ours is {gap})."
        )
    return head + f"**not compatible** with the paper's: ours is {gap}."


def rebuild_sweep(directory: Path):
    """A sweep's outputs rebuilt from its per-trial records: trials.csv, summary.json (keys
    others wrote, e.g. reachable_share, stay) and success_map.png; (trials, config, summary,
    manifest), None without the campaign."""
    df = campaign_table(directory)  # from the per-trial records, the source of truth
    if df is None:
        return None
    manifest = read_json(directory / "manifest.json")
    cfg = NaograspConfig.model_validate(manifest["config"]) if manifest else NaograspConfig()
    summ = read_json(directory / "summary.json") or {}
    summ.update(sweep_summary(df))  # recomputed
    write_json_atomic(directory / "summary.json", summ)
    plot_success_map(
        df,
        directory / "success_map.png",
        cfg,
        reach=load_reach(directory),
        geometry=sweep_geometry(cfg),
    )
    return df, cfg, summ, manifest or {}


def sweep_section(out: Path, name: str, label: str, shoulder) -> tuple[list[str], dict]:
    """The section of one sweep (its map redrawn from the records) and its facts for the
    comparison of both sweeps and the README; ([], {}) without the campaign."""
    loaded = rebuild_sweep(out / name)
    if loaded is None:
        return [], {}
    df, cfg, summ, _ = loaded
    lo, hi = wilson_interval(PAPER_K, PAPER_N)
    oc = ", ".join(f"`{k}` {v}" for k, v in ordered_counts(summ["outcome_counts"]))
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
        f"{paper000_rate_text()} (95 % CI {100 * lo:.0f}–{100 * hi:.0f} %) |",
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
    lines += cause_lines(df)
    lines += geography_lines(g)
    return lines, dict(df=df, summ=summ, geo=g, rate=rate, label=label, name=name)


def ordered_counts(counts: dict[str, int]) -> list[tuple[str, int]]:
    """(outcome, count) pairs in ``OUTCOMES`` order."""
    return [(o, counts[o]) for o in outcome_order(counts)]


def _reasons(df: pd.DataFrame, outcome: str) -> str:
    if "reason" not in df:
        return ""
    r = df.loc[df["outcome"] == outcome, "reason"].dropna().astype(str)
    r = r.map(lambda s: re.sub(r"\s*\([^)]*\)", "", s).strip())
    return ", ".join(f'"{k}" {v}' for k, v in r.value_counts().items())


def why_rates_differ(real: dict, ideal: dict, manifest: dict) -> list[str]:
    """Bullets built from both sweeps: where the cubes were, what the method declared
    unreachable, what the `paper` realism changes at the same positions."""
    sweeps = [s for s in (real, ideal) if s]
    if not sweeps:
        return []
    out = ["### Why the rates differ from the paper's", ""]
    out.append(_positions_bullet(sweeps[0]["df"], manifest))
    out += [_unreachable_bullet(s) for s in sweeps]
    if real and ideal:
        out += _realism_bullet(real["df"], ideal["df"])
    out.append("")
    return out


def _positions_bullet(first: pd.DataFrame, manifest: dict) -> str:
    xy = cube_positions(first)
    args = manifest.get("arguments", {})
    how = (
        f"on a {args['grid'][0]}×{args['grid'][1]} grid"
        if args.get("grid")
        else "uniformly at random"
    )
    n_pos = len({(round(a, 5), round(b, 5)) for a, b in xy})
    return (
        f"- Cube positions: {n_pos} placed {how} over the sampled region (dashed on the maps), "
        f"spanning x = {xy[:, 0].min():.3f}…{xy[:, 0].max():.3f} m and y = "
        f"{xy[:, 1].min():.3f}…{xy[:, 1].max():.3f} m in F_n. Paper 000 placed its cube by "
        'hand "at various positions" (Fig. 1(c) shows areas, not a list), so its '
        f"{PAPER_N} positions are not ours."
    )


def _unreachable_bullet(s: dict) -> str:
    df = s["df"]
    ok = success_bool(df["success"])
    unr = df["outcome"] == "unreachable"
    n_unr = int(unr.sum())
    if not n_unr:
        return f"- {s['label']}: no position was declared `unreachable`."
    k, n = int(ok[~unr].sum()), int((~unr).sum())
    reasons = _reasons(df, "unreachable")
    cmp = compare_rates(k, n, PAPER_K, PAPER_N, ALPHA) if n else None
    verdict = (
        ""
        if cmp is None
        else f" (Fisher p = {fmt_p(cmp['p'])} against {PAPER_K}/{PAPER_N}: "
        + ("compatible" if cmp["compatible"] else "still not compatible")
        + ")"
    )
    return (
        f"- {s['label']}: {n_unr} of {len(df)} trials were declared `unreachable` by the "
        f"method" + (f" (its reasons: {reasons})" if reasons else "") + ". "
        f"Without them the success rate is {pct(k, n)}{verdict}."
    )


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
    ok_r, ok_i = success_bool(m["success_r"]), success_bool(m["success_i"])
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


def snippet_sweeps(sweeps: dict, prefix: str) -> list[str]:
    """The README's lines on both sweeps: rates, maps side by side, Fisher's test, geography."""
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
        f"marker per outcome, legend on the map). Paper 000: {paper000_rate_text()} with "
        "hand-placed cubes.",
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
