"""Number formats and markdown shared by the report, the Table II files and the comparison."""

from __future__ import annotations

import pandas as pd


def fmt_p(p: float) -> str:
    """A p-value: three decimals, or scientific below 0.001."""
    return f"{p:.1e}" if p < 1e-3 else f"{p:.3f}"


def pct(k: int, n: int) -> str:
    """``"k/n = x %"`` (``"k/n"`` without trials)."""
    return f"{k}/{n} = {100 * k / n:.0f} %" if n else f"{k}/{n}"


def markdown_table(df: pd.DataFrame) -> str:
    """A data frame as a markdown table (missing values as empty cells)."""
    cols = list(df.columns)
    rows = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, r in df.iterrows():
        rows.append("| " + " | ".join("" if pd.isna(r[c]) else str(r[c]) for c in cols) + " |")
    return "\n".join(rows)
