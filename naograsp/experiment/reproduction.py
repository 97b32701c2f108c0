"""`naograsp reproduce`'s campaigns: the plan (how many trials), the campaign directories and
their configs, the check that a directory may take them, and the example traces of Fig. 1/5.
Running them and the report: ``naograsp.commands.reproduce``, ``naograsp.reports.report``."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from naograsp import campaign as camp
from naograsp.experiment.compare_methods import reproduce_specs
from naograsp.experiment.config import NaograspConfig, trial_settings, with_trial
from naograsp.experiment.sensitivity import (
    ALL_EFFECTS,
    EFFECTS,
    REFERENCE,
    SENSITIVITY_DIR,
    check_sensitivity,
)
from naograsp.experiment.studies import STRATEGIES, compare_gains_config, gain_specs, sweep_specs
from naograsp.experiment.trial import run_trial
from naograsp.paper_reference import PAPER000_GRASPS, PAPER001_RUNS_PER_STRATEGY


@dataclass(frozen=True)
class ReproducePlan:
    table_plane_n: int
    sweep_positions: int
    gain_repeats: int
    # the sensitivity study's sweeps (`experiment.sensitivity`): the sweep's positions in full,
    # so that its ideal and `paper` rows are the sweeps themselves (`sensitivity_reuse`)
    sensitivity_positions: int = PAPER000_GRASPS

    @classmethod
    def full(cls) -> ReproducePlan:
        # The papers' own counts: paper 000's 50 grasps, paper 001's 40 runs per strategy; paper
        # 000 does not say over how many measurements its table-plane figure is: 50, chosen.
        return cls(50, PAPER000_GRASPS, PAPER001_RUNS_PER_STRATEGY, PAPER000_GRASPS)

    @classmethod
    def quick(cls) -> ReproducePlan:
        # sensitivity: 4 positions x 7 rows = 28 trials, about the quick plan's other sweeps'
        # share of its minutes (the 12 of the sweeps would add 5 x 12 = 60 trials)
        return cls(20, 12, 3, 4)


# The campaign directories of a reproduction; `compare`: the mbt at the `sweep` cubes
# (naograsp.experiment.compare_methods.reproduce_comparison).
CAMPAIGNS = ("sweep", "sweep_ideal", "gains", "compare")


def campaign_configs(cfg: NaograspConfig) -> dict[str, NaograspConfig]:
    """The config of each campaign directory of a reproduction."""
    # The papers ran on a real Nao: the `paper` realism profile is the faithful comparison; the
    # ideal robot's sweep shows what the method does without those errors.
    return {
        "sweep": with_trial(cfg, method="virtual-thumb", realism="paper"),
        "sweep_ideal": with_trial(cfg, method="virtual-thumb", realism="ideal"),
        "gains": with_trial(cfg, method="mbt", realism="paper"),
        "compare": with_trial(cfg, realism="paper"),
    }


def check_reproduction(
    cfg: NaograspConfig, out: Path, plan: ReproducePlan, resume: bool, seed: int = 0
) -> None:
    """Refuse, before the first trial, to run into campaign directories that hold other trials
    (CampaignError): the checks ``run_campaign`` would make at the start of each campaign."""
    configs = campaign_configs(cfg)
    for name in CAMPAIGNS:
        if not (out / name).is_dir():
            continue
        if name == "gains":
            specs = gain_specs(
                compare_gains_config(configs[name]), repeats=plan.gain_repeats, seed=seed
            )
        elif name == "compare":
            specs = reproduce_specs(configs[name], plan.sweep_positions, seed)
        else:
            specs = sweep_specs(configs[name], plan.sweep_positions, seed=seed)
        camp.check_existing(out / name, specs, resume)
    check_sensitivity(
        cfg,
        out / SENSITIVITY_DIR,
        plan.sensitivity_positions,
        resume,
        seed,
        reuse=sensitivity_reuse(out, plan),
    )


def sensitivity_reuse(out: Path, plan: ReproducePlan) -> dict[str, Path]:
    """The sensitivity study's rows that are the reproduction's own sweeps: its ideal and
    `paper` rows are ``sweep_ideal`` and ``sweep`` (the same config, cubes and seeds) when the
    plan gives it the sweeps' positions; else none (the study runs them itself)."""
    if plan.sensitivity_positions != plan.sweep_positions:
        return {}
    return {REFERENCE: out / "sweep_ideal", ALL_EFFECTS: out / "sweep"}


def sensitivity_dirs(out: Path, plan: ReproducePlan) -> list[Path]:
    """The sensitivity study's campaign directories that the reproduction runs into."""
    reuse = sensitivity_reuse(out, plan)
    return [out / SENSITIVITY_DIR / e for e in EFFECTS if e not in reuse]


def example_trace_jobs(cfg: NaograspConfig, seed: int = 0) -> dict[str, camp.SideTask]:
    """One trial per strategy with its full trace, for Fig. 1 and Fig. 5, as side tasks
    (``campaign.background``: on free workers of an open pool, else here when asked for)."""
    return {s: camp.background(example_trace_rows, cfg, s, seed) for s in STRATEGIES}


def example_trace_rows(cfg: NaograspConfig, strategy: str, seed: int) -> list[dict]:
    """The trace of the example trial of one strategy."""
    res = run_trial(trial_settings(with_trial(cfg, gain=strategy, seed=seed)), keep_frames=False)
    return res.trace.rows


def write_example_traces(jobs: dict[str, camp.SideTask], directory: Path) -> None:
    """The example traces (``example_trace_jobs``) as ``<strategy>.csv`` in ``directory``."""
    directory.mkdir(parents=True, exist_ok=True)
    for s, job in jobs.items():
        pd.DataFrame(job.result()).to_csv(directory / f"{s}.csv", index=False)
