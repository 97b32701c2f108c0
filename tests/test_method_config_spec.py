"""A plugin that declares its section's fields and ranges (``config_spec``, a
``naograsp.methods.config_spec.SectionSpec``) gets the built-ins' validation: a bad value is a
one-line ConfigError naming its key, from the model ``experiment.method_sections`` builds."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from naograsp.experiment import method_sections as ms
from naograsp.experiment.config import ConfigError, load_config
from naograsp.methods.base import MethodResult
from naograsp.methods.config_spec import SectionSpec

NAME = "tests.test_method_config_spec:SpecPlugin"


@dataclass(frozen=True)
class SpecConfig:
    gain: float = 1.0
    frames: int = 5
    mode: str = "a"


class SpecPlugin:
    config_model = SpecConfig
    config_spec = SectionSpec(
        "Spec",
        SpecConfig,
        {"gain": {"gt": 0.0, "le": 20.0}, "frames": {"ge": 1, "le": 100}, "mode": ("a", "b")},
    )

    def __init__(self, config: SpecConfig) -> None:
        self.config = config

    def run(self, robot, kin, ctx) -> MethodResult:  # never run here
        return MethodResult("unreachable")


def _load(tmp_path, body: str):
    p = tmp_path / "c.toml"
    p.write_text(f'[trial]\nmethod = "{NAME}"\n[methods."{NAME}"]\n{body}')
    return load_config(p)


def test_a_valid_plugin_section_loads(tmp_path):
    cfg = _load(tmp_path, 'gain = 20.0\nframes = 1\nmode = "b"\n')
    assert cfg.methods[NAME] == {"gain": 20.0, "frames": 1, "mode": "b"}


@pytest.mark.parametrize(
    "body,key,words",
    [
        ("gain = 0.0\n", "gain", "greater than 0"),  # gt 0: 0 itself is out
        ("gain = 20.5\n", "gain", "less than or equal to 20"),
        ("frames = 2.0\n", "frames", "valid integer"),  # strict: a float is not an int
        ('mode = "c"\n', "mode", "'a' or 'b'"),
        ("gain = true\n", "gain", "valid number"),
    ],
)
def test_bad_plugin_values_name_their_key(tmp_path, body, key, words):
    with pytest.raises(ConfigError) as e:
        _load(tmp_path, body)
    msg = str(e.value)
    assert msg.startswith(f"methods.{NAME}.{key}:") and words in msg and "\n" not in msg


def test_a_numeric_field_without_a_range_is_reported():
    assert ms._unbounded("p", SpecPlugin.config_spec) == []
    partial = SectionSpec("Partial", SpecConfig, {"gain": {"gt": 0.0}})
    assert ms._unbounded("p", partial) == ["p.frames"]  # mode is a string: type-checked only
    assert ms.method_model(NAME) is ms.method_model(NAME)  # built once
