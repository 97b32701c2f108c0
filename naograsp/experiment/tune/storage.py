"""The study's Optuna RDB storage: opening it (``open_storage``), what a study is
(``study_attrs``, stored in its user_attrs) and the check before anything runs that a study of
the name either does not exist or is the same (``check_study``); the trials of a killed run
(``fail_running``)."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

from naograsp import campaign as camp
from naograsp.experiment.config import ConfigError, NaograspConfig
from naograsp.experiment.tune.request import DB_NAME, TuneRequest, check_request
from naograsp.experiment.tune.seeds import tuning_seeds
from naograsp.experiment.tune.space import Problem, space_record

# Heartbeats of running trials (Optuna RDBStorage): a trial of a killed process is marked FAIL
# once its heartbeat is older than the grace period (the next optimize() anywhere on the study
# does it), so that a resume loses at most the trials that were running. 10 s between beats:
# the database sees one write per running trial per 10 s; 30 s: three missed beats.
HEARTBEAT_S = 10
GRACE_S = 30
# What a resumed study must have in common with the command (user_attrs), in the order checked.
STUDY_IDENTITY = ("search_space", "objectives", "tuning_seeds", "task", "strategy", "realism")


def study_attrs(problem: Problem, req: TuneRequest, seed: int) -> dict[str, Any]:
    """What a study is (stored in its user_attrs; a resume must match it)."""
    return {
        "method": req.method,
        "task": req.task,
        "strategy": req.strategy,
        "realism": problem.base.trial.realism,
        "search_space": space_record(problem.space),
        "objectives": req.objectives,
        "tuning_seeds": tuning_seeds(seed, req.seeds),
    }


def _mismatch(stored: dict[str, Any], wanted: dict[str, Any]) -> str | None:
    return next((k for k in STUDY_IDENTITY if stored.get(k) != wanted[k]), None)


def open_storage(url: str, heartbeat: bool = True) -> Any:
    """Optuna's RDB storage at ``url``; ConfigError if it cannot be opened."""
    import optuna

    kw = {"heartbeat_interval": HEARTBEAT_S, "grace_period": GRACE_S} if heartbeat else {}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)  # heartbeats
            return optuna.storages.RDBStorage(url, **kw)
    except Exception as e:  # sqlalchemy's and the drivers' errors, a bad URL
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise ConfigError(f"--storage: cannot open {url}: {type(e).__name__}: {msg}") from None


def check_study(cfg: NaograspConfig, opts: camp.RunOptions, req: TuneRequest) -> None:
    """Before anything runs: the storage opens, and a study of this name either does not exist
    (without ``opts.resume``) or is the same study (``STUDY_IDENTITY``). Writes nothing for the
    default storage when its file does not exist yet."""
    check_request(req)
    problem = Problem.of(cfg, req.task, req.strategy)
    wanted = study_attrs(problem, req, opts.seed)
    if req.storage is None and not (Path(opts.out) / DB_NAME).exists():
        return
    import optuna

    url = req.storage_url(opts.out)
    storage = open_storage(url, heartbeat=False)
    name = req.study_name(problem.base.trial.realism)
    try:
        names = {s.study_name: s for s in optuna.study.get_all_study_summaries(storage)}
    except Exception as e:
        raise ConfigError(f"--storage: cannot read {url}: {e}") from None
    if name not in names:
        return
    if not opts.resume:
        raise ConfigError(
            f"--study: {name!r} already exists in {url}; pass --resume to "
            "continue it, or --study NAME for a new study"
        )
    if not names[name].user_attrs:  # created, then killed before its attributes were set
        return
    bad = _mismatch(names[name].user_attrs, wanted)
    if bad:
        raise ConfigError(
            f"--study: {name!r} in {url} has another {bad.replace('_', ' ')} "
            "than this command's; use --study NAME for a new study"
        )


def fail_running(study: Any) -> list[int]:
    """Mark the study's RUNNING trials FAIL (their process is gone); their numbers."""
    from optuna.trial import TrialState

    stale = study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
    for t in stale:
        study._storage.set_trial_state_values(t._trial_id, state=TrialState.FAIL)
    return [t.number for t in stale]


def n_trials(storage: Any, name: str) -> int:
    """The trials of study ``name`` in ``storage``, in any state (0: no such study)."""
    import optuna

    try:
        return len(optuna.load_study(study_name=name, storage=storage).trials)
    except KeyError:
        return 0
