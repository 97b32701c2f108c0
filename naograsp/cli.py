"""The `naograsp` command line: a thin layer over the library API.

Bad input exits with code 2 and one line naming what is wrong, before any work is done and
without creating a results directory.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer

app = typer.Typer(
    help="Simulated vision-based grasping with the Nao humanoid: run trials, campaigns and the "
    "papers' figures.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def fail(msg: str) -> None:
    """One line on stderr, exit code 2."""
    typer.echo(f"naograsp: error: {msg}", err=True)
    raise typer.Exit(code=2)


def _load(config: Path | None, **trial_overrides):
    from naograsp.experiment.config import ConfigError, load_config

    try:
        return load_config(config, {"trial": trial_overrides})
    except ConfigError as e:
        fail(str(e))


@app.command()
def scene(
    out: Annotated[Path, typer.Option(help="Directory for the PNGs.")] = Path("results/scene"),
    config: Annotated[Path | None, typer.Option(help="TOML config file.")] = None,
    cube_x: Annotated[float | None, typer.Option(help="Cube x in F_n (m).")] = None,
    cube_y: Annotated[float | None, typer.Option(help="Cube y in F_n (m).")] = None,
) -> None:
    """Render the setup: the bottom camera's image and a third-person view (PNGs)."""
    xy = None if cube_x is None and cube_y is None else (cube_x or 0.0, cube_y or -0.10)
    cfg = _load(config, cube_xy=xy)
    from naograsp.experiment.scene_views import write_scene_views

    paths = write_scene_views(cfg, out)
    for p in paths:
        typer.echo(str(p))


@app.command()
def trial(
    method: Annotated[
        str | None, typer.Option(help="virtual-thumb | mbt  [default: virtual-thumb]")
    ] = None,
    cube_x: Annotated[float | None, typer.Option(help="Cube x in F_n (m), forward.")] = None,
    cube_y: Annotated[float | None, typer.Option(help="Cube y in F_n (m), left.")] = None,
    seed: Annotated[int | None, typer.Option(help="Seed of the trial's random generator.")] = None,
    realism: Annotated[str | None, typer.Option(help="ideal | paper")] = None,
    perception: Annotated[
        str | None, typer.Option(help="vision | oracle (ground truth, labelled)")
    ] = None,
    gain: Annotated[
        str | None, typer.Option(help="mbt: exponential | switching | adaptive")
    ] = None,
    config: Annotated[Path | None, typer.Option(help="TOML config file.")] = None,
    out: Annotated[Path, typer.Option(help="Output directory.")] = Path("runs/trial"),
    video: Annotated[
        bool, typer.Option("--video", help="Write video.mp4 (camera + third person).")
    ] = False,
) -> None:
    """Run one grasp trial and write trial.json, trace.csv, plots and frames."""
    xy = None
    if cube_x is not None or cube_y is not None:
        xy = (0.0 if cube_x is None else cube_x, -0.10 if cube_y is None else cube_y)
    cfg = _load(
        config,
        method=method,
        cube_xy=xy,
        seed=seed,
        realism=realism,
        perception=perception,
        gain=gain,
    )
    from naograsp.experiment.config import trial_settings
    from naograsp.experiment.trial import run_trial, write_outputs

    settings = trial_settings(cfg)
    result = run_trial(settings, record_video=video)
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
        f"in {r['sim_time_s']:.1f} s sim ({r['wall_s']:.1f} s wall); converge {ct_s}"
        + (f"; {r['error']}" if r.get("error") else "")
    )
    typer.echo(f"results in {out}/")


@app.command("table-plane")
def table_plane(
    n: Annotated[int, typer.Option(help="Number of seeds.", min=1)] = 50,
    realism: Annotated[str, typer.Option(help="ideal | paper")] = "paper",
    seed: Annotated[int, typer.Option(help="First seed.")] = 0,
    out: Annotated[Path, typer.Option(help="CSV of per-seed deviations.")] = Path(
        "runs/table_plane.csv"
    ),
) -> None:
    """Table-plane-from-the-feet study: deviation between estimated and true table normal."""
    from naograsp.robot.realism import PROFILES

    if realism not in PROFILES:
        fail(f"--realism: unknown profile {realism!r}; choose one of: {', '.join(PROFILES)}")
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
    repeats: Annotated[int, typer.Option(help="Timing repeats (median reported).", min=1)] = 5,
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


