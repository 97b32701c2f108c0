"""`naograsp tune` (issue 20): the switching (eq. 5) or adaptive (eq. 7) gains of one mbt task of
paper 001 searched by Optuna for the shortest mean convergence time from Table I's start, under
the constraints that no run loses the cube, none loses the tracker's confirmation where the view
is clear, and the tuned task converges on every seed.

What a candidate is (``search_space``):

* switching, eq. 5: ``lam0`` (log), ``lam1`` through ``lam1_share`` in [0, 1] —
  ``log lam1 = log lam0 + share (log lam1_max - log lam0)`` — and ``e_lim`` (log). The share keeps
  eq. 5's ``lam1 >= lam0`` on every sample (a constraint would spend whole simulated trials on
  points the law refuses), and is log-uniform in ``lam1`` between ``lam0`` and its bound.
* adaptive, eq. 7 in ViSP's terms (``AdaptiveGain.from_visp``): ``gain_at_inf`` = λ(∞) (log),
  ``gain_at_zero`` = λ(0) through ``gain_at_zero_share`` (the same device: λ(0) >= λ(∞)), and
  ``slope_at_zero`` = λ'(0) (log).

The bounds (``task_scale``; every one with its reason, stored in the study's user_attrs):

* rate_min = ln(e0/e_inf) / T, T the task's time limit: a law slower than it everywhere cannot
  converge in time; the far-field rate (λ0, λ(∞)) stays above it (a slower far field only adds
  to the time minimised).
* rate_max = 1/dt (dt the 20 Hz control period): ``e_{k+1} = (1 - λ dt) e_k`` is monotone for
  λ dt <= 1 (``control.gains``): the near-goal rates (λ1, λ(0)).
* rate_far_max = min(rate_max, v_max/e0): the far-field rate applied at e0 must not ask for more
  than the joints can give at the start — the head's slowest joint limit for the image error
  (a camera rotation ω moves a normalised image point by (1 + x²) ω >= ω), the hand's largest
  possible speed for the arm tasks (the sum over the right arm's joints of joint speed limit x
  the longest lever arm from that joint to the hand, from the official lengths).
* e_lim in [e_inf, e0] (eq. 6's domain); λ'(0) in [rate_min/e0, rate_max/e_inf]: the error scale
  1/b over which the gain rises between e_inf and e0.

Seeds: common random numbers — every Optuna trial runs the same tuning seeds (``tuning_seeds``),
so that candidates are compared on the same draws of the robot's errors; the validation's seeds
are other children of the same ``SeedSequence`` (``validation_seeds``), disjoint by construction
and checked.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from naograsp import campaign as camp
from naograsp.campaign import store
from naograsp.campaign.sampling import trial_seeds
from naograsp.campaign.store import write_json_atomic
from naograsp.experiment.config import (
    TRIAL_PARAMS,
    ConfigError,
    NaograspConfig,
    trial_settings,
    validate_semantics,
    with_trial,
)
from naograsp.experiment.studies import MBT_TIMEOUT_WALL_S, TASKS, compare_gains_config
from naograsp.experiment.trial import run_trial

TUNABLE_METHODS = ("mbt",)  # the methods with gain laws of eq. 5 and 7 per task
TUNE_STRATEGIES = ("switching", "adaptive")  # eq. 4 has one rate: nothing to shape
SECOND_OBJECTIVES = ("peak_joint_speed", "overshoot")
TUNE_FN = "naograsp.experiment.tune:run_tune_spec"
DB_NAME = "tune.db"
# The validation's seeds are children from this index on of the tuning seeds' SeedSequence
# (the tuning seeds are children 0..n-1): disjoint for up to this many tuning seeds.
VALIDATION_CHILD0 = 10_000
MAX_TUNING_SEEDS = VALIDATION_CHILD0
# Heartbeats of running trials (Optuna RDBStorage): a trial of a killed process is marked FAIL
# once its heartbeat is older than the grace period (the next optimize() anywhere on the study
# does it), so that a resume loses at most the trials that were running. 10 s between beats:
# the database sees one write per running trial per 10 s; 30 s: three missed beats.
HEARTBEAT_S = 10
GRACE_S = 30
BOOTSTRAP_RESAMPLES = 10_000  # paired percentile bootstrap of the validation's improvement

# Official lengths of the right arm (docs/nao-facts.md "Official lengths", m): the longest
# lever arm from each joint's axis to the hand's grasp point is at most the sum of the segments
# beyond it.
UPPER_ARM_M = 0.105
LOWER_ARM_M = 0.05595
HAND_OFFSET_X_M = 0.05775
ARM_LEVER_M = {
    "RShoulderPitch": UPPER_ARM_M + LOWER_ARM_M + HAND_OFFSET_X_M,
    "RShoulderRoll": UPPER_ARM_M + LOWER_ARM_M + HAND_OFFSET_X_M,
    "RElbowYaw": LOWER_ARM_M + HAND_OFFSET_X_M,
    "RElbowRoll": LOWER_ARM_M + HAND_OFFSET_X_M,
    "RWristYaw": HAND_OFFSET_X_M,
}
HEAD_JOINTS = ("HeadYaw", "HeadPitch")
# The peak joint speed is measured over 5 frames (0.25 s): from one frame to the next the
# encoders' 0.1 deg noise and 12-bit steps (configs/realism.toml, `paper`) alone make up to
# 0.15 rad/s of a head at rest (measured on the default adaptive trial's trace); over 5 frames
# that is ~0.01 rad/s, while a task converging in 0.25 s still shows most of its speed.
SPEED_SPAN_FRAMES = 5
# The trace's columns of each task: its error components (translation only for the arm) and
# the joints it moves.
TASK_ERROR_COLUMNS = {
    "visibility": ("vis_ex", "vis_ey"),
    "pregrasp": ("pre_ex", "pre_ey", "pre_ez"),
    "grasp": ("grasp_ex", "grasp_ey", "grasp_ez"),
}
TASK_JOINTS = {
    "visibility": HEAD_JOINTS,
    "pregrasp": tuple(ARM_LEVER_M),
    "grasp": tuple(ARM_LEVER_M),
}


# ------------------------------------------------------------------------------ search space


@dataclass(frozen=True)
class Param:
    """One Optuna parameter: its name, bounds, scale and why those bounds."""

    name: str
    low: float
    high: float
    log: bool
    reason: str

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class TaskScale:
    """A task's scales from Table I's start and the robot (module doc): e0, e_inf, the time
    limit T and the rate bounds."""

    task: str
    e0: float
    e_inf: float
    time_limit_s: float
    rate_min: float
    rate_far_max: float
    rate_max: float
    reasons: dict[str, str] = field(default_factory=dict)


def control_period_s() -> float:
    from naograsp.robot.interface import CONTROL_PERIOD_S

    return float(CONTROL_PERIOD_S)


def task_table(cfg: NaograspConfig, task: str) -> dict[str, Any]:
    """``[tasks.<task>]`` of the run's mbt config (configs/mbt.toml under the user's [mbt])."""
    from naograsp.methods.mbt.config import MbtConfig

    merged = MbtConfig.from_dict(cfg.mbt)
    attr = {"visibility": "visibility", "pregrasp": "pregrasp", "grasp": "grasp_task"}[task]
    return dataclasses.asdict(getattr(merged, attr))


def _servo(cfg: NaograspConfig) -> Any:
    from naograsp.methods.mbt.config import MbtConfig

    return MbtConfig.from_dict(cfg.mbt)


def head_speed_limit() -> float:
    """The slower head joint's speed limit (rad/s, the robot interface's published maxima)."""
    from naograsp.robot.nao_model import max_velocities

    v = max_velocities()
    return min(v[j] for j in HEAD_JOINTS)


def hand_speed_limit() -> float:
    """An upper bound of the hand's speed (m/s): every right-arm joint at its speed limit, each
    with its longest lever arm (``ARM_LEVER_M``)."""
    from naograsp.robot.nao_model import max_velocities

    v = max_velocities()
    return sum(v[j] * r for j, r in ARM_LEVER_M.items())


def task_scale(cfg: NaograspConfig, task: str) -> TaskScale:
    """The bounds' ingredients for ``task`` (``cfg``: a ``compare_gains_config``)."""
    if task not in TASKS:
        raise ConfigError(f"--task: unknown {task!r}; choose from {', '.join(TASKS)}")
    table, mbt = task_table(cfg, task), _servo(cfg)
    dt = control_period_s()
    if task == "visibility":
        e0, e_inf = table["e0"], table["e_inf"]
        limit = mbt.servo.visibility_wait_max_s
        why_t = "servo.visibility_wait_max_s: the run waits no longer for the head"
        v, why_v = head_speed_limit(), "the slower head joint's speed limit (rad/s) / e0"
    else:
        e_inf = table["e_inf_m"]
        # Table I's start: the pre-grasp from the arm start (e0_m), the grasp from the
        # pre-grasp pose, pregrasp_height_m above the grasp pose (configs/paper001.toml).
        e0 = table["e0_m"] if task == "pregrasp" else mbt.grasp.pregrasp_height_m
        limit = mbt.servo.arm_phase_timeout_s
        why_t = "servo.arm_phase_timeout_s: an arm phase not converged by then is unreachable"
        v, why_v = hand_speed_limit(), "the hand's largest speed (m/s) / e0"
    rate_min = math.log(e0 / e_inf) / limit
    rate_max = 1.0 / dt
    far = min(rate_max, v / e0)
    reasons = {
        "e0": f"{e0:g}: Table I's initial error of the task (configs/mbt.toml, paper001.toml)",
        "rate_min": f"ln(e0/e_inf)/T = {rate_min:.4g} 1/s, T = {limit:g} s ({why_t})",
        "rate_max": f"1/dt = {rate_max:g} 1/s: the 20 Hz Euler step is monotone for λ dt <= 1",
        "rate_far_max": f"min(1/dt, {why_v}) = {far:.4g} 1/s",
    }
    return TaskScale(task, e0, e_inf, limit, rate_min, far, rate_max, reasons)


