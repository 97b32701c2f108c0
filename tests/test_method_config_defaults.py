"""The method configs' code defaults agree with the shipped TOML files, key by key.

``VirtualThumbConfig`` (and its ``[blob]`` table, ``BlobConfig``) and ``MbtConfig``'s sections
(``ServoConfig``, ``TrackerSection``, ``GraspConfig``) keep dataclass defaults: ``VirtualThumbConfig()``
and the config models of ``experiment.method_sections`` are built from them. The TOML files
(``configs/virtual_thumb.toml``, ``configs/mbt.toml``) hold the same values with the reason for
each; this test is what keeps the two copies equal: every field has its TOML key, every TOML key
its field, and every default equals the TOML value (the TOML read by ``tomllib``, independently of
the config classes' own loaders). The ``[tasks.*]`` tables have no code defaults at all (Table I
lives in the TOML only).
"""

from __future__ import annotations

import dataclasses
import tomllib
from typing import Any

import pytest

from naograsp.methods.mbt import (
    ArmTaskConfig,
    GraspConfig,
    ServoConfig,
    TrackerSection,
    VisibilityTaskConfig,
)
from naograsp.methods.virtual_thumb import VirtualThumbConfig
from naograsp.paths import CONFIGS_DIR
from naograsp.perception.blob import BlobConfig

MISSING = dataclasses.MISSING


def _toml(name: str) -> dict[str, Any]:
    return tomllib.loads((CONFIGS_DIR / name).read_text())


def _default(f: dataclasses.Field) -> Any:
    if f.default is not MISSING:
        return f.default
    if f.default_factory is not MISSING:
        return f.default_factory()
    return MISSING


def _as_toml(value: Any) -> Any:
    """A code default in the TOML's terms: tuples as lists, nested dataclasses as tables."""
    if dataclasses.is_dataclass(value):
        return {f.name: _as_toml(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, tuple):
        return [_as_toml(v) for v in value]
    return value


def _mismatches(
    where: str, cls: type, table: dict[str, Any], nested: set[str] | frozenset = frozenset()
) -> list[str]:
    """Every disagreement between ``cls``'s fields/defaults and the TOML ``table``."""
    out = []
    fields = {f.name: f for f in dataclasses.fields(cls)}
    out += [f"{where}.{k}: in the TOML, no such field" for k in sorted(set(table) - set(fields))]
    out += [f"{where}.{k}: field missing from the TOML" for k in sorted(set(fields) - set(table))]
    for name, f in fields.items():
        if name in nested or name not in table:
            continue
        code = _default(f)
        if code is MISSING:
            out.append(f"{where}.{name}: no code default (TOML {table[name]!r})")
        elif _as_toml(code) != table[name] or type(_as_toml(code)) is not type(table[name]):
            out.append(f"{where}.{name}: code {code!r} != TOML {table[name]!r}")
    return out


def test_virtual_thumb_defaults_are_the_toml():
    data = _toml("virtual_thumb.toml")
    bad = _mismatches("virtual_thumb", VirtualThumbConfig, data, nested={"blob"})
    bad += _mismatches("virtual_thumb.blob", BlobConfig, data["blob"])
    assert bad == []


@pytest.mark.parametrize(
    ("section", "cls"),
    [("servo", ServoConfig), ("tracker", TrackerSection), ("grasp", GraspConfig)],
)
def test_mbt_section_defaults_are_the_toml(section, cls):
    data = _toml("mbt.toml")[section]
    nested = set()
    if cls is TrackerSection:  # [tracker.config]: overrides of TrackerConfig, none shipped
        assert data["config"] == {} and TrackerSection().config == ()
        nested = {"config"}
    assert _mismatches(f"mbt.{section}", cls, data, nested) == []


@pytest.mark.parametrize(
    ("task", "cls"),
    [("visibility", VisibilityTaskConfig), ("pregrasp", ArmTaskConfig), ("grasp", ArmTaskConfig)],
)
def test_mbt_task_tables_are_complete_and_only_in_the_toml(task, cls):
    table = _toml("mbt.toml")["tasks"][task]
    fields = {f.name: f for f in dataclasses.fields(cls)}
    assert set(table) == set(fields)
    assert all(_default(f) is MISSING for f in fields.values())
    assert all(isinstance(v, float) for v in table.values())  # written 0.3, not 0 or "0.3"


def test_a_changed_default_is_caught():
    """The comparison is not vacuous: a default that drifts from the TOML is reported."""

    @dataclasses.dataclass(frozen=True)
    class Drifted:
        gate_m: float = 0.02
        gate_deg: float = 10.0
        extra: int = 1

    bad = _mismatches("mbt.servo", Drifted, {"gate_m": 0.01, "gate_deg": 10, "other": True})
    assert bad == [
        "mbt.servo.other: in the TOML, no such field",
        "mbt.servo.extra: field missing from the TOML",
        "mbt.servo.gate_m: code 0.02 != TOML 0.01",
        "mbt.servo.gate_deg: code 10.0 != TOML 10",
    ]
