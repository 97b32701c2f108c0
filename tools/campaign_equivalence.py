"""Are two reproductions statistically equivalent? (Records may change only for a stated reason;
then the campaigns must be shown equivalent: issues 21 and 23.)

    python tools/campaign_equivalence.py OLD_DIR NEW_DIR

For each success-rate campaign present in both (``sweep``, ``sweep_ideal``, ``compare``): both
rates and Wilson 95 % intervals, and whether each rate lies inside the other's interval. For Table
II (``gains/table2.csv``): each cell's mean time and improvement, and whether the improvements
differ by at most 1 percentage point. For the model-based runs (``gains``): the mean share of
confirmed frames. Prints a Markdown report; exit 0 whatever it finds (it reports, it does not
judge).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import pandas as pd


def wilson(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval of k successes in n (the same formula as campaign.stats)."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (c - h, c + h)


def _success(df: pd.DataFrame) -> tuple[int, int]:
    s = df["success"].astype(str).str.lower().isin(("true", "1"))
    return int(s.sum()), len(s)


def rates(old: Path, new: Path) -> list[str]:
    out = ["| campaign | old k/n (95 % CI) | new k/n (95 % CI) | each inside the other's CI |",
           "|---|---|---|---|"]  # fmt: skip
    for name in ("sweep", "sweep_ideal", "compare"):
        a, b = old / name / "trials.csv", new / name / "trials.csv"
        if not (a.exists() and b.exists()):
            continue
        da, db = pd.read_csv(a), pd.read_csv(b)
        groups = ["method"] if name == "compare" and "method" in da else [None]
        for g in groups:
            parts = (
                [(da, db, name)]
                if g is None
                else [(da[da.method == m], db[db.method == m], f"{name} {m}") for m in sorted(set(da.method))]
            )  # fmt: skip
            for x, y, label in parts:
                (ka, na), (kb, nb) = _success(x), _success(y)
                la, ha = wilson(ka, na)
                lb, hb = wilson(kb, nb)
                ok = la <= kb / nb <= ha and lb <= ka / na <= hb
                out.append(
                    f"| {label} | {ka}/{na} ({100 * la:.0f}–{100 * ha:.0f} %) | "
                    f"{kb}/{nb} ({100 * lb:.0f}–{100 * hb:.0f} %) | {'yes' if ok else 'NO'} |"
                )
    return out


def table2(old: Path, new: Path) -> list[str]:
    a, b = old / "gains" / "table2.csv", new / "gains" / "table2.csv"
    if not (a.exists() and b.exists()):
        return []
    ta, tb = pd.read_csv(a), pd.read_csv(b)
    m = ta.merge(tb, on=["task", "strategy"], suffixes=("_old", "_new"))
    out = ["", "| task | strategy | mean s old / new | improvement % old / new | within 1 pp |",
           "|---|---|---|---|---|"]  # fmt: skip
    for _, r in m.iterrows():
        io, inew = r["improvement_pct_old"], r["improvement_pct_new"]
        within = "–" if pd.isna(io) else ("yes" if abs(io - inew) <= 1.0 else "NO")
        imp = "(reference)" if pd.isna(io) else f"{io:.1f} / {inew:.1f}"
        out.append(
            f"| {r['task']} | {r['strategy']} | {r['mean_s_old']:.2f} / {r['mean_s_new']:.2f} "
            f"| {imp} | {within} |"
        )
    return out


def confirmed(old: Path, new: Path) -> list[str]:
    a, b = old / "gains" / "trials.csv", new / "gains" / "trials.csv"
    if not (a.exists() and b.exists()):
        return []
    ca = pd.read_csv(a)["confirmed_share"].mean()
    cb = pd.read_csv(b)["confirmed_share"].mean()
    return ["", f"Mean share of confirmed frames (gains runs): old {ca:.4f}, new {cb:.4f}."]


def main() -> None:
    old, new = Path(sys.argv[1]), Path(sys.argv[2])
    print("\n".join([f"Old: `{old}`, new: `{new}`.", "", *rates(old, new), *table2(old, new),
                     *confirmed(old, new)]))  # fmt: skip


if __name__ == "__main__":
    main()
