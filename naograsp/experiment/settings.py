"""`TrialSettings`: everything that defines one trial (the simulator's and any other robot's),
apart from the code that runs it (``naograsp.experiment.trial``)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from naograsp.control.gains import DEFAULT_GAIN
from naograsp.sim.scene import SceneConfig


@dataclass(frozen=True)
class TrialSettings:
    """Everything that defines a trial; same settings and seed -> same result.

    ``scene`` is the one home of the table, the cube and where the cube lies (built once, by
    `experiment.config.trial_settings` from a config or by the caller); the realism profile's
    table tilt is drawn on top of it when the trial starts. ``realism``: a profile of
    configs/realism.toml, or ``"<profile>:<effect>+<effect>"`` for only those of its effects
    (``naograsp.robot.realism.get_profile``; e.g. ``"paper:encoders"``)."""

    method: str = "virtual-thumb"
    scene: SceneConfig = field(default_factory=SceneConfig)
    seed: int = 0
    realism: str = "ideal"
    perception: str = "vision"
    gain: str = DEFAULT_GAIN  # mbt only
    sim_time_budget_s: float = 90.0
    hold_s: float = 2.0  # success: still held this long after the lift …
    lift_success_m: float = 0.03  # … with the cube's bottom at least this far above the table
    method_config: dict[str, Any] = field(default_factory=dict)  # the method's TOML section
