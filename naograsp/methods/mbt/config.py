"""The model-based method's configuration: ``configs/mbt.toml`` ([tasks.*] = Table I + chosen
λ1, a, b; [servo], [tracker], [grasp] = this implementation's choices)."""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from naograsp.control.gains import GAIN_KINDS  # noqa: F401  (re-exported by methods.mbt)
from naograsp.paths import CONFIGS_DIR
from naograsp.perception.edges import TrackerConfig
from naograsp.robot.nao_model import PINCER_GRASP_POINT

DEFAULT_TOML = CONFIGS_DIR / "mbt.toml"

# The start head (yaw, pitch, rad) for a comparison on the default method's sweep region (paper
# 000's; ``experiment.compare_methods``), unless the user's config sets ``servo.start_head_rad``.
# Chosen from the geometry of the region, not from trial outcomes: of the head poses on a
# 0.05 rad grid (yaw -0.15..-0.30, pitch 0.15..0.35), the one from which the most cubes on a
# 10 x 12 grid over the region (78 points) show at least 6 of their 8 corners to the camera
# (86 %; at least 4 corners, what PnP needs: 95 %). Ray-cast visibility, GroundTruth.
COMPARISON_HEAD = (-0.20, 0.25)


@dataclass(frozen=True)
class _TaskGains:
    """The gain fields every ``[tasks.*]`` table has (eq. 4, 5, 7)."""

    lam: float
    lam0: float
    lam1: float
    adaptive_a: float
    adaptive_b: float

    def gain_params(self) -> dict[str, float]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class VisibilityTaskConfig(_TaskGains):
    """``[tasks.visibility]``: norms of the normalised-image-coordinate error."""

    e0: float
    e_inf: float
    e_lim: float


@dataclass(frozen=True)
class ArmTaskConfig(_TaskGains):
    """``[tasks.pregrasp]`` / ``[tasks.grasp]``: translation norm (m) and yaw (deg)."""

    e0_m: float
    e0_deg: float
    e_inf_m: float
    e_inf_deg: float
    e_lim_m: float


@dataclass(frozen=True)
class ServoConfig:
    camera: str = "CameraBottom"
    resolution: str = "320x240"
    saturate: bool = True
    velocity_limit_fraction: float = 1.0
    damping: float = 0.0
    roll_gain: float = 1.2
    roll_damping: float = 0.1
    wait_for_visibility: bool = True
    visibility_wait_max_s: float = 45.0
    confirm_timeout_s: float = 1.0
    max_coast_pregrasp_s: float = 0.25
    max_coast_grasp_s: float = 2.0
    max_coast_hold_s: float = 2.0
    coast_when_lost: bool = True
    coast_in_pregrasp: bool = True
    restart_on_gate: bool = True
    gate_m: float = 0.01
    gate_deg: float = 10.0
    freeze_orientation_in_grasp: bool = True
    arm_phase_timeout_s: float = 25.0
    start_head_rad: tuple[float, ...] = (
        -0.57,
        0.11,
    )  # absolute (yaw, pitch) before the tasks; () = as is
    initial_head_offset_rad: tuple[float, float] = (0.0, 0.0)
    initial_arm_angles: tuple[float, ...] = ()  # right arm (SP, SR, EY, ER, WY) before the tasks


@dataclass(frozen=True)
class TrackerSection:
    click_points: str = "corners"
    click_sigma_px: float = 1.5
    config: tuple[tuple[str, Any], ...] = ()  # TrackerConfig overrides, as (field, value) pairs

    def tracker_config(self) -> TrackerConfig:
        return TrackerConfig(**dict(self.config))


@dataclass(frozen=True)
class GraspConfig:
    grasp_point_in_gripper: tuple[float, float, float] = PINCER_GRASP_POINT
    height_offset_m: float = 0.011
    yaw_rule: str = "level"
    yaw_offset_deg: float = 20.0
    reach_tolerance_m: float = 0.005
    pregrasp_height_m: float = 0.05
    pregrasp_yaw_offset_deg: float = 0.0
    settle_error_m: float = 0.008
    settle_s: float = 2.0
    normal_source: str = "cube"
    close_time_s: float = 1.2
    lift_height_m: float = 0.05
    lift_speed_m_s: float = 0.04
    lift_timeout_s: float = 4.0
    lift_posture_gain: float = 2.0


