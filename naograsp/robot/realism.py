"""Realism profiles: how far the simulated Nao departs from an ideal robot.

`ideal` has no error at all. `paper` models the imperfections paper 000 names — encoder
calibration offsets, joint play, stiffness that drops as motors heat, image noise, a table that
is not perfectly level — with magnitudes calibrated so that the table-plane estimate from the feet
deviates from the true table normal by about the paper's 4.8 deg +/- 1.6 deg over 50 seeds (see
`naograsp table-plane` and README "Realism"). The values live in configs/realism.toml.

A profile is data; its behaviour is a set of *effects* (`EFFECTS`: ``encoders``, ``play``,
``stiffness``, ``tilt``, ``image_noise``), each owning some of the profile's fields and drawing
from a random stream of its own: ``stream(seed, "realism.<name>")``, a child of the trial's
``SeedSequence(seed)`` keyed by the effect's name, so that adding, removing or re-ordering an
effect changes no other effect's draws. `Realism(profile, seed)` holds one trial's effects and
is what the simulated robot (``naograsp.sim.sim_robot.SimNao``) and the table set-up call.
``get_profile("paper:encoders+tilt")`` is the ``paper`` profile with only those effects (the
others' fields zeroed): a sensitivity study runs each effect alone against all of them.
"""

from __future__ import annotations

import math
import sys
import tomllib
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, fields, replace
from functools import lru_cache
from pathlib import Path
from statistics import NormalDist
from typing import ClassVar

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

    @property
    def effects(self) -> tuple[str, ...]:
        """The names of the effects this profile switches on (any of their fields > 0)."""
        return tuple(e.name for e in EFFECTS if e.active(self))

    def only(self, effects: Sequence[str]) -> RealismProfile:
        """This profile with only `effects` (names from `EFFECT_NAMES`) left on: every other
        effect's fields are zeroed. The result is named ``"<name>:<e1>+<e2>"`` (in `EFFECTS`
        order), the name ``get_profile`` parses back; the kept effects draw what they draw under
        the full profile for the same seed (their streams are keyed by name)."""
        unknown = [e for e in effects if e not in EFFECT_NAMES]
        if unknown or not effects:
            raise ValueError(
                f"realism effects {', '.join(unknown) or '(none)'}: choose among "
                f"{', '.join(EFFECT_NAMES)}"
            )
        zeroed = {f: 0.0 for e in EFFECTS if e.name not in effects for f in e.params}
        kept = "+".join(n for n in EFFECT_NAMES if n in effects)
        return replace(self, name=f"{self.name}:{kept}", **zeroed)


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


def stream(seed: int | np.random.SeedSequence, key: str) -> np.random.Generator:
    """The trial's random stream named `key`: the child of ``SeedSequence(seed)`` whose spawn key
    is ``crc32(key)`` (``SeedSequence.spawn`` numbers its children 0, 1, ...; a key from the name
    instead of a position makes a stream independent of which other streams exist). A trial's
    streams: ``realism.<effect>`` per effect, ``clicks`` (the simulated user), ``method``
    (``MethodContext.rng``)."""
    root = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    child = np.random.SeedSequence(
        root.entropy,
        spawn_key=(*root.spawn_key, zlib.crc32(key.encode())),
        pool_size=root.pool_size,
    )
    return np.random.default_rng(child)


class Effect:
    """One realism effect. ``name`` keys its stream and its place in a profile subset;
    ``params`` are the `RealismProfile` fields it owns (it is on when any is > 0). Each hook
    defaults to "no change"; an effect overrides the hooks it acts through, and `Realism` calls
    only those. A new effect: a subclass here, its fields in `RealismProfile` and
    configs/realism.toml, its class in `EFFECTS` (its draws leave the others' alone)."""

    name: ClassVar[str]
    params: ClassVar[tuple[str, ...]]

    def __init__(self, profile: RealismProfile, rng: np.random.Generator) -> None:
        self.profile, self.rng = profile, rng

    @classmethod
    def active(cls, profile: RealismProfile) -> bool:
        return any(getattr(profile, p) > 0 for p in cls.params)

    def table_tilt(self, tilt_deg: tuple[float, float]) -> tuple[float, float]:
        """The table's tilt (about x, about y; deg) once this effect has acted on it."""
        return tilt_deg

    def start(self, joint_names: tuple[str, ...], command: np.ndarray) -> None:
        """The robot is built: every encoder's joint (`joint_names`) and the actuators' first
        command."""

    def read_encoders(self, q: np.ndarray) -> np.ndarray:
        """Encoder readings (all joints, `start`'s order) from the true angles `q`."""
        return q

    def joint_targets(self, command: np.ndarray) -> np.ndarray:
        """The servos' targets (actuator order) for the commanded angles."""
        return command

    def stiffness(self, stiffness: np.ndarray, t: float) -> np.ndarray:
        """The applied motor stiffness at robot time `t` (s) for the commanded one."""
        return stiffness

    def image(self, img: np.ndarray) -> np.ndarray:
        """The recorded image of the rendered scene `img`."""
        return img

    def skip_image(self, shape: tuple[int, ...]) -> None:
        """A frame of `shape` nobody looks at: draw what `image` would, render nothing."""


