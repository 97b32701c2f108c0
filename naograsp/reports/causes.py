"""Failure causes in the report: the rule (``naograsp.experiment.causes``, in brief, with its
bands) and a table of the causes of a campaign's failed trials, per group if asked."""

from __future__ import annotations

import pandas as pd

from naograsp.experiment import causes as rule
from naograsp.experiment.causes import CAUSES
from naograsp.experiment.records import failure_causes


def _band_mm(band: tuple[float, float]) -> str:
    return f"{1000 * band[0]:+.1f}…{1000 * band[1]:+.1f} mm"


def cause_rule_lines() -> list[str]:
    """The cause rule of ``experiment.causes`` in a paragraph, with the bands from the code."""
    return [
        "Failure causes (`naograsp/experiment/causes.py`; from the simulator's ground truth, "
        "for scoring only, never a controller input): at the moment the hand starts to close, "
        "the cube's offset from the grasp point in the hand frame, the grasp point's height above "
        "the true table and how far the cube moves while the hand closes. Each failed trial gets "
        "the first cause that applies: `reach` (the method declared `unreachable`), `vision` "
        "(`lost_target`), `timeout`, `sim_error`; then the offset in the plane, "
        f"`along_fingers` (outside {_band_mm(rule.ALONG_BAND_M)}) or `closing_axis` (outside "
        f"{_band_mm(rule.CLOSING_BAND_M)}), the larger overshoot relative to its band naming it "
        "(first, because an offset in the plane also puts the descending hand on the cube's "
        f"edge); `height` (grasp point {_band_mm(rule.HEIGHT_BAND_M)} above the table, "
        f"outside); `pushed` (the cube moved more than {1000 * rule.PUSHED_M:.0f} mm while the "
        f"hand closed); `yaw` (beyond {rule.YAW_BAND_DEG:.0f}° to the closing axis); `other`. "
        "The bands are those of the scripted grasp's tolerance scan.",
        "",
    ]


def cause_counts(df: pd.DataFrame) -> dict[str, int]:
    """Failed trials per cause (present causes only, in ``CAUSES`` order, unknown ones last)."""
    vc = failure_causes(df).dropna().value_counts()
    order = [c for c in CAUSES if c in vc.index] + sorted(set(vc.index) - set(CAUSES))
    return {c: int(vc[c]) for c in order}


def cause_lines(df: pd.DataFrame, by: str | None = None, what: str = "trials") -> list[str]:
    """A markdown table of the failed trials by cause (one row per `by` group if given, e.g. the
    method or the gain law) and a sentence naming the most frequent cause; computed."""
    groups = [("all", df)] if by is None or by not in df else list(df.groupby(by, sort=False))
    counts = {str(g): cause_counts(sub) for g, sub in groups}
    present = [c for c in CAUSES if any(c in v for v in counts.values())]
    present += sorted({c for v in counts.values() for c in v} - set(present))
    head = "#### Failure causes"
    if not present:
        return [head, "", f"No failed {what}: no cause to count.", ""]
    label = by or "trials"
    lines = [
        head,
        "",
        f"| {label} | failed | " + " | ".join(f"`{c}`" for c in present) + " |",
        "|---|---|" + "---|" * len(present),
    ]
    for g, v in counts.items():
        cells = " | ".join(str(v.get(c, 0)) for c in present)
        lines.append(f"| {g if by else 'all'} | {sum(v.values())} | {cells} |")
    total = {c: sum(v.get(c, 0) for v in counts.values()) for c in present}
    n_fail = sum(total.values())
    top = max(total.values())
    tops = [c for c, k in total.items() if k == top]
    share = f"{100 * top / n_fail:.0f} %"
    if len(tops) == 1:
        most = f"the most frequent cause is `{tops[0]}` ({top}, {share})"
    else:
        named = " and ".join(f"`{c}`" for c in tops)
        most = f"the most frequent causes are {named} ({top} each, {share} each)"
    lines += [
        "",
        f"Of the {n_fail} failed {what if n_fail != 1 else what.rstrip('s')}, {most}.",
        "",
    ]
    return lines