def search_space(cfg: NaograspConfig, task: str, strategy: str) -> tuple[Param, ...]:
    """The Optuna parameters of ``strategy`` on ``task`` (module doc)."""
    if strategy not in TUNE_STRATEGIES:
        raise ConfigError(
            f"--strategy: unknown {strategy!r}; choose from {', '.join(TUNE_STRATEGIES)} "
            "(eq. 4 has a single rate)"
        )
    s = task_scale(cfg, task)
    r = s.reasons
    share = "log-position of the near-goal rate between the far-field rate and 1/dt"
    if strategy == "switching":
        return (
            Param("lam0", s.rate_min, s.rate_far_max, True, f"[{r['rate_min']}, {r['rate_far_max']}]"),
            Param("lam1_share", 0.0, 1.0, False, f"lam1: {share} (eq. 5: lam1 >= lam0)"),
            Param("e_lim", s.e_inf, s.e0, True, "[e_inf, e0]: eq. 6's domain"),
        )  # fmt: skip
    return (
        Param("gain_at_inf", s.rate_min, s.rate_far_max, True, f"λ(∞): [{r['rate_min']}, {r['rate_far_max']}]"),
        Param("gain_at_zero_share", 0.0, 1.0, False, f"λ(0): {share} (λ(0) >= λ(∞))"),
        Param(
            "slope_at_zero", s.rate_min / s.e0, s.rate_max / s.e_inf, True,
            "λ'(0) = a b: [rate_min/e0, (1/dt)/e_inf], the gain rises over an error scale "
            "1/b between e_inf and e0",
        ),
    )  # fmt: skip