@dataclass(frozen=True)
class MbtConfig:
    """The method's configuration: ``configs/mbt.toml`` ([tasks.*] = Table I + chosen λ1, a, b;
    [servo], [tracker], [grasp] = this implementation's choices)."""

    visibility: VisibilityTaskConfig
    pregrasp: ArmTaskConfig
    grasp_task: ArmTaskConfig
    servo: ServoConfig = field(default_factory=ServoConfig)
    tracker: TrackerSection = field(default_factory=TrackerSection)
    grasp: GraspConfig = field(default_factory=GraspConfig)

    @classmethod
    def from_toml(cls, path: Path | str = DEFAULT_TOML) -> MbtConfig:
        return cls.from_dict(tomllib.loads(Path(path).read_text()), base=None)

    @classmethod
    def default(cls) -> MbtConfig:
        return cls.from_toml(DEFAULT_TOML)

    @classmethod
    def from_dict(
        cls, data: dict[str, Any], base: dict[str, Any] | None | str = "default"
    ) -> MbtConfig:
        """Build from a dict shaped like ``configs/mbt.toml``.

        By default ``data`` is merged (recursively) over ``configs/mbt.toml``, so a user's
        ``[mbt]`` section only needs the keys it changes; ``base=None`` takes ``data`` as complete.
        Unknown keys raise ValueError."""
        if base == "default":
            base = tomllib.loads(DEFAULT_TOML.read_text())
        d = _merge(base or {}, data)
        known = {"tasks", "servo", "tracker", "grasp"}
        _no_unknown("mbt", d, known)
        tasks = d.get("tasks", {})
        _no_unknown("tasks", tasks, {"visibility", "pregrasp", "grasp"})
        try:
            vis = VisibilityTaskConfig(**tasks["visibility"])
            pre = ArmTaskConfig(**tasks["pregrasp"])
            gr = ArmTaskConfig(**tasks["grasp"])
        except (KeyError, TypeError) as e:
            raise ValueError(f"mbt.tasks: {e}") from None
        servo = _section(ServoConfig, "servo", d.get("servo", {}))
        tr = dict(d.get("tracker", {}))
        tcfg = tr.pop("config", {}) or {}
        valid = {f.name for f in dataclasses.fields(TrackerConfig)}
        _no_unknown("tracker.config", tcfg, valid)
        tracker = _section(TrackerSection, "tracker", tr)
        tracker = dataclasses.replace(tracker, config=tuple(sorted(tcfg.items())))
        grasp = _section(GraspConfig, "grasp", d.get("grasp", {}))
        if grasp.yaw_rule not in ("level", "cube"):
            raise ValueError(
                f"mbt.grasp.yaw_rule must be 'level' or 'cube', got {grasp.yaw_rule!r}"
            )
        if grasp.normal_source not in ("cube", "feet"):
            raise ValueError(
                f"mbt.grasp.normal_source must be 'cube' or 'feet', got {grasp.normal_source!r}"
            )
        return cls(vis, pre, gr, servo=servo, tracker=tracker, grasp=grasp)

    def replace(self, **sections: dict[str, Any]) -> MbtConfig:
        """Copy with some fields of the sections changed: ``cfg.replace(servo={"saturate": False})``."""
        out = self
        for name, changes in sections.items():
            out = dataclasses.replace(
                out, **{name: dataclasses.replace(getattr(out, name), **changes)}
            )
        return out


def _merge(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    out = dict(a)
    for k, v in b.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _no_unknown(where: str, d: dict[str, Any], known: set[str]) -> None:
    extra = set(d) - known
    if extra:
        raise ValueError(f"mbt.{where}: unknown key(s) {sorted(extra)}; known: {sorted(known)}")


def _section(cls, name: str, d: dict[str, Any]):
    fields = {f.name: f for f in dataclasses.fields(cls)}
    _no_unknown(name, d, set(fields))
    kw = {}
    for k, v in d.items():
        kw[k] = tuple(v) if isinstance(v, list) else v
    return cls(**kw)
