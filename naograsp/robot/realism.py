"""Realism profiles: how far the simulated Nao departs from an ideal robot.

`ideal` has no error at all. `paper` models the imperfections paper 000 names — encoder
calibration offsets, joint play, stiffness that drops as motors heat, image noise, a table that
is not perfectly level — with magnitudes calibrated so that the table-plane estimate from the feet
deviates from the true table normal by about the paper's 4.8 deg +/- 1.6 deg over 50 seeds (see
`naograsp table-plane` and README "Realism"). The values live in configs/realism.toml.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from naograsp.paths import CONFIGS_DIR

REALISM_TOML = CONFIGS_DIR / "realism.toml"


@dataclass(frozen=True)
class RealismProfile:
    name: str
    # Per-joint encoder calibration offset, drawn once per trial ~ N(0, std) (rad). Leg offsets
    # tilt the estimated foot (and so table) plane.
    encoder_offset_std_rad: float = 0.0
    leg_encoder_offset_std_rad: float = 0.0
    encoder_noise_std_rad: float = 0.0
    # Nao's 12-bit magnetic rotary encoders: 2 pi / 4096 rad per count.
    encoder_quantization_rad: float = 0.0
    # Backlash: the joint settles anywhere within +/- play of the command (rad).
    joint_play_rad: float = 0.0
    # Stiffness falls linearly by this fraction per minute of continuous use (motor heating).
    stiffness_loss_per_min: float = 0.0
    # The table is not parallel to the floor the feet rest on: its tilt has a magnitude
    # ~ N(bias, std) (deg) about a horizontal axis of uniformly random direction, drawn per trial.
    table_tilt_bias_deg: float = 0.0
    table_tilt_std_deg: float = 0.0
    # Additive Gaussian pixel noise (intensity levels, 0..255).
    image_noise_std: float = 0.0

    def draw_offsets(self, rng: np.random.Generator, joint_names: tuple[str, ...]) -> np.ndarray:
        leg = np.array([("Hip" in n or "Knee" in n or "Ankle" in n) for n in joint_names])
        std = np.where(leg, self.leg_encoder_offset_std_rad, self.encoder_offset_std_rad)
        return rng.normal(0.0, 1.0, len(joint_names)) * std

    def draw_table_tilt(self, rng: np.random.Generator) -> tuple[float, float]:
        """(rotation about x, rotation about y) in degrees."""
        magnitude = self.table_tilt_bias_deg + self.table_tilt_std_deg * rng.normal()
        direction = rng.uniform(0.0, 2.0 * np.pi)
        return (float(magnitude * np.cos(direction)), float(magnitude * np.sin(direction)))


def load_profiles(path: Path = REALISM_TOML) -> dict[str, RealismProfile]:
    """Profiles from configs/realism.toml (one table per profile; unknown keys are an error)."""
    data = tomllib.loads(path.read_text())
    known = {f.name for f in fields(RealismProfile)} - {"name"}
    out = {}
    for name, values in data.items():
        unknown = set(values) - known
        if unknown:
            raise ValueError(f"{path.name} [{name}]: unknown key(s) {', '.join(sorted(unknown))}")
        out[name] = RealismProfile(name=name, **values)
    return out


PROFILES = load_profiles()
IDEAL = PROFILES["ideal"]
PAPER = PROFILES["paper"]


def get_profile(name: str) -> RealismProfile:
    if name not in PROFILES:
        raise ValueError(f"unknown realism profile {name!r}; choose one of: {', '.join(PROFILES)}")
    return PROFILES[name]
