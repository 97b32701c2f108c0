"""McNemar's exact test against a hand-computed table, and the pairing of trials by cube."""

import pandas as pd
import pytest

from naograsp.campaign.stats import mcnemar_exact
from naograsp.experiment.compare_methods import ComparisonError, pair_trials, paired_counts

# (b, c, p): two-sided exact p = min(1, 2 * sum_{k <= min(b, c)} C(b + c, k) / 2^(b + c)),
# worked by hand from Pascal's triangle.
HAND = [
    (1, 9, 2 * (1 + 10) / 2**10),  # = 22/1024 = 0.021484375
    (9, 1, 0.021484375),  # symmetric in b and c
    (0, 5, 2 * 1 / 2**5),  # 0.0625: five discordant pairs all one way
    (0, 6, 2 * 1 / 2**6),  # 0.03125: the smallest n with p < 0.05 all one way
    (2, 10, 2 * (1 + 12 + 66) / 2**12),  # 158/4096 = 0.03857421875
    (3, 12, 2 * (1 + 15 + 105 + 455) / 2**15),  # 1152/32768 = 0.03515625
    (1, 4, 2 * (1 + 5) / 2**5),  # 0.375
    (0, 1, 1.0),  # 2 * 1/2 = 1
    (0, 0, 1.0),  # no discordant pair: no evidence either way
    (4, 4, 1.0),  # b = c: the doubled tail exceeds 1
    (7, 7, 1.0),
]


@pytest.mark.parametrize("b,c,p", HAND)
def test_mcnemar_exact_matches_the_hand_computed_table(b, c, p):
    assert mcnemar_exact(b, c) == pytest.approx(p, rel=1e-12, abs=0)


def test_mcnemar_known_value_and_bad_counts():
    assert mcnemar_exact(1, 9) == 0.021484375
    with pytest.raises(ValueError):
        mcnemar_exact(-1, 3)


def _trials(rows):
    return pd.DataFrame(
        rows, columns=["method", "cube_xy", "repeat", "seed", "success", "outcome"]
    ).assign(grasp_time_s=lambda d: [10.0 if s else None for s in d["success"]])


def test_pairing_by_cube_and_repeat_counts_the_discordant_pairs():
    # Two methods, two cubes, two repeats; rows in a shuffled order.
    A, B = "a", "b"
    rows = [
        (A, "[0.0, -0.1]", 0, 11, True, "success"),
        (B, "[0.05, 0.0]", 1, 22, False, "missed"),
        (A, "[0.05, 0.0]", 0, 21, True, "success"),
        (B, "[0.0, -0.1]", 0, 11, False, "unreachable"),
        (A, "[0.0, -0.1]", 1, 12, False, "missed"),
        (B, "[0.05, 0.0]", 0, 21, True, "success"),
        (A, "[0.05, 0.0]", 1, 22, True, "success"),
        (B, "[0.0, -0.1]", 1, 12, True, "success"),
    ]
    wide = pair_trials(_trials(rows), (A, B))
    assert len(wide) == 4 and sorted(wide["seed"]) == [11, 12, 21, 22]
    c = paired_counts(wide, A, B)
    # (cube, repeat): (1,0) a only; (1,1) b only; (2,0) both; (2,1) a only
    assert (c["both"], c["a_only"], c["b_only"], c["neither"]) == (1, 2, 1, 0)
    assert c["p"] == pytest.approx(2 * (1 + 3) / 2**3)  # b=2, c=1: min(1, 1.0) = 1.0
    assert c["n_both_timed"] == 1 and c["median_time_diff_s"] == 0.0


def test_pairing_refuses_other_seeds_and_missing_partners():
    base = [
        ("a", "[0.0, -0.1]", 0, 11, True, "success"),
        ("b", "[0.0, -0.1]", 0, 11, False, "missed"),
    ]
    with pytest.raises(ComparisonError, match="same seeds"):
        pair_trials(_trials([base[0], ("b", "[0.0, -0.1]", 0, 99, False, "missed")]), ("a", "b"))
    with pytest.raises(ComparisonError, match="same cubes"):
        pair_trials(_trials([*base, ("a", "[0.05, 0.0]", 0, 21, True, "success")]), ("a", "b"))
    with pytest.raises(ComparisonError, match="no trials of method 'c'"):
        pair_trials(_trials(base), ("a", "b", "c"))
