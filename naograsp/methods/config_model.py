"""A strict pydantic model of a config dataclass: its fields, types and defaults, with the
ranges a caller adds, so that a bad value is one line naming its key (``loc: message (got
value)``) instead of a ``TypeError`` from a constructor or a trial that becomes ``sim_error``.

The built-in methods' ``[virtual_thumb]`` and ``[mbt]`` models add their ranges
(``naograsp.experiment.method_sections``); a plugin whose ``config_model`` is a dataclass gets
the model without ranges (``naograsp.methods.registry``): its keys known, numbers finite and of
the field's type (``"many"`` is not an int, ``true`` not a float), a nested dataclass or a tuple
checked element by element. The dataclass's own ``__post_init__`` checks run afterwards.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, Strict, create_model, model_validator


class Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


def annotate(tp: Any, bound: Any) -> Any:
    """The pydantic type of a dataclass field of type ``tp`` with its ``bound`` (Field keyword
    arguments, applied to each element of a tuple; or a tuple of allowed values)."""
    if isinstance(bound, tuple):
        return Literal[bound]  # type: ignore[valid-type]
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        inner = annotate(args[0], bound) if len(args) == 1 else Any
        return inner | None if type(None) in typing.get_args(tp) else inner
    if origin is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple[annotate(args[0], bound), ...]
        return tuple[tuple(annotate(a, bound) for a in args)]  # type: ignore[misc]
    kw = bound or {}
    if tp is bool:
        return Annotated[bool, Strict()]
    if tp in (int, float, str):
        return Annotated[tp, Strict(), Field(**kw)]
    return tp


def field_default(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return ...


def dataclass_model(
    name: str,
    dc: type,
    bounds: dict[str, Any] | None = None,
    nested: dict[str, Any] | None = None,
    checks: tuple[tuple[str, str, str], ...] = (),
) -> type[BaseModel]:
    """A strict pydantic model with ``dc``'s fields and defaults and ``bounds``' ranges.

    ``nested`` replaces a field's type (a sub-model, whose default is its own defaults);
    ``checks`` are ``(lower, upper, why)``: field ``lower`` must not exceed field ``upper``."""
    nested, bounds = nested or {}, bounds or {}
    hints = typing.get_type_hints(dc)
    fields: dict[str, Any] = {}
    for f in dataclasses.fields(dc):
        if f.name in nested:
            sub = nested[f.name]
            fields[f.name] = (sub, Field(default_factory=sub))
            continue
        default = field_default(f)
        if dataclasses.is_dataclass(default):
            default = dataclasses.asdict(default)
        fields[f.name] = (annotate(hints[f.name], bounds.get(f.name)), default)

    def _ordered(self):
        for lo, hi, why in checks:
            a, b = getattr(self, lo), getattr(self, hi)
            if a > b:
                raise ValueError(f"{lo} ({a}) must not exceed {hi} ({b}): {why}")
        return self

    validators = {"_ordered": model_validator(mode="after")(_ordered)} if checks else None
    return create_model(name, __base__=Section, __validators__=validators, **fields)
