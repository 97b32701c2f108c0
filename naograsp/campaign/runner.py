"""The campaign engine: run many trials, persist each as it ends, resume after a crash.

The engine knows nothing about what a trial does.  A trial is a :class:`~.specs.TrialSpec` and a
module-level function ``run(spec) -> dict`` named by an import path
(``"naograsp.experiment.studies:run_trial_spec"``) so that worker processes can import it.
Each finished trial becomes one flat row (``specs.make_row``), written at once to
``DIR/trials/<trial_id>.json`` (``store``); ``trials.csv`` and ``summary.json`` are rebuilt from
those files at the end.

Resume.  A trial is *done* when ``DIR/trials/<trial_id>.json`` is a complete, parseable record
(files are written atomically, so a SIGKILL leaves either a complete file or a hidden temp
file that is ignored).  ``resume=True`` runs only the specs that are not done (plus those whose
outcome is in ``retry_outcomes``) after checking that every done record belongs to this
campaign: same trial ids, same ``config_hash``, same params.  Re-running a trial overwrites its
own file, so no trial can appear twice.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from . import store
from .executors import run_specs
from .manifest import build_manifest
from .progress import Progress
from .specs import TrialSpec, flat_params, flatten, make_row
from .stats import summarize
from .worker import resolve_callable


class CampaignError(RuntimeError):
    """The output directory does not match the campaign being run."""


class CampaignInterrupted(KeyboardInterrupt):
    """Ctrl-C during a campaign: every finished trial is on disk (``n_done`` of ``n_total`` in
    ``root``, trials.csv rebuilt from them); ``resume=True`` completes it."""

    def __init__(self, root: Path, n_done: int, n_total: int) -> None:
        super().__init__(
            f"interrupted: {n_done}/{n_total} trials on disk in {root}; run it again with "
            "resume=True to complete it"
        )
        self.root, self.n_done, self.n_total = root, n_done, n_total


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
            pair = next(
                ((r, by_id[t]) for t, r in done.items()
                 if t in by_id and r.get("config_hash") != by_id[t].config_hash),
                None,
            )  # fmt: skip
            detail = (
                _config_changes(root, str(pair[0].get("config_hash")), pair[1])
                if pair
                else f"config_hash {', '.join(hashes_on_disk)} vs {', '.join(hashes_here)}"
            )
            raise CampaignError(
                f"{root} already holds {len(done)} trials of another configuration ({detail}); "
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
                f"cannot resume {root}: its trials were run with other settings "
                f"({_config_changes(root, str(rec.get('config_hash')), spec)})"
            )
        for k, v in flat_params(spec).items():
            if k not in rec:
                raise CampaignError(
                    f"cannot resume {root}: trial {tid} has no {k} (this campaign runs it with "
                    f"{k} {v!r}); the record is not of this campaign"
                )
            if rec[k] != v:
                raise CampaignError(
                    f"cannot resume {root}: trial {tid} was run with {k} {rec[k]!r} before, "
                    f"this campaign runs it with {k} {v!r} now"
                )
    return done


MAX_CHANGES_NAMED = 4  # a refused resume names this many differing settings, then counts them


def _config_changes(root: Path, old_hash: str, spec: TrialSpec) -> str:
    """Which settings differ between the configuration the stored trials ran with (the
    campaign's manifest.json keeps it by hash) and ``spec``'s: ``key old before, new now``;
    the two hashes when the manifest does not have it."""
    fallback = f"config_hash {old_hash} before, {spec.config_hash} now"
    try:
        manifest = store.read_json(Path(root) / store.MANIFEST_JSON)
    except (OSError, ValueError):
        return fallback
    if not isinstance(manifest, dict):
        return fallback
    configs = dict(manifest.get("configs") or {})
    if manifest.get("config_hash") and isinstance(manifest.get("config"), dict):
        configs.setdefault(manifest["config_hash"], manifest["config"])
    old = configs.get(old_hash)
    if not isinstance(old, dict):
        return fallback
    a, b = flatten(old), flatten(store.to_jsonable(spec.config))
    changed = [k for k in sorted(set(a) | set(b)) if a.get(k, _ABSENT) != b.get(k, _ABSENT)]
    if not changed:
        return fallback
    named = [
        f"{k} {_show(a.get(k, _ABSENT))} before, {_show(b.get(k, _ABSENT))} now"
        for k in changed[:MAX_CHANGES_NAMED]
    ]
    more = len(changed) - len(named)
    return "; ".join(named) + (f"; and {more} more settings" if more else "")


_ABSENT = object()


def _show(v: Any) -> str:
    return "(not set)" if v is _ABSENT else repr(v)


# --------------------------------------------------------------------------- entry point


@dataclass(frozen=True)
class _Options:
    """How one call of :func:`run_campaign` runs (its arguments, checked)."""

    fn_path: str
    workers: int
    scheduler: str | None
    resume: bool
    show: bool  # the progress bar
    quiet: bool
    manifest: Mapping[str, Any] | None
    timeout_wall_s: float | None
    retry: frozenset[str]
    label: str | None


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
    trials of another campaign/config (naming the settings that differ).  On KeyboardInterrupt
    every finished trial is already on disk; trials.csv is rebuilt from them and
    :class:`CampaignInterrupted` (a KeyboardInterrupt) says how many.
    """
    specs = _checked_specs(specs, fn_path)
    root = Path(out_dir)
    options = _Options(
        fn_path,
        workers,
        scheduler,
        resume,
        progress and not quiet,
        quiet,
        manifest,
        timeout_wall_s,
        frozenset(retry_outcomes),
        label,
    )
    created = _missing_dirs(root)
    before = {p.name for p in root.iterdir()} if root.is_dir() else set()
    try:
        return _run_locked(root, specs, options)
    except BaseException:
        _undo_start(root, created, before)
        raise


def _checked_specs(specs: Iterable[TrialSpec], fn_path: str) -> list[TrialSpec]:
    """The specs as a list, refused (ValueError) with duplicate or unsafe trial ids; the trial
    function imported once here to fail fast on a wrong path, before any worker starts."""
    specs = list(specs)
    ids = [s.trial_id for s in specs]
    if len(set(ids)) != len(ids):
        dup = sorted({t for t in ids if ids.count(t) > 1})
        raise ValueError(f"duplicate trial ids: {dup[:5]}")
    for t in ids:
        store.check_trial_id(t)
    resolve_callable(fn_path)
    return specs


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


def _run_locked(root: Path, specs: list[TrialSpec], o: _Options) -> pd.DataFrame:
    with store.campaign_lock(root, quiet=o.quiet):
        store.remove_stale_temp_files(root)
        done = check_existing(root, specs, o.resume)
        keep = {t: r for t, r in done.items() if r.get("outcome") not in o.retry}
        todo = [s for s in specs if s.trial_id not in keep]
        _write_manifest(root, specs, o, len(todo), len(keep))
        store.trials_dir(root).mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        _execute(root, specs, todo, keep, o)
        return _finish(root, len(todo), t0, o.quiet)


def _write_manifest(
    root: Path, specs: list[TrialSpec], o: _Options, n_todo: int, n_kept: int
) -> None:
    """manifest.json with this (re)start appended to the previous run's, if resuming."""
    manifest_path = root / store.MANIFEST_JSON
    previous = None
    if o.resume and manifest_path.exists():
        try:
            previous = store.read_json(manifest_path)
        except (OSError, ValueError):
            previous = None
    info = build_manifest(
        specs, o.fn_path, o.workers, o.scheduler, o.manifest, previous, n_todo, o.timeout_wall_s
    )
    info["runs"][-1]["resume"] = bool(o.resume)
    info["runs"][-1]["n_already_done"] = n_kept
    store.write_json_atomic(manifest_path, info)


def _execute(
    root: Path,
    specs: list[TrialSpec],
    todo: list[TrialSpec],
    keep: Mapping[str, dict],
    o: _Options,
) -> None:
    """Run ``todo``, each record written to trials/ as it arrives (fsynced in groups). On
    KeyboardInterrupt trials.csv is rebuilt from what finished and CampaignInterrupted raised."""
    bar = Progress(o.show, len(specs), keep, o.label or root.name)
    commit = store.GroupCommit(store.trials_dir(root))

    def on_result(spec: TrialSpec, record: dict) -> None:
        row = make_row(spec, record)
        commit.add(store.write_trial(root, row, durable=False))
        bar.advance(row)

    try:
        with bar:
            run_specs(
                todo,
                o.fn_path,
                workers=o.workers,
                scheduler=o.scheduler,
                on_result=on_result,
                timeout_wall_s=o.timeout_wall_s,
                quiet=o.quiet,
            )
    except KeyboardInterrupt as e:
        commit.flush()
        store.write_trials_csv(root)
        raise CampaignInterrupted(root, bar.n_done, len(specs)) from e
    finally:
        commit.flush()


def _finish(root: Path, n_run: int, t0: float, quiet: bool) -> pd.DataFrame:
    """trials.csv and summary.json from the trial files; the one-line summary on stderr."""
    df = store.write_trials_csv(root)
    summary = summarize(df)
    summary["elapsed_wall_s"] = time.perf_counter() - t0
    summary["n_run"] = n_run
    store.write_json_atomic(root / store.SUMMARY_JSON, summary)
    if not quiet:
        rate = summary["success_rate"]
        rate_s = "n/a" if rate is None else f"{100 * rate:.1f} %"
        print(
            f"{summary['n']} trials ({n_run} run now) in {root}: success {rate_s} "
            f"[95 % CI {100 * summary['ci_low']:.1f}–{100 * summary['ci_high']:.1f} %], "
            f"outcomes {summary['outcome_counts']}",
            file=sys.stderr,
        )
    return df
