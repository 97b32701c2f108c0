"""SimNao: the robot interface (`naograsp.robot.interface.NaoRobot`) implemented on SimWorld.

Encoders are read through the realism profile's model (calibration offsets, noise,
quantisation); commands go through Nao's speed limits and the profile's joint play; images get the
profile's pixel noise. All random draws come from the generator the trial hands in.
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

from naograsp.perception.camera import CameraIntrinsics
from naograsp.robot.interface import CAMERAS, CONTROL_PERIOD_S, RESOLUTIONS
from naograsp.robot.nao_model import max_velocities
from naograsp.robot.realism import IDEAL, NOISE_TABLE_BITS, RealismProfile, pixel_noise_table
from naograsp.sim.world import SimWorld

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


class SimNao:
    """A simulated Nao with NAOqi-like motion and video calls."""

    def __init__(
        self,
        world: SimWorld,
        realism: RealismProfile = IDEAL,
        rng: np.random.Generator | None = None,
        control_period: float = CONTROL_PERIOD_S,
    ) -> None:
        self.world = world
        self.realism = realism
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.control_period = control_period
        self.substeps = max(1, round(control_period / world.timestep))
        # The controller addresses the actuated joints (NAOqi's joint list).
        self.joint_names: tuple[str, ...] = world.actuator_names
        self._all = world.joint_names
        self._act_index = {n: i for i, n in enumerate(self.joint_names)}
        self._indices: dict[tuple[str, ...] | None, np.ndarray] = {}
        self._all_indices: dict[tuple[str, ...], np.ndarray] = {}
        self._all_index = {n: i for i, n in enumerate(self._all)}
        self._act_in_all = np.array([self._all_index[n] for n in self.joint_names])
        vmax = max_velocities()
        self.max_velocity = np.array([vmax[n] for n in self.joint_names])
        lo = world.model.jnt_range[[world.model.joint(n).id for n in self.joint_names]]
        self.lower, self.upper = lo[:, 0].copy(), lo[:, 1].copy()
        self.offsets = realism.draw_offsets(self.rng, self._all)
        self._command = world.targets()  # the commanded angles (actuator order)
        self._goal = self._command.copy()  # setAngles goal, approached at a limited speed
        self._speed = np.ones(len(self.joint_names))
        self._play = self._command.copy()
        self._stiffness = np.ones(len(self.joint_names))
        self._applied_stiffness: np.ndarray | None = None
        self._t0 = world.time
        self._intrinsics = {r: CameraIntrinsics.nao(*wh) for r, wh in RESOLUTIONS.items()}
        self._noise_buf: dict[tuple[int, ...], np.ndarray] = {}  # int16 noise, per image shape
        # Wall time spent in physics and rendering: the floor a trial cannot go below.
        self.physics_wall_s = 0.0
        self.render_wall_s = 0.0
        self.noise_wall_s = 0.0  # (the image noise: part of the floor, timed apart from rendering)
        # Tests only: (robot time, fn(world)) run once at the end of the first control period
        # that reaches the time, i.e. between two camera frames (run_trial(sim_events=...)).
        self.events: list[tuple[float, object]] = []

    # --- ALMotion ----------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return self.world.time - self._t0

    def _index(self, names: tuple[str, ...] | None) -> np.ndarray:
        """Actuator indices of ``names`` (read-only, cached per name tuple)."""
        idx = self._indices.get(names)
        if idx is None:
            if names is None:
                idx = np.arange(len(self.joint_names))
            else:
                idx = np.array([self._act_index[n] for n in names], dtype=int)
            idx.setflags(write=False)
            if names is None or isinstance(names, tuple):
                self._indices[names] = idx
        return idx

    def get_angles(self, names: tuple[str, ...] | None = None) -> np.ndarray:
        """Encoder readings: true angle + calibration offset + noise, quantised."""
        q = self.world.joint_positions() + self.offsets
        r = self.realism
        if r.encoder_noise_std_rad > 0:
            q = q + self.rng.normal(0.0, r.encoder_noise_std_rad, q.shape)
        if r.encoder_quantization_rad > 0:
            # np.round(x) of a float array is np.rint(x) (half to even), without the wrapper
            q = np.rint(q / r.encoder_quantization_rad) * r.encoder_quantization_rad
        if names is None:
            return q[self._act_in_all]
        idx = self._all_indices.get(names)
        if idx is None:
            idx = np.array([self._all_index[n] for n in names], dtype=int)
            if isinstance(names, tuple):
                self._all_indices[names] = idx
        return q[idx]

    def get_commands(self, names: tuple[str, ...] | None = None) -> np.ndarray:
        return self._goal[self._index(names)].copy()

    def set_angles(
        self, names: tuple[str, ...], angles: np.ndarray, speed_fraction: float = 1.0
    ) -> None:
        i = self._index(names)
        self._goal[i] = np.clip(np.asarray(angles, dtype=float), self.lower[i], self.upper[i])
        self._speed[i] = float(np.clip(speed_fraction, 0.01, 1.0))

    def set_velocities(self, names: tuple[str, ...], velocities: np.ndarray) -> None:
        """Velocity command for one control period: the goal moves by q̇·T from the command."""
        i = self._index(names)
        vmax = self.max_velocity[i]
        v = _clip(np.asarray(velocities, dtype=float), -vmax, vmax)
        self._goal[i] = _clip(
            self._command[i] + v * self.control_period, self.lower[i], self.upper[i]
        )
        self._speed[i] = 1.0

    def set_stiffness(self, names: tuple[str, ...], stiffness: float) -> None:
        self._stiffness[self._index(names)] = float(np.clip(stiffness, 0.0, 1.0))

    def open_hand(self, side: str) -> None:
        self.set_angles((f"{side}Hand",), np.array([1.0]), 1.0)

    def close_hand(self, side: str) -> None:
        self.set_angles((f"{side}Hand",), np.array([0.0]), 1.0)

    def hand_opening(self, side: str) -> float:
        return float(self.get_angles((f"{side}Hand",))[0])

    # --- ALVideoDevice -----------------------------------------------------------------------
    def intrinsics(
        self, camera: str = "CameraBottom", resolution: str = "320x240"
    ) -> CameraIntrinsics:
        return self._intrinsics[resolution]

    def get_image(self, camera: str = "CameraBottom", resolution: str = "320x240") -> np.ndarray:
        if camera not in CAMERAS:
            raise ValueError(f"unknown camera {camera!r}")
        w, h = RESOLUTIONS[resolution]
        t0 = time.perf_counter()
        img = self.world.render(camera, w, h)
        self.render_wall_s += time.perf_counter() - t0
        if self.realism.image_noise_std > 0:
            t0 = time.perf_counter()
            img = self._add_pixel_noise(img)
            self.noise_wall_s += time.perf_counter() - t0
        return img

    def skip_image(self, camera: str = "CameraBottom", resolution: str = "320x240") -> None:
        """A frame nobody looks at (e.g. the virtual thumb with oracle perception and no frames
        kept): nothing is rendered, but the image noise is drawn as ``get_image`` draws it, so
        the trial's random stream (and every later draw) stays the same."""
        if camera not in CAMERAS:
            raise ValueError(f"unknown camera {camera!r}")
        w, h = RESOLUTIONS[resolution]
        if self.realism.image_noise_std > 0:
            t0 = time.perf_counter()
            self._pixel_noise((h, w, 3))
            self.noise_wall_s += time.perf_counter() - t0

    def _pixel_noise(self, shape: tuple[int, ...]) -> np.ndarray:
        """The recorded noise ``floor(std * z)`` of every pixel and channel (int16): one 16-bit
        uniform per value from the trial's generator, through `pixel_noise_table`."""
        table = pixel_noise_table(self.realism.image_noise_std)
        u = uniform16(self.rng, shape)
        buf = self._noise_buf.get(shape)
        if buf is None:
            buf = self._noise_buf[shape] = np.empty(shape, np.int16)
        return np.take(table, u, out=buf)

    def _add_pixel_noise(self, img: np.ndarray) -> np.ndarray:
        """``clip(img + floor(std * z), 0, 255)``: the 8-bit image of the scene with additive
        Gaussian noise (`pixel_noise_table` gives the law of the recorded noise)."""
        noisy = self._pixel_noise(img.shape)
        np.add(noisy, img, out=noisy)
        np.clip(noisy, 0, 255, out=noisy)
        return noisy.astype(np.uint8)

    # --- time --------------------------------------------------------------------------------
    def wait_cycle(self) -> None:
        """Advance one control period: commands move toward their goals at the speed limit,
        through the joint play, then the physics runs."""
        T = self.control_period
        step = self.max_velocity * self._speed * T
        self._command = self._command + _clip(self._goal - self._command, -step, step)
        r = self.realism
        target = self._command
        if r.joint_play_rad > 0:
            # Backlash: the output stays put until the command leaves the dead band around it.
            self._play = _clip(self._play, target - r.joint_play_rad, target + r.joint_play_rad)
            target = self._play
        else:
            self._play = target.copy()
        stiff = self._stiffness
        if r.stiffness_loss_per_min > 0:
            stiff = stiff * max(0.2, 1.0 - r.stiffness_loss_per_min * self.time / 60.0)
        applied = self._applied_stiffness
        if applied is None or not np.logical_and.reduce(stiff == applied):  # = array_equal
            self.world.set_stiffness(stiff)  # model arrays: written only when they change
            self._applied_stiffness = stiff.copy()
        self.world.set_targets(target)
        t0 = time.perf_counter()
        self.world.step(self.substeps)
        self.physics_wall_s += time.perf_counter() - t0
        while self.events and self.time >= self.events[0][0] - 1e-9:
            self.events.pop(0)[1](self.world)
