"""``naograsp serve-naoqi``: one trial's world (table, cube, realism, seed), served as a NAOqi
robot in real time (``naograsp.sim.naoqi_server``) until SIGINT / SIGTERM or ``duration_s``.

The world is set up as a trial sets it up (``experiment.trial.set_up_world``: the table's tilt
and the robot's realism drawn from the seed's streams); the robot starts in ``SitReady``. The log (one line per event, ``serve-naoqi: ...``) says where the server listens,
each camera subscription, the scored outcome (``truth {json}``) whenever the last subscription
ends and when the server stops, and the real-time factor it kept.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Callable
from typing import Any

from naograsp.experiment.trial import TrialSettings, set_up_world


class _NoMethod:
    """No method is known when the server starts: the robot starts in the start posture alone
    (a client sets up its method's start pose itself)."""

    name = "none"


def _log(line: str) -> None:
    print(line, file=sys.stdout, flush=True)


def serve_naoqi(
    settings: TrialSettings,
    host: str = "127.0.0.1",
    port: int = 9559,
    duration_s: float | None = None,
    log: Callable[[str], None] = _log,
    ready: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Serve ``settings``' world at ``tcp://host:port`` (port 0: a free one) until stopped; the
    truth at the end. ``ready(address)`` is called once the services are registered."""
    import qi.logging

    from naograsp.sim.naoqi_server import SimNaoServer, serve

    qi.logging.setLevel(qi.logging.ERROR)  # LibQi's info lines would interleave with ours
    sim = set_up_world(settings, _NoMethod())
    robot = sim.robot
    server = SimNaoServer(robot, sim.truth, settings.lift_success_m, log)
    server.warm_up()  # the bottom camera's renderer (what a client subscribes), before the clock
    session, where = serve(server, f"tcp://{host}:{port}")
    x, y = settings.scene.cube_xy
    log(
        f"serve-naoqi: listening on {where} (ALMotion, ALVideoDevice): realism "
        f"{settings.realism}, cube at ({x:.3f}, {y:.3f}) m, seed {settings.seed}"
    )
    if ready is not None:
        ready(where)
    old = {}
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            old[sig] = signal.signal(sig, lambda *_: server.stop_event.set())
    try:
        server.run(duration_s)
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)
        truth = server.log_truth("server stopped")
        rtf = server.real_time_factor() or 0.0
        log(
            f"serve-naoqi: stopped after {server.cycles} periods ({robot.time:.2f} s simulated), "
            f"real-time factor {rtf:.3f}, {server.late_cycles} late resets, "
            f"{server.clipped_commands} received angles beyond a joint limit"
        )
        session.close()
    return truth
