import math

import pandas as pd
import pytest

from naograsp.campaign.stats import summarize, summarize_by, wilson_interval


def _wilson_by_hand(k, n, z):
    # Wilson (1927): (p + z²/2n ± z·sqrt(p(1-p)/n + z²/4n²)) / (1 + z²/n)
    p = k / n
    a = p + z**2 / (2 * n)
    b = z * math.sqrt(p * (1 - p) / n + z**2 / (4 * n**2))
    c = 1 + z**2 / n
    return (a - b) / c, (a + b) / c


def test_wilson_37_of_50():
    low, high = wilson_interval(37, 50)
    # by hand: p = 0.74, z² = 3.841459, c = 1.0768292, a = 0.7784146,
    # b = 1.959964·sqrt(0.003848 + 0.000384146) = 0.127510
    assert low == pytest.approx((0.7784146 - 0.127510) / 1.0768292, abs=1e-5)
    assert high == pytest.approx((0.7784146 + 0.127510) / 1.0768292, abs=1e-5)
    assert (low, high) == pytest.approx(_wilson_by_hand(37, 50, 1.959964), abs=1e-12)
    # published value for 37/50, 95 %: (0.604, 0.841)
    assert low == pytest.approx(0.6045, abs=1e-3)
    assert high == pytest.approx(0.8413, abs=1e-3)


def test_wilson_edges():
    low, high = wilson_interval(0, 20)
    assert low == 0.0
    assert high == pytest.approx(_wilson_by_hand(0, 20, 1.959964)[1], abs=1e-12)
    assert high == pytest.approx(0.1611, abs=1e-3)  # z²/(n+z²) for k=0
    low, high = wilson_interval(20, 20)
    assert high == 1.0
    assert low == pytest.approx(20 / (20 + 1.959964**2), abs=1e-12)
    assert wilson_interval(0, 0) == (0.0, 1.0)
    with pytest.raises(ValueError):
        wilson_interval(3, 2)
    # wider for smaller z
    assert wilson_interval(5, 10, z=1.0)[0] > wilson_interval(5, 10)[0]


def test_summarize_counts_all_outcomes():
    df = pd.DataFrame(
        {
            "outcome": ["success"] * 6 + ["dropped"] * 2 + ["sim_error", "timeout"],
            "success": [True] * 6 + [False] * 4,
            "method": ["a", "b"] * 5,
        }
    )
    s = summarize(df)
    assert s["n"] == 10 and s["k"] == 6
    assert s["success_rate"] == pytest.approx(0.6)
    assert (s["ci_low"], s["ci_high"]) == pytest.approx(wilson_interval(6, 10))
    assert s["outcome_counts"] == {"dropped": 2, "sim_error": 1, "success": 6, "timeout": 1}
    by = summarize_by(df, "method")
    assert list(by["method"]) == ["a", "b"]
    assert by["n"].sum() == 10 and by["k"].sum() == 6


def test_summarize_reads_csv_style_success_and_empty():
    df = pd.DataFrame({"outcome": ["success", "x"], "success": ["True", "False"]})
    assert summarize(df)["k"] == 1
    empty = summarize(pd.DataFrame({"outcome": [], "success": []}))
    assert empty["n"] == 0 and empty["success_rate"] is None and empty["outcome_counts"] == {}
