"""The library API behind the command line: each function does one command's work — a study's
campaign (``naograsp.experiment``) and its outputs (``naograsp.reports``) — so that a notebook
calls what ``naograsp <command>`` calls. ``naograsp.cli`` only parses, validates and prints.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd

from naograsp import campaign as camp
from naograsp.experiment.compare_methods import (
    check_methods,
    comparison_geometry,
    reproduce_comparison,
    run_comparison,
    with_method,
)
from naograsp.experiment.config import NaograspConfig
from naograsp.experiment.reproduction import (
    ReproducePlan,
    campaign_configs,
    example_trace_jobs,
    sensitivity_reuse,
    write_example_traces,
)
from naograsp.experiment.sensitivity import SENSITIVITY_DIR, run_sensitivity
from naograsp.experiment.studies import (
    STRATEGIES,
    TASKS,
    compare_gains_config,
    load_reach,
    run_gains,
    run_sweep,
    sweep_reach_job,
)
from naograsp.experiment.table_plane_study import table_plane_study, write_table_plane_csv
from naograsp.experiment.workspace import sweep_geometry
from naograsp.paper_reference import PAPER001_RUNS_PER_STRATEGY
from naograsp.reports.comparison import write_comparison
from naograsp.reports.report import build_report
from naograsp.reports.sensitivity import write_sensitivity_outputs
from naograsp.reports.success_map import plot_success_map
from naograsp.reports.table2 import write_gain_outputs


def _pool_workers(workers: int, scheduler: str | None) -> int:
    """The size of the local pool a command keeps for its campaigns and side tasks
    (``campaign.worker_pool``); 1 (none) on a Dask scheduler."""
    return workers if scheduler is None else 1


def sweep_grid(
    cfg: NaograspConfig,
    out: Path,
    positions: int | None = 50,
    grid: tuple[int, int] | None = None,
    repeats: int = 1,
    seed: int = 0,
    workers: int = 1,
    scheduler: str | None = None,
    resume: bool = False,
    quiet: bool = False,
) -> dict[str, Any]:
    """`naograsp sweep-grid`: the sweep's campaign into `out` (trials, reach.json, summary.json)
    and its success map; the summary. The camera's footprint is computed once, here."""
    geometry = sweep_geometry(cfg)
    with camp.worker_pool(_pool_workers(workers, scheduler)):  # the reach grid on a worker too
        res = run_sweep(
            cfg, out, geometry, positions, grid, repeats, seed, workers, scheduler, resume, quiet
        )
    plot_success_map(
        res.trials, out / "success_map.png", cfg, reach=res.reach.as_tuple(), geometry=geometry
    )
    return res.summary


def compare_gains(
    cfg: NaograspConfig,
    out: Path,
    tasks: tuple[str, ...] = TASKS,
    strategies: tuple[str, ...] = STRATEGIES,
    repeats: int = PAPER001_RUNS_PER_STRATEGY,
    perception: str = "vision",
    seed: int = 0,
    workers: int = 1,
    scheduler: str | None = None,
    resume: bool = False,
    quiet: bool = False,
) -> pd.DataFrame:
    """`naograsp compare-gains`: the gain comparison's campaign into `out` and its Table II files
    (table2.csv, table2.md, runs.csv); the trials table."""
    df = run_gains(
        cfg, out, tasks, strategies, repeats, perception, seed, workers, scheduler, resume, quiet
    )
    write_gain_outputs(df, out, tasks, strategies)
    return df


def compare_methods(
    cfg: NaograspConfig,
    out: Path,
    methods: tuple[str, ...],
    positions: int | None = 50,
    grid: tuple[int, int] | None = None,
    repeats: int = 1,
    seed: int = 0,
    workers: int = 1,
    scheduler: str | None = None,
    resume: bool = False,
    quiet: bool = False,
) -> dict[str, Any]:
    """`naograsp compare-methods`: every method at the same cubes and seeds (campaign in `out`,
    resumable), then compare.json, compare.md and the figures; the comparison's numbers."""
    methods = check_methods(methods)
    geometry = comparison_geometry(cfg)
    with camp.worker_pool(_pool_workers(workers, scheduler)):
        if load_reach(out) is None:  # the maps' reach boundary, on a worker while trials run
            sweep_reach_job(with_method(cfg, "virtual-thumb"), geometry.region)
        df = run_comparison(
            cfg, out, methods, positions, grid, repeats, seed, workers, scheduler, resume, quiet,
            region=geometry.region,
        )  # fmt: skip
    return write_comparison(df, out, cfg, methods, geometry=geometry)