def space_record(space: Sequence[Param]) -> list[dict[str, Any]]:
    return [p.as_dict() for p in space]


def _share(low: float, high: float, u: float) -> float:
    """``exp(log low + u (log high - log low))``: u in [0, 1] -> [low, high], log-uniform."""
    if high <= low:
        return low
    return float(math.exp(math.log(low) + u * (math.log(high) - math.log(low))))


def physical_gains(cfg: NaograspConfig, task: str, strategy: str, raw: dict[str, float]):
    """The gain law's own parameters from a sampled point: switching ``lam0, lam1, e_lim``;
    adaptive ViSP's ``gain_at_zero, gain_at_inf, slope_at_zero`` and eq. 7's ``lam0, a, b``
    (``AdaptiveGain.from_visp``)."""
    from naograsp.control.gains import AdaptiveGain

    s = task_scale(cfg, task)
    if strategy == "switching":
        lam0 = float(raw["lam0"])
        return {
            "lam0": lam0,
            "lam1": _share(lam0, s.rate_max, raw["lam1_share"]),
            "e_lim": float(raw["e_lim"]),
        }
    inf = float(raw["gain_at_inf"])
    zero = _share(inf, s.rate_max, raw["gain_at_zero_share"])
    g = AdaptiveGain.from_visp(zero, inf, float(raw["slope_at_zero"]))
    return {
        "gain_at_zero": zero,
        "gain_at_inf": inf,
        "slope_at_zero": float(raw["slope_at_zero"]),
        "lam0": g.lam0,
        "a": g.a,
        "b": g.b,
    }


