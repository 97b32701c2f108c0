"""What the experiments ask a method, through the registry (issue 21, item 2): its head pose for
a sweep's view, its grasp for the reach map, the trial options it takes -- the method's own
answers, for built-ins and plugins alike, instead of branches on method names."""

from __future__ import annotations

import numpy as np

from naograsp.experiment import studies, workspace
from naograsp.experiment.config import load_config
from naograsp.experiment.settings import TrialSettings
from naograsp.experiment.trial_record import first_record
from naograsp.methods import registry
from naograsp.methods.base import MethodResult

PLUGIN = "test_method_hooks:LookingUp"  # this module, on sys.path under pytest


class LookingUp:
    """A plugin with its own head pose and grasp, taking no options."""

    options = ()

    def run(self, robot, kin, ctx):  # pragma: no cover - never run here
        return MethodResult("unreachable")

    @staticmethod
    def head_pose(config):
        return (-0.1, 0.2)

    @staticmethod
    def reach_geometry(config, cube_size):
        return (0.01, 0.0, 0.0), (0.05, cube_size)


class Silent(LookingUp):
    """A plugin that describes neither: the start posture, the default method's grasp."""

    head_pose = None
    reach_geometry = None


def test_options_say_which_methods_record_a_gain():
    assert registry.options("mbt") == ("gain", "init", "oracle")  # MbtPlugin.trial_options
    assert registry.options("virtual-thumb") == ("oracle",) and registry.options(PLUGIN) == ()
    assert registry.options("no.such:Method") == ()
    assert first_record(TrialSettings(method="mbt", gain="adaptive"), None)["gain"] == "adaptive"
    assert first_record(TrialSettings(method=PLUGIN, gain="adaptive"), None)["gain"] is None


def test_a_sweep_looks_from_the_methods_own_head_pose():
    import tomllib

    from naograsp.paths import CONFIGS_DIR

    vt = load_config(None)
    toml = tomllib.loads((CONFIGS_DIR / "virtual_thumb.toml").read_text())
    yaw, pitch = toml["head_yaw"], toml["head_pitch"]
    assert workspace.method_head_pose(vt) == (yaw, pitch)  # configs/virtual_thumb.toml's
    assert workspace.method_head_pose(load_config(None, {"trial": {"method": "mbt"}})) is None
    plugin = load_config(None, {"trial": {"method": PLUGIN}})
    assert workspace.method_head_pose(plugin) == (-0.1, 0.2)
    silent = load_config(None, {"trial": {"method": "test_method_hooks:Silent"}})
    assert workspace.method_head_pose(silent) is None


def test_the_reach_map_uses_the_methods_own_grasp(monkeypatch):
    seen = []
    monkeypatch.setattr(studies, "reach_grid_job", lambda *a: seen.append(a))
    region = np.array([[0.0, -0.1], [0.05, -0.05]])
    for name in (PLUGIN, "test_method_hooks:Silent", "virtual-thumb"):
        studies.sweep_reach_job(load_config(None, {"trial": {"method": name}}), region)
    size = load_config(None).scene.cube_size
    assert seen[0][2:4] == ((0.01, 0.0, 0.0), (0.05, size))
    assert seen[1][2:4] == seen[2][2:4]  # none given: the default method's (virtual-thumb)
    assert registry.DEFAULT_METHOD == TrialSettings().method
