"""The validation layer: every method field typed and bounded, the shipped defaults valid, the
bounds taken from the facts they cite, command-line overrides that keep the config's values."""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from pathlib import Path

import pytest
from cli_run import cli

from naograsp.experiment import method_sections as ms
from naograsp.experiment.config import ConfigError, load_config, scene_config
from naograsp.paths import NAO_XML, config_file

FACTS = Path(__file__).resolve().parents[1] / "docs" / "nao-facts.md"


def test_every_numeric_method_field_has_a_range():
    assert ms.unbounded_fields() == []


def test_shipped_defaults_pass_the_models():
    from naograsp.methods.virtual_thumb import VirtualThumbConfig

    vt = tomllib.loads(config_file("virtual_thumb.toml").read_text())
    ms.method_model("virtual-thumb").model_validate(vt)
    ms.method_model("virtual-thumb").model_validate(dataclasses.asdict(VirtualThumbConfig()))
    ms.method_model("mbt").model_validate(tomllib.loads(config_file("mbt.toml").read_text()))
    for name in ("paper000.toml", "paper001.toml"):
        load_config(config_file(name))


def test_head_bounds_are_the_joint_limits_of_the_facts_sheet():
    """HeadYaw ±2.0857 and HeadPitch -0.6720 / 0.5149 rad (docs/nao-facts.md)."""
    rows = {}
    for line in FACTS.read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells and cells[0] in ("HeadYaw", "HeadPitch"):
            text = cells[4].replace("−", "-").replace("±", "-")  # limits (L) column
            rows[cells[0]] = [float(v) for v in re.findall(r"-?\d+\.\d+", text)]
    yaw, pitch = rows["HeadYaw"][0], rows["HeadPitch"]
    assert yaw == -2.0857 and pitch == [-0.6720, 0.5149]
    model = ms.method_model("virtual-thumb")
    for key, lo, hi in (("head_yaw", yaw, -yaw), ("head_pitch", *pitch)):
        model.model_validate({key: lo})
        model.model_validate({key: hi})
        for bad in (lo - 1e-3, hi + 1e-3):
            with pytest.raises(ValueError):
                model.model_validate({key: bad})


@pytest.mark.parametrize(
    "toml,key",
    [
        ("[virtual_thumb]\nplane_samples = 10.5\n", "virtual_thumb.plane_samples"),
        ('[virtual_thumb]\ngoal_model = "guess"\n', "virtual_thumb.goal_model"),
        ("[virtual_thumb.blob]\nhue_min = 130\nhue_max = 120\n", "virtual_thumb.blob"),
        ("[virtual_thumb]\ngrasp_point = [0.0, 0.0, inf]\n", "virtual_thumb.grasp_point"),
        ('[mbt.servo]\nsaturate = "yes"\n', "mbt.servo.saturate"),
        ("[mbt.tasks.visibility]\nlam1 = 25.0\n", "mbt.tasks.visibility.lam1"),
        ("[mbt.tasks.pregrasp]\nlam1 = 0.5\n", "mbt.tasks.pregrasp"),
        ("[mbt.tracker]\nclick_sigma_px = -0.5\n", "mbt.tracker.click_sigma_px"),
        ("[mbt.grasp]\nyaw_rule = 'random'\n", "mbt.grasp.yaw_rule"),
        ("[scene]\ntable_height = true\n", "scene.table_height"),
        ("[trial]\nseed = 1.0\n", "trial.seed"),
        ("[trial]\ncube_yaw_deg = 270.0\n", "trial.cube_yaw_deg"),
        ("[campaign]\npositions = 0\n", "campaign.positions"),
    ],
)
def test_bad_values_name_their_key(tmp_path, toml, key):
    p = tmp_path / "c.toml"
    p.write_text(toml)
    with pytest.raises(ConfigError) as e:
        load_config(p)
    assert str(e.value).startswith(key) and "\n" not in str(e.value)


def test_cube_overrides_keep_the_other_coordinate(tmp_path):
    assert load_config(None, cube_y=0.0).trial.cube_xy == (0.0, 0.0)  # 0 is a value, not "unset"
    p = tmp_path / "c.toml"
    p.write_text("[trial]\ncube_xy = [0.01, -0.05]\ncube_yaw_deg = 30.0\n")
    assert load_config(p, cube_x=0.02).trial.cube_xy == (0.02, -0.05)
    assert load_config(p, cube_y=-0.2).trial.cube_xy == (0.01, -0.2)
    assert scene_config(load_config(p)).cube_yaw == pytest.approx(math.pi / 6)


