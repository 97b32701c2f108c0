"""The worker side of a campaign: what runs in the process that runs a trial.

:func:`execute_spec` imports the trial function from its ``"package.module:attr"`` path, runs it
under an optional wall-clock budget and turns exceptions into records; every executor
(``executors``: in-process, process pool; ``cluster``: Dask) calls it, so the record a trial
produces does not depend on where it ran.

Timeouts.  ``timeout_wall_s`` is enforced inside the worker by a watchdog thread that injects
:class:`TrialTimeout` into the thread running the trial (``PyThreadState_SetAsyncExc``).  It
works in the main thread (serial, process pool) and in Dask's executor threads, and fires as
soon as the trial next executes Python bytecode — a simulation loop stepping MuJoCo does so
every step.  A trial stuck inside one long C call (or a deadlock) is not interrupted; for that
case the trial should also enforce its own sim-time budget.  ``TrialTimeout`` derives from
``BaseException`` so a trial's ``except Exception`` cannot swallow it.
"""

from __future__ import annotations

import ctypes
import importlib
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Mapping
from typing import Any

from .store import to_jsonable

#: Extra fields the engine adds to every record.
START_FIELD = "trial_start_wall_s"  # epoch seconds when the trial started (wall clock)
DURATION_FIELD = "trial_wall_s"  # wall-clock seconds spent in the trial function
TRACEBACK_FIELD = "_traceback"  # JSON only (underscore fields stay out of trials.csv)


class TrialTimeout(BaseException):
    """Raised inside a trial that exceeded its wall-clock budget."""


_FN_CACHE: dict[str, Callable] = {}


def resolve_callable(fn_path: str) -> Callable:
    """Import ``"pkg.module:attr"`` (or ``"pkg.module.attr"``) and return the callable."""
    fn = _FN_CACHE.get(fn_path)
    if fn is not None:
        return fn
    if ":" in fn_path:
        mod_name, _, attr = fn_path.partition(":")
    else:
        mod_name, _, attr = fn_path.rpartition(".")
    if not mod_name or not attr:
        raise ValueError(f"trial function path must look like 'pkg.module:func', got {fn_path!r}")
    obj: Any = importlib.import_module(mod_name)
    for part in attr.split("."):
        obj = getattr(obj, part)
    if not callable(obj):
        raise TypeError(f"{fn_path!r} is not callable")
    _FN_CACHE[fn_path] = obj
    return obj


def _async_raise(thread_id: int, exc_type: type[BaseException] | None) -> None:
    ctypes.pythonapi.PyThreadState_SetAsyncExc(
        ctypes.c_ulong(thread_id), ctypes.py_object(exc_type) if exc_type else None
    )


def call_with_timeout(fn: Callable, arg: Any, timeout_s: float | None) -> Any:
    """``fn(arg)``, raising :class:`TrialTimeout` in this thread after ``timeout_s`` seconds."""
    if not timeout_s or timeout_s <= 0:
        return fn(arg)
    tid = threading.get_ident()
    lock = threading.Lock()
    state = {"done": False, "fired": False}

    def fire() -> None:
        with lock:
            if not state["done"]:
                state["fired"] = True
                _async_raise(tid, TrialTimeout)

    timer = threading.Timer(timeout_s, fire)
    timer.daemon = True
    try:
        try:
            timer.start()
            result = fn(arg)
        finally:
            with lock:
                state["done"] = True
                if state["fired"]:
                    _async_raise(tid, None)  # drop it if it is still pending
            timer.cancel()
    except TrialTimeout:
        state["fired"] = True
    if state["fired"]:
        raise TrialTimeout(f"exceeded wall-clock budget of {timeout_s:g} s")
    return result


def error_record(outcome: str, exc: BaseException | str, tb: str | None = None) -> dict:
    msg = exc if isinstance(exc, str) else (f"{type(exc).__name__}: {exc}".rstrip(": "))
    rec = {"outcome": outcome, "success": False, "error": msg}
    if tb:
        rec[TRACEBACK_FIELD] = tb
    return rec


def execute_spec(fn_path: str, spec: Any, timeout_wall_s: float | None = None) -> dict:
    """Run one trial wherever this is called; never raises for a failing trial.

    Returns the trial's record made JSON-able, with ``trial_start_wall_s`` and
    ``trial_wall_s`` added; an exception becomes ``outcome="sim_error"``, an exceeded budget
    ``outcome="timeout"`` (both with ``success=False`` and the message in ``error``).
    ``KeyboardInterrupt``/``SystemExit`` propagate.
    """
    start = time.time()
    t0 = time.perf_counter()
    try:
        fn = resolve_callable(fn_path)
        rec = call_with_timeout(fn, spec, timeout_wall_s)
        if not isinstance(rec, Mapping):
            raise TypeError(f"trial function returned {type(rec).__name__}, expected a dict")
        rec = to_jsonable(rec)
    except TrialTimeout as exc:
        rec = error_record("timeout", str(exc))
    except Exception as exc:
        rec = error_record("sim_error", exc, traceback.format_exc())
    rec[START_FIELD] = start
    rec[DURATION_FIELD] = time.perf_counter() - t0
    return rec


def warmup(fn_path: str) -> int:
    """Import the trial function in a worker (checks the worker can run trials); its pid."""
    resolve_callable(fn_path)
    return os.getpid()


START_HINT = (
    "worker processes could not start or import {fn_path!r}. Workers are started with "
    "'spawn': the launching script must guard its entry point with "
    '`if __name__ == "__main__":` and the trial module must be importable in a fresh '
    "interpreter (installed package or on PYTHONPATH)."
)


PARENT_POLL_S = 0.5


def watch_parent(parent_pid: int) -> None:
    """End this worker process as soon as ``parent_pid`` (the campaign) is gone.

    A pool worker blocks on its task queue, whose pipe it holds both ends of, so it never sees
    its parent die; a SIGKILLed campaign would leave every worker (~300 MB each) and
    multiprocessing's resource tracker (kept alive by the workers' copies of its pipe) running.
    Linux: the kernel sends SIGKILL when the parent dies (``PR_SET_PDEATHSIG``), even while the
    worker is inside a long C call. Everywhere: a daemon thread polls ``os.getppid()``, which
    changes when the parent dies (the orphan is re-parented), and exits the process."""
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG = 1
        except (OSError, AttributeError):  # pragma: no cover - no libc prctl
            pass
    if os.getppid() != parent_pid:  # died before the watch was set up
        os._exit(1)

    def poll() -> None:
        while True:
            time.sleep(PARENT_POLL_S)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=poll, name="naograsp-parent-watch", daemon=True).start()


def pool_worker_init(parent_pid: int) -> None:
    # Ctrl+C goes to the whole foreground process group; let the parent alone handle it
    # (it records what finished and shuts the pool down) instead of every worker dying
    # with a traceback in the middle of a trial.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    watch_parent(parent_pid)
