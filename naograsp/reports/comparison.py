"""The method comparison's outputs (``naograsp compare-methods`` and section 4 of the
reproduction's report): ``compare.json``, ``compare.md``, the figures (``comparison_plots``),
``reach.json``; and the lines the command prints. The numbers: ``experiment.compare_methods``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pandas as pd

from naograsp.campaign import flatten, store
from naograsp.campaign.stats import ALPHA
from naograsp.campaign.store import write_json_atomic
from naograsp.experiment import studies
from naograsp.experiment.compare_methods import (
    REPRODUCE_DIR,
    REPRODUCE_METHODS,
    ComparisonError,
    comparison,
    comparison_geometry,
    with_method,
)
from naograsp.experiment.config import NaograspConfig
from naograsp.experiment.records import outcome_order
from naograsp.experiment.workspace import SweepGeometry
from naograsp.methods.mbt.config import COMPARISON_HEAD
from naograsp.methods.registry import options
from naograsp.reports.causes import cause_lines
from naograsp.reports.comparison_plots import plot_grasp_times, plot_outcomes, plot_success_maps
from naograsp.reports.files import write_text
from naograsp.reports.text import fmt_p, pct


def write_comparison(
    df: pd.DataFrame,
    out: Path,
    cfg: NaograspConfig,
    methods: tuple[str, ...],
    reach=None,
    trials_note: str | None = None,
    geometry: SweepGeometry | None = None,
) -> dict[str, Any]:
    """compare.json, compare.md and the figures, from the trials table `df`. `reach`: the
    (xs, ys, mask) of the boundary to draw (None: computed once, the virtual-thumb method's
    level-hand reach, and kept in reach.json); `geometry`: the comparison's footprint and region
    (None: computed here, once)."""
    out = Path(out)
    res = comparison(df, methods)
    geometry = comparison_geometry(cfg) if geometry is None else geometry
    region = geometry.region
    if reach is None:
        reach = studies.load_reach(out)
    if reach is None:
        r = studies.sweep_reach(with_method(cfg, "virtual-thumb"), region)
        write_json_atomic(out / "reach.json", studies.reach_record(r, region))
        reach = r.as_tuple()
    plot_success_maps(df, methods, out / "success_maps.png", geometry, reach, res)
    plot_grasp_times(res, df, methods, out / "grasp_time.png")
    plot_outcomes(res, out / "outcomes.png")
    res["realism"] = cfg.trial.realism
    res["perception"] = cfg.trial.perception
    res["gain"] = cfg.trial.gain
    write_json_atomic(out / "compare.json", res)
    write_text(
        out / "compare.md",
        "\n".join(["# naograsp method comparison", "", *compare_lines(res, "", trials_note)])
        + "\n",
    )
    return res


def _time_cell(t: dict[str, Any]) -> str:
    if not t["n"]:
        return "–"
    return f"{t['median']:.1f} s [{t['q25']:.1f}–{t['q75']:.1f}] (n = {t['n']})"


def pair_sentence(p: dict[str, Any], alpha: float = ALPHA) -> str:
    """One pair of methods in words: the paired counts, McNemar's exact test and its verdict at
    level `alpha`, and the paired difference of the time to grasp."""
    a, b = f"`{p['a']}`", f"`{p['b']}`"
    head = (
        f"{a} vs {b} on the same {p['n']} cubes: both grasped {p['both']}, only {a} "
        f"{p['a_only']}, only {b} {p['b_only']}, neither {p['neither']}; McNemar's exact test "
        f"(two-sided, on the {p['a_only'] + p['b_only']} discordant pairs): p = {fmt_p(p['p'])}. "
    )
    return head + _verdict(p, a, b, alpha) + _time_tail(p, a)


def _verdict(p: dict[str, Any], a: str, b: str, alpha: float) -> str:
    if p["a_only"] + p["b_only"] == 0:
        return "The two methods succeeded and failed on exactly the same cubes."
    if p["p"] < alpha:
        more, fewer = (a, b) if p["a_only"] > p["b_only"] else (b, a)
        return f"At the {100 * alpha:.0f} % level, {more} grasps more of these cubes than {fewer}."
    return (
        f"At the {100 * alpha:.0f} % level the difference is not significant (equal success "
        "probabilities on these cubes are not rejected)."
    )


def _time_tail(p: dict[str, Any], a: str) -> str:
    if not p["n_both_timed"]:
        return ""
    b = f"`{p['b']}`"
    d, n, k = p["median_time_diff_s"], p["n_both_timed"], p["a_faster"]
    if d == 0:
        return (
            f" On the {n} cubes both grasped, the median paired difference of the time to "
            f"grasp is 0 s ({a} was faster on {k} of them)."
        )
    return (
        f" On the {n} cubes both grasped, {a} began the lift {abs(d):.1f} s "
        f"{'earlier' if d < 0 else 'later'} than {b} (median of the paired differences; "
        f"{a} was faster on {k} of them)."
    )


def _gain_note(methods: list[str], gain: str | None) -> str:
    """ ", <methods> gain law `<gain>`" for the methods that take the trial's gain option."""
    takes = [m for m in methods if "gain" in options(m)]
    return f", {'/'.join(takes)} gain law `{gain}`" if takes and gain else ""


