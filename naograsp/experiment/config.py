"""Configuration: TOML files validated on load (pydantic), turned into plain TrialSettings.

An unknown key, a wrong type or an out-of-range value is a `ConfigError` naming the field, raised
before any trial runs.
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError
from pydantic_core import PydanticCustomError

from naograsp.experiment.trial import TrialSettings
from naograsp.sim.scene import CubeConfig, SceneConfig, TableConfig, on_table


class ConfigError(ValueError):
    """A bad configuration or command-line value; the message is one line naming the field."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class SceneSection(_Strict):
    table_height: float = Field(TableConfig.height, ge=0.155, le=0.25)  # above the knees
    table_tilt_deg: tuple[float, float] = (0.0, 0.0)
    cube_size: float = Field(CubeConfig.size, ge=0.015, le=0.045)  # must fit the open hand
    cube_mass: float = Field(CubeConfig.mass, gt=0.0, le=0.3)  # Nao carries up to 300 g
    cube_friction: float = Field(CubeConfig.friction, gt=0.0, le=3.0)


def _method_name(name: str) -> str:
    """A method the registry can find (naograsp.methods.registry): an entry-point name of the
    `naograsp.methods` group (the built-ins among them) or module:Class."""
    from naograsp.methods.registry import MethodError, resolve

    try:
        resolve(name)
    except MethodError as e:
        raise PydanticCustomError("method", str(e)) from None
    return name


MethodName = Annotated[str, AfterValidator(_method_name)]


class TrialSection(_Strict):
    method: MethodName = "virtual-thumb"
    cube_xy: tuple[float, float] = (0.0, -0.10)
    cube_yaw_deg: float = 0.0
    seed: int = Field(0, ge=0)
    realism: Literal["ideal", "paper"] = "ideal"
    perception: Literal["vision", "oracle"] = "vision"
    gain: Literal["exponential", "switching", "adaptive"] = "exponential"
    sim_time_budget_s: float = Field(90.0, gt=0.0, le=600.0)
    hold_s: float = Field(2.0, ge=0.0, le=10.0)
    lift_success_m: float = Field(0.03, gt=0.0, le=0.05)


class CampaignSection(_Strict):
    positions: int = Field(50, ge=1, le=10000)
    repeats: int = Field(1, ge=1, le=1000)
    # Polygon of cube positions (F_n, m). None: the part of the table the bottom camera sees
    # with the method's head pose, cut to the arm's reach (naograsp.experiment.workspace).
    region: list[tuple[float, float]] | None = None


class NaograspConfig(_Strict):
    scene: SceneSection = SceneSection()
    trial: TrialSection = TrialSection()
    campaign: CampaignSection = CampaignSection()
    virtual_thumb: dict[str, Any] = {}
    mbt: dict[str, Any] = {}
    # [methods.<name>]: a plugin method's section, <name> as given to --method; validated by the
    # plugin's own config model (naograsp.methods.registry).
    methods: dict[str, dict[str, Any]] = {}


def _format_error(e: ValidationError) -> str:
    err = e.errors()[0]
    loc = ".".join(str(p) for p in err["loc"])
    return f"{loc}: {err['msg']}"


def load_config(
    path: Path | None, overrides: dict[str, dict[str, Any]] | None = None
) -> NaograspConfig:
    """Read and validate a TOML config (None: defaults), then apply command-line overrides."""
    data: dict[str, Any] = {}
    if path is not None:
        try:
            data = tomllib.loads(Path(path).read_text())
        except FileNotFoundError:
            raise ConfigError(f"config file not found: {path}") from None
        except (tomllib.TOMLDecodeError, UnicodeDecodeError, IsADirectoryError) as e:
            raise ConfigError(f"config file {path} is not valid TOML: {e}") from None
    for section, values in (overrides or {}).items():
        data.setdefault(section, {})
        data[section].update({k: v for k, v in values.items() if v is not None})
    try:
        cfg = NaograspConfig.model_validate(data)
    except ValidationError as e:
        raise ConfigError(_format_error(e)) from None
    validate_semantics(cfg)
    return cfg


def validate_semantics(cfg: NaograspConfig) -> None:
    scene = scene_config(cfg)
    if not on_table(scene, cfg.trial.cube_xy):
        x0, x1, y0, y1 = scene.table.extent
        raise ConfigError(
            f"trial.cube_xy: {tuple(cfg.trial.cube_xy)} is off the table "
            f"(x {x0:.2f}..{x1:.2f}, y {y0:.2f}..{y1:.2f} m, minus half the cube)"
        )
    _validate_method_section("virtual_thumb", cfg.virtual_thumb)
    _validate_method_section("mbt", cfg.mbt)
    validate_plugin_sections(cfg)


