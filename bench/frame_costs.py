"""Per-frame costs of the simulated camera: the pixel noise of the `paper` profile (the table
draw against a float Gaussian per pixel) and one 320x240 render (CPU time; run it with and
without LP_NUM_THREADS=0 to see Mesa's threads).

    python bench/frame_costs.py [--repeats 5]

Prints one JSON line; every figure is the median over the repeats of 200 frames.
"""

import argparse
import json
import os
import statistics
import time

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")


def _ms(fn, repeats: int, clock=time.perf_counter) -> float:
    fn()
    runs = []
    for _ in range(repeats):
        t = clock()
        for _ in range(200):
            fn()
        runs.append((clock() - t) / 200 * 1e3)
    return round(statistics.median(runs), 3)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()
    from naograsp.robot.realism import PAPER
    from naograsp.sim.scene import SceneConfig
    from naograsp.sim.sim_robot import SimNao
    from naograsp.sim.world import SimWorld

    world = SimWorld(SceneConfig())
    world.reset()
    robot = SimNao(world, PAPER, np.random.default_rng(0))
    img = world.render("CameraBottom", 320, 240)
    rng, std = np.random.default_rng(1), PAPER.image_noise_std
    buf = np.empty(img.shape)

    def float_gaussian() -> np.ndarray:  # the previous model: clip(img + std z) per pixel
        rng.standard_normal(out=buf)
        return np.clip(img + std * buf, 0, 255).astype(np.uint8)

    out = {
        "noise_table_ms": _ms(lambda: robot._add_pixel_noise(img), a.repeats),
        "noise_float_gaussian_ms": _ms(float_gaussian, a.repeats),
        "render_cpu_ms": _ms(
            lambda: world.render("CameraBottom", 320, 240), a.repeats, time.process_time
        ),
        "LP_NUM_THREADS": os.environ.get("LP_NUM_THREADS"),
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
