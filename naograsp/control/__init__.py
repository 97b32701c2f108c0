"""Gain laws (eqs. 4, 5, 7), visual features (eqs. 9, 10), tasks and the control law (eq. 3).

Pure numpy/pinocchio; no simulator import.
"""

from naograsp.control.convergence import convergence_time
from naograsp.control.features import XYZ_YAW, PointFeature, PoseFeature, rotation_block
from naograsp.control.gains import (
    CONTROL_DT,
    AdaptiveGain,
    ExponentialGain,
    GainLaw,
    SwitchingGain,
    continuous_convergence_time,
    discrete_convergence_time,
    gain_from_task_config,
    make_gain,
    regulated_error_rate,
    switching_time_ratio,
)
from naograsp.control.law import clip_joint_velocities, joint_velocities
from naograsp.control.task import Task

__all__ = [
    "CONTROL_DT",
    "XYZ_YAW",
    "AdaptiveGain",
    "ExponentialGain",
    "GainLaw",
    "PointFeature",
    "PoseFeature",
    "SwitchingGain",
    "Task",
    "clip_joint_velocities",
    "continuous_convergence_time",
    "convergence_time",
    "discrete_convergence_time",
    "gain_from_task_config",
    "joint_velocities",
    "make_gain",
    "regulated_error_rate",
    "rotation_block",
    "switching_time_ratio",
]
