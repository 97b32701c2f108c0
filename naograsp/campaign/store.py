"""Crash-safe persistence of campaign results.

Layout of a campaign directory ``DIR``::

    DIR/manifest.json          what was run, with which code and package versions
    DIR/trials/<trial_id>.json one flat record per finished trial (the source of truth)
    DIR/trials.csv             rebuilt from trials/ at the end of a run
    DIR/summary.json           headline numbers (see ``stats.summarize``)

Every file is written atomically: the bytes go to a temporary file in the same directory,
which is flushed and fsync'ed, then renamed over the destination with ``os.replace``.  A
reader (or a resumed campaign) therefore sees either the old complete file or the new
complete file, never a torn one, even if the writer is SIGKILLed or the machine loses power.
Temporary files are named ``.<name>.<random>.tmp`` and are ignored by every reader.

Only the campaign's parent process writes here (workers return records to the parent), so
there is a single writer per directory; ``campaign_lock`` enforces that across processes.
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
import re
import secrets
import sys
import time
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import pandas as pd

TRIALS_SUBDIR = "trials"
TRIALS_CSV = "trials.csv"
MANIFEST_JSON = "manifest.json"
SUMMARY_JSON = "summary.json"
LOCK_FILE = ".campaign.lock"

#: Columns that lead trials.csv, in this order (when present).
LEADING_COLUMNS = ("trial_id", "config_hash", "outcome", "success", "error")

_SAFE_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._+=-]*$")


# --------------------------------------------------------------------------- JSON helpers


def to_jsonable(obj: Any) -> Any:
    """Convert numpy scalars/arrays, tuples, sets and Paths into plain JSON types (recursive).

    Non-finite floats are kept (Python's json writes them as NaN/Infinity and reads them back).
    Anything else unknown is turned into its ``str``.
    """
    if obj is None or isinstance(obj, bool | int | str):
        return obj
    if isinstance(obj, float):
        return obj
    if isinstance(obj, Mapping):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple | set | frozenset):
        seq = sorted(obj, key=repr) if isinstance(obj, set | frozenset) else obj
        return [to_jsonable(v) for v in seq]
    if isinstance(obj, Path):
        return str(obj)
    # numpy scalars and arrays (duck-typed so this module does not need numpy)
    if hasattr(obj, "tolist") and callable(obj.tolist):
        return to_jsonable(obj.tolist())
    if hasattr(obj, "item") and callable(obj.item):
        return to_jsonable(obj.item())
    return str(obj)


def _fsync_path(path: Path) -> None:
    """fsync a file or directory by path; silently skipped where it cannot be opened or synced."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _fsync_dir(directory: Path) -> None:
    """Make a rename durable (POSIX)."""
    _fsync_path(directory)


def _create_temp(directory: Path, name: str) -> tuple[int, Path]:
    """A new hidden temp file beside the destination, created with the mode an ordinary
    ``open(..., "w")`` gives (0666 less the umask), not mkstemp's 0600: results stay readable by
    whoever can read the directory, like every other file the commands write."""
    while True:
        tmp = directory / f".{name}.{secrets.token_hex(6)}.tmp"
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), tmp
        except FileExistsError:  # pragma: no cover - 48 random bits
            continue


def _unchanged(path: Path, data: bytes) -> bool:
    """``path`` already holds exactly ``data``."""
    try:
        return path.stat().st_size == len(data) and path.read_bytes() == data
    except OSError:
        return False


def write_bytes_atomic(path: str | os.PathLike, data: bytes, durable: bool = True) -> bool:
    """Temp file + ``os.replace``: readers see the old file or the new one, never a part. With
    ``durable`` the data and the rename are also fsynced before returning (they survive a power
    loss, not only a crash of the process). A file that already holds ``data`` is left alone (a
    report rebuilt from unchanged records rewrites nothing); returns whether it was written."""
    path = Path(path)
    if _unchanged(path, data):
        return False
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = _create_temp(path.parent, path.name)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            if durable:
                fh.flush()
                os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    if durable:
        _fsync_dir(path.parent)
    return True


_write_bytes_atomic = write_bytes_atomic


def write_json_atomic(path: str | os.PathLike, obj: Any) -> Path:
    """Write ``obj`` as pretty JSON to ``path`` atomically (temp file + fsync + os.replace)."""
    path = Path(path)
    text = json.dumps(to_jsonable(obj), indent=2, sort_keys=False, allow_nan=True) + "\n"
    _write_bytes_atomic(path, text.encode("utf-8"))
    return path


