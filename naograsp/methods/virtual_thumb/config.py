"""The virtual-thumb method's configuration (``configs/virtual_thumb.toml``), defined once: the
dataclass (names, types, defaults; the reason for each default is in the TOML, which
``tests/test_method_config_defaults.py`` keeps equal to it) and the range each value may be set
to, with why (`CONFIG_SPEC`, from which ``experiment.method_sections`` builds the section's
validation)."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from naograsp.methods.config_spec import (
    CAMERAS,
    DAMPING,
    DURATION,
    FRACTION,
    FRAMES,
    HEAD_LIMITS,
    HEIGHT_M,
    OFFSET_M,
    PX,
    RATE,
    RESOLUTIONS,
    SPEED_M_S,
    TOLERANCE_M,
    UNIT,
    SectionSpec,
)
from naograsp.perception.blob import BlobConfig
from naograsp.robot.nao_model import PINCER_GRASP_POINT

GOAL_MODELS = ("fit", "ray")  # see the package docstring, step 3


@dataclass(frozen=True)
class VirtualThumbConfig:
    """Every gain, threshold and offset of the method; defaults equal configs/virtual_thumb.toml
    (the reasons for each value are given there)."""

    # --- start ---------------------------------------------------------------------------
    head_yaw: float = -0.50
    head_pitch: float = 0.51
    head_speed_fraction: float = 0.15
    settle_s: float = 1.0
    plane_samples: int = 10
    camera: str = "CameraBottom"
    resolution: str = "320x240"
    # --- hand geometry -------------------------------------------------------------------
    grasp_point: tuple[float, float, float] = PINCER_GRASP_POINT
    thumb_frame: str = "RThumb_tip"
    servo_height_m: float = 0.065
    grasp_height_m: float = 0.022
    lift_m: float = 0.05
    footprint_factor: float = 0.65
    goal_model: str = "fit"
    fit_max_rms_px: float = 2.0
    # --- arm controller (weighted damped least squares) ------------------------------------
    height_gain: float = 3.0
    orientation_gain: float = 3.0
    wrist_z_weight: float = 1.0
    wrist_x_weight: float = 0.3
    orientation_length_m: float = 0.05
    damping: float = 0.01
    joint_speed_max: float = 1.5
    joint_limit_margin: float = 0.02
    cart_gain: float = 4.0
    cart_speed_max: float = 0.04
    descend_speed_max: float = 0.02
    lift_speed_max: float = 0.03
    position_tol_m: float = 0.003
    orientation_tol_deg: float = 4.0
    move_timeout_s: float = 6.0
    # --- interaction matrix (exploratory movements) -----------------------------------------
    explore_step_m: float = 0.015
    explore_settle_tol_m: float = 0.0015
    explore_timeout_s: float = 1.5
    # --- servo -----------------------------------------------------------------------------
    servo_gain: float = 1.5
    servo_speed_max: float = 0.04
    converge_px: float = 3.0
    converge_frames: int = 5
    lost_frames: int = 10
    stall_s: float = 4.0
    stall_px: float = 1.0
    limit_frames: int = 40
    # --- grasp -------------------------------------------------------------------------------
    descend_tol_m: float = 0.002
    descend_timeout_s: float = 5.0
    blocked_s: float = 0.5
    blocked_m: float = 0.001
    close_s: float = 1.2
    lift_timeout_s: float = 3.0
    # --- grasp with what a real Nao senses (touch from the encoders, the hand's encoder) -------
    descend_to_touch: bool = True
    touch_probe_m: float = 0.03
    touch_lag_m: float = 0.004
    touch_arm_m: float = 0.01
    touch_backoff_m: float = 0.002
    cube_top_margin_m: float = 0.015
    reservo_at_touch: bool = True
    reservo_lost_frames: int = 4
    reservo_stall_s: float = 1.5
    check_hand: bool = True
    empty_hand_max: float = 0.35
    retries: int = 0
    # --- blob detector -----------------------------------------------------------------------
    blob: BlobConfig = field(default_factory=BlobConfig)

    def __post_init__(self) -> None:
        # TOML gives lists and a [blob] table: make them the frozen types.
        if isinstance(self.blob, dict):
            object.__setattr__(self, "blob", BlobConfig(**self.blob))
        if self.goal_model not in GOAL_MODELS:
            raise ValueError(f"goal_model must be one of {GOAL_MODELS}, got {self.goal_model!r}")
        object.__setattr__(self, "grasp_point", tuple(float(v) for v in self.grasp_point))

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> VirtualThumbConfig:
        return cls(**d)

    @classmethod
    def from_toml(cls, path: Path | str | None = None) -> VirtualThumbConfig:
        """configs/virtual_thumb.toml (or another file of the same shape)."""
        if path is None:
            from naograsp.paths import CONFIGS_DIR

            path = CONFIGS_DIR / "virtual_thumb.toml"
        return cls.from_dict(tomllib.loads(Path(path).read_text()))


# ------------------------------------------------------------------------------------------
# The range of every field, and why (configs/virtual_thumb.toml gives the reason for each default)
# ------------------------------------------------------------------------------------------

VIRTUAL_THUMB_BOUNDS: dict[str, Any] = {
    "head_yaw": {"ge": HEAD_LIMITS["HeadYaw"][0], "le": HEAD_LIMITS["HeadYaw"][1]},
    "head_pitch": {"ge": HEAD_LIMITS["HeadPitch"][0], "le": HEAD_LIMITS["HeadPitch"][1]},
    "head_speed_fraction": FRACTION,  # ALMotion setAngles speed fraction
    "settle_s": {"ge": 0.0, "le": 60.0},
    "plane_samples": {"ge": 1, "le": 1200},  # readings of the settling, 20 Hz
    "camera": CAMERAS,
    "resolution": RESOLUTIONS,
    "grasp_point": OFFSET_M,
    "thumb_frame": ("RThumb_tip",),  # the right hand is the grasping hand
    "servo_height_m": HEIGHT_M,
    "grasp_height_m": {"ge": 0.0, "le": 0.2},
    "lift_m": HEIGHT_M,
    "footprint_factor": UNIT,  # x cube size: 0.5 face-on ... 0.707 corner-on
    "goal_model": GOAL_MODELS,
    "fit_max_rms_px": PX,
    "height_gain": RATE,
    "orientation_gain": RATE,
    "wrist_z_weight": {"ge": 0.0, "le": 100.0},
    "wrist_x_weight": {"ge": 0.0, "le": 100.0},
    "orientation_length_m": {"gt": 0.0, "le": 1.0},
    "damping": DAMPING,
    "joint_speed_max": {"gt": 0.0, "le": 8.27},  # rad/s: Nao's fastest arm joint (nao-facts)
    "joint_limit_margin": {"ge": 0.0, "le": 0.5},
    "cart_gain": RATE,
    "cart_speed_max": SPEED_M_S,
    "descend_speed_max": SPEED_M_S,
    "lift_speed_max": SPEED_M_S,
    "position_tol_m": TOLERANCE_M,
    "orientation_tol_deg": {"gt": 0.0, "le": 45.0},
    "move_timeout_s": DURATION,
    "explore_step_m": {"gt": 0.0, "le": 0.1},
    "explore_settle_tol_m": TOLERANCE_M,
    "explore_timeout_s": DURATION,
    "servo_gain": RATE,  # lambda of v_h = -lambda L^+ e
    "servo_speed_max": SPEED_M_S,
    "converge_px": PX,
    "converge_frames": FRAMES,
    "lost_frames": FRAMES,
    "stall_s": DURATION,
    "stall_px": {"ge": 0.0, "le": 100.0},
    "limit_frames": FRAMES,
    "descend_tol_m": TOLERANCE_M,
    "descend_timeout_s": DURATION,
    "blocked_s": DURATION,
    "blocked_m": {"ge": 0.0, "le": 0.05},
    "close_s": DURATION,
    "lift_timeout_s": DURATION,
    "touch_probe_m": {"ge": 0.0, "le": 0.1},  # m; below the plane by at most a hand's height
    "touch_lag_m": TOLERANCE_M,
    "touch_arm_m": {"ge": 0.0, "le": 0.1},
    "touch_backoff_m": {"ge": 0.0, "le": 0.05},
    "cube_top_margin_m": TOLERANCE_M,
    "empty_hand_max": UNIT,  # RHand: 0 closed ... 1 open
    "reservo_lost_frames": FRAMES,
    "reservo_stall_s": DURATION,
    "retries": {"ge": 0, "le": 5},  # each one a servo and a descent more: 5 is past any use
}

BLOB_BOUNDS: dict[str, Any] = {  # OpenCV HSV: H 0..179, S and V 0..255
    "hue_min": {"ge": 0, "le": 179},
    "hue_max": {"ge": 0, "le": 179},
    "sat_min": {"ge": 0, "le": 255},
    "val_min": {"ge": 0, "le": 255},
    "open_px": {"ge": 0, "le": 31},  # morphology kernels; <= 1 switches the step off
    "close_px": {"ge": 0, "le": 31},
    "min_area_px": {"ge": 1, "le": 1280 * 960},
    "merge_gap_px": {"ge": 0, "le": 1280},
    "merge_min_area_px": {"ge": 0, "le": 1280 * 960},
}


CONFIG_SPEC = SectionSpec(
    "VirtualThumb",
    VirtualThumbConfig,
    VIRTUAL_THUMB_BOUNDS,
    nested={
        "blob": SectionSpec(
            "Blob",
            BlobConfig,
            BLOB_BOUNDS,
            checks=(("hue_min", "hue_max", "the hue band of the cube's blue"),),
        )
    },
    checks=(("grasp_height_m", "servo_height_m", "the hand descends from the servo height"),),
)
