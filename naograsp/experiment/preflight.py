"""Checks of the environment a command will write to and run on, made before any work.

With the values (``naograsp.experiment.config``) they form the one validation layer of the
command line: an output path that cannot be written, a scheduler that cannot be reached or more
workers than the machine has are found here, in well under the time of a trial, and reported
as one line (``ConfigError``) before anything is created.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from naograsp.experiment.config import ConfigError


def _existing_ancestor(path: Path) -> Path:
    p = path.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _check_writable(directory: Path, option: str, target: Path) -> None:
    """``directory`` exists: it must be a directory this process can create files in. The probe
    is an anonymous temporary file (Linux: O_TMPFILE), gone when closed."""
    if not directory.is_dir():
        raise ConfigError(f"{option}: cannot create {target}: {directory} is not a directory")
    try:
        with tempfile.TemporaryFile(dir=directory):
            pass
    except OSError as e:
        raise ConfigError(
            f"{option}: cannot write to {directory} ({e.strerror or type(e).__name__})"
        ) from None


def check_output_dir(path: Path, option: str = "--out") -> None:
    """An output directory: an existing directory we can write into, or creatable."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{option}: {path} exists and is not a directory")
    _check_writable(_existing_ancestor(path), option, path)


def check_output_file(path: Path, option: str = "--out") -> None:
    """An output file: not a directory, its directory writable or creatable."""
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"{option}: {path} is a directory; give a file name")
    if path.exists() and not os.access(path, os.W_OK):
        raise ConfigError(f"{option}: {path} is not writable")
    _check_writable(_existing_ancestor(path.parent), option, path)


def available_cpus() -> int:
    """CPUs this process may run on (its affinity mask, e.g. a batch job's share)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def resolve_workers(
    workers: int | None, scheduler: str | None, option: str = "--workers"
) -> tuple[int, str | None]:
    """Worker processes to start and a note when the request was capped.

    Local pool or ``--scheduler local``: the request (default: every available CPU), capped at
    the available CPUs (each worker holds a simulator, ~300 MB, and runs one trial at a time).
    An existing Dask cluster brings its own workers: ``--workers`` is refused with it."""
    if workers is not None and workers < 1:
        raise ConfigError(f"{option}: must be at least 1 (got {workers})")
    if scheduler not in (None, "local"):
        if workers is not None:
            raise ConfigError(
                f"{option}: not used with --scheduler {scheduler} (the cluster has its own "
                "workers); leave it out"
            )
        return 1, None
    cpus = available_cpus()
    if workers is None:
        return cpus, None
    if workers > cpus:
        return cpus, f"{option} {workers} capped at {cpus}, the CPUs available to this process"
    return workers, None


def check_scheduler(scheduler: str | None, option: str = "--scheduler") -> None:
    """``scheduler`` well-formed and, for an existing cluster, answering (a few seconds)."""
    if scheduler is None:
        return
    from naograsp.campaign.cluster import SchedulerError, probe_scheduler

    try:
        probe_scheduler(scheduler)
    except SchedulerError as e:
        raise ConfigError(f"{option}: {e}") from None
