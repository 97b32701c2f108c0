"""Every bad input and fault the new-user review found, through the command line.

Each case must end with exit code 2, at most three lines on stderr naming the option or key, no
traceback, and nothing written: no output directory, no file left beside it. The cases run the
command in this process (``cli_run.cli``: the console script's ``main``, ~1.4 s less per case
than a Python start-up); ``SUBPROCESS_CASES`` and the last tests run it as a real process, so
that the installed entry point, the exit codes through the OS and a clean stderr stay checked.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import pytest
from cli_run import cli, stub_reach, subprocess_cli

ROOT = Path(__file__).resolve().parents[1]
# A few cases also through a real process: a config error, a typer parsing error, an output path.
SUBPROCESS_CASES = ("config_tilt_80", "unknown_option", "trial_out_file")


def _unwritable(tmp_path: Path) -> Path:
    """A directory nothing can be created in: read-only for an ordinary user; as root (who
    ignores permission bits) sysfs, which refuses new files to everyone."""
    if os.geteuid() != 0:
        d = tmp_path / "readonly"
        d.mkdir()
        d.chmod(0o555)
        return d
    return Path("/sys")


TOML = {
    "tilt_nan": ("[scene]\ntable_tilt_deg = [nan, 0]\n", "scene.table_tilt_deg"),
    "tilt_80": ("[scene]\ntable_tilt_deg = [80.0, 0]\n", "scene.table_tilt_deg"),
    "tilt_1e9": ("[scene]\ntable_tilt_deg = [0, 1e9]\n", "scene.table_tilt_deg"),
    "yaw_nan": ("[trial]\ncube_yaw_deg = nan\n", "trial.cube_yaw_deg"),
    "speed_fast": ('[virtual_thumb]\nservo_speed_max = "fast"\n', "virtual_thumb.servo_speed_max"),
    "gain_true": ("[virtual_thumb]\nservo_gain = true\n", "virtual_thumb.servo_gain"),
    "converge_neg": ("[virtual_thumb]\nconverge_px = -3\n", "virtual_thumb.converge_px"),
    "head_yaw_10": ("[virtual_thumb]\nhead_yaw = 10\n", "virtual_thumb.head_yaw"),
    "control_rate": ("[mbt]\ncontrol_rate_hz = 0\n", "mbt.control_rate_hz"),
    "tracker_ksize": ("[mbt.tracker.config]\nsobel_ksize = 4\n", "mbt.tracker.config.sobel_ksize"),
    "region_line": (
        "[campaign]\nregion = [[0.0, -0.1], [0.0, -0.05], [0.0, 0.0]]\n",
        "campaign.region",
    ),
    "region_point": ("[campaign]\nregion = [[0.0, -0.1], [0.0, -0.1]]\n", "campaign.region"),
    "region_off_table": (
        "[campaign]\nregion = [[1.0, 1.0], [1.1, 1.0], [1.1, 1.1]]\n",
        "campaign.region",
    ),
}

# (name, command line; {cfg}: the case's TOML file, {file}: an existing file, {ro}: a
# directory nothing can be created in, {out}: the output path; option or key the message names)
CASES = [
    ("grid_zero", ["sweep-grid", "--grid", "0", "3", "--out", "{out}"], "--grid"),
    ("grid_negative", ["sweep-grid", "--grid", "-2", "3", "--out", "{out}"], "--grid"),
    ("positions_and_grid", ["sweep-grid", "--positions", "5", "--grid", "2", "2"], "--grid"),
    ("trial_out_file", ["trial", "--out", "{file}"], "--out"),
    ("sweep_out_file", ["sweep-grid", "--positions", "2", "--out", "{file}"], "--out"),
    ("scene_out_file", ["scene", "--out", "{file}"], "--out"),
    ("table_plane_out_under_file", ["table-plane", "--n", "2", "--out", "{file}/t.csv"], "--out"),
    ("reproduce_out_file", ["reproduce", "--quick", "--out", "{file}"], "--out"),
    ("trial_out_readonly", ["trial", "--out", "{ro}/naograsp-out"], "--out"),
    ("sweep_out_readonly", ["sweep-grid", "--out", "{ro}/naograsp-out"], "--out"),
    (
        "scheduler_nonsense",
        ["sweep-grid", "--scheduler", "nonsense", "--out", "{out}"],
        "--scheduler",
    ),
    (
        "scheduler_bad_port",
        ["sweep-grid", "--scheduler", "tcp://h:99999", "--out", "{out}"],
        "--scheduler",
    ),
    (
        "scheduler_bad_file",
        ["sweep-grid", "--scheduler", "{file}", "--out", "{out}"],
        "--scheduler",
    ),
    (
        "workers_with_cluster",
        ["sweep-grid", "--workers", "2", "--scheduler", "tcp://h:1"],
        "--workers",
    ),
    ("table_plane_seed", ["table-plane", "--seed", "-1", "--out", "{out}.csv"], "--seed"),
    (
        "table_plane_realism",
        ["table-plane", "--realism", "real", "--out", "{out}.csv"],
        "--realism",
    ),
    (
        "table_plane_effect",
        ["table-plane", "--realism", "paper:tilt+wind", "--out", "{out}.csv"],
        "--realism",
    ),
    ("trial_seed", ["trial", "--seed", "-1", "--out", "{out}"], "--seed"),
    ("cube_x_nan", ["trial", "--cube-x", "nan", "--out", "{out}"], "--cube-x"),
    ("unknown_option", ["trial", "--wokers", "2"], "--wokers"),
    ("not_an_integer", ["sweep-grid", "--positions", "many"], "--positions"),
    ("positions_zero", ["sweep-grid", "--positions", "0", "--out", "{out}"], "--positions"),
    ("unknown_method", ["trial", "--method", "teleport", "--out", "{out}"], "--method"),
    ("report_empty_dir", ["report", "{empty}"], "holds no campaign"),
    ("dir_as_config", ["trial", "--config", "{empty}", "--out", "{out}"], "--config"),
    ("missing_config", ["trial", "--config", "{out}.toml", "--out", "{out}"], "--config"),
] + [
    (f"config_{name}", ["sweep-grid", "--config", "{cfg}", "--out", "{out}"], key)
    for name, (_, key) in TOML.items()
]


def _params():
    for name, args, needle in CASES:
        yield pytest.param(name, args, needle, cli, id=name)
        if name in SUBPROCESS_CASES:
            yield pytest.param(name, args, needle, subprocess_cli, id=f"{name}-subprocess")


@pytest.mark.parametrize("name,args,needle,run", list(_params()))
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, name, args, needle, run):
    work = tmp_path / "work"
    work.mkdir()
    existing = work / "afile.txt"
    existing.write_text("not a directory\n")
    empty = work / "empty"
    empty.mkdir()
    cfg = work / "case.toml"
    cfg.write_text(TOML[name.removeprefix("config_")][0] if name.startswith("config_") else "")
    out = work / "out"
    ro = _unwritable(tmp_path)
    before = sorted(p.name for p in work.iterdir())
    subs = {"{cfg}": str(cfg), "{file}": str(existing), "{out}": str(out), "{ro}": str(ro)}
    subs["{empty}"] = str(empty)
    argv = []
    for a in args:
        for k, v in subs.items():
            a = a.replace(k, v)
        argv.append(a)

    r = run(argv, work)

    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert 1 <= len(lines) <= 3, r.stderr
    assert needle in r.stderr, r.stderr
    assert "Traceback" not in r.stderr and "╭" not in r.stderr
    assert r.stdout == ""
    assert not out.exists() and not Path(f"{out}.csv").exists()
    assert not (ro / "naograsp-out").exists()
    assert sorted(p.name for p in work.iterdir()) == before  # nothing beside it either
    assert existing.read_text() == "not a directory\n" and not any(empty.iterdir())


def test_dead_scheduler_is_exit_2_within_10_s_and_leaves_nothing(tmp_path):
    out = tmp_path / "sweep"
    t0 = time.monotonic()
    r = cli(["sweep-grid", "--scheduler", "tcp://127.0.0.1:1", "--out", str(out)], tmp_path)
    elapsed = time.monotonic() - t0
    assert r.returncode == 2, r.stderr
    assert "--scheduler" in r.stderr and "tcp://127.0.0.1:1" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert elapsed <= 10.0, elapsed
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_resume_of_another_campaign_is_exit_2_and_changes_nothing(tmp_path):
    """A directory holding trials of another configuration: refused with one line, untouched."""
    out = tmp_path / "sweep"
    trials = out / "trials"
    trials.mkdir(parents=True)
    rec = {"trial_id": "sweep-virtual-thumb-00000-r00", "config_hash": "0123456789abcdef"}
    (trials / "sweep-virtual-thumb-00000-r00.json").write_text(json.dumps(rec))
    (out / "manifest.json").write_text("{}\n")
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}

    r = cli(["sweep-grid", "--positions", "1", "--resume", "--out", str(out)], tmp_path)

    assert r.returncode == 2, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "0123456789abcdef" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before


def test_reproduce_resume_of_other_settings_is_refused_before_any_work(tmp_path):
    """The sweep of a reproduction holds trials of another config: exit 2 before the
    table-plane study (which would otherwise run first and write table_plane.csv)."""
    out = tmp_path / "repro"
    (out / "sweep" / "trials").mkdir(parents=True)
    tid = "sweep-virtual-thumb-00000-r00"
    rec = {"trial_id": tid, "config_hash": "0123456789abcdef"}
    (out / "sweep" / "trials" / f"{tid}.json").write_text(json.dumps(rec))
    r = cli(["reproduce", "--quick", "--resume", "--out", str(out)], tmp_path)
    assert r.returncode == 2 and "0123456789abcdef" in r.stderr, r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["sweep"]


def test_a_live_scheduler_and_its_file_pass_the_check(tmp_path):
    from dask.distributed import LocalCluster

    from naograsp.campaign.cluster import probe_scheduler

    with LocalCluster(
        n_workers=1, processes=False, threads_per_worker=1, dashboard_address=":0"
    ) as cluster:
        assert probe_scheduler(cluster.scheduler_address) == 1
        f = tmp_path / "scheduler.json"
        f.write_text(json.dumps({"address": cluster.scheduler_address}))
        assert probe_scheduler(str(f)) == 1


def test_existing_campaign_without_resume_is_refused(tmp_path):
    out = tmp_path / "sweep"
    (out / "trials").mkdir(parents=True)
    (out / "trials" / "x-00000-r00.json").write_text('{"trial_id": "x-00000-r00"}')
    r = cli(["sweep-grid", "--positions", "1", "--out", str(out)], tmp_path)
    assert r.returncode == 2 and "--resume" in r.stderr and "--out" in r.stderr, r.stderr


def test_too_many_workers_are_capped_with_a_note(tmp_path, monkeypatch):
    """--workers 1000 runs with the available CPUs and says so (not an error). The trial is one
    that ends at once and the reach grid a stub: the workers are under test, not the grasp."""
    stub_reach(monkeypatch)
    out = tmp_path / "sweep"
    method = ["--method", "method_fixtures:OpensHandWithoutSide"]
    r = cli(
        ["sweep-grid", *method, "--positions", "1", "--workers", "1000", "--quiet", "--out", out],
        tmp_path,
    )
    assert r.returncode == 0, r.stderr
    cpus = len(os.sched_getaffinity(0))
    assert f"--workers 1000 capped at {cpus}" in r.stderr
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["runs"][-1]["workers"] == cpus
    assert len(list((out / "trials").glob("*.json"))) == 1


def test_typer_errors_help_and_version(tmp_path):
    """Through the real process: the console entry point's own output."""
    r = subprocess_cli(["trial", "--no-such-flag"], tmp_path)
    assert r.returncode == 2
    assert r.stderr.strip() == "naograsp: error: No such option: --no-such-flag", r.stderr

    r = cli(["trial", "--help"], tmp_path)
    assert r.returncode == 0
    assert "[default: virtual-thumb]" in r.stdout  # not eaten as markup
    for cmd in ("sweep-grid", "compare-gains", "reproduce"):
        text = " ".join(cli([cmd, "--help"], tmp_path).stdout.split())
        assert "--resume Complete the" in text and "--quiet No progress bar" in text, cmd

    r = subprocess_cli(["--version"], tmp_path)
    from importlib.metadata import version

    assert r.returncode == 0 and r.stdout.strip() == f"naograsp {version('naograsp')}"
    assert list(tmp_path.iterdir()) == []
