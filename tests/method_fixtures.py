"""Broken method plugins for the registry's error paths (loaded as method_fixtures:Class; the
tests directory is on sys.path under pytest)."""

from dataclasses import dataclass


class NoRun:
    """Builds, but has no run(): not a grasp method."""


class NoConfigModel:
    """A method without a config model: its [methods.<name>] section must be empty."""

    def run(self, robot, kin, ctx):  # pragma: no cover - never run
        raise AssertionError


@dataclass(frozen=True)
class SpeedConfig:
    speed: float = 1.0

    def __post_init__(self):
        if self.speed <= 0:
            raise ValueError(f"speed must be > 0, got {self.speed}")


class DataclassConfigured:
    """A plugin whose config model is a dataclass."""

    config_model = SpeedConfig

    def __init__(self, config):
        self.config = config

    def run(self, robot, kin, ctx):  # pragma: no cover - never run
        raise AssertionError


class OpensHandWithoutSide:
    """A plugin written from the old guide: ``open_hand()`` without its ``side`` (a TypeError
    inside the trial, so the trial is a sim_error)."""

    def run(self, robot, kin, ctx):
        robot.open_hand()
