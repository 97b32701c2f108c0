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
from functools import lru_cache
from pathlib import Path
from statistics import NormalDist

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


NOISE_TABLE_BITS = 16  # one pixel's noise from one 16-bit uniform draw


@lru_cache(maxsize=8)
def pixel_noise_table(std: float, bits: int = NOISE_TABLE_BITS) -> np.ndarray:
    """Inverse-CDF table of a pixel's noise as an 8-bit camera records it (read-only, int16).

    A pixel of intensity ``i`` (an integer) with additive Gaussian noise ``std * z`` is recorded
    as ``clip(floor(i + std * z), 0, 255) = clip(i + k, 0, 255)`` with ``k = floor(std * z)``, and
    ``P(k) = Phi((k + 1) / std) - Phi(k / std)``. Entry ``u`` of the table is the ``k`` whose CDF
    interval holds the probability ``(u + 1/2) / 2^bits``, so ``table[u]`` for ``u`` uniform on
    ``0 .. 2^bits - 1`` has that law to within ``2^-bits`` per value (the far tails beyond it,
    probability below ``2^-(bits+1)`` per side, are folded into the extreme entries). This replaces a
    float Gaussian draw per pixel: the same recorded images in distribution, at a fraction of
    the cost (one 16-bit draw and a look-up per pixel)."""
    if not std > 0:
        raise ValueError("pixel noise std must be > 0")
    n = 1 << bits
    phi = NormalDist().cdf
    lo = int(np.floor(std * -12.0))
    ks = np.arange(lo, -lo + 1)
    upper_cdf = np.array([phi((k + 1) / std) for k in ks])  # P(floor(std z) <= k)
    table = ks[np.searchsorted(upper_cdf, (np.arange(n) + 0.5) / n)].astype(np.int16)
    table.setflags(write=False)
    return table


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
