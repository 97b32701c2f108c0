"""The validation of a tune: the best gains against Table I's on fresh seeds, paired
(``validate_best``), and its numbers with 95 % paired-bootstrap intervals (``validation_stats``)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from naograsp import campaign as camp
from naograsp.experiment.config import NaograspConfig
from naograsp.experiment.tune.evaluate import evaluate_runs, run_candidate
from naograsp.experiment.tune.request import TuneRequest
from naograsp.experiment.tune.seeds import tuning_seeds, validation_seeds
from naograsp.experiment.tune.space import Problem

BOOTSTRAP_RESAMPLES = 10_000  # paired percentile bootstrap of the validation's improvement


def validate_best(
    cfg: NaograspConfig,
    opts: camp.RunOptions,
    req: TuneRequest,
    best_values: dict[str, float],
    best_number: int,
) -> dict[str, Any]:
    """The best gains (``best_values``, the ``[mbt.tasks.<task>]`` values of trial
    ``best_number``) against Table I's on ``req.validation_seeds`` fresh seeds (the same for
    both: paired), each a campaign in ``opts.out/validation/``: ``trial-NNNNN`` (the best trial's
    number: a resume that finds another best validates it anew, one that keeps it reuses its
    runs) and ``table1``; the numbers (``validation_stats``)."""
    problem = Problem.of(cfg, req.task, req.strategy)
    seeds = validation_seeds(opts.seed, req.validation_seeds, tuning_seeds(opts.seed, req.seeds))
    o = opts.under("validation")
    with camp.worker_pool(opts.pool_workers):
        tuned = run_candidate(problem.config(best_values), o, seeds, req.task, f"trial-{best_number:05d}")  # fmt: skip
        table1 = run_candidate(problem.base, o, seeds, req.task, "table1")
    return validation_stats(tuned, table1, req.task, problem.scale.time_limit_s, opts.seed)


def _arm(df: pd.DataFrame, task: str, time_limit_s: float) -> dict[str, Any]:
    """One arm's figures (``validation_stats``)."""
    ev = evaluate_runs(df, task, time_limit_s, None)
    t = [time_limit_s if x is None else x for x in ev.per_seed["converge_time_s"]]
    coast = [x for x in ev.per_seed["longest_coast_s"] if x is not None]
    share = [x for x in ev.per_seed["confirmed_share"] if x is not None]
    return {
        "n": len(df),
        "mean_convergence_time_s": float(np.mean(t)),
        "median_convergence_time_s": float(np.median(t)),
        "n_converged": int(len(df) - ev.constraints["not_converged"]),
        "n_lost_target": int(ev.constraints["lost_target"]),
        "n_unconfirmed_clear_view": int(sum(
            (v or 0) > 0 for v in df.get("longest_coast_s_pregrasp", [0] * len(df)))),
        "n_success": int(df["success"].astype(bool).sum()),
        "longest_coast_s": max(coast) if coast else None,
        "confirmed_share_mean": float(np.mean(share)) if share else None,
        "confirmed_share_min": float(min(share)) if share else None,
        "times_s": t,
    }  # fmt: skip


def validation_stats(
    tuned: pd.DataFrame, table1: pd.DataFrame, task: str, time_limit_s: float, seed: int
) -> dict[str, Any]:
    """Per arm: mean convergence time (unconverged runs at the time limit, as the objective),
    runs converged, lost the cube (lost_target), lost the tracker's confirmation in clear view,
    the longest coast and the confirmed share; the improvement (Table I's mean minus the
    tuned's, s, and relative) with 95 % paired percentile-bootstrap intervals: the same seeds
    for both arms, resampled together (``BOOTSTRAP_RESAMPLES``, seeded by ``seed``; no normality
    assumed for convergence times, which are skewed by the slow runs)."""
    a = tuned.sort_values("seed").reset_index(drop=True)
    b = table1.sort_values("seed").reset_index(drop=True)
    if list(a["seed"]) != list(b["seed"]):
        raise ValueError("validation arms ran different seeds")
    arms = {"tuned": _arm(a, task, time_limit_s), "table1": _arm(b, task, time_limit_s)}
    ta, tb = np.array(arms["tuned"]["times_s"]), np.array(arms["table1"]["times_s"])
    d = tb - ta
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(d), size=(BOOTSTRAP_RESAMPLES, len(d)))
    boot_d = d[idx].mean(axis=1)
    boot_rel = 1.0 - ta[idx].mean(axis=1) / tb[idx].mean(axis=1)
    return {
        "task": task,
        "seeds": [int(s) for s in a["seed"]],
        "time_limit_s": time_limit_s,
        "tuned": arms["tuned"],
        "table1": arms["table1"],
        "improvement_s": float(d.mean()),
        "improvement_s_ci95": _ci95(boot_d),
        "improvement_rel": float(1.0 - ta.mean() / tb.mean()),
        "improvement_rel_ci95": _ci95(boot_rel),
        "ci_method": f"paired percentile bootstrap, {BOOTSTRAP_RESAMPLES} resamples of the seeds",
    }


def _ci95(boot: np.ndarray) -> list[float]:
    return [float(np.percentile(boot, 2.5)), float(np.percentile(boot, 97.5))]
