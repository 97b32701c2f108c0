"""Typed, bounded models of a config's ``[virtual_thumb]`` and ``[mbt]`` sections.

The field names, types and defaults come from the methods' own dataclasses (``VirtualThumbConfig``
and its ``BlobConfig``; mbt's task, servo, tracker and grasp configs and the edge tracker's
``TrackerConfig``): one source, never copied. This module adds what a dataclass does not say —
the range each value must lie in, and why — and builds pydantic models from the two, so that a
bad value is a one-line error naming its key before any trial runs (instead of a ``TypeError``
from a constructor, or a trial that quietly becomes ``sim_error``).

Numbers must be finite and of the field's type (``true`` or ``"fast"`` is not a number, ``1.5`` is
not an integer); strings that name a choice are checked against the choices. A field without an
entry in the bound tables is only type-checked, and ``tests/test_config_validation.py`` fails
until it gets one.
"""

from __future__ import annotations

import dataclasses
import typing
from typing import Any

from pydantic import BaseModel, Field, create_model

from naograsp.methods.config_model import Section as _Section
from naograsp.methods.config_model import dataclass_model as _model
from naograsp.robot import interface
from naograsp.robot.nao_model import HEAD

# ------------------------------------------------------------------------------------------
# Shared ranges (units as in the configs: m, rad unless _deg, s, px of the image)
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


# ------------------------------------------------------------------------------------------
# [virtual_thumb] (configs/virtual_thumb.toml gives the reason for every default)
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
    "goal_model": ("fit", "ray"),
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

# ------------------------------------------------------------------------------------------
# [mbt] (configs/mbt.toml)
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
    "backend": ("numba", "numpy"),  # the compiled kernels or the numpy reference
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


# ------------------------------------------------------------------------------------------
# Models from dataclasses + bounds
# ------------------------------------------------------------------------------------------


def unbounded_fields() -> list[str]:
    """Numeric fields of the method configs without a range (the tests require none)."""
    out = []
    for prefix, dc, bounds in _TABLES():
        hints = typing.get_type_hints(dc)
        for f in dataclasses.fields(dc):
            tp = hints[f.name]
            numeric = any(
                t in (int, float) for t in (tp, *typing.get_args(tp)) if isinstance(t, type)
            )
            if numeric and f.name not in bounds and tp is not bool:
                out.append(f"{prefix}.{f.name}")
    return out


def _TABLES():  # noqa: N802 - imported lazily: the method modules import half the package
    from naograsp.methods import mbt
    from naograsp.methods.virtual_thumb import VirtualThumbConfig
    from naograsp.perception.blob import BlobConfig
    from naograsp.perception.edges import TrackerConfig

    return (
        ("virtual_thumb", VirtualThumbConfig, VIRTUAL_THUMB_BOUNDS),
        ("virtual_thumb.blob", BlobConfig, BLOB_BOUNDS),
        ("mbt.tasks.visibility", mbt.VisibilityTaskConfig, VISIBILITY_TASK_BOUNDS),
        ("mbt.tasks.pregrasp", mbt.ArmTaskConfig, ARM_TASK_BOUNDS),
        ("mbt.servo", mbt.ServoConfig, SERVO_BOUNDS),
        ("mbt.tracker", mbt.TrackerSection, TRACKER_SECTION_BOUNDS | {"config": None}),
        ("mbt.tracker.config", TrackerConfig, EDGE_TRACKER_BOUNDS),
        ("mbt.grasp", mbt.GraspConfig, GRASP_BOUNDS),
    )


_MODELS: dict[str, type[BaseModel]] = {}


def virtual_thumb_model() -> type[BaseModel]:
    """``[virtual_thumb]``: defaults = ``VirtualThumbConfig``'s."""
    if "virtual_thumb" not in _MODELS:
        from naograsp.methods.virtual_thumb import VirtualThumbConfig
        from naograsp.perception.blob import BlobConfig

        blob = _model(
            "Blob",
            BlobConfig,
            BLOB_BOUNDS,
            checks=(("hue_min", "hue_max", "the hue band of the cube's blue"),),
        )
        _MODELS["virtual_thumb"] = _model(
            "VirtualThumb",
            VirtualThumbConfig,
            VIRTUAL_THUMB_BOUNDS,
            nested={"blob": blob},
            checks=(
                ("grasp_height_m", "servo_height_m", "the hand descends from the servo height"),
            ),
        )
    return _MODELS["virtual_thumb"]


def mbt_model() -> type[BaseModel]:
    """``[mbt]`` merged over ``configs/mbt.toml`` (the task tables have no defaults of their own)."""
    if "mbt" not in _MODELS:
        from naograsp.methods import mbt
        from naograsp.perception.edges import TrackerConfig

        edge = _model(
            "TrackerConfig",
            TrackerConfig,
            EDGE_TRACKER_BOUNDS,
            checks=(
                ("face_angle_appear_deg", "face_angle_disappear_deg", "the visibility hysteresis"),
            ),
        )
        tracker = _model(
            "Tracker", mbt.TrackerSection, TRACKER_SECTION_BOUNDS, nested={"config": edge}
        )
        servo = _model("Servo", mbt.ServoConfig, SERVO_BOUNDS)
        grasp = _model("GraspSection", mbt.GraspConfig, GRASP_BOUNDS)
        tasks = create_model(
            "Tasks",
            __base__=_Section,
            visibility=(
                _model("Visibility", mbt.VisibilityTaskConfig, VISIBILITY_TASK_BOUNDS),
                ...,
            ),
            pregrasp=(_model("Pregrasp", mbt.ArmTaskConfig, ARM_TASK_BOUNDS), ...),
            grasp=(_model("Grasp", mbt.ArmTaskConfig, ARM_TASK_BOUNDS), ...),
        )
        _MODELS["mbt"] = create_model(
            "Mbt",
            __base__=_Section,
            tasks=(tasks, ...),
            servo=(servo, Field(default_factory=servo)),
            tracker=(tracker, Field(default_factory=tracker)),
            grasp=(grasp, Field(default_factory=grasp)),
        )
    return _MODELS["mbt"]