def test_scene_command_places_the_cube_as_asked(tmp_path):
    """`scene --cube-y 0` puts the cube at y = 0; `--cube-x` alone keeps the config's y; the
    config's yaw is used (the pose printed is the simulated cube's, read back from MuJoCo)."""
    cfg = tmp_path / "c.toml"
    cfg.write_text("[trial]\ncube_xy = [0.01, -0.05]\ncube_yaw_deg = 30.0\n")
    for args, expected in (
        (["--cube-y", "0"], "cube at (0.000, 0.000) m, yaw 0.0 deg"),
        (["--config", str(cfg), "--cube-x", "0.02"], "cube at (0.020, -0.050) m, yaw 30.0 deg"),
    ):
        r = cli(["scene", *args, "--out", tmp_path / "s"], tmp_path)
        assert r.returncode == 0, r.stderr
        assert r.stdout.splitlines()[0].startswith(expected), r.stdout


def test_package_data_comes_from_inside_the_package():
    import naograsp

    pkg = Path(naograsp.__file__).resolve().parent
    assert NAO_XML.resolve() == pkg / "scenes" / "nao.xml"
    for name in (
        "mbt.toml",
        "virtual_thumb.toml",
        "realism.toml",
        "paper000.toml",
        "paper001.toml",
    ):
        assert config_file(name).resolve() == pkg / "configs" / name
        tomllib.loads(config_file(name).read_text())
    pyproject = tomllib.loads((pkg.parent / "pyproject.toml").read_text())
    globs = pyproject["tool"]["setuptools"]["package-data"]["naograsp"]
    shipped = {p.relative_to(pkg).as_posix() for g in globs for p in pkg.glob(g)}
    on_disk = {
        p.relative_to(pkg).as_posix() for d in ("configs", "scenes") for p in (pkg / d).iterdir()
    }
    assert shipped == on_disk  # every default file is in the wheel


def test_with_trial_validates_what_model_copy_would_not():
    """The one path by which a study or campaign trial changes [trial]: the file's own checks."""
    from naograsp.experiment.config import ConfigError, load_config, trial_settings, with_trial

    cfg = load_config(None)
    moved = with_trial(cfg, cube_xy=[0.05, -0.12], seed=7, gain="adaptive")
    s = trial_settings(moved)
    assert s.scene.cube_xy == (0.05, -0.12) and s.seed == 7 and s.gain == "adaptive"
    assert cfg.trial.seed == 0  # the original is unchanged (frozen)
    for bad, key in (
        ({"seed": -1}, "trial.seed"),
        ({"gain": "fast"}, "trial.gain"),
        ({"cube_xy": [0.5, 0.0]}, "trial.cube_xy"),  # 0.5 m: beyond the table's far edge (0.22)
        ({"nonsense": 1}, "trial.nonsense"),
    ):
        with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
            with_trial(cfg, **bad)


def test_campaign_trial_params_are_validated_in_the_worker():
    from naograsp.campaign.specs import TrialSpec
    from naograsp.experiment.config import ConfigError, load_config
    from naograsp.experiment.studies import run_trial_spec

    spec = TrialSpec("t0", params={"seed": -3}, config=load_config(None).model_dump(mode="json"))
    with pytest.raises(ConfigError, match="trial.seed"):
        run_trial_spec(spec)


def test_trial_settings_carry_the_scene_the_config_describes(tmp_path):
    """One SceneConfig from the config to the trial: the table, the cube and where it lies."""
    import math

    from naograsp.experiment.config import load_config, trial_settings

    p = tmp_path / "c.toml"
    p.write_text(
        "[scene]\ntable_height = 0.18\ntable_tilt_deg = [1.0, -2.0]\ncube_size = 0.025\n"
        "[trial]\ncube_xy = [0.03, -0.08]\ncube_yaw_deg = 30.0\n"
    )
    s = trial_settings(load_config(p)).scene
    assert s.table.height == 0.18 and s.table.tilt_deg == (1.0, -2.0)
    assert s.cube.size == 0.025 and s.cube_xy == (0.03, -0.08)
    assert s.cube_yaw == pytest.approx(math.radians(30.0))