def compare_lines(res: dict[str, Any], prefix: str = "", trials_note: str | None = None) -> list:
    """The comparison as markdown (compare.md, and the reproduce report's section); `prefix` is
    the path from the document to the comparison directory."""
    methods = res["methods"]
    n_pairs, n_pos = res["n_pairs"], res["n_positions"]
    lines = [
        f"Methods: {', '.join(f'`{m}`' for m in methods)} — each on the same {n_pos} cube "
        f"positions × {res['repeats']} repeat(s) = {n_pairs} trials per method, with the same "
        f"seed at each (position, repeat) for every method (checked from the trial records); "
        f"realism `{res.get('realism', '?')}`, perception `{res.get('perception', '?')}`"
        + _gain_note(methods, res.get("gain"))
        + ".",
        "",
    ]
    if trials_note:
        lines += [trials_note, ""]
    lines += _method_table(res)
    lines += _pairs_lines(res, prefix)
    lines += [
        "",
        f"![time to grasp]({prefix}grasp_time.png)",
        "",
        f"![outcomes]({prefix}outcomes.png)",
        "",
    ]
    return lines


def _method_table(res: dict[str, Any]) -> list[str]:
    """Per method: successes with the Wilson interval, time to grasp, outcome counts."""
    methods, per = res["methods"], res["per_method"]
    outcomes = outcome_order(o for m in methods for o in per[m]["outcome_counts"])
    lines = [
        "| method | successful grasps (95 % CI, Wilson) | time to grasp: median [IQR], successes | "
        + " | ".join(f"`{o}`" for o in outcomes)
        + " |",
        "|---|---|---|" + "---|" * len(outcomes),
    ]
    for m in methods:
        s = per[m]
        cells = " | ".join(str(s["outcome_counts"].get(o, 0)) for o in outcomes)
        lines.append(
            f"| `{m}` | {pct(s['k'], s['n'])} ({100 * s['ci_low']:.0f}–{100 * s['ci_high']:.0f} %)"
            f" | {_time_cell(s['grasp_time_s'])} | {cells} |"
        )
    no_time = [m for m in methods if per[m]["k"] and not per[m]["grasp_time_s"]["n"]]
    lines += [
        "",
        "Time to grasp: the robot clock from the trial's start to the start of the lift "
        "(`grasp_time_s`, as each method reports it), over the successful trials."
        + (
            f" {', '.join(f'`{m}`' for m in no_time)} report(s) no `grasp_time_s`."
            if no_time
            else ""
        ),
    ]
    return lines


