"""Campaign-scale checks (pytest -m slow; about a minute on 2 cores): the quick reproduction end
to end through the CLI, and `report` rebuilding it from the CSVs alone."""

import json
import subprocess
import sys

import pytest

pytestmark = pytest.mark.slow


def test_reproduce_quick_writes_a_complete_report(tmp_path):
    out = tmp_path / "r"
    cmd = [
        sys.executable,
        "-m",
        "naograsp.cli",
        "reproduce",
        "--quick",
        "--workers",
        "2",
        "--quiet",
        "--out",
        str(out),
    ]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    report = (out / "report.md").read_text()
    for needle in ("Table plane", "success map", "Table II", "What matches", "Method comparison"):
        assert needle in report
    for f in (
        "sweep/success_map.png",
        "sweep_ideal/success_map.png",
        "gains/table2.csv",
        "gains/error_curves.png",
        "gains/gain_curves.png",
        "table_plane.csv",
        "compare/success_maps.png",
        "compare/compare.md",
    ):
        assert (out / f).stat().st_size > 0, f
    summary = json.loads((out / "sweep" / "summary.json").read_text())
    assert (
        summary["n"] == 12
        and 0.0 <= summary["ci_low"] <= summary["success_rate"] <= summary["ci_high"]
    )
    (out / "report.md").unlink()
    r = subprocess.run(
        [sys.executable, "-m", "naograsp.cli", "report", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0 and (out / "report.md").read_text() == report