class TableTilt(Effect):
    """The table is not parallel to the floor: a tilt of magnitude ~ N(bias, std) deg about a
    horizontal axis of uniform direction, drawn once, added to the configured tilt."""

    name, params = "tilt", ("table_tilt_bias_deg", "table_tilt_std_deg")

    def table_tilt(self, tilt_deg: tuple[float, float]) -> tuple[float, float]:
        p = self.profile
        magnitude = p.table_tilt_bias_deg + p.table_tilt_std_deg * self.rng.normal()
        direction = self.rng.uniform(0.0, 2.0 * np.pi)
        d = (float(magnitude * np.cos(direction)), float(magnitude * np.sin(direction)))
        return (tilt_deg[0] + d[0], tilt_deg[1] + d[1])


class Encoders(Effect):
    """Encoder readings: true angle + a per-joint calibration offset drawn once ~ N(0, std) (leg
    joints their own std: they tilt the foot plane the table is estimated from) + noise
    ~ N(0, std) per reading, quantised to the encoder's resolution (half to even)."""

    name = "encoders"
    params = (
        "encoder_offset_std_rad",
        "leg_encoder_offset_std_rad",
        "encoder_noise_std_rad",
        "encoder_quantization_rad",
    )
    offsets: np.ndarray

    def start(self, joint_names: tuple[str, ...], command: np.ndarray) -> None:
        p = self.profile
        leg = np.array([("Hip" in n or "Knee" in n or "Ankle" in n) for n in joint_names])
        std = np.where(leg, p.leg_encoder_offset_std_rad, p.encoder_offset_std_rad)
        self.offsets = self.rng.normal(0.0, 1.0, len(joint_names)) * std

    def read_encoders(self, q: np.ndarray) -> np.ndarray:
        p = self.profile
        q = q + self.offsets
        if p.encoder_noise_std_rad > 0:
            q = q + self.rng.normal(0.0, p.encoder_noise_std_rad, q.shape)
        if p.encoder_quantization_rad > 0:
            # np.round(x) of a float array is np.rint(x) (half to even), without the wrapper
            q = np.rint(q / p.encoder_quantization_rad) * p.encoder_quantization_rad
        return q


class JointPlay(Effect):
    """Backlash: the joint's output stays put until the command leaves the dead band of
    +/- play around it (no random draw)."""

    name, params = "play", ("joint_play_rad",)
    _out: np.ndarray

    def start(self, joint_names: tuple[str, ...], command: np.ndarray) -> None:
        self._out = command.copy()

    def joint_targets(self, command: np.ndarray) -> np.ndarray:
        play = self.profile.joint_play_rad
        self._out = _clip(self._out, command - play, command + play)
        return self._out


class StiffnessLoss(Effect):
    """Motor heating: the stiffness falls linearly by the profile's fraction per minute of use,
    to no less than 20 % (no random draw)."""

    name, params = "stiffness", ("stiffness_loss_per_min",)

    def stiffness(self, stiffness: np.ndarray, t: float) -> np.ndarray:
        return stiffness * max(0.2, 1.0 - self.profile.stiffness_loss_per_min * t / 60.0)


class ImageNoise(Effect):
    """Additive Gaussian pixel noise, recorded as an 8-bit camera does: ``clip(img + floor(std z),
    0, 255)``, one 16-bit uniform per value through `pixel_noise_table`."""

    name, params = "image_noise", ("image_noise_std",)

    def __init__(self, profile: RealismProfile, rng: np.random.Generator) -> None:
        super().__init__(profile, rng)
        self._buf: dict[tuple[int, ...], np.ndarray] = {}  # int16 noise, per image shape

    def noise(self, shape: tuple[int, ...]) -> np.ndarray:
        """The recorded noise ``floor(std * z)`` of every pixel and channel (int16, a buffer
        reused per shape)."""
        table = pixel_noise_table(self.profile.image_noise_std)
        u = uniform16(self.rng, shape)
        buf = self._buf.get(shape)
        if buf is None:
            buf = self._buf[shape] = np.empty(shape, np.int16)
        return np.take(table, u, out=buf)

    def image(self, img: np.ndarray) -> np.ndarray:
        noisy = self.noise(img.shape)
        np.add(noisy, img, out=noisy)
        np.clip(noisy, 0, 255, out=noisy)
        return noisy.astype(np.uint8)

    def skip_image(self, shape: tuple[int, ...]) -> None:
        self.noise(shape)


