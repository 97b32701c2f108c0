"""The campaign engine: run many trials, persist each as it ends, resume after a crash.

The engine knows nothing about what a trial does.  A trial is a :class:`TrialSpec` and a
module-level function ``run(spec) -> dict`` named by an import path
(``"naograsp.experiment.trial:run_trial_spec"``) so that worker processes can import it.

Rows.  Each finished trial becomes one flat row::

    trial_id, config_hash, <params, flattened>, <record fields, flattened>,
    trial_start_wall_s, trial_wall_s

Nested dicts are flattened with dots (``{"converge_time_s": {"visibility": 1.2}}`` →
``converge_time_s.visibility``).  A record field that collides with a param keeps the param
value in the column and moves the record's (different) value to ``result.<name>``.  If the
record has no ``outcome`` it gets ``"success"``/``"failure"`` from ``success``; if it has no
``success`` it gets ``outcome == "success"``; ``error`` is always present (None when none).
Columns ending in ``_wall_s`` are wall-clock quantities and differ between runs; everything
else is a deterministic function of the spec.  Fields starting with ``_`` (e.g. the
``_traceback`` of a ``sim_error``) stay in the JSON files only.

Resume.  A trial is *done* when ``DIR/trials/<trial_id>.json`` is a complete, parseable record
(files are written atomically, so a SIGKILL leaves either a complete file or a hidden temp
file that is ignored).  ``resume=True`` runs only the specs that are not done (plus those whose
outcome is in ``retry_outcomes``) after checking that every done record belongs to this
campaign: same trial ids, same ``config_hash``, same params.  Re-running a trial overwrites its
own file, so no trial can appear twice.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import platform
import subprocess
import sys
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pandas as pd

from . import store
from .executors import DURATION_FIELD, START_FIELD, resolve_callable, run_specs

MANIFEST_PACKAGES = (
    "numpy",
    "mujoco",
    "pin",
    "opencv-python-headless",
    "dask",
    "distributed",
    "pandas",
    "naograsp",
)


class CampaignError(RuntimeError):
    """The output directory does not match the campaign being run."""


@dataclass(frozen=True)
class TrialSpec:
    """Everything a worker needs to run one trial (picklable, JSON-able fields).

    ``trial_id`` is deterministic from the campaign parameters (see :func:`make_trial_id`)
    and is used as a file name.  ``config`` is the resolved configuration as a plain dict
    and ``config_hash`` its fingerprint (see :func:`hash_config`).  Hashable by
    ``trial_id`` (the dict fields are not hashable).
    """

    trial_id: str
    params: dict = field(default_factory=dict)
    config: dict = field(default_factory=dict)
    config_hash: str = ""

    def __hash__(self) -> int:
        return hash(self.trial_id)


def make_trial_id(campaign: str, index: int, repeat: int = 0) -> str:
    return store.check_trial_id(f"{campaign}-{index:05d}-r{repeat:02d}")


def hash_config(config: Mapping[str, Any]) -> str:
    """First 16 hex digits of the SHA-256 of the canonical JSON of ``config``."""
    text = json.dumps(store.to_jsonable(config), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def make_specs(
    campaign: str,
    config: Mapping[str, Any],
    params: Sequence[Mapping[str, Any]],
    repeats: int = 1,
    seed: int | None = None,
) -> list[TrialSpec]:
    """One spec per (index, repeat): ``params[index]`` with ``repeat`` added.

    With ``seed`` given, every spec whose params lack a ``"seed"`` gets its own seed from
    ``sampling.trial_seeds(seed, len(params) * repeats)`` (in index-major order).
    """
    from .sampling import trial_seeds

    config = store.to_jsonable(dict(config))
    chash = hash_config(config)
    seeds = trial_seeds(seed, len(params) * repeats) if seed is not None else None
    specs = []
    for i, p in enumerate(params):
        for r in range(repeats):
            q = dict(store.to_jsonable(dict(p)))
            q.setdefault("repeat", r)
            if seeds is not None:
                q.setdefault("seed", seeds[i * repeats + r])
            specs.append(TrialSpec(make_trial_id(campaign, i, r), q, config, chash))
    return specs


# --------------------------------------------------------------------------- rows


def flatten(d: Mapping[str, Any], prefix: str = "", sep: str = ".") -> dict[str, Any]:
    """``{"a": {"b": 1}, "c": [1, 2]}`` → ``{"a.b": 1, "c": [1, 2]}`` (lists are kept)."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{sep}{k}" if prefix else str(k)
        if isinstance(v, Mapping) and v:
            out.update(flatten(v, key, sep))
        else:
            out[key] = v
    return out


