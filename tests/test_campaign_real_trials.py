"""Real trials through the campaign engine: same seed and config -> identical trials.csv rows with
1 worker, 2 worker processes and a Dask LocalCluster (campaign-scale: ~10 s, in the slow set that
CI runs; the engine's own determinism with fake trials is in test_campaign_engine)."""

import pandas as pd
import pytest

from naograsp import campaign as camp
from naograsp.experiment.config import load_config
from naograsp.experiment.studies import TRIAL_FN

pytestmark = pytest.mark.slow


def _rows(df: pd.DataFrame) -> pd.DataFrame:
    keep = [c for c in df.columns if not c.endswith("_wall_s")]  # every wall-clock column
    return df[keep].sort_values("trial_id").reset_index(drop=True)


@pytest.mark.parametrize("perception", ["vision"])
def test_real_trials_identical_across_executors(tmp_path, perception):
    cfg = load_config(None, {"trial": {"realism": "paper", "perception": perception}})
    params = [{"cube_xy": [0.0, -0.10]}, {"cube_xy": [0.02, -0.06]}, {"cube_xy": [-0.08, -0.05]}]
    specs = camp.make_specs("det", cfg.model_dump(mode="json"), params, repeats=1, seed=11)
    frames = []
    for name, kw in (
        ("serial", {"workers": 1}),
        ("pool", {"workers": 2}),
        ("dask", {"workers": 2, "scheduler": "local"}),
    ):
        df = camp.run_campaign(tmp_path / name, specs, TRIAL_FN, quiet=True, progress=False, **kw)
        frames.append(_rows(df))
    assert len(frames[0]) == 3
    assert frames[0]["outcome"].notna().all()
    pd.testing.assert_frame_equal(frames[0], frames[1])
    pd.testing.assert_frame_equal(frames[0], frames[2])
