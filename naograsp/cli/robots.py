"""The commands about a NAOqi robot: ``serve-naoqi`` (the simulator served as one) and
``snapshot``; ``trial --robot`` runs `robot_trial`."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from naograsp.cli.app import (
    SEED_MAX,
    ConfigOpt,
    CubeXOpt,
    CubeYOpt,
    app,
    fail,
    load,
    with_mbt_init,
)

EXIT_ROBOT_LOST = 3  # the robot stopped answering during the trial (the record says robot_lost)
EXIT_INTERRUPTED = 130  # Ctrl-C / SIGTERM during the trial (the record says interrupted)


def require_qi() -> None:
    """Exit 2 with one line when LibQi's Python bindings are not installed."""
    try:
        import qi  # noqa: F401
    except ImportError:
        fail("NAOqi needs LibQi's Python bindings: pip install 'naograsp[naoqi]'")


@app.command("serve-naoqi")
def serve_naoqi(
    host: Annotated[
        str, typer.Option(help="Address to listen on (loopback unless you say otherwise).")
    ] = "127.0.0.1",
    port: Annotated[
        int, typer.Option(help="TCP port (NAOqi's is 9559; 0: a free one).", min=0, max=65535)
    ] = 9559,
    realism: Annotated[str | None, typer.Option(help="ideal | paper  [default: ideal]")] = None,
    cube_x: CubeXOpt = None,
    cube_y: CubeYOpt = None,
    seed: Annotated[
        int | None,
        typer.Option(help="Seed of the realism draws [default: 0].", min=0, max=SEED_MAX),
    ] = None,
    config: ConfigOpt = None,
    duration: Annotated[
        float | None,
        typer.Option(help="Stop after this many seconds [default: at SIGINT / SIGTERM].", min=0),
    ] = None,
) -> None:
    """Serve the simulated Nao as a NAOqi robot (ALMotion, ALVideoDevice) in real time.

    Any NAOqi client can drive it, e.g. `naograsp trial --robot tcp://HOST:PORT`. The ground
    truth stays in the server: it logs the scored outcome ("truth {json}") when the last camera
    subscription ends and when it stops."""
    require_qi()
    if not host.strip():
        fail("--host: empty address")
    cfg = load(config, cube_x, cube_y, trial=dict(realism=realism, seed=seed))
    from naograsp.experiment.config import trial_settings
    from naograsp.experiment.serve import serve_naoqi as run

    settings = trial_settings(cfg)
    try:
        truth = run(settings, host=host, port=port, duration_s=duration)
    except RuntimeError as e:  # LibQi could not listen there (address in use, not local, ...)
        fail(f"--host/--port: cannot listen on tcp://{host}:{port}: {str(e).splitlines()[0]}")
    exit_now(0 if truth["outcome"] != "sim_error" else 1)


def exit_now(code: int) -> None:
    """Exit without the interpreter's teardown: LibQi's threads, still winding down after the
    session closed, can make it abort after everything was written ("terminate called without
    an active exception", exit code 134: once in the first six served sessions here)."""
    import os
    import sys

    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def _open_robot(url: str):
    """The robot at ``url``, open (exit 2 with one line if the address is bad, nothing answers
    there, or its stiffness is off). Done before the heavier checks (the config, the method):
    on a loaded machine their imports alone take seconds, and a wrong address exits 2 in < 5 s."""
    from naograsp.robot.naoqi import NaoqiRobot, RobotLost, RobotUnreachable, parse_url

    try:
        url = parse_url(url)
    except ValueError as e:
        fail(f"--robot: {e}")
    try:
        robot = NaoqiRobot(url)
    except RobotUnreachable as e:
        fail(f"--robot: {e}")
    try:
        joints = ("HeadYaw", "HeadPitch", "RShoulderPitch", "RShoulderRoll", "RElbowYaw",
                  "RElbowRoll", "RWristYaw", "RHand")  # fmt: skip
        low = [n for n, s in zip(joints, robot.get_stiffnesses(joints), strict=True) if s < 0.5]
    except (RobotLost, RuntimeError) as e:
        _fail_closing(robot, f"--robot: {url} does not answer ALMotion.getStiffnesses: {e}")
    if low:
        _fail_closing(
            robot,
            f"--robot: stiffness off on {', '.join(low)}: wake the robot up (ALMotion.wakeUp)",
        )
    return robot


def _fail_closing(robot, msg: str) -> None:
    """``fail`` with the robot closed first (nothing was commanded: only the session ends)."""
    robot.close()
    typer.echo(f"naograsp: error: {msg}", err=True)
    exit_now(2)


