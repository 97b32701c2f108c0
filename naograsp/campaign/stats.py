"""Success-rate statistics for campaign tables."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import pandas as pd

Z95 = 1.959964  # two-sided 95 % normal quantile
ALPHA = 0.05  # the level of every test naograsp reports (the report, the method comparison)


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


def success_bool(s: pd.Series) -> pd.Series:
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
    k = int(success_bool(df["success"]).sum()) if n and "success" in df else 0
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


def _hypergeom_pmf(a: int, row1: int, col1: int, n: int) -> float:
    """P(top-left cell = a) for a 2×2 table with fixed margins: C(col1, a) C(n-col1, row1-a) / C(n, row1)."""
    return math.comb(col1, a) * math.comb(n - col1, row1 - a) / math.comb(n, row1)


def fisher_exact(table: Sequence[Sequence[int]]) -> tuple[float, float]:
    """Two-sided Fisher exact test of a 2×2 table ``[[a, b], [c, d]]``.

    Conditional on the margins, the top-left cell follows the hypergeometric distribution;
    the two-sided p-value is the total probability of every table no more probable than the
    observed one (the usual definition, as in R's ``fisher.test`` and SciPy's
    ``fisher_exact``; a relative tolerance of 1e-7 counts tables tied with the observed one).
    Returns ``(odds_ratio, p)`` with the sample odds ratio ``ad / bc`` (``inf`` if ``bc = 0``
    and ``ad > 0``, ``nan`` if both are 0).
    """
    (a, b), (c, d) = ((int(v) for v in row) for row in table)
    if min(a, b, c, d) < 0:
        raise ValueError(f"counts must be >= 0, got {table!r}")
    row1, col1, n = a + b, a + c, a + b + c + d
    if n == 0 or row1 in (0, n) or col1 in (0, n):
        p = 1.0  # a margin is empty: every table with these margins is the observed one
    else:
        lo, hi = max(0, row1 + col1 - n), min(row1, col1)
        p_obs = _hypergeom_pmf(a, row1, col1, n)
        p = sum(
            pk
            for pk in (_hypergeom_pmf(k, row1, col1, n) for k in range(lo, hi + 1))
            if pk <= p_obs * (1 + 1e-7)
        )
        p = min(1.0, p)
    num, den = a * d, b * c
    odds = num / den if den else (math.inf if num else math.nan)
    return odds, p


def compare_rates(k1: int, n1: int, k2: int, n2: int, alpha: float = ALPHA) -> dict[str, Any]:
    """Two success rates ``k1/n1`` and ``k2/n2`` compared by the two-sided Fisher exact test.

    Returns ``{"p", "odds_ratio", "compatible"}``; ``compatible`` is ``p >= alpha`` (the data do
    not reject equal rates at level ``alpha``)."""
    odds, p = fisher_exact([[k1, n1 - k1], [k2, n2 - k2]])
    return {"p": p, "odds_ratio": odds, "compatible": p >= alpha}


def improvement_interval(
    mean: float, std: float, n: int, mean0: float, std0: float, n0: int, z: float = Z95
) -> tuple[float, float, float] | None:
    """Improvement ``100 (1 - mean/mean0)`` (%) of a mean time over a baseline mean time, with a
    normal-approximation interval by the delta method.

    For independent sample means ``m`` and ``m0`` with standard errors ``s/√n`` and
    ``s0/√n0``, ``r = m/m0`` has ``var(r) ≈ (se/m0)² + (m se0/m0²)²``; the interval is
    ``100 (1 - r ∓ z √var)``. Returns ``(improvement, low, high)`` or None without data."""
    vals = (mean, std, mean0, std0)
    if n < 2 or n0 < 2 or not all(math.isfinite(v) for v in vals) or mean0 <= 0:
        return None
    se, se0 = std / math.sqrt(n), std0 / math.sqrt(n0)
    r = mean / mean0
    sd = math.sqrt((se / mean0) ** 2 + (mean * se0 / mean0**2) ** 2)
    return 100 * (1 - r), 100 * (1 - r - z * sd), 100 * (1 - r + z * sd)


def mcnemar_exact(b: int, c: int) -> float:
    """Two-sided exact McNemar test of paired successes from the discordant pair counts.

    ``b``: pairs where the first method succeeded and the second failed; ``c``: the reverse
    (pairs where both agree carry no information on the difference). Under equal success
    probabilities each discordant pair goes either way with probability 1/2, so
    ``b ~ Binomial(b + c, 1/2)``; the p-value doubles the smaller tail,
    ``p = min(1, 2 Σ_{k <= min(b, c)} C(b + c, k) / 2^(b + c))`` (the exact conditional test, as
    R's ``binom.test(b, b + c)`` and statsmodels' ``mcnemar(exact=True)``). Computed in integers;
    ``b = c = 0`` (no discordant pair) gives 1.0."""
    b, c = int(b), int(c)
    if b < 0 or c < 0:
        raise ValueError(f"counts must be >= 0, got b={b}, c={c}")
    n = b + c
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, k) for k in range(min(b, c) + 1))
    return min(1.0, 2 * tail / 2**n)
