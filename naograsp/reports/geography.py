"""The failure geography of a sweep: outcomes by distance from the right shoulder, and paper
000's claim ("most of the failures occurred in the red area close to Nao's body") tested on it."""

from __future__ import annotations

import numpy as np
import pandas as pd

from naograsp.campaign.stats import ALPHA, fisher_exact, success_bool
from naograsp.experiment.causes import CAUSES
from naograsp.experiment.records import cube_positions, failure_causes, outcome_order
from naograsp.reports.text import fmt_p, pct

DIST_BIN_M = 0.05  # distance bins (from the shoulder) of the failure geography


def shoulder_distances(df: pd.DataFrame, shoulder: tuple[float, float]) -> np.ndarray:
    """Horizontal distance (m) of each trial's cube from the shoulder, in F_n."""
    xy = cube_positions(df)
    return np.hypot(xy[:, 0] - shoulder[0], xy[:, 1] - shoulder[1])


def geography(df: pd.DataFrame, shoulder: tuple[float, float]) -> dict:
    """Outcome counts per distance bin and the near/far rule of the report.

    Rule: the failures lie close to the body (paper 000) when the failure rate of the positions
    nearer to the shoulder than the median distance is higher than that of the others. The
    difference is tested by Fisher's exact test on (near, far) × (failed, succeeded)."""
    d = shoulder_distances(df, shoulder)
    ok = success_bool(df["success"]).to_numpy()
    outcome = df["outcome"].fillna("missing").astype(str).to_numpy()
    b = np.floor(d / DIST_BIN_M + 1e-9).astype(int)
    cols = outcome_order(outcome)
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
    cause = failure_causes(df).to_numpy()
    present = [c for c in CAUSES if (cause == c).any()]
    present += sorted({c for c in cause if c is not None} - set(present))
    g["causes"] = {  # failed trials per cause: (nearer than the median, the others)
        c: (int(((cause == c) & near).sum()), int(((cause == c) & ~near).sum())) for c in present
    }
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
        f"Here: nearer {pct(fn, nn)} failed, farther {pct(ff, nf)} failed (Fisher's exact test, "
        f"two-sided p = {fmt_p(g['p'])}{sig}). {concl}.",
        "",
        "Where each failure outcome lies: "
        + "; ".join(
            f"`{o}` {c} at d = {lo:.2f}–{hi:.2f} m (median {md:.2f} m)"
            for o, (lo, md, hi, c) in g["where"].items()
        )
        + ".",
    ]
    return [*lines, *cause_geography_lines(g), ""]


def cause_geography_lines(g: dict) -> list[str]:
    """Failed trials by cause, nearer to the shoulder than the median distance and farther,
    and where most of each cause lies (computed)."""
    if not g.get("causes"):
        return []
    lines = [
        "",
        f"Failed trials by cause (the cause rule above), nearer to the shoulder than the median "
        f"distance (d < {g['median_m']:.3f} m) and farther:",
        "",
        "| cause | near | far | total |",
        "|---|---|---|---|",
    ]
    for c, (n, f) in g["causes"].items():
        lines.append(f"| `{c}` | {n} | {f} | {n + f} |")
    near = [c for c, (n, f) in g["causes"].items() if n > f]
    far = [c for c, (n, f) in g["causes"].items() if f > n]
    even = [c for c, (n, f) in g["causes"].items() if n == f]
    parts = []
    for name, cs in (("mostly near the body", near), ("mostly far from it", far),
                     ("as often near as far", even)):  # fmt: skip
        if cs:
            parts.append(", ".join(f"`{c}`" for c in cs) + f" {name}")
    lines += ["", "By cause: " + "; ".join(parts) + "."]
    return lines
