"""What a method declares about its config section, once, next to its dataclass: the dataclass
(field names, types, defaults), the range each value must lie in and why (`SectionSpec`), and the
ranges several methods share (units as in the configs: m, rad unless _deg, s, px of the image).

A method plugin gives its `SectionSpec` as ``C.config_spec`` (naograsp.methods.registry);
``naograsp.experiment.method_sections`` builds the strict pydantic model from it, so that a bad
value is a one-line error naming its key before any trial runs -- the same validation for the
built-in methods and a plugin. A bound is the keyword arguments of ``pydantic.Field`` (``gt``,
``ge``, ``lt``, ``le``; applied to each element of a tuple field) or a tuple of the allowed
values; a numeric field without a bound fails ``tests/test_config_validation.py``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from naograsp.robot import interface
from naograsp.robot.nao_model import HEAD


@dataclass(frozen=True)
class SectionSpec:
    """One config section (or a table inside one).

    `fields_of`: the dataclass whose fields, types and defaults the section has (None: only the
    `nested` tables); `bounds`: field -> bound; `nested`: field -> the table's own spec (its
    default: the table's defaults, unless `required`); `checks`: ``(lower, upper, why)``, field
    ``lower`` must not exceed field ``upper``. At the top level only: `defaults`, the section the
    user's is merged over before it is checked (the mbt's ``configs/mbt.toml``), and `validate`,
    the checks that need the whole section (called with the user's section; raises ValueError,
    TypeError or KeyError with a one-line message)."""

    name: str
    fields_of: type | None = None
    bounds: Mapping[str, Any] = field(default_factory=dict)
    nested: Mapping[str, SectionSpec] = field(default_factory=dict)
    checks: tuple[tuple[str, str, str], ...] = ()
    required: bool = False
    defaults: Callable[[], dict[str, Any]] | None = None
    validate: Callable[[dict[str, Any]], None] | None = None


# ------------------------------------------------------------------------------------------
# Shared ranges
# ------------------------------------------------------------------------------------------

HEAD_LIMITS = {row[0]: row[3] for row in HEAD}  # NAOqi joint limits (docs/nao-facts.md)
CAMERAS = tuple(sorted(interface.CAMERAS))  # what the robot offers (naograsp.robot.interface)
RESOLUTIONS = tuple(interface.RESOLUTIONS)
CONTROL_RATE_HZ = interface.CONTROL_RATE_HZ

DURATION = {"gt": 0.0, "le": 600.0}  # s; no phase outlasts the longest trial budget
TOLERANCE_M = {"gt": 0.0, "le": 0.05}  # m; half the size of the hand
OFFSET_M = {"ge": -0.1, "le": 0.1}  # m; a point of the hand, in a hand frame
HEIGHT_M = {"gt": 0.0, "le": 0.2}  # m above the table: within the seated Nao's reach
SPEED_M_S = {"gt": 0.0, "le": 0.5}  # m/s; Nao's hand moves well below this
# 1/s: at 20 Hz the Euler step e <- (1 - lam dt) e is monotone for lam dt <= 1
RATE = {"gt": 0.0, "le": CONTROL_RATE_HZ}
RATE0 = {"ge": 0.0, "le": CONTROL_RATE_HZ}  # a rate that may be switched off
FRACTION = {"gt": 0.0, "le": 1.0}
UNIT = {"ge": 0.0, "le": 1.0}
DAMPING = {"ge": 0.0, "le": 1.0}  # damped least squares: 1 already dominates any Jacobian here
PX = {"gt": 0.0, "le": 100.0}  # px of a 320x240 image
FRAMES = {"ge": 1, "le": 12000}  # control periods: at most the 600 s trial budget at 20 Hz
ANGLE_DEG = {"gt": 0.0, "le": 180.0}
