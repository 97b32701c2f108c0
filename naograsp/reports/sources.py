"""Reading a report directory: campaign tables from their per-trial records, CSVs and JSON files
the campaigns wrote; ``ReportError`` for a directory or table that cannot be used."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from naograsp.campaign import store


class ReportError(ValueError):
    """A report directory that holds no campaign, or a table that cannot be rebuilt."""


def campaign_dirs(root: Path) -> list[Path]:
    """``root`` and its subdirectories that hold a campaign's per-trial records (``trials/``)."""
    root = Path(root)
    dirs = [root] if store.trials_dir(root).is_dir() else []
    if root.is_dir():
        dirs += [d for d in sorted(root.iterdir()) if store.trials_dir(d).is_dir()]
    return dirs


def damaged_records(root: Path) -> list[tuple[Path, str]]:
    """The trial records under ``root`` (``campaign_dirs``) that cannot be read as a record:
    (file, what is wrong). A report built from the others would be silently short."""
    out = []
    for d in campaign_dirs(root):
        for p in store.scan_trials(d)[1]:
            try:
                rec = json.loads(p.read_text(encoding="utf-8"))
            except (OSError, UnicodeDecodeError, ValueError) as e:
                out.append((p, f"not a complete JSON record ({type(e).__name__})"))
                continue
            if not isinstance(rec, dict):
                out.append((p, "not a JSON object"))
            else:
                out.append((p, f"its trial_id {rec.get('trial_id')!r} is not its file name"))
    return out


def damaged_error(damaged: list[tuple[Path, str]]) -> ReportError:
    """The one-line refusal of a report over damaged records."""
    p, why = damaged[0]
    more = f" (and {len(damaged) - 1} more damaged records)" if len(damaged) > 1 else ""
    return ReportError(
        f"{p}: damaged trial record, {why}{more}; nothing was rewritten. Rerun its campaign "
        "with --resume to redo the trial, or pass --skip-damaged to build the report without it"
    )


def campaign_table(directory: Path) -> pd.DataFrame | None:
    """A campaign's trials table, from its per-trial records (``trials/*.json``, the source of
    truth): ``trials.csv`` is regenerated from them whatever state it is in (cut short, empty,
    deleted). Without records, an intact ``trials.csv`` is used; None: no campaign here."""
    if any(store.iter_trial_files(directory)):
        store.write_trials_csv(directory)
        return store.read_trials_csv(directory)
    if (directory / store.TRIALS_CSV).exists():
        return read_csv(directory / store.TRIALS_CSV, ("trial_id", "success"))
    return None


def read_csv(path: Path, columns: tuple[str, ...]) -> pd.DataFrame:
    """A CSV that has no per-trial records behind it; ReportError if it is damaged."""
    try:
        df = pd.read_csv(path)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, OSError) as e:
        raise ReportError(
            f"{path}: damaged ({str(e).splitlines()[0]}); rerun the command that wrote it"
        ) from None
    missing = [c for c in columns if c not in df.columns]
    if missing:
        raise ReportError(
            f"{path}: damaged (no column {', '.join(missing)}); rerun the command that wrote it"
        )
    return df


def read_json(p: Path):
    """The JSON file's content, None if it is missing or not JSON."""
    try:
        return json.loads(p.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None
