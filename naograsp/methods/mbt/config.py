"""The model-based method's configuration: ``configs/mbt.toml`` ([tasks.*] = Table I + chosen
λ1, a, b; [servo], [tracker], [grasp] = this implementation's choices), defined once: the
dataclasses (names, types, defaults; ``tests/test_method_config_defaults.py`` keeps them equal to
the TOML, which gives the reason for each default), the range each value may be set to, with why
(`CONFIG_SPEC`, from which ``experiment.method_sections`` builds the section's validation), and
the gain law a ``[tasks.*]`` table defines (`gain_from_task_config`)."""

from __future__ import annotations

import copy
import dataclasses
import tomllib
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

from naograsp.control.gains import (
    GAIN_KINDS,
    AdaptiveGain,
    ExponentialGain,
    GainLaw,
    SwitchingGain,
)
from naograsp.methods.config_spec import (
    ANGLE_DEG,
    CAMERAS,
    DAMPING,
    DURATION,
    FRACTION,
    HEAD_LIMITS,
    HEIGHT_M,
    OFFSET_M,
    PX,
    RATE,
    RATE0,
    RESOLUTIONS,
    SPEED_M_S,
    UNIT,
    SectionSpec,
)
from naograsp.paths import CONFIGS_DIR
from naograsp.perception.edges import TrackerConfig
from naograsp.robot.nao_model import PINCER_GRASP_POINT

DEFAULT_TOML = CONFIGS_DIR / "mbt.toml"


def read_toml(path: Path | str) -> dict[str, Any]:
    """The TOML file at ``path`` as a fresh dict (the caller may change it). A text parsed before
    is not parsed again: every trial builds its config from ``configs/mbt.toml`` (~3 ms)."""
    return copy.deepcopy(_parsed(Path(path).read_text()))


@lru_cache(maxsize=16)
def _parsed(text: str) -> dict[str, Any]:
    return tomllib.loads(text)


INIT_MODES = ("clicks", "auto")  # the tracker's initial pose: the user's clicks, or automatic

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
    init: str = "clicks"  # "clicks": the user's (ctx.click_model_points); "auto": auto_init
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
        return cls.from_dict(read_toml(path), base=None)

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
            base = read_toml(DEFAULT_TOML)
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
        if tracker.init not in INIT_MODES:
            raise ValueError(
                f"mbt.tracker.init must be one of {', '.join(INIT_MODES)}, got {tracker.init!r}"
            )
        grasp = _section(GraspConfig, "grasp", d.get("grasp", {}))
        for key in ("yaw_rule", "normal_source"):  # the choices: GRASP_BOUNDS
            value, choices = getattr(grasp, key), GRASP_BOUNDS[key]
            if value not in choices:
                raise ValueError(f"mbt.grasp.{key} must be one of {choices}, got {value!r}")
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


def gain_from_task_config(kind: str, task: dict[str, Any]) -> GainLaw:
    """Gain law of one ``[tasks.<name>]`` table of ``configs/mbt.toml``.

    Reads ``lam`` (eq. 4), ``lam0``/``lam1`` and the switching threshold (eq. 5), and
    ``lam0``/``adaptive_a``/``adaptive_b`` (eq. 7). The threshold key is ``e_lim`` for the
    visibility task and ``e_lim_m`` (translation norm, metres) for the arm tasks.
    """
    if kind == "exponential":
        return ExponentialGain(lam=task["lam"])
    if kind == "switching":
        e_lim = task["e_lim"] if "e_lim" in task else task["e_lim_m"]
        return SwitchingGain(lam0=task["lam0"], lam1=task["lam1"], e_lim=e_lim)
    if kind == "adaptive":
        return AdaptiveGain(lam0=task["lam0"], a=task["adaptive_a"], b=task["adaptive_b"])
    raise ValueError(f"unknown gain kind {kind!r}; expected one of {sorted(GAIN_KINDS)}")


