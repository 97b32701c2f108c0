"""Grasp methods by name: the ``naograsp.methods`` entry-point group, or ``module:Class``.

A *method plugin* is a class (or any callable) named either

* by an entry point of the group ``naograsp.methods`` — the two built-in methods register
  themselves there (``pyproject.toml``: ``virtual-thumb``, ``mbt``), and so can any installed
  package::

      [project.entry-points."naograsp.methods"]
      blob-servo = "mypkg.servo:BlobServo"

* or by ``module:Class`` given directly (``--method examples.blob_servo:BlobServo``). The module
  is imported as usual, with the current directory appended to ``sys.path`` (as ``python -c``
  from there would see it). Local worker processes inherit that path; a Dask cluster's workers
  must be able to import the module themselves (install it, ideally with an entry point).

The plugin class ``C``:

* ``C.config_model`` (optional): the model of the method's config section — a pydantic model
  (``model_validate``), a dataclass (checked first like a strict pydantic model: known keys,
  finite numbers of the field's type, ``naograsp.methods.config_model``; then built, so its
  ``__post_init__`` checks run) or any callable (``C.config_model(**section)``). The section
  is ``[methods.<name>]`` of the TOML config, ``<name>`` exactly as given to ``--method``
  (quoted when it holds ``.`` or ``:``: ``[methods."examples.blob_servo:BlobServo"]``); the
  built-in methods keep their ``[virtual_thumb]`` and ``[mbt]`` sections. Without a
  ``config_model`` the section must be empty. ``C.load_config(section)`` may replace this step.
* ``C.config_spec`` (optional; or a function returning it): the section's fields and ranges as a
  ``naograsp.methods.config_spec.SectionSpec``; the config is then checked against it (types,
  ranges, choices: one line naming the key) before the method's own model, as the built-ins'.
* ``C(config)`` builds the method (``C()`` without a config model); ``C.create(config,
  settings)`` may replace this step when the method needs trial settings (the mbt's gain law).
* ``C.trial_options`` (optional): the optional ``[trial]`` settings the method reads, of
  ``TRIAL_OPTIONS`` — ``"gain"`` (its error regulation law, from ``create``'s settings) and
  ``"oracle"`` (it honours ``perception = "oracle"``) and ``"init"`` (its tracker's initial pose
  mode, ``--mbt-init``); default none. The command line refuses an
  option that the chosen method does not use (``--gain`` with a method without a gain law)
  instead of ignoring it.
* ``C.overlay_legend()`` (optional): what the marks on its annotated frames mean,
  ``((mark, (r, g, b), meaning), ...)`` with mark ``"box"``, ``"dot"``, ``"cross"`` or
  ``"line"``; ``naograsp trial`` draws it under each saved frame.
* the method object has ``run(robot, kin, ctx) -> MethodResult`` (naograsp.methods.base) and
  may expose ``start_joints`` (joint angles set before the run) and ``config``.
* what the experiments ask a method, optional on ``C`` (`head_pose`, `reach_geometry`,
  `options` below): ``C.head_pose(config)`` — the head pose (yaw, pitch) it finds the cube from,
  None for the start posture (a sweep's region is that view); ``C.reach_geometry(config,
  cube_size)`` — (grasp point in the gripper frame, heights above the table its grasp passes
  through) for the sweep's reach map, default the `DEFAULT_METHOD`'s; `options` — its
  ``trial_options`` (the record's ``gain`` is written only for a method that takes one);
  ``C.comparison_section(section)`` — its config section (a dict) for a comparison on the
  `DEFAULT_METHOD`'s sweep region, which need not be its own (the mbt's start head; default the
  section unchanged).

Every failure here is a :class:`MethodError` whose message is one line naming the method.
"""

from __future__ import annotations

import dataclasses
import importlib
import os
import re
import sys
from functools import lru_cache
from importlib import metadata
from typing import Any

