"""One run of the virtual-thumb method (one trial): what the run derives once (`RunSetup`), the
state its parts share (`RunState`: written by the perception, the moves, the servo and the
phases, ``perception.py``, ``moves.py``, ``servo.py``, ``phases.py``, ``grasp.py``; read by the
run, ``run.py``), and the declared failure that ends a run (`Outcome`). Every shared field of a
run is declared here; a part's own caches are its own."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from naograsp.control.features import ConstantInteractionFeature
from naograsp.control.limits import JointLimits
from naograsp.kinematics.model import NaoKinematics
from naograsp.methods.virtual_thumb.arm import ARM, arm_limits
from naograsp.methods.virtual_thumb.config import VirtualThumbConfig
from naograsp.perception.camera import CameraIntrinsics
from naograsp.perception.table_plane import TablePlane
from naograsp.robot.interface import NaoRobot

# The wall-clock cost recorded per control step (``<key>_step_median_wall_s`` in the record).
TIMING_KEYS = ("image", "perception", "goal", "control", "physics")


class Outcome(Exception):
    """A declared failure (``unreachable``, ``lost_target``, ``timeout``, ``missed``): it ends
    the run, its reason goes to the record."""

    def __init__(self, outcome: str, reason: str) -> None:
        super().__init__(reason)
        self.outcome = outcome
        self.reason = reason


@dataclass(frozen=True)
class RunSetup:
    """What one run derives once from the config, the robot and the kinematics (read only)."""

    cfg: VirtualThumbConfig
    K: CameraIntrinsics  # the camera's intrinsics at the configured resolution
    dt: float  # the control period (s)
    limits: JointLimits  # the arm's joint and speed limits (``arm.arm_limits``)

    @classmethod
    def build(cls, cfg: VirtualThumbConfig, robot: NaoRobot, kin: NaoKinematics) -> RunSetup:
        iarm = kin.index(ARM)
        return cls(
            cfg=cfg,
            K=robot.intrinsics(cfg.camera, cfg.resolution),
            dt=robot.control_period,
            limits=arm_limits(cfg, kin.lower[iarm], kin.upper[iarm]),
        )


@dataclass
class RunState:
    """The state of one run its parts share; which part writes a field is noted."""

    extra: dict[str, Any]  # the record's method fields (every part)
    phase: str = "start"  # the phase running now (phases, servo, grasp)
    plane: TablePlane | None = None  # the plane the hand moves in (phases; grasp: the touch's)
    feet_plane: TablePlane | None = None  # the feet's estimate, before any touch (phases)
    # The servo's feature: the virtual thumb with the constant L estimated by the exploratory
    # moves (phases.py, explore).
    feature: ConstantInteractionFeature | None = None
    sstar: np.ndarray | None = None  # the servo's goal s* (servo)
    converge_time: float | None = None  # the servo's convergence time (servo)
    final_error: float | None = None  # the servo's last |e| (px) (servo)
    timing: dict[str, list[float]] = field(
        default_factory=lambda: {k: [] for k in TIMING_KEYS}
    )  # wall-clock cost per control step (every part)

    @property
    def L_hat(self) -> np.ndarray | None:
        """The estimated constant interaction matrix (px per m of in-plane thumb motion)."""
        return None if self.feature is None else self.feature.L