def validate_plugin_sections(cfg: NaograspConfig) -> None:
    """Every `[methods.<name>]` section, and the trial's method, by the method's own model."""
    from naograsp.methods.registry import BUILTIN_SECTIONS, MethodError, validate

    for name in cfg.methods:
        if name in BUILTIN_SECTIONS:
            raise ConfigError(
                f"methods.{name}: the built-in method {name!r} is configured in "
                f"[{BUILTIN_SECTIONS[name]}], not [methods.{name}]"
            )
    for name in dict.fromkeys([*cfg.methods, cfg.trial.method]):
        if name not in BUILTIN_SECTIONS:
            try:
                section = cfg.methods.get(name, {})
                settings = TrialSettings(method=name, gain=cfg.trial.gain, method_config=section)
                validate(name, section, settings)
            except MethodError as e:
                raise ConfigError(str(e)) from None


def method_section(cfg: NaograspConfig, method: str) -> dict[str, Any]:
    """The config section of `method`: [virtual_thumb], [mbt] or [methods.<method>]."""
    if method == "virtual-thumb":
        return dict(cfg.virtual_thumb)
    if method == "mbt":
        return dict(cfg.mbt)
    return dict(cfg.methods.get(method, {}))


def _validate_method_section(name: str, section: dict[str, Any]) -> None:
    if not section:
        return
    try:
        if name == "virtual_thumb":
            import dataclasses

            from naograsp.methods.virtual_thumb import VirtualThumbConfig

            vt = VirtualThumbConfig(**section)
            for f in dataclasses.fields(vt):
                v = getattr(vt, f.name)
                if f.name.endswith("gain") and not (isinstance(v, int | float) and v > 0):
                    raise ValueError(f"{f.name} must be a gain > 0, got {v!r}")
        else:
            import dataclasses

            from naograsp.control.gains import gain_from_task_config
            from naograsp.methods.mbt import MbtConfig

            merged = MbtConfig.from_dict(section)  # build every task's three gain laws once
            for task, attr in (
                ("visibility", "visibility"),
                ("pregrasp", "pregrasp"),
                ("grasp", "grasp_task"),
            ):
                table = dataclasses.asdict(getattr(merged, attr))
                for key, v in table.items():
                    positive = key.startswith("lam") or key.startswith("e_")
                    if (positive or key.startswith("adaptive_")) and isinstance(v, int | float):
                        if v < 0 or (positive and v == 0):
                            bound = "> 0" if positive else ">= 0"
                            raise ValueError(f"tasks.{task}.{key} must be {bound}, got {v}")
                for kind in ("exponential", "switching", "adaptive"):
                    try:
                        gain_from_task_config(kind, table)
                    except ValueError as e:
                        raise ValueError(f"tasks.{task}: {e}") from None
    except (TypeError, ValueError, KeyError) as e:
        raise ConfigError(f"{name}: {str(e).splitlines()[0]}") from None


def scene_config(cfg: NaograspConfig) -> SceneConfig:
    s = cfg.scene
    return SceneConfig(
        table=TableConfig(height=s.table_height, tilt_deg=tuple(s.table_tilt_deg)),
        cube=CubeConfig(size=s.cube_size, mass=s.cube_mass, friction=s.cube_friction),
        cube_xy=tuple(cfg.trial.cube_xy),
    )


def trial_settings(cfg: NaograspConfig) -> TrialSettings:
    t, s = cfg.trial, cfg.scene
    method_cfg = method_section(cfg, t.method)
    return TrialSettings(
        method=t.method,
        cube_xy=tuple(t.cube_xy),
        cube_yaw=float(t.cube_yaw_deg) * 3.141592653589793 / 180.0,
        seed=t.seed,
        realism=t.realism,
        perception=t.perception,
        gain=t.gain,
        table_height=s.table_height,
        table_tilt_deg=tuple(s.table_tilt_deg),
        cube=scene_config(cfg).cube,
        sim_time_budget_s=t.sim_time_budget_s,
        hold_s=t.hold_s,
        lift_success_m=t.lift_success_m,
        method_config=dict(method_cfg),
    )


def method_head_pose(cfg: NaograspConfig) -> tuple[float, float] | None:
    """The head pose the method looks from while it finds the cube (None: the start posture)."""
    if cfg.trial.method == "virtual-thumb":
        from naograsp.methods.virtual_thumb import VirtualThumbConfig

        c = VirtualThumbConfig(**cfg.virtual_thumb)
        return (c.head_yaw, c.head_pitch)
    return None


def campaign_region(cfg: NaograspConfig):
    import numpy as np

    from naograsp.experiment.workspace import sweep_region

    if cfg.campaign.region is not None:
        return np.asarray(cfg.campaign.region, dtype=float)
    scene = scene_config(cfg)
    return sweep_region(
        scene.table.extent, scene.table.height, scene.cube.size, method_head_pose(cfg)
    )


def config_hash(cfg: NaograspConfig) -> str:
    """Hash of everything but the per-trial fields (position, seed)."""
    d = cfg.model_dump(mode="json")
    d["trial"] = {k: v for k, v in d["trial"].items() if k not in ("cube_xy", "seed")}
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:12]