ENTRY_POINT_GROUP = "naograsp.methods"
DEFAULT_METHOD = "virtual-thumb"  # a trial's method unless set; its reach stands in for a plugin's
# The built-in methods' own sections of the TOML config (kept for them; plugins use [methods.X]).
BUILTIN_SECTIONS = {"virtual-thumb": "virtual_thumb", "mbt": "mbt"}
# Used only if the installed metadata lacks the entry points (a checkout not re-installed since
# they were added); a test checks that the installed metadata has them.
_BUILTIN_FALLBACK = {
    "virtual-thumb": "naograsp.methods.builtin:VirtualThumbPlugin",
    "mbt": "naograsp.methods.builtin:MbtPlugin",
}
# The optional [trial] settings a method may declare it uses (``C.trial_options``).
TRIAL_OPTIONS = ("gain", "oracle", "init")
_SAFE = re.compile(r"[^A-Za-z0-9._+=-]")


class MethodError(ValueError):
    """A method that cannot be found, configured or built; one line naming it."""


def entry_point_methods() -> dict[str, str]:
    """Installed methods: entry-point name -> ``module:attr`` (built-ins included)."""
    found = {ep.name: ep.value for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}
    for name, value in _BUILTIN_FALLBACK.items():
        found.setdefault(name, value)
    return dict(sorted(found.items()))


def _known() -> str:
    return ", ".join(entry_point_methods())


def _import(target: str, name: str) -> Any:
    mod_name, _, attr = target.partition(":")
    if not mod_name or not attr:
        raise MethodError(f"method {name!r}: {target!r} is not of the form module:Class")
    cwd = os.getcwd()
    if cwd not in sys.path:
        sys.path.append(cwd)
    try:
        obj: Any = importlib.import_module(mod_name)
    except Exception as e:  # noqa: BLE001 - ImportError, or the module itself failed
        msg = str(e).splitlines()[0] if str(e) else ""
        raise MethodError(
            f"method {name!r}: cannot import module {mod_name!r} ({type(e).__name__}: {msg})"
        ) from None
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise MethodError(f"method {name!r}: module {mod_name!r} has no attribute {attr!r}")
        obj = getattr(obj, part)
    if not callable(obj):
        raise MethodError(f"method {name!r}: {target} is not a class")
    return obj


@lru_cache(maxsize=64)
def resolve(name: str) -> Any:
    """The plugin class of method ``name`` (an entry-point name or ``module:Class``)."""
    if not isinstance(name, str) or not name.strip():
        raise MethodError(f"method {name!r}: empty name; installed methods: {_known()}")
    eps = entry_point_methods()
    if name in eps:
        return _import(eps[name], name)
    if ":" in name:
        return _import(name, name)
    raise MethodError(
        f"unknown method {name!r}; installed methods: {_known()} "
        f"(entry-point group {ENTRY_POINT_GROUP}), or give module:Class"
    )


def trial_options(name: str) -> frozenset[str]:
    """The optional ``[trial]`` settings method ``name`` uses (its class's ``trial_options``)."""
    declared = frozenset(getattr(resolve(name), "trial_options", ()))
    unknown = sorted(declared - set(TRIAL_OPTIONS))
    if unknown:
        raise MethodError(
            f"method {name!r}: trial_options {unknown} unknown; choose from {', '.join(TRIAL_OPTIONS)}"
        )
    return declared


def is_builtin(name: str) -> bool:
    return name in BUILTIN_SECTIONS


def section_name(name: str) -> str:
    """The TOML table of a plugin's config: ``[methods.<name>]``, quoted unless a bare key."""
    key = name if re.fullmatch(r"[A-Za-z0-9_-]+", name) else '"' + name.replace('"', '\\"') + '"'
    return f"[methods.{key}]"


def slug(name: str) -> str:
    """``name`` as a file-name-safe token for trial ids (``a.b:C`` -> ``a.b_C``)."""
    return _SAFE.sub("_", name)


def _first_line(e: BaseException) -> str:
    """The first line of an error; for pydantic: ``loc: message (got value)``."""
    errors = getattr(e, "errors", None)
    if callable(errors):
        try:
            err = errors()[0]
            loc = ".".join(str(p) for p in err.get("loc", ()))
            msg = str(err.get("msg", "")).removeprefix("Value error, ")
            if err.get("type") == "extra_forbidden":
                msg = "unknown key"
            elif "input" in err and not isinstance(err["input"], dict | list):
                msg += f" (got {err['input']!r})"
            return f"{loc}: {msg}" if loc else msg
        except Exception:  # noqa: BLE001 - not pydantic after all
            pass
    text = str(e).splitlines()[0] if str(e) else type(e).__name__
    return text


