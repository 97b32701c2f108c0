"""The scales that bound a tuned law's rates (``task_scale``), from Table I's start, the task's time
limit and the robot's joint speed limits; each bound with its reason (stored in the study):

* rate_min = ln(e0/e_inf) / T, T the task's time limit: a law slower than it everywhere cannot
  converge in time; the far-field rate (eq. 5's λ0, eq. 7's λ(∞)) stays above it (a slower far
  field only adds to the time minimised).
* rate_max = 1/dt (dt the 20 Hz control period): ``e_{k+1} = (1 - λ dt) e_k`` is monotone for
  λ dt <= 1 (``control.gains``): the near-goal rates (λ1, λ(0)).
* rate_far_max = min(rate_max, v_max/e0): the far-field rate applied at e0 must not ask for more
  than the joints can give at the start — the head's slowest joint limit for the image error
  (a camera rotation ω moves a normalised image point by (1 + x²) ω >= ω), an upper bound of the
  grasp point's speed for the arm tasks (``hand_speed_limit``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from naograsp.experiment.config import ConfigError, NaograspConfig
from naograsp.experiment.studies import TASKS
from naograsp.robot.interface import CONTROL_PERIOD_S, HEAD_JOINTS, arm_joints
from naograsp.robot.nao_model import ARM, GRIPPER_ORIGIN, PINCER_GRASP_POINT, max_velocities

TUNED_ARM = "R"  # the arm tasks move the right arm (methods/mbt)


@dataclass(frozen=True)
class TaskScale:
    """A task's scales from Table I's start and the robot (module doc): e0, e_inf, the time
    limit T and the rate bounds."""

    task: str
    e0: float
    e_inf: float
    time_limit_s: float
    rate_min: float
    rate_far_max: float
    rate_max: float
    reasons: dict[str, str] = field(default_factory=dict)


def mbt_config(cfg: NaograspConfig) -> Any:
    """The run's ``MbtConfig`` (configs/mbt.toml under the user's [mbt])."""
    from naograsp.methods.mbt.config import MbtConfig

    return MbtConfig.from_dict(cfg.mbt)


def task_table(cfg: NaograspConfig, task: str) -> dict[str, Any]:
    """``[tasks.<task>]`` of the run's mbt config (configs/mbt.toml under the user's [mbt])."""
    attr = {"visibility": "visibility", "pregrasp": "pregrasp", "grasp": "grasp_task"}[task]
    return dataclasses.asdict(getattr(mbt_config(cfg), attr))


def head_speed_limit() -> float:
    """The slower head joint's speed limit (rad/s, the robot interface's published maxima)."""
    v = max_velocities()
    return min(v[j] for j in HEAD_JOINTS)


def arm_levers(point_in_gripper: Sequence[float] = PINCER_GRASP_POINT) -> dict[str, float]:
    """For each joint of the tuned arm, shoulder to wrist: an upper bound of the distance from
    its axis to the grasp point (``point_in_gripper``, in r_gripper; the arm tasks servo it,
    ``methods/mbt/geometry.py``). The distance to an axis is at most that to the joint's origin,
    which is at most (triangle inequality) the sum of the link origins' norms beyond the joint
    (the robot model's joint table) plus the grasp point's distance from the wrist
    (``GRIPPER_ORIGIN`` + ``point_in_gripper``). Norms, not the links' x lengths: a bound of the
    speed for every posture (the elbow's origin has ElbowOffsetY 15 mm, the gripper HandOffsetZ)."""
    origin = {f"{TUNED_ARM}{j[0]}": j[1] for j in ARM}
    tool = math.dist((0.0, 0.0, 0.0), [g + p for g, p in zip(GRIPPER_ORIGIN, point_in_gripper, strict=True)])  # fmt: skip
    chain = arm_joints(TUNED_ARM)
    return {
        j: sum(math.dist((0.0, 0.0, 0.0), origin[k]) for k in chain[i + 1 :]) + tool
        for i, j in enumerate(chain)
    }


def hand_speed_limit(point_in_gripper: Sequence[float] = PINCER_GRASP_POINT) -> float:
    """An upper bound of the grasp point's speed (m/s): every joint of the tuned arm at its speed
    limit, each with its longest lever arm (``arm_levers``)."""
    v = max_velocities()
    return sum(v[j] * r for j, r in arm_levers(point_in_gripper).items())


def task_scale(cfg: NaograspConfig, task: str) -> TaskScale:
    """The bounds' ingredients for ``task`` (``cfg``: a ``compare_gains_config``)."""
    if task not in TASKS:
        raise ConfigError(f"--task: unknown {task!r}; choose from {', '.join(TASKS)}")
    table, mbt = task_table(cfg, task), mbt_config(cfg)
    if task == "visibility":
        e0, e_inf = table["e0"], table["e_inf"]
        limit = mbt.servo.visibility_wait_max_s
        why_t = "servo.visibility_wait_max_s: the run waits no longer for the head"
        v, why_v = head_speed_limit(), "the slower head joint's speed limit (rad/s) / e0"
    else:
        e_inf = table["e_inf_m"]
        # Table I's start: the pre-grasp from the arm start (e0_m), the grasp from the
        # pre-grasp pose, pregrasp_height_m above the grasp pose (configs/paper001.toml).
        e0 = table["e0_m"] if task == "pregrasp" else mbt.grasp.pregrasp_height_m
        limit = mbt.servo.arm_phase_timeout_s
        why_t = "servo.arm_phase_timeout_s: an arm phase not converged by then is unreachable"
        v = hand_speed_limit(mbt.grasp.grasp_point_in_gripper)
        why_v = "the hand's largest speed (m/s) / e0"
    rate_min = math.log(e0 / e_inf) / limit
    rate_max = 1.0 / float(CONTROL_PERIOD_S)
    far = min(rate_max, v / e0)
    reasons = {
        "e0": f"{e0:g}: Table I's initial error of the task (configs/mbt.toml, paper001.toml)",
        "rate_min": f"ln(e0/e_inf)/T = {rate_min:.4g} 1/s, T = {limit:g} s ({why_t})",
        "rate_max": f"1/dt = {rate_max:g} 1/s: the 20 Hz Euler step is monotone for λ dt <= 1",
        "rate_far_max": f"min(1/dt, {why_v}) = {far:.4g} 1/s",
    }
    return TaskScale(task, e0, e_inf, limit, rate_min, far, rate_max, reasons)
