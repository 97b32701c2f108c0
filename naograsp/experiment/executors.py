"""Where trials run: in-process, a local process pool, or a Dask cluster.

All three paths call the same worker-side wrapper, :func:`execute_spec`, which imports the
trial function from its ``"package.module:attr"`` path, runs it under an optional wall-clock
budget and turns exceptions into records.  The record a trial produces therefore does not
depend on where it ran, which is what makes ``workers=1``, ``workers=N`` and Dask give the
same table (``*_wall_s`` columns aside).

Start method.  The local pool uses ``spawn``.  ``fork`` would clone whatever the parent holds —
a MuJoCo/EGL context, the rich progress-bar refresh thread, Dask's event-loop threads, open
locks — into each child, and GL contexts and threads do not survive a fork (deadlocks or
corrupted contexts).  ``forkserver`` is also safe on Linux but unavailable on Windows and
gives nothing here: workers are started once and reused for every trial, so the extra
~0.3 s per worker for a fresh interpreter is irrelevant.  Dask's nanny also spawns workers.

Timeouts.  ``timeout_wall_s`` is enforced inside the worker by a watchdog thread that injects
:class:`TrialTimeout` into the thread running the trial (``PyThreadState_SetAsyncExc``).  It
works in the main thread (serial, process pool) and in Dask's executor threads, and fires as
soon as the trial next executes Python bytecode — a simulation loop stepping MuJoCo does so
every step.  A trial stuck inside one long C call (or a deadlock) is not interrupted; for that
case the trial should also enforce its own sim-time budget.  ``TrialTimeout`` derives from
``BaseException`` so a trial's ``except Exception`` cannot swallow it.

Worker crashes.  A worker that dies hard (segfault, ``os._exit``, OOM kill) breaks a
``ProcessPoolExecutor``: every in-flight trial fails with ``BrokenProcessPool`` and nobody
knows which one was guilty.  The pool is rebuilt and those trials are re-run one at a time;
a trial that kills its worker while running alone is recorded as ``sim_error``.  Dask
reschedules work lost with a worker itself and reports ``KilledWorker`` after
``distributed.scheduler.allowed-failures`` attempts; that also becomes a ``sim_error``.
The in-process path (``workers=1``) cannot survive a hard crash of the interpreter.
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
import uuid
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Protocol

from .store import to_jsonable


class SpecLike(Protocol):
    trial_id: str


OnResult = Callable[[Any, dict], None]

#: Extra fields the engine adds to every record.
START_FIELD = "trial_start_wall_s"  # epoch seconds when the trial started (wall clock)
DURATION_FIELD = "trial_wall_s"  # wall-clock seconds spent in the trial function
TRACEBACK_FIELD = "_traceback"  # JSON only (underscore fields stay out of trials.csv)

START_METHOD = "spawn"


class TrialTimeout(BaseException):
    """Raised inside a trial that exceeded its wall-clock budget."""


# --------------------------------------------------------------------------- worker side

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


_START_HINT = (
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


def _pool_worker_init(parent_pid: int) -> None:
    # Ctrl+C goes to the whole foreground process group; let the parent alone handle it
    # (it records what finished and shuts the pool down) instead of every worker dying
    # with a traceback in the middle of a trial.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    watch_parent(parent_pid)


# --------------------------------------------------------------------------- parent side


def run_specs(
    specs: Iterable[SpecLike],
    fn_path: str,
    workers: int = 1,
    scheduler: str | None = None,
    on_result: OnResult | None = None,
    *,
    timeout_wall_s: float | None = None,
    quiet: bool = True,
) -> int:
    """Execute ``specs`` and call ``on_result(spec, record)`` in this process as each finishes.

    - ``scheduler=None, workers<=1``: serially, in this process.
    - ``scheduler=None, workers>1``: a ``ProcessPoolExecutor`` of ``workers`` spawned
      processes, reused across trials.
    - ``scheduler="local"``: a throw-away ``dask.distributed.LocalCluster`` with ``workers``
      single-threaded worker processes.
    - ``scheduler="tcp://host:port"`` or a path to a scheduler JSON file: an existing Dask
      cluster (``workers`` is ignored; the workers must be able to import ``fn_path`` and
      ``naograsp``; start them with ``--nthreads 1`` if the trial keeps per-process state).

    Records arrive in completion order.  An exception raised by ``on_result`` (or a
    KeyboardInterrupt) stops the run: queued trials are cancelled, results that had already
    arrived are still handed to ``on_result``, workers are shut down, the exception
    propagates.  Returns the number of records delivered.
    """
    specs = list(specs)
    on_result = on_result or (lambda spec, rec: None)
    if not specs:
        return 0
    if scheduler:
        return _run_dask(specs, fn_path, workers, scheduler, on_result, timeout_wall_s, quiet)
    workers = min(workers, len(specs))  # a worker without a trial would only cost memory
    if workers <= 1:
        return _run_serial(specs, fn_path, on_result, timeout_wall_s)
    return _run_pool(specs, fn_path, workers, on_result, timeout_wall_s)


def _run_serial(specs, fn_path, on_result, timeout_wall_s) -> int:
    n = 0
    for spec in specs:
        on_result(spec, execute_spec(fn_path, spec, timeout_wall_s))
        n += 1
    return n


def _terminate_pool(ex: ProcessPoolExecutor) -> None:
    """Stop a pool now: cancel queued work and kill its worker processes (ours, by handle)."""
    procs = list((getattr(ex, "_processes", None) or {}).values())
    for p in procs:
        try:
            p.terminate()
        except Exception:  # noqa: BLE001 - already gone
            pass
    ex.shutdown(wait=True, cancel_futures=True)
    for p in procs:
        p.join(timeout=5)


class _PoolRun:
    """One campaign through a process pool, rebuilt whenever a worker dies hard."""

    def __init__(self, specs, fn_path, workers, on_result, timeout_wall_s):
        self.fn_path, self.workers = fn_path, workers
        self.on_result, self.timeout = on_result, timeout_wall_s
        self.todo: deque = deque(specs)
        self.suspects: deque = deque()  # in flight when a worker died; re-run one at a time
        self.n = 0

    def run(self) -> int:
        import multiprocessing

        ctx = multiprocessing.get_context(START_METHOD)
        while self.todo or self.suspects:
            ex = ProcessPoolExecutor(
                max_workers=self.workers,
                mp_context=ctx,
                initializer=_pool_worker_init,
                initargs=(os.getpid(),),
            )
            try:
                ex.submit(warmup, self.fn_path).result()
            except BaseException as exc:
                _terminate_pool(ex)
                if isinstance(exc, Exception):
                    raise RuntimeError(_START_HINT.format(fn_path=self.fn_path)) from exc
                raise
            try:
                broken = self._one_pool(ex)
            except BaseException:
                _terminate_pool(ex)
                raise
            if broken:
                _terminate_pool(ex)
            else:
                ex.shutdown(wait=True)
        return self.n

    def _submit(self, ex, queue: deque) -> bool:
        spec = queue.popleft()
        try:
            fut = ex.submit(execute_spec, self.fn_path, spec, self.timeout)
        except BrokenProcessPool:  # died before we noticed; retry in the next pool
            queue.appendleft(spec)
            self.broken = True
            return False
        self.inflight[fut] = spec
        return True

    def _fill(self, ex) -> None:
        if self.broken:
            return
        if self.suspects:
            if not self.inflight:
                self.isolated = True
                self._submit(ex, self.suspects)
            return
        self.isolated = False
        while self.todo and len(self.inflight) < self.workers and self._submit(ex, self.todo):
            pass

    def _one_pool(self, ex: ProcessPoolExecutor) -> bool:
        """Run until done or until the pool breaks; return whether it broke."""
        self.inflight: dict[Future, Any] = {}
        self.isolated = False
        self.broken = False
        try:
            self._fill(ex)
            while self.inflight:
                done, _ = wait(list(self.inflight), return_when=FIRST_COMPLETED)
                for fut in done:
                    spec = self.inflight.pop(fut)
                    try:
                        rec = fut.result()
                    except BrokenProcessPool:
                        self.broken = True
                        if not self.isolated:
                            self.suspects.append(spec)
                            continue
                        rec = error_record(
                            "sim_error",
                            "worker process died while running this trial "
                            "(segfault, os._exit or out of memory)",
                        )
                    except Exception as exc:  # e.g. the spec could not be pickled
                        rec = error_record("sim_error", exc, traceback.format_exc())
                    self.on_result(spec, rec)
                    self.n += 1
                self._fill(ex)
        except BaseException:
            # Interrupted (or on_result failed): deliver what already finished, then stop.
            for fut, spec in list(self.inflight.items()):
                if fut.done() and not fut.cancelled() and fut.exception() is None:
                    try:
                        self.on_result(spec, fut.result())
                        self.n += 1
                    except BaseException:
                        break
            raise
        return self.broken


def _run_pool(specs, fn_path, workers, on_result, timeout_wall_s) -> int:
    return _PoolRun(specs, fn_path, workers, on_result, timeout_wall_s).run()


#: Seconds to reach an existing Dask scheduler before giving up.
CONNECT_TIMEOUT_S = 5.0


class SchedulerError(ValueError):
    """A ``--scheduler`` value that is not usable: malformed, missing file, or unreachable."""


def scheduler_kind(scheduler: str) -> str:
    """``"local"``, ``"address"`` (``tcp://host:port`` and other Dask schemes) or ``"file"`` (an
    existing scheduler JSON file); SchedulerError for anything else."""
    if scheduler == "local":
        return "local"
    if "://" in scheduler:
        from distributed.comm.addressing import parse_address, parse_host_port
        from distributed.comm.registry import backends

        try:
            scheme, loc = parse_address(scheduler, strict=True)
            if scheme not in backends:
                raise ValueError(f"unknown protocol {scheme!r}")
            if scheme in ("tcp", "tls", "ws", "wss"):
                _, port = parse_host_port(loc)
                if not 0 < port < 65536:
                    raise ValueError(f"port {port} out of range")
        except (ValueError, TypeError) as e:
            raise SchedulerError(f"{scheduler!r} is not a Dask scheduler address: {e}") from None
        return "address"
    if os.path.isfile(scheduler):
        return "file"
    raise SchedulerError(
        f"{scheduler!r} is neither 'local', an address like tcp://host:8786, nor an existing "
        "scheduler JSON file"
    )


def probe_scheduler(scheduler: str, timeout_s: float = CONNECT_TIMEOUT_S) -> int | None:
    """Check that ``scheduler`` can be used, before anything is written: its form, and for an
    existing cluster that it answers within ``timeout_s``. Returns the cluster's current number
    of workers (None for "local"); raises SchedulerError."""
    kind = scheduler_kind(scheduler)
    if kind == "local":
        return None
    address = scheduler
    if kind == "file":  # read it here: distributed waits for, and trips over, a bad file
        import json

        try:
            with open(scheduler, encoding="utf-8") as fh:
                address = json.load(fh)["address"]
            if not isinstance(address, str) or scheduler_kind(address) != "address":
                raise ValueError(f"address {address!r}")
        except (OSError, ValueError, KeyError, TypeError, SchedulerError) as e:
            raise SchedulerError(
                f"{scheduler} is not a Dask scheduler file ({type(e).__name__}: {e})"
            ) from None
    import logging

    from dask.distributed import Client

    quiet_logs = [logging.getLogger(n) for n in ("distributed", "tornado", "asyncio")]
    levels = [lg.level for lg in quiet_logs]
    for lg in quiet_logs:
        lg.setLevel(logging.CRITICAL)  # the one-line error below says it all
    try:
        try:
            client = Client(address, timeout=timeout_s, set_as_default=False)
        except (OSError, TimeoutError, ValueError, KeyError) as e:
            msg = str(e).splitlines()[0] if str(e) else type(e).__name__
            raise SchedulerError(
                f"cannot reach {scheduler} within {timeout_s:g} s ({msg})"
            ) from None
        try:
            return len(client.scheduler_info().get("workers", {}))
        finally:
            client.close()
    finally:
        for lg, level in zip(quiet_logs, levels, strict=True):
            lg.setLevel(level)


def _connect_dask(scheduler: str, workers: int, quiet: bool):
    """Return (client, cluster_or_None) for ``scheduler`` ("local", address or JSON file)."""
    import logging

    from dask.distributed import Client, LocalCluster

    if scheduler == "local":
        cluster = LocalCluster(
            n_workers=max(1, workers),
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",  # a free port: never clash with another cluster
            silence_logs=logging.ERROR if quiet else logging.WARNING,
        )
        try:
            return Client(cluster), cluster
        except BaseException:
            cluster.close()
            raise
    if scheduler_kind(scheduler) == "address":
        return Client(scheduler, timeout=CONNECT_TIMEOUT_S), None
    return Client(scheduler_file=scheduler, timeout=CONNECT_TIMEOUT_S), None


def _run_dask(specs, fn_path, workers, scheduler, on_result, timeout_wall_s, quiet) -> int:
    from dask.distributed import as_completed

    client, cluster = _connect_dask(scheduler, workers, quiet)
    run_tag = uuid.uuid4().hex[:8]  # keys must not collide with a previous run's
    futures: dict[Any, Any] = {}
    n = 0
    try:
        try:
            client.submit(warmup, fn_path, pure=False).result()
        except Exception as exc:
            raise RuntimeError(_START_HINT.format(fn_path=fn_path)) from exc
        for spec in specs:
            fut = client.submit(
                execute_spec,
                fn_path,
                spec,
                timeout_wall_s,
                key=f"trial-{spec.trial_id}-{run_tag}",
                pure=False,
                retries=0,
            )
            futures[fut] = spec
        ac = as_completed(list(futures))
        try:
            for fut in ac:
                spec = futures.pop(fut)
                try:
                    rec = fut.result()
                except Exception as exc:  # KilledWorker, CancelledError, deserialisation...
                    rec = error_record("sim_error", exc, traceback.format_exc())
                on_result(spec, rec)
                n += 1
                fut.release()
        except BaseException:
            for fut, spec in list(futures.items()):
                if fut.status == "finished":
                    try:
                        on_result(spec, fut.result(timeout=5))
                        n += 1
                    except BaseException:
                        break
            client.cancel(list(futures), force=True)
            raise
    finally:
        try:
            client.close()
        finally:
            if cluster is not None:
                cluster.close()
    return n