def check_section(section: dict[str, Any]) -> None:
    """What the field ranges cannot say: the section (merged over ``configs/mbt.toml``) builds,
    and every task's three gain laws are constructible (ValueError naming the task)."""
    merged = MbtConfig.from_dict(section)
    for task, attr in (
        ("visibility", "visibility"),
        ("pregrasp", "pregrasp"),
        ("grasp", "grasp_task"),
    ):
        table = dataclasses.asdict(getattr(merged, attr))
        for kind in GAIN_KINDS:
            try:
                gain_from_task_config(kind, table)
            except ValueError as e:
                raise ValueError(f"tasks.{task}: {e}") from None


# ------------------------------------------------------------------------------------------
# The range of every field, and why (configs/mbt.toml gives the reason for each default)
# ------------------------------------------------------------------------------------------

_GAINS = {  # eq. 4, 5, 7 (1/s; adaptive_b in 1/(error unit))
    "lam": RATE,
    "lam0": RATE,
    "lam1": RATE,
    "adaptive_a": RATE0,  # lam(0) = lam0 + a <= 2 x 20 1/s: the Euler step stays stable
    "adaptive_b": {"ge": 0.0, "le": 1e5},
}
VISIBILITY_TASK_BOUNDS: dict[str, Any] = {
    **_GAINS,
    # norms of normalised image coordinates: the 61 deg x 48 deg view spans |x| <= 0.59
    "e0": {"gt": 0.0, "le": 2.0},
    "e_inf": {"gt": 0.0, "le": 2.0},
    "e_lim": {"gt": 0.0, "le": 2.0},
}
ARM_TASK_BOUNDS: dict[str, Any] = {
    **_GAINS,
    "e0_m": {"gt": 0.0, "le": 1.0},
    "e0_deg": ANGLE_DEG,
    "e_inf_m": {"gt": 0.0, "le": 0.1},
    "e_inf_deg": ANGLE_DEG,
    "e_lim_m": {"gt": 0.0, "le": 1.0},
}
SERVO_BOUNDS: dict[str, Any] = {
    "camera": CAMERAS,
    "resolution": RESOLUTIONS,
    "velocity_limit_fraction": FRACTION,
    "damping": DAMPING,
    "roll_gain": RATE0,
    "roll_damping": DAMPING,
    "visibility_wait_max_s": {"ge": 0.0, "le": 600.0},
    "confirm_timeout_s": {"gt": 0.0, "le": 600.0},
    "max_coast_pregrasp_s": {"ge": 0.0, "le": 600.0},
    "max_coast_grasp_s": {"ge": 0.0, "le": 600.0},
    "max_coast_hold_s": {"ge": 0.0, "le": 600.0},
    "gate_m": {"gt": 0.0, "le": 1.0},
    "gate_deg": ANGLE_DEG,
    "arm_phase_timeout_s": DURATION,
    "initial_head_offset_rad": {"ge": -1.0, "le": 1.0},  # beyond 1 rad the cube leaves the view
    # absolute head angles: within the wider (yaw) of the two head joints' limits, each element
    "start_head_rad": {"ge": HEAD_LIMITS["HeadYaw"][0], "le": HEAD_LIMITS["HeadYaw"][1]},
    # right-arm angles: within the widest of the arm joints' limits (docs/nao-facts.md, ±2.0857);
    # SimNao clips each joint to its own limits
    "initial_arm_angles": {"ge": -2.0857, "le": 2.0857},
}
TRACKER_SECTION_BOUNDS: dict[str, Any] = {  # the stand-in for the paper's initialisation click
    "init": INIT_MODES,  # the user's clicks, or the automatic initial pose (perception.auto_init)
    "click_points": ("corners", "top"),
    "click_sigma_px": {"ge": 0.0, "le": 20.0},  # a user's click error, in 320x240 pixels
}
GRASP_BOUNDS: dict[str, Any] = {
    "grasp_point_in_gripper": OFFSET_M,
    "height_offset_m": {"ge": -0.05, "le": 0.05},
    "yaw_rule": ("level", "cube"),
    "yaw_offset_deg": {"ge": -180.0, "le": 180.0},
    "reach_tolerance_m": {"ge": 0.0, "le": 0.05},
    "pregrasp_height_m": HEIGHT_M,
    "pregrasp_yaw_offset_deg": {"ge": -180.0, "le": 180.0},
    "settle_error_m": {"ge": 0.0, "le": 0.05},
    "settle_s": {"ge": 0.0, "le": 600.0},
    "normal_source": ("cube", "feet"),
    "close_time_s": DURATION,
    "lift_height_m": HEIGHT_M,
    "lift_speed_m_s": SPEED_M_S,
    "lift_timeout_s": DURATION,
    "lift_posture_gain": RATE0,
}
EDGE_TRACKER_BOUNDS: dict[str, Any] = {  # perception.edges.TrackerConfig, 320x240 images
    "sample_step": {"ge": 1.0, "le": 100.0},
    "search_range": {"ge": 1, "le": 100},
    "end_margin": {"ge": 0.0, "le": 100.0},
    "image_margin": {"ge": 0.0, "le": 100.0},
    "min_gradient": {"ge": 0.0, "le": 1e4},
    "contrast_ratio": {"gt": 0.0, "le": 100.0},
    "n_candidates": {"ge": 1, "le": 20},
    "sobel_ksize": (1, 3, 5, 7),  # the apertures cv2.Sobel accepts
    "face_angle_appear_deg": {"gt": 0.0, "le": 90.0},
    "face_angle_disappear_deg": {"gt": 0.0, "le": 90.0},
    "thin_face_px": {"ge": 0.0, "le": 100.0},
    "silhouette_lookahead_deg": {"ge": 0.0, "le": 90.0},
    "near_z": {"gt": 0.0, "le": 1.0},
    "max_iterations": {"ge": 1, "le": 1000},
    "gain": {"gt": 0.0, "le": 2.0},  # Gauss-Newton step fraction
    "convergence_eps": {"gt": 0.0, "le": 1.0},
    "min_sigma_px": {"gt": 0.0, "le": 100.0},
    "me_passes": {"ge": 1, "le": 20},
    "good_weight": UNIT,
    "min_good_fraction": UNIT,
    "min_good_sites": {"ge": 1, "le": 10000},
    "max_residual_px": PX,
    "max_jump_m": {"gt": 0.0, "le": 1.0},
    "max_jump_deg": ANGLE_DEG,
    "history": {"ge": 1, "le": 1000},
    "reinit_search_scale": {"ge": 1.0, "le": 10.0},
    "reinit_passes": {"ge": 1, "le": 20},
    "reinit_min_good_fraction": UNIT,
    "max_reinit_candidates": {"ge": 1, "le": 100},
    "max_extrapolation_frames": {"ge": 0, "le": 1000},
    "min_candidate_separation": {"ge": 0.0, "le": 180.0},
}