def _check_out_dir(out: Path, resume: bool) -> None:
    if out.exists() and any(out.iterdir()) and not resume and (out / "trials").exists():
        fail(
            f"--out: {out} already holds a campaign; pass --resume to complete it or choose another directory"
        )


def _workers(workers: int | None) -> int:
    import os

    return workers if workers is not None else (os.cpu_count() or 1)


@app.command("sweep-grid")
def sweep_grid(
    method: Annotated[
        str | None, typer.Option(help="virtual-thumb | mbt  [default: virtual-thumb]")
    ] = None,
    positions: Annotated[int | None, typer.Option(help="Sampled cube positions.", min=1)] = None,
    grid: Annotated[
        tuple[int, int] | None, typer.Option(help="Grid NX NY instead of sampling.")
    ] = None,
    repeats: Annotated[int, typer.Option(help="Trials per position.", min=1)] = 1,
    seed: Annotated[
        int, typer.Option(help="Campaign seed (positions and trial seeds).", min=0)
    ] = 0,
    workers: Annotated[
        int | None, typer.Option(help="Local worker processes (default: CPUs).", min=1)
    ] = None,
    scheduler: Annotated[
        str | None, typer.Option(help="Dask scheduler address, scheduler file, or 'local'.")
    ] = None,
    realism: Annotated[str | None, typer.Option(help="ideal | paper")] = None,
    perception: Annotated[str | None, typer.Option(help="vision | oracle")] = None,
    config: Annotated[Path | None, typer.Option(help="TOML config file.")] = None,
    out: Annotated[Path, typer.Option(help="Output directory.")] = Path("runs/sweep"),
    resume: Annotated[bool, typer.Option("--resume", help="Run only the missing trials.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
) -> None:
    """Success map over cube positions (paper 000, Fig. 1(c)): trials.csv, success_map.png, summary.json."""
    cfg = _load(config, method=method, realism=realism, perception=perception)
    _check_out_dir(out, resume)
    from naograsp.experiment.studies import sweep_grid as run

    n = positions if positions is not None else (None if grid else cfg.campaign.positions)
    summary = run(
        cfg,
        out,
        positions=n,
        grid=grid,
        repeats=repeats,
        seed=seed,
        workers=_workers(workers),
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
    repeats: Annotated[int, typer.Option(help="Runs per strategy.", min=1)] = 40,
    perception: Annotated[
        str | None, typer.Option(help="vision | oracle  [default: vision]")
    ] = None,
    seed: Annotated[int, typer.Option(help="Campaign seed.", min=0)] = 0,
    workers: Annotated[int | None, typer.Option(help="Local worker processes.", min=1)] = None,
    scheduler: Annotated[
        str | None, typer.Option(help="Dask scheduler address, file, or 'local'.")
    ] = None,
    realism: Annotated[str | None, typer.Option(help="ideal | paper")] = None,
    config: Annotated[Path | None, typer.Option(help="TOML config file.")] = None,
    out: Annotated[Path, typer.Option(help="Output directory.")] = Path("runs/gains"),
    resume: Annotated[bool, typer.Option("--resume")] = False,
    quiet: Annotated[bool, typer.Option("--quiet")] = False,
) -> None:
    """Convergence time per task and error regulation (paper 001, Table II)."""
    from naograsp.experiment.studies import STRATEGIES, TASKS

    t = tuple(x.strip() for x in tasks.split(",") if x.strip())
    s = tuple(x.strip() for x in strategies.split(",") if x.strip())
    for name, vals, known in (("--tasks", t, TASKS), ("--strategies", s, STRATEGIES)):
        bad = [v for v in vals if v not in known]
        if bad or not vals:
            fail(f"{name}: unknown {bad or 'empty'}; choose from {', '.join(known)}")
    cfg = _load(config, method="mbt", realism=realism, perception=perception)
    _check_out_dir(out, resume)
    from naograsp.experiment.studies import compare_gains as run

    run(
        cfg,
        out,
        tasks=t,
        strategies=s,
        repeats=repeats,
        perception=cfg.trial.perception,
        seed=seed,
        workers=_workers(workers),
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
    positions: Annotated[
        int | None, typer.Option(help="Sampled cube positions [default: 50]; not with --grid.")
    ] = None,
    grid: Annotated[
        tuple[int, int] | None, typer.Option(help="Grid NX NY over the region instead.")
    ] = None,
    repeats: Annotated[int, typer.Option(help="Trials per position and method.", min=1)] = 1,
    seed: Annotated[
        int, typer.Option(help="Campaign seed (positions and trial seeds).", min=0)
    ] = 0,
    workers: Annotated[
        int | None, typer.Option(help="Local worker processes (default: CPUs).", min=1)
    ] = None,
    scheduler: Annotated[
        str | None, typer.Option(help="Dask scheduler address, scheduler file, or 'local'.")
    ] = None,
    realism: Annotated[str | None, typer.Option(help="ideal | paper")] = None,
    perception: Annotated[str | None, typer.Option(help="vision | oracle")] = None,
    gain: Annotated[
        str | None, typer.Option(help="mbt: exponential | switching | adaptive")
    ] = None,
    config: Annotated[Path | None, typer.Option(help="TOML config file.")] = None,
    out: Annotated[Path, typer.Option(help="Output directory.")] = Path("runs/compare"),
    resume: Annotated[bool, typer.Option("--resume", help="Run only the missing trials.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
) -> None:
    """Several methods on the same cubes and seeds: success maps, Wilson CIs, paired McNemar
    tests, time to grasp, outcomes; trials.csv and compare.md."""
    from naograsp.experiment.compare_methods import ComparisonError, check_methods
    from naograsp.experiment.config import ConfigError, load_config

    names = tuple(m.strip() for m in methods.split(",") if m.strip())
    if positions is not None and grid is not None:
        fail("--positions and --grid exclude each other: sample positions or lay a grid")
    if positions is not None and positions < 1:
        fail(f"--positions: must be >= 1, got {positions}")
    if grid is not None and min(grid) < 1:
        fail(f"--grid: NX and NY must be >= 1, got {list(grid)}")
    over = dict(realism=realism, perception=perception, gain=gain)
    try:
        check_methods(names)
        cfg = load_config(config, {"trial": over})
        for m in names:  # each method's name and config section, by the method's own model
            load_config(config, {"trial": {**over, "method": m}})
    except (ComparisonError, ConfigError) as e:
        fail(str(e).replace("trial.method: ", "--methods: ", 1))
    _check_out_dir(out, resume)
    from naograsp.experiment.compare_methods import compare_methods as run

    n = positions if positions is not None else (None if grid else cfg.campaign.positions)
    res = run(
        cfg,
        out,
        names,
        positions=n,
        grid=grid,
        repeats=repeats,
        seed=seed,
        workers=_workers(workers),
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
    workers: Annotated[int | None, typer.Option(help="Local worker processes.", min=1)] = None,
    scheduler: Annotated[
        str | None, typer.Option(help="Dask scheduler address, file, or 'local'.")
    ] = None,
    config: Annotated[Path | None, typer.Option(help="TOML config file.")] = None,
    resume: Annotated[bool, typer.Option("--resume")] = False,
    quiet: Annotated[bool, typer.Option("--quiet")] = False,
) -> None:
    """Reproduce both papers: table-plane study, 50-position sweep, Table II; writes report.md."""
    cfg = _load(config)
    if out.exists() and (out / "sweep" / "trials").exists() and not resume:
        fail(
            f"--out: {out} already holds a reproduction; pass --resume or choose another directory"
        )
    from naograsp.experiment.reproduce import ReproducePlan
    from naograsp.experiment.reproduce import reproduce as run

    plan = ReproducePlan.quick() if quick else ReproducePlan.full()
    path = run(
        cfg, out, plan, workers=_workers(workers), scheduler=scheduler, resume=resume, quiet=quiet
    )
    typer.echo(f"report: {path}")


@app.command()
def report(
    directory: Annotated[Path, typer.Argument(help="A reproduce output directory.")],
) -> None:
    """Rebuild the report's tables and figures from its CSVs."""
    if not directory.is_dir():
        fail(f"{directory}: not a directory")
    from naograsp.experiment.reproduce import build_report

    typer.echo(f"report: {build_report(directory)}")


def main() -> None:  # pragma: no cover
    sys.exit(app())


if __name__ == "__main__":  # pragma: no cover
    main()
