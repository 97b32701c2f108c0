"""What a new user tripped on (issue 22), each through the command line, in this process
(``cli_run.cli``): every case exits as the README says, with one line naming what is wrong."""

from __future__ import annotations

import pytest
from cli_run import cli


def _refused(r, *needles: str) -> str:
    """Exit 2 with one line on stderr holding every needle; that line."""
    lines = r.error_lines()
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert len(lines) == 1, lines
    for n in needles:
        assert n in lines[0], (n, lines[0])
    assert "Traceback" not in r.stderr and r.stdout == ""
    return lines[0]


# ------------------------------------------------------------------ item 5: --out ""


@pytest.mark.parametrize(
    "args,option",
    [
        (["trial", "--out", ""], "--out"),
        (["sweep-grid", "--positions", "2", "--out", ""], "--out"),
        (["compare-gains", "--repeats", "1", "--out", ""], "--out"),
        (["reproduce", "--quick", "--out", ""], "--out"),
        (["table-plane", "--n", "1", "--out", ""], "--out"),
        (["scene", "--out", ""], "--out"),
        (["trial", "--config", "", "--out", "t"], "--config"),
        (["report", ""], "DIRECTORY"),
    ],
)
def test_an_empty_path_is_refused_and_nothing_is_written_here(tmp_path, args, option):
    _refused(cli(args, tmp_path), option, "empty path")
    assert list(tmp_path.iterdir()) == []
