"""Convergence time of a measured error trace (the quantity of Table II)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def convergence_time(
    times: Sequence[float] | np.ndarray,
    error_norms: Sequence[float] | np.ndarray,
    e_inf: float,
) -> float | None:
    """First sample time from which ``‖e‖ <= e_inf`` holds until the end of the trace.

    A dip below ``e_inf`` followed by a return above does not count: the later entry does.
    Returns None if the last sample is above ``e_inf`` (never settled) or the trace is empty.
    For a task with two criteria (e.g. metres and degrees), the time at which both hold is the
    max of the two convergence times.
    """
    t = np.asarray(times, dtype=float)
    n = np.asarray(error_norms, dtype=float)
    if t.shape != n.shape or t.ndim != 1:
        raise ValueError(
            f"times and error_norms must be 1-D of equal length, got {t.shape}, {n.shape}"
        )
    above = np.flatnonzero(~(n <= e_inf))  # NaN counts as not converged
    if above.size == 0:
        return float(t[0]) if t.size else None
    k = int(above[-1]) + 1
    return float(t[k]) if k < t.size else None
