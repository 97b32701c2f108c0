import json
import os

import numpy as np
import pandas as pd
import pytest

from naograsp.campaign import store


def test_write_json_atomic_roundtrip_and_no_leftovers(tmp_path):
    path = tmp_path / "sub" / "manifest.json"
    obj = {"a": np.float64(1.5), "b": np.arange(3), "c": (1, 2), "n": np.int32(7)}
    store.write_json_atomic(path, obj)
    assert json.loads(path.read_text()) == {"a": 1.5, "b": [0, 1, 2], "c": [1, 2], "n": 7}
    store.write_json_atomic(path, {"v": 2})  # replaces
    assert json.loads(path.read_text()) == {"v": 2}
    assert sorted(p.name for p in path.parent.iterdir()) == ["manifest.json"]


def test_failed_write_leaves_old_file_and_no_temp(tmp_path):
    path = tmp_path / "x.json"
    store.write_json_atomic(path, {"v": 1})

    class Boom:
        def tolist(self):
            raise RuntimeError("cannot serialise")

    with pytest.raises(RuntimeError):
        store.write_json_atomic(path, {"v": Boom()})
    assert json.loads(path.read_text()) == {"v": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["x.json"]


def test_load_done_skips_temp_corrupt_and_mismatched(tmp_path):
    store.write_trial(tmp_path, {"trial_id": "c-00001-r00", "success": True, "outcome": "success"})
    store.write_trial(tmp_path, {"trial_id": "c-00000-r00", "success": False, "outcome": "x"})
    d = store.trials_dir(tmp_path)
    (d / "c-00002-r00.json").write_text('{"trial_id": "c-00002-r00", "succ')  # torn write
    (d / ".c-00003-r00.json.abc123.tmp").write_text('{"trial_id": "c-00003-r00"}')
    (d / "c-00004-r00.json").write_text('{"trial_id": "other"}')  # wrong name
    (d / "c-00005-r00.json").write_text("[1, 2]")  # not an object
    done, bad = store.scan_trials(tmp_path)
    assert sorted(done) == ["c-00000-r00", "c-00001-r00"]
    assert sorted(p.name for p in bad) == [
        "c-00002-r00.json",
        "c-00004-r00.json",
        "c-00005-r00.json",
    ]
    assert store.load_done(tmp_path) == done
    assert store.remove_stale_temp_files(tmp_path) == 1
    assert store.load_done(tmp_path / "nothing-here") == {}


def test_trial_id_must_be_a_safe_file_name(tmp_path):
    for bad in ["../evil", "a/b", ".hidden", "", "sp ace"]:
        with pytest.raises(ValueError):
            store.write_trial(tmp_path, {"trial_id": bad})


def test_write_trials_csv_sorted_union_of_columns(tmp_path):
    store.write_trial(
        tmp_path,
        {
            "trial_id": "t-2",
            "outcome": "success",
            "success": True,
            "n": 3,
            "xy": [0.1, 0.2],
            "a_wall_s": 1.0,
            "_traceback": "hidden",
        },
    )
    store.write_trial(
        tmp_path,
        {
            "trial_id": "t-1",
            "outcome": "sim_error",
            "success": False,
            "error": "E: x",
            "extra": "only here",
            "f": 0.1 + 0.2,
        },
    )
    df = store.write_trials_csv(tmp_path)
    assert list(df["trial_id"]) == ["t-1", "t-2"]
    assert set(df.columns) == {
        "trial_id",
        "outcome",
        "success",
        "error",
        "n",
        "xy",
        "extra",
        "f",
        "a_wall_s",
    }
    assert list(df.columns)[:4] == ["trial_id", "outcome", "success", "error"]
    assert df.columns[-1] == "a_wall_s"
    back = store.read_trials_csv(tmp_path)
    assert list(back["trial_id"]) == ["t-1", "t-2"]
    assert back.loc[0, "f"] == 0.1 + 0.2  # exact float round trip
    assert back.loc[1, "n"] == 3 and pd.isna(back.loc[0, "n"])
    assert json.loads(back.loc[1, "xy"]) == [0.1, 0.2]
    assert "_traceback" not in back.columns
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".tmp")]


def test_campaign_lock_is_exclusive(tmp_path):
    with store.campaign_lock(tmp_path):
        with pytest.raises(RuntimeError, match="in use"):
            with store.campaign_lock(tmp_path):
                pass
    with store.campaign_lock(tmp_path):  # released
        pass
