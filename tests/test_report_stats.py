"""Fisher's exact test and the improvement interval used by the computed report."""

import math

import numpy as np
import pytest

from naograsp.campaign.stats import compare_rates, fisher_exact, improvement_interval


def test_fisher_lady_tasting_tea():
    # Fisher's own example: margins 4/4/4/4, P(a) = C(4,a) C(4,4-a) / C(8,4) = (1,16,36,16,1)/70.
    # Observed a = 3 (p = 16/70); two-sided: every table no more likely: a = 0, 1, 3, 4.
    odds, p = fisher_exact([[3, 1], [1, 3]])
    assert p == pytest.approx((1 + 16 + 16 + 1) / 70)
    assert odds == pytest.approx(9.0)


def test_fisher_hand_computed_asymmetric_table():
    # [[1, 9], [11, 3]]: row1 = 10, col1 = 12, n = 24, a ranges over 0..10; P(a) =
    # C(12,a) C(12,10-a) / C(24,10). Observed P(1) = 12*66/1961256; the tables no more likely
    # are a = 0, 1 and (by symmetry of these margins, P(a) = P(10-a)) a = 9, 10.
    c = math.comb
    total = c(24, 10)
    expected = 2 * (c(12, 0) * c(12, 10) + c(12, 1) * c(12, 9)) / total
    assert expected == pytest.approx(0.0027594, abs=1e-6)  # the value quoted for this example
    assert fisher_exact([[1, 9], [11, 3]])[1] == pytest.approx(expected, rel=1e-12)


def test_fisher_matches_scipy_on_random_tables():
    scipy_stats = pytest.importorskip("scipy.stats")
    rng = np.random.default_rng(3)
    for _ in range(200):
        t = rng.integers(0, 30, size=(2, 2)).tolist()
        ours = fisher_exact(t)[1]
        ref = scipy_stats.fisher_exact(t)[1]
        assert ours == pytest.approx(ref, rel=1e-9, abs=1e-15), t


def test_fisher_degenerate_margins_and_bad_counts():
    assert fisher_exact([[0, 0], [3, 4]])[1] == 1.0
    assert fisher_exact([[5, 0], [7, 0]])[1] == 1.0
    with pytest.raises(ValueError):
        fisher_exact([[-1, 2], [3, 4]])


def test_compare_rates_against_paper_37_of_50():
    far = compare_rates(10, 50, 37, 50)
    near = compare_rates(36, 50, 37, 50)
    assert not far["compatible"] and far["p"] < 1e-6
    assert near["compatible"] and near["p"] == pytest.approx(1.0)


def test_improvement_interval_delta_method_hand_computed():
    # m = 15, s = 3, n = 36 -> se = 0.5; m0 = 30, s0 = 6, n0 = 36 -> se0 = 1.
    # r = 0.5, var = (0.5/30)^2 + (15*1/900)^2 = 2 (1/60)^2 -> sd = sqrt(2)/60.
    imp, lo, hi = improvement_interval(15, 3, 36, 30, 6, 36, z=2.0)
    sd = math.sqrt(2) / 60
    assert imp == pytest.approx(50.0)
    assert lo == pytest.approx(100 * (0.5 - 2 * sd))
    assert hi == pytest.approx(100 * (0.5 + 2 * sd))
    assert improvement_interval(1.0, 0.1, 1, 2.0, 0.1, 10) is None