def task_values(task: str, strategy: str, gains: dict[str, float], table: dict[str, Any]):
    """The ``[mbt.tasks.<task>]`` keys (configs/mbt.toml's) a tuned law sets. ``lam0`` is shared
    by eqs. 5 and 7 there; with a tuned adaptive λ(∞) above Table I's ``lam1`` the switching law
    would be refused (eq. 5: lam1 >= lam0), so ``lam1`` is raised to it (the switching law is not
    the one tuned; the file says so)."""
    if strategy == "switching":
        e_lim_key = "e_lim" if task == "visibility" else "e_lim_m"
        return {"lam0": gains["lam0"], "lam1": gains["lam1"], e_lim_key: gains["e_lim"]}
    out = {"lam0": gains["lam0"], "adaptive_a": gains["a"], "adaptive_b": gains["b"]}
    if table["lam1"] < gains["lam0"]:
        out["lam1"] = gains["lam0"]
    return out


def tuned_config(base: NaograspConfig, task: str, values: dict[str, float]) -> NaograspConfig:
    """``base`` with ``values`` in its ``[mbt.tasks.<task>]``, validated like a file's."""
    mbt = {**base.mbt}
    tasks = {k: dict(v) for k, v in dict(mbt.get("tasks", {})).items()}
    tasks[task] = {**tasks.get(task, {}), **{k: float(v) for k, v in values.items()}}
    mbt["tasks"] = tasks
    out = base.model_copy(update={"mbt": mbt})
    validate_semantics(out)
    return out


def base_config(cfg: NaograspConfig, strategy: str) -> NaograspConfig:
    """Table I's start (``compare_gains_config``) with the tuned law as the trial's gain."""
    return with_trial(compare_gains_config(cfg), gain=strategy)


# ------------------------------------------------------------------------------ seeds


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


# ------------------------------------------------------------------------------ one trial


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


def task_motion(rows: Sequence[dict[str, Any]], task: str) -> dict[str, float | None]:
    """From a run's trace: ``tune_peak_joint_speed`` (rad/s), the largest encoder-measured speed
    of the task's joints while the task runs (differences over ``SPEED_SPAN_FRAMES``), and
    ``tune_overshoot``, how far the task's error went past the goal along its initial direction,
    as a fraction of its initial norm (0: never past)."""
    cols, joints = TASK_ERROR_COLUMNS[task], [f"q_{j}" for j in TASK_JOINTS[task]]

    def has(r: dict[str, Any]) -> bool:
        return all(_finite(r.get(c)) for c in cols)

    rs = [r for r in rows if has(r) and all(_finite(r.get(j)) for j in joints)]
    if len(rs) < 2:
        return {"tune_peak_joint_speed": None, "tune_overshoot": None}
    t = np.array([float(r["t"]) for r in rs])
    q = np.array([[float(r[j]) for j in joints] for r in rs])
    e = np.array([[float(r[c]) for c in cols] for r in rs])
    k = min(SPEED_SPAN_FRAMES, len(t) - 1)
    dt = t[k:] - t[:-k]
    ok = dt > 0
    speed = np.abs(q[k:] - q[:-k])[ok] / dt[ok, None]
    n0 = float(np.linalg.norm(e[0]))
    over = float(max(0.0, float(np.max(-(e @ (e[0] / n0))))) / n0) if n0 > 0 else 0.0
    return {
        "tune_peak_joint_speed": float(speed.max()) if speed.size else None,
        "tune_overshoot": over,
    }


