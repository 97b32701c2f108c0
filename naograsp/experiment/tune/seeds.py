"""The tune's seeds. Common random numbers: every Optuna trial runs the same tuning seeds
(``tuning_seeds``), so that candidates are compared on the same draws of the robot's errors; the
validation's seeds are other children of the same ``SeedSequence`` (``validation_seeds``),
disjoint by construction and checked."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from naograsp.campaign.sampling import trial_seeds

# The validation's seeds are children from this index on of the tuning seeds' SeedSequence
# (the tuning seeds are children 0..n-1): disjoint for up to this many tuning seeds.
VALIDATION_CHILD0 = 10_000
MAX_TUNING_SEEDS = VALIDATION_CHILD0


def tuning_seeds(seed: int, n: int) -> list[int]:
    """The seeds every Optuna trial runs (common random numbers)."""
    return trial_seeds(seed, n)


def validation_seeds(seed: int, n: int, avoid: Sequence[int]) -> list[int]:
    """``n`` seeds from children ``VALIDATION_CHILD0...`` of ``SeedSequence(seed)``, none of
    ``avoid`` (the tuning seeds; 32-bit values may coincide: such a child is skipped)."""
    avoid_set, out, k = set(avoid), [], 0
    while len(out) < n:
        ss = np.random.SeedSequence(seed).spawn(VALIDATION_CHILD0 + n + k)[VALIDATION_CHILD0:]
        out = [int(s.generate_state(1)[0]) for s in ss]
        out = [s for s in dict.fromkeys(out) if s not in avoid_set][:n]
        k += 1
    return out
