"""A stand-in trial function for the campaign-engine tests (no physics).

``run(spec)`` derives a deterministic pseudo-random record from ``spec.params["seed"]`` and
sleeps a little, in 10 ms steps like a simulation loop.  Params it understands:

- ``seed`` (int): drives every value of the record;
- ``sleep_s`` (float, default 0.05): how long the trial takes;
- ``explode`` (bool): raise ``RuntimeError`` (→ a ``sim_error`` row);
- ``crash`` (bool): kill the worker process with ``os._exit`` (process pools only!);
- ``interrupt`` (bool): raise ``KeyboardInterrupt`` (serial runs only).
"""

from __future__ import annotations

import os
import time

import numpy as np

CALLS: list[str] = []  # trial ids run in this process (for in-process tests)
_STATE: dict = {}  # stands in for a per-process model/renderer cache


def run(spec) -> dict:
    p = spec.params
    if "model" not in _STATE:
        _STATE["model"] = os.getpid()
    CALLS.append(spec.trial_id)
    if p.get("interrupt"):
        raise KeyboardInterrupt
    if p.get("crash"):
        os._exit(17)
    rng = np.random.default_rng(int(p["seed"]))
    t0 = time.perf_counter()
    deadline = t0 + float(p.get("sleep_s", 0.05))
    while time.perf_counter() < deadline:
        time.sleep(0.01)
    if p.get("explode"):
        raise RuntimeError(f"boom in {spec.trial_id}")
    err = rng.normal(0.0, 0.01, size=3)
    success = bool(rng.random() < 0.7)
    return {
        "outcome": "success" if success else "dropped",
        "success": success,
        "final_error_m": float(np.linalg.norm(err)),
        "n_steps": int(rng.integers(100, 1000)),
        "converge_time_s": {"visibility": float(rng.uniform(0.5, 2.0)), "grasp": None},
        "err_xyz": err,  # numpy array: the engine must make it JSON-able
        "loop_wall_s": time.perf_counter() - t0,
    }


def run_pid(spec) -> dict:
    """A trial that says which process ran it."""
    return {"outcome": "success", "success": True, "pid": os.getpid()}


def pid_and(x):
    """A side task: (the pid of the process that ran it, its argument)."""
    return os.getpid(), x


def exit_unless_in(pid: int) -> str:
    """A side task that kills any worker process running it, and returns in process ``pid``."""
    if os.getpid() != pid:
        os._exit(19)
    return "ran in the campaign's process"
