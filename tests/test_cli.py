"""Bad input: exit code 2, one line naming the problem, no results directory (the command run
in this process, ``cli_run.cli``)."""

import pytest
from cli_run import cli


def _run(args, tmp_path):
    return cli(args, tmp_path)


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


@pytest.mark.parametrize(
    "toml,needle",
    [
        ("[virtual_thumb]\nservo_gain = -1.0\n", "servo_gain"),
        ("[mbt.tasks.visibility]\nlam = -0.1\n", "lam"),
        ("[mbt.tasks.pregrasp]\nlam1 = -2.0\n", "lam1"),
        ("[mbt.tasks.grasp]\nadaptive_b = -2.0\n", "adaptive_b"),
        ("[mbt.servo]\nno_such_knob = 1\n", "no_such_knob"),
    ],
)
def test_negative_gains_and_unknown_method_keys_exit_2(tmp_path, toml, needle):
    cfg = tmp_path / "c.toml"
    cfg.write_text(toml)
    out = tmp_path / "out"
    r = _run(["trial", "--method", "mbt", "--config", str(cfg), "--out", str(out)], tmp_path)
    assert r.returncode == 2 and needle in r.stderr, r.stderr
    assert not out.exists()


def test_config_method_is_not_overridden_by_cli_defaults(tmp_path):
    """A config saying method = "mbt" runs mbt when --method is not given."""
    import json

    cfg = tmp_path / "c.toml"
    cfg.write_text('[trial]\nmethod = "mbt"\nsim_time_budget_s = 2.0\n')
    out = tmp_path / "out"
    r = _run(["trial", "--config", str(cfg), "--out", str(out)], tmp_path)
    assert r.returncode == 0, r.stderr
    rec = json.loads((out / "trial.json").read_text())
    assert rec["method"] == "mbt" and rec["outcome"] == "timeout"