def _pairs_lines(res: dict[str, Any], prefix: str) -> list[str]:
    """The success maps, then McNemar's test per pair of methods: a table and a sentence each."""
    lines = [
        "",
        f"![success maps]({prefix}success_maps.png)",
        "",
        "#### Paired comparison (McNemar's exact test)",
        "",
        "| A | B | pairs | both | only A | only B | neither | p |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for p in res["pairs"]:
        lines.append(
            f"| `{p['a']}` | `{p['b']}` | {p['n']} | {p['both']} | {p['a_only']} | "
            f"{p['b_only']} | {p['neither']} | {fmt_p(p['p'])} |"
        )
    lines.append("")
    lines += [f"- {pair_sentence(p, res['alpha'])}" for p in res["pairs"]]
    if len(res["pairs"]) > 1:
        lines.append(
            f"- {len(res['pairs'])} pairs, each tested on its own at the 5 % level (p-values not "
            f"adjusted; Bonferroni's level for all of them together: "
            f"{res['alpha'] / len(res['pairs']):.4f})."
        )
    return lines


def summary_lines(res: dict[str, Any]) -> list[str]:
    """What `naograsp compare-methods` prints: each method's rate, each pair's McNemar p."""
    lines = [
        f"{m}: {s['k']}/{s['n']} = {100 * s['success_rate']:.0f} % "
        f"(95 % CI {100 * s['ci_low']:.0f}-{100 * s['ci_high']:.0f} %)"
        for m, s in res["per_method"].items()
    ]
    lines += [
        f"{p['a']} vs {p['b']}: only {p['a']} {p['a_only']}, only {p['b']} {p['b_only']}, "
        f"McNemar exact p = {p['p']:.4g}"
        for p in res["pairs"]
    ]
    return lines


# ------------------------------------------------------------------------------------ reproduce


def comparison_section(
    out: Path, tables: dict[str, pd.DataFrame | None] | None = None, number: int = 4
) -> list[str]:
    """The reproduce report's method comparison, rebuilt from the ``out/sweep`` (virtual-thumb)
    and ``out/compare`` (mbt) trials (`tables`: those campaigns' tables if already read); [] without
    them. Writes the comparison outputs to ``out/compare``."""
    out = Path(out)
    d = out / REPRODUCE_DIR
    tables = tables or {}
    vt, mbt = tables.get("sweep"), tables.get(REPRODUCE_DIR)
    if vt is None and (out / "sweep" / "trials.csv").exists():
        vt = store.read_trials_csv(out / "sweep")
    if mbt is None and (d / "trials.csv").exists():
        mbt = store.read_trials_csv(d)
    if vt is None or mbt is None or not (d / "manifest.json").exists():
        return []
    if "method" not in vt:
        vt = vt.assign(method="virtual-thumb")
    df = pd.concat([vt, mbt], ignore_index=True)
    manifest = json.loads((d / "manifest.json").read_text())
    cfg = NaograspConfig.model_validate(manifest["config"])
    realism = cfg.trial.realism
    head = [f"## {number}. Method comparison on paper 000's region (`{realism}` realism)", ""]
    note = _reproduce_note(out, realism, manifest["config"])
    try:
        reach = studies.load_reach(out / "sweep")  # the virtual-thumb sweep's: the same reach grid
        res = write_comparison(df, d, cfg, REPRODUCE_METHODS, reach, trials_note=note)
    except ComparisonError as e:
        return [*head, f"No paired comparison: {e}.", ""]
    causes = cause_lines(df, by="method")
    return [*head, *compare_lines(res, f"{REPRODUCE_DIR}/", note), *causes]


def _reproduce_note(out: Path, realism: str, config: dict[str, Any]) -> str:
    """Where the reproduction's comparison trials come from, and whether both campaigns ran
    under the same configuration (the sweep's manifest against the comparison's `config`)."""
    note = (
        f"The `virtual-thumb` trials are those of the `{realism}`-realism sweep above "
        "(`sweep/trials.csv`); the `mbt` trials were run at the same cubes with the same seeds "
        f"(`{REPRODUCE_DIR}/trials.csv`). The virtual thumb starts from SitReady, whose camera "
        "footprint is this region; the mbt with its head at (yaw, pitch) = "
        f"{COMPARISON_HEAD} rad, from which most of the region's cubes show their corners "
        "(`methods.mbt.config.COMPARISON_HEAD`)."
    )
    sweep_manifest = out / "sweep" / "manifest.json"
    if sweep_manifest.exists():
        diff = config_differences(json.loads(sweep_manifest.read_text()).get("config", {}), config)
        note += (
            " Both campaigns ran with the same configuration but for the method."
            if not diff
            else f" Their configurations differ in {', '.join(diff)}: not the same conditions."
        )
    return note


def config_differences(a: dict[str, Any], b: dict[str, Any]) -> list[str]:
    """Dotted keys where two campaign configs differ, `trial.method` left out."""
    fa, fb = flatten(a), flatten(b)
    keys = (set(fa) | set(fb)) - {"trial.method"}
    return sorted(k for k in keys if fa.get(k) != fb.get(k))
