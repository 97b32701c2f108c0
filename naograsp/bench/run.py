"""`naograsp bench`: the figures users ask about their machine (medians of several runs)."""

from __future__ import annotations

import statistics
import time
from typing import Any

from naograsp.sim.scene import SceneConfig
from naograsp.sim.world import SimWorld


def _median_rate(fn, n: int, repeats: int) -> float:
    """Median over `repeats` of the mean time per call (s) of n calls."""
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(n):
            fn()
        times.append((time.perf_counter() - t) / n)
    return statistics.median(times)


def physics_step_us(world: SimWorld, repeats: int = 5) -> float:
    world.reset()
    return 1e6 * _median_rate(lambda: world.step(1), 500, repeats)


def render_fps(world: SimWorld, width: int = 320, height: int = 240, repeats: int = 5) -> float:
    world.render("CameraBottom", width, height)  # warm-up: context creation
    return 1.0 / _median_rate(lambda: world.render("CameraBottom", width, height), 100, repeats)


def run_bench(
    repeats: int = 5, with_trials: bool = True, with_naoqi: bool = True
) -> dict[str, Any]:
    world = SimWorld(SceneConfig())
    res: dict[str, Any] = {
        "physics_step_us": round(physics_step_us(world, repeats), 2),
        "render_fps_320x240": round(render_fps(world, repeats=repeats), 1),
    }
    from naograsp.methods.virtual_thumb import VirtualThumbConfig
    from naograsp.perception.blob import BlobConfig, detect_blob

    # The blob detector on the view the virtual thumb servos from (its head pose), the cube seen.
    vt = VirtualThumbConfig()
    world.reset(start_joints={"HeadYaw": vt.head_yaw, "HeadPitch": vt.head_pitch})
    world.step(100)
    img = world.render(vt.camera, 320, 240)
    blob_cfg = BlobConfig()
    if detect_blob(img, blob_cfg) is None:
        raise RuntimeError("bench: no blob in the virtual thumb's view of the default scene")
    res["blob_ms"] = round(1e3 * _median_rate(lambda: detect_blob(img, blob_cfg), 200, repeats), 3)
    from naograsp.bench.tracker import tracker_ms

    res["tracker_ms"] = round(tracker_ms(world, repeats), 3)
    from naograsp.bench.trials import control_ms

    res["control_ms"] = round(control_ms(repeats), 3)
    from naograsp.bench.engine import engine_cost

    # the campaign engine's own cost per trial (null trials, serial; bench/bench_engine.py scales
    # it to 100 000 trials, 2 workers and Dask)
    res["engine_us_per_trial"] = round(engine_cost(2000)["engine_us_per_trial"], 1)
    if with_trials:
        from naograsp.bench.trials import trial_figures

        res.update(trial_figures(repeats=3))
    from naograsp.bench.naoqi import naoqi_available, naoqi_figures

    if with_naoqi and naoqi_available():  # the served simulation over LibQi's loopback transport
        res["naoqi"] = naoqi_figures(repeats)
    return res
