"""The campaign engine: many trials in parallel, each persisted as it ends, resumable.

It knows nothing of grasping and imports nothing else of naograsp (a test checks it): a trial
is a spec and an importable function ``run(spec) -> dict``.

- ``specs``: ``TrialSpec``, deterministic trial ids and seeds, the flat row of a record;
- ``runner``: ``run_campaign`` — lock, resume checks, manifest, trials, trials.csv, summary;
  ``options``: ``RunOptions`` (out, seed, workers, scheduler, resume, quiet), what a command
  passes down to it;
- ``executors`` (in-process, process pool), ``pool`` (one pool for several campaigns, and
  side tasks on it), ``cluster`` (Dask), ``worker`` (the worker side:
  timeouts, crashes as records);
- ``store``: crash-safe files of a campaign directory; ``manifest``: ``manifest.json``;
  ``progress``: the progress bar;
- ``sampling``: cube positions and per-trial seeds; ``stats``: Wilson, Fisher, McNemar and the
  delta-method interval of an improvement.
"""

from .options import RunOptions
from .pool import SideTask, background, worker_pool
from .runner import CampaignError, CampaignInterrupted, check_existing, run_campaign
from .specs import TrialSpec, flatten, hash_config, make_row, make_specs, make_trial_id

__all__ = [
    "CampaignError",
    "RunOptions",
    "CampaignInterrupted",
    "SideTask",
    "TrialSpec",
    "background",
    "check_existing",
    "flatten",
    "hash_config",
    "make_row",
    "make_specs",
    "make_trial_id",
    "run_campaign",
    "worker_pool",
]
