"""The library API behind the command line: each function does one command's work — a study's
campaign (``naograsp.experiment``) and its outputs (``naograsp.reports``) — so that a notebook
calls what ``naograsp <command>`` calls. ``naograsp.cli`` only parses, validates and prints.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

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
from naograsp.experiment.sensitivity import SENSITIVITY_DIR, load_sensitivity, run_sensitivity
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
from naograsp.reports.report import build_report, is_campaign, rebuild_campaign
from naograsp.reports.sensitivity import write_sensitivity_outputs
from naograsp.reports.sources import damaged_error, damaged_records
from naograsp.reports.success_map import plot_success_map
from naograsp.reports.table2 import write_gain_outputs

if TYPE_CHECKING:
    from naograsp.experiment.tune import EvaluateFn, ProgressFn, TuneRequest


def sweep_grid(
    cfg: NaograspConfig,
    opts: camp.RunOptions,
    positions: int | None = 50,
    grid: tuple[int, int] | None = None,
    repeats: int = 1,
) -> dict[str, Any]:
    """`naograsp sweep-grid`: the sweep's campaign into ``opts.out`` (trials, reach.json,
    summary.json) and its success map; the summary. The camera's footprint is computed once,
    here."""
    geometry = sweep_geometry(cfg)
    with camp.worker_pool(opts.pool_workers):  # the reach grid on a worker too
        res = run_sweep(cfg, opts, geometry, positions, grid, repeats)
    plot_success_map(
        res.trials,
        opts.out / "success_map.png",
        cfg,
        reach=res.reach.as_tuple(),
        geometry=geometry,
    )
    return res.summary


def compare_gains(
    cfg: NaograspConfig,
    opts: camp.RunOptions,
    tasks: tuple[str, ...] = TASKS,
    strategies: tuple[str, ...] = STRATEGIES,
    repeats: int = PAPER001_RUNS_PER_STRATEGY,
    perception: str = "vision",
) -> pd.DataFrame:
    """`naograsp compare-gains`: the gain comparison's campaign into ``opts.out`` and its Table
    II files (table2.csv, table2.md, runs.csv); the trials table."""
    df = run_gains(cfg, opts, tasks, strategies, repeats, perception)
    write_gain_outputs(df, opts.out, tasks, strategies)
    return df


def compare_methods(
    cfg: NaograspConfig,
    opts: camp.RunOptions,
    methods: tuple[str, ...],
    positions: int | None = 50,
    grid: tuple[int, int] | None = None,
    repeats: int = 1,
) -> dict[str, Any]:
    """`naograsp compare-methods`: every method at the same cubes and seeds (campaign in
    ``opts.out``, resumable), then compare.json, compare.md and the figures; the comparison's
    numbers."""
    methods = check_methods(methods)
    geometry = comparison_geometry(cfg)
    with camp.worker_pool(opts.pool_workers):
        if load_reach(opts.out) is None:  # the maps' reach boundary, on a worker while trials run
            sweep_reach_job(with_method(cfg, "virtual-thumb"), geometry.region)
        df = run_comparison(cfg, opts, methods, positions, grid, repeats, region=geometry.region)
    return write_comparison(df, opts.out, cfg, methods, geometry=geometry)


def sensitivity(
    cfg: NaograspConfig,
    opts: camp.RunOptions,
    positions: int = 50,
    reuse: dict[str, Path] | None = None,
) -> pd.DataFrame:
    """`naograsp sensitivity`: the virtual-thumb sweep on the ideal robot, with each effect of
    the `paper` profile alone and with all of them, at the same cubes and seeds
    (``experiment.sensitivity``; one campaign per row in `out/<effect>`, resumable, on one
    pool), then sensitivity.csv, sensitivity_causes.csv and sensitivity.png; the table."""
    with camp.worker_pool(opts.pool_workers):
        tables = run_sensitivity(cfg, opts, positions, reuse=reuse)
    return write_sensitivity_outputs(opts.out, tables)[0]


def table_plane(n: int, realism: str, seed: int, out: Path) -> list[float]:
    """`naograsp table-plane`: the study's deviations (deg), also written to the CSV `out`."""
    values = table_plane_study(n, realism, seed)
    write_table_plane_csv(values, seed, out)
    return values


