"""The virtual-thumb method's configuration (``configs/virtual_thumb.toml``)."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from naograsp.perception.blob import BlobConfig
from naograsp.robot.nao_model import PINCER_GRASP_POINT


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
    # --- blob detector -----------------------------------------------------------------------
    blob: BlobConfig = field(default_factory=BlobConfig)

    def __post_init__(self) -> None:
        # TOML gives lists and a [blob] table: make them the frozen types.
        if isinstance(self.blob, dict):
            object.__setattr__(self, "blob", BlobConfig(**self.blob))
        if self.goal_model not in ("fit", "ray"):
            raise ValueError(f"goal_model must be 'fit' or 'ray', got {self.goal_model!r}")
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
