"""Typed, bounded pydantic models of a config's method sections, built from what each method
declares about its section (``C.config_spec``, a ``naograsp.methods.config_spec.SectionSpec``,
through the registry): for the built-ins ``[virtual_thumb]`` (``methods.virtual_thumb.config``)
and ``[mbt]`` (``methods.mbt.config``), and for any plugin that declares one.

The field names, types and defaults come from the methods' own dataclasses, and the range each
value must lie in, with why, is declared next to them: one source, never copied. This module
builds the pydantic models from the two, so that a bad value is a one-line error naming its key
before any trial runs (instead of a ``TypeError`` from a constructor, or a trial that quietly
becomes ``sim_error``).

Numbers must be finite and of the field's type (``true`` or ``"fast"`` is not a number, ``1.5`` is
not an integer); strings that name a choice are checked against the choices. A field without an
entry in the bound tables is only type-checked, and ``tests/test_config_validation.py`` fails
until it gets one.
"""

from __future__ import annotations

import dataclasses
import typing
from typing import Any

from pydantic import BaseModel, Field, create_model, model_validator

from naograsp.methods import registry
from naograsp.methods.config_model import Section as _Section
from naograsp.methods.config_model import annotate as _annotate
from naograsp.methods.config_model import field_default as _default
from naograsp.methods.config_spec import SectionSpec


def section_model(spec: SectionSpec) -> type[BaseModel]:
    """A strict pydantic model with ``spec.fields_of``'s fields and defaults, ``spec.bounds``'
    ranges, its nested tables' models (``spec.nested``: a table's default is its own defaults,
    none if ``required``) and ``spec.checks``: field ``lower`` must not exceed field ``upper``."""
    checks = spec.checks
    hints = typing.get_type_hints(spec.fields_of) if spec.fields_of is not None else {}
    own = dataclasses.fields(spec.fields_of) if spec.fields_of is not None else ()
    fields: dict[str, Any] = {}
    for f in own:
        if f.name in spec.nested:
            continue
        default = _default(f)
        if dataclasses.is_dataclass(default):
            default = dataclasses.asdict(default)
        fields[f.name] = (_annotate(hints[f.name], spec.bounds.get(f.name)), default)
    for key, sub_spec in spec.nested.items():
        sub = section_model(sub_spec)
        fields[key] = (sub, ...) if sub_spec.required else (sub, Field(default_factory=sub))

    def _ordered(self):
        for lo, hi, why in checks:
            a, b = getattr(self, lo), getattr(self, hi)
            if a > b:
                raise ValueError(f"{lo} ({a}) must not exceed {hi} ({b}): {why}")
        return self

    validators = {"_ordered": model_validator(mode="after")(_ordered)} if checks else None
    return create_model(spec.name, __base__=_Section, __validators__=validators, **fields)


def method_model(name: str) -> type[BaseModel] | None:
    """The model of method ``name``'s section (None: the method declares no `SectionSpec`)."""
    spec = registry.config_spec(name)
    if spec is None:
        return None
    if id(spec) not in _MODELS:  # (the spec is kept: its id stays its own)
        _MODELS[id(spec)] = (spec, section_model(spec))
    return _MODELS[id(spec)][1]


_MODELS: dict[int, tuple[SectionSpec, type[BaseModel]]] = {}


def unbounded_fields() -> list[str]:
    """Numeric fields of the installed methods' configs without a range (the tests require
    none), as ``<section>.<table>.<field>``."""
    out: list[str] = []
    for name in registry.entry_point_methods():
        spec = registry.config_spec(name)
        if spec is not None:
            out += _unbounded(registry.BUILTIN_SECTIONS.get(name, f"methods.{name}"), spec)
    return out


def _unbounded(prefix: str, spec: SectionSpec) -> list[str]:
    out = []
    if spec.fields_of is not None:
        hints = typing.get_type_hints(spec.fields_of)
        for f in dataclasses.fields(spec.fields_of):
            tp = hints[f.name]
            numeric = any(
                t in (int, float) for t in (tp, *typing.get_args(tp)) if isinstance(t, type)
            )
            if numeric and f.name not in spec.bounds and f.name not in spec.nested:
                out.append(f"{prefix}.{f.name}")
    for key, sub in spec.nested.items():
        out += _unbounded(f"{prefix}.{key}", sub)
    return out