def robot_trial(
    url: str,
    clicks: Path | None,
    method: str | None,
    seed: int | None,
    realism: str | None,
    perception: str | None,
    gain: str | None,
    config: Path | None,
    out: Path,
    video: bool,
    mbt_init: str | None,
    cube_x: float | None,
    cube_y: float | None,
) -> None:
    """``naograsp trial --robot URL``: every check first (exit 2, one line), then the trial on the
    robot; its files as a simulated trial's. Exit 0 for a trial that ran to an outcome,
    ``EXIT_ROBOT_LOST`` or ``EXIT_INTERRUPTED`` with one line on stderr (the record written)."""
    require_qi()
    if video:
        fail("--video: not on a robot (there is no third-person view)")
    if realism is not None:
        fail("--realism: a robot is as real as it is")
    if cube_x is not None or cube_y is not None:
        fail("--cube-x/--cube-y: on a robot the cube is where you put it")
    if perception == "oracle":
        fail("--perception oracle: needs the simulator's ground truth")
    robot = _open_robot(url)
    try:
        settings, m, file_clicks = _robot_trial_checks(
            robot, clicks, method, seed, perception, gain, config, out, mbt_init
        )
    except typer.Exit as e:  # a check failed: the session ends before the exit
        robot.close()
        exit_now(int(e.exit_code))
    from naograsp.experiment.robot_trial import robot_summary, run_robot_trial
    from naograsp.reports.trial_outputs import write_outputs

    with robot:
        result = run_robot_trial(settings, robot, file_clicks, method=m)
    rec = result.record
    write_outputs(result, out)
    if rec["outcome"] == "robot_lost":
        typer.echo(f"naograsp: robot lost: {rec['error']}; record in {out}/trial.json", err=True)
        exit_now(EXIT_ROBOT_LOST)
    if rec["outcome"] == "interrupted":
        typer.echo(f"naograsp: interrupted; the arm held, record in {out}/trial.json", err=True)
        exit_now(EXIT_INTERRUPTED)
    typer.echo(robot_summary(rec))
    typer.echo(f"results in {out}/")
    exit_now(0)


def _robot_trial_checks(robot, clicks, method, seed, perception, gain, config, out, mbt_init):
    """The config, the method, the clicks and the output directory (``fail`` on the first
    problem); (settings, method, clicks)."""
    from naograsp.experiment.preflight import check_output_dir
    from naograsp.experiment.robot_trial import ClicksError, FileClicks, needs_clicks
    from naograsp.experiment.trial import build_method

    trial_over = dict(method=method, seed=seed, perception=perception, gain=gain)
    cfg = load(config, trial=trial_over)
    settings = with_mbt_init(cfg, mbt_init)
    if settings.perception == "oracle":
        fail("trial.perception = oracle: needs the simulator's ground truth")
    try:
        m = build_method(settings)
    except (ValueError, KeyError, ImportError) as e:
        fail(f"--method {settings.method}: {str(e).splitlines()[0]}")
    file_clicks = None
    if clicks is not None:
        try:
            file_clicks = FileClicks.load(clicks)
        except ClicksError as e:
            fail(str(e))
    elif needs_clicks(m, settings):
        fail("--method mbt on a robot needs --clicks FILE (the cube's corners) or --mbt-init auto")
    with bad_input_dir():
        check_output_dir(out)
    return settings, m, file_clicks


def bad_input_dir():
    from naograsp.cli.app import bad_input

    return bad_input()


@app.command()
def snapshot(
    robot: Annotated[str, typer.Option(help="The NAOqi robot, tcp://HOST:PORT.")],
    out: Annotated[Path, typer.Option(help="PNG of the bottom camera's view.")] = Path(
        "runs/snapshot.png"
    ),
    method: Annotated[
        str | None, typer.Option(help="Put the robot in this method's start pose first.")
    ] = None,
    config: ConfigOpt = None,
) -> None:
    """The bottom camera's image (320x240) from a method's start pose: the picture in which to
    click the cube's corners for `trial --robot --clicks FILE`."""
    require_qi()
    from naograsp.experiment.preflight import check_output_file

    cfg = load(config, trial=dict(method=method))
    with bad_input_dir():
        check_output_file(out)
    from naograsp.experiment.config import trial_settings
    from naograsp.experiment.robot_trial import START_SPEED_FRACTION, START_TIMEOUT_S, start_angles
    from naograsp.experiment.trial import build_method
    from naograsp.robot.naoqi import RobotLost

    m = build_method(trial_settings(cfg))
    r = _open_robot(robot)
    try:
        with r:
            err = r.move_to(start_angles(m), START_SPEED_FRACTION, START_TIMEOUT_S)
            img = r.get_image("CameraBottom", "320x240")
    except RobotLost as e:
        typer.echo(f"naograsp: robot lost: {e}", err=True)
        exit_now(EXIT_ROBOT_LOST)
    import cv2

    out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(out), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    typer.echo(f"{out} (start pose of {m.name}, {err:.3f} rad off)")
    exit_now(0)
