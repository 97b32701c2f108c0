"""Gain laws (eqs. 4, 5, 7), visual features (eqs. 9, 10; paper 000's constant-L feature), tasks
and the control law (eq. 3; paper 000's ``v = -λ L̂⁺ e``), joint limits and the one joint-velocity
solver both methods' arms use.

Pure numpy/pinocchio; no simulator import.
"""

from naograsp.control.convergence import convergence_time
from naograsp.control.features import (
    XYZ_YAW,
    ConstantInteractionFeature,
    PointFeature,
    PoseFeature,
    rotation_block,
)
from naograsp.control.gains import (
    AdaptiveGain,
    ExponentialGain,
    GainLaw,
    SwitchingGain,
    continuous_convergence_time,
    discrete_convergence_time,
    make_gain,
    regulated_error_rate,
    switching_time_ratio,
)
from naograsp.control.law import (
    clip_joint_velocities,
    clip_norm,
    constant_matrix_velocity,
    joint_velocities,
)
from naograsp.control.limits import JointLimits
from naograsp.control.solve import JointCommand, solve_joint_velocities
from naograsp.control.task import Task, TaskRows, level_axis_task

__all__ = [
    "XYZ_YAW",
    "AdaptiveGain",
    "ConstantInteractionFeature",
    "ExponentialGain",
    "GainLaw",
    "JointCommand",
    "JointLimits",
    "PointFeature",
    "PoseFeature",
    "SwitchingGain",
    "Task",
    "TaskRows",
    "clip_joint_velocities",
    "clip_norm",
    "constant_matrix_velocity",
    "continuous_convergence_time",
    "convergence_time",
    "discrete_convergence_time",
    "joint_velocities",
    "level_axis_task",
    "make_gain",
    "regulated_error_rate",
    "rotation_block",
    "solve_joint_velocities",
    "switching_time_ratio",
]
