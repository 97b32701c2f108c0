"""What a new user tripped on (issue 22), each through the command line, in this process
(``cli_run.cli``): every case exits as the README says, with one line naming what is wrong."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pandas as pd
import pytest
from cli_run import cli, stub_reach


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


# ------------------------------------------------------------------ item 6: bow-tie region

BOW_TIES = {
    # symmetric: its signed area is 0 (the old check said "encloses no area")
    "symmetric": "[[0.0, -0.15], [0.05, -0.05], [0.05, -0.15], [0.0, -0.05]]",
    # lopsided: a non-zero area, so nothing refused it before
    "lopsided": "[[0.0, -0.15], [0.06, -0.15], [0.06, -0.05], [0.02, -0.17]]",
}


@pytest.mark.parametrize("shape", sorted(BOW_TIES))
def test_a_self_intersecting_region_is_refused_before_any_work(tmp_path, shape):
    toml = tmp_path / "c.toml"
    toml.write_text(f"[campaign]\nregion = {BOW_TIES[shape]}\n")
    out = tmp_path / "s"
    line = _refused(
        cli(["sweep-grid", "--config", toml, "--positions", 2, "--out", out], tmp_path),
        "campaign.region",
        "crosses itself",
    )
    assert "encloses no area" not in line
    assert not out.exists()


def test_crossing_edges_on_hand_drawn_polygons():
    from naograsp.campaign.sampling import crossing_edges

    square = [[0, 0], [1, 0], [1, 1], [0, 1]]
    assert crossing_edges(square) is None
    assert crossing_edges([*square, [0, 0]]) is None  # a ring closed by its first vertex
    assert crossing_edges([[0, 0], [2, 0], [2, 2], [1, 0.5], [0, 2]]) is None  # concave
    a, b = crossing_edges([[0, 0], [1, 1], [1, 0], [0, 1]])
    assert a.tolist() == [[0, 0], [1, 1]] and b.tolist() == [[1, 0], [0, 1]]
    # an edge that only touches another (vertex (1, 0) lies on the bottom edge)
    a, b = crossing_edges([[0, 0], [2, 0], [2, 1], [1, 0], [0, 1]])
    assert a.tolist() == [[0, 0], [2, 0]] and b.tolist() == [[2, 1], [1, 0]]


# ------------------------------------------------------------------ item 4: dataclass configs

DC = "method_fixtures:DataclassConfigured"  # config_model: a dataclass SpeedConfig(speed: float)


@pytest.mark.parametrize(
    "section,needles",
    [
        ('speed = "fast"', ["speed", "valid number", "'fast'"]),
        ("speed = true", ["speed", "valid number"]),
        ("speed = nan", ["speed", "finite"]),
        ("sped = 2.0", ["sped", "unknown key"]),
        ("speed = -2.0", ["speed must be > 0"]),  # the dataclass's own __post_init__ check
    ],
)
def test_a_dataclass_config_is_validated_like_a_pydantic_one(tmp_path, section, needles):
    toml = tmp_path / "c.toml"
    toml.write_text(f'[methods."{DC}"]\n{section}\n')
    out = tmp_path / "t"
    line = _refused(
        cli(["trial", "--method", DC, "--config", toml, "--out", out], tmp_path), DC, *needles
    )
    assert "__init__" not in line and "TypeError" not in line
    assert not out.exists()


def test_a_dataclass_config_keeps_its_types_and_defaults():
    from naograsp.experiment.config import load_config, trial_settings
    from naograsp.methods import registry

    cfg = load_config(None, {"trial": {"method": DC}})
    assert registry.build_method(trial_settings(cfg)).config.speed == 1.0  # the default
    cfg = cfg.model_copy(update={"methods": {DC: {"speed": 3}}})  # an int where a float goes
    speed = registry.build_method(trial_settings(cfg)).config.speed
    assert speed == 3.0 and type(speed) is float


# ------------------------------------------------------------------ item 3: the plugin guide

README = Path(__file__).resolve().parents[1] / "README.md"


def readme_plugin() -> str:
    """The README's complete plugin example: the python block that starts with `# my_method.py`."""
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    mine = [b for b in blocks if b.startswith("# my_method.py\n")]
    assert len(mine) == 1, "the README's plugin example is gone"
    return mine[0]


