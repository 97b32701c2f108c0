"""Physics step cost and render rate of the default scene (medians of several runs).

python bench/bench_sim.py [--repeats 7]
"""

import argparse

import naograsp  # noqa: F401  (sets MUJOCO_GL for headless machines)
from naograsp.bench.run import physics_step_us, render_fps
from naograsp.sim.world import SimWorld

if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    w = SimWorld()
    print(f"physics step: {physics_step_us(w, args.repeats):.1f} us (median of {args.repeats})")
    print(f"render 320x240: {render_fps(w, 320, 240, args.repeats):.0f} frames/s")
    print(f"render 640x480: {render_fps(w, 640, 480, args.repeats):.0f} frames/s")
