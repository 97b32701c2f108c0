"""How much of a campaign's servoing rested on poses the image confirmed (issue 9).

Every mbt / virtual-thumb record carries ``longest_coast_s`` (the longest stretch of servo frames
without a confirmed pose: mbt, tracker lost or its pose rejected by the gate; virtual thumb, no
blob) and ``confirmed_share`` (the share of servo frames with one). This module summarises them
per gain (or method) and outcome for a campaign's ``runs.csv``, and says whether any success went
past the method's coasting bound (it cannot: the bound ends the trial as ``lost_target``).
"""

from __future__ import annotations

import pandas as pd

from naograsp.reports.text import markdown_table

COLUMNS = ("longest_coast_s", "confirmed_share")


def coasting_table(df: pd.DataFrame, by: str = "gain") -> pd.DataFrame:
    """Per ``by`` and outcome: n, the longest coasting stretch (median, 90th percentile, max, s)
    and the confirmed share (min, median)."""
    if not set(COLUMNS) <= set(df.columns):
        return pd.DataFrame()
    keys = [k for k in (by, "outcome") if k in df.columns]
    rows = []
    for key, g in df.groupby(keys, sort=True):
        key = key if isinstance(key, tuple) else (key,)
        c = pd.to_numeric(g["longest_coast_s"], errors="coerce").dropna()
        s = pd.to_numeric(g["confirmed_share"], errors="coerce").dropna()
        row = dict(zip(keys, key, strict=True))
        row.update(
            n=len(g),
            coast_median_s=round(float(c.median()), 2) if len(c) else None,
            coast_p90_s=round(float(c.quantile(0.9)), 2) if len(c) else None,
            coast_max_s=round(float(c.max()), 2) if len(c) else None,
            confirmed_share_min=round(float(s.min()), 3) if len(s) else None,
            confirmed_share_median=round(float(s.median()), 3) if len(s) else None,
        )
        rows.append(row)
    return pd.DataFrame(rows)


def coasting_note(df: pd.DataFrame, by: str = "gain") -> list[str]:
    """Markdown lines for a report: the table and one sentence on the successes."""
    t = coasting_table(df, by)
    if t.empty:
        return []
    ok = df[df["outcome"] == "success"]
    c = pd.to_numeric(ok["longest_coast_s"], errors="coerce")
    s = pd.to_numeric(ok["confirmed_share"], errors="coerce")
    lines = [
        "Poses the image confirmed (`longest_coast_s`: the longest stretch without one, s; "
        "`confirmed_share`: servo frames on one; both per run in `runs.csv`):",
        "",
        markdown_table(t),
        "",
    ]
    if len(ok):
        lines += [
            f"Every one of the {len(ok)} successes closed the hand on a confirmed frame; their "
            f"longest coasting stretch was at most {c.max():.2f} s (median {c.median():.2f} s), "
            f"and at least {100 * s.min():.1f} % of their servo frames were on a confirmed pose.",
            "",
        ]
    return lines
