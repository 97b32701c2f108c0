"""`naograsp report` is built from the per-trial records: a damaged or missing trials.csv is
regenerated from trials/*.json, a directory without a campaign is exit 2."""

from __future__ import annotations

from pathlib import Path

import pytest
from cli_run import cli

from naograsp.campaign import make_row, make_specs, store

# Four cube positions; three grasps succeed (the expected report line is written from these).
POSITIONS = [[0.0, -0.1], [0.02, -0.06], [-0.04, -0.12], [0.01, -0.15]]
OUTCOMES = ["success", "success", "missed", "success"]


def _report(directory: Path):
    return cli(["report", directory], directory)


def _reproduction(root: Path) -> Path:
    sweep = root / "sweep"
    specs = make_specs(
        "sweep-virtual-thumb", {"k": 1}, [{"cube_xy": xy} for xy in POSITIONS], seed=0
    )
    for spec, outcome in zip(specs, OUTCOMES, strict=True):
        record = {"outcome": outcome, "success": outcome == "success", "method": "virtual-thumb"}
        store.write_trial(sweep, make_row(spec, record))
    store.write_trials_csv(sweep)
    return sweep


def _cut_inside_a_quoted_field(csv: Path) -> None:
    text = csv.read_text()
    cut = text.index('"[', text.index("\n") + 1) + 4  # inside the first row's cube_xy cell
    csv.write_text(text[:cut])


@pytest.mark.parametrize("damage", ["cut_in_quotes", "empty", "missing", "first_rows_only"])
def test_report_rebuilds_a_damaged_trials_csv_from_the_records(tmp_path, damage):
    sweep = _reproduction(tmp_path)
    csv = sweep / "trials.csv"
    if damage == "cut_in_quotes":
        _cut_inside_a_quoted_field(csv)
    elif damage == "empty":
        csv.write_text("")
    elif damage == "missing":
        csv.unlink()
    else:  # a clean cut after two rows: parses, but silently short
        csv.write_text("".join(csv.read_text().splitlines(keepends=True)[:3]))

    r = _report(tmp_path)

    assert r.returncode == 0, r.stderr
    report = (tmp_path / "report.md").read_text()
    assert "| successful grasps | 3/4 = 75 %" in report
    rows = store.read_trials_csv(sweep)
    assert sorted(rows["trial_id"]) == sorted(p.stem for p in store.iter_trial_files(sweep))
    assert list(rows["outcome"]) == OUTCOMES


def test_report_on_a_directory_without_a_campaign_is_exit_2(tmp_path):
    (tmp_path / "sweep").mkdir()  # an empty campaign directory is still no campaign
    r = _report(tmp_path)
    assert r.returncode == 2 and "holds no campaign" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert not (tmp_path / "report.md").exists()


@pytest.mark.parametrize("content", ["", 'seed,table_normal_error_deg\n0,4.1\n1,"5.', "seed\n0\n"])
def test_a_damaged_csv_without_records_is_exit_2(tmp_path, content):
    """table_plane.csv has no per-trial records behind it: a damaged one is named, not trusted."""
    (tmp_path / "table_plane.csv").write_text(content)
    r = _report(tmp_path)
    assert r.returncode == 2, r.stderr
    assert "table_plane.csv" in r.stderr and "damaged" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert not (tmp_path / "report.md").exists()