def test_the_readme_plugin_runs_as_written(tmp_path):
    (tmp_path / "my_method.py").write_text(readme_plugin())
    (tmp_path / "c.toml").write_text('[methods."my_method:RaiseAndClose"]\nwait_cycles = 15\n')
    args = ["trial", "--method", "my_method:RaiseAndClose", "--config", "c.toml"]
    r = cli([*args, "--out", "runs/mine"], tmp_path)
    assert r.returncode == 0, r.stderr
    rec = json.loads((tmp_path / "runs/mine/trial.json").read_text())
    assert rec.get("error") is None and rec["outcome"] == "missed"  # closed on air, as it says
    assert 0 < rec["mean_red"] < 255
    trace = pd.read_csv(tmp_path / "runs/mine/trace.csv")
    assert len(trace) == 15 and set(trace["phase"]) == {"raise"}  # the config reached it
    assert trace["gripper_z"].iloc[-1] > trace["gripper_z"].iloc[0] + 0.005  # the arm rose


def test_the_readme_names_where_the_plugin_types_come_from():
    text = README.read_text()
    for name in ("naograsp.methods.base.MethodResult", "naograsp.methods.base.MethodContext"):
        assert name in text
    assert "open_hand(side)" in text and "close_hand(side)" in text


def test_a_method_that_raises_makes_trial_exit_1_with_the_record_written(tmp_path):
    out = tmp_path / "t"
    r = cli(["trial", "--method", "method_fixtures:OpensHandWithoutSide", "--out", out], tmp_path)
    assert r.returncode == 1, (r.returncode, r.stderr)
    lines = r.error_lines()
    assert len(lines) == 1 and "TypeError" in lines[0] and "open_hand" in lines[0], lines
    rec = json.loads((out / "trial.json").read_text())
    assert rec["outcome"] == "sim_error" and rec["error"].startswith("TypeError")
    assert "Traceback" in rec["traceback"]
    assert "SIM_ERROR" in r.stdout  # the summary line still says what happened


def test_a_campaign_of_a_raising_method_counts_sim_error_and_exits_0(tmp_path, monkeypatch):
    stub_reach(monkeypatch)  # the reach grid is not under test
    out = tmp_path / "s"
    args = ["sweep-grid", "--method", "method_fixtures:OpensHandWithoutSide", "--positions", 2]
    r = cli([*args, "--workers", 1, "--quiet", "--out", out], tmp_path)
    assert r.returncode == 0, r.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n"] == 2 and summary["outcome_counts"] == {"sim_error": 2}


# ------------------------------------------------------------------ item 7: unused options


@pytest.mark.parametrize(
    "args,needles",
    [
        (["trial", "--gain", "adaptive"], ["--gain is not used by method virtual-thumb"]),
        (
            ["trial", "--method", "method_fixtures:DataclassConfigured", "--perception", "oracle"],
            ["--perception oracle", "method_fixtures:DataclassConfigured"],
        ),
        (
            ["compare-methods", "--methods", "virtual-thumb,examples.blob_servo:BlobServo"]
            + ["--gain", "switching", "--positions", 2],
            ["--gain is not used by any of the methods virtual-thumb, examples.blob_servo"],
        ),
    ],
)
def test_an_option_the_method_does_not_use_is_refused(tmp_path, args, needles):
    out = tmp_path / "out"
    _refused(cli([*args, "--out", out], tmp_path), *needles)
    assert not out.exists()


def test_options_a_method_declares_are_accepted():
    from naograsp.experiment.config import load_config
    from naograsp.methods.registry import trial_options

    names = {"trial.gain": "--gain", "trial.perception": "--perception"}
    assert trial_options("mbt") == {"gain", "oracle", "init"}
    assert trial_options("virtual-thumb") == {"oracle"}
    over = {"trial": {"method": "mbt", "gain": "adaptive", "perception": "oracle"}}
    assert load_config(None, over, option_names=names).trial.gain == "adaptive"
    over = {"trial": {"gain": "adaptive"}}  # one of the compared methods has a gain law
    cfg = load_config(None, over, option_names=names, methods=("virtual-thumb", "mbt"))
    assert cfg.trial.gain == "adaptive"
    over = {"trial": {"perception": "vision"}}  # what every method does: not an unused option
    load_config(None, over, option_names=names, methods=("method_fixtures:DataclassConfigured",))


# ------------------------------------------------------------------ item 8: a clipped grid

