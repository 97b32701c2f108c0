"""Paper 000: vision-based grasping of a foam cube from a table with the virtual thumb.

Pipeline (every step cites the paper's paragraph it implements):

1. *Parallel planes recovered from joint sensor readings*: the table plane is the right sole's
   plane (torso -> right foot transform from the encoders) shifted by the configured table
   height (`naograsp.perception.table_plane`).
2. *Projecting the thumb onto the surface of the table*: the thumb tip (encoders + kinematics) is
   projected orthogonally onto that plane, then into the bottom camera's image through the
   kinematic camera pose and the pinhole model: the virtual thumb ``s`` (pixels).
3. *Goal*: "the center of the bottom line of [the blob's] bounding box, adding an offset that
   depends on the arm pose". The offset is designed here (the paper does not give it):

       s* = b + o(q, b),   o(q, b) = pi(C(b) + V_thumb(q) - G(q)) - b

   with ``b`` the bottom-line centre, ``pi`` the projection of a table point into the image,
   ``V_thumb(q)`` and ``G(q)`` the table projections of the thumb tip and of the grasp point
   (the point of the hand where the cube's centre must be, ``grasp_point`` in ``r_gripper``) at
   the current arm pose, and ``C(b)`` the table point under the cube's centre, found from the
   bottom line alone: ``goal_model = "fit"`` (default) takes the cube of known size resting on the
   estimated plane whose image has that bottom line (its two ends and its height: three
   equations for the cube's in-plane position and yaw); ``"ray"`` back-projects ``b`` onto the
   plane (the footprint point nearest the camera) and steps ``footprint_factor x cube size``
   further along the horizontal viewing direction. The top line is never used: near the goal the
   hand covers the cube's top first (paper 000: "severe occlusion of the object").
   ``e = s - s*`` vanishes exactly when ``G = C``: the grasp point is above the cube's centre,
   whatever the hand's yaw (the thumb-to-grasp-point vector turns with the hand, which is why the
   offset depends on the arm pose).
4. *Visual servo control*: ``v_h = -lambda L^+ e`` with a constant interaction matrix ``L``
   (2x2, pixels per metre of hand motion in the plane parallel to the table) estimated from a few
   exploratory movements (least squares on known displacements and observed changes of ``s``;
   the paper's [5]: constant ``L`` is eligible in a small workspace). ``v_h`` is the thumb's
   velocity in the table-parallel plane; the arm's joint velocities come from the gripper Jacobian
   by weighted damped least squares, with the grasp point's height above the table and the
   grasping orientation (wrist z axis horizontal: fingers and thumb side by side) as further rows.
5. Converged (``||e||`` below a threshold for a few frames): descend along the estimated table
   normal to the grasp height, close the hand, lift.

The method sees only `NaoRobot` (encoders, images) and the kinematic model; ground truth enters
only through ``ctx.oracle_cube_in_camera`` when ``ctx.perception == "oracle"`` (the blob's box is
then the cube's true projected corners; frames are labelled ORACLE).
"""

from __future__ import annotations

import math
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from naograsp.control.law import clip_joint_velocities
from naograsp.control.linalg import cross3, inv, norm, skew3, solve
from naograsp.kinematics.model import NaoKinematics, arm_joints
from naograsp.methods.base import MethodContext, MethodResult
from naograsp.perception.blob import Blob, BlobConfig, BlobDetector, blob_from_points
from naograsp.perception.camera import CameraIntrinsics
from naograsp.perception.overlay import annotate_frame
from naograsp.perception.table_plane import TablePlane
from naograsp.robot.interface import NaoRobot

ARM = arm_joints("R")
HEAD = ("HeadYaw", "HeadPitch")
GRIPPER_FRAME = "r_gripper"
CAMERA_FRAME = "CameraBottom_optical_frame"


@dataclass(frozen=True)
class VirtualThumbConfig:
    """Every gain, threshold and offset of the method; defaults equal configs/virtual_thumb.toml
    (the reasons for each value are given there)."""

    # --- start ---------------------------------------------------------------------------
    head_yaw: float = -0.30
    head_pitch: float = 0.50
    head_speed_fraction: float = 0.15
    settle_s: float = 1.0
    plane_samples: int = 10
    camera: str = "CameraBottom"
    resolution: str = "320x240"
    # --- hand geometry -------------------------------------------------------------------
    grasp_point: tuple[float, float, float] = (0.038, 0.0, -0.012)
    thumb_frame: str = "RThumb_tip"
    servo_height_m: float = 0.065
    grasp_height_m: float = 0.022
    lift_m: float = 0.05
    footprint_factor: float = 0.65
    goal_model: str = "fit"
    fit_max_rms_px: float = 2.0
    # --- arm controller (weighted damped least squares) ------------------------------------
    height_gain: float = 3.0
    orientation_gain: float = 3.0
    wrist_z_weight: float = 1.0
    wrist_x_weight: float = 0.3
    orientation_length_m: float = 0.05
    damping: float = 0.01
    joint_speed_max: float = 1.5
    joint_limit_margin: float = 0.02
    cart_gain: float = 4.0
    cart_speed_max: float = 0.04
    descend_speed_max: float = 0.02
    lift_speed_max: float = 0.03
    position_tol_m: float = 0.003
    orientation_tol_deg: float = 4.0
    move_timeout_s: float = 6.0
    # --- interaction matrix (exploratory movements) -----------------------------------------
    explore_step_m: float = 0.015
    explore_settle_tol_m: float = 0.0015
    explore_timeout_s: float = 1.5
    # --- servo -----------------------------------------------------------------------------
    servo_gain: float = 1.5
    servo_speed_max: float = 0.04
    converge_px: float = 3.0
    converge_frames: int = 5
    lost_frames: int = 10
    stall_s: float = 4.0
    stall_px: float = 1.0
    limit_frames: int = 40
    # --- grasp -------------------------------------------------------------------------------
    descend_tol_m: float = 0.002
    descend_timeout_s: float = 5.0
    blocked_s: float = 0.5
    blocked_m: float = 0.001
    close_s: float = 1.2
    lift_timeout_s: float = 3.0
    # --- blob detector -----------------------------------------------------------------------
    blob: BlobConfig = field(default_factory=BlobConfig)

    def __post_init__(self) -> None:
        # TOML gives lists and a [blob] table: make them the frozen types.
        if isinstance(self.blob, dict):
            object.__setattr__(self, "blob", BlobConfig(**self.blob))
        if self.goal_model not in ("fit", "ray"):
            raise ValueError(f"goal_model must be 'fit' or 'ray', got {self.goal_model!r}")
        object.__setattr__(self, "grasp_point", tuple(float(v) for v in self.grasp_point))

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> VirtualThumbConfig:
        return cls(**d)

    @classmethod
    def from_toml(cls, path: Path | str | None = None) -> VirtualThumbConfig:
        """configs/virtual_thumb.toml (or another file of the same shape)."""
        if path is None:
            from naograsp.paths import CONFIGS_DIR

            path = CONFIGS_DIR / "virtual_thumb.toml"
        return cls.from_dict(tomllib.loads(Path(path).read_text()))


