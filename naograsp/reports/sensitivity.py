"""The sensitivity study's outputs (``naograsp sensitivity``, ``naograsp report``): its CSVs and
figure rebuilt from the per-trial records, and the report's section "Which of the robot's
errors cost grasps", every sentence computed from the rows (``experiment.sensitivity``)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pandas as pd

from naograsp.campaign.stats import ALPHA
from naograsp.experiment.causes import CAUSES
from naograsp.experiment.sensitivity import (
    ALL_EFFECTS,
    CAUSES_CSV,
    CSV,
    EFFECT_NAMES,
    REFERENCE,
    SENSITIVITY_DIR,
    SensitivityError,
    cause_table,
    effect_realism,
    load_sensitivity,
    sensitivity_rows,
    write_sensitivity_csvs,
)
from naograsp.reports.text import fmt_p, pct

FIGURE = "sensitivity.png"


def write_sensitivity_outputs(
    out: Path, tables: Mapping[str, pd.DataFrame]
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """``sensitivity.csv``, ``sensitivity_causes.csv`` and ``sensitivity.png`` in `out`."""
    table, causes = write_sensitivity_csvs(out, tables)
    plot_sensitivity(table, causes, Path(out) / FIGURE)
    return table, causes


def plot_sensitivity(table: pd.DataFrame, causes: pd.DataFrame, path: Path) -> None:
    """Left: success rate with its Wilson 95 % interval per effect, the ideal robot's rate as a
    dashed line, the ideal and all-effects rows in their own colours. Right: the failed trials
    of each effect, stacked by cause."""
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    effects = list(table["effect"])
    y = list(range(len(effects)))[::-1]  # first row on top
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 0.55 * len(effects) + 1.8), sharey=True)
    colour = {REFERENCE: "tab:green", ALL_EFFECTS: "tab:red"}
    for yi, (_, r) in zip(y, table.iterrows(), strict=True):
        c = colour.get(r["effect"], "tab:blue")
        lo, hi = 100 * r["ci_low"], 100 * r["ci_high"]
        ax.errorbar(
            100 * r["rate"], yi, xerr=[[100 * r["rate"] - lo], [hi - 100 * r["rate"]]],
            fmt="o", color=c, capsize=4,
        )  # fmt: skip
        ax.annotate(f"{r['successes']}/{r['n']}", (hi, yi), xytext=(4, 0),
                    textcoords="offset points", va="center", fontsize=8)  # fmt: skip
    ref = table[table["effect"] == REFERENCE]
    if len(ref):
        ax.axvline(100 * ref["rate"].iloc[0], color="tab:green", ls="--", lw=1,
                   label="ideal robot")  # fmt: skip
        ax.legend(loc="lower left", fontsize=8)
    labels = [
        "ideal (reference)" if e == REFERENCE else "paper (all effects)" if e == ALL_EFFECTS else e
        for e in effects
    ]
    ax.set_yticks(y, labels)
    ax.set_xlim(0, 112)
    ax.set_xlabel("successful grasps (%), Wilson 95 % CI")
    ax.set_title("success rate per realism effect, same cubes and seeds")
    left = [0] * len(effects)
    cmap = plt.get_cmap("tab10")
    for i, cause in enumerate(c for c in CAUSES if c in set(causes["cause"])):
        sub = causes[causes["cause"] == cause].set_index("effect")["count"]
        w = [int(sub.get(e, 0)) for e in effects]
        if not any(w):
            continue
        bx.barh(y, w, left=left, color=cmap(i % 10), label=cause)
        left = [a + b for a, b in zip(left, w, strict=True)]
    bx.xaxis.set_major_locator(MaxNLocator(integer=True))
    bx.set_xlabel("failed trials")
    bx.set_title("failures by cause")
    if any(left):
        bx.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _label(effect: str) -> str:
    if effect == ALL_EFFECTS:
        return "all effects together (`paper`)"
    return f"`{effect}` alone (`{effect_realism(effect)}`)"


def _significance(p: float, alpha: float = ALPHA) -> str:
    level = f"{100 * alpha:.0f} %"
    return (
        f"significant at the {level} level"
        if p < alpha
        else f"not significant at the {level} level"
    )


def effect_sentence(row: dict[str, Any], ref: dict[str, Any], alpha: float = ALPHA) -> str:
    """One effect in words: its rate and interval, the paired counts against the ideal robot,
    McNemar's p and whether it is significant at level `alpha`."""
    diff = row["successes"] - ref["successes"]
    change = (
        f"{_n(-diff, 'grasp')} fewer than the ideal robot"
        if diff < 0
        else f"{_n(diff, 'grasp')} more than the ideal robot"
        if diff > 0
        else "as many grasps as the ideal robot"
    )
    return (
        f"{_label(row['effect'])}: {pct(row['successes'], row['n'])} (95 % CI "
        f"{100 * row['ci_low']:.0f}–{100 * row['ci_high']:.0f} %), {change}; at the same cubes "
        f"and seeds it failed at {row['ideal_only']} where the ideal robot grasped and grasped "
        f"at {row['effect_only']} where the ideal robot failed. McNemar's exact test "
        f"(two-sided) against the ideal robot: p = {fmt_p(row['mcnemar_p_vs_ideal'])}, "
        f"{_significance(row['mcnemar_p_vs_ideal'], alpha)}."
    )


def _n(k: int, word: str) -> str:
    return f"{k} {word}{'' if k == 1 else 's'}"


