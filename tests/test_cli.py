"""Bad input: exit code 2, one line naming the problem, no results directory."""

import subprocess
import sys

import pytest


def _run(args, tmp_path):
    return subprocess.run(
        [sys.executable, "-m", "naograsp.cli", *args],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )


@pytest.mark.parametrize(
    "args,needle",
    [
        (["trial", "--cube-x", "0.6"], "off the table"),
        (["trial", "--method", "teleport"], "method"),
        (["trial", "--realism", "perfect"], "realism"),
        (["trial", "--perception", "psychic"], "perception"),
        (["trial", "--gain", "turbo", "--method", "mbt"], "gain"),
    ],
)
def test_bad_trial_input_exits_2_without_output(tmp_path, args, needle):
    out = tmp_path / "out"
    r = _run([*args, "--out", str(out)], tmp_path)
    assert r.returncode == 2, r.stderr
    lines = [ln for ln in r.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0]
    assert not out.exists()


def test_unreadable_and_invalid_configs(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("this is = = not toml")
    unknown = tmp_path / "unknown.toml"
    unknown.write_text("[trial]\nseed = 1\nwobble = 3\n")
    wrong_type = tmp_path / "type.toml"
    wrong_type.write_text("[scene]\ntable_height = 'high'\n")
    out_of_range = tmp_path / "range.toml"
    out_of_range.write_text("[scene]\ncube_size = 0.5\n")
    for path, needle in (
        (bad, "TOML"),
        (unknown, "wobble"),
        (wrong_type, "table_height"),
        (out_of_range, "cube_size"),
        (tmp_path / "missing.toml", "not found"),
    ):
        out = tmp_path / f"out_{path.stem}"
        r = _run(["trial", "--config", str(path), "--out", str(out)], tmp_path)
        assert r.returncode == 2, (path, r.stderr)
        assert needle in r.stderr and len(r.stderr.strip().splitlines()) == 1
        assert not out.exists()