def read_json(path: str | os.PathLike) -> Any:
    with open(path, encoding="utf-8") as fh:
        return json.load(fh)


# --------------------------------------------------------------------------- trial records


def trials_dir(root: str | os.PathLike) -> Path:
    return Path(root) / TRIALS_SUBDIR


def check_trial_id(trial_id: str) -> str:
    """A trial id becomes a file name: letters, digits and ``._+=-`` only, no leading dot."""
    if not isinstance(trial_id, str) or not _SAFE_ID.match(trial_id) or len(trial_id) > 200:
        raise ValueError(
            f"invalid trial_id {trial_id!r}: use letters, digits and '._+=-' "
            "(it is used as a file name)"
        )
    return trial_id


def trial_path(root: str | os.PathLike, trial_id: str) -> Path:
    return trials_dir(root) / f"{check_trial_id(trial_id)}.json"


def write_trial(root: str | os.PathLike, row: Mapping[str, Any], durable: bool = True) -> Path:
    """Persist one finished trial (a flat row with a ``trial_id``) as ``trials/<id>.json``,
    atomically. ``durable=False`` skips the two fsyncs (~2.5 ms of the engine's ~3 ms per trial
    here): the record then survives the death of the process at once, and a power loss once
    :class:`GroupCommit` has flushed it."""
    path = trial_path(root, row["trial_id"])
    text = json.dumps(to_jsonable(dict(row)), sort_keys=False, allow_nan=True) + "\n"
    _write_bytes_atomic(path, text.encode("utf-8"), durable)
    return path


class GroupCommit:
    """Durability of many small trial files at the cost of one flush per ``interval_s``: the
    files written since the last flush are fsynced, then their directory. A file written but not
    yet flushed survives a killed process (it is in the page cache); after a power loss it may be
    missing or empty, and the resume scan re-runs such a trial (unreadable records are skipped)."""

    def __init__(self, directory: Path, interval_s: float = 1.0) -> None:
        self.directory = Path(directory)
        self.interval_s = interval_s
        self._pending: list[Path] = []
        self._last = time.monotonic()

    def add(self, path: Path) -> None:
        self._pending.append(path)
        if time.monotonic() - self._last >= self.interval_s:
            self.flush()

    def flush(self) -> None:
        for p in self._pending:
            _fsync_path(p)
        if self._pending:
            _fsync_dir(self.directory)
        self._pending.clear()
        self._last = time.monotonic()


def iter_trial_files(root: str | os.PathLike) -> Iterator[Path]:
    """Final trial files only: ``*.json`` not starting with a dot (temp files are ``.*.tmp``)."""
    d = trials_dir(root)
    if not d.is_dir():
        return
    for p in sorted(d.iterdir()):
        if p.suffix == ".json" and not p.name.startswith(".") and p.is_file():
            yield p


def load_done(root: str | os.PathLike) -> dict[str, dict]:
    """All complete trial records under ``root/trials``: ``{trial_id: record}``.

    Temp files, unreadable/truncated JSON, non-object JSON and files whose ``trial_id`` does
    not match their name are skipped (see ``scan_trials`` for the list of skipped files).
    """
    return scan_trials(root)[0]


def scan_trials(root: str | os.PathLike) -> tuple[dict[str, dict], list[Path]]:
    """Like ``load_done`` but also return the files that were skipped as invalid."""
    done: dict[str, dict] = {}
    bad: list[Path] = []
    for p in iter_trial_files(root):
        try:
            with open(p, encoding="utf-8") as fh:
                rec = json.load(fh)
        except (OSError, ValueError, UnicodeDecodeError):
            bad.append(p)
            continue
        if not isinstance(rec, dict) or rec.get("trial_id") != p.stem:
            bad.append(p)
            continue
        done[p.stem] = rec
    return done, bad


def remove_stale_temp_files(root: str | os.PathLike) -> int:
    """Delete leftovers of interrupted atomic writes (call only while holding the lock)."""
    n = 0
    for d in (Path(root), trials_dir(root)):
        if not d.is_dir():
            continue
        for p in d.glob(".*.tmp"):
            with contextlib.suppress(OSError):
                p.unlink()
                n += 1
    return n


# --------------------------------------------------------------------------- tables


def _cell(v: Any) -> Any:
    """CSV cell: lists/dicts become compact JSON text, everything else stays as is."""
    if isinstance(v, list | dict):
        return json.dumps(v, separators=(",", ":"), allow_nan=True)
    return v