CONFIG_SPEC = SectionSpec(
    "Mbt",
    None,
    nested={
        "tasks": SectionSpec(
            "Tasks",
            None,
            nested={
                "visibility": SectionSpec(
                    "Visibility", VisibilityTaskConfig, VISIBILITY_TASK_BOUNDS, required=True
                ),
                "pregrasp": SectionSpec("Pregrasp", ArmTaskConfig, ARM_TASK_BOUNDS, required=True),
                "grasp": SectionSpec("Grasp", ArmTaskConfig, ARM_TASK_BOUNDS, required=True),
            },
            required=True,
        ),
        "servo": SectionSpec("Servo", ServoConfig, SERVO_BOUNDS),
        "tracker": SectionSpec(
            "Tracker",
            TrackerSection,
            TRACKER_SECTION_BOUNDS,
            nested={
                "config": SectionSpec(
                    "TrackerConfig",
                    TrackerConfig,
                    EDGE_TRACKER_BOUNDS,
                    checks=(
                        (
                            "face_angle_appear_deg",
                            "face_angle_disappear_deg",
                            "the visibility hysteresis",
                        ),
                    ),
                )
            },
        ),
        "grasp": SectionSpec("GraspSection", GraspConfig, GRASP_BOUNDS),
    },
    defaults=lambda: read_toml(DEFAULT_TOML),
    validate=check_section,
)
