"""`naograsp trial --robot tcp://...` over LibQi's real transport, against `naograsp serve-naoqi`
in a subprocess on a free loopback port: the method code that runs in simulation runs unchanged
on a NAOqi robot; the outcome the client records (the method's own, checked against the hand's
encoder) agrees with the ground truth the server keeps and logs. A robot that goes away mid-trial
ends it within 5 s with one line and a record; a wrong address exits 2 within 5 s."""

from __future__ import annotations

import json
import socket
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("qi")

from naoqi_server_proc import ROOT, ServedNao, cli_env, naograsp_cmd  # noqa: E402

TRIAL_TIMEOUT_S = 180  # bounded: a real-time trial of ~20 s on a loaded 2-core machine


def _trial(url: str, out: Path, *args: str, timeout: float = TRIAL_TIMEOUT_S):
    t0 = time.monotonic()
    r = subprocess.run(
        naograsp_cmd("trial", "--robot", url, "--out", str(out), *args),
        capture_output=True,
        text=True,
        env=cli_env(),
        cwd=ROOT,
        timeout=timeout,
    )
    return r, time.monotonic() - t0


def _record(out: Path) -> dict:
    return json.loads((out / "trial.json").read_text())


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _agrees(server: ServedNao, rec: dict) -> dict:
    truths = server.wait_truth(1)
    assert truths, server.lines
    truth = truths[0]  # logged when the trial's camera subscription ended
    assert truth["why"].startswith("last camera subscription")
    assert rec["outcome"] == truth["outcome"], (rec, truth)
    return truth


def _served_trial(tmp_path: Path, *args: str) -> tuple[dict, dict]:
    server = ServedNao()
    try:
        r, _ = _trial(server.url, tmp_path / "t", *args)
        assert r.returncode == 0, r.stderr
        rec = _record(tmp_path / "t")
        assert rec["robot"] == "naoqi" and rec["robot_url"] == server.url
        assert rec["cube_xy"] is None and rec["realism"] is None  # no simulator on this side
        return rec, _agrees(server, rec)
    finally:
        server.stop()


def test_virtual_thumb_on_the_served_robot(tmp_path):
    rec, truth = _served_trial(tmp_path)
    assert rec["method"] == "virtual-thumb"
    assert rec["outcome_source"] == "hand encoder"
    assert rec["outcome"] == "success", rec
    assert truth["cube_lift_m"] >= 0.03 and truth["cube_held"]


def test_mbt_with_the_automatic_initialiser_on_the_served_robot(tmp_path):
    rec, truth = _served_trial(tmp_path, "--method", "mbt", "--mbt-init", "auto")
    assert rec["init_mode"] == "auto"
    assert rec["outcome"] == "success", rec
    assert truth["cube_lift_m"] >= 0.03 and truth["cube_held"]
    assert 0 < rec["image_age_median_s"] < 0.1  # the latest frame, < 2 periods old


@pytest.mark.slow
def test_mbt_with_clicks_from_a_file_on_the_served_robot(tmp_path):
    """The clicks file: the cube's corners where the simulator projects them in the start view
    (the test plays the user who clicked them)."""
    from naograsp.experiment.robot_trial import start_angles
    from naograsp.methods.mbt import MbtMethod
    from naograsp.perception.click_init import box_corners
    from naograsp.sim.world import GroundTruth, SimWorld

    w = SimWorld()
    w.reset(start_joints=start_angles(MbtMethod()))
    T = GroundTruth(w).cube_in_camera()
    corners = box_corners(0.03)
    uv, visible = GroundTruth(w).cube_points_in_image("CameraBottom", 320, 240, corners)
    names = [
        "".join(f"{'+' if c > 0 else '-'}{a}" for c, a in zip(p, "xyz", strict=True))
        for p in corners
    ]
    clicks = {n: uv[i].tolist() for i, n in enumerate(names) if visible[i]}
    assert len(clicks) >= 4 and T[2, 3] > 0
    f = tmp_path / "clicks.json"
    f.write_text(json.dumps({"camera": "CameraBottom", "resolution": "320x240", "corners": clicks}))
    rec, _ = _served_trial(tmp_path, "--method", "mbt", "--clicks", str(f))
    assert rec["init_clicks"] == len(clicks)
    assert rec["outcome"] == "success", rec


def test_server_killed_mid_trial(tmp_path):
    server = ServedNao()
    out = tmp_path / "t"
    proc = subprocess.Popen(
        naograsp_cmd("trial", "--robot", server.url, "--out", str(out)),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=cli_env(),
        cwd=ROOT,
    )
    try:
        deadline = time.monotonic() + 90
        while not any("subscribed" in line for line in server.lines):  # the trial is running
            assert time.monotonic() < deadline and proc.poll() is None, server.lines
            time.sleep(0.05)
        time.sleep(2.0)  # well into the method's run
        server.proc.kill()
        t_kill = time.monotonic()
        stdout, stderr = proc.communicate(timeout=30)
        elapsed = time.monotonic() - t_kill
    finally:
        server.kill()
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode not in (0, None)
    assert elapsed < 5.0, elapsed
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "robot lost" in lines[0], stderr
    assert "Traceback" not in stderr + stdout and stdout.strip() == ""
    rec = _record(out)
    assert rec["outcome"] == "robot_lost" and rec["success"] is False
    assert rec["robot_time_s"] > 1.0  # it had been running


