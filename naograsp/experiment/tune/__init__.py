"""`naograsp tune` (issue 20): the switching (eq. 5) or adaptive (eq. 7) gains of one mbt task of
paper 001 searched by Optuna for the shortest mean convergence time from Table I's start, under
the constraints that no run loses the cube, none loses the tracker's confirmation where the view
is clear, and the tuned task converges on every seed.

One concept per module:

* ``bounds`` — the task's scales and the rates' bounds, from Table I's start, the task's time
  limit and the robot's joint speed limits (``task_scale``);
* ``space`` — the Optuna parameters of eq. 5 or 7 (``search_space``) and, from a sampled point,
  the gain law, the ``[mbt.tasks.<task>]`` values and the run's config (``Problem``);
* ``seeds`` — the tuning seeds (common random numbers) and the validation's, disjoint;
* ``motion`` — the tuned task's peak joint speed and overshoot from a run's trace;
* ``evaluate`` — a candidate's runs (a campaign of ``run_tune_spec``) and its objective and
  constraints (``evaluate_runs``);
* ``request`` — what the command was asked (``TuneRequest``) and its checks;
* ``storage`` — Optuna's RDB storage, the study's identity and the check before a (re)run;
* ``study`` — the study (``run_tune``) and its best trial (``pick_best``);
* ``validate`` — the best gains against Table I's on fresh seeds, with bootstrap intervals.

The names below are the package's API (``naograsp.commands``, the CLI, the tests); the campaign
worker's entry point ``TUNE_FN = "naograsp.experiment.tune:run_tune_spec"`` is stored in the
candidate campaigns' manifests and resolves through this re-export.
"""

from naograsp.experiment.studies import TASKS
from naograsp.experiment.tune.bounds import (
    TaskScale,
    arm_levers,
    hand_speed_limit,
    head_speed_limit,
    mbt_config,
    task_scale,
    task_table,
)
from naograsp.experiment.tune.evaluate import (
    TUNE_FN,
    Evaluation,
    evaluate_runs,
    run_candidate,
    run_tune_spec,
)
from naograsp.experiment.tune.motion import (
    SPEED_SPAN_FRAMES,
    TASK_ERROR_COLUMNS,
    TASK_JOINTS,
    task_motion,
)
from naograsp.experiment.tune.request import (
    DB_NAME,
    SECOND_OBJECTIVES,
    TUNABLE_METHODS,
    TuneRequest,
    check_request,
)
from naograsp.experiment.tune.seeds import (
    MAX_TUNING_SEEDS,
    VALIDATION_CHILD0,
    tuning_seeds,
    validation_seeds,
)
from naograsp.experiment.tune.space import (
    TUNE_STRATEGIES,
    Param,
    Problem,
    base_config,
    physical_gains,
    physical_keys,
    search_space,
    space_record,
    task_values,
    tuned_config,
)
from naograsp.experiment.tune.storage import (
    GRACE_S,
    HEARTBEAT_S,
    check_study,
    fail_running,
    open_storage,
    study_attrs,
)
from naograsp.experiment.tune.study import (
    EvaluateFn,
    ProgressFn,
    TuneResult,
    n_complete,
    pick_best,
    run_tune,
)
from naograsp.experiment.tune.validate import (
    BOOTSTRAP_RESAMPLES,
    validate_best,
    validation_stats,
)

__all__ = [
    "BOOTSTRAP_RESAMPLES",
    "DB_NAME",
    "GRACE_S",
    "HEARTBEAT_S",
    "MAX_TUNING_SEEDS",
    "SECOND_OBJECTIVES",
    "SPEED_SPAN_FRAMES",
    "TASKS",
    "TASK_ERROR_COLUMNS",
    "TASK_JOINTS",
    "TUNABLE_METHODS",
    "TUNE_FN",
    "TUNE_STRATEGIES",
    "VALIDATION_CHILD0",
    "EvaluateFn",
    "Evaluation",
    "Param",
    "Problem",
    "ProgressFn",
    "TaskScale",
    "TuneRequest",
    "TuneResult",
    "arm_levers",
    "base_config",
    "check_request",
    "check_study",
    "evaluate_runs",
    "fail_running",
    "hand_speed_limit",
    "head_speed_limit",
    "mbt_config",
    "n_complete",
    "open_storage",
    "physical_gains",
    "physical_keys",
    "pick_best",
    "run_candidate",
    "run_tune",
    "run_tune_spec",
    "search_space",
    "space_record",
    "study_attrs",
    "task_motion",
    "task_scale",
    "task_table",
    "task_values",
    "tuned_config",
    "tuning_seeds",
    "validate_best",
    "validation_seeds",
    "validation_stats",
]
