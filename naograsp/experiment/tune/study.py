"""The study (``run_tune``): Optuna's TPE sampler with constraints, one trial after another until
the requested number are complete, each candidate's seeds through the campaign engine; and its
best trial (``pick_best``)."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from naograsp import campaign as camp
from naograsp.campaign import store
from naograsp.experiment.config import ConfigError, NaograspConfig
from naograsp.experiment.tune.evaluate import Evaluation, evaluate_runs, run_candidate
from naograsp.experiment.tune.request import DB_NAME, TuneRequest
from naograsp.experiment.tune.space import Problem, physical_keys
from naograsp.experiment.tune.storage import (
    check_study,
    fail_running,
    n_trials,
    open_storage,
    study_attrs,
)

EvaluateFn = Callable[[NaograspConfig, Sequence[int], int], Evaluation]
ProgressFn = Callable[[int, int, float | None], None]


@dataclass
class TuneResult:
    study: Any
    best: Any  # optuna FrozenTrial
    feasible: bool
    summary: dict[str, Any]


def run_tune(
    cfg: NaograspConfig,
    opts: camp.RunOptions,
    req: TuneRequest,
    evaluate: EvaluateFn | None = None,
    progress: ProgressFn | None = None,
) -> TuneResult:
    """The study: until ``req.trials`` trials are COMPLETE in it (``--resume``: counting those
    already there), one Optuna trial after another, each candidate's seeds through the campaign
    engine (``run_candidate`` into ``opts.out/runs/trial-NNNNN``). ``evaluate`` (tests, notebooks)
    replaces the simulated runs: ``evaluate(config, seeds, trial_number) -> Evaluation``.
    ``progress(n_complete, n_target, best)`` after each trial. Runs ``check_study`` first."""
    import optuna

    check_study(cfg, opts, req)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    problem = Problem.of(cfg, req.task, req.strategy)
    attrs = study_attrs(problem, req, opts.seed)
    Path(opts.out).mkdir(parents=True, exist_ok=True)
    study, n_before = _open_study(req, opts, problem.base.trial.realism, attrs)

    def simulated(c: NaograspConfig, s: Sequence[int], number: int) -> Evaluation:
        df = run_candidate(c, opts.under("runs"), s, req.task, f"trial-{number:05d}")
        return evaluate_runs(df, req.task, problem.scale.time_limit_s, req.second_objective)

    objective = _objective(problem, req, attrs["tuning_seeds"], evaluate or simulated)
    t0 = time.perf_counter()
    # One tune per output directory (the campaign engine's flock, dropped by the kernel when its
    # holder dies). With the default storage, DIR/tune.db, nobody else runs this study, so its
    # RUNNING trials are those of a killed run: FAIL now (a shared --storage waits for their
    # heartbeats to go stale instead, storage.GRACE_S).
    with store.campaign_lock(opts.out, quiet=True), camp.worker_pool(opts.pool_workers):
        if req.storage is None:
            fail_running(study)
        while (n := n_complete(study)) < req.trials:
            if progress:
                progress(n, req.trials, _best_value(study))
            study.optimize(objective, n_trials=1, catch=())
    if progress:
        progress(n_complete(study), req.trials, _best_value(study))
    best, feasible = pick_best(study)
    summary = {
        "study": study.study_name,
        "storage": req.storage_url(opts.out) if req.storage else f"sqlite:///{DB_NAME} in out",
        "method": req.method,
        "task": req.task,
        "strategy": req.strategy,
        "realism": problem.base.trial.realism,
        "n_complete": n_complete(study),
        "n_trials_in_study": len(study.trials),
        "n_run_now": len(study.trials) - n_before,
        "tuning_seeds": attrs["tuning_seeds"],
        **_best_summary(problem, best, feasible),
        "search_space": attrs["search_space"],
        "task_scale": dataclasses.asdict(problem.scale),
        "elapsed_wall_s": time.perf_counter() - t0,
    }
    return TuneResult(study, best, feasible, summary)


def _open_study(
    req: TuneRequest, opts: camp.RunOptions, realism: str, attrs: dict[str, Any]
) -> tuple[Any, int]:
    """The request's study in its storage, created with ``attrs`` as its user_attrs or loaded,
    and the number of trials it had. A fresh study's sampler is seeded by ``opts.seed``, a
    resumed one's by (``opts.seed``, its trials so far), so that its random start-up points are
    not the first run's again."""
    import optuna

    storage = open_storage(req.storage_url(opts.out))
    name = req.study_name(realism)
    n_before = n_trials(storage, name)
    sampler_seed = int(np.random.SeedSequence([opts.seed, n_before]).generate_state(1)[0])
    study = optuna.create_study(
        storage=storage, study_name=name, sampler=optuna.samplers.TPESampler(seed=sampler_seed),
        directions=["minimize"] * len(attrs["objectives"]), load_if_exists=True,
    )  # fmt: skip
    if not study.user_attrs:
        for k, v in attrs.items():
            study.set_user_attr(k, v)
    return study, n_before


def _objective(
    problem: Problem, req: TuneRequest, seeds: Sequence[int], evaluate: EvaluateFn
) -> Callable[[Any], float | tuple[float, float]]:
    """Optuna's objective: sample the point, record the law's gains (user_attrs), evaluate the
    tuned config on ``seeds``, record the constraints (> 0 violated) and the per-seed figures."""

    def objective(trial: Any) -> float | tuple[float, float]:
        raw = {p.name: trial.suggest_float(p.name, p.low, p.high, log=p.log) for p in problem.space}
        gains = problem.gains(raw)
        for k, v in gains.items():
            trial.set_user_attr(k, v)
        ev = evaluate(problem.config(problem.values(gains)), seeds, trial.number)
        for k, v in ev.constraints.items():
            trial.set_constraint(k, v)
        trial.set_user_attr("per_seed", ev.per_seed)
        if req.second_objective:
            return ev.objective, ev.second
        return ev.objective

    return objective


def _best_summary(problem: Problem, best: Any, feasible: bool) -> dict[str, Any]:
    return {
        "best_trial": best.number,
        "best_value": best.values[0],
        "best_values": list(best.values),
        "best_feasible": feasible,
        "best_constraints": dict(best.constraints),
        "best_params": dict(best.params),
        "best_gains": {k: best.user_attrs[k] for k in physical_keys(problem.strategy)},
        "best_task_values": problem.values(best.user_attrs),
        "table1_task": dict(problem.table),
    }


def n_complete(study: Any) -> int:
    from optuna.trial import TrialState

    return len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))


def _violation(t: Any) -> float:
    return sum(max(0.0, v) for v in t.constraints.values())


def _best_value(study: Any) -> float | None:
    best, _ = pick_best(study, quiet=True)
    return None if best is None else best.values[0]


def pick_best(study: Any, quiet: bool = False) -> tuple[Any, bool]:
    """(the best trial, whether it is feasible): the feasible trial of least mean convergence
    time (with two objectives: of the feasible Pareto front, the fastest); with no feasible
    trial, the least violating (then fastest) one."""
    from optuna.trial import TrialState

    done = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    if not done:
        if quiet:
            return None, False
        raise ConfigError("the study has no complete trial")
    feasible = [t for t in done if _violation(t) <= 0]
    if feasible:
        return min(feasible, key=lambda t: (t.values[0], t.number)), True
    return min(done, key=lambda t: (_violation(t), t.values[0], t.number)), False