def _flat_params(spec: TrialSpec) -> dict[str, Any]:
    # JSON round trip so that tuples/np types compare equal to what was stored on disk.
    return json.loads(json.dumps(store.to_jsonable(flatten(spec.params))))


def make_row(spec: TrialSpec, record: Mapping[str, Any]) -> dict[str, Any]:
    """The flat row persisted for one trial (see module docstring for the rules)."""
    rec = flatten(store.to_jsonable(dict(record)))
    if "success" not in rec:
        rec["success"] = rec.get("outcome") == "success"
    if "outcome" not in rec:
        rec["outcome"] = "success" if rec["success"] else "failure"
    rec.setdefault("error", None)
    row: dict[str, Any] = {
        "trial_id": spec.trial_id,
        "config_hash": spec.config_hash,
        "outcome": rec.pop("outcome"),
        "success": bool(rec.pop("success")),
        "error": rec.pop("error"),
    }
    row.update(_flat_params(spec))
    wall = {k: rec.pop(k) for k in (START_FIELD, DURATION_FIELD) if k in rec}
    for k, v in rec.items():
        if k in row and row[k] != v:
            row[f"result.{k}"] = v
        else:
            row[k] = v
    row.update(wall)
    return row


# --------------------------------------------------------------------------- manifest


def _package_versions() -> dict[str, str | None]:
    from importlib import metadata

    out: dict[str, str | None] = {}
    for name in MANIFEST_PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    if out.get("naograsp") is None:
        try:
            import naograsp

            out["naograsp"] = getattr(naograsp, "__version__", None)
        except Exception:  # noqa: BLE001
            pass
    return out


def _git_info() -> dict[str, Any]:
    pkg_dir = Path(__file__).resolve().parent
    info: dict[str, Any] = {"revision": None, "dirty": None}
    try:
        rev = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=pkg_dir,
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        )
        info["revision"] = rev.stdout.strip() or None
        st = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=pkg_dir,
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        )
        info["dirty"] = bool(st.stdout.strip())
    except Exception:  # noqa: BLE001 - not a checkout, git missing, ...
        pass
    return info


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def build_manifest(
    specs: Sequence[TrialSpec],
    fn_path: str,
    workers: int,
    scheduler: str | None,
    extra: Mapping[str, Any] | None,
    previous: Mapping[str, Any] | None,
    n_todo: int,
    timeout_wall_s: float | None,
) -> dict[str, Any]:
    """Manifest = caller's fields + engine facts; ``runs`` lists every (re)start."""
    configs: dict[str, Any] = {}
    for s in specs:
        configs.setdefault(s.config_hash, s.config)
    run_info = {
        "started_at": _now(),
        "n_todo": n_todo,
        "workers": workers,
        "scheduler": scheduler,
        "timeout_wall_s": timeout_wall_s,
        "host": platform.node(),
        "pid": os.getpid(),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "packages": _package_versions(),
        "git": _git_info(),
    }
    m: dict[str, Any] = dict(previous) if previous else {}
    if not previous:
        m.update(
            {
                "created_at": run_info["started_at"],
                "fn_path": fn_path,
                "n_trials": len(specs),
                "config_hashes": sorted(configs),
                "python": run_info["python"],
                "packages": run_info["packages"],
                "git": run_info["git"],
            }
        )
        if len(configs) == 1:
            m["config_hash"] = next(iter(configs))
            m.setdefault("config", next(iter(configs.values())))
        else:
            m.setdefault("configs", configs)
    m["n_trials"] = len(specs)
    if extra:
        m.update(store.to_jsonable(dict(extra)))
    m["runs"] = [*list(m.get("runs", [])), run_info]
    return m


# --------------------------------------------------------------------------- validation