# ------------------------------------------------------------------------------------------
# Geometry: table plane <-> image
# ------------------------------------------------------------------------------------------
class CameraView:
    """The bottom camera's kinematic pose (torso frame) and intrinsics: table points -> pixels."""

    def __init__(self, T_torso_cam: np.ndarray, K: CameraIntrinsics) -> None:
        self.T = np.asarray(T_torso_cam, dtype=float)
        self.T_inv = inv(self.T)
        self.K = K

    def project(self, p_torso: np.ndarray) -> np.ndarray:
        """Pixels (u, v) of torso-frame point(s) (..., 3)."""
        p = np.asarray(p_torso, dtype=float)
        pc = p @ self.T_inv[:3, :3].T + self.T_inv[:3, 3]
        return self.K.project(pc)

    def ray(self, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Origin and unit direction (torso frame) of the viewing ray through pixel ``uv``."""
        xy = self.K.to_normalized(np.asarray(uv, dtype=float))
        d = self.T[:3, :3] @ np.array([xy[0], xy[1], 1.0])
        return self.T[:3, 3].copy(), d / norm(d)


def footprint_centre(
    b: np.ndarray, view: CameraView, plane: TablePlane, cube_size: float, factor: float
) -> np.ndarray | None:
    """``C(b)``: the table point under the cube's centre, from the bounding box's bottom-line
    centre ``b``. The bottom line is the image of the footprint's point nearest the camera (a
    camera above the table sees higher points higher in the image); the centre lies
    ``factor x cube_size`` beyond it along the horizontal viewing direction (0.5 for a face
    seen square on, 0.707 for a corner; 0.65 covers the cube yaws of a trial with an error
    below 2 mm)."""
    o, d = view.ray(b)
    B = plane.intersect_ray(o, d)
    if B is None:
        return None
    dh = d - (d @ plane.normal) * plane.normal
    dh /= norm(dh)
    return B + factor * cube_size * dh


_CORNER_I = np.repeat([-1.0, 1.0], 4)[:, None]
_CORNER_J = np.tile(np.repeat([-1.0, 1.0], 2), 2)[:, None]
_CORNER_K = np.tile([0.0, 1.0], 4)[:, None]


def _cube_corners(xy: np.ndarray, psi: float, plane: TablePlane, cube_size: float) -> np.ndarray:
    """The 8 corners (torso frame) of a cube of edge ``cube_size`` resting on the plane, its
    footprint centre at in-plane coordinates ``xy`` and yawed by ``psi`` about the normal."""
    E, n = plane.basis, plane.normal
    centre = plane.offset * n + E @ np.asarray(xy, dtype=float)
    c, s_ = np.cos(psi), np.sin(psi)
    h = cube_size / 2.0
    ax = E @ np.array([c, s_]) * h
    ay = E @ np.array([-s_, c]) * h
    # = [centre + i * ax + j * ay + k * cube_size * n for i in (-1, 1) for j in (-1, 1)
    #    for k in (0, 1)]: the same sums, all corners at once
    out = centre + _CORNER_I * ax
    out += _CORNER_J * ay
    out += (_CORNER_K * cube_size) * n
    return out


def predicted_extent(
    xy: np.ndarray, psi: float, plane: TablePlane, view: CameraView, cube_size: float
) -> np.ndarray:
    """(u_min, u_max, v_min, v_max) of the image of such a cube."""
    uv = view.project(_cube_corners(xy, psi, plane, cube_size))
    lo, hi = uv.min(axis=0), uv.max(axis=0)
    return np.array([lo[0], hi[0], lo[1], hi[1]])


def fit_footprint(
    blob: Blob,
    view: CameraView,
    plane: TablePlane,
    cube_size: float,
    guess: np.ndarray,
    psi_guesses: tuple[float, ...] = (0.0, np.pi / 8, np.pi / 4, 3 * np.pi / 8),
    iterations: int = 8,
) -> tuple[np.ndarray, float, float] | None:
    """The footprint centre of the cube consistent with the bounding box's *bottom line*.

    The bottom line's two ends and height, ``(u_min, u_max, v_max)``, are three measurements;
    a cube of known edge resting on the estimated plane has three unknowns, its in-plane
    position and its yaw. Gauss-Newton on them (a few yaw starts: the box is nearly the same for
    ``psi`` and ``-psi`` and has period 90 deg). The top line is not used: near the grasp the hand
    covers the cube's top first. A side touching the image border is clipped and dropped; with
    fewer than three sides the yaw is held at its guess; with the bottom clipped the top line
    stands in. Returns (in-plane centre, yaw, rms residual px) or None."""
    K = view.K
    u0, v0, u1, v1 = blob.extent
    meas = np.array([u0, u1, v0, v1])
    valid = np.array([blob.x > 0, blob.x + blob.w < K.width, False, blob.y + blob.h < K.height])
    if not valid[3]:
        valid[2] = blob.y > 0  # bottom clipped: the top line is all there is
    if valid.sum() < 2:
        return None
    fit_psi = valid.sum() >= 3
    best: tuple[np.ndarray, float, float] | None = None
    for psi0 in psi_guesses if fit_psi else psi_guesses[:1]:
        th = np.array([guess[0], guess[1], psi0])
        for _ in range(iterations):
            r = predicted_extent(th[:2], th[2], plane, view, cube_size)[valid] - meas[valid]
            J = np.zeros((int(valid.sum()), 3))
            for k, hstep in enumerate((1e-4, 1e-4, 1e-3)):
                d = np.zeros(3)
                d[k] = hstep
                rk = predicted_extent(th[:2] + d[:2], th[2] + d[2], plane, view, cube_size)
                J[:, k] = (rk[valid] - meas[valid] - r) / hstep
            if not fit_psi:
                J[:, 2] = 0.0
            H = J.T @ J + np.diag([1e-2, 1e-2, 1e-1 if fit_psi else 1e6])
            step = np.linalg.solve(H, -J.T @ r)
            step[:2] = np.clip(step[:2], -0.02, 0.02)
            th = th + step
            if norm(step[:2]) < 1e-5:
                break
        r = predicted_extent(th[:2], th[2], plane, view, cube_size)[valid] - meas[valid]
        rms = float(np.sqrt(np.mean(r**2)))
        if best is None or rms < best[2]:
            best = (th[:2].copy(), float(th[2]), rms)
    return best


def blob_from_oracle(cMo: np.ndarray, K: CameraIntrinsics, cube_size: float) -> Blob | None:
    """ORACLE: the blob's box is the box of the cube's 8 true corners projected in the image."""
    h = cube_size / 2.0
    c = np.array([[x, y, z] for x in (-h, h) for y in (-h, h) for z in (-h, h)])
    pc = c @ cMo[:3, :3].T + cMo[:3, 3]
    if np.any(pc[:, 2] <= 1e-3):
        return None
    return blob_from_points(K.project(pc), K.width, K.height)


# ------------------------------------------------------------------------------------------
# Arm: weighted damped least squares with height and orientation rows
# ------------------------------------------------------------------------------------------
@dataclass
class HandState:
    """Right-hand quantities at one encoder reading (torso frame)."""

    q: np.ndarray  # full model configuration
    thumb: np.ndarray  # thumb tip
    grasp: np.ndarray  # grasp point
    R: np.ndarray  # r_gripper orientation (wrist axes as columns)
    J_thumb: np.ndarray  # 3x5 linear Jacobian of the thumb tip
    J_grasp: np.ndarray  # 3x5 linear Jacobian of the grasp point
    J_w: np.ndarray  # 3x5 angular Jacobian
    q_arm: np.ndarray
    T_cam: np.ndarray  # bottom camera's optical frame


def hand_state(kin: NaoKinematics, q: np.ndarray, cfg: VirtualThumbConfig) -> HandState:
    """Forward kinematics and point Jacobians of the thumb tip and the grasp point."""
    kin.update(q)
    Tg = kin.pose(GRIPPER_FRAME)
    Jg = kin.jacobian(GRIPPER_FRAME, ARM, local=False)  # torso axes, at the frame origin
    Tt = kin.pose(cfg.thumb_frame)
    Jt = kin.jacobian(cfg.thumb_frame, ARM, local=False)
    grasp = Tg[:3, :3] @ np.asarray(cfg.grasp_point) + Tg[:3, 3]
    J_grasp = Jg[:3] - skew3(grasp - Tg[:3, 3]) @ Jg[3:]
    return HandState(
        q=q.copy(),
        thumb=Tt[:3, 3].copy(),
        grasp=grasp,
        R=Tg[:3, :3].copy(),
        J_thumb=Jt[:3].copy(),
        J_grasp=J_grasp,
        J_w=Jg[3:].copy(),
        q_arm=q[kin.index(ARM)],  # fancy indexing: already a copy
        T_cam=kin.pose(CAMERA_FRAME),  # pose() returns a fresh array
    )


@dataclass
class ArmCommand:
    qdot: np.ndarray
    at_limit: bool  # a joint limit cut the solution
    speed_clipped: bool  # the joint speed limit scaled it down
    residual: float  # weighted task residual of the solution (m/s-equivalent)


_ALL_FREE = {n: np.ones(n, dtype=bool) for n in range(1, 8)}
_any = np.logical_or.reduce  # = ndarray.any() of a 1-D bool array, without its Python wrapper
_WEIGHTS: dict[tuple[int, int], tuple[VirtualThumbConfig, tuple[np.ndarray, ...]]] = {}


def _arm_weights(cfg: VirtualThumbConfig, nj: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(row weights w, w as a column, mu^2 I) of `arm_velocities` (read-only), cached per config
    object (hashing the frozen config on every call cost more than the solve)."""
    hit = _WEIGHTS.get((id(cfg), nj))
    if hit is not None and hit[0] is cfg:
        return hit[1]
    w = np.array([1.0, 1.0, 1.0, cfg.wrist_z_weight, cfg.wrist_x_weight])
    damp = cfg.damping**2 * np.eye(nj)
    wcol = w[:, None]
    for a in (w, wcol, damp):
        a.setflags(write=False)
    if len(_WEIGHTS) > 64:
        _WEIGHTS.clear()
    _WEIGHTS[(id(cfg), nj)] = (cfg, (w, wcol, damp))  # (cfg kept: its id is not reused)
    return w, wcol, damp


