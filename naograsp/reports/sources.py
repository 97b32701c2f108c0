"""Reading a report directory: campaign tables from their per-trial records, CSVs and JSON files
the campaigns wrote; ``ReportError`` for a directory or table that cannot be used."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from naograsp.campaign import store


class ReportError(ValueError):
    """A report directory that holds no campaign, or a table that cannot be rebuilt."""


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