@pytest.mark.parametrize("how", ["nothing listening", "not NAOqi", "malformed"])
def test_wrong_address_exits_2_fast(tmp_path, how):
    listener = None
    if how == "nothing listening":
        url = f"tcp://127.0.0.1:{_free_port()}"
    elif how == "not NAOqi":  # something listens there, but does not speak LibQi's protocol
        listener = socket.socket()
        listener.bind(("127.0.0.1", 0))
        listener.listen()
        url = f"tcp://127.0.0.1:{listener.getsockname()[1]}"
    else:
        url = "tcp://127.0.0.1:notaport"
    try:
        r, elapsed = _trial(url, tmp_path / "t", timeout=30)
    finally:
        if listener is not None:
            listener.close()
    assert r.returncode == 2, r.stderr
    assert elapsed < 5.0, elapsed
    assert len(r.stderr.strip().splitlines()) == 1 and "--robot" in r.stderr
    assert not (tmp_path / "t").exists()  # nothing was made


@pytest.mark.parametrize(
    "args,msg",
    [
        (["--perception", "oracle"], "ground truth"),
        (["--realism", "paper"], "--realism"),
        (["--video"], "--video"),
    ],
)
def test_simulator_only_options_exit_2(tmp_path, args, msg):
    """Refused before connecting (no robot at the address either)."""
    r, _ = _trial(f"tcp://127.0.0.1:{_free_port()}", tmp_path / "t", *args, timeout=30)
    assert r.returncode == 2 and msg in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_mbt_without_clicks_or_auto_exits_2_before_moving(tmp_path):
    server = ServedNao()
    try:
        r, _ = _trial(server.url, tmp_path / "t", "--method", "mbt", timeout=60)
        time.sleep(0.5)
        assert r.returncode == 2 and "--clicks" in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1
        assert not any("subscribed" in line for line in server.lines)  # nothing happened
    finally:
        server.stop()
    assert not (tmp_path / "t").exists()


def test_clicks_file_checks(tmp_path):
    from naograsp.experiment.robot_trial import ClicksError, FileClicks
    from naograsp.perception.click_init import click_points

    good = {"+x+y+z": [10, 20], "-x+y+z": [30, 20], "-x-y+z": [30, 40], "+x-y+z": [10, 40]}
    f = tmp_path / "c.json"
    f.write_text(json.dumps({"corners": good}))
    clicks = FileClicks.load(f)
    pts = click_points(0.03, "corners")  # box_corners order: bit k of i = sign of axis k
    got = dict(clicks("CameraBottom", "320x240", pts, 1.5))
    # corner 7 = (+, +, +), 6 = (-, +, +), 4 = (-, -, +), 5 = (+, -, +)
    assert {i: tuple(v) for i, v in got.items()} == {
        7: (10.0, 20.0),
        6: (30.0, 20.0),
        4: (30.0, 40.0),
        5: (10.0, 40.0),
    }
    with pytest.raises(ClicksError, match="looks through"):
        clicks("CameraTop", "320x240", pts, 1.5)
    for bad in (
        {"corners": dict(list(good.items())[:3])},  # 3 corners
        {"corners": {**good, "+x+y": [1, 1]}},  # badly named
        {"corners": {**good, "+x+y-z": [400, 1]}},  # outside the image
        {"resolution": "100x100", "corners": good},
        {"points": []},
    ):
        f.write_text(json.dumps(bad))
        with pytest.raises(ClicksError):
            FileClicks.load(f)
    assert np.isfinite(list(got.values())).all()


def test_sigterm_mid_trial_holds_the_arm_unsubscribes_and_records(tmp_path):
    """Ctrl-C's way out (SIGTERM is turned into it): the record says interrupted, the robot
    keeps its arm where it is and the camera is unsubscribed (the server logs both)."""
    import signal

    server = ServedNao()
    out = tmp_path / "t"
    proc = subprocess.Popen(
        naograsp_cmd("trial", "--robot", server.url, "--out", str(out)),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=cli_env(),
        cwd=ROOT,
    )
    try:
        deadline = time.monotonic() + 90
        while not any("subscribed" in line for line in server.lines):
            assert time.monotonic() < deadline and proc.poll() is None, server.lines
            time.sleep(0.05)
        time.sleep(3.0)
        proc.send_signal(signal.SIGTERM)
        _, stderr = proc.communicate(timeout=30)
        truths = server.wait_truth(1)
    finally:
        server.stop()
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130
    assert len(stderr.strip().splitlines()) == 1 and "interrupted" in stderr
    assert any(line.endswith("unsubscribed") for line in server.lines)
    assert truths and truths[0]["why"].startswith("last camera subscription")
    assert _record(out)["outcome"] == "interrupted"


def test_snapshot_from_the_start_pose(tmp_path):
    import cv2

    from naograsp.perception.blob import BlobDetector

    server = ServedNao()
    try:
        r = subprocess.run(
            naograsp_cmd("snapshot", "--robot", server.url, "--method", "mbt", "--out",
                         str(tmp_path / "s.png")),
            capture_output=True, text=True, env=cli_env(), cwd=ROOT, timeout=120,
        )  # fmt: skip
    finally:
        server.stop()
    assert r.returncode == 0, r.stderr
    img = cv2.cvtColor(cv2.imread(str(tmp_path / "s.png")), cv2.COLOR_BGR2RGB)
    assert img.shape == (240, 320, 3)
    assert BlobDetector().detect(img) is not None  # the cube, from mbt's start view
