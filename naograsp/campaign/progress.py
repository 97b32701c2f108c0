"""The campaign's progress bar (rich): done / total, running success rate, ETA."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any


def progress_bar(status: str) -> Any:
    """A rich progress bar: description, bar, done/total, ``status`` (a rich format of the task's
    fields), elapsed time and ETA; every progress bar of naograsp's long runs."""
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn(status),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
    )


class Progress:
    """rich progress bar with ETA and running success rate (or nothing when disabled)."""

    def __init__(self, enabled: bool, total: int, done: Mapping[str, dict], label: str):
        self.n_done = len(done)
        self.n_ok = sum(1 for r in done.values() if r.get("success") is True)
        self.bar = None
        if not enabled:
            return
        self.bar = progress_bar("success {task.fields[rate]}")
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