def arm_velocities(
    hs: HandState,
    plane: TablePlane,
    v_plane: np.ndarray,
    height_target: float,
    cfg: VirtualThumbConfig,
    lower: np.ndarray,
    upper: np.ndarray,
    dt: float,
    v_normal_max: float | None = None,
) -> ArmCommand:
    """Right-arm joint velocities for a thumb velocity ``v_plane`` (2D, in the table-parallel
    plane's basis), the grasp point's height regulated to ``height_target`` along the table normal,
    and the grasping orientation (wrist z and x axes horizontal: z . n = 0 holds the fingers and the
    thumb side by side, x . n = 0, softer, keeps the fingers pointing level).

    Weighted damped least squares over the 5 arm joints,
    ``qdot = argmin sum_i w_i (a_i qdot - b_i)^2 + mu^2 |qdot|^2``; then joint limits (a joint
    that would pass its limit within one period is held at the limit's margin and the others
    re-solved) and the speed limit (`clip_joint_velocities`, direction kept)."""
    n = plane.normal
    E = plane.basis
    R = hs.R
    z, x = R[:, 2], R[:, 0]
    h = float(hs.grasp @ n) - plane.offset  # plane.height(hs.grasp)
    vn = cfg.height_gain * (height_target - h)
    vmax = cfg.cart_speed_max if v_normal_max is None else v_normal_max
    vn = float(min(max(vn, -vmax), vmax))
    L = cfg.orientation_length_m
    J_w = hs.J_w
    A = np.empty((5, J_w.shape[1]))
    A[:2] = E.T @ hs.J_thumb
    A[2] = n @ hs.J_grasp
    A[3] = cross3(z, n) @ J_w * L
    A[4] = cross3(x, n) @ J_w * L
    v_plane = np.asarray(v_plane, dtype=float)
    b = np.array(
        [
            v_plane[0],
            v_plane[1],
            vn,
            -cfg.orientation_gain * float(z @ n) * L,
            -cfg.orientation_gain * float(x @ n) * L,
        ]
    )
    nj = A.shape[1]
    w, wcol, damp = _arm_weights(cfg, nj)
    lo = lower + cfg.joint_limit_margin
    hi = upper - cfg.joint_limit_margin
    free = _ALL_FREE[nj].copy() if nj in _ALL_FREE else np.ones(nj, dtype=bool)
    at_limit = False
    for k in range(nj):
        if k == 0:
            # Every joint free. (A[:, free] would be a Fortran-ordered copy: so is this one, so
            # that the products keep the summation order of the general case below.)
            Af = np.asfortranarray(A)
            qdot = solve(Af.T @ (wcol * Af) + damp, Af.T @ (w * b))
        else:
            Af = A[:, free]
            bf = b - A[:, ~free] @ qdot[~free]
            H = Af.T @ (wcol * Af) + cfg.damping**2 * np.eye(Af.shape[1])
            qdot[free] = solve(H, Af.T @ (w * bf))
        nxt = hs.q_arm + qdot * dt
        bad = free & ((nxt < lo) | (nxt > hi))
        if not _any(bad):
            break
        at_limit = True
        qdot[bad] = (np.clip(nxt[bad], lo[bad], hi[bad]) - hs.q_arm[bad]) / dt
        free &= ~bad
        if not _any(free):
            break
    qdot, clipped = clip_joint_velocities(qdot, cfg.joint_speed_max)
    residual = math.sqrt(float((w * (A @ qdot - b) ** 2).sum()))
    return ArmCommand(qdot, at_limit, clipped, residual)