# Normalised to its bounding box, (0, 0), (1, 0), (1, 0.3), (0, 1): of the 2 x 2 grid's cell
# centres (0.25 | 0.75, 0.25 | 0.75), (0.75, 0.75) lies above the edge y = 1 - 0.7 x.
CLIPPING_REGION = "[[0.0, -0.15], [0.06, -0.15], [0.06, -0.12], [0.0, -0.05]]"


def test_a_grid_clipped_by_its_region_says_how_many_points_fell_outside(tmp_path, monkeypatch):
    stub_reach(monkeypatch)
    toml = tmp_path / "c.toml"
    toml.write_text(f"[campaign]\nregion = {CLIPPING_REGION}\n")
    out = tmp_path / "s"
    args = ["sweep-grid", "--method", "method_fixtures:OpensHandWithoutSide", "--grid", 2, 2]
    r = cli([*args, "--config", toml, "--workers", 1, "--quiet", "--out", out], tmp_path)
    assert r.returncode == 0, r.stderr
    assert "--grid 2 2: 1 of the 4 grid points fall outside the campaign region" in r.stderr
    assert "3 positions are run" in r.stderr
    assert json.loads((out / "summary.json").read_text())["n"] == 3


def test_the_comparison_grid_notes_its_clipped_points_too(caplog):
    import numpy as np

    from naograsp.experiment.compare_methods import comparison_positions

    region = np.array(json.loads(CLIPPING_REGION))
    with caplog.at_level("WARNING", logger="naograsp"):
        xy = comparison_positions(region, None, (2, 2), 0)
    assert len(xy) == 3 and "1 of the 4 grid points" in caplog.text
    with caplog.at_level("WARNING", logger="naograsp"):
        caplog.clear()
        assert len(comparison_positions(region, None, (1, 1), 0)) == 1
    assert caplog.text == ""  # the one centre point is inside: nothing to say


# ------------------------------------------------------------------ item 9: a refused resume

RAISES = "method_fixtures:OpensHandWithoutSide"  # a trial that ends at once (sim_error)


@pytest.fixture
def one_trial_sweep(tmp_path, monkeypatch):
    stub_reach(monkeypatch)
    out = tmp_path / "s"
    args = ["sweep-grid", "--method", RAISES, "--positions", 1, "--workers", 1, "--quiet"]
    r = cli([*args, "--out", out], tmp_path)
    assert r.returncode == 0, r.stderr
    return out, args


@pytest.mark.parametrize(
    "toml,extra,needle",
    [
        ("[scene]\ntable_height = 0.2\n", [], "scene.table_height 0.16 before, 0.2 now"),
        ("", ["--realism", "paper"], "trial.realism 'ideal' before, 'paper' now"),
    ],
)
def test_a_refused_resume_names_each_differing_setting(
    one_trial_sweep, tmp_path, toml, extra, needle
):
    out, args = one_trial_sweep
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    cfg = tmp_path / "c.toml"
    cfg.write_text(toml)
    r = cli([*args, *extra, "--config", cfg, "--resume", "--out", out], tmp_path)
    line = _refused(r, "cannot resume", needle)
    assert "config_hash" not in line
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before


def test_ctrl_c_in_a_campaign_says_how_to_complete_it_with_the_command_line(tmp_path, monkeypatch):
    """The line names the option (--resume), not the library's argument (resume=True)."""
    from naograsp.campaign import runner

    stub_reach(monkeypatch)

    def one_then_ctrl_c(todo, fn_path, on_result, **kw):
        on_result(todo[0], {"outcome": "missed", "success": False})
        raise KeyboardInterrupt

    monkeypatch.setattr(runner, "run_specs", one_then_ctrl_c)
    out = tmp_path / "s"
    args = ["sweep-grid", "--method", RAISES, "--positions", 3, "--workers", 1, "--quiet"]
    r = cli([*args, "--out", out], tmp_path)
    assert r.returncode == 130, r.stderr
    lines = r.error_lines()
    assert len(lines) == 1, lines
    assert f"1/3 trials on disk in {out}" in lines[0]
    assert "run the same command with --resume" in lines[0] and "resume=True" not in lines[0]
    assert len(list((out / "trials").glob("*.json"))) == 1


# ------------------------------------------------- items 1, 2, 11: report, records, rewrites

BUDGET = "[trial]\nsim_time_budget_s = 1.0\n"  # trials of a second: campaigns for the plumbing
CAMPAIGN_ARGS = {
    "sweep-grid": ["--method", RAISES, "--positions", 2],
    "compare-gains": ["--tasks", "visibility", "--strategies", "exponential", "--repeats", 2],
    "compare-methods": ["--methods", f"virtual-thumb,{RAISES}", "--positions", 1],
}
RESULT_FILE = {
    "sweep-grid": "success_map.png",
    "compare-gains": "table2.md",
    "compare-methods": "compare.md",
}