def check_existing(root: Path, specs: Sequence[TrialSpec], resume: bool) -> dict[str, dict]:
    """The finished trials of ``root`` if ``specs`` may run there (``resume`` or none finished);
    raises CampaignError otherwise. Reads only: run it first to refuse a mismatch before any
    work (``run_campaign`` runs it too)."""
    done = store.load_done(root)
    if not done:
        return {}
    by_id = {s.trial_id: s for s in specs}
    hashes_on_disk = sorted({str(r.get("config_hash")) for r in done.values()})
    hashes_here = sorted({s.config_hash for s in specs})
    if not resume:
        if hashes_on_disk != hashes_here:
            raise CampaignError(
                f"{root} already holds {len(done)} trials of another configuration "
                f"(config_hash {', '.join(hashes_on_disk)} vs {', '.join(hashes_here)}); "
                "use a new output directory"
            )
        raise CampaignError(
            f"{root} already holds {len(done)} finished trials of this campaign; pass "
            "resume=True (--resume) to complete it, or use a new output directory"
        )
    foreign = sorted(t for t in done if t not in by_id)
    if foreign:
        raise CampaignError(
            f"cannot resume {root}: {len(foreign)} stored trials are not part of this "
            f"campaign (e.g. {foreign[0]}); did the campaign parameters change?"
        )
    for tid, rec in done.items():
        spec = by_id[tid]
        if rec.get("config_hash") != spec.config_hash:
            raise CampaignError(
                f"cannot resume {root}: trial {tid} was run with config_hash "
                f"{rec.get('config_hash')}, this campaign has {spec.config_hash}"
            )
        for k, v in _flat_params(spec).items():
            if k not in rec or rec[k] != v:
                raise CampaignError(
                    f"cannot resume {root}: trial {tid} was run with {k}={rec.get(k)!r}, "
                    f"this campaign has {k}={v!r}"
                )
    return done


# --------------------------------------------------------------------------- progress


class _Progress:
    """rich progress bar with ETA and running success rate (or nothing when disabled)."""

    def __init__(self, enabled: bool, total: int, done: Mapping[str, dict], label: str):
        self.n_done = len(done)
        self.n_ok = sum(1 for r in done.values() if r.get("success") is True)
        self.bar = None
        if not enabled:
            return
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self.bar = Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("success {task.fields[rate]}"),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
        )
        self.task = self.bar.add_task(label, total=total, completed=self.n_done, rate=self._rate())

    def _rate(self) -> str:
        if not self.n_done:
            return "–"
        return f"{self.n_ok}/{self.n_done} ({100.0 * self.n_ok / self.n_done:.1f} %)"

    def __enter__(self):
        if self.bar is not None:
            self.bar.start()
        return self

    def __exit__(self, *exc):
        if self.bar is not None:
            self.bar.stop()

    def advance(self, row: Mapping[str, Any]) -> None:
        self.n_done += 1
        self.n_ok += bool(row.get("success") is True)
        if self.bar is not None:
            self.bar.update(self.task, advance=1, rate=self._rate())


# --------------------------------------------------------------------------- entry point


def run_campaign(
    out_dir: str | os.PathLike,
    specs: Iterable[TrialSpec],
    fn_path: str,
    workers: int = 1,
    scheduler: str | None = None,
    resume: bool = False,
    progress: bool = True,
    quiet: bool = False,
    manifest: Mapping[str, Any] | None = None,
    *,
    timeout_wall_s: float | None = None,
    retry_outcomes: Iterable[str] = (),
    label: str | None = None,
) -> pd.DataFrame:
    """Run (or complete, with ``resume=True``) a campaign into ``out_dir``.

    Writes ``manifest.json`` first, then one ``trials/<trial_id>.json`` per trial the moment
    it ends, then ``trials.csv`` and ``summary.json``; returns the trials table (one row per
    trial, sorted by ``trial_id``, the same as trials.csv).

    ``workers``/``scheduler`` choose the executor (see ``executors.run_specs``).
    ``manifest`` is merged into manifest.json (put the resolved config, seed and CLI
    arguments there).  ``timeout_wall_s`` is a per-trial wall-clock budget (outcome
    ``"timeout"``).  ``retry_outcomes`` (e.g. ``("sim_error", "timeout")``) re-runs stored
    trials with those outcomes when resuming.  ``progress`` shows a rich progress bar;
    ``quiet`` disables it and every other output.

    Raises :class:`CampaignError` if ``out_dir`` holds trials and ``resume`` is false, or holds
    trials of another campaign/config.  On KeyboardInterrupt every finished trial is already
    on disk; trials.csv is rebuilt from them and the interrupt propagates.
    """
    specs = list(specs)
    ids = [s.trial_id for s in specs]
    if len(set(ids)) != len(ids):
        dup = sorted({t for t in ids if ids.count(t) > 1})
        raise ValueError(f"duplicate trial ids: {dup[:5]}")
    for t in ids:
        store.check_trial_id(t)
    resolve_callable(fn_path)  # fail fast on a wrong path, before any worker starts
    root = Path(out_dir)
    show = progress and not quiet
    retry = set(retry_outcomes)

    created = _missing_dirs(root)
    before = {p.name for p in root.iterdir()} if root.is_dir() else set()
    try:
        return _run_locked(
            root,
            specs,
            fn_path,
            workers,
            scheduler,
            resume,
            show,
            quiet,
            manifest,
            timeout_wall_s,
            retry,
            label,
        )
    except BaseException:
        _undo_start(root, created, before)
        raise