def records_to_frame(records: Mapping[str, Mapping[str, Any]] | list) -> pd.DataFrame:
    """Rows sorted by trial_id, union of columns; fields starting with ``_`` are dropped.

    Column order: ``LEADING_COLUMNS`` first, then the others in first-seen order with the
    ``*_wall_s`` columns last.
    """
    rows = list(records.values()) if isinstance(records, Mapping) else list(records)
    rows.sort(key=lambda r: r["trial_id"])
    columns: dict[str, None] = {}
    cleaned = []
    for r in rows:
        c = {k: _cell(v) for k, v in r.items() if not str(k).startswith("_")}
        cleaned.append(c)
        for k in c:
            columns.setdefault(k, None)
    lead = [c for c in LEADING_COLUMNS if c in columns]
    rest = [c for c in columns if c not in LEADING_COLUMNS]
    order = (
        lead
        + [c for c in rest if not c.endswith("_wall_s")]
        + [c for c in rest if c.endswith("_wall_s")]
    )
    data = {}
    for c in order:
        col = [r.get(c) for r in cleaned]
        present = [v for v in col if v is not None]
        if present and len(present) < len(col):
            # keep ints as ints (and bools as bools) when some rows lack the field
            if all(type(v) is int for v in present):
                data[c] = pd.array(col, dtype="Int64")
                continue
            if all(type(v) is bool for v in present):
                data[c] = pd.array(col, dtype="boolean")
                continue
        data[c] = col
    return pd.DataFrame(data, columns=order, index=pd.RangeIndex(len(cleaned)))


def load_trials_frame(root: str | os.PathLike) -> pd.DataFrame:
    """The trials table built straight from the JSON files (what trials.csv contains)."""
    return records_to_frame(load_done(root))


def write_trials_csv(root: str | os.PathLike) -> pd.DataFrame:
    """(Re)build ``root/trials.csv`` from ``root/trials/*.json`` atomically; return the frame."""
    df = load_trials_frame(root)
    text = df.to_csv(index=False)
    _write_bytes_atomic(Path(root) / TRIALS_CSV, text.encode("utf-8"))
    return df


def read_trials_csv(path: str | os.PathLike) -> pd.DataFrame:
    """Read a trials.csv (a file or a campaign directory) with exact float round-trip."""
    path = Path(path)
    if path.is_dir():
        path = path / TRIALS_CSV
    if int(pd.__version__.split(".")[0]) >= 3:  # exact by default; the option is deprecated
        return pd.read_csv(path)
    return pd.read_csv(path, float_precision="round_trip")


# --------------------------------------------------------------------------- locking


class CampaignLocked(RuntimeError):
    """Another running campaign holds the output directory."""


def _lock_holder(fd: int) -> str:
    os.lseek(fd, 0, os.SEEK_SET)
    return os.read(fd, 200).decode("utf-8", "replace").strip()


@contextlib.contextmanager
def campaign_lock(root: str | os.PathLike, quiet: bool = False) -> Iterator[None]:
    """Exclusive advisory lock on a campaign directory (one writer at a time).

    ``DIR/.campaign.lock`` holds the pid and host of the campaign running there and is removed
    when the campaign ends, cleanly or with an exception. The lock itself is an ``flock``, which
    the kernel drops when its holder dies, so a lock file left by a SIGKILLed campaign is stale:
    the next campaign takes it over (saying so unless ``quiet``). Raises CampaignLocked while
    another live campaign holds it. A no-op where ``fcntl`` is unavailable.
    """
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    try:
        import fcntl
    except ImportError:  # pragma: no cover - non-POSIX
        yield
        return
    path = root / LOCK_FILE
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _lock_holder(fd)
            os.close(fd)
            raise CampaignLocked(
                f"{root} is in use by another running campaign"
                + (f" (pid {holder.split()[0]})" if holder else "")
            ) from None
        try:  # the holder we waited for may have removed the file: lock the current one
            same = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        stale = _lock_holder(fd)
        if stale and not quiet:
            print(
                f"naograsp: taking over the stale lock {path} of process {stale.split()[0]}, "
                "which is gone",
                file=sys.stderr,
            )
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()} {platform.node()}\n".encode(), 0)
        yield
    finally:
        with contextlib.suppress(OSError):
            os.unlink(path)  # while still holding the lock: nobody else can be using it
        os.close(fd)
