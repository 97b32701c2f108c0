"""Where trials run: in-process, a local process pool, or a Dask cluster (``cluster``).

Every path calls the same worker-side wrapper, ``worker.execute_spec``, so the record a trial
produces does not depend on where it ran, which is what makes ``workers=1``, ``workers=N`` and
Dask give the same table (``*_wall_s`` columns aside).

Start method.  The local pool uses ``spawn``.  ``fork`` would clone whatever the parent holds —
a MuJoCo/EGL context, the rich progress-bar refresh thread, Dask's event-loop threads, open
locks — into each child, and GL contexts and threads do not survive a fork (deadlocks or
corrupted contexts).  ``forkserver`` is also safe on Linux but unavailable on Windows and
gives nothing here: workers are started once and reused for every trial, so the extra
~0.3 s per worker for a fresh interpreter is irrelevant.  Dask's nanny also spawns workers.

Worker crashes.  A worker that dies hard (segfault, ``os._exit``, OOM kill) breaks a
``ProcessPoolExecutor``: every in-flight trial fails with ``BrokenProcessPool`` and nobody
knows which one was guilty.  The pool is rebuilt and those trials are re-run one at a time;
a trial that kills its worker while running alone is recorded as ``sim_error``.  On Dask, see
``cluster``.  The in-process path (``workers=1``) cannot survive a hard crash of the
interpreter.

Several campaigns in a row can share one pool (``pool.worker_pool``), which also runs their side
tasks (``pool.background``).
"""

from __future__ import annotations

import traceback
from collections import deque
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Protocol

from .cluster import run_dask
from .pool import WorkerPool, open_pool
from .worker import START_HINT, error_record, execute_spec


class SpecLike(Protocol):
    trial_id: str


OnResult = Callable[[Any, dict], None]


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
        return run_dask(specs, fn_path, workers, scheduler, on_result, timeout_wall_s, quiet)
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


class _PoolRun:
    """One campaign through a process pool, rebuilt whenever a worker dies hard."""

    def __init__(self, specs, fn_path, workers, on_result, timeout_wall_s):
        self.fn_path, self.workers = fn_path, workers
        self.on_result, self.timeout = on_result, timeout_wall_s
        self.todo: deque = deque(specs)
        self.suspects: deque = deque()  # in flight when a worker died; re-run one at a time
        self.n = 0

    def run(self) -> int:
        # The open pool of ``pool.worker_pool`` (kept after this campaign), else one of its own.
        shared = open_pool(self.workers)
        pool = shared if shared is not None else WorkerPool(self.workers)
        try:
            while self.todo or self.suspects:
                try:
                    pool.warm_up(self.fn_path)
                except Exception as exc:
                    raise RuntimeError(START_HINT.format(fn_path=self.fn_path)) from exc
                if self._one_pool(pool.executor()):  # broken: kill it, the next one is new
                    pool.discard()
        except BaseException:
            pool.discard()
            raise
        if shared is None:
            pool.close()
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
