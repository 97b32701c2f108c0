"""Methods as plugins: the entry-point group, module:Class, config sections validated by the
method's own model, and bad names or sections refused with exit code 2 naming them."""

import ast
import json
from importlib import metadata
from pathlib import Path

import pytest
from plugin_site import PLUGIN, REPO, TARGET, installed
from typer.testing import CliRunner

from naograsp.cli import app
from naograsp.experiment.config import ConfigError, load_config, trial_settings
from naograsp.experiment.trial import TrialSettings
from naograsp.methods import registry
from naograsp.methods.base import OUTCOMES


@pytest.fixture(scope="module")
def plugin(tmp_path_factory):
    with installed(tmp_path_factory.mktemp("site")) as site:
        yield site


def _cli(args):
    return CliRunner().invoke(app, [str(a) for a in args])


def _one_line_error(r, *needles):
    assert r.exit_code == 2, (r.exit_code, r.output, r.stderr)
    lines = [ln for ln in r.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, lines
    for n in needles:
        assert n in lines[0], (n, lines[0])


def test_builtin_methods_register_through_the_entry_point_group():
    eps = {ep.name: ep.value for ep in metadata.entry_points(group=registry.ENTRY_POINT_GROUP)}
    assert eps.get("virtual-thumb") == "naograsp.methods.builtin:VirtualThumbPlugin"
    assert eps.get("mbt") == "naograsp.methods.builtin:MbtPlugin"
    from naograsp.methods.mbt import MbtMethod
    from naograsp.methods.virtual_thumb import VirtualThumbMethod

    m = registry.build_method(TrialSettings(method="mbt", gain="switching"))
    assert isinstance(m, MbtMethod) and m.gain_kind == "switching"
    vt = registry.build_method(
        TrialSettings(method="virtual-thumb", method_config={"lift_m": 0.04})
    )
    assert isinstance(vt, VirtualThumbMethod) and vt.config.lift_m == 0.04


def test_example_controller_sees_only_the_robot_interface():
    """The example obeys the rule of naograsp.methods: no mujoco, no naograsp.sim."""
    for f in (REPO / "examples").rglob("*.py"):
        for node in ast.walk(ast.parse(f.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            for n in names:
                assert n.split(".")[0] != "mujoco" and not n.startswith("naograsp.sim"), (f, n)


def test_installed_plugin_runs_a_trial_through_the_cli(plugin, tmp_path):
    # A cube straight ahead of the open hand, ideal robot: a baseline that cannot grasp it would
    # be no example.
    out = tmp_path / "t"
    r = _cli(["trial", "--method", PLUGIN, "--cube-x", 0.0, "--cube-y", -0.05, "--out", out])
    assert r.exit_code == 0, r.output + r.stderr
    rec = json.loads((out / "trial.json").read_text())
    assert rec["method"] == PLUGIN and rec.get("error") is None
    assert rec["outcome"] == "success" and rec["outcome"] in OUTCOMES
    # time to grasp: the lift began after the start and before the hold that scores it
    assert 0.0 < rec["grasp_time_s"] < rec["sim_time_s"] - 2.0
    trace = (out / "trace.csv").read_text().splitlines()
    assert len(trace) > 50 and "phase" in trace[0]


def test_plugin_config_section_reaches_the_method(plugin, tmp_path):
    toml = tmp_path / "c.toml"
    toml.write_text(
        f'[trial]\nmethod = "{PLUGIN}"\n\n[methods.{PLUGIN}]\ngain = 2.0\nlift_m = 0.04\n'
    )
    cfg = load_config(toml)
    method = registry.build_method(trial_settings(cfg))
    assert (method.config.gain, method.config.lift_m) == (2.0, 0.04)
    # the same class by module:Class, its own section
    toml.write_text(f'[methods."{TARGET}"]\nconverge_frames = 7\n')
    cfg = load_config(toml, {"trial": {"method": TARGET}})
    assert registry.build_method(trial_settings(cfg)).config.converge_frames == 7


@pytest.mark.parametrize(
    "args,needles",
    [
        (["trial", "--method", "teleport"], ["'teleport'", "installed methods", PLUGIN]),
        (["trial", "--method", "examples.blob_servo:Nope"], ["examples.blob_servo:Nope", "Nope"]),
        (["trial", "--method", "no_such_module:Thing"], ["no_such_module"]),
        (["trial", "--method", "method_fixtures:NoRun"], ["method_fixtures:NoRun", "run("]),
        (["sweep-grid", "--method", "teleport", "--positions", 2], ["'teleport'"]),
        (["compare-methods", "--methods", "virtual-thumb,teleport"], ["--methods", "'teleport'"]),
        (["compare-methods", "--methods", "mbt"], ["--methods", "at least two"]),
        (["compare-methods", "--methods", "mbt,mbt"], ["--methods", "'mbt'", "twice"]),
        (
            ["compare-methods", "--methods", "mbt,virtual-thumb", "--positions", 3, "--grid", 2, 2],
            ["--positions and --grid"],
        ),
    ],
)
def test_bad_method_names_exit_2_naming_them(plugin, tmp_path, args, needles):
    out = tmp_path / "out"
    _one_line_error(_cli([*args, "--out", out]), *needles)
    assert not out.exists()


@pytest.mark.parametrize(
    "section,method,needles",
    [
        (f'[methods."{TARGET}"]\ngain = -1.0', TARGET, [TARGET, "gain", "greater than 0"]),
        (f"[methods.{PLUGIN}]\ngian = 1.0", PLUGIN, [PLUGIN, "gian", "unknown key"]),
        (f"[methods.{PLUGIN}]\nconverge_frames = 1.5", PLUGIN, [PLUGIN, "converge_frames"]),
        ("[methods.teleport]\nspeed = 1.0", "virtual-thumb", ["'teleport'"]),
        ("[methods.mbt]\nsaturate = true", "mbt", ["methods.mbt", "[mbt]"]),
        (
            '[methods."method_fixtures:NoConfigModel"]\nx = 1',
            "virtual-thumb",
            ["method_fixtures:NoConfigModel", "takes no config"],
        ),
        (
            '[methods."method_fixtures:DataclassConfigured"]\nspeed = -2.0',
            "virtual-thumb",
            ["method_fixtures:DataclassConfigured", "speed must be > 0"],
        ),
    ],
)
def test_bad_plugin_config_sections_exit_2_naming_them(plugin, tmp_path, section, method, needles):
    toml = tmp_path / "c.toml"
    toml.write_text(section + "\n")
    out = tmp_path / "out"
    _one_line_error(_cli(["trial", "--method", method, "--config", toml, "--out", out]), *needles)
    _one_line_error(
        _cli(["compare-methods", "--methods", f"mbt,{method}" if method != "mbt" else "mbt,virtual-thumb",
              "--config", toml, "--positions", 2, "--out", out]),
        *needles,
    )  # fmt: skip
    assert not out.exists()
    with pytest.raises(ConfigError):
        load_config(toml, {"trial": {"method": method}})


def test_a_dataclass_config_model_is_validated_and_built(plugin):
    cfg = load_config(None)
    name = "method_fixtures:DataclassConfigured"
    cfg = cfg.model_copy(update={"methods": {name: {"speed": 3.0}}})
    settings = trial_settings(
        cfg.model_copy(update={"trial": cfg.trial.model_copy(update={"method": name})})
    )
    assert registry.build_method(settings).config.speed == 3.0


def test_module_class_is_found_from_the_current_directory(tmp_path, monkeypatch):
    """`--method pkg.mod:Class` imports like `python -c` from the current directory."""
    (tmp_path / "mylab").mkdir()
    (tmp_path / "mylab" / "__init__.py").write_text("")
    (tmp_path / "mylab" / "ctrl.py").write_text(
        "class Ctrl:\n    def run(self, robot, kin, ctx):\n        raise NotImplementedError\n"
    )
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr("sys.path", [p for p in __import__("sys").path if p not in ("", ".")])
    registry.resolve.cache_clear()
    try:
        assert registry.resolve("mylab.ctrl:Ctrl").__name__ == "Ctrl"
        assert Path(registry.resolve("mylab.ctrl:Ctrl").__module__.replace(".", "/")).name == "ctrl"
    finally:
        registry.resolve.cache_clear()