def _finite(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


# ------------------------------------------------------------------------------ evaluation


@dataclass(frozen=True)
class Evaluation:
    """One candidate on the tuning seeds: the objective(s), the constraint values (> 0
    violated) and the per-seed figures."""

    objective: float
    constraints: dict[str, float]
    second: float | None = None
    per_seed: dict[str, list[Any]] = field(default_factory=dict)


def evaluate_runs(df: pd.DataFrame, task: str, time_limit_s: float, second: str | None):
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
    col = f"converge_time_s.{task}"
    times = [_num(v) for v in (df[col] if col in df else [None] * len(df))]
    counted = [time_limit_s if t is None else t for t in times]
    outcome = list(df["outcome"])
    coast = [_num(v) or 0.0 for v in df.get("longest_coast_s_pregrasp", [None] * len(df))]
    constraints = {
        "lost_target": float(sum(o == "lost_target" for o in outcome)),
        "unconfirmed_clear_view_s": float(sum(coast)),
        "not_converged": float(sum(t is None for t in times)),
        "sim_errors": float(sum(o in ("sim_error", "timeout") and t is None for o, t in zip(outcome, times, strict=True))),
    }  # fmt: skip
    sec = None
    if second is not None:
        vals = [_num(v) for v in df.get(f"tune_{second}", [None] * len(df))]
        vals = [v for v in vals if v is not None]
        sec = float(np.mean(vals)) if vals else float("inf")
    per_seed = {
        "seed": [int(s) for s in df["seed"]],
        "converge_time_s": times,
        "outcome": outcome,
        "longest_coast_s": [_num(v) for v in df.get("longest_coast_s", [None] * len(df))],
        "confirmed_share": [_num(v) for v in df.get("confirmed_share", [None] * len(df))],
    }
    return Evaluation(float(np.mean(counted)), constraints, sec, per_seed)


def _num(v: Any) -> float | None:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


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


# ------------------------------------------------------------------------------ the study


@dataclass(frozen=True)
class TuneRequest:
    """What `naograsp tune` was asked (checked by ``check_request``)."""

    method: str = "mbt"
    task: str = "visibility"
    strategy: str = "adaptive"
    trials: int = 100
    seeds: int = 5
    storage: str | None = None  # None: sqlite:///<out>/tune.db
    study: str | None = None  # None: default_study_name
    second_objective: str | None = None
    validation_seeds: int = 40

    def storage_url(self, out: Path) -> str:
        return self.storage or f"sqlite:///{Path(out).absolute() / DB_NAME}"

    def study_name(self, realism: str) -> str:
        if self.study:
            return self.study
        name = f"{self.method}-{self.task}-{self.strategy}-{realism}"
        return f"{name}-{self.second_objective}" if self.second_objective else name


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


def study_attrs(cfg: NaograspConfig, req: TuneRequest, seed: int) -> dict[str, Any]:
    """What a study is (stored in its user_attrs; a resume must match it)."""
    base = base_config(cfg, req.strategy)
    return {
        "method": req.method,
        "task": req.task,
        "strategy": req.strategy,
        "realism": base.trial.realism,
        "search_space": space_record(search_space(base, req.task, req.strategy)),
        "objectives": ["mean_convergence_time_s"]
        + ([req.second_objective] if req.second_objective else []),
        "tuning_seeds": tuning_seeds(seed, req.seeds),
    }


def _mismatch(stored: dict[str, Any], wanted: dict[str, Any]) -> str | None:
    for key in ("search_space", "objectives", "tuning_seeds", "task", "strategy", "realism"):
        if stored.get(key) != wanted[key]:
            return key
    return None


def open_storage(url: str, heartbeat: bool = True):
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


def _default_db_missing(req: TuneRequest, out: Path) -> bool:
    return req.storage is None and not (Path(out) / DB_NAME).exists()


def check_study(cfg: NaograspConfig, req: TuneRequest, out: Path, seed: int, resume: bool):
    """Before anything runs: the storage opens, and a study of this name either does not exist
    (without ``resume``) or is the same study (same search space, objectives, seeds). Writes
    nothing for the default storage when its file does not exist yet."""
    check_request(req)
    base = base_config(cfg, req.strategy)
    wanted = study_attrs(cfg, req, seed)
    if _default_db_missing(req, out):
        return
    import optuna

    storage = open_storage(req.storage_url(out), heartbeat=False)
    name = req.study_name(base.trial.realism)
    try:
        names = {s.study_name: s for s in optuna.study.get_all_study_summaries(storage)}
    except Exception as e:
        raise ConfigError(f"--storage: cannot read {req.storage_url(out)}: {e}") from None
    if name not in names:
        return
    if not resume:
        raise ConfigError(
            f"--study: {name!r} already exists in {req.storage_url(out)}; pass --resume to "
            "continue it, or --study NAME for a new study"
        )
    if not names[name].user_attrs:  # created, then killed before its attributes were set
        return
    bad = _mismatch(names[name].user_attrs, wanted)
    if bad:
        raise ConfigError(
            f"--study: {name!r} in {req.storage_url(out)} has another {bad.replace('_', ' ')} "
            "than this command's; use --study NAME for a new study"
        )


@dataclass
class TuneResult:
    study: Any
    best: Any  # optuna FrozenTrial
    feasible: bool
    summary: dict[str, Any]


EvaluateFn = Callable[[NaograspConfig, Sequence[int], int], Evaluation]


def run_tune(
    cfg: NaograspConfig,
    opts: camp.RunOptions,
    req: TuneRequest,
    evaluate: EvaluateFn | None = None,
    progress: Callable[[int, int, float | None], None] | None = None,
) -> TuneResult:
    """The study: until ``req.trials`` trials are COMPLETE in it (``--resume``: counting those
    already there), one Optuna trial after another, each candidate's seeds through the campaign
    engine (``run_candidate`` into ``opts.out/runs/trial-NNNNN``). ``evaluate`` (tests, notebooks)
    replaces the simulated runs: ``evaluate(config, seeds, trial_number) -> Evaluation``.
    ``progress(n_complete, n_target, best)`` after each trial. Run ``check_study`` first."""
    import optuna

    check_study(cfg, req, opts.out, opts.seed, opts.resume)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    base = base_config(cfg, req.strategy)
    space = search_space(base, req.task, req.strategy)
    scale = task_scale(base, req.task)
    table = task_table(base, req.task)
    attrs = study_attrs(cfg, req, opts.seed)
    seeds = attrs["tuning_seeds"]
    Path(opts.out).mkdir(parents=True, exist_ok=True)
    storage = open_storage(req.storage_url(opts.out))
    name = req.study_name(base.trial.realism)
    n_before = _n_trials(storage, name)
    # A fresh study: the sampler seeded by --seed; a resumed one by (--seed, trials so far), so
    # that its random start-up points are not those of the first run again.
    sampler_seed = int(np.random.SeedSequence([opts.seed, n_before]).generate_state(1)[0])
    sampler = optuna.samplers.TPESampler(seed=sampler_seed)
    directions = ["minimize"] * len(attrs["objectives"])
    study = optuna.create_study(
        storage=storage, study_name=name, sampler=sampler, directions=directions,
        load_if_exists=True,
    )  # fmt: skip
    if not study.user_attrs:
        for k, v in attrs.items():
            study.set_user_attr(k, v)

    def default_evaluate(c: NaograspConfig, s: Sequence[int], number: int) -> Evaluation:
        df = run_candidate(c, opts.under("runs"), s, req.task, f"trial-{number:05d}")
        return evaluate_runs(df, req.task, scale.time_limit_s, req.second_objective)

    ev_fn = evaluate or default_evaluate

    def objective(trial: optuna.Trial):
        raw = {p.name: trial.suggest_float(p.name, p.low, p.high, log=p.log) for p in space}
        gains = physical_gains(base, req.task, req.strategy, raw)
        values = task_values(req.task, req.strategy, gains, table)
        for k, v in gains.items():
            trial.set_user_attr(k, v)
        ev = ev_fn(tuned_config(base, req.task, values), seeds, trial.number)
        for k, v in ev.constraints.items():
            trial.set_constraint(k, v)
        trial.set_user_attr("per_seed", ev.per_seed)
        if req.second_objective:
            return ev.objective, ev.second
        return ev.objective

    t0 = time.perf_counter()
    # One tune per output directory (the campaign engine's flock, dropped by the kernel when its
    # holder dies). With the default storage, DIR/tune.db, nobody else runs this study, so its
    # RUNNING trials are those of a killed run: FAIL now (a shared --storage waits for their
    # heartbeats to go stale instead, GRACE_S).
    with store.campaign_lock(opts.out, quiet=True), camp.worker_pool(opts.pool_workers):
        if req.storage is None:
            fail_running(study)
        while (n := _n_complete(study)) < req.trials:
            if progress:
                progress(n, req.trials, _best_value(study))
            study.optimize(objective, n_trials=1, catch=())
    if progress:
        progress(_n_complete(study), req.trials, _best_value(study))
    best, feasible = pick_best(study)
    summary = {
        "study": name,
        "storage": req.storage_url(opts.out) if req.storage else f"sqlite:///{DB_NAME} in out",
        "method": req.method,
        "task": req.task,
        "strategy": req.strategy,
        "realism": base.trial.realism,
        "n_complete": _n_complete(study),
        "n_trials_in_study": len(study.trials),
        "n_run_now": len(study.trials) - n_before,
        "tuning_seeds": seeds,
        "best_trial": best.number,
        "best_value": best.values[0],
        "best_values": list(best.values),
        "best_feasible": feasible,
        "best_constraints": dict(best.constraints),
        "best_params": dict(best.params),
        "best_gains": {k: best.user_attrs[k] for k in physical_keys(req.strategy)},
        "best_task_values": task_values(req.task, req.strategy, best.user_attrs, table),
        "table1_task": {k: table[k] for k in table},
        "search_space": attrs["search_space"],
        "task_scale": dataclasses.asdict(scale),
        "elapsed_wall_s": time.perf_counter() - t0,
    }
    return TuneResult(study, best, feasible, summary)


def fail_running(study) -> list[int]:
    """Mark the study's RUNNING trials FAIL (their process is gone); their numbers."""
    from optuna.trial import TrialState

    stale = study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
    for t in stale:
        study._storage.set_trial_state_values(t._trial_id, state=TrialState.FAIL)
    return [t.number for t in stale]


def physical_keys(strategy: str) -> tuple[str, ...]:
    if strategy == "switching":
        return ("lam0", "lam1", "e_lim")
    return ("gain_at_zero", "gain_at_inf", "slope_at_zero", "lam0", "a", "b")


def _n_trials(storage, name: str) -> int:
    import optuna

    try:
        return len(optuna.load_study(study_name=name, storage=storage).trials)
    except KeyError:
        return 0


def _n_complete(study) -> int:
    from optuna.trial import TrialState

    return len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))


