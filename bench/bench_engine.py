"""The campaign engine at scale: its own cost per trial (null trials) for 1 000, 10 000 and
100 000 trials, with 1 and 2 pool workers and a Dask LocalCluster.

    python bench/bench_engine.py [--sizes 1000,10000,100000] [--workers 1,2] [--dask]

Prints one JSON line per run (µs per trial: specs, run, resume scan, engine = specs + run).
"""

import argparse
import json

from naograsp.bench.engine import engine_cost


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="1000,10000,100000")
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--dask", action="store_true", help="also a Dask LocalCluster (2 workers)")
    a = ap.parse_args()
    runs = [(int(n), int(w), None) for n in a.sizes.split(",") for w in a.workers.split(",")]
    if a.dask:
        runs += [(int(n), 2, "local") for n in a.sizes.split(",")]
    for n, w, sched in runs:
        r = engine_cost(n, w, sched)
        print(json.dumps({k: round(v, 1) if isinstance(v, float) else v for k, v in r.items()}))


if __name__ == "__main__":
    main()
