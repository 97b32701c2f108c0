"""Where the model-based trial's time goes beyond its floor: the default mbt trial (seeds 0..2,
as ``naograsp bench``), each stage of its 20 Hz loop timed by a wrapper (the tracker through the
pose source, the perception bookkeeping, the visibility task, the arm's tasks), and the
first-touch cost of one cycle's first 4x4 product against the identical product right after it.

    python bench/mbt_loop_split.py [--trials 6]

Prints one JSON line: medians over the trials, ms per trial (``over``: wall minus physics and
rendering; ``ratio``: their quotient), and the two products' mean µs per call. The wrappers
cost a little themselves (~1 µs a call): the ratio is a few hundredths above ``naograsp bench``'s.
"""

import argparse
import collections
import json
import os
import statistics
import time

os.environ.setdefault("MUJOCO_GL", "egl")

from naograsp.experiment import trial as T  # noqa: E402
from naograsp.methods.mbt import arm, head, perception, run  # noqa: E402

acc: dict[str, float] = collections.defaultdict(float)
calls: dict[str, int] = collections.defaultdict(int)


def _timed(owner, name: str, key: str) -> None:
    fn = getattr(owner, name)

    def wrapper(*args, **kwargs):
        t = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            acc[key] += time.perf_counter() - t
            calls[key] += 1

    setattr(owner, name, wrapper)


def _first_and_second_product(perceive):
    """``Perception.perceive`` preceded by its own first product ``tMc @ cMo`` timed, then the
    same product again (the result is not used: the method's arithmetic is untouched)."""

    def wrapper(self, t, est):
        H = self.kin.se3(self.setup.cam_frame).homogeneous
        a = time.perf_counter()
        H @ est.cMo
        b = time.perf_counter()
        H @ est.cMo
        c = time.perf_counter()
        acc["first_product"] += b - a
        acc["second_product"] += c - b
        calls["product"] += 1
        return perceive(self, t, est)

    return wrapper


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=6)
    n = ap.parse_args().trials
    if n < 1:
        ap.error("--trials must be >= 1")
    _timed(run.MbtRun, "_estimate", "tracker")
    _timed(perception.Perception, "perceive", "perception")
    perception.Perception.perceive = _first_and_second_product(perception.Perception.perceive)
    _timed(head.HeadTask, "step", "head")
    _timed(arm.ArmPhases, "step", "arm")
    T.run_trial(T.TrialSettings(method="mbt"))  # warm-up: models, renderer, kernels
    rows = []
    for s in range(n):
        acc.clear()
        calls.clear()
        rec = T.run_trial(T.TrialSettings(method="mbt", seed=s % 3)).record
        floor = rec["physics_wall_s"] + rec["render_wall_s"] + rec.get("noise_wall_s", 0.0)
        row = {k: 1e3 * acc[k] for k in ("tracker", "perception", "head", "arm")}
        row["over"] = 1e3 * (rec["run_wall_s"] - floor)
        row["ratio"] = rec["run_wall_s"] / floor
        row["first_product_us"] = 1e6 * acc["first_product"] / max(calls["product"], 1)
        row["second_product_us"] = 1e6 * acc["second_product"] / max(calls["product"], 1)
        rows.append(row)
    print(json.dumps({k: round(statistics.median(r[k] for r in rows), 3) for k in rows[0]}))


if __name__ == "__main__":
    main()