def reproduce(cfg: NaograspConfig, opts: camp.RunOptions, plan: ReproducePlan) -> Path:
    """`naograsp reproduce`: the table-plane study, both sweeps, the gain comparison with its
    example traces, the method comparison at the sweep's cubes, the sensitivity study, then the
    report; its path.

    Into ``opts.out``. With ``workers > 1`` (no Dask scheduler) one process pool runs every
    campaign, and the serial work — the table-plane study, the reach grid, the example traces —
    as side tasks on it (``campaign.worker_pool``), so that the workers do not wait for it."""
    out, seed = opts.out, opts.seed
    out.mkdir(parents=True, exist_ok=True)
    configs = campaign_configs(cfg)
    mbt = configs["gains"]
    with camp.worker_pool(opts.pool_workers):
        plane = camp.background(table_plane_study, plan.table_plane_n, "paper", seed)
        traces = example_trace_jobs(compare_gains_config(mbt), seed)
        for name in ("sweep", "sweep_ideal"):
            sweep_grid(configs[name], opts.under(name), positions=plan.sweep_positions)
        compare_gains(mbt, opts.under("gains"), repeats=plan.gain_repeats)
        # Method comparison on the `sweep` cubes: its virtual-thumb trials, the mbt at the same
        # cubes.
        paper = configs["compare"]
        reproduce_comparison(paper, opts, plan.sweep_positions)
        # Which effects cost grasps: the sweeps above are its ideal and `paper` rows when the
        # plan gives it their cubes (the same positions, seeds and configs): not run twice.
        sensitivity(
            cfg,
            opts.under(SENSITIVITY_DIR),
            positions=plan.sensitivity_positions,
            reuse=sensitivity_reuse(out, plan),
        )
        write_table_plane_csv(plane.result(), seed, out / "table_plane.csv")
        write_example_traces(traces, out / "gains" / "traces")
    return build_report(out)


def report(directory: Path, skip_damaged: bool = False) -> tuple[Path, list[tuple[Path, str]]]:
    """`naograsp report`: a reproduction's report (``build_report``) or one campaign's outputs
    (``rebuild_campaign``) rebuilt from the per-trial records under `directory`; (the result
    file, the damaged records left out). A damaged record is refused (ReportError naming it)
    before anything is written, unless ``skip_damaged``."""
    damaged = damaged_records(directory)
    if damaged and not skip_damaged:
        raise damaged_error(damaged)
    if is_campaign(directory):
        return rebuild_campaign(directory), damaged
    tables = load_sensitivity(directory)  # a `naograsp sensitivity` directory
    if tables is not None and not (directory / "sweep").exists():
        write_sensitivity_outputs(directory, tables)
        return directory / "sensitivity.csv", damaged
    return build_report(directory, missing=[p.stem for p, _ in damaged]), damaged


def tune(
    cfg: NaograspConfig,
    opts: camp.RunOptions,
    req: TuneRequest,
    evaluate: EvaluateFn | None = None,
    progress: ProgressFn | None = None,
) -> dict[str, Any]:
    """`naograsp tune`: the Optuna study (``experiment.tune.run_tune``; its storage by default
    ``opts.out/tune.db``, the runs in ``opts.out/runs``), then in ``opts.out``: best.toml,
    trials.csv, Optuna's figures, the validation against Table I's gains on
    ``req.validation_seeds`` fresh seeds (validation.json, validation.md; none with 0 seeds or a
    stub ``evaluate``) and summary.json; the summary."""
    from naograsp.experiment import tune as tn
    from naograsp.reports import tune as rt

    res = tn.run_tune(cfg, opts, req, evaluate=evaluate, progress=progress)
    out, s = opts.out, res.summary
    values = s["best_task_values"]
    header = [
        f"naograsp tune: study {s['study']}, trial {s['best_trial']} of {s['n_complete']} "
        f"complete, {'feasible' if res.feasible else 'NOT FEASIBLE (no trial met every constraint)'}",
        f"mean convergence time of the {req.task} task over {len(s['tuning_seeds'])} tuning "
        f"seeds: {s['best_value']:.3f} s",
        "gains: " + ", ".join(f"{k} = {v:.6g}" for k, v in s["best_gains"].items()),
        "lam0 is shared by eqs. 5 and 7 in [mbt.tasks.*] (configs/mbt.toml): the untuned law of "
        "this task keeps Table I's other values",
    ]
    rt.write_best_toml(
        out / "best.toml", tn.base_config(cfg, req.strategy), req.task, values, header
    )
    rt.write_trials_csv(res.study, out / "trials.csv")
    s["figures"] = rt.write_tune_plots(res.study, out, len(res.best.values))
    if req.validation_seeds and evaluate is None:
        stats = tn.validate_best(cfg, opts, req, values, s["best_trial"])
        rt.write_validation(out, stats, s["best_gains"])
        s["validation"] = {k: v for k, v in stats.items() if k not in ("seeds",)}
        for arm in ("tuned", "table1"):
            s["validation"][arm] = {k: v for k, v in stats[arm].items() if k != "times_s"}
    rt.write_summary(out, s)
    return s
