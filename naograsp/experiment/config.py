"""Configuration: TOML files validated on load (pydantic), turned into plain TrialSettings.

An unknown key, a value of the wrong type, a number that is not finite or out of its range, a
cube or region off the table, a bad ``[virtual_thumb]`` / ``[mbt]`` field
(``method_sections``) is a one-line `ConfigError` naming the key — or the command-line option that
set it — raised before any trial runs.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    Strict,
    ValidationError,
    field_validator,
)
from pydantic_core import PydanticCustomError

from naograsp.control.gains import GAIN_KINDS
from naograsp.experiment.settings import TrialSettings
from naograsp.sim.scene import CubeConfig, SceneConfig, TableConfig, on_table


class ConfigError(ValueError):
    """A bad configuration or command-line value; the message is one line naming the field."""


# Numbers of the field's own type (TOML's `true` or "fast" is not a number, 1.5 not an integer),
# finite (the models refuse nan and inf).
Real = Annotated[float, Strict()]
Int = Annotated[int, Strict()]
Seed = Annotated[int, Strict(), Field(ge=0, le=2**63 - 1)]  # numpy's default_rng takes any >= 0
# A table tilted further would no longer be the papers' table (theirs: 4.8 deg off the feet; the
# `paper` realism profile adds ~5 deg); at 15 deg the foam cube (friction >= 0.8) still rests.
TiltDeg = Annotated[float, Strict(), Field(ge=-15.0, le=15.0)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class SceneSection(_Strict):
    table_height: Real = Field(TableConfig.height, ge=0.155, le=0.25)  # above the knees
    table_tilt_deg: tuple[TiltDeg, TiltDeg] = (0.0, 0.0)  # about world x, then y
    cube_size: Real = Field(CubeConfig.size, ge=0.015, le=0.045)  # must fit the open hand
    cube_mass: Real = Field(CubeConfig.mass, gt=0.0, le=0.3)  # Nao carries up to 300 g
    cube_friction: Real = Field(CubeConfig.friction, gt=0.0, le=3.0)


def _method_name(name: str) -> str:
    """A method the registry can find (naograsp.methods.registry): an entry-point name of the
    `naograsp.methods` group (the built-ins among them) or module:Class."""
    from naograsp.methods.registry import MethodError, resolve

    try:
        resolve(name)
    except MethodError as e:
        raise PydanticCustomError("method", str(e)) from None
    return name


MethodName = Annotated[str, Strict(), AfterValidator(_method_name)]


def _realism_name(name: str) -> str:
    """A profile of configs/realism.toml, or ``"<profile>:<effect>+..."`` (a subset of its
    effects: ``naograsp.robot.realism.get_profile``)."""
    from naograsp.robot.realism import get_profile

    try:
        get_profile(name)
    except ValueError as e:
        raise PydanticCustomError("realism", str(e)) from None
    return name


RealismName = Annotated[str, Strict(), AfterValidator(_realism_name)]


_TRIAL = TrialSettings()  # the defaults live in TrialSettings and SceneConfig; bounds live here


class TrialSection(_Strict):
    method: MethodName = _TRIAL.method
    cube_xy: tuple[Real, Real] = _TRIAL.scene.cube_xy
    cube_yaw_deg: Real = Field(math.degrees(_TRIAL.scene.cube_yaw), ge=-180.0, le=180.0)
    seed: Seed = _TRIAL.seed
    realism: RealismName = _TRIAL.realism
    perception: Literal["vision", "oracle"] = _TRIAL.perception
    gain: Literal[GAIN_KINDS] = _TRIAL.gain  # type: ignore[valid-type]
    sim_time_budget_s: Real = Field(_TRIAL.sim_time_budget_s, gt=0.0, le=600.0)
    hold_s: Real = Field(_TRIAL.hold_s, ge=0.0, le=10.0)
    lift_success_m: Real = Field(_TRIAL.lift_success_m, gt=0.0, le=0.05)


class CampaignSection(_Strict):
    positions: Int = Field(50, ge=1, le=10000)
    repeats: Int = Field(1, ge=1, le=1000)
    # Polygon of cube positions (F_n, m; two points: opposite corners of a rectangle). None: the
    # part of the table the bottom camera sees with the method's head pose, cut to the arm's
    # reach (naograsp.experiment.workspace). It must lie on the table (validate_semantics).
    region: list[tuple[Real, Real]] | None = None

    @field_validator("region")
    @classmethod
    def _region_has_area(cls, v):
        if v is None:
            return v
        from naograsp.campaign.sampling import crossing_edges, polygon_area, region_vertices

        if len(v) < 2:
            raise ValueError("needs 2 opposite corners or at least 3 polygon vertices")
        crossing = crossing_edges(region_vertices(v))
        if crossing is not None:  # a bow-tie: its "inside" is not the area the user drew
            a, b = (e.round(6).tolist() for e in crossing)
            raise ValueError(
                f"the polygon crosses itself (edge {a[0]}-{a[1]} meets edge {b[0]}-{b[1]}); "
                "list the vertices in order around the region"
            )
        if polygon_area(region_vertices(v)) < 1e-6:  # 1 mm2: collinear or repeated vertices
            raise ValueError(f"encloses no area (vertices {[list(p) for p in v]})")
        return v


class NaograspConfig(_Strict):
    scene: SceneSection = SceneSection()
    trial: TrialSection = TrialSection()
    campaign: CampaignSection = CampaignSection()
    virtual_thumb: dict[str, Any] = {}
    mbt: dict[str, Any] = {}
    # [methods.<name>]: a plugin method's section, <name> as given to --method; validated by the
    # plugin's own config model (naograsp.methods.registry).
    methods: dict[str, dict[str, Any]] = {}


def _format_error(e: ValidationError, prefix: str = "", names: dict[str, str] | None = None) -> str:
    """``loc: message (got value)`` for the first error; ``names`` maps a field path to the
    command-line option that set it."""
    err = e.errors()[0]
    path = [str(p) for p in err["loc"]]
    loc = prefix + ".".join(path)
    for key, option in (names or {}).items():
        if ".".join(p for p in path if not p.isdigit()) == key:
            loc = option
    msg = err["msg"].removeprefix("Value error, ")
    if err["type"] == "extra_forbidden":
        msg = "unknown key"
    elif (
        not isinstance(err.get("input"), dict | list) and "input" in err and err["type"] != "method"
    ):
        msg += f" (got {err['input']!r})"
    return f"{loc}: {msg}"


# The complete set-ups shipped in naograsp/configs/, which --config may name without a path (the
# other shipped files are method sections and realism profiles, not configs of their own).
PACKAGED_CONFIGS = ("paper000", "paper001")


def config_path(path: Path | str) -> Path:
    """A ``--config`` value as a file: the path itself if it exists or has a directory part, else
    the packaged set-up it names (``paper000`` or ``paper000.toml``: ``PACKAGED_CONFIGS``), so
    that the README's examples work from any directory after a plain install."""
    p = Path(path)
    name = p.name.removesuffix(".toml")
    if p.exists() or len(p.parts) != 1 or name not in PACKAGED_CONFIGS:
        return p
    from naograsp.paths import config_file

    return config_file(f"{name}.toml")