def sensitivity(
    cfg: NaograspConfig,
    out: Path,
    positions: int = 50,
    seed: int = 0,
    workers: int = 1,
    scheduler: str | None = None,
    resume: bool = False,
    quiet: bool = False,
    reuse: dict[str, Path] | None = None,
) -> pd.DataFrame:
    """`naograsp sensitivity`: the virtual-thumb sweep on the ideal robot, with each effect of
    the `paper` profile alone and with all of them, at the same cubes and seeds
    (``experiment.sensitivity``; one campaign per row in `out/<effect>`, resumable, on one
    pool), then sensitivity.csv, sensitivity_causes.csv and sensitivity.png; the table."""
    with camp.worker_pool(_pool_workers(workers, scheduler)):
        tables = run_sensitivity(
            cfg, out, positions, seed, workers, scheduler, resume, quiet, reuse=reuse
        )
    return write_sensitivity_outputs(out, tables)[0]


def table_plane(n: int, realism: str, seed: int, out: Path) -> list[float]:
    """`naograsp table-plane`: the study's deviations (deg), also written to the CSV `out`."""
    values = table_plane_study(n, realism, seed)
    write_table_plane_csv(values, seed, out)
    return values


def reproduce(
    cfg: NaograspConfig,
    out: Path,
    plan: ReproducePlan,
    workers: int = 1,
    scheduler: str | None = None,
    resume: bool = False,
    quiet: bool = False,
    seed: int = 0,
) -> Path:
    """`naograsp reproduce`: the table-plane study, both sweeps, the gain comparison with its
    example traces, the method comparison at the sweep's cubes, the sensitivity study, then the
    report; its path.

    With ``workers > 1`` (no Dask scheduler) one process pool runs every campaign, and the
    serial work — the table-plane study, the reach grid, the example traces — as side tasks
    on it (``campaign.worker_pool``), so that the workers do not wait for it."""
    out.mkdir(parents=True, exist_ok=True)
    configs = campaign_configs(cfg)
    mbt = configs["gains"]
    with camp.worker_pool(_pool_workers(workers, scheduler)):
        plane = camp.background(table_plane_study, plan.table_plane_n, "paper", seed)
        traces = example_trace_jobs(compare_gains_config(mbt), seed)
        for name in ("sweep", "sweep_ideal"):
            sweep_grid(
                configs[name],
                out / name,
                positions=plan.sweep_positions,
                seed=seed,
                workers=workers,
                scheduler=scheduler,
                resume=resume,
                quiet=quiet,
            )
        compare_gains(
            mbt,
            out / "gains",
            repeats=plan.gain_repeats,
            seed=seed,
            workers=workers,
            scheduler=scheduler,
            resume=resume,
            quiet=quiet,
        )
        # Method comparison on the `sweep` cubes: its virtual-thumb trials, the mbt at the same
        # cubes.
        paper = configs["compare"]
        reproduce_comparison(
            paper, out, plan.sweep_positions, seed, workers, scheduler, resume, quiet
        )
        # Which effects cost grasps: the sweeps above are its ideal and `paper` rows when the
        # plan gives it their cubes (the same positions, seeds and configs): not run twice.
        sensitivity(
            cfg,
            out / SENSITIVITY_DIR,
            positions=plan.sensitivity_positions,
            seed=seed,
            workers=workers,
            scheduler=scheduler,
            resume=resume,
            quiet=quiet,
            reuse=sensitivity_reuse(out, plan),
        )
        write_table_plane_csv(plane.result(), seed, out / "table_plane.csv")
        write_example_traces(traces, out / "gains" / "traces")
    return build_report(out)
