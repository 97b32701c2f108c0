"""The report's failure causes are computed: the table counts the records' causes (or the rule
on their ground truth), the most frequent cause follows the data, and the sweep's causes split
near/far of the median distance from the shoulder."""

from __future__ import annotations

import json
import math

import pandas as pd

from naograsp.experiment.causes import HEIGHT_BAND_M
from naograsp.reports.causes import cause_lines, cause_rule_lines
from naograsp.reports.geography import geography, geography_lines

SHOULDER = (0.0, 0.0)


def _df(causes: list[str | None], dists: list[float] | None = None) -> pd.DataFrame:
    n = len(causes)
    d = dists or [0.1 + 0.01 * i for i in range(n)]
    return pd.DataFrame(
        dict(
            trial_id=[f"t{i}" for i in range(n)],
            outcome=["success" if c is None else "missed" for c in causes],
            success=[c is None for c in causes],
            failure_cause=causes,
            cube_xy=[json.dumps([r * math.cos(0.3), r * math.sin(0.3)]) for r in d],
            gain=["exponential"] * (n // 2) + ["adaptive"] * (n - n // 2),
        )
    )


def test_the_most_frequent_cause_follows_the_data():
    a = cause_lines(_df([None, "height", "height", "pushed"]))
    assert "| all | 3 | 2 | 1 |" in a and "`height` (2, 67 %)" in "\n".join(a)
    b = "\n".join(cause_lines(_df([None, "pushed", "height", "pushed", "pushed"])))
    assert "the most frequent cause is `pushed` (3, 75 %)" in b
    c = "\n".join(cause_lines(_df(["pushed", "height"])))
    assert "the most frequent causes are `height` and `pushed` (1 each, 50 % each)" in c
    assert "No failed trials" in "\n".join(cause_lines(_df([None, None])))


def test_per_group_rows_and_the_rule_for_records_without_a_cause():
    df = _df([None, "height", "pushed", "pushed"])
    text = "\n".join(cause_lines(df, by="gain", what="runs"))
    assert "| exponential | 1 | 1 | 0 |" in text and "| adaptive | 2 | 0 | 2 |" in text
    # no failure_cause field: the rule on the ground truth (a grasp 10 mm too high: `height`)
    old = df.drop(columns="failure_cause").assign(
        gt_along_fingers_m=0.0, gt_closing_axis_m=0.0, gt_grasp_height_m=HEIGHT_BAND_M[1] + 0.01,
        gt_cube_moved_m=0.0, gt_yaw_to_closing_deg=0.0,
    )  # fmt: skip
    assert "| all | 3 | 3 |" in "\n".join(cause_lines(old))
    assert "-10.5…+7.5 mm" in cause_rule_lines()[0]  # causes.ALONG_BAND_M (results/grasp_tolerance)


def test_sweep_causes_near_and_far_of_the_median():
    # 6 cubes at 0.10..0.15 m: median 0.125 m; near: two `height`; far: `pushed`, success x2
    df = _df(["height", "height", None, "pushed", None, None])
    g = geography(df, SHOULDER)
    assert g["causes"] == {"height": (2, 0), "pushed": (0, 1)}
    text = "\n".join(geography_lines(g))
    assert "| `height` | 2 | 0 | 2 |" in text
    assert "`height` mostly near the body; `pushed` mostly far from it" in text
    g = geography(_df([None, None, None, "height", "pushed", "height"]), SHOULDER)
    assert g["causes"] == {"height": (0, 2), "pushed": (0, 1)}
