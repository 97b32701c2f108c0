"""Trials on a Dask cluster: an existing scheduler (address or scheduler file) or a throw-away
``LocalCluster``; the check that a ``--scheduler`` is usable before anything is written.

Dask reschedules work lost with a worker itself and reports ``KilledWorker`` after
``distributed.scheduler.allowed-failures`` attempts; that becomes a ``sim_error`` record. Dask's
nanny spawns its worker processes (see ``executors`` on why not fork).
"""

from __future__ import annotations

import os
import traceback
import uuid
from typing import Any

from .worker import START_HINT, error_record, execute_spec, warmup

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


def run_dask(specs, fn_path, workers, scheduler, on_result, timeout_wall_s, quiet) -> int:
    from dask.distributed import as_completed

    client, cluster = _connect_dask(scheduler, workers, quiet)
    run_tag = uuid.uuid4().hex[:8]  # keys must not collide with a previous run's
    futures: dict[Any, Any] = {}
    n = 0
    try:
        try:
            client.submit(warmup, fn_path, pure=False).result()
        except Exception as exc:
            raise RuntimeError(START_HINT.format(fn_path=fn_path)) from exc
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
