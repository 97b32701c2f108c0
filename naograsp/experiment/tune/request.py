"""What `naograsp tune` was asked (``TuneRequest``) and its checks without I/O
(``check_request``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from naograsp.experiment.config import ConfigError
from naograsp.experiment.studies import TASKS
from naograsp.experiment.tune.seeds import MAX_TUNING_SEEDS
from naograsp.experiment.tune.space import TUNE_STRATEGIES

TUNABLE_METHODS = ("mbt",)  # the methods with gain laws of eq. 5 and 7 per task
SECOND_OBJECTIVES = ("peak_joint_speed", "overshoot")
DB_NAME = "tune.db"  # the default storage: sqlite:///<out>/tune.db


@dataclass(frozen=True)
class TuneRequest:
    """What `naograsp tune` was asked (checked by ``check_request``)."""

    method: str = "mbt"
    task: str = "visibility"
    strategy: str = "adaptive"
    trials: int = 100
    seeds: int = 5
    storage: str | None = None  # None: sqlite:///<out>/tune.db
    study: str | None = None  # None: METHOD-TASK-STRATEGY-REALISM[-SECOND_OBJECTIVE]
    second_objective: str | None = None
    validation_seeds: int = 40

    def storage_url(self, out: Path) -> str:
        return self.storage or f"sqlite:///{Path(out).absolute() / DB_NAME}"

    def study_name(self, realism: str) -> str:
        if self.study:
            return self.study
        name = f"{self.method}-{self.task}-{self.strategy}-{realism}"
        return f"{name}-{self.second_objective}" if self.second_objective else name

    @property
    def objectives(self) -> list[str]:
        """The study's objectives, all minimised: the mean convergence time, then the second."""
        return ["mean_convergence_time_s"] + ([self.second_objective] if self.second_objective else [])  # fmt: skip


def check_request(req: TuneRequest) -> None:
    """The request's own values (no I/O); ConfigError naming the option."""
    if req.method not in TUNABLE_METHODS:
        raise ConfigError(
            f"--method: {req.method!r} has no tunable gain laws; tune takes: "
            f"{', '.join(TUNABLE_METHODS)}"
        )
    if req.task not in TASKS:
        raise ConfigError(f"--task: unknown {req.task!r}; choose from {', '.join(TASKS)}")
    if req.strategy not in TUNE_STRATEGIES:
        raise ConfigError(
            f"--strategy: unknown {req.strategy!r}; choose from {', '.join(TUNE_STRATEGIES)}"
        )
    if req.trials < 1:
        raise ConfigError(f"--trials: must be at least 1 (got {req.trials})")
    if not 1 <= req.seeds <= MAX_TUNING_SEEDS:
        raise ConfigError(f"--seeds: must be 1..{MAX_TUNING_SEEDS} (got {req.seeds})")
    if req.validation_seeds < 0:
        raise ConfigError(f"--validation-seeds: must be >= 0 (got {req.validation_seeds})")
    if req.second_objective not in (None, *SECOND_OBJECTIVES):
        raise ConfigError(
            f"--second-objective: unknown {req.second_objective!r}; choose from "
            f"{', '.join(SECOND_OBJECTIVES)}"
        )
