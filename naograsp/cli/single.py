"""The commands of one trial or one machine: `scene`, `trial`, `table-plane`, `bench`."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from naograsp.cli.app import (
    METHOD_HELP,
    SEED_MAX,
    ConfigOpt,
    CubeXOpt,
    CubeYOpt,
    app,
    bad_input,
    fail,
    load,
    path_option,
    with_mbt_init,
)


@app.command()
def scene(
    out: Annotated[Path, path_option("Directory for the PNGs.")] = Path("results/scene"),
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

    cfg = load(config, cube_x, cube_y)
    with bad_input():
        check_output_dir(out)
    import math

    from naograsp.experiment.scene_views import write_scene

    paths, cube = write_scene(cfg, out)
    yaw = math.degrees(math.atan2(cube[1, 0], cube[0, 0]))
    typer.echo(f"cube at ({cube[0, 3]:.3f}, {cube[1, 3]:.3f}) m, yaw {yaw:.1f} deg (F_n)")
    for p in paths:
        typer.echo(str(p))


MbtInitOpt = Annotated[
    str | None,
    typer.Option(
        "--mbt-init",
        help="mbt: the tracker's first pose, clicks (the user's) | auto (blob -> corners -> "
        "PnP)  [default: the config's, clicks]",
    ),
]
RobotOpt = Annotated[
    str | None,
    typer.Option(
        help="Run on a NAOqi robot at tcp://HOST:PORT (a Nao, or naograsp serve-naoqi) "
        "instead of the simulator."
    ),
]
ClicksOpt = Annotated[
    Path | None,
    typer.Option(help="With --robot, mbt: the user's clicks of the cube's corners (JSON)."),
]


@app.command()
def trial(
    method: Annotated[str | None, typer.Option(help=METHOD_HELP)] = None,
    cube_x: CubeXOpt = None,
    cube_y: CubeYOpt = None,
    seed: Annotated[
        int | None, typer.Option(help="Seed of the trial's random generator [default: 0].")
    ] = None,
    realism: Annotated[
        str | None, typer.Option(help="ideal | paper | paper:EFFECT+...  [default: ideal]")
    ] = None,
    perception: Annotated[
        str | None, typer.Option(help="vision | oracle (ground truth, labelled)  [default: vision]")
    ] = None,
    gain: Annotated[
        str | None,
        typer.Option(help="mbt: exponential | switching | adaptive  [default: exponential]"),
    ] = None,
    config: ConfigOpt = None,
    out: Annotated[Path, path_option("Output directory.")] = Path("runs/trial"),
    video: Annotated[
        bool, typer.Option("--video", help="Write video.mp4 (camera + third person).")
    ] = False,
    mbt_init: MbtInitOpt = None,
    robot: RobotOpt = None,
    clicks: ClicksOpt = None,
) -> None:
    """Run one grasp trial and write trial.json, trace.csv, plots and frames. Exit code 0 for
    every outcome but sim_error (the method or the simulation raised: 1, the record written)."""
    if robot is not None:
        from naograsp.cli.robots import robot_trial

        robot_trial(robot, clicks, method, seed, realism, perception, gain, config, out, video,
                    mbt_init, cube_x, cube_y)  # fmt: skip
        return
    from naograsp.experiment.preflight import check_output_dir

    if clicks is not None:
        fail("--clicks: only with --robot (in simulation the user's clicks are simulated)")
    trial_over = dict(method=method, seed=seed, realism=realism, perception=perception, gain=gain)
    cfg = load(config, cube_x, cube_y, trial=trial_over)
    settings = with_mbt_init(cfg, mbt_init)
    with bad_input():
        check_output_dir(out)
    _simulated_trial(settings, out, video)


def _simulated_trial(settings, out: Path, video: bool) -> None:
    """The trial on the simulator, its files in ``out`` and its summary line; exit 1 when the
    method or the simulation raised (sim_error: the record is written all the same)."""
    from naograsp.experiment.trial import run_trial
    from naograsp.reports.trial_outputs import trial_summary, write_outputs

    result = run_trial(settings, record_video=video)
    write_outputs(result, out)
    typer.echo(trial_summary(result.record))
    typer.echo(f"results in {out}/")
    if result.record.get("outcome") == "sim_error":  # the method (or the simulation) raised
        typer.echo(
            f"naograsp: error: the trial raised {str(result.record.get('error')).splitlines()[0]} "
            f"(traceback in {out / 'trial.json'})",
            err=True,
        )
        raise typer.Exit(code=1)


@app.command("table-plane")
def table_plane(
    n: Annotated[int, typer.Option(help="Number of seeds.", min=1, max=10000)] = 50,
    realism: Annotated[
        str,
        typer.Option(
            help="ideal | paper, or a profile with some of its effects: paper:tilt+encoders"
        ),
    ] = "paper",
    seed: Annotated[int, typer.Option(help="First seed.", min=0, max=SEED_MAX)] = 0,
    out: Annotated[Path, path_option("CSV of per-seed deviations.")] = Path("runs/table_plane.csv"),
) -> None:
    """Table-plane-from-the-feet study: deviation between estimated and true table normal."""
    from naograsp.experiment.preflight import check_output_file
    from naograsp.robot.realism import get_profile

    try:
        get_profile(realism)  # a profile's name, or "<profile>:<effect>+<effect>" as for a trial
    except ValueError as e:
        fail(f"--realism: {e}")
    with bad_input():
        check_output_file(out)
    import numpy as np

    from naograsp.commands import table_plane as run
    from naograsp.paper_reference import PAPER000_TABLE_NORMAL_DEG, PAPER000_TABLE_NORMAL_STD_DEG

    v = np.asarray(run(n, realism, seed, out))
    typer.echo(
        f"table normal deviation over {n} seeds [{realism}]: "
        f"{v.mean():.2f} ± {v.std(ddof=1) if n > 1 else 0.0:.2f} deg "
        f"(paper 000: {PAPER000_TABLE_NORMAL_DEG} ± {PAPER000_TABLE_NORMAL_STD_DEG} deg); "
        f"per seed: {out}"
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
    naoqi: Annotated[
        bool,
        typer.Option(help="Also time the NAOqi transport against a served simulation (needs qi)."),
    ] = True,
) -> None:
    """Measure this machine: physics step, render rate, perception and control cost, trials,
    and (with qi) the NAOqi transport: getAngles, one 320x240 frame, the served real-time factor."""
    from naograsp.bench.run import run_bench

    res = run_bench(repeats=repeats, with_trials=trials, with_naoqi=naoqi)
    if as_json:
        typer.echo(json.dumps(res, indent=2))
    else:
        for k, v in res.items():
            typer.echo(f"{k:>24}: {v}")
