"""The papers' studies as campaigns: the sweep over cube positions (Fig. 1(c) of paper 000) and
the gain comparison (Table II of paper 001) — their trials, running them, and the numbers they
give (summary, reach). Their figures and tables are ``naograsp.reports``'; both together, as the
commands run them, ``naograsp.commands``."""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from naograsp import campaign as camp
from naograsp.campaign.sampling import grid_positions, sample_positions
from naograsp.campaign.stats import summarize, wilson_interval
from naograsp.campaign.store import write_json_atomic
from naograsp.control.gains import GAIN_KINDS
from naograsp.experiment.config import (
    TRIAL_PARAMS,
    ConfigError,
    NaograspConfig,
    method_section,
    trial_settings,
    with_trial,
)
from naograsp.experiment.reach import ReachGrid, ReachJob, reach_grid_job
from naograsp.experiment.trial import run_trial
from naograsp.experiment.workspace import SweepGeometry, campaign_region
from naograsp.methods import registry
from naograsp.methods.registry import slug as method_slug
from naograsp.paper_reference import (
    PAPER000_GRASPS,
    PAPER000_SUCCESSES,
    PAPER001_RUNS_PER_STRATEGY,
)

TRIAL_FN = "naograsp.experiment.studies:run_trial_spec"
TASKS = ("visibility", "pregrasp", "grasp")
STRATEGIES = GAIN_KINDS  # Table II compares the three error regulations
# Wall-clock budget of one trial (the campaign records a `timeout` beyond it): sweeps of the
# virtual thumb, and the campaigns with mbt trials (compare-gains, compare-methods).
SWEEP_TIMEOUT_WALL_S = 600.0
MBT_TIMEOUT_WALL_S = 900.0


_log = logging.getLogger("naograsp.experiment")  # notes; the command line prints them

_VALIDATED: dict[str, NaograspConfig] = {}  # per worker process: a campaign's config, by hash


def run_trial_spec(spec: camp.TrialSpec) -> dict[str, Any]:
    """Campaign worker entry point: one trial from a spec (config dict + per-trial params). The
    campaign's config is validated once per process (by its hash), each trial's params through
    `with_trial`, the one validated path."""
    cfg = _VALIDATED.get(spec.config_hash) if spec.config_hash else None
    if cfg is None:
        cfg = NaograspConfig.model_validate(spec.config)
        if spec.config_hash:
            if len(_VALIDATED) > 16:
                _VALIDATED.clear()
            _VALIDATED[spec.config_hash] = cfg
    cfg = with_trial(cfg, **{k: v for k, v in spec.params.items() if k in TRIAL_PARAMS})
    out = run_trial(trial_settings(cfg), keep_frames=False)  # campaigns keep records only
    rec = dict(out.record)
    rec.pop("traceback", None)
    return rec


def study_manifest(cfg: NaograspConfig, kind: str, **args: Any) -> dict[str, Any]:
    return {"study": kind, "config": cfg.model_dump(mode="json"), "arguments": args}


def run_study(
    opts: camp.RunOptions,
    specs: list[camp.TrialSpec],
    manifest: dict[str, Any],
    timeout_wall_s: float,
) -> pd.DataFrame:
    """A study's campaign into ``opts.out``: the engine with the study's manifest and a
    per-trial wall budget."""
    return opts.run(specs, TRIAL_FN, manifest=manifest, timeout_wall_s=timeout_wall_s)


# ------------------------------------------------------------------------------------ sweep


@dataclass(frozen=True)
class SweepResult:
    """A finished sweep: its trials table, ``summary.json``'s content and the arm's reach."""

    trials: pd.DataFrame
    summary: dict[str, Any]
    reach: ReachGrid


