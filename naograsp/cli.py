"""The `naograsp` command line: a thin layer over the library API.

Every option and config value is checked before any work is done — values by
``naograsp.experiment.config`` (pydantic), the output path, workers and scheduler by
``naograsp.experiment.preflight`` — and bad input, typer's own parsing errors included, exits
with code 2 and one line naming the option or key, without creating anything.
"""

from __future__ import annotations

import contextlib
import json
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, Any

import typer

app = typer.Typer(
    help="Simulated vision-based grasping with the Nao humanoid: run trials, campaigns and the "
    "papers' figures.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # help texts are plain text: "[default: …]" stays as written
)

SEED_MAX = 2**63 - 1
# Which command-line option sets which config key (for error messages).
OPTION_NAMES = {
    "trial.method": "--method",
    "trial.cube_xy": "--cube-x/--cube-y",
    "trial.seed": "--seed",
    "trial.realism": "--realism",
    "trial.perception": "--perception",
    "trial.gain": "--gain",
    "campaign.positions": "--positions",
    "campaign.repeats": "--repeats",
}
METHOD_HELP = "virtual-thumb | mbt | an installed plugin | module:Class  [default: virtual-thumb]"
RESUME_HELP = "Complete the campaign in --out: run only its missing trials (same settings)."
QUIET_HELP = "No progress bar and no summary line on stderr."

# Options shared by several commands (one declaration each).
PositionsOpt = Annotated[
    int | None,
    typer.Option(help="Sampled cube positions [default: the config's, 50]; not with --grid."),
]
GridOpt = Annotated[
    tuple[int, int] | None,
    typer.Option(help="Grid NX NY over the region instead of sampling.", min=1, max=100),
]
CampaignSeedOpt = Annotated[
    int, typer.Option(help="Campaign seed (positions and trial seeds).", min=0, max=SEED_MAX)
]
WorkersOpt = Annotated[
    int | None,
    typer.Option(help="Local worker processes [default: the available CPUs].", min=1),
]
SchedulerOpt = Annotated[
    str | None, typer.Option(help="Dask scheduler address, scheduler file, or 'local'.")
]
RealismOpt = Annotated[str | None, typer.Option(help="ideal | paper")]
PerceptionOpt = Annotated[str | None, typer.Option(help="vision | oracle")]
ConfigOpt = Annotated[Path | None, typer.Option(help="TOML config file.")]
ResumeOpt = Annotated[bool, typer.Option("--resume", help=RESUME_HELP)]
QuietOpt = Annotated[bool, typer.Option("--quiet", help=QUIET_HELP)]


def fail(msg: str) -> None:
    """One line on stderr, exit code 2."""
    typer.echo(f"naograsp: error: {msg}", err=True)
    raise typer.Exit(code=2)


def note(msg: str) -> None:
    typer.echo(f"naograsp: {msg}", err=True)


@contextlib.contextmanager
def _bad_input() -> Iterator[None]:
    """Turn the validation layer's and the campaign engine's refusals into ``fail``."""
    from naograsp.campaign import CampaignError
    from naograsp.campaign.store import CampaignLocked
    from naograsp.experiment.config import ConfigError

    try:
        yield
    except (ConfigError, CampaignError, CampaignLocked) as e:
        fail(str(e).splitlines()[0])


def _load(config: Path | None, cube_x: float | None = None, cube_y: float | None = None, **over):
    """The validated config: ``config`` (None: defaults) with the command line's overrides
    (``trial=`` / ``campaign=`` dicts; None values are not overrides)."""
    from naograsp.experiment.config import load_config

    with _bad_input():
        return load_config(config, over, cube_x=cube_x, cube_y=cube_y, option_names=OPTION_NAMES)


def _version(value: bool) -> None:
    if value:
        from naograsp import __version__

        typer.echo(f"naograsp {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option(
            "--version", help="Print the version and exit.", callback=_version, is_eager=True
        ),
    ] = False,
) -> None:
    """Simulated vision-based grasping with the Nao humanoid."""


