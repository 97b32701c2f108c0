"""Time the arm's reach grid of a sweep (``studies.sweep_reach``: level-hand IK and a collision
check per grid point) for the virtual thumb's and the mbt's grasp over paper 000's region, and
print a digest of each grid (the same digest from two checkouts: the same grid).

    python bench/reach_grid.py          # this checkout
    PYTHONPATH=/path/to/other/checkout python bench/reach_grid.py
"""

from __future__ import annotations

import hashlib
import time

import naograsp
from naograsp.experiment.config import NaograspConfig
from naograsp.experiment.reproduction import campaign_configs
from naograsp.experiment.studies import sweep_reach
from naograsp.experiment.workspace import sweep_geometry


def main() -> None:
    print(naograsp.__file__)
    for name in ("sweep", "gains"):  # the virtual thumb's campaign config, the mbt's
        cfg = campaign_configs(NaograspConfig())[name]
        region = sweep_geometry(cfg).region
        t = time.perf_counter()
        grid = sweep_reach(cfg, region)
        dt = time.perf_counter() - t
        digest = hashlib.sha1(grid.mask.tobytes() + grid.xs.tobytes() + grid.ys.tobytes())
        print(
            f"{cfg.trial.method}: {grid.mask.shape[0]}x{grid.mask.shape[1]} points, "
            f"{int(grid.mask.sum())} reachable, {dt:.2f} s, grid {digest.hexdigest()[:12]}"
        )


if __name__ == "__main__":
    main()
