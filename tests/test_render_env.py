"""Mesa's software rasteriser renders in the calling thread in every process (sim.render.RENDER_ENV)
unless the user chose otherwise: the variable must be set before the process's first GL context
for Mesa to read it."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

CHILD = """
import os
from naograsp.sim.world import SimWorld
img = SimWorld().render("CameraBottom", 80, 60)
assert img.shape == (60, 80, 3) and img.any()
print(os.environ.get("LP_NUM_THREADS"), len(os.listdir("/proc/self/task")))
"""


def _child(user_value: str | None) -> tuple[str, int]:
    env = {k: v for k, v in os.environ.items() if k != "LP_NUM_THREADS"}
    if user_value is not None:
        env["LP_NUM_THREADS"] = user_value
    out = subprocess.run(
        [sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr[-2000:]
    value, threads = out.stdout.split()[-2:]
    return value, int(threads)


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_the_renderer_runs_in_the_calling_thread_unless_the_user_sets_threads():
    value, threads = _child(None)
    user_value, user_threads = _child("2")
    assert value == "0"  # set by naograsp, before the context
    assert user_value == "2"  # the user's value kept
    assert threads < user_threads  # Mesa read it: no rasteriser threads of its own