def orientation_error_deg(hs: HandState, plane: TablePlane) -> float:
    """Largest tilt of the wrist z or x axis out of the table-parallel plane (deg)."""
    n = plane.normal
    return float(np.degrees(np.arcsin(min(1.0, max(abs(hs.R[:, 2] @ n), abs(hs.R[:, 0] @ n))))))


# ------------------------------------------------------------------------------------------
# The method
# ------------------------------------------------------------------------------------------
class _Outcome(Exception):
    """Internal: a declared failure ends the run."""

    def __init__(self, outcome: str, reason: str) -> None:
        super().__init__(reason)
        self.outcome = outcome
        self.reason = reason


class VirtualThumbMethod:
    """Paper 000's grasp: virtual-thumb 2D visual servoing with a constant interaction matrix."""

    name = "virtual-thumb"

    def __init__(self, config: VirtualThumbConfig | None = None) -> None:
        self.config = config or VirtualThumbConfig()

    # -- public ---------------------------------------------------------------------------
    def run(self, robot: NaoRobot, kin: NaoKinematics, ctx: MethodContext) -> MethodResult:
        run = _Run(self.config, robot, kin, ctx)
        return run.execute()


class _Run:
    """State of one execution of the method (one trial)."""

    def __init__(
        self, cfg: VirtualThumbConfig, robot: NaoRobot, kin: NaoKinematics, ctx: MethodContext
    ) -> None:
        self.cfg, self.robot, self.kin, self.ctx = cfg, robot, kin, ctx
        self.K = robot.intrinsics(cfg.camera, cfg.resolution)
        self.dt = robot.control_period
        iarm = kin.index(ARM)
        self.lower, self.upper = kin.lower[iarm], kin.upper[iarm]
        self.plane: TablePlane | None = None
        self.L_hat: np.ndarray | None = None
        self.phase = "start"
        self.timing: dict[str, list[float]] = {
            "image": [],
            "perception": [],
            "goal": [],
            "control": [],
            "physics": [],
        }
        self.converge_time: float | None = None
        self.final_error: float | None = None
        self.extra: dict[str, Any] = {"perception": ctx.perception}
        self._sstar: np.ndarray | None = None
        self._fit: tuple[np.ndarray, float, float] | None = None
        self._fit_key: tuple[int, int, int, int] | None = None
        self._fit_C: np.ndarray | None = None
        self._last_blob: Blob | None = None
        self._frame: np.ndarray | None = None
        self._detector = BlobDetector(cfg.blob)  # detect_blob's answers, on an ROI when it can
        self._view_hs: HandState | None = None  # the hand state self._view_cache was built for
        self._view_cache: CameraView | None = None

    # -- robot helpers ----------------------------------------------------------------------
    def _hand(self) -> HandState:
        q = self.kin.full_configuration(self.robot.joint_names, self.robot.get_angles())
        return hand_state(self.kin, q, self.cfg)

    def _view(self, hs: HandState) -> CameraView:
        if hs is not self._view_hs:  # one camera view per encoder reading
            self._view_hs, self._view_cache = hs, CameraView(hs.T_cam, self.K)
        assert self._view_cache is not None
        return self._view_cache

    def _wait(self) -> None:
        t0 = time.perf_counter()
        self.robot.wait_cycle()
        self.timing["physics"].append(time.perf_counter() - t0)
        if self.robot.time > self.ctx.sim_time_budget_s:
            raise _Outcome("timeout", f"sim time budget {self.ctx.sim_time_budget_s} s exceeded")

    def _perceive(self) -> Blob | None:
        """One camera frame and its blob (vision) or the cube's projected corners (oracle)."""
        t0 = time.perf_counter()
        ctx = self.ctx
        if (
            ctx.perception == "oracle"
            and ctx.save_frame is None
            and ctx.video_frame is None
            and hasattr(self.robot, "skip_image")
        ):
            # The oracle's box does not need the image, and no frame is kept: not rendered (the
            # simulated camera still draws its noise: the same random stream).
            self.robot.skip_image(self.cfg.camera, self.cfg.resolution)
            img = None
        else:
            img = self.robot.get_image(self.cfg.camera, self.cfg.resolution)
        t1 = time.perf_counter()
        if self.ctx.perception == "oracle":
            if self.ctx.oracle_cube_in_camera is None:
                raise ValueError("perception 'oracle' needs ctx.oracle_cube_in_camera")
            blob = blob_from_oracle(self.ctx.oracle_cube_in_camera(), self.K, self.ctx.cube_size)
        else:
            blob = self._detector.detect(img)
        t2 = time.perf_counter()
        self.timing["image"].append(t1 - t0)
        self.timing["perception"].append(t2 - t1)
        self._frame = img
        return blob

    def _annotate(self, blob: Blob | None, hs: HandState, s: np.ndarray | None) -> np.ndarray:
        assert self._frame is not None and self.plane is not None
        view = self._view(hs)
        vt = self.plane.project(hs.thumb)
        tip = view.project(vt + 0.05 * self.plane.normal)
        return annotate_frame(
            self._frame,
            blob=blob,
            virtual_thumb=s,
            normal_tip=tip,
            goal=self._sstar if self.phase == "servo" else None,
            bottom_centre=None if blob is None else blob.bottom_centre,
            label=f"{self.phase}{'  ORACLE' if self.ctx.perception == 'oracle' else ''}",
        )

    def _record(self, hs: HandState, **row: Any) -> None:
        base = {"t": self.robot.time, "phase": self.phase}
        base.update(row)
        base.update(zip(ARM, hs.q_arm.tolist(), strict=True))
        self.ctx.trace.add(**base)

    def _video(self, blob: Blob | None, hs: HandState, s: np.ndarray | None) -> None:
        if self.ctx.video_frame is not None and self._frame is not None:
            marks = None
            if self.plane is not None:
                # Fig. 1(a): the plane the hand moves in (parallel to the table, through the
                # grasp point), the thumb (green) and the virtual thumb (orange).
                marks = {
                    "plane": (hs.grasp, self.plane.normal, 0.06),
                    "points": [
                        (hs.thumb, (0.1, 0.8, 0.1, 1.0)),
                        (self.plane.project(hs.thumb), (1.0, 0.55, 0.0, 1.0)),
                    ],
                }
            self.ctx.video_frame(self._annotate(blob, hs, s), marks)

    def _virtual_thumb(self, hs: HandState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(s, V_thumb, G): the virtual thumb's pixel and the table projections of the thumb tip
        and the grasp point."""
        assert self.plane is not None
        vt = self.plane.project(hs.thumb)
        G = self.plane.project(hs.grasp)
        return self._view(hs).project(vt), vt, G

    # -- phases -----------------------------------------------------------------------------
    def execute(self) -> MethodResult:
        try:
            self._start()
            self._move_to_servo_height()
            self._explore()
            self._servo()
            self._descend()
            self._close()
            self._lift()
            outcome = None
        except _Outcome as o:
            outcome = o.outcome
            self.extra["reason"] = o.reason
        for k, v in self.timing.items():  # median per control step (s); wall clock, *_wall_s
            self.extra[f"{k}_step_median_wall_s"] = float(np.median(v)) if v else None
        if self.L_hat is not None:
            self.extra["L_hat"] = self.L_hat.tolist()
        if self.plane is not None:
            self.extra["table_normal_torso"] = [float(v) for v in self.plane.normal]
            self.extra["table_offset_m"] = float(self.plane.offset)
        return MethodResult(
            declared_outcome=outcome,
            converge_time_s=self.converge_time,
            final_error_px=self.final_error,
            extra=self.extra,
        )

    def _start(self) -> None:
        """Head to the grasping view, hand open, settle; then the table plane (paper 000's
        parallel-planes estimate), averaged over the encoder readings of the last
        ``plane_samples`` control periods of the settling to reduce their noise."""
        cfg, robot = self.cfg, self.robot
        self.phase = "start"
        robot.set_angles(HEAD, np.array([cfg.head_yaw, cfg.head_pitch]), cfg.head_speed_fraction)
        robot.open_hand("R")
        n_settle = max(1, int(round(cfg.settle_s / self.dt)))
        qs = []
        for i in range(n_settle):
            self._wait()
            if i >= n_settle - max(1, cfg.plane_samples):  # one reading per control period
                qs.append(self.kin.full_configuration(robot.joint_names, robot.get_angles()))
        self.plane = TablePlane.from_encoders(self.kin, np.mean(qs, axis=0), self.ctx.table_height)
        hs = self._hand()
        blob = self._perceive()
        s, _, _ = self._virtual_thumb(hs)
        self._record(hs, s_u=s[0], s_v=s[1])
        self._video(blob, hs, s)
        if blob is None:
            # Confirm over a few frames before giving up (the arm may be passing in front).
            for _ in range(cfg.lost_frames - 1):
                self._wait()
                blob = self._perceive()
                if blob is not None:
                    break
            if blob is None:
                raise _Outcome("lost_target", "no blob in the start view")

    def _cartesian_move(
        self,
        target_plane: np.ndarray,
        height: float,
        timeout_s: float,
        pos_tol: float,
        speed_max: float,
        normal_speed_max: float,
        name: str,
        require: bool = True,
        stop_when_blocked: bool = False,
    ) -> HandState:
        """Move the thumb tip to in-plane coordinates ``target_plane`` (basis ``plane.basis``)
        and the grasp point to ``height`` above the table, in the grasping orientation."""
        assert self.plane is not None
        cfg = self.cfg
        t_end = self.robot.time + timeout_s
        E = self.plane.basis
        history: list[tuple[float, float]] = []  # (time, distance to target)
        while True:
            t0 = time.perf_counter()
            hs = self._hand()
            xy = E.T @ hs.thumb
            dxy = np.asarray(target_plane) - xy
            h_grasp = float(self.plane.height(hs.grasp))
            dh = height - h_grasp
            ori = orientation_error_deg(hs, self.plane)
            done = norm(dxy) < pos_tol and abs(dh) < pos_tol and ori < cfg.orientation_tol_deg
            self.timing["control"].append(time.perf_counter() - t0)
            if done:
                return hs
            dist = float(np.hypot(norm(dxy), dh))
            history.append((self.robot.time, dist))
            while history and history[0][0] < self.robot.time - cfg.blocked_s:
                history.pop(0)
            if (
                stop_when_blocked
                and self.robot.time > t_end - timeout_s + cfg.blocked_s
                and history[0][1] - dist < cfg.blocked_m
            ):
                # Blocked (palm or finger on the table or the cube): stop pushing, and bring the
                # command back to the measured arm angles so that it does not wind up.
                self.robot.set_angles(ARM, hs.q_arm, 1.0)
                self.extra[f"{name}_blocked_m"] = dist
                return hs
            if self.robot.time > t_end:
                if require:
                    raise _Outcome(
                        "unreachable",
                        f"{name}: hand not at target after {timeout_s} s "
                        f"(in-plane {norm(dxy) * 1e3:.1f} mm, height {dh * 1e3:.1f} mm,"
                        f" orientation {ori:.1f} deg)",
                    )
                return hs
            t0 = time.perf_counter()
            v = cfg.cart_gain * dxy
            nv = norm(v)
            if nv > speed_max:
                v *= speed_max / nv
            cmd = arm_velocities(
                hs, self.plane, v, height, cfg, self.lower, self.upper, self.dt, normal_speed_max
            )
            self.robot.set_velocities(ARM, cmd.qdot)
            self.timing["control"].append(time.perf_counter() - t0)
            if self.ctx.video_frame is not None:
                blob = self._perceive()
                s, _, _ = self._virtual_thumb(hs)
                self._video(blob, hs, s)
            self._record(hs, height_m=h_grasp, ori_deg=ori)
            self._wait()

    def _move_to_servo_height(self) -> None:
        """From SitReady, bring the grasp point to the servo height above the estimated table
        plane, straight along its normal, in the grasping orientation (encoders + kinematics +
        plane only)."""
        assert self.plane is not None
        self.phase = "approach"
        hs = self._hand()
        xy = self.plane.basis.T @ hs.thumb
        self._hs_servo = self._cartesian_move(
            xy,
            self.cfg.servo_height_m,
            self.cfg.move_timeout_s,
            self.cfg.position_tol_m,
            self.cfg.cart_speed_max,
            self.cfg.cart_speed_max,
            "approach",
        )

    def _explore(self) -> None:
        """Paper 000: "a constant interaction matrix, estimated by a few exploratory movements,
        observing the changes of s". Displacements of +/- explore_step along both in-plane axes;
        the displacements are measured (encoders) rather than assumed, and L is the least-squares
        fit ``ds = L dx`` over the centred samples."""
        assert self.plane is not None
        cfg = self.cfg
        self.phase = "explore"
        E = self.plane.basis
        hs = self._hand()
        x0 = E.T @ hs.thumb
        d = cfg.explore_step_m
        X, S = [], []
        targets = [x0, x0 + [d, 0], x0 - [d, 0], x0, x0 + [0, d], x0 - [0, d], x0]
        for tgt in targets:
            hs = self._cartesian_move(
                tgt,
                cfg.servo_height_m,
                cfg.explore_timeout_s,
                cfg.explore_settle_tol_m,
                cfg.cart_speed_max,
                cfg.cart_speed_max,
                "explore",
                require=False,
            )
            s, _, _ = self._virtual_thumb(hs)
            X.append(E.T @ hs.thumb)
            S.append(s)
        X, S = np.array(X), np.array(S)
        Xc, Sc = X - X.mean(0), S - S.mean(0)
        if np.linalg.matrix_rank(Xc, tol=1e-3 * d) < 2:
            raise _Outcome("unreachable", "exploratory movements did not move the hand")
        Lt, *_ = np.linalg.lstsq(Xc, Sc, rcond=None)  # Sc = Xc L^T
        self.L_hat = Lt.T
        self.extra["explore_fit_rms_px"] = float(np.sqrt(np.mean((Sc - Xc @ Lt) ** 2)))

    def _footprint(self, blob: Blob, view: CameraView) -> np.ndarray | None:
        """C(b): the table point under the cube's centre (torso frame), from the box's bottom
        line: ``goal_model = "fit"`` fits a cube resting on the plane to the bottom line's ends
        and height (warm-started from the last frame), ``"ray"`` (and the fit's fallback) steps
        ``footprint_factor x cube size`` beyond the bottom-line centre's ray."""
        assert self.plane is not None
        cfg, a = self.cfg, self.ctx.cube_size
        if self._fit_key is not None and self._fit_key == blob.bbox:
            return self._fit_C  # same box as last frame (the head does not move): same C
        C = footprint_centre(blob.bottom_centre, view, self.plane, a, cfg.footprint_factor)
        if C is not None and cfg.goal_model == "fit":
            E = self.plane.basis
            fit = None
            if self._fit is not None:  # warm start: one yaw, from the last solution
                fit = fit_footprint(
                    blob, view, self.plane, a, self._fit[0], (self._fit[1],), iterations=4
                )
            if fit is None or fit[2] > max(cfg.fit_max_rms_px, self._fit[2] + 0.5):
                fit = fit_footprint(blob, view, self.plane, a, E.T @ C)
            if fit is not None and fit[2] <= cfg.fit_max_rms_px:
                self._fit = fit
                C = self.plane.offset * self.plane.normal + E @ fit[0]
        self._fit_key, self._fit_C = blob.bbox, C
        return C

    def _goal(self, blob: Blob, hs: HandState) -> tuple[np.ndarray, np.ndarray]:
        """(s*, offset) from the blob: s* = b + o(q, b), see the module docstring."""
        assert self.plane is not None
        view = self._view(hs)
        b = blob.bottom_centre
        C = self._footprint(blob, view)
        if C is None:
            raise _Outcome("lost_target", "blob above the horizon of the table plane")
        vt = self.plane.project(hs.thumb)
        G = self.plane.project(hs.grasp)
        sstar = view.project(C + vt - G)
        return sstar, sstar - b

    def _servo(self) -> None:
        """Paper 000's visual servo: e = s - s*, v_h = -lambda L^+ e in the table-parallel plane,
        20 Hz, until ||e|| < converge_px for converge_frames frames."""
        assert self.plane is not None and self.L_hat is not None
        cfg, robot = self.cfg, self.robot
        self.phase = "servo"
        L_pinv = np.linalg.pinv(self.L_hat)
        lost = 0
        below = 0
        below_since: float | None = None
        best = np.inf
        best_t = robot.time
        limit_run = 0
        first = True
        t_servo = robot.time
        # The servo acts on the last detected blob only: without one the hand holds still (and
        # converges on no frame); lost_frames in a row -> lost_target. Recorded like mbt's
        # coasting: the longest run of servo frames without a blob, and the share with one.
        n_frames = n_blob = 0
        self.extra["longest_coast_s"] = 0.0
        while True:
            blob = self._perceive()
            t0 = time.perf_counter()
            hs = self._hand()
            s, _, _ = self._virtual_thumb(hs)
            t_kin = time.perf_counter() - t0
            offset = np.full(2, np.nan)
            n_frames += 1
            n_blob += int(blob is not None)
            self.extra["confirmed_share"] = n_blob / n_frames
            if blob is None:
                lost += 1
                run_s = round(lost * self.dt, 3)
                self.extra["longest_coast_s"] = max(self.extra["longest_coast_s"], run_s)
                if lost >= cfg.lost_frames:
                    raise _Outcome("lost_target", f"no blob for {lost} consecutive frames")
            else:
                lost = 0
                tg = time.perf_counter()
                self._sstar, offset = self._goal(blob, hs)
                self.timing["goal"].append(time.perf_counter() - tg)
                self._last_blob = blob
            t0 = time.perf_counter()
            if self._sstar is None:  # no goal yet: hold still until a blob or lost_frames
                robot.set_velocities(ARM, np.zeros(len(ARM)))
                self._record(hs, s_u=s[0], s_v=s[1], blob_area=None)
                self._wait()
                continue
            e = s - self._sstar
            en = norm(e)
            self.final_error = en
            if en < cfg.converge_px and blob is not None:  # converged on frames that saw the cube
                if below == 0:
                    below_since = robot.time
                below += 1
            else:
                below = 0
            if blob is None:
                v = np.zeros(2)  # hold still while the target is not seen
            else:
                v = -cfg.servo_gain * (L_pinv @ e)
                nv = norm(v)
                if nv > cfg.servo_speed_max:
                    v *= cfg.servo_speed_max / nv
            cmd = arm_velocities(
                hs, self.plane, v, cfg.servo_height_m, cfg, self.lower, self.upper, self.dt
            )
            self.timing["control"].append(time.perf_counter() - t0 + t_kin)
            b = blob.bottom_centre if blob is not None else (np.nan, np.nan)
            self._record(
                hs,
                s_u=s[0], s_v=s[1],
                sstar_u=self._sstar[0], sstar_v=self._sstar[1],
                e_u=e[0], e_v=e[1], e_norm=en,
                b_u=b[0], b_v=b[1], offset_u=offset[0], offset_v=offset[1],
                blob_area=None if blob is None else blob.area,
                height_m=float(self.plane.height(hs.grasp)),
                at_limit=cmd.at_limit,
            )  # fmt: skip
            if first and self.ctx.save_frame is not None:
                self.ctx.save_frame("servo_start", self._annotate(blob, hs, s))
                first = False
            self._video(blob, hs, s)
            if below >= cfg.converge_frames:
                assert below_since is not None
                self.converge_time = below_since - t_servo
                self.extra["servo_start_s"] = t_servo
                self.extra["servo_converged_at_s"] = below_since
                if self.ctx.save_frame is not None:
                    self.ctx.save_frame("servo_end", self._annotate(blob, hs, s))
                self.extra["servo_end_goal_px"] = [float(v) for v in self._sstar]
                return
            # Progress and reachability.
            if en < best - cfg.stall_px:
                best, best_t = en, robot.time
            limit_run = limit_run + 1 if cmd.at_limit else 0
            if robot.time - best_t > cfg.stall_s:
                self._save_end(blob, hs, s)
                raise _Outcome(
                    "unreachable", f"servo made no progress for {cfg.stall_s} s (|e| {en:.1f} px)"
                )
            if limit_run >= cfg.limit_frames and en > 2 * cfg.converge_px:
                self._save_end(blob, hs, s)
                raise _Outcome("unreachable", f"arm at its limits for {limit_run} frames")
            robot.set_velocities(ARM, cmd.qdot)
            try:
                self._wait()
            except _Outcome:
                self._save_end(blob, hs, s)
                raise

    def _save_end(self, blob: Blob | None, hs: HandState, s: np.ndarray) -> None:
        if self.ctx.save_frame is not None and self._frame is not None:
            self.ctx.save_frame("servo_end", self._annotate(blob, hs, s))

    def _descend(self) -> None:
        """Descend along the estimated table normal to the grasp height, the in-plane position
        held; stop early if the hand is blocked."""
        assert self.plane is not None
        cfg = self.cfg
        self.phase = "descend"
        hs = self._hand()
        xy = self.plane.basis.T @ hs.thumb
        hs = self._cartesian_move(
            xy,
            cfg.grasp_height_m,
            cfg.descend_timeout_s,
            cfg.descend_tol_m,
            cfg.cart_speed_max,
            cfg.descend_speed_max,
            "descend",
            require=False,
            stop_when_blocked=True,
        )
        self.extra["grasp_height_m"] = float(self.plane.height(hs.grasp))

    def _close(self) -> None:
        self.phase = "close"
        self.robot.set_velocities(ARM, np.zeros(len(ARM)))
        self.robot.close_hand("R")
        for _ in range(max(1, int(round(self.cfg.close_s / self.dt)))):
            hs = self._hand()
            self._record(hs, hand=float(self.robot.hand_opening("R")))
            if self.ctx.video_frame is not None:
                blob = self._perceive()
                s, _, _ = self._virtual_thumb(hs)
                self._video(blob, hs, s)
            self._wait()

    def _lift(self) -> None:
        assert self.plane is not None
        cfg = self.cfg
        self.phase = "lift"
        self.extra["grasp_time_s"] = self.robot.time  # time to grasp: trial start to lift start
        hs = self._hand()
        xy = self.plane.basis.T @ hs.thumb
        h = float(self.plane.height(hs.grasp)) + cfg.lift_m
        self._cartesian_move(
            xy,
            h,
            cfg.lift_timeout_s,
            cfg.position_tol_m,
            cfg.cart_speed_max,
            cfg.lift_speed_max,
            "lift",
            require=False,
        )