@app.command()
def scene(
    out: Annotated[Path, typer.Option(help="Directory for the PNGs.")] = Path("results/scene"),
    config: ConfigOpt = None,
    cube_x: Annotated[
        float | None, typer.Option(help="Cube x in F_n (m) [default: the config's].")
    ] = None,
    cube_y: Annotated[
        float | None, typer.Option(help="Cube y in F_n (m) [default: the config's].")
    ] = None,
) -> None:
    """Render the setup: the bottom camera's image and a third-person view (PNGs)."""
    from naograsp.experiment.preflight import check_output_dir

    cfg = _load(config, cube_x, cube_y)
    with _bad_input():
        check_output_dir(out)
    import math

    from naograsp.experiment.scene_views import write_scene

    paths, cube = write_scene(cfg, out)
    yaw = math.degrees(math.atan2(cube[1, 0], cube[0, 0]))
    typer.echo(f"cube at ({cube[0, 3]:.3f}, {cube[1, 3]:.3f}) m, yaw {yaw:.1f} deg (F_n)")
    for p in paths:
        typer.echo(str(p))


@app.command()
def trial(
    method: Annotated[str | None, typer.Option(help=METHOD_HELP)] = None,
    cube_x: Annotated[
        float | None, typer.Option(help="Cube x in F_n (m), forward [default: 0.0].")
    ] = None,
    cube_y: Annotated[
        float | None, typer.Option(help="Cube y in F_n (m), left [default: -0.10].")
    ] = None,
    seed: Annotated[
        int | None, typer.Option(help="Seed of the trial's random generator [default: 0].")
    ] = None,
    realism: Annotated[str | None, typer.Option(help="ideal | paper  [default: ideal]")] = None,
    perception: Annotated[
        str | None, typer.Option(help="vision | oracle (ground truth, labelled)  [default: vision]")
    ] = None,
    gain: Annotated[
        str | None,
        typer.Option(help="mbt: exponential | switching | adaptive  [default: exponential]"),
    ] = None,
    config: ConfigOpt = None,
    out: Annotated[Path, typer.Option(help="Output directory.")] = Path("runs/trial"),
    video: Annotated[
        bool, typer.Option("--video", help="Write video.mp4 (camera + third person).")
    ] = False,
) -> None:
    """Run one grasp trial and write trial.json, trace.csv, plots and frames."""
    from naograsp.experiment.preflight import check_output_dir

    trial_over = dict(method=method, seed=seed, realism=realism, perception=perception, gain=gain)
    cfg = _load(config, cube_x, cube_y, trial=trial_over)
    with _bad_input():
        check_output_dir(out)
    from naograsp.experiment.config import trial_settings
    from naograsp.experiment.trial import run_trial, write_outputs

    result = run_trial(trial_settings(cfg), record_video=video)
    write_outputs(result, out)
    r = result.record
    ct = r.get("converge_time_s")
    if isinstance(ct, dict):
        ct_s = ", ".join(f"{k} {'-' if v is None else f'{v:.2f} s'}" for k, v in ct.items())
    else:
        ct_s = f"{ct:.2f} s" if ct is not None else "-"
    typer.echo(
        f"{r['method']}{'/' + r['gain'] if r.get('gain') else ''} cube {tuple(r['cube_xy'])} "
        f"seed {r['seed']} [{r['realism']}, {r['perception']}]: {r['outcome'].upper()} "
        f"in {r['sim_time_s']:.1f} s sim ({r['run_wall_s']:.1f} s wall); converge {ct_s}"
        + (f"; {r['error']}" if r.get("error") else "")
    )
    typer.echo(f"results in {out}/")


@app.command("table-plane")
def table_plane(
    n: Annotated[int, typer.Option(help="Number of seeds.", min=1, max=10000)] = 50,
    realism: Annotated[str, typer.Option(help="ideal | paper")] = "paper",
    seed: Annotated[int, typer.Option(help="First seed.", min=0, max=SEED_MAX)] = 0,
    out: Annotated[Path, typer.Option(help="CSV of per-seed deviations.")] = Path(
        "runs/table_plane.csv"
    ),
) -> None:
    """Table-plane-from-the-feet study: deviation between estimated and true table normal."""
    from naograsp.experiment.preflight import check_output_file
    from naograsp.robot.realism import PROFILES

    if realism not in PROFILES:
        fail(f"--realism: unknown profile {realism!r}; choose one of: {', '.join(PROFILES)}")
    with _bad_input():
        check_output_file(out)
    import numpy as np
    import pandas as pd

    from naograsp.experiment.table_plane_study import table_plane_study

    values = table_plane_study(n, realism, seed)
    out.parent.mkdir(parents=True, exist_ok=True)
    pd.DataFrame({"seed": range(seed, seed + n), "table_normal_error_deg": values}).to_csv(
        out, index=False
    )
    v = np.asarray(values)
    typer.echo(
        f"table normal deviation over {n} seeds [{realism}]: "
        f"{v.mean():.2f} ± {v.std(ddof=1) if n > 1 else 0.0:.2f} deg "
        f"(paper 000: 4.8 ± 1.6 deg); per seed: {out}"
    )


