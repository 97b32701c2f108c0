"""`RunOptions`: how a command runs its campaigns, one object from the command line to the
engine (issue 21) instead of the same six parameters repeated at every level."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from .runner import run_campaign
from .specs import TrialSpec


@dataclass(frozen=True)
class RunOptions:
    """``out``: the output directory; ``seed``: the campaign seed (positions and per-trial
    seeds derive from it); ``workers``: local processes (1: in this process); ``scheduler``: a
    Dask scheduler (then ``workers`` is ignored by the engine); ``resume``: complete the
    campaign(s) in ``out``; ``quiet``: no progress bar, no output."""

    out: Path
    seed: int = 0
    workers: int = 1
    scheduler: str | None = None
    resume: bool = False
    quiet: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "out", Path(self.out))

    def under(self, name: str) -> RunOptions:
        """The same options for the campaign in ``out / name`` (one study of several)."""
        return dataclasses.replace(self, out=self.out / name)

    @property
    def pool_workers(self) -> int:
        """The size of the local pool a command keeps for its campaigns and side tasks
        (``campaign.worker_pool``); 1 (none) on a Dask scheduler."""
        return self.workers if self.scheduler is None else 1

    def run(self, specs: Iterable[TrialSpec], fn_path: str, **engine: Any) -> pd.DataFrame:
        """``run_campaign`` into ``out`` with these options (progress bar unless quiet);
        ``engine``: its other keywords (manifest, timeout_wall_s, retry_outcomes, label)."""
        return run_campaign(
            self.out,
            specs,
            fn_path,
            workers=self.workers,
            scheduler=self.scheduler,
            resume=self.resume,
            progress=not self.quiet,
            quiet=self.quiet,
            **engine,
        )
