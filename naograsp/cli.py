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
    method: Annotated[str, typer.Option(help="virtual-thumb | mbt")] = "virtual-thumb",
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
    ct_s = json.dumps(ct) if isinstance(ct, dict) else (f"{ct:.2f} s" if ct is not None else "-")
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

    from naograsp.perception.table_plane import table_plane_study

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


def main() -> None:  # pragma: no cover
    sys.exit(app())


if __name__ == "__main__":  # pragma: no cover
    main()