def _missing_dirs(root: Path) -> list[Path]:
    """``root`` and those of its parents that do not exist yet, deepest first."""
    out = []
    p = root.absolute()
    while not p.exists() and p != p.parent:
        out.append(p)
        p = p.parent
    return out


def _undo_start(root: Path, created: list[Path], before: set[str]) -> None:
    """After a campaign that failed before any trial finished (an executor that could not
    start, a scheduler that went away, Ctrl-C during start-up): remove the files it wrote and
    the directories it created, so that a plain rerun is not refused as "already holds a
    campaign". Nothing that was there before is touched."""
    if any(store.iter_trial_files(root)):
        return
    for name in (store.MANIFEST_JSON, store.TRIALS_CSV, store.SUMMARY_JSON):
        if name not in before:
            with contextlib.suppress(OSError):
                (root / name).unlink()
    store.remove_stale_temp_files(root)
    dirs = [store.trials_dir(root)] if store.TRIALS_SUBDIR not in before else []
    for d in [*dirs, *created]:
        with contextlib.suppress(OSError):
            d.rmdir()  # only if empty


def _run_locked(
    root,
    specs,
    fn_path,
    workers,
    scheduler,
    resume,
    show,
    quiet,
    manifest,
    timeout_wall_s,
    retry,
    label,
) -> pd.DataFrame:
    with store.campaign_lock(root, quiet=quiet):
        store.remove_stale_temp_files(root)
        done = check_existing(root, specs, resume)
        keep = {t: r for t, r in done.items() if r.get("outcome") not in retry}
        todo = [s for s in specs if s.trial_id not in keep]

        manifest_path = root / store.MANIFEST_JSON
        previous = None
        if resume and manifest_path.exists():
            try:
                previous = store.read_json(manifest_path)
            except (OSError, ValueError):
                previous = None
        info = build_manifest(
            specs, fn_path, workers, scheduler, manifest, previous, len(todo), timeout_wall_s
        )
        info["runs"][-1]["resume"] = bool(resume)
        info["runs"][-1]["n_already_done"] = len(keep)
        store.write_json_atomic(manifest_path, info)
        store.trials_dir(root).mkdir(parents=True, exist_ok=True)

        t0 = time.perf_counter()
        bar = _Progress(show, len(specs), keep, label or root.name)

        commit = store.GroupCommit(store.trials_dir(root))

        def on_result(spec: TrialSpec, record: dict) -> None:
            row = make_row(spec, record)
            commit.add(store.write_trial(root, row, durable=False))
            bar.advance(row)

        try:
            with bar:
                run_specs(
                    todo,
                    fn_path,
                    workers=workers,
                    scheduler=scheduler,
                    on_result=on_result,
                    timeout_wall_s=timeout_wall_s,
                    quiet=quiet,
                )
        except KeyboardInterrupt:
            commit.flush()
            store.write_trials_csv(root)
            if not quiet:
                print(
                    f"interrupted: {bar.n_done}/{len(specs)} trials on disk in {root} "
                    "(continue with resume=True / --resume)",
                    file=sys.stderr,
                )
            raise
        finally:
            commit.flush()

        df = store.write_trials_csv(root)
        from .stats import summarize

        summary = summarize(df)
        summary["elapsed_wall_s"] = time.perf_counter() - t0
        summary["n_run"] = len(todo)
        store.write_json_atomic(root / store.SUMMARY_JSON, summary)
        if not quiet:
            rate = summary["success_rate"]
            rate_s = "n/a" if rate is None else f"{100 * rate:.1f} %"
            print(
                f"{summary['n']} trials ({len(todo)} run now) in {root}: success {rate_s} "
                f"[95 % CI {100 * summary['ci_low']:.1f}–{100 * summary['ci_high']:.1f} %], "
                f"outcomes {summary['outcome_counts']}",
                file=sys.stderr,
            )
        return df
