"""Realism profiles: how far the simulated Nao departs from an ideal robot.

`ideal` has no error at all. `paper` models the imperfections paper 000 names — encoder
calibration offsets, joint play, stiffness that drops as motors heat, image noise, a table that
is not perfectly level — with magnitudes calibrated so that the table-plane estimate from the feet
deviates from the true table normal by about the paper's 4.8 deg +/- 1.6 deg over 50 seeds (see
`naograsp table-plane` and README "Realism").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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


IDEAL = RealismProfile(name="ideal")

# Calibrated (README "Realism") so that 50 seeds of `naograsp table-plane --realism paper` give a
# deviation close to 4.8 +/- 1.6 deg. Zero-mean errors alone cannot: a deviation made of two
# independent tilts of std s is Rayleigh-distributed, mean/std = 1.91, the paper's is 3.0. So the
# dominant term is a table that is not parallel to the floor (paper 000's own assumption failing),
# plus leg encoder offsets that tilt the estimated foot plane.
PAPER = RealismProfile(
    name="paper",
    encoder_offset_std_rad=np.deg2rad(0.5),
    leg_encoder_offset_std_rad=np.deg2rad(1.0),
    encoder_noise_std_rad=np.deg2rad(0.1),
    encoder_quantization_rad=2 * np.pi / 4096,
    joint_play_rad=np.deg2rad(0.5),
    stiffness_loss_per_min=0.05,
    table_tilt_bias_deg=4.5,
    table_tilt_std_deg=1.2,
    image_noise_std=3.0,
)

PROFILES = {p.name: p for p in (IDEAL, PAPER)}


def get_profile(name: str) -> RealismProfile:
    if name not in PROFILES:
        raise ValueError(f"unknown realism profile {name!r}; choose one of: {', '.join(PROFILES)}")
    return PROFILES[name]
