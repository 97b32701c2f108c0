"""The campaign commands: `sweep-grid`, `compare-gains`, `compare-methods`, `reproduce` and
`report`; each checks its options, output and workers, then calls ``naograsp.commands``."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

from naograsp.cli.app import (
    METHOD_HELP,
    OPTION_NAMES,
    SEED_MAX,
    CampaignSeedOpt,
    ConfigOpt,
    GridOpt,
    MethodsOpt,
    PerceptionOpt,
    PositionsOpt,
    QuietOpt,
    RealismOpt,
    ResumeOpt,
    SchedulerOpt,
    WorkersOpt,
    app,
    bad_input,
    campaign_preflight,
    check_positions_or_grid,
    elapsed_line,
    fail,
    load,
    nonempty_path,
    note,
    path_option,
)
from naograsp.paper_reference import PAPER001_RUNS_PER_STRATEGY


@app.command("sweep-grid")
def sweep_grid(
    method: Annotated[str | None, typer.Option(help=METHOD_HELP)] = None,
    positions: PositionsOpt = None,
    grid: GridOpt = None,
    repeats: Annotated[
        int | None, typer.Option(help="Trials per position [default: the config's, 1].")
    ] = None,
    seed: CampaignSeedOpt = 0,
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    realism: RealismOpt = None,
    perception: PerceptionOpt = None,
    config: ConfigOpt = None,
    out: Annotated[Path, path_option("Output directory.")] = Path("runs/sweep"),
    resume: ResumeOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Success map over cube positions (paper 000, Fig. 1(c)): trials.csv, success_map.png, summary.json."""
    check_positions_or_grid(positions, grid)
    cfg = load(
        config,
        trial=dict(method=method, realism=realism, perception=perception),
        campaign=dict(positions=positions, repeats=repeats),
    )
    n_workers = campaign_preflight([out], out, resume, workers, scheduler)
    from naograsp.campaign.options import RunOptions
    from naograsp.commands import sweep_grid as run
    from naograsp.paper_reference import paper000_rate_text

    t0 = time.perf_counter()
    with bad_input():
        summary = run(
            cfg,
            RunOptions(out, seed, n_workers, scheduler, resume, quiet),
            positions=None if grid else cfg.campaign.positions,
            grid=grid,
            repeats=cfg.campaign.repeats,
        )
    typer.echo(
        f"success {summary['k']}/{summary['n']} = {100 * summary['success_rate']:.0f} % "
        f"(95 % CI {100 * summary['ci_low']:.0f}-{100 * summary['ci_high']:.0f} %); "
        f"paper 000: {paper000_rate_text()}; {out}/"
    )
    typer.echo(elapsed_line(t0, summary["n"], n_workers, resume))


