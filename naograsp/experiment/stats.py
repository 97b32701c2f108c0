"""Success-rate statistics for campaign tables."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import pandas as pd

Z95 = 1.959964  # two-sided 95 % normal quantile


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion with ``k`` successes in ``n`` trials.

    ``p = k/n``; centre ``(p + z²/2n) / (1 + z²/n)``; half-width
    ``z·sqrt(p(1-p)/n + z²/4n²) / (1 + z²/n)``.  Clipped to [0, 1]; exactly 0 for ``k=0``
    and exactly 1 for ``k=n``.  ``n=0`` gives the uninformative ``(0.0, 1.0)``.
    """
    k, n = int(k), int(n)
    if n < 0 or k < 0 or k > n:
        raise ValueError(f"need 0 <= k <= n, got k={k}, n={n}")
    if n == 0:
        return 0.0, 1.0
    p = k / n
    z2 = z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / denom
    low = 0.0 if k == 0 else max(0.0, centre - half)
    high = 1.0 if k == n else min(1.0, centre + half)
    return low, high


def _success_bool(s: pd.Series) -> pd.Series:
    """Success column as bools: accepts bool, 0/1 and 'True'/'False' text (missing → False)."""
    if s.dtype == bool:
        return s

    def conv(v: Any) -> bool:
        if isinstance(v, str):
            return v.strip().lower() in ("true", "1", "yes")
        if v is None or (isinstance(v, float) and math.isnan(v)):
            return False
        return bool(v)

    return s.map(conv).astype(bool)


def summarize(df: pd.DataFrame, z: float = Z95) -> dict:
    """Headline numbers over all rows of a trials table.

    Returns ``{"n", "k", "success_rate", "ci_low", "ci_high", "outcome_counts"}``: ``k`` is
    the number of successes, the interval is Wilson's (95 % by default), and
    ``outcome_counts`` maps every outcome present to its count (sorted by outcome).  Every
    row counts, so ``sim_error`` and ``timeout`` rows are failures.  ``success_rate`` is
    ``None`` for an empty table.
    """
    n = int(len(df))
    k = int(_success_bool(df["success"]).sum()) if n and "success" in df else 0
    low, high = wilson_interval(k, n, z)
    counts: dict[str, int] = {}
    if n and "outcome" in df:
        vc = df["outcome"].fillna("missing").astype(str).value_counts()
        counts = {str(o): int(c) for o, c in sorted(vc.items())}
    return {
        "n": n,
        "k": k,
        "success_rate": (k / n) if n else None,
        "ci_low": low,
        "ci_high": high,
        "outcome_counts": counts,
    }


def summarize_by(df: pd.DataFrame, by: str | Sequence[str], z: float = Z95) -> pd.DataFrame:
    """``summarize`` per group: one row per group with n, k, success_rate, ci_low, ci_high."""
    keys = [by] if isinstance(by, str) else list(by)
    rows = []
    for name, g in df.groupby(keys, sort=True, dropna=False):
        s = summarize(g, z)
        name = name if isinstance(name, tuple) else (name,)
        rows.append(
            {
                **dict(zip(keys, name, strict=True)),
                **{k: s[k] for k in ("n", "k", "success_rate", "ci_low", "ci_high")},
            }
        )
    return pd.DataFrame(rows)
