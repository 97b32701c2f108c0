"""How much slower a trial runs when both cores are busy: the same trials in one process alone,
then in two processes at once (each its own copy of the same trials), alternated ``--rounds``
times so that a drift of the machine's speed hits both arms alike.

    python bench/core_contention.py [--rounds 3] [--trials 6] [--method virtual-thumb]

Prints per round the median trial wall time and physics + render time alone and in pairs, and
their ratio: the slowdown a second busy core inflicts on the first (shared caches, memory
bandwidth, or vCPUs that share a physical core). 2 workers can be at most 2 / slowdown faster
than one on this workload, whatever the campaign engine does.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

CHILD = r"""
import json, sys
from naograsp.experiment.trial import TrialSettings, run_trial
method, n = sys.argv[1], int(sys.argv[2])
run_trial(TrialSettings(method=method))  # warm-up: models, renderer
out = []
for seed in range(n):
    r = run_trial(TrialSettings(method=method, seed=seed), keep_frames=False).record
    out.append((r["run_wall_s"], r["physics_wall_s"] + r["render_wall_s"]))
print(json.dumps(out))
"""


def _spawn(method: str, n: int) -> subprocess.Popen:
    env = {**os.environ, "LP_NUM_THREADS": "0", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    return subprocess.Popen(
        [sys.executable, "-c", CHILD, method, str(n)], stdout=subprocess.PIPE, text=True, env=env
    )


def _collect(procs: list[subprocess.Popen]) -> list[tuple[float, float]]:
    rows = []
    for p in procs:
        out, _ = p.communicate()
        if p.returncode:
            raise SystemExit(f"child failed ({p.returncode})")
        rows += json.loads(out)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--trials", type=int, default=6)
    ap.add_argument("--method", default="virtual-thumb")
    a = ap.parse_args()
    ratios = []
    for k in range(a.rounds):
        alone = _collect([_spawn(a.method, a.trials)])
        pair = _collect([_spawn(a.method, a.trials), _spawn(a.method, a.trials)])
        w1, f1 = (statistics.median(r[i] for r in alone) for i in (0, 1))
        w2, f2 = (statistics.median(r[i] for r in pair) for i in (0, 1))
        ratios.append(w2 / w1)
        print(
            f"round {k + 1}: trial wall {w1:.3f} s alone, {w2:.3f} s in pairs ({w2 / w1:.2f}x); "
            f"physics+render {f1:.3f} / {f2:.3f} s ({f2 / f1:.2f}x)",
            flush=True,
        )
    s = statistics.median(ratios)
    print(f"median slowdown {s:.2f}x: 2 workers at most {2 / s:.2f}x one worker")


if __name__ == "__main__":
    main()
