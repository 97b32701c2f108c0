"""Reading a campaign's trials table (one row per trial record: ``trials.csv`` or the engine's
frame): the cube positions, and outcomes in the order of ``methods.base.OUTCOMES``."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from naograsp.methods.base import OUTCOMES


def _xy(v):
    if isinstance(v, str):
        v = json.loads(v) if v.strip().startswith("[") else [float(t) for t in v.split(",")]
    return float(v[0]), float(v[1])


def cube_positions(df: pd.DataFrame) -> np.ndarray:
    """(n, 2) cube positions (x, y) in F_n of a trials table (`cube_xy` as JSON text or a list)."""
    if "cube_xy" in df:
        return np.array([_xy(v) for v in df["cube_xy"]], dtype=float).reshape(-1, 2)
    return df[["cube_xy.0", "cube_xy.1"]].to_numpy(dtype=float)


def outcome_order(outcomes) -> list[str]:
    """The distinct outcomes, in ``OUTCOMES`` order, unknown ones last (alphabetically)."""
    order = list(OUTCOMES)
    return sorted(set(outcomes), key=lambda o: (order.index(o) if o in order else len(order), o))


def failure_causes(df: pd.DataFrame) -> pd.Series:
    """Each trial's failure cause (``naograsp.experiment.causes``; None for a success): the
    record's ``failure_cause`` where it has one, else the rule applied to its ``gt_*`` fields
    (records written before the field existed; missing values count as unknown)."""
    from naograsp.campaign.stats import success_bool
    from naograsp.experiment.causes import failure_cause

    ok = success_bool(df["success"]) if "success" in df else df["outcome"].eq("success")

    def one(i) -> str | None:
        if ok.loc[i]:
            return None
        row = df.loc[i]
        c = row.get("failure_cause")
        if isinstance(c, str) and c:
            return c
        rec = {k: (None if isinstance(v, float) and v != v else v) for k, v in row.items()}
        return failure_cause(rec)

    return pd.Series([one(i) for i in df.index], index=df.index, dtype=object)