# The effects, in the order their hooks run (each hook is used by one effect today).
EFFECTS: tuple[type[Effect], ...] = (TableTilt, Encoders, JointPlay, StiffnessLoss, ImageNoise)
EFFECT_NAMES = tuple(e.name for e in EFFECTS)


class Realism:
    """One trial's realism: the profile's active effects, each with its stream from `seed`
    (`stream`). Built once per trial; `table_tilt` is called when the table is set up, `start`
    when the robot is built, the rest by the robot each reading, cycle and image."""

    def __init__(self, profile: RealismProfile, seed: int | np.random.SeedSequence = 0) -> None:
        self.profile = profile
        self.effects: dict[str, Effect] = {
            e.name: e(profile, stream(seed, f"realism.{e.name}"))
            for e in EFFECTS
            if e.active(profile)
        }
        self.noisy_images = "image_noise" in self.effects

        def hook(name: str) -> list:
            base = getattr(Effect, name)
            return [
                getattr(e, name)
                for e in self.effects.values()
                if getattr(type(e), name) is not base
            ]

        self._tilt, self._start = hook("table_tilt"), hook("start")
        self._read, self._targets = hook("read_encoders"), hook("joint_targets")
        self._stiffness, self._image, self._skip = (
            hook("stiffness"),
            hook("image"),
            hook("skip_image"),
        )

    @property
    def offsets(self) -> np.ndarray | None:
        """The encoders' calibration offsets (after `start`; None without the encoder effect)."""
        e = self.effects.get("encoders")
        return getattr(e, "offsets", None)

    def table_tilt(self, tilt_deg: tuple[float, float]) -> tuple[float, float]:
        for f in self._tilt:
            tilt_deg = f(tilt_deg)
        return tilt_deg

    def start(self, joint_names: tuple[str, ...], command: np.ndarray) -> None:
        for f in self._start:
            f(joint_names, command)

    def read_encoders(self, q: np.ndarray) -> np.ndarray:
        for f in self._read:
            q = f(q)
        return q

    def joint_targets(self, command: np.ndarray) -> np.ndarray:
        for f in self._targets:
            command = f(command)
        return command

    def stiffness(self, stiffness: np.ndarray, t: float) -> np.ndarray:
        for f in self._stiffness:
            stiffness = f(stiffness, t)
        return stiffness

    def image(self, img: np.ndarray) -> np.ndarray:
        for f in self._image:
            img = f(img)
        return img

    def skip_image(self, shape: tuple[int, ...]) -> None:
        for f in self._skip:
            f(shape)


try:  # the ufunc np.clip calls for float arrays with both bounds (without its wrappers)
    from numpy._core.umath import clip as _clip
except ImportError:  # pragma: no cover
    _clip = np.clip

_LITTLE_ENDIAN = sys.byteorder == "little"


def uniform16(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """``rng.integers(0, 2**16, size=shape, dtype=np.uint16)``, the same values and the same
    generator state afterwards, at a third of the cost when it can be had from raw draws.

    For the full 16-bit range numpy's bounded-integer routine returns the halves of successive
    32-bit draws, low half first, and PCG64 makes each pair of 32-bit draws from one 64-bit
    output, low half first. So on a little-endian machine, with no 32-bit half left over in the
    generator and a multiple of 4 values, those values are the raw 64-bit outputs read as uint16
    (``tests/test_pixel_noise.py`` checks it against ``integers``); otherwise ``integers``."""
    n = math.prod(shape)
    bg = rng.bit_generator
    if n % 4 == 0 and _LITTLE_ENDIAN and type(bg) is np.random.PCG64 and not bg.state["has_uint32"]:
        return bg.random_raw(n // 4).view(np.uint16).reshape(shape)
    return rng.integers(0, 1 << NOISE_TABLE_BITS, size=shape, dtype=np.uint16)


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


def get_profile(name: str, effects: Sequence[str] | None = None) -> RealismProfile:
    """The profile `name` from configs/realism.toml; ``"<profile>:<e1>+<e2>"`` or `effects`
    (names from `EFFECT_NAMES`) keep only those effects (`RealismProfile.only`): e.g.
    ``get_profile("paper:encoders")`` == ``get_profile("paper", effects=("encoders",))``.
    Raises ValueError (one line, naming the choices) for an unknown profile or effect."""
    base, sep, subset = name.partition(":")
    if base not in PROFILES:
        raise ValueError(f"unknown realism profile {base!r}; choose one of: {', '.join(PROFILES)}")
    if sep and effects is not None:
        raise ValueError(f"realism {name!r}: give the effects in the name or as effects, not both")
    if sep:
        effects = tuple(e for e in subset.split("+") if e)
    return PROFILES[base] if effects is None else PROFILES[base].only(effects)