@app.command("compare-gains")
def compare_gains(
    tasks: Annotated[
        str, typer.Option(help="Comma-separated tasks.")
    ] = "visibility,pregrasp,grasp",
    strategies: Annotated[
        str, typer.Option(help="Comma-separated strategies.")
    ] = "exponential,switching,adaptive",
    repeats: Annotated[
        int, typer.Option(help="Runs per strategy.", min=1, max=1000)
    ] = PAPER001_RUNS_PER_STRATEGY,
    perception: Annotated[
        str | None, typer.Option(help="vision | oracle  [default: vision]")
    ] = None,
    seed: Annotated[int, typer.Option(help="Campaign seed.", min=0, max=SEED_MAX)] = 0,
    workers: WorkersOpt = None,
    scheduler: Annotated[
        str | None, typer.Option(help="Dask scheduler address, file, or 'local'.")
    ] = None,
    realism: RealismOpt = None,
    config: ConfigOpt = None,
    out: Annotated[Path, path_option("Output directory.")] = Path("runs/gains"),
    resume: ResumeOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Convergence time per task and error regulation (paper 001, Table II)."""
    from naograsp.experiment.studies import STRATEGIES, TASKS

    t = tuple(x.strip() for x in tasks.split(",") if x.strip())
    s = tuple(x.strip() for x in strategies.split(",") if x.strip())
    for name, vals, known in (("--tasks", t, TASKS), ("--strategies", s, STRATEGIES)):
        bad = [v for v in vals if v not in known]
        if bad or not vals:
            fail(f"{name}: unknown {bad or 'empty'}; choose from {', '.join(known)}")
    cfg = load(config, trial=dict(method="mbt", realism=realism, perception=perception))
    n_workers = campaign_preflight([out], out, resume, workers, scheduler)
    from naograsp.campaign.options import RunOptions
    from naograsp.commands import compare_gains as run

    t0 = time.perf_counter()
    with bad_input():
        df = run(
            cfg,
            RunOptions(out, seed, n_workers, scheduler, resume, quiet),
            tasks=t,
            strategies=s,
            repeats=repeats,
            perception=cfg.trial.perception,
        )
    typer.echo((out / "table2.md").read_text())
    typer.echo(elapsed_line(t0, len(df), n_workers, resume))


@app.command("compare-methods")
def compare_methods(
    methods: MethodsOpt = "virtual-thumb,mbt",
    positions: PositionsOpt = None,
    grid: GridOpt = None,
    repeats: Annotated[
        int | None, typer.Option(help="Trials per position and method [default: the config's, 1].")
    ] = None,
    seed: CampaignSeedOpt = 0,
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    realism: RealismOpt = None,
    perception: PerceptionOpt = None,
    gain: Annotated[
        str | None, typer.Option(help="mbt: exponential | switching | adaptive")
    ] = None,
    config: ConfigOpt = None,
    out: Annotated[Path, path_option("Output directory.")] = Path("runs/compare"),
    resume: ResumeOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Several methods on the same cubes and seeds: success maps, Wilson CIs, paired McNemar
    tests, time to grasp, outcomes; trials.csv and compare.md."""
    from naograsp.experiment.compare_methods import check_method_configs

    check_positions_or_grid(positions, grid)
    names = _method_names(methods)
    trial = dict(realism=realism, perception=perception, gain=gain)
    campaign = dict(positions=positions, repeats=repeats)
    cfg = load(config, methods=names, trial=trial, campaign=campaign)
    with bad_input():  # each method's name and config section, by the method's own model
        check_method_configs(config, names, {"trial": trial, "campaign": campaign}, OPTION_NAMES)
    n_workers = campaign_preflight([out], out, resume, workers, scheduler)
    from naograsp.campaign.options import RunOptions
    from naograsp.commands import compare_methods as run
    from naograsp.reports.comparison import summary_lines

    t0 = time.perf_counter()
    with bad_input():
        res = run(
            cfg,
            RunOptions(out, seed, n_workers, scheduler, resume, quiet),
            names,
            positions=None if grid else cfg.campaign.positions,
            grid=grid,
            repeats=cfg.campaign.repeats,
        )
    for line in summary_lines(res):
        typer.echo(line)
    typer.echo(f"report: {out / 'compare.md'}")
    n_trials = sum(int(s["n"]) for s in res["per_method"].values())
    typer.echo(elapsed_line(t0, n_trials, n_workers, resume))


def _method_names(methods: str) -> tuple[str, ...]:
    """--methods as a tuple of at least two distinct methods the registry finds (else exit 2)."""
    from naograsp.experiment.compare_methods import ComparisonError, check_methods

    names = tuple(m.strip() for m in methods.split(",") if m.strip())
    try:
        check_methods(names)
    except ComparisonError as e:
        fail(str(e))
    return names


@app.command()
def reproduce(
    quick: Annotated[bool, typer.Option("--quick", help="Fewer trials: a few minutes.")] = False,
    out: Annotated[Path, path_option("Report directory.")] = Path("runs/reproduce"),
    workers: WorkersOpt = None,
    scheduler: Annotated[
        str | None, typer.Option(help="Dask scheduler address, file, or 'local'.")
    ] = None,
    config: ConfigOpt = None,
    resume: Annotated[
        bool, typer.Option("--resume", help="Complete the reproduction in --out (same settings).")
    ] = False,
    quiet: QuietOpt = False,
) -> None:
    """Reproduce both papers: table-plane study, 50-position sweep, Table II; writes report.md."""
    cfg = load(config)
    from naograsp.campaign.options import RunOptions
    from naograsp.commands import reproduce as run
    from naograsp.experiment.reproduction import (
        CAMPAIGNS,
        ReproducePlan,
        check_reproduction,
        sensitivity_dirs,
    )

    plan = ReproducePlan.quick() if quick else ReproducePlan.full()
    dirs = [out / name for name in CAMPAIGNS] + sensitivity_dirs(out, plan)
    n_workers = campaign_preflight(dirs, out, resume, workers, scheduler)
    t0 = time.perf_counter()
    with bad_input():
        check_reproduction(cfg, out, plan, resume=resume)  # a --resume of other settings
        path = run(cfg, RunOptions(out, 0, n_workers, scheduler, resume, quiet), plan)
    typer.echo(f"report: {path}")
    n_trials = sum(len(list((out / name / "trials").glob("*.json"))) for name in CAMPAIGNS)
    typer.echo(elapsed_line(t0, n_trials, n_workers, resume))


@app.command()
def report(
    directory: Annotated[
        Path,
        typer.Argument(
            help="A campaign or reproduce output directory.",
            parser=nonempty_path,
            metavar="DIRECTORY",
        ),
    ],
    skip_damaged: Annotated[
        bool,
        typer.Option(
            "--skip-damaged",
            help="Build without damaged trial records (each named) instead of refusing.",
        ),
    ] = False,
) -> None:
    """Rebuild a reproduction's report, or one campaign's tables and figures, from the per-trial
    records (trials/*.json); files whose content is unchanged are not rewritten."""
    from naograsp.commands import report as run
    from naograsp.experiment.preflight import check_output_dir
    from naograsp.reports.report import ReportError

    if not directory.is_dir():
        fail(f"DIRECTORY: {directory} is not a directory")
    with bad_input():
        check_output_dir(directory, "DIRECTORY")
    before = _mtimes(directory)
    try:
        with bad_input():
            path, damaged = run(directory, skip_damaged)
    except ReportError as e:
        fail(str(e))
    for p, why in damaged:
        note(f"built without {p} ({why}): trial {p.stem} is missing from the report")
    after = _mtimes(directory)
    n = sum(1 for f, t in after.items() if before.get(f) != t)
    typer.echo(f"report: {path} ({f'{n} files rewritten' if n else 'nothing changed'})")


def _mtimes(directory: Path) -> dict[Path, int]:
    """Modification time of every file under ``directory`` (what a report rebuild rewrote)."""
    return {p: p.stat().st_mtime_ns for p in directory.rglob("*") if p.is_file()}
