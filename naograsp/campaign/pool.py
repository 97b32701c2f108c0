"""One local process pool for several campaigns, and side tasks that run on it.

A study of several campaigns (``naograsp reproduce``: two sweeps, the gain comparison, the method
comparison) would otherwise start a pool per campaign, each spawning and warming its workers,
and do its serial work — a reach grid, example traces — while the workers wait. Inside
``with worker_pool(n):`` every local pool campaign of ``n`` workers (``executors.run_specs``)
runs on the same pool, kept between campaigns, and ``background(fn, *args)`` hands a picklable
call to a free worker of it, so that this work fills the workers' idle time.

Without an open pool (one worker, or a Dask scheduler) ``background`` runs the call in this
process, when its result is first asked for: the same order of work as a plain call there.
A side task's result does not depend on where it ran: it must be a pure function of its
arguments (as trials are). If the pool breaks (a worker died hard), the campaign engine rebuilds
it, and a side task that was lost with it runs in this process instead.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterator
from concurrent.futures import CancelledError, Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from typing import Any

from .worker import pool_worker_init, warmup

START_METHOD = "spawn"  # why: ``executors``' docstring

_OPEN: WorkerPool | None = None


def new_executor(workers: int) -> ProcessPoolExecutor:
    """A pool of ``workers`` spawned worker processes (``worker.pool_worker_init``)."""
    return ProcessPoolExecutor(
        max_workers=workers,
        mp_context=multiprocessing.get_context(START_METHOD),
        initializer=pool_worker_init,
        initargs=(os.getpid(),),
    )


def terminate(ex: ProcessPoolExecutor) -> None:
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


class WorkerPool:
    """A process pool of ``workers`` workers, made when first needed and kept until ``close``;
    ``discard`` drops a broken one (the next ``executor()`` makes a new one)."""

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self._ex: ProcessPoolExecutor | None = None
        self._warm: set[str] = set()  # trial functions the current pool has imported

    def executor(self) -> ProcessPoolExecutor:
        """The pool, made anew when there is none or a worker of the last one died hard."""
        if self._ex is not None and getattr(self._ex, "_broken", False):
            self.discard()
        if self._ex is None:
            self._ex = new_executor(self.workers)
            self._warm = set()
        return self._ex

    def warm_up(self, fn_path: str) -> None:
        """Import ``fn_path`` in a worker once per pool (raises if it cannot)."""
        if fn_path not in self._warm:
            self.executor().submit(warmup, fn_path).result()
            self._warm.add(fn_path)

    def discard(self) -> None:
        if self._ex is not None:
            terminate(self._ex)
            self._ex = None

    def close(self) -> None:
        if self._ex is not None:
            self._ex.shutdown(wait=True)
            self._ex = None


def open_pool(workers: int) -> WorkerPool | None:
    """The pool open for campaigns of ``workers`` workers, if any."""
    pool = _OPEN
    return pool if pool is not None and pool.workers == workers else None


@contextmanager
def worker_pool(workers: int) -> Iterator[WorkerPool | None]:
    """Keep one pool of ``workers`` workers for the campaigns and side tasks in the block (no
    pool for ``workers <= 1``; an enclosing one is reused). On an exception the workers are
    killed, as a campaign's own pool would be."""
    global _OPEN
    if workers <= 1 or _OPEN is not None:
        yield _OPEN
        return
    pool = _OPEN = WorkerPool(workers)
    try:
        yield pool
    except BaseException:
        pool.discard()
        raise
    finally:
        _OPEN = None
        pool.close()


class SideTask:
    """The result of ``fn(*args)``, computed on the open pool or, lazily, in this process."""

    def __init__(self, fn: Callable[..., Any], args: tuple, future: Future | None) -> None:
        self._fn, self._args, self._future = fn, args, future
        self._done = False
        self._value: Any = None

    def result(self) -> Any:
        if not self._done:
            value = None
            if self._future is not None:
                try:
                    value = self._future.result()
                except (BrokenProcessPool, CancelledError):  # lost with its pool: run it here
                    self._future = None
            if self._future is None:
                value = self._fn(*self._args)
            self._value, self._done = value, True
            self._fn = self._args = self._future = None  # (drop the references)
        return self._value


def background(fn: Callable[..., Any], *args: Any) -> SideTask:
    """``fn(*args)`` on a free worker of the open pool (``worker_pool``); without one, in this
    process when ``result()`` is first called. ``fn`` and ``args`` must pickle."""
    pool = _OPEN
    if pool is None:
        return SideTask(fn, args, None)
    try:
        return SideTask(fn, args, pool.executor().submit(fn, *args))
    except BrokenProcessPool:
        return SideTask(fn, args, None)