def load_config(
    path: Path | None,
    overrides: dict[str, dict[str, Any]] | None = None,
    *,
    cube_x: float | None = None,
    cube_y: float | None = None,
    option_names: dict[str, str] | None = None,
    methods: tuple[str, ...] | None = None,
) -> NaograspConfig:
    """Read and validate a TOML config (None: defaults), then apply command-line overrides.

    ``overrides`` are ``{section: {key: value}}`` (None values are not overrides); ``cube_x`` /
    ``cube_y`` replace one coordinate of ``trial.cube_xy`` and keep the other from the file.
    ``option_names`` (``{"trial.seed": "--seed"}``) name the option in an error about a value
    that came from the command line; such an option must be used by one of ``methods`` (None:
    the config's ``[trial] method``; ``check_options_used``). Raises ConfigError (one line) on
    anything invalid."""
    data: dict[str, Any] = {}
    if path is not None:
        path = config_path(path)
        try:
            data = tomllib.loads(Path(path).read_text())
        except FileNotFoundError:
            raise ConfigError(
                f"--config: file not found: {path} (or name a packaged config: "
                f"{', '.join(PACKAGED_CONFIGS)})"
            ) from None
        except IsADirectoryError:
            raise ConfigError(f"--config: {path} is a directory, not a TOML file") from None
        except OSError as e:
            raise ConfigError(f"--config: cannot read {path} ({e.strerror})") from None
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
            raise ConfigError(f"--config: {path} is not valid TOML: {e}") from None
    option_names = option_names or {}
    names: dict[str, str] = {}  # field path -> the option that set it
    for section, values in (overrides or {}).items():
        given = {k: v for k, v in values.items() if v is not None}
        if not given:
            continue
        if not isinstance(data.setdefault(section, {}), dict):
            raise ConfigError(f"{section}: must be a table")
        data[section].update(given)
        for k in given:
            if f"{section}.{k}" in option_names:
                names[f"{section}.{k}"] = option_names[f"{section}.{k}"]
    if cube_x is not None or cube_y is not None:
        trial = data.setdefault("trial", {})
        xy = trial.get("cube_xy", TrialSection().cube_xy) if isinstance(trial, dict) else None
        if isinstance(xy, list | tuple) and len(xy) == 2:  # else: the model reports the file's
            x, y = xy
            trial["cube_xy"] = [x if cube_x is None else cube_x, y if cube_y is None else cube_y]
            names["trial.cube_xy"] = option_names.get("trial.cube_xy", "trial.cube_xy")
    try:
        cfg = NaograspConfig.model_validate(data)
    except ValidationError as e:
        raise ConfigError(_format_error(e, names=names)) from None
    validate_semantics(cfg, names)
    check_options_used(cfg, names, (cfg.trial.method,) if methods is None else methods)
    return cfg


