"""A candidate's runs and their evaluation: the runs of one candidate on the tuning seeds, a
campaign (``run_candidate``, each run ``run_tune_spec``), and from its trials table the objective
and the constraints (``evaluate_runs``)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from naograsp import campaign as camp
from naograsp.experiment.config import TRIAL_PARAMS, NaograspConfig, trial_settings, with_trial
from naograsp.experiment.studies import MBT_TIMEOUT_WALL_S, TASKS
from naograsp.experiment.trial import run_trial
from naograsp.experiment.tune.motion import task_motion

# The campaign worker's entry point, stored in every candidate campaign's manifest: keep it
# resolvable (the package re-exports ``run_tune_spec``).
TUNE_FN = "naograsp.experiment.tune:run_tune_spec"


def run_tune_spec(spec: camp.TrialSpec) -> dict[str, Any]:
    """Campaign worker entry point of the tune's runs: the trial of ``studies.run_trial_spec``
    plus, from its trace, the tuned task's peak joint speed and overshoot (``task_motion``)."""
    cfg = NaograspConfig.model_validate(spec.config)
    cfg = with_trial(cfg, **{k: v for k, v in spec.params.items() if k in TRIAL_PARAMS})
    out = run_trial(trial_settings(cfg), keep_frames=False)
    rec = dict(out.record)
    rec.pop("traceback", None)
    task = spec.params.get("tune_task")
    if task in TASKS:
        rec.update(task_motion(out.trace.rows, task))
    return rec


def run_candidate(
    cfg: NaograspConfig, opts: camp.RunOptions, seeds: Sequence[int], task: str, name: str
) -> pd.DataFrame:
    """The runs of one candidate (``cfg``) on ``seeds``: a campaign into ``opts.out / name``
    (resumable, quiet: the tune's own bar shows progress)."""
    specs = camp.make_specs(
        name,
        cfg.model_dump(mode="json"),
        [{"seed": int(s), "tune_task": task} for s in seeds],
    )
    o = dataclasses.replace(opts.under(name), resume=True, quiet=True)
    manifest = {"study": "tune", "config": cfg.model_dump(mode="json"), "task": task}
    return o.run(specs, TUNE_FN, manifest=manifest, timeout_wall_s=MBT_TIMEOUT_WALL_S)


@dataclass(frozen=True)
class Evaluation:
    """One candidate on the tuning seeds: the objective(s), the constraint values (> 0
    violated, Optuna's ``constraints_func`` convention) and the per-seed figures."""

    objective: float
    constraints: dict[str, float]
    second: float | None = None
    per_seed: dict[str, list[Any]] = field(default_factory=dict)


def evaluate_runs(
    df: pd.DataFrame, task: str, time_limit_s: float, second: str | None
) -> Evaluation:
    """An ``Evaluation`` from a campaign's trials table (one row per seed).

    * objective: the mean over the seeds of the task's convergence time, a seed whose task did
      not converge counted at the task's time limit (so that the sampler still learns);
    * constraints: ``lost_target`` — runs ending lost_target (the tracker without a confirmed
      pose past the phase's coasting bound, or none at the start: the trial lost the cube);
      ``unconfirmed_clear_view_s`` — the sum over the runs of the longest stretch without a
      confirmed pose in the pre-grasp phase, where the hand hides at most 15 % of the cube's
      edges and Table I's runs were confirmed on every frame (configs/mbt.toml,
      max_coast_pregrasp_s): any such stretch is the tracker losing its confirmation, not the
      hand hiding the cube; in the grasp and hold phases the hand does hide it, and coasting
      within the configured bounds is the method's design (beyond them: lost_target);
      ``not_converged`` — runs whose tuned task did not converge ("every seed succeeds" is read
      as the tuned task converging: a later task's failure is not the tuned gains' doing);
      ``sim_errors`` — runs that crashed.
    * second: the mean over the seeds of ``tune_peak_joint_speed`` or ``tune_overshoot``."""

    def column(name: str) -> list[float | None]:
        return [_num(v) for v in df.get(name, [None] * len(df))]

    times = column(f"converge_time_s.{task}")
    counted = [time_limit_s if t is None else t for t in times]
    outcome = list(df["outcome"])
    coast = [v or 0.0 for v in column("longest_coast_s_pregrasp")]
    constraints = {
        "lost_target": float(sum(o == "lost_target" for o in outcome)),
        "unconfirmed_clear_view_s": float(sum(coast)),
        "not_converged": float(sum(t is None for t in times)),
        "sim_errors": float(sum(o in ("sim_error", "timeout") and t is None for o, t in zip(outcome, times, strict=True))),
    }  # fmt: skip
    sec = None
    if second is not None:
        vals = [v for v in column(f"tune_{second}") if v is not None]
        sec = float(np.mean(vals)) if vals else float("inf")
    per_seed = {
        "seed": [int(s) for s in df["seed"]],
        "converge_time_s": times,
        "outcome": outcome,
        "longest_coast_s": column("longest_coast_s"),
        "confirmed_share": column("confirmed_share"),
    }
    return Evaluation(float(np.mean(counted)), constraints, sec, per_seed)


def _num(v: Any) -> float | None:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None