def run_sweep(
    cfg: NaograspConfig,
    opts: camp.RunOptions,
    geometry: SweepGeometry,
    positions: int | None = 50,
    grid: tuple[int, int] | None = None,
    repeats: int = 1,
) -> SweepResult:
    """The sweep's campaign over ``geometry.region`` into ``opts.out`` (resumable), then its
    reach (``reach.json``) and ``summary.json`` (with the reachable share of the region)."""
    out, seed = opts.out, opts.seed
    specs = sweep_specs(cfg, positions, grid, repeats, seed, region=geometry.region)
    manifest = study_manifest(
        cfg, "sweep-grid", positions=positions, grid=grid, repeats=repeats, seed=seed
    )
    reach_job = sweep_reach_job(cfg, geometry.region)  # on a free worker, if a pool is open
    df = run_study(opts, specs, manifest, SWEEP_TIMEOUT_WALL_S)
    reach = reach_job.result()
    write_json_atomic(out / "reach.json", reach_record(reach, geometry.region))
    summary = sweep_summary(df)
    summary["reachable_share"] = reach.share_inside(geometry.region)
    write_json_atomic(out / "summary.json", summary)
    return SweepResult(df, summary, reach)


def sweep_reach(cfg: NaograspConfig, region, step: float = 0.01) -> ReachGrid:
    """The arm's kinematic reach (naograsp.experiment.reach) over the region's bounding box, for
    the method's grasp point and the heights its grasp passes through."""
    return sweep_reach_job(cfg, region, step).result()


def sweep_reach_job(cfg: NaograspConfig, region, step: float = 0.01) -> ReachJob:
    """`sweep_reach` as a side task (``reach.reach_grid_job``), for the grasp the method
    describes (``registry.reach_geometry``; a method that describes none: the default
    method's, from its config section)."""
    geometry = None
    for name in (cfg.trial.method, registry.DEFAULT_METHOD):
        config = registry.load_config(name, method_section(cfg, name))
        geometry = registry.reach_geometry(name, config, cfg.scene.cube_size)
        if geometry is not None:
            break
    assert geometry is not None  # the default method has one
    grasp_point, heights = geometry
    v = np.asarray(region, dtype=float)
    (x0, y0), (x1, y1) = v.min(axis=0) - step, v.max(axis=0) + step
    return reach_grid_job(
        cfg.scene.table_height, cfg.scene.cube_size, grasp_point, heights, (x0, x1, y0, y1), step
    )


def reach_record(reach, region) -> dict[str, Any]:
    return {
        "xs": reach.xs.tolist(),
        "ys": reach.ys.tolist(),
        "mask": reach.mask.astype(int).tolist(),
        "reachable_share": reach.share_inside(region),
        "source": "naograsp.experiment.reach: level-hand IK + collision check (kinematics only)",
    }


def load_reach(directory: Path):
    """(xs, ys, mask) from a sweep directory's reach.json, or None."""
    p = Path(directory) / "reach.json"
    if not p.exists():
        return None
    d = json.loads(p.read_text())
    return np.asarray(d["xs"]), np.asarray(d["ys"]), np.asarray(d["mask"], dtype=bool)


def sweep_specs(
    cfg: NaograspConfig,
    positions: int | None = 50,
    grid: tuple[int, int] | None = None,
    repeats: int = 1,
    seed: int = 0,
    region=None,
) -> list[camp.TrialSpec]:
    """The sweep's trials: ``positions`` sampled cube positions (or a ``grid``) over the
    campaign region (``region``, else ``campaign_region(cfg)``), ``repeats`` each. ConfigError
    if a grid has no point in the region."""
    region = campaign_region(cfg) if region is None else region
    if grid:
        xy = grid_in_region(grid, region)
    else:
        xy = sample_positions(positions, region, seed)
    params = [{"cube_xy": [round(float(x), 5), round(float(y), 5)]} for x, y in xy]
    return camp.make_specs(
        f"sweep-{method_slug(cfg.trial.method)}",
        cfg.model_dump(mode="json"),
        params,
        repeats=repeats,
        seed=seed,
    )