def costliest_sentence(rows: list[dict[str, Any]], alpha: float = ALPHA) -> str | None:
    """Which single effect costs most grasps: the largest net loss against the ideal robot
    (``ideal_only - effect_only``, the paired difference of successes); ties named together."""
    single = [r for r in rows if r["effect"] in EFFECT_NAMES]
    if not single:
        return None
    loss = {r["effect"]: r["ideal_only"] - r["effect_only"] for r in single}
    worst = max(loss.values())
    if worst <= 0:
        return (
            "No single effect costs grasps here: alone, none of them grasps fewer of these cubes "
            "than the ideal robot."
        )
    tops = [r for r in single if loss[r["effect"]] == worst]
    names = " and ".join(f"`{r['effect']}`" for r in tops)
    sig = [r for r in tops if r["mcnemar_p_vs_ideal"] < alpha]
    verdict = (
        "and the loss is " + _significance(tops[0]["mcnemar_p_vs_ideal"], alpha)
        if len(tops) == 1
        else (
            f"{len(sig)} of them significantly at the {100 * alpha:.0f} % level"
            if sig
            else f"none of them significantly at the {100 * alpha:.0f} % level"
        )
    )
    what = (
        "The single effect that costs most grasps is"
        if len(tops) == 1
        else ("The single effects that cost most grasps, equally, are")
    )
    return (
        f"{what} {names}: {_n(worst, 'grasp')} fewer than the ideal robot "
        f"at the same cubes and seeds (net of the trials it won), {verdict}."
    )


def _together_sentence(rows: list[dict[str, Any]]) -> str | None:
    single = [r for r in rows if r["effect"] in EFFECT_NAMES]
    paper = next((r for r in rows if r["effect"] == ALL_EFFECTS), None)
    if paper is None or not single:
        return None
    s = sum(r["ideal_only"] - r["effect_only"] for r in single)
    t = paper["ideal_only"] - paper["effect_only"]
    rel = "more than" if t > s else "fewer than" if t < s else "as many as"
    return (
        f"Together the effects lose {_n(t, 'grasp')} net against the ideal robot, "
        f"{rel} the {s} their single runs lose added up"
        + (
            " (the effects compound)."
            if t > s
            else " (their losses overlap or cancel)."
            if t < s
            else "."
        )
    )


def sensitivity_lines(
    table_rows: list[dict[str, Any]], causes: pd.DataFrame, prefix: str = "", number: int = 5
) -> list[str]:
    """The report's section from the rows (`sensitivity_rows`) and the cause table."""
    ref = next((r for r in table_rows if r["effect"] == REFERENCE), None)
    head = [f"## {number}. Which of the robot's errors cost grasps", ""]
    if ref is None:
        return [*head, "No ideal-robot reference: no comparison.", ""]
    lines = [
        *head,
        f"The virtual thumb's sweep at the same {ref['n']} cubes and trial seeds, on the ideal "
        "robot, with each effect of the `paper` realism profile alone (the others switched "
        "off; the effect draws what it draws under the full profile) and with all of them "
        f"(`{prefix}{SENSITIVITY_DIR}/{CSV}`, causes in `{prefix}{SENSITIVITY_DIR}/{CAUSES_CSV}`).",
        "",
        f"![sensitivity]({prefix}{SENSITIVITY_DIR}/{FIGURE})",
        "",
        "| effect | successful grasps (95 % CI, Wilson) | lost vs ideal | won vs ideal | "
        "McNemar p vs ideal |",
        "|---|---|---|---|---|",
    ]
    for r in table_rows:
        p = "" if r["effect"] == REFERENCE else fmt_p(r["mcnemar_p_vs_ideal"])
        lost = "" if r["effect"] == REFERENCE else str(r["ideal_only"])
        won = "" if r["effect"] == REFERENCE else str(r["effect_only"])
        lines.append(
            f"| {r['effect']} | {pct(r['successes'], r['n'])} ({100 * r['ci_low']:.0f}–"
            f"{100 * r['ci_high']:.0f} %) | {lost} | {won} | {p} |"
        )
    lines += [
        "",
        f"The ideal robot (reference): {pct(ref['successes'], ref['n'])} (95 % CI "
        f"{100 * ref['ci_low']:.0f}–{100 * ref['ci_high']:.0f} %).",
        "",
    ]
    lines += [f"- {effect_sentence(r, ref)}" for r in table_rows if r["effect"] != REFERENCE]
    lines.append("")
    for s in (costliest_sentence(table_rows), _together_sentence(table_rows)):
        if s:
            lines += [s, ""]
    lines += _cause_matrix(causes, [r["effect"] for r in table_rows])
    return lines


def _cause_matrix(causes: pd.DataFrame, effects: list[str]) -> list[str]:
    present = [
        c for c in causes["cause"].unique() if causes.loc[causes["cause"] == c, "count"].sum()
    ]
    if not present:
        return ["No trial failed under any effect.", ""]
    lines = [
        "Failed trials by cause and effect:",
        "",
        "| effect | " + " | ".join(f"`{c}`" for c in present) + " |",
        "|---|" + "---|" * len(present),
    ]
    for e in effects:
        sub = causes[causes["effect"] == e].set_index("cause")["count"]
        lines.append(f"| {e} | " + " | ".join(str(int(sub.get(c, 0))) for c in present) + " |")
    return [*lines, ""]


def sensitivity_section(out: Path, prefix: str = "", number: int = 5) -> list[str]:
    """The report's section for ``out/sensitivity`` (its CSVs and figure rewritten from the
    per-trial records); [] without the study."""
    d = Path(out) / SENSITIVITY_DIR
    tables = load_sensitivity(d)
    if tables is None:
        return []
    try:
        write_sensitivity_outputs(d, tables)
        rows = sensitivity_rows(tables)
    except SensitivityError as e:
        return [f"## {number}. Which of the robot's errors cost grasps", "", f"No table: {e}.", ""]
    return sensitivity_lines(rows, cause_table(tables), prefix, number)