@lru_cache(maxsize=64)
def _dataclass_model(dc: type) -> Any:
    """The strict pydantic model of a plugin's config dataclass (``config_model``)."""
    from naograsp.methods.config_model import dataclass_model

    return dataclass_model(f"{dc.__name__}Section", dc)


def load_config(name: str, section: dict[str, Any] | None) -> Any:
    """The method's config object from its TOML section (validated by the method's model)."""
    cls = resolve(name)
    section = dict(section or {})
    where = f"[{BUILTIN_SECTIONS[name]}]" if is_builtin(name) else section_name(name)
    try:
        if hasattr(cls, "load_config"):
            return cls.load_config(section)
        model = getattr(cls, "config_model", None)
        if model is None:
            if section:
                raise ValueError(f"unknown key(s) {sorted(section)}: the method takes no config")
            return None
        if hasattr(model, "model_validate"):  # pydantic
            return model.model_validate(section)
        if dataclasses.is_dataclass(model):  # typed like a pydantic model, then its own checks
            checked = _dataclass_model(model).model_validate(section)
            return model(**{k: getattr(checked, k) for k in section})
        return model(**section)  # any other callable
    except Exception as e:  # noqa: BLE001 - the plugin's own validation, whatever it raises
        raise MethodError(f"method {name!r}, config {where}: {_first_line(e)}") from None


def create(name: str, config: Any, settings: Any) -> Any:
    """The method object for one trial (``settings``: the trial's TrialSettings)."""
    cls = resolve(name)
    try:
        if hasattr(cls, "create"):
            method = cls.create(config, settings)
        elif config is None and getattr(cls, "config_model", None) is None:
            method = cls()
        else:
            method = cls(config)
    except Exception as e:  # noqa: BLE001
        raise MethodError(f"method {name!r}: cannot be built ({_first_line(e)})") from None
    if not callable(getattr(method, "run", None)):
        raise MethodError(
            f"method {name!r}: {type(method).__name__} has no run(robot, kin, ctx) method"
        )
    return method


def config_spec(name: str) -> Any:
    """Method ``name``'s `SectionSpec` (naograsp.methods.config_spec), or None if it declares
    none."""
    spec = getattr(resolve(name), "config_spec", None)
    return spec() if callable(spec) else spec


def head_pose(name: str, config: Any) -> tuple[float, float] | None:
    """The head pose method ``name`` finds the cube from (None: the start posture)."""
    hook = getattr(resolve(name), "head_pose", None)
    return None if hook is None else hook(config)


def reach_geometry(
    name: str, config: Any, cube_size: float
) -> tuple[Any, tuple[float, ...]] | None:
    """(grasp point, heights) of method ``name``'s grasp for a reach map; None if the method
    gives none (the caller then uses the `DEFAULT_METHOD`'s)."""
    hook = getattr(resolve(name), "reach_geometry", None)
    return None if hook is None else hook(config, cube_size)


def options(name: str) -> tuple[str, ...]:
    """The trial options method ``name`` takes (its ``trial_options``, sorted); () if it names
    none or cannot be resolved (its trial then fails on building it, with the registry's error)."""
    try:
        return tuple(sorted(trial_options(name)))
    except MethodError:
        return ()


def comparison_section(name: str, section: dict[str, Any]) -> dict[str, Any]:
    """Method ``name``'s config section for a comparison on the `DEFAULT_METHOD`'s sweep region
    (``section`` unchanged if the method gives no hook)."""
    hook = getattr(resolve(name), "comparison_section", None)
    return dict(section) if hook is None else hook(dict(section))


def build_method(settings: Any) -> Any:
    """The method of a trial: ``settings.method`` configured by ``settings.method_config``."""
    return create(settings.method, load_config(settings.method, settings.method_config), settings)


def validate(name: str, section: dict[str, Any] | None, settings: Any) -> None:
    """Resolve, configure and build method ``name`` once for ``settings`` (a TrialSettings):
    MethodError on any failure."""
    create(name, load_config(name, section), settings)