def grid_in_region(grid: tuple[int, int], region) -> np.ndarray:
    """The points of an NX x NY grid over the region's bounding box that lie in the region
    (``campaign.sampling.grid_positions``): ConfigError if none does, and a note (logger
    ``naograsp.experiment``) of how many fell outside, so that 3 trials of a 2 x 2 grid are
    not a surprise."""
    nx, ny = grid
    xy = grid_positions(nx, ny, region)
    if len(xy) == 0:
        raise ConfigError(f"--grid: no point of a {nx} x {ny} grid lies inside the sampled region")
    outside = nx * ny - len(xy)
    if outside:
        _log.warning(
            "--grid %d %d: %d of the %d grid points fall outside the campaign region (the grid "
            "spans its bounding box); %d positions are run",
            nx, ny, outside, nx * ny, len(xy),
        )  # fmt: skip
    return xy


def sweep_summary(df: pd.DataFrame) -> dict[str, Any]:
    s = summarize(df)
    k = int(df["success"].astype(bool).sum())
    lo, hi = wilson_interval(k, len(df))
    s.update(
        success_rate=k / len(df) if len(df) else 0.0,
        ci_low=lo,
        ci_high=hi,
        paper_success_rate=PAPER000_SUCCESSES / PAPER000_GRASPS,
    )
    return s


# ------------------------------------------------------------------------------------ gains


def table1_start() -> dict[str, dict[str, Any]]:
    """Table I's initial conditions as `[mbt]` sections, from `configs/paper001.toml` (the one
    place they are written, with their reasons): the head offset that puts the cube at e0 = 0.3,
    the arm start 0.25 m from the pre-grasp pose and the pre-grasp height (the grasp task's e0)."""
    import tomllib

    from naograsp.paths import CONFIGS_DIR

    mbt = tomllib.loads((CONFIGS_DIR / "paper001.toml").read_text())["mbt"]
    return {
        "servo": {k: mbt["servo"][k] for k in ("initial_head_offset_rad", "initial_arm_angles")},
        "grasp": {"pregrasp_height_m": mbt["grasp"]["pregrasp_height_m"]},
    }


def compare_gains_config(cfg: NaograspConfig) -> NaograspConfig:
    """The mbt config of a gain comparison: Table I's initial conditions (`table1_start`: visibility
    e0 = 0.3 in normalised image units, pre-grasp e0 = 0.25 m, grasp from the pre-grasp height),
    unless the user's config sets them."""
    mbt = {**cfg.mbt}
    for section, values in table1_start().items():
        sec = dict(mbt.get(section, {}))
        for k, v in values.items():
            sec.setdefault(k, v)
        mbt[section] = sec
    return with_trial(cfg, method="mbt").model_copy(update={"mbt": mbt})


def gain_specs(
    base: NaograspConfig,
    strategies: tuple[str, ...] = STRATEGIES,
    repeats: int = PAPER001_RUNS_PER_STRATEGY,
    perception: str = "vision",
    seed: int = 0,
) -> list[camp.TrialSpec]:
    """The trials of a gain comparison (``base`` from ``compare_gains_config``)."""
    specs = []
    for i, s in enumerate(strategies):  # each strategy its own seeds: runs differ, campaigns replay
        specs += camp.make_specs(
            f"gains-{s}",
            base.model_dump(mode="json"),
            [{"gain": s, "perception": perception}],
            repeats=repeats,
            seed=seed + 1000 * i,
        )
    return specs


def run_gains(
    cfg: NaograspConfig,
    opts: camp.RunOptions,
    tasks: tuple[str, ...] = TASKS,
    strategies: tuple[str, ...] = STRATEGIES,
    repeats: int = PAPER001_RUNS_PER_STRATEGY,
    perception: str = "vision",
) -> pd.DataFrame:
    """The gain comparison's campaign into ``opts.out`` (resumable): ``repeats`` runs per
    strategy from Table I's initial conditions (`compare_gains_config`); its trials table."""
    seed = opts.seed
    base = compare_gains_config(cfg)
    specs = gain_specs(base, strategies, repeats, perception, seed)
    manifest = study_manifest(
        base,
        "compare-gains",
        repeats=repeats,
        strategies=list(strategies),
        tasks=list(tasks),
        perception=perception,
        seed=seed,
    )
    return run_study(opts, specs, manifest, MBT_TIMEOUT_WALL_S)