def _violation(t) -> float:
    return sum(max(0.0, v) for v in t.constraints.values())


def _best_value(study) -> float | None:
    best, feasible = pick_best(study, quiet=True)
    return None if best is None else best.values[0]


def pick_best(study, quiet: bool = False):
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


# ------------------------------------------------------------------------------ validation


def validate_best(
    cfg: NaograspConfig,
    opts: camp.RunOptions,
    req: TuneRequest,
    best_values: dict[str, float],
    best_number: int,
) -> dict[str, Any]:
    """The best gains against Table I's on ``req.validation_seeds`` fresh seeds (the same for
    both: paired), each a campaign in ``opts.out/validation/``: ``trial-NNNNN`` (the best trial's
    number: a resume that finds another best validates it anew, one that keeps it reuses its
    runs) and ``table1``; the numbers (``validation_stats``)."""
    base = base_config(cfg, req.strategy)
    scale = task_scale(base, req.task)
    seeds = validation_seeds(opts.seed, req.validation_seeds, tuning_seeds(opts.seed, req.seeds))
    o = opts.under("validation")
    with camp.worker_pool(opts.pool_workers):
        tuned = run_candidate(
            tuned_config(base, req.task, best_values),
            o,
            seeds,
            req.task,
            f"trial-{best_number:05d}",
        )
        table1 = run_candidate(base, o, seeds, req.task, "table1")
    return validation_stats(tuned, table1, req.task, scale.time_limit_s, opts.seed)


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
    arms = {}
    for label, df in (("tuned", a), ("table1", b)):
        ev = evaluate_runs(df, task, time_limit_s, None)
        t = [time_limit_s if x is None else x for x in ev.per_seed["converge_time_s"]]
        coast = [x for x in ev.per_seed["longest_coast_s"] if x is not None]
        share = [x for x in ev.per_seed["confirmed_share"] if x is not None]
        arms[label] = {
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
        "improvement_s_ci95": [float(np.percentile(boot_d, 2.5)), float(np.percentile(boot_d, 97.5))],
        "improvement_rel": float(1.0 - ta.mean() / tb.mean()),
        "improvement_rel_ci95": [float(np.percentile(boot_rel, 2.5)), float(np.percentile(boot_rel, 97.5))],
        "ci_method": f"paired percentile bootstrap, {BOOTSTRAP_RESAMPLES} resamples of the seeds",
    }  # fmt: skip


def write_summary(out: Path, summary: dict[str, Any]) -> Path:
    return write_json_atomic(Path(out) / "summary.json", summary)