CAMPAIGN_STDOUT: dict[str, str] = {}


@pytest.fixture(scope="module")
def campaigns(tmp_path_factory):
    """One tiny campaign of each command, run through the CLI: {command: directory} (their
    stdout in CAMPAIGN_STDOUT)."""
    root = tmp_path_factory.mktemp("campaigns")
    (root / "budget.toml").write_text(BUDGET)
    out = {}
    with pytest.MonkeyPatch.context() as mp:
        stub_reach(mp)
        for cmd, args in CAMPAIGN_ARGS.items():
            d = root / cmd
            common = ["--config", "budget.toml", "--workers", 1, "--quiet", "--out", d]
            r = cli([cmd, *args, *common], root)
            assert r.returncode == 0, (cmd, r.stderr)
            out[cmd] = d
            CAMPAIGN_STDOUT[cmd] = r.stdout
    return out


def _copy(src: Path, dst: Path) -> Path:
    import shutil

    shutil.copytree(src, dst)
    return dst


def _files(d: Path) -> dict[Path, tuple[bytes, int]]:
    return {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in d.rglob("*") if p.is_file()}


@pytest.mark.parametrize("cmd", sorted(CAMPAIGN_ARGS))
def test_report_rebuilds_one_campaign_of_each_command(campaigns, tmp_path, cmd):
    d = _copy(campaigns[cmd], tmp_path / "c")
    result = d / RESULT_FILE[cmd]
    expected = result.read_bytes()
    for name in (RESULT_FILE[cmd], "trials.csv"):
        (d / name).unlink()
    r = cli(["report", "c"], tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == f"report: c/{RESULT_FILE[cmd]} (2 files rewritten)"
    assert result.read_bytes() == expected  # the same file the command wrote
    assert len(pd.read_csv(d / "trials.csv")) == len(list((d / "trials").glob("*.json")))


@pytest.mark.parametrize("cmd", sorted(CAMPAIGN_ARGS))
def test_report_on_unchanged_records_rewrites_nothing(campaigns, tmp_path, cmd):
    d = _copy(campaigns[cmd], tmp_path / "c")
    before = _files(d)
    r = cli(["report", "c"], tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().endswith("(nothing changed)")
    assert _files(d) == before  # same bytes, same modification times


def _damage(record: Path, how: str) -> None:
    text = record.read_text()
    record.write_text("{not json ]]]\n" if how == "garbage" else text[: len(text) // 2])


@pytest.mark.parametrize("how", ["garbage", "truncated"])
def test_a_damaged_record_is_named_and_nothing_is_rewritten(campaigns, tmp_path, how):
    q = tmp_path / "q"
    _copy(campaigns["sweep-grid"], q / "sweep")  # a reproduction's layout: q/sweep/trials/...
    (q / "sweep" / "trials.csv").unlink()
    record = sorted((q / "sweep" / "trials").glob("*.json"))[0]
    _damage(record, how)
    before = _files(q)
    r = cli(["report", "q"], tmp_path)
    line = _refused(r, str(Path("q") / "sweep" / "trials" / record.name), "damaged trial record")
    assert "--skip-damaged" in line and "--resume" in line
    assert _files(q) == before and not (q / "report.md").exists()
    r = cli(["report", "q/sweep"], tmp_path)  # the campaign on its own: the same refusal
    _refused(r, record.name, "damaged")
    assert _files(q) == before


def test_skip_damaged_builds_without_it_and_says_which_trial_is_missing(campaigns, tmp_path):
    q = tmp_path / "q"
    _copy(campaigns["sweep-grid"], q / "sweep")
    records = sorted((q / "sweep" / "trials").glob("*.json"))
    _damage(records[0], "garbage")
    r = cli(["report", "--skip-damaged", "q"], tmp_path)
    assert r.returncode == 0, r.stderr
    lines = r.error_lines()
    assert len(lines) == 1 and f"trial {records[0].stem} is missing" in lines[0], lines
    rows = pd.read_csv(q / "sweep" / "trials.csv")
    assert list(rows["trial_id"]) == [records[1].stem]
    report = (q / "report.md").read_text()
    assert f"Built without 1 damaged trial records** ({records[0].stem})" in report
    assert json.loads((q / "sweep" / "summary.json").read_text())["n"] == 1


# ------------------------------------------------------------------ item 10: frame legends


def test_trial_frames_carry_a_legend_of_their_marks(tmp_path):
    import cv2
    import numpy as np

    from naograsp.perception.overlay import VIRTUAL_THUMB_LEGEND
    from naograsp.reports.trial_outputs import LEGEND_ROW_PX

    r = cli(["trial", "--out", "t"], tmp_path)
    assert r.returncode == 0, r.stderr
    frames = sorted((tmp_path / "t").glob("frame_*.png"))
    assert frames
    for f in frames:
        img = cv2.cvtColor(cv2.imread(str(f)), cv2.COLOR_BGR2RGB)
        strip_h = LEGEND_ROW_PX * len(VIRTUAL_THUMB_LEGEND) + 4
        assert img.shape == (240 + strip_h, 320, 3)
        strip = img[240:]
        for i, (_, color, _) in enumerate(VIRTUAL_THUMB_LEGEND):  # each mark in its colour
            row = strip[2 + LEGEND_ROW_PX * i : 2 + LEGEND_ROW_PX * (i + 1), :20].reshape(-1, 3)
            assert np.any(np.abs(row.astype(int) - color).sum(axis=1) < 60), (f.name, i)
        assert (strip[:, 40:] > 200).any()  # the text


# ------------------------------------------------------------------ item 11: the README's claims


def test_the_readme_asks_for_the_python_the_package_needs():
    import tomllib

    requires = tomllib.loads((README.parent / "pyproject.toml").read_text())["project"]
    assert requires["requires-python"] == ">=3.11"
    text = README.read_text()
    quick = text[text.index("## Quick start") :]
    assert "Python ≥ 3.11" in quick and "python3 -m venv .venv" in quick
    assert quick.index("python3 -m venv") < quick.index("pip install -e .")


def test_a_packaged_config_is_named_without_a_path(tmp_path):
    from naograsp.experiment.config import config_path, load_config
    from naograsp.paths import config_file

    r = cli(["scene", "--config", "paper000", "--out", "s"], tmp_path)  # not the checkout
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("cube at")
    for name in ("paper000", "paper000.toml", "paper001"):
        stem = name.removesuffix(".toml")
        assert config_path(name) == config_file(f"{stem}.toml")
        assert load_config(name) == load_config(config_file(f"{stem}.toml"))
    (tmp_path / "paper000.toml").write_text("[trial]\nseed = 5\n")  # a file here wins
    assert config_path(tmp_path / "paper000.toml") == tmp_path / "paper000.toml"
    _refused(cli(["trial", "--config", "paper999", "--out", "t"], tmp_path), "paper000, paper001")


@pytest.mark.parametrize("cmd", sorted(CAMPAIGN_ARGS))
def test_each_campaign_command_ends_with_its_trials_per_second(campaigns, cmd):
    last = CAMPAIGN_STDOUT[cmd].strip().splitlines()[-1]
    n = len(list((campaigns[cmd] / "trials").glob("*.json")))
    m = re.fullmatch(r"([\d.]+) s end to end with 1 worker: (\d+) trials, ([\d.]+) trials/s", last)
    assert m, last
    s, rate = float(m.group(1)), float(m.group(3))
    assert int(m.group(2)) == n
    assert abs(n / rate - s) <= 0.05 + 0.01 * s  # s printed to 0.1 s, the rate to 0.01


def test_reproduce_ends_with_the_trials_of_all_its_campaigns_per_second(tmp_path, monkeypatch):
    from naograsp.campaign import make_row, make_specs, store

    def fake_reproduce(cfg, opts, plan, **kw):  # 3 + 2 trial records in two of its campaigns
        out = opts.out
        for name, n in (("sweep", 3), ("gains", 2)):
            for spec in make_specs(name, {}, [{"i": i} for i in range(n)]):
                store.write_trial(out / name, make_row(spec, {"outcome": "missed"}))
        return out / "report.md"

    monkeypatch.setattr("naograsp.commands.reproduce", fake_reproduce)
    r = cli(["reproduce", "--quick", "--workers", 1, "--quiet", "--out", "r"], tmp_path)
    assert r.returncode == 0, r.stderr
    assert re.search(r"with 1 worker: 5 trials, [\d.]+ trials/s$", r.stdout.strip()), r.stdout