@app.command()
def bench(
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON only.")] = False,
    repeats: Annotated[
        int, typer.Option(help="Timing repeats (median reported).", min=1, max=1000)
    ] = 5,
    trials: Annotated[
        bool, typer.Option(help="Also time one default trial of each method.")
    ] = True,
) -> None:
    """Measure this machine: physics step, render rate, perception and control cost, trials."""
    from naograsp.experiment.bench import run_bench

    res = run_bench(repeats=repeats, with_trials=trials)
    if as_json:
        typer.echo(json.dumps(res, indent=2))
    else:
        for k, v in res.items():
            typer.echo(f"{k:>24}: {v}")


def _campaign_preflight(
    outs: list[Path], out_option: Path, resume: bool, workers: int | None, scheduler: str | None
) -> int:
    """Checks shared by the campaign commands, cheapest first; the number of workers to use."""
    from naograsp.campaign import store
    from naograsp.experiment.preflight import check_output_dir, check_scheduler, resolve_workers

    with _bad_input():
        check_output_dir(out_option)
        for d in outs:
            if d.is_dir():
                check_output_dir(d)
            if not resume and d.is_dir() and store.load_done(d):
                fail(
                    f"--out: {d} already holds a campaign; pass --resume to complete it or "
                    "choose another directory"
                )
        n, capped = resolve_workers(workers, scheduler)
        check_scheduler(scheduler)
    if capped:
        note(capped)
    return n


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
    out: Annotated[Path, typer.Option(help="Output directory.")] = Path("runs/sweep"),
    resume: ResumeOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Success map over cube positions (paper 000, Fig. 1(c)): trials.csv, success_map.png, summary.json."""
    if positions is not None and grid is not None:
        fail("--positions and --grid exclude each other: sample positions or lay a grid")
    cfg = _load(
        config,
        trial=dict(method=method, realism=realism, perception=perception),
        campaign=dict(positions=positions, repeats=repeats),
    )
    n_workers = _campaign_preflight([out], out, resume, workers, scheduler)
    from naograsp.experiment.studies import sweep_grid as run

    with _bad_input():
        summary = run(
            cfg,
            out,
            positions=None if grid else cfg.campaign.positions,
            grid=grid,
            repeats=cfg.campaign.repeats,
            seed=seed,
            workers=n_workers,
            scheduler=scheduler,
            resume=resume,
            quiet=quiet,
        )
    typer.echo(
        f"success {summary['k']}/{summary['n']} = {100 * summary['success_rate']:.0f} % "
        f"(95 % CI {100 * summary['ci_low']:.0f}-{100 * summary['ci_high']:.0f} %); "
        f"paper 000: 37/50 = 74 %; {out}/"
    )


@app.command("compare-gains")
def compare_gains(
    tasks: Annotated[
        str, typer.Option(help="Comma-separated tasks.")
    ] = "visibility,pregrasp,grasp",
    strategies: Annotated[
        str, typer.Option(help="Comma-separated strategies.")
    ] = "exponential,switching,adaptive",
    repeats: Annotated[int, typer.Option(help="Runs per strategy.", min=1, max=1000)] = 40,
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
    out: Annotated[Path, typer.Option(help="Output directory.")] = Path("runs/gains"),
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
    cfg = _load(config, trial=dict(method="mbt", realism=realism, perception=perception))
    n_workers = _campaign_preflight([out], out, resume, workers, scheduler)
    from naograsp.experiment.studies import compare_gains as run

    with _bad_input():
        run(
            cfg,
            out,
            tasks=t,
            strategies=s,
            repeats=repeats,
            perception=cfg.trial.perception,
            seed=seed,
            workers=n_workers,
            scheduler=scheduler,
            resume=resume,
            quiet=quiet,
        )
    typer.echo((out / "table2.md").read_text())


@app.command("compare-methods")
def compare_methods(
    methods: Annotated[
        str,
        typer.Option(
            help="Comma-separated methods: virtual-thumb, mbt, an installed plugin "
            "(entry-point group naograsp.methods) or module:Class."
        ),
    ] = "virtual-thumb,mbt",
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
    out: Annotated[Path, typer.Option(help="Output directory.")] = Path("runs/compare"),
    resume: ResumeOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Several methods on the same cubes and seeds: success maps, Wilson CIs, paired McNemar
    tests, time to grasp, outcomes; trials.csv and compare.md."""
    from naograsp.experiment.compare_methods import ComparisonError, check_methods
    from naograsp.experiment.config import load_config

    names = tuple(m.strip() for m in methods.split(",") if m.strip())
    if positions is not None and grid is not None:
        fail("--positions and --grid exclude each other: sample positions or lay a grid")
    try:
        check_methods(names)
    except ComparisonError as e:
        fail(str(e))
    trial = dict(realism=realism, perception=perception, gain=gain)
    campaign = dict(positions=positions, repeats=repeats)
    cfg = _load(config, trial=trial, campaign=campaign)
    with _bad_input():  # each method's name and config section, by the method's own model
        for m in names:
            over = {"trial": {**trial, "method": m}, "campaign": campaign}
            load_config(config, over, option_names={**OPTION_NAMES, "trial.method": "--methods"})
    n_workers = _campaign_preflight([out], out, resume, workers, scheduler)
    from naograsp.experiment.compare_methods import compare_methods as run

    with _bad_input():
        res = run(
            cfg,
            out,
            names,
            positions=None if grid else cfg.campaign.positions,
            grid=grid,
            repeats=cfg.campaign.repeats,
            seed=seed,
            workers=n_workers,
            scheduler=scheduler,
            resume=resume,
            quiet=quiet,
        )
    for m, s in res["per_method"].items():
        typer.echo(
            f"{m}: {s['k']}/{s['n']} = {100 * s['success_rate']:.0f} % "
            f"(95 % CI {100 * s['ci_low']:.0f}-{100 * s['ci_high']:.0f} %)"
        )
    for p in res["pairs"]:
        typer.echo(
            f"{p['a']} vs {p['b']}: only {p['a']} {p['a_only']}, only {p['b']} {p['b_only']}, "
            f"McNemar exact p = {p['p']:.4g}"
        )
    typer.echo(f"report: {out / 'compare.md'}")


