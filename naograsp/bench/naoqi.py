"""`naograsp bench` figures of the NAOqi transport: the simulated Nao served by ``naograsp
serve-naoqi`` in a process of its own on a free loopback port, driven by a ``NaoqiRobot`` from
this one (LibQi's real transport, as a client on the robot's network would be).

* ``getangles_ms``: one ``ALMotion.getAngles(body, True)`` round trip (25 joints);
* ``frame_ms``: one 320x240 RGB frame, ``getImageRemote`` through to the decoded array;
* ``served_rtf``: simulated over wall time of the served simulation over its run (its own log's
  figure), while this process calls it; 1.0 is real time;
* ``getangles_idle_ms``, ``frame_idle_ms``: the same calls to services that only answer (no
  simulation in their process): LibQi's transport alone, what the served robot's figures add to.

Round trips: the median over ``repeats`` of the mean of a batch of calls.
"""

from __future__ import annotations

import os
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

SERVE_S = 8.0  # chosen: long enough for the batches below and a stable real-time factor
_ADDRESS = re.compile(r"listening on (tcp://\S+) ")
_RTF = re.compile(r"real-time factor ([0-9.]+)")


def naoqi_available() -> bool:
    try:
        import qi  # noqa: F401
    except ImportError:
        return False
    return True


def _batch_ms(fn, n: int, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(n):
            fn()
        times.append((time.perf_counter() - t) / n)
    return 1e3 * statistics.median(times)


# A process serving an ALMotion that only answers getAngles (the transport's own cost).
_IDLE_SERVER = """
import sys, time, qi, qi.logging
qi.logging.setLevel(qi.logging.SILENT)
class ALMotion:
    @qi.bind(qi.List(qi.Float), (qi.Dynamic, qi.Bool))
    def getAngles(self, names, useSensors):
        return [0.0] * len(names)
FRAME = bytes(320 * 240 * 3)
class ALVideoDevice:
    @qi.bind("(iiiiiiriffff)", (qi.String,))
    def getImageRemote(self, name):
        return [320, 240, 3, 11, 0, 0, FRAME, 1, 0.5, 0.4, -0.5, -0.4]
s = qi.Session()
s.listenStandalone("tcp://127.0.0.1:0")
s.registerService("ALMotion", ALMotion())
s.registerService("ALVideoDevice", ALVideoDevice())
print(s.endpoints()[0], flush=True)
sys.stdin.read()
"""


def idle_figures(repeats: int = 5) -> dict[str, float]:
    """``getangles_idle_ms`` and ``frame_idle_ms`` (module docstring)."""
    import qi

    from naograsp.robot.naoqi import JOINTS, decode_image, silence_qi_log

    silence_qi_log()
    proc = subprocess.Popen(
        [sys.executable, "-c", _IDLE_SERVER],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    assert proc.stdout is not None and proc.stdin is not None
    try:
        url = proc.stdout.readline().strip()
        s = qi.Session()
        s.connect(url)
        motion, video = s.service("ALMotion"), s.service("ALVideoDevice")
        names = list(JOINTS)
        out = {
            "getangles_idle_ms": _batch_ms(lambda: motion.getAngles(names, True), 100, repeats),
            "frame_idle_ms": _batch_ms(
                lambda: decode_image(video.getImageRemote("x")), 20, repeats
            ),
        }
        s.close()
    finally:
        proc.stdin.close()
        proc.wait(10)
    return {k: round(v, 3) for k, v in out.items()}


def naoqi_figures(repeats: int = 5, serve_s: float = SERVE_S) -> dict[str, Any]:
    """The three figures (module docstring), from a served simulation of ``serve_s`` seconds."""
    from naograsp.robot.naoqi import JOINTS, NaoqiRobot

    root = str(Path(__file__).resolve().parents[2])
    env = dict(os.environ)
    env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
    cmd = [sys.executable, "-m", "naograsp.cli", "serve-naoqi", "--port", "0"]
    proc = subprocess.Popen(
        [*cmd, "--duration", str(serve_s)],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        env=env,
    )
    assert proc.stdout is not None
    try:
        url = None
        for line in proc.stdout:  # its first line says where it listens
            m = _ADDRESS.search(line)
            if m:
                url = m.group(1)
                break
        if url is None:
            raise RuntimeError("bench: serve-naoqi did not start")
        with NaoqiRobot(url) as robot:
            robot.get_image()  # the subscription and its first frame
            out = {
                "getangles_ms": round(_batch_ms(lambda: robot.get_angles(JOINTS), 100, repeats), 3),
                "frame_ms": round(_batch_ms(robot.get_image, 20, repeats), 3),
            }
        rest = proc.communicate(timeout=serve_s + 60)[0]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
    m = _RTF.search(rest)
    out["served_rtf"] = float(m.group(1)) if m else None
    out.update(idle_figures(repeats))
    return out