def check_options_used(cfg: NaograspConfig, names: dict[str, str], methods: tuple[str, ...]):
    """An option given on the command line (``names``: field path -> option) that none of
    ``methods`` uses is refused, not ignored: ``--gain`` needs a method with a gain law,
    ``--perception oracle`` one with an oracle mode (the methods' ``trial_options``,
    ``naograsp.methods.registry``)."""
    from naograsp.methods.registry import trial_options

    given = []
    if "trial.gain" in names:
        given.append(("gain", names["trial.gain"]))
    if "trial.perception" in names and cfg.trial.perception == "oracle":
        given.append(("oracle", f"{names['trial.perception']} oracle"))
    for option, flag in given:
        if not any(option in trial_options(m) for m in methods):
            which = (
                f"method {methods[0]}"
                if len(methods) == 1
                else f"any of the methods {', '.join(methods)}"
            )
            raise ConfigError(f"{flag} is not used by {which}; leave it out")


def validate_semantics(cfg: NaograspConfig, names: dict[str, str] | None = None) -> NaograspConfig:
    """The checks that need more than one field: the cube and the campaign region on the table,
    the method sections (typed and bounded, then the gain laws they define). Returns ``cfg``."""
    scene = scene_config(cfg)
    x0, x1, y0, y1 = scene.table.extent
    where = f"(x {x0:.2f}..{x1:.2f}, y {y0:.2f}..{y1:.2f} m, minus half the cube)"
    if not on_table(scene, cfg.trial.cube_xy):
        key = (names or {}).get("trial.cube_xy", "trial.cube_xy")
        raise ConfigError(f"{key}: {tuple(cfg.trial.cube_xy)} is off the table {where}")
    for v in cfg.campaign.region or ():
        if not on_table(scene, v):
            raise ConfigError(f"campaign.region: vertex {tuple(v)} is off the table {where}")
    from naograsp.methods.registry import BUILTIN_SECTIONS

    for method in BUILTIN_SECTIONS:
        validate_method_section(method, method_section(cfg, method))
    validate_plugin_sections(cfg)
    return cfg


def validate_plugin_sections(cfg: NaograspConfig) -> None:
    """Every `[methods.<name>]` section, and the trial's method, by the method's own model."""
    from naograsp.methods.registry import (
        BUILTIN_SECTIONS,
        MethodError,
        resolve,
        section_name,
        validate,
    )

    for name in cfg.methods:
        if name in BUILTIN_SECTIONS:
            raise ConfigError(
                f"methods.{name}: the built-in method {name!r} is configured in "
                f"[{BUILTIN_SECTIONS[name]}], not [methods.{name}]"
            )
        try:
            resolve(name)
        except MethodError as e:
            raise ConfigError(f"{section_name(name)}: {e}") from None
    for name in dict.fromkeys([*cfg.methods, cfg.trial.method]):
        if name not in BUILTIN_SECTIONS:
            try:
                section = cfg.methods.get(name, {})
                validate_method_section(name, section)
                settings = TrialSettings(method=name, gain=cfg.trial.gain, method_config=section)
                validate(name, section, settings)
            except MethodError as e:
                raise ConfigError(str(e)) from None


