"""What a candidate is: the Optuna parameters of a strategy (``search_space``, bounded by
``bounds.task_scale``), and from a sampled point the gain law (``physical_gains``), the
``[mbt.tasks.<task>]`` values (``task_values``) and the run's config (``tuned_config``).

* switching, eq. 5: ``lam0`` (log), ``lam1`` through ``lam1_share`` in [0, 1] —
  ``log lam1 = log lam0 + share (log lam1_max - log lam0)`` — and ``e_lim`` (log). The share keeps
  eq. 5's ``lam1 >= lam0`` on every sample (a constraint would spend whole simulated trials on
  points the law refuses), and is log-uniform in ``lam1`` between ``lam0`` and its bound.
* adaptive, eq. 7 in ViSP's terms (``AdaptiveGain.from_visp``): ``gain_at_inf`` = λ(∞) (log),
  ``gain_at_zero`` = λ(0) through ``gain_at_zero_share`` (the same device: λ(0) >= λ(∞)), and
  ``slope_at_zero`` = λ'(0) (log).
* e_lim in [e_inf, e0] (eq. 6's domain); λ'(0) in [rate_min/e0, rate_max/e_inf]: the error scale
  1/b over which the gain rises between e_inf and e0.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from naograsp.experiment.config import ConfigError, NaograspConfig, validate_semantics, with_trial
from naograsp.experiment.studies import compare_gains_config
from naograsp.experiment.tune.bounds import TaskScale, task_scale, task_table

TUNE_STRATEGIES = ("switching", "adaptive")  # eq. 4 has one rate: nothing to shape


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
    """The search space as stored in the study's user_attrs (a resume must match it)."""
    return [p.as_dict() for p in space]


def _share(low: float, high: float, u: float) -> float:
    """``exp(log low + u (log high - log low))``: u in [0, 1] -> [low, high], log-uniform."""
    if high <= low:
        return low
    return float(math.exp(math.log(low) + u * (math.log(high) - math.log(low))))


def physical_gains(
    cfg: NaograspConfig, task: str, strategy: str, raw: dict[str, float]
) -> dict[str, float]:
    """The gain law's own parameters from a sampled point: switching (eq. 5) ``lam0, lam1,
    e_lim``; adaptive (eq. 7) ViSP's ``gain_at_zero, gain_at_inf, slope_at_zero`` and eq. 7's
    ``lam0, a, b`` (``AdaptiveGain.from_visp``)."""
    from naograsp.control.gains import AdaptiveGain

    rate_max = task_scale(cfg, task).rate_max
    if strategy == "switching":
        lam0 = float(raw["lam0"])
        return {
            "lam0": lam0,
            "lam1": _share(lam0, rate_max, raw["lam1_share"]),
            "e_lim": float(raw["e_lim"]),
        }
    inf = float(raw["gain_at_inf"])
    zero = _share(inf, rate_max, raw["gain_at_zero_share"])
    g = AdaptiveGain.from_visp(zero, inf, float(raw["slope_at_zero"]))
    return {
        "gain_at_zero": zero,
        "gain_at_inf": inf,
        "slope_at_zero": float(raw["slope_at_zero"]),
        "lam0": g.lam0,
        "a": g.a,
        "b": g.b,
    }


def physical_keys(strategy: str) -> tuple[str, ...]:
    """The keys of ``physical_gains`` for ``strategy``."""
    if strategy == "switching":
        return ("lam0", "lam1", "e_lim")
    return ("gain_at_zero", "gain_at_inf", "slope_at_zero", "lam0", "a", "b")


def task_values(
    task: str, strategy: str, gains: dict[str, float], table: dict[str, Any]
) -> dict[str, float]:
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


@dataclass(frozen=True)
class Problem:
    """One tune's fixed parts, computed once: the base config (``base_config``), the task and
    strategy, the task's scale, Table I's ``[mbt.tasks.<task>]`` and the search space."""

    base: NaograspConfig
    task: str
    strategy: str
    scale: TaskScale
    table: dict[str, Any]
    space: tuple[Param, ...]

    @classmethod
    def of(cls, cfg: NaograspConfig, task: str, strategy: str) -> Problem:
        """``cfg``: the user's config (``base_config`` makes Table I's start of it)."""
        base = base_config(cfg, strategy)
        return cls(
            base,
            task,
            strategy,
            task_scale(base, task),
            task_table(base, task),
            search_space(base, task, strategy),
        )

    def gains(self, raw: dict[str, float]) -> dict[str, float]:
        return physical_gains(self.base, self.task, self.strategy, raw)

    def values(self, gains: dict[str, float]) -> dict[str, float]:
        return task_values(self.task, self.strategy, gains, self.table)

    def config(self, values: dict[str, float]) -> NaograspConfig:
        return tuned_config(self.base, self.task, values)
