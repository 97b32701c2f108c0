"""The commands about a NAOqi robot: ``serve-naoqi`` (the simulator served as one)."""

from __future__ import annotations

from typing import Annotated

import typer

from naograsp.cli.app import SEED_MAX, ConfigOpt, app, fail, load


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
    cube_x: Annotated[
        float | None, typer.Option(help="Cube x in F_n (m), forward [default: 0.0].")
    ] = None,
    cube_y: Annotated[
        float | None, typer.Option(help="Cube y in F_n (m), left [default: -0.10].")
    ] = None,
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