def method_section(cfg: NaograspConfig, method: str) -> dict[str, Any]:
    """The config section of `method`: a built-in's own ([virtual_thumb], [mbt]:
    ``registry.BUILTIN_SECTIONS``) or [methods.<method>]."""
    from naograsp.methods.registry import BUILTIN_SECTIONS

    if method in BUILTIN_SECTIONS:
        return dict(getattr(cfg, BUILTIN_SECTIONS[method]))
    return dict(cfg.methods.get(method, {}))


def with_method_section(
    cfg: NaograspConfig, method: str, section: dict[str, Any]
) -> NaograspConfig:
    """``cfg`` with `method`'s config section (`method_section`) replaced by ``section``."""
    from naograsp.methods.registry import BUILTIN_SECTIONS

    if method in BUILTIN_SECTIONS:
        return cfg.model_copy(update={BUILTIN_SECTIONS[method]: dict(section)})
    return cfg.model_copy(update={"methods": {**cfg.methods, method: dict(section)}})


def validate_method_section(method: str, section: dict[str, Any]) -> None:
    """`method`'s config section: every key known, typed and in range (the model
    ``method_sections`` builds from the method's `SectionSpec`, over the spec's defaults if it
    has any), then the spec's own checks of the whole section (the mbt: every task's three gain
    laws constructible). Nothing for an empty section or a method without a spec (a plugin's own
    model still checks it, ``registry.validate``)."""
    from naograsp.experiment import method_sections as ms
    from naograsp.methods import registry

    spec = registry.config_spec(method)
    if not section or spec is None:
        return
    where = registry.BUILTIN_SECTIONS.get(method, f"methods.{method}")
    model = ms.method_model(method)
    assert model is not None  # the method has a spec
    data = _merge(spec.defaults(), section) if spec.defaults is not None else section
    try:
        model.model_validate(data)
    except ValidationError as e:
        raise ConfigError(_format_error(e, prefix=f"{where}.")) from None
    if spec.validate is not None:
        try:
            spec.validate(section)
        except (TypeError, ValueError, KeyError) as e:
            msg = str(e).splitlines()[0] if str(e) else type(e).__name__
            raise ConfigError(f"{where}.{msg.removeprefix(f'{where}.')}") from None


def _merge(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    """`b` merged into `a`, tables recursively (a section over its defaults)."""
    out = dict(a)
    for k, v in b.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def scene_config(cfg: NaograspConfig) -> SceneConfig:
    s = cfg.scene
    return SceneConfig(
        table=TableConfig(height=s.table_height, tilt_deg=tuple(s.table_tilt_deg)),
        cube=CubeConfig(size=s.cube_size, mass=s.cube_mass, friction=s.cube_friction),
        cube_xy=tuple(cfg.trial.cube_xy),
        cube_yaw=math.radians(cfg.trial.cube_yaw_deg),
    )


def trial_settings(cfg: NaograspConfig) -> TrialSettings:
    """The trial a validated config describes: its `SceneConfig` built here, once."""
    t = cfg.trial
    return TrialSettings(
        method=t.method,
        scene=scene_config(cfg),
        seed=t.seed,
        realism=t.realism,
        perception=t.perception,
        gain=t.gain,
        sim_time_budget_s=t.sim_time_budget_s,
        hold_s=t.hold_s,
        lift_success_m=t.lift_success_m,
        method_config=dict(method_section(cfg, t.method)),
    )


# The trial keys a campaign varies per trial (TrialSpec.params).
TRIAL_PARAMS = ("cube_xy", "seed", "gain", "perception", "realism", "method")


def with_trial(cfg: NaograspConfig, **values: Any) -> NaograspConfig:
    """``cfg`` with some `[trial]` values replaced, validated like the file's own (types, bounds,
    the cube on the table) -- the one path by which a study or a campaign trial changes a trial
    (pydantic's ``model_copy(update=...)`` would skip every check). ConfigError if invalid."""
    try:
        trial = TrialSection.model_validate({**cfg.trial.model_dump(), **values})
    except ValidationError as e:
        raise ConfigError(_format_error(e, prefix="trial.")) from None
    out = cfg.model_copy(update={"trial": trial})
    if "cube_xy" in values and not on_table(scene_config(out), trial.cube_xy):
        raise ConfigError(f"trial.cube_xy: {tuple(trial.cube_xy)} is off the table")
    return out
