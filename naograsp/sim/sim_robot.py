"""SimNao: the robot interface (`naograsp.robot.interface.NaoRobot`) implemented on SimWorld.

Encoders are read through the trial's realism effects (``naograsp.robot.realism.Realism``:
calibration offsets, noise, quantisation); commands go through Nao's speed limits and the joint
play; the stiffness through its loss; images get the pixel noise. Every random draw is an
effect's, from its own stream.
"""

from __future__ import annotations

import time

import numpy as np

from naograsp.perception.camera import CameraIntrinsics
from naograsp.robot.interface import CAMERAS, CONTROL_PERIOD_S, RESOLUTIONS
from naograsp.robot.nao_model import max_velocities
from naograsp.robot.realism import IDEAL, Realism, RealismProfile
from naograsp.sim.world import SimWorld

try:  # the ufunc np.clip calls for float arrays with both bounds (without its wrappers)
    from numpy._core.umath import clip as _clip
except ImportError:  # pragma: no cover
    _clip = np.clip


class SimNao:
    """A simulated Nao with NAOqi-like motion and video calls."""

    def __init__(
        self,
        world: SimWorld,
        realism: RealismProfile | Realism = IDEAL,
        seed: int | np.random.Generator | None = None,
        control_period: float = CONTROL_PERIOD_S,
    ) -> None:
        """`realism`: the trial's effects, or a profile whose effects are drawn from `seed` (an
        int, or a generator whose next 63-bit integer is taken as the seed; None: 0)."""
        self.world = world
        if isinstance(realism, RealismProfile):
            if isinstance(seed, np.random.Generator):
                seed = int(seed.integers(1 << 63))
            realism = Realism(realism, 0 if seed is None else seed)
        self.realism = realism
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
        self._command = world.targets()  # the commanded angles (actuator order)
        self._goal = self._command.copy()  # setAngles goal, approached at a limited speed
        self._speed = np.ones(len(self.joint_names))
        realism.start(self._all, self._command)
        self._stiffness = np.ones(len(self.joint_names))
        self._applied_stiffness: np.ndarray | None = None
        self._t0 = world.time
        self._intrinsics = {r: CameraIntrinsics.nao(*wh) for r, wh in RESOLUTIONS.items()}
        # Wall time spent in physics and rendering: the floor a trial cannot go below.
        self.physics_wall_s = 0.0
        self.render_wall_s = 0.0
        self.noise_wall_s = 0.0  # (the image noise: part of the floor, timed apart from rendering)
        # Tests only: (robot time, fn(world)) run once at the end of the first control period
        # that reaches the time, i.e. between two camera frames (run_trial(sim_events=...)).
        self.events: list[tuple[float, object]] = []
        # Scoring only: fn(side, robot time) called when a hand is told to close (the trial
        # runner reads ground truth there; the controller never sees it).
        self.close_listeners: list[object] = []

    @property
    def offsets(self) -> np.ndarray:
        """The encoders' calibration offsets (all joints; zeros without the encoder effect)."""
        off = self.realism.offsets
        return np.zeros(len(self._all)) if off is None else off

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
        """Encoder readings: the true angles through the realism's encoder effect."""
        q = self.realism.read_encoders(self.world.joint_positions())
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

    def setpoints(self, names: tuple[str, ...] | None = None) -> np.ndarray:
        """The angles being commanded now: the goals approached at the speed limit so far (what
        NAOqi's ``getAngles(names, False)`` returns while a ``setAngles`` is under way)."""
        return self._command[self._index(names)].copy()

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
        for fn in self.close_listeners:
            fn(side, self.time)  # type: ignore[operator]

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
        if self.realism.noisy_images:
            t0 = time.perf_counter()
            img = self.realism.image(img)
            self.noise_wall_s += time.perf_counter() - t0
        return img

    def skip_image(self, camera: str = "CameraBottom", resolution: str = "320x240") -> None:
        """A frame nobody looks at (e.g. the virtual thumb with oracle perception and no frames
        kept): nothing is rendered, but the image noise is drawn as ``get_image`` draws it, so
        the noise's stream (and every later frame's noise) stays the same."""
        if camera not in CAMERAS:
            raise ValueError(f"unknown camera {camera!r}")
        w, h = RESOLUTIONS[resolution]
        if self.realism.noisy_images:
            t0 = time.perf_counter()
            self.realism.skip_image((h, w, 3))
            self.noise_wall_s += time.perf_counter() - t0

    # --- time --------------------------------------------------------------------------------
    def wait_cycle(self) -> None:
        """Advance one control period: commands move toward their goals at the speed limit,
        through the joint play, then the physics runs."""
        T = self.control_period
        step = self.max_velocity * self._speed * T
        self._command = self._command + _clip(self._goal - self._command, -step, step)
        target = self.realism.joint_targets(self._command)
        stiff = self.realism.stiffness(self._stiffness, self.time)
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