@app.command()
def reproduce(
    quick: Annotated[bool, typer.Option("--quick", help="Fewer trials: a few minutes.")] = False,
    out: Annotated[Path, typer.Option(help="Report directory.")] = Path("runs/reproduce"),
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
    cfg = _load(config)
    from naograsp.experiment.reproduce import CAMPAIGNS, ReproducePlan, check_reproduction
    from naograsp.experiment.reproduce import reproduce as run

    n_workers = _campaign_preflight(
        [out / name for name in CAMPAIGNS], out, resume, workers, scheduler
    )
    plan = ReproducePlan.quick() if quick else ReproducePlan.full()
    with _bad_input():
        check_reproduction(cfg, out, plan, resume=resume)  # a --resume of other settings
        path = run(
            cfg, out, plan, workers=n_workers, scheduler=scheduler, resume=resume, quiet=quiet
        )
    typer.echo(f"report: {path}")


@app.command()
def report(
    directory: Annotated[Path, typer.Argument(help="A reproduce output directory.")],
) -> None:
    """Rebuild the report's tables and figures from the per-trial records (trials/*.json)."""
    from naograsp.experiment.preflight import check_output_dir
    from naograsp.experiment.reproduce import ReportError, build_report

    if not directory.is_dir():
        fail(f"DIRECTORY: {directory} is not a directory")
    with _bad_input():
        check_output_dir(directory, "DIRECTORY")
    try:
        typer.echo(f"report: {build_report(directory)}")
    except ReportError as e:
        fail(str(e))


# ------------------------------------------------------------------------------------------
# Entry point
# ------------------------------------------------------------------------------------------


def _one_line(text: str) -> str:
    return " ".join(text.split())


def main(argv: list[str] | None = None) -> int:
    """``naograsp``: run the app, with typer's own parsing errors as one line and exit code 2
    (instead of a framed multi-line box)."""
    try:
        rv: Any = app(args=argv, prog_name="naograsp", standalone_mode=False)
    except typer.Abort:
        typer.echo("naograsp: aborted", err=True)
        return 130
    except Exception as e:  # the framework's UsageError family: duck-typed across typer versions
        if not (hasattr(e, "format_message") and hasattr(e, "exit_code")):
            raise
        if type(e).__name__ == "NoArgsIsHelpError":  # `naograsp` alone: the help, exit 2
            typer.echo(e.format_message(), err=True)
            return int(e.exit_code)
        typer.echo(f"naograsp: error: {_one_line(e.format_message())}", err=True)
        return int(e.exit_code)
    return rv if isinstance(rv, int) else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
