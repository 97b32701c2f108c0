"""The campaign engine's own cost per trial, measured with a trial function that does nothing.

Everything but the trial itself is timed: spec construction, the per-trial atomic JSON write,
the executor's dispatch, trials.csv, summary and manifest; and, separately, the resume scan of a
finished campaign (every trial already on disk). `naograsp bench --json` reports
``engine_us_per_trial``; `python bench/bench_engine.py` runs the scale study (1 000 to 100 000
trials, 1 and 2 workers, Dask LocalCluster).
"""

from __future__ import annotations

import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

NULL_TRIAL = "naograsp.bench.engine:null_trial"


def null_trial(spec) -> dict[str, Any]:
    """A trial that does nothing: a record of the size of a real one's scalar fields."""
    seed = int(spec.params.get("seed", 0))
    return {
        "outcome": "success" if seed % 3 else "missed",
        "success": bool(seed % 3),
        "sim_time_s": 15.0 + (seed % 100) / 100,
        "converge_time_s": 1.5 + (seed % 7) / 10,
        **{f"extra_{i}": seed % (i + 2) for i in range(20)},
    }


def _specs(n: int):
    from naograsp import campaign as camp

    params = [{"cube_xy": [round(i * 1e-5, 5), -0.1]} for i in range(n)]
    return camp.make_specs("bench", {"study": "engine"}, params, repeats=1, seed=0)


def engine_cost(
    n: int, workers: int = 1, scheduler: str | None = None, root: Path | None = None
) -> dict[str, float]:
    """Wall time per trial (µs) of a campaign of ``n`` null trials, and of its resume scan."""
    from naograsp import campaign as camp

    tmp = Path(tempfile.mkdtemp(prefix="naograsp-engine-", dir=root))
    try:
        t0 = time.perf_counter()
        specs = _specs(n)
        t1 = time.perf_counter()
        camp.run_campaign(
            tmp / "c", specs, NULL_TRIAL, workers=workers, scheduler=scheduler, quiet=True
        )
        t2 = time.perf_counter()
        camp.run_campaign(
            tmp / "c", specs, NULL_TRIAL, workers=workers, scheduler=scheduler, quiet=True,
            resume=True,
        )  # fmt: skip
        t3 = time.perf_counter()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return {
        "n": n,
        "workers": workers,
        "scheduler": scheduler or "",
        "specs_us_per_trial": 1e6 * (t1 - t0) / n,
        "run_us_per_trial": 1e6 * (t2 - t1) / n,
        "resume_scan_us_per_trial": 1e6 * (t3 - t2) / n,
        "engine_us_per_trial": 1e6 * (t2 - t0) / n,
    }
