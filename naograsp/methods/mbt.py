"""Model-based-tracking (MBT) 3D visual servoing grasp (paper 001, eqs. 3-10, Tables I-II).

Three tasks run in parallel at the camera rate (20 Hz), each ``q̇ = (L_s J)⁺ ė`` (eq. 3) with
``ė`` from one gain law (eq. 4, 5 or 7, ``--gain``), saturated with ``clip_joint_velocities``:

* **visibility** (HeadYaw, HeadPitch): ``s = (x, y)``, the normalised image coordinates of the
  cube centre ``^cT_o``, ``s* = 0``, ``L_s`` eq. 9, ``J`` the LOCAL Jacobian of
  ``CameraBottom_optical_frame``;
* **pre-grasp**, then **grasp** (right arm, 5 joints): ``s = (t, θu)`` of the relative pose of the
  desired frame in the grasp control frame (``^CM_D``, ``methods.mbt_tasks``), 4 DOF (x, y, z, yaw)
  = ``PoseFeature`` rows ``XYZ_YAW``, ``L_s`` eq. 10, ``J`` the LOCAL Jacobian of the control
  frame. The fifth arm DOF keeps the wrist z axis horizontal, in the null space of the task.

Targets: every frame, the pose source's ``^cM_o`` composed with the camera pose from encoders and
kinematics gives the cube in the torso frame; the grasp frame is the cube centre raised by
``grasp.height_offset_m`` along the table normal, fingers horizontal along a yaw fixed once at
t = 0 (``grasp.yaw_rule``); pre-grasp = the same raised by 5 cm. Pre-grasp switches to grasp when
its error is below its e_inf (Table I, metres and degrees); the hand closes when the grasp error
is below the grasp e_inf and (``servo.wait_for_visibility``) the visibility task has converged;
then a Cartesian lift through the same Jacobian.

Acting only on poses the image confirmed. Vision: the tracker starts from the user's clicks
and PnP (``perception.pose_source``; too few clickable model points: ``lost_target`` at t = 0)
and nothing moves until it has *confirmed* a pose: passed its own tests on the image (enough good
moving-edge sites, good-site fraction, robust residual, pose jump; ``TrackerConfig``); none within
``servo.confirm_timeout_s``: ``lost_target``. Afterwards a frame's pose is confirmed when the
tracker passes those tests and the pose is near the last confirmed one (``servo.gate_*``; the
cube does not move before the hand closes; in grasp: near the one at the end of pre-grasp).
Otherwise the tasks *coast*: they act on the last confirmed pose (torso frame) seen from the
current camera pose (encoders + kinematics), and the tracker is restarted from the predicted pose
(the last confirmed one; in grasp the clear-view one); a stretch of unconfirmed frames longer than
``servo.max_coast_<phase>_s`` stops the robot and is ``lost_target``. Phase switches and closing
the hand happen on confirmed frames only. The record gives the longest stretch (``longest_coast_s``, per phase too) and
the share of servo frames on a pose confirmed that frame (``confirmed_share``). In the grasp
phase (the hand occludes the cube) the target's orientation is the one estimated at the end of
pre-grasp. Once the hand closes, the cube moves with it: no gate, and the head moves only on
confirmed poses.

What is measured: the convergence time of each task (``control.convergence_time``, relative to
the task's own start; arm tasks: the later of the metres and degrees criteria). Each task's log
ends where it hands over (pre-grasp at the switch, grasp when converged, visibility when the hand
starts closing).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from naograsp.control import (
    XYZ_YAW,
    PointFeature,
    PoseFeature,
    Task,
    clip_joint_velocities,
    convergence_time,
    gain_from_task_config,
)
from naograsp.control.linalg import norm, pinv
from naograsp.kinematics.model import HEAD_CHAIN, NaoKinematics, arm_joints
from naograsp.methods import mbt_tasks as mt
from naograsp.methods.base import MethodContext, MethodResult
from naograsp.paths import CONFIGS_DIR
from naograsp.perception.camera import CameraIntrinsics
from naograsp.perception.edges import TrackerConfig, pose_distance
from naograsp.perception.pose_source import (
    InitialisationFailed,
    OraclePoseSource,
    PoseEstimate,
    PoseSource,
    TrackerPoseSource,
)
from naograsp.robot.interface import NaoRobot
from naograsp.robot.nao_model import max_velocities

DEFAULT_TOML = CONFIGS_DIR / "mbt.toml"
GAIN_KINDS = ("exponential", "switching", "adaptive")


# ------------------------------------------------------------------------------------------------
# Configuration (mirrors configs/mbt.toml)
# ------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _TaskGains:
    """The gain fields every ``[tasks.*]`` table has (eq. 4, 5, 7)."""

    lam: float
    lam0: float
    lam1: float
    adaptive_a: float
    adaptive_b: float

    def gain_params(self) -> dict[str, float]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class VisibilityTaskConfig(_TaskGains):
    """``[tasks.visibility]``: norms of the normalised-image-coordinate error."""

    e0: float
    e_inf: float
    e_lim: float


@dataclass(frozen=True)
class ArmTaskConfig(_TaskGains):
    """``[tasks.pregrasp]`` / ``[tasks.grasp]``: translation norm (m) and yaw (deg)."""

    e0_m: float
    e0_deg: float
    e_inf_m: float
    e_inf_deg: float
    e_lim_m: float


@dataclass(frozen=True)
class ServoConfig:
    camera: str = "CameraBottom"
    resolution: str = "320x240"
    saturate: bool = True
    velocity_limit_fraction: float = 1.0
    damping: float = 0.0
    roll_gain: float = 1.2
    roll_damping: float = 0.1
    wait_for_visibility: bool = True
    visibility_wait_max_s: float = 45.0
    confirm_timeout_s: float = 1.0
    max_coast_pregrasp_s: float = 0.25
    max_coast_grasp_s: float = 2.0
    max_coast_hold_s: float = 2.0
    coast_when_lost: bool = True
    coast_in_pregrasp: bool = True
    restart_on_gate: bool = True
    gate_m: float = 0.01
    gate_deg: float = 10.0
    freeze_orientation_in_grasp: bool = True
    arm_phase_timeout_s: float = 25.0
    start_head_rad: tuple[float, ...] = (
        -0.57,
        0.11,
    )  # absolute (yaw, pitch) before the tasks; () = as is
    initial_head_offset_rad: tuple[float, float] = (0.0, 0.0)
    initial_arm_angles: tuple[float, ...] = ()  # right arm (SP, SR, EY, ER, WY) before the tasks


@dataclass(frozen=True)
class TrackerSection:
    click_points: str = "corners"
    click_sigma_px: float = 1.5
    config: tuple[tuple[str, Any], ...] = ()  # TrackerConfig overrides, as (field, value) pairs

    def tracker_config(self) -> TrackerConfig:
        return TrackerConfig(**dict(self.config))


@dataclass(frozen=True)
class GraspConfig:
    grasp_point_in_gripper: tuple[float, float, float] = (0.038, 0.0, -0.012)
    height_offset_m: float = 0.012
    yaw_rule: str = "level"
    yaw_offset_deg: float = 20.0
    reach_tolerance_m: float = 0.005
    pregrasp_height_m: float = 0.05
    pregrasp_yaw_offset_deg: float = 0.0
    settle_error_m: float = 0.008
    settle_s: float = 2.0
    normal_source: str = "cube"
    close_time_s: float = 1.2
    lift_height_m: float = 0.05
    lift_speed_m_s: float = 0.04
    lift_timeout_s: float = 4.0
    lift_posture_gain: float = 2.0


@dataclass(frozen=True)
class MbtConfig:
    """The method's configuration: ``configs/mbt.toml`` ([tasks.*] = Table I + chosen λ1, a, b;
    [servo], [tracker], [grasp] = this implementation's choices)."""

    visibility: VisibilityTaskConfig
    pregrasp: ArmTaskConfig
    grasp_task: ArmTaskConfig
    servo: ServoConfig = field(default_factory=ServoConfig)
    tracker: TrackerSection = field(default_factory=TrackerSection)
    grasp: GraspConfig = field(default_factory=GraspConfig)

    @classmethod
    def from_toml(cls, path: Path | str = DEFAULT_TOML) -> MbtConfig:
        return cls.from_dict(tomllib.loads(Path(path).read_text()), base=None)

    @classmethod
    def default(cls) -> MbtConfig:
        return cls.from_toml(DEFAULT_TOML)

    @classmethod
    def from_dict(
        cls, data: dict[str, Any], base: dict[str, Any] | None | str = "default"
    ) -> MbtConfig:
        """Build from a dict shaped like ``configs/mbt.toml``.

        By default ``data`` is merged (recursively) over ``configs/mbt.toml``, so a user's
        ``[mbt]`` section only needs the keys it changes; ``base=None`` takes ``data`` as complete.
        Unknown keys raise ValueError."""
        if base == "default":
            base = tomllib.loads(DEFAULT_TOML.read_text())
        d = _merge(base or {}, data)
        known = {"tasks", "servo", "tracker", "grasp"}
        _no_unknown("mbt", d, known)
        tasks = d.get("tasks", {})
        _no_unknown("tasks", tasks, {"visibility", "pregrasp", "grasp"})
        try:
            vis = VisibilityTaskConfig(**tasks["visibility"])
            pre = ArmTaskConfig(**tasks["pregrasp"])
            gr = ArmTaskConfig(**tasks["grasp"])
        except (KeyError, TypeError) as e:
            raise ValueError(f"mbt.tasks: {e}") from None
        servo = _section(ServoConfig, "servo", d.get("servo", {}))
        tr = dict(d.get("tracker", {}))
        tcfg = tr.pop("config", {}) or {}
        valid = {f.name for f in dataclasses.fields(TrackerConfig)}
        _no_unknown("tracker.config", tcfg, valid)
        tracker = _section(TrackerSection, "tracker", tr)
        tracker = dataclasses.replace(tracker, config=tuple(sorted(tcfg.items())))
        grasp = _section(GraspConfig, "grasp", d.get("grasp", {}))
        if grasp.yaw_rule not in ("level", "cube"):
            raise ValueError(
                f"mbt.grasp.yaw_rule must be 'level' or 'cube', got {grasp.yaw_rule!r}"
            )
        if grasp.normal_source not in ("cube", "feet"):
            raise ValueError(
                f"mbt.grasp.normal_source must be 'cube' or 'feet', got {grasp.normal_source!r}"
            )
        return cls(vis, pre, gr, servo=servo, tracker=tracker, grasp=grasp)

    def replace(self, **sections: dict[str, Any]) -> MbtConfig:
        """Copy with some fields of the sections changed: ``cfg.replace(servo={"saturate": False})``."""
        out = self
        for name, changes in sections.items():
            out = dataclasses.replace(
                out, **{name: dataclasses.replace(getattr(out, name), **changes)}
            )
        return out


def _merge(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    out = dict(a)
    for k, v in b.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _no_unknown(where: str, d: dict[str, Any], known: set[str]) -> None:
    extra = set(d) - known
    if extra:
        raise ValueError(f"mbt.{where}: unknown key(s) {sorted(extra)}; known: {sorted(known)}")


def _section(cls, name: str, d: dict[str, Any]):
    fields = {f.name: f for f in dataclasses.fields(cls)}
    _no_unknown(name, d, set(fields))
    kw = {}
    for k, v in d.items():
        kw[k] = tuple(v) if isinstance(v, list) else v
    return cls(**kw)


# ------------------------------------------------------------------------------------------------
# The method
# ------------------------------------------------------------------------------------------------

PHASE_PREGRASP, PHASE_GRASP, PHASE_HOLD = "pregrasp", "grasp", "hold"
PHASE_CLOSE, PHASE_LIFT = "close", "lift"
SERVO_PHASES = (PHASE_PREGRASP, PHASE_GRASP, PHASE_HOLD)
HEAD = HEAD_CHAIN
ARM = arm_joints("R")


# Trace columns of the arm tasks, per prefix: the error rows, the translation norm and the gain.
_ARM_ROW_KEYS = {
    p: tuple(f"{p}_{c}" for c in ("ex", "ey", "ez", "eyaw", "norm_m", "lam"))
    for p in ("pre", "grasp")
}


class _TaskLog:
    """Times and error norms of one task, from its start to its end (for convergence times)."""

    def __init__(self) -> None:
        self.t: list[float] = []
        self.norm: list[float] = []  # visibility: ‖(x, y)‖; arm: translation norm (m)
        self.ang: list[float] = []  # arm: |θu_z| (rad)

    @property
    def t_start(self) -> float | None:
        return self.t[0] if self.t else None

    def add(self, t: float, norm: float, ang: float = 0.0) -> None:
        self.t.append(t)
        self.norm.append(norm)
        self.ang.append(ang)

    def convergence(self, e_inf: float, e_inf_ang: float | None = None) -> float | None:
        """``control.convergence_time`` relative to the task start; with an angle criterion, the
        later of the two."""
        if not self.t:
            return None
        tc = convergence_time(self.t, self.norm, e_inf)
        if tc is not None and e_inf_ang is not None:
            ta = convergence_time(self.t, self.ang, e_inf_ang)
            tc = None if ta is None else max(tc, ta)
        return None if tc is None else tc - self.t[0]


class MbtMethod:
    """``GraspMethod`` "mbt": tracker (or oracle) + visibility, pre-grasp, grasp tasks, gain law
    ``gain_kind`` (exponential | switching | adaptive) on every task."""

    name = "mbt"

    def __init__(self, config: MbtConfig | None = None, gain_kind: str = "exponential") -> None:
        if gain_kind not in GAIN_KINDS:
            raise ValueError(f"unknown gain {gain_kind!r}; choose one of {', '.join(GAIN_KINDS)}")
        self.config = config or MbtConfig.default()
        self.gain_kind = gain_kind
        c = self.config
        self.gains = {
            "visibility": gain_from_task_config(gain_kind, c.visibility.gain_params()),
            PHASE_PREGRASP: gain_from_task_config(gain_kind, c.pregrasp.gain_params()),
            PHASE_GRASP: gain_from_task_config(gain_kind, c.grasp_task.gain_params()),
        }
        # Test hook: image_hook(t, image) -> image, applied to every camera frame before the pose
        # source sees it (e.g. to paint an occlusion). None in trials.
        self.image_hook = None

    def pose_source(self, robot: NaoRobot, ctx: MethodContext) -> PoseSource:
        s = self.config.servo
        intr = robot.intrinsics(s.camera, s.resolution)
        if ctx.perception == "oracle":
            if ctx.oracle_cube_in_camera is None:
                raise ValueError("perception 'oracle' needs ctx.oracle_cube_in_camera")
            return OraclePoseSource(ctx.cube_size, intr, ctx.oracle_cube_in_camera)
        if ctx.perception != "vision":
            raise ValueError(f"unknown perception {ctx.perception!r}")
        if ctx.click_model_points is None:
            raise ValueError("perception 'vision' needs ctx.click_model_points (the user's clicks)")
        t = self.config.tracker

        def clicks(points_obj: np.ndarray) -> list[tuple[int, np.ndarray]]:
            return ctx.click_model_points(s.camera, s.resolution, points_obj, t.click_sigma_px)

        return TrackerPoseSource(ctx.cube_size, intr, clicks, t.click_points, t.tracker_config())

    @property
    def start_joints(self) -> dict[str, float]:
        """Joint angles the robot is put in before the run, over the start posture: the head
        looking at the cube (``start_head_rad``) turned by ``initial_head_offset_rad`` (Table I's
        visibility e0) and the arm in ``initial_arm_angles`` (Table I's pre-grasp e0) — the
        experimenter setting up the initial conditions, as the paper's 40 runs "with the same
        initial conditions" need."""
        sv = self.config.servo
        out: dict[str, float] = {}
        if sv.start_head_rad:
            head = np.asarray(sv.start_head_rad, dtype=float) + np.asarray(
                sv.initial_head_offset_rad, dtype=float
            )
            out.update(zip(HEAD, map(float, head), strict=True))
        elif any(sv.initial_head_offset_rad):
            raise ValueError("mbt.servo.initial_head_offset_rad needs start_head_rad")
        if sv.initial_arm_angles:
            out.update(zip(ARM, map(float, sv.initial_arm_angles), strict=True))
        return out

    def run(self, robot: NaoRobot, kin: NaoKinematics, ctx: MethodContext) -> MethodResult:
        return _Run(self, robot, kin, ctx).execute()


class _Run:
    """State of one run of the method (one trial)."""

    def __init__(
        self, method: MbtMethod, robot: NaoRobot, kin: NaoKinematics, ctx: MethodContext
    ) -> None:
        self.m, self.robot, self.kin, self.ctx = method, robot, kin, ctx
        cfg = self.cfg = method.config
        sv, gc = cfg.servo, cfg.grasp
        vmax = max_velocities()
        self.qmax_head = sv.velocity_limit_fraction * np.array([vmax[n] for n in HEAD])
        self.qmax_arm = sv.velocity_limit_fraction * np.array([vmax[n] for n in ARM])
        pos = {n: i for i, n in enumerate(robot.joint_names)}
        self.i_head = [pos[n] for n in HEAD]
        self.i_arm = [pos[n] for n in ARM]
        self.q_keys = [f"q_{n}" for n in HEAD + ARM]  # trace columns of the joint readings
        self.cam_frame = f"{sv.camera}_optical_frame"
        self.intr = robot.intrinsics(sv.camera, sv.resolution)
        self.gMC = mt.control_offset(gc.grasp_point_in_gripper)
        self.Ad_Cg = self.gMC.inverse().action  # Ad(^CM_g), for the control-frame Jacobian
        self.yaw_off = math.radians(gc.yaw_offset_deg)
        self.pregrasp_yaw = math.radians(gc.pregrasp_yaw_offset_deg)
        self.e_inf = {
            PHASE_PREGRASP: (cfg.pregrasp.e_inf_m, math.radians(cfg.pregrasp.e_inf_deg)),
            PHASE_GRASP: (cfg.grasp_task.e_inf_m, math.radians(cfg.grasp_task.e_inf_deg)),
        }
        self.vis_task = Task(method.gains["visibility"], damping=sv.damping)
        self.arm_tasks = {
            k: Task(method.gains[k], damping=sv.damping) for k in (PHASE_PREGRASP, PHASE_GRASP)
        }
        self.logs = {k: _TaskLog() for k in ("visibility", PHASE_PREGRASP, PHASE_GRASP)}
        self.phase = PHASE_PREGRASP
        self.phase_t0 = 0.0
        self.vis_logging = True  # until the hand starts closing (the cube is static until then)
        self.grasp_converged_t: float | None = None
        self.lost_run = 0
        self.coast_frames = 0
        # Confirmation by the image (see the module docstring).
        self.confirmed_once = False
        self.t_confirm: float | None = None
        self.t_last_confirmed = 0.0
        self.coast_s = 0.0  # current stretch without a confirmed pose (s)
        self.longest_coast = dict.fromkeys(SERVO_PHASES, 0.0)
        self.servo_frames = 0
        self.confirmed_frames = 0
        self.rejected = False  # the last frame's tracked pose was rejected by the gate
        self.confirmed_now = False  # this frame's pose was confirmed by the image
        self.confirm_cMo: np.ndarray | None = None
        self.lost_reason: str | None = None
        self.saturated = {"head": 0, "arm": 0}
        self.declared: str | None = None
        self.done = False
        self.x_ref: np.ndarray | None = None  # finger direction the target yaw stays closest to
        self.T_to = np.eye(4)  # last valid cube pose, torso frame
        self.T_tD: np.ndarray | None = None  # current arm target (control frame), torso frame
        self.normal: np.ndarray | None = None
        self.lift_start: np.ndarray | None = None
        self.q_pregrasp: np.ndarray | None = None  # arm joints when the pre-grasp converged
        self.T_ref: np.ndarray | None = None  # cube pose (torso) when the pre-grasp converged
        self.gated_frames = 0
        self.reach_residual: float | None = None
        self.arm_hist: list[tuple[float, float]] = []
        self.grasp_settled = False
        self.steps = 0

    # ------------------------------------------------------------------------------- main loop
    def execute(self) -> MethodResult:
        robot, ctx, sv = self.robot, self.ctx, self.cfg.servo
        robot.open_hand("R")
        self.source = self.m.pose_source(robot, ctx)
        self.want_images = self.source.needs_image or ctx.video_frame is not None
        self.t_start = self.phase_t0 = robot.time
        est: PoseEstimate | None = None
        while True:
            t = robot.time
            q_all = robot.get_angles()
            self.q = self.kin.full_configuration(robot.joint_names, q_all)
            self.kin.update(self.q)
            self.img = robot.get_image(sv.camera, sv.resolution) if self.want_images else None
            if self.img is not None and self.m.image_hook is not None:
                self.img = self.m.image_hook(t, self.img)
            first = est is None
            if first:
                try:
                    est = self.source.start(self.img)
                except InitialisationFailed as e:  # nothing to click: nothing moves
                    self.declared, self.lost_reason = "lost_target", f"initialisation: {e}"
                    ctx.trace.add(t=t, phase="init", track_ok=False, confirmed=False)
                    robot.set_velocities(HEAD + ARM, np.zeros(len(HEAD + ARM)))
                    break
            else:
                # Where the static cube should be now, through the kinematics (the tracker
                # restarts from it if it is lost and its own re-initialisation fails, or if its
                # last pose was rejected): the last confirmed pose; in grasp, the one confirmed
                # with a clear view at the end of pre-grasp (the gate's reference).
                hint = None
                if self.confirmed_once and self.lost_run > 0:
                    T = self.T_ref if self.T_ref is not None else self.T_to
                    hint = self.kin.se3(self.cam_frame).inverse().homogeneous @ T
                restart = self.rejected and self.cfg.servo.restart_on_gate
                est = self.source.update(self.img, hint, restart=restart)
            row = self._perceive(t, est)
            qd_head = self._visibility(t, row)
            qd_arm = self._arm(t, row)
            qd_head, sat_h = _saturate(qd_head, self.qmax_head, sv.saturate)
            qd_arm, sat_a = _saturate(qd_arm, self.qmax_arm, sv.saturate)
            self.saturated["head"] += int(sat_h)
            self.saturated["arm"] += int(sat_a)
            row.update(zip(self.q_keys, q_all[self.i_head + self.i_arm].tolist(), strict=True))
            ctx.trace.add(**row)
            if self.steps == 0 and ctx.save_frame is not None:
                ctx.save_frame("tracking_start", self.annotate())
            if ctx.video_frame is not None:
                ctx.video_frame(self.annotate())
            if self.declared is None and not self.done:
                if t - self.t_start >= ctx.sim_time_budget_s:
                    self.declared = "timeout"
            if self.declared is not None or self.done:
                robot.set_velocities(HEAD + ARM, np.zeros(len(HEAD + ARM)))
                break
            robot.set_velocities(HEAD, qd_head)
            robot.set_velocities(ARM, qd_arm)
            robot.wait_cycle()
            self.steps += 1
        return self._result()

    # ------------------------------------------------------------------------------ perception
    def _perceive(self, t: float, est: PoseEstimate) -> dict[str, Any]:
        sv = self.cfg.servo
        self.est = est
        self.tMc = self.kin.se3(self.cam_frame)
        T_new = self.tMc.homogeneous @ est.cMo
        servo = self.phase in SERVO_PHASES
        gated = False
        if est.ok and self.confirmed_once and servo:
            # The cube does not move before the hand closes, so a tracked pose (torso frame) far
            # from the reference is the tracker drifting, e.g. on the occluding hand. Reference:
            # the last confirmed pose; in grasp, the pose at the end of pre-grasp (clear view).
            ref = self.T_ref if self.T_ref is not None else self.T_to
            dt, dr = pose_distance(T_new, ref)
            gated = dt > sv.gate_m or dr > sv.gate_deg
        confirmed = est.ok and not gated
        self.confirmed_now = confirmed
        self.gated_frames += int(gated)
        self.rejected = gated
        if confirmed:
            if not self.confirmed_once:
                self.confirmed_once, self.t_confirm = True, t
                self.confirm_cMo = est.cMo.copy()
            self.T_to = T_new
            self.cMo = est.cMo
            self.lost_run = 0
            self.t_last_confirmed = t
        else:
            self.lost_run += 1
            # Acting on: the last confirmed cube pose (torso frame; static until the hand closes)
            # seen from the current camera pose (encoders + kinematics). Before any confirmation:
            # the unconfirmed estimate, drawn in the overlays but never acted on.
            if self.confirmed_once:
                self.cMo = self.tMc.inverse().homogeneous @ self.T_to
            else:
                self.cMo = est.cMo
        self.coast_s = 0.0 if confirmed or not self.confirmed_once else t - self.t_last_confirmed
        serving = self.confirmed_once and servo
        if serving:
            self.servo_frames += 1
            self.confirmed_frames += int(confirmed)
            self.longest_coast[self.phase] = max(self.longest_coast[self.phase], self.coast_s)
        # Unconfirmed frames while servoing: coast on the last confirmed pose (or stand still).
        # After the hand closed (the cube moves with it), the head acts on confirmed poses only.
        may_coast = sv.coast_when_lost and (self.phase != PHASE_PREGRASP or sv.coast_in_pregrasp)
        self.coasting = serving and not confirmed and may_coast
        self.active = self.confirmed_once and (confirmed or self.coasting)
        self.coast_frames += int(self.coasting)
        if not self.confirmed_once:
            if t - self.t_start >= sv.confirm_timeout_s - 1e-9:
                self.declared = "lost_target"
                self.lost_reason = (
                    f"no pose confirmed by the image within {sv.confirm_timeout_s:g} s"
                    f" ({est.reason or 'tracker not ok'})"
                )
        elif serving and self.coast_s > self._max_coast(self.phase) + 1e-9:
            self.declared = "lost_target"
            self.lost_reason = f"{self.phase}: no confirmed pose for {self.coast_s:.2f} s"
        T = self.T_to
        p, rv = est.cMo[:3, 3], pin.log3(est.cMo[:3, :3])
        return {
            "t": t,
            "phase": self.phase,
            "track_ok": bool(est.ok),
            "gated": bool(gated),
            "confirmed": bool(confirmed),
            "coasting": bool(self.coasting),
            "coast_s": self.coast_s,
            "reinit": bool(est.reinitialized),
            "n_good": est.n_good,
            "residual_px": est.residual_px,
            "cube_tx": T[0, 3],
            "cube_ty": T[1, 3],
            "cube_tz": T[2, 3],
            # The pose source's estimate this frame (camera frame; rotation vector, rad).
            "est_cx": p[0],
            "est_cy": p[1],
            "est_cz": p[2],
            "est_rx": rv[0],
            "est_ry": rv[1],
            "est_rz": rv[2],
        }

    def _max_coast(self, phase: str) -> float:
        sv = self.cfg.servo
        return {
            PHASE_PREGRASP: sv.max_coast_pregrasp_s,
            PHASE_GRASP: sv.max_coast_grasp_s,
            PHASE_HOLD: sv.max_coast_hold_s,
        }[phase]

    # ------------------------------------------------------------------------ visibility (head)
    def _visibility(self, t: float, row: dict[str, Any]) -> np.ndarray:
        P_c = self.cMo[:3, 3]
        if not self.confirmed_once or not P_c[2] > 1e-3:  # the task starts on a confirmed pose
            return np.zeros(len(HEAD))
        feat = PointFeature.from_point(P_c)
        e = feat.error()
        en = norm(e)
        row.update(vis_ex=e[0], vis_ey=e[1], vis_norm=en, vis_lam=self.vis_task.gain.gain(en))
        if self.vis_logging:
            self.logs["visibility"].add(t, en)
        if not self.active:
            return np.zeros(len(HEAD))
        J = self.kin.jacobian(self.cam_frame, HEAD, local=True)
        return self.vis_task.step(feat, J, t)

    # ------------------------------------------------------------------------------- arm tasks
    def _arm(self, t: float, row: dict[str, Any]) -> np.ndarray:
        gc = self.cfg.grasp
        self.tMC = mt.control_pose(self.kin, self.gMC)
        self.J_C = mt.control_jacobian(self.kin, ARM, self.Ad_Cg)
        self.up_feet = self.kin.pose("r_sole")[:3, 2]
        if self.phase in SERVO_PHASES:
            if not self.confirmed_once:  # the arm tasks start on a confirmed pose
                return np.zeros(len(ARM))
            return self._servo_arm(t, row)
        if self.phase == PHASE_CLOSE:
            if t - self.close_t0 >= gc.close_time_s:
                self.phase, self.lift_t0 = PHASE_LIFT, t
                self.lift_start = self.tMC.translation.copy()
            else:
                return np.zeros(len(ARM))
        # PHASE_LIFT: Cartesian move of the control point along the normal, yaw kept.
        n = self.normal if self.normal is not None else self.up_feet
        err = self.lift_start + gc.lift_height_m * n - self.tMC.translation
        row["lift_err_m"] = err_m = norm(err)
        if err_m < 0.002 or t - self.lift_t0 > gc.lift_timeout_s:
            self.done = True
            return np.zeros(len(ARM))
        v = 2.0 * err
        sp = norm(v)
        if sp > gc.lift_speed_m_s:
            v *= gc.lift_speed_m_s / sp
        # 4 rows (position + yaw) through the control-frame Jacobian; the remaining DOF pulls the
        # arm towards the configuration it had at the pre-grasp pose (5 cm above the grasp, same
        # orientation: a known-feasible end of the lift); joints about to cross a limit locked.
        i = self.kin.index(ARM)
        A = self.J_C[list(XYZ_YAW)]
        b = np.r_[self.tMC.rotation.T @ v, 0.0]
        lo, hi = self.kin.lower[i], self.kin.upper[i]
        qd, locked = mt.limited_solve(A, b, self.q[i], lo, hi, self.robot.control_period)
        row["lift_locked"] = int(locked.sum())
        if self.q_pregrasp is not None:
            Af = A * ~locked
            P = (np.eye(len(ARM)) - pinv(Af) @ Af) * ~locked
            qd = qd + P @ (-gc.lift_posture_gain * (self.q[i] - self.q_pregrasp))
        row.update({f"lift_qd{j}": float(x) for j, x in enumerate(qd)})
        return qd

    def _roll(
        self,
        A1: np.ndarray,
        qd1: np.ndarray,
        n: np.ndarray,
        row: dict[str, Any],
        locked: np.ndarray | None = None,
        A1_pinv: np.ndarray | None = None,
    ) -> np.ndarray:
        """Secondary wrist-roll task in the null space of the primary rows ``A1`` (joints in
        ``locked`` excluded; ``A1_pinv``: ``A1^+`` if already computed)."""
        lam = self.cfg.servo.roll_gain
        if lam <= 0:
            return np.zeros_like(qd1)
        er, A2 = mt.roll_task(self.tMC, self.J_C, n)
        row["roll_err"] = er
        if locked is not None:
            A2 = A2 * ~locked
        return mt.nullspace_correction(
            A1,
            qd1,
            A2,
            np.array([-lam * er]),
            damping=self.cfg.servo.roll_damping,
            A1_pinv=A1_pinv,
        )

    def _servo_arm(self, t: float, row: dict[str, Any]) -> np.ndarray:
        gc, sv = self.cfg.grasp, self.cfg.servo
        phase = self.phase
        normal = self.up_feet if gc.normal_source == "feet" else None
        if self.x_ref is None:
            self._choose_grasp_yaw(normal)
            if self.declared is not None:
                return np.zeros(len(ARM))
        T_cube = self.T_to
        if self.T_ref is not None and sv.freeze_orientation_in_grasp:
            # Grasp: the cube's orientation as estimated with a clear view (end of pre-grasp);
            # its position still follows the tracker.
            T_cube = self.T_ref.copy()
            T_cube[:3, 3] = self.T_to[:3, 3]
        T_tD, n = mt.grasp_target(
            T_cube, self.up_feet, self.x_ref, self.yaw_off, gc.height_offset_m, normal
        )
        self.x_ref = T_tD[:3, 0]
        self.normal = n
        if phase == PHASE_PREGRASP:
            T_tD = mt.raised(T_tD, n, gc.pregrasp_height_m)
            if gc.pregrasp_yaw_offset_deg:
                T_tD = T_tD.copy()
                T_tD[:3, :3] = mt.rotation_about(n, self.pregrasp_yaw) @ T_tD[:3, :3]
        self.T_tD = T_tD
        feat = PoseFeature(self.tMC.inverse().homogeneous @ T_tD, XYZ_YAW)
        e = feat.error()
        tn, yn = feat.translation_norm(), feat.rotation_norm()
        key = PHASE_GRASP if phase == PHASE_HOLD else phase
        p = "pre" if key == PHASE_PREGRASP else "grasp"
        task = self.arm_tasks[key]
        keys = _ARM_ROW_KEYS[p]
        row.update(zip(keys[:4], e, strict=True))  # (the error rows x, y, z, yaw)
        row[keys[4]], row[keys[5]] = tn, task.gain.gain(tn)
        qd = np.zeros(len(ARM))
        if self.active and phase != PHASE_HOLD:
            # (hold: the grasp has converged and the arm stays still until the hand closes; a
            # servo that kept following the tracked cube would push it with the open fingers)
            qd = task.step(feat, self.J_C, t)
            # The primary rows L J_C and their pseudo-inverse, as the task step computed them.
            qd = qd + self._roll(task.last_matrix, qd, n, row, A1_pinv=task.last_pinv)
        if phase != PHASE_HOLD:
            self.logs[phase].add(t, tn, yn)
            self.arm_hist.append((t, tn))
        # Decisions (switch to grasp, grasp converged, close the hand) only on a frame whose pose
        # the image confirmed; coasting only carries the motion on.
        converged = self.confirmed_now and tn <= self.e_inf[key][0] and yn <= self.e_inf[key][1]
        if phase == PHASE_PREGRASP and converged:
            self.phase, self.phase_t0, self.arm_hist = PHASE_GRASP, t, []
            self.q_pregrasp = self.q[self.kin.index(ARM)].copy()
            self.T_ref = self.T_to.copy()
        elif phase == PHASE_GRASP and converged:
            self.phase, self.grasp_converged_t = PHASE_HOLD, t
        elif phase == PHASE_GRASP and self.confirmed_now and self._grasp_settled(t, tn):
            # Blocked short of e_inf (the palm or a finger on the table, the encoders' offsets
            # putting the measured error a few mm off): close the hand where it is. The grasp
            # task's convergence time stays undefined (it never reached e_inf).
            self.phase, self.grasp_converged_t, self.grasp_settled = PHASE_HOLD, t, True
        if self.phase == PHASE_HOLD:
            vis_ok = (
                not sv.wait_for_visibility
                or row.get("vis_norm", np.inf) <= self.cfg.visibility.e_inf
                or t - self.grasp_converged_t >= sv.visibility_wait_max_s
            )
            if vis_ok and self.confirmed_now:
                self.phase, self.close_t0, self.vis_logging = PHASE_CLOSE, t, False
                self.robot.close_hand("R")
                if self.ctx.save_frame is not None:
                    self.ctx.save_frame("grasp", self.annotate())
        elif t - self.phase_t0 > sv.arm_phase_timeout_s:
            self.declared = self._stalled()
        return qd

    def _choose_grasp_yaw(self, normal: np.ndarray | None) -> None:
        """Fix the grasp offset's yaw once, from the first cube pose.

        ``yaw_rule = "level"``: the finger direction the arm reaches with a level hand at the grasp
        target (``mbt_tasks.level_hand_direction``, the robot's own kinematic model): with 5 joints
        the level-hand grasp leaves no yaw freedom, so the yaw offset from the nearest cube side is
        whatever that direction makes (within +-45 deg; the cube is symmetric by 90 deg). If the
        level hand cannot reach the target (residual > ``reach_tolerance_m``): unreachable.
        ``yaw_rule = "cube"``: the configured ``yaw_offset_deg`` from the cube side nearest the
        current finger direction."""
        gc = self.cfg.grasp
        x_now = self.tMC.rotation[:, 0]
        if gc.yaw_rule == "cube":
            self.x_ref = x_now
            return
        _, n_cube = mt.cube_up_axis(self.T_to[:3, :3], self.up_feet)
        n = n_cube if normal is None else normal
        target = self.T_to[:3, 3] + gc.height_offset_m * n
        d, res = mt.level_hand_direction(self.kin, self.q, ARM, self.gMC, target, n)
        self.reach_residual = res
        self.yaw_off = mt.yaw_offset_to(self.T_to, self.up_feet, d)
        self.x_ref = d
        if gc.reach_tolerance_m > 0 and res > gc.reach_tolerance_m:
            self.declared = "unreachable"

    def _grasp_settled(self, t: float, tn: float) -> bool:
        """The grasp error is within ``settle_error_m`` and has improved by less than 0.5 mm over
        the last ``settle_s`` (the arm is blocked, not converging)."""
        gc = self.cfg.grasp
        if gc.settle_s <= 0 or tn > gc.settle_error_m or t - self.phase_t0 < gc.settle_s:
            return False
        old = [e for (tt, e) in self.arm_hist if tt <= t - gc.settle_s]
        return bool(old) and old[-1] - tn < 0.0005

    def _stalled(self) -> str:
        """An arm task did not converge in time: 'unreachable' if the arm sits at a joint limit or
        the error has stopped decreasing (< 10 % over the last 5 s), else 'timeout'."""
        q = self.robot.get_angles(ARM)
        i = self.kin.index(ARM)
        at_limit = bool(np.any((q - self.kin.lower[i] < 0.02) | (self.kin.upper[i] - q < 0.02)))
        hist = self.arm_hist
        stalled = True
        if hist:
            old = [e for (tt, e) in hist if tt <= hist[-1][0] - 5.0]
            stalled = bool(old) and hist[-1][1] > 0.9 * old[-1]
        return "unreachable" if (at_limit or stalled) else "timeout"

    # --------------------------------------------------------------------------------- outputs
    def annotate(self) -> np.ndarray:
        """The camera frame with the projected model, the object frame, the gripper control frame
        and the current target frame (as in the paper's Fig. 4)."""
        sv = self.cfg.servo
        img = self.img if self.img is not None else self.robot.get_image(sv.camera, sv.resolution)
        cMt = self.tMc.inverse().homogeneous
        poses = [self.cMo, cMt @ mt.control_pose(self.kin, self.gMC).homogeneous]
        if self.T_tD is not None and self.phase in SERVO_PHASES:
            poses.append(cMt @ self.T_tD)
        return _annotate(self.source, img, self.est, self.intr, poses)

    def _result(self) -> MethodResult:
        cfg = self.cfg
        logs = self.logs
        conv = {
            "visibility": logs["visibility"].convergence(cfg.visibility.e_inf),
            PHASE_PREGRASP: logs[PHASE_PREGRASP].convergence(*self.e_inf[PHASE_PREGRASP]),
            PHASE_GRASP: logs[PHASE_GRASP].convergence(*self.e_inf[PHASE_GRASP]),
        }
        vlog = logs["visibility"]
        extra: dict[str, Any] = {
            **self.source.stats(),
            "perception": self.source.label,
            "gain_kind": self.m.gain_kind,
            "saturated_steps": self.saturated["head"] + self.saturated["arm"],
            "saturated_steps_head": self.saturated["head"],
            "saturated_steps_arm": self.saturated["arm"],
            "saturation_enabled": cfg.servo.saturate,
            "coasting_frames": self.coast_frames,
            "gated_frames": self.gated_frames,
            "grasp_settled": self.grasp_settled,
            "confirmed_at_s": None if self.t_confirm is None else self.t_confirm - self.t_start,
            "confirmed_share": (
                self.confirmed_frames / self.servo_frames if self.servo_frames else None
            ),
            "longest_coast_s": (
                round(max(self.longest_coast.values()), 3) if self.servo_frames else None
            ),
            **{f"longest_coast_s_{k}": round(v, 3) for k, v in self.longest_coast.items()},
            "lost_reason": self.lost_reason,
            "grasp_yaw_offset_deg": math.degrees(self.yaw_off),
            "level_hand_residual": self.reach_residual,
            "steps": self.steps,
            "final_phase": self.phase,
            "visibility_e0": vlog.norm[0] if vlog.norm else None,
            "pregrasp_e0_m": logs[PHASE_PREGRASP].norm[0] if logs[PHASE_PREGRASP].norm else None,
            "grasp_e0_m": logs[PHASE_GRASP].norm[0] if logs[PHASE_GRASP].norm else None,
            "task_start_s": {k: v.t_start for k, v in logs.items()},
            "grasp_time_s": getattr(self, "lift_t0", None),  # trial start to lift start
        }
        if self.normal is not None:
            extra["table_normal_torso"] = [float(x) for x in self.normal]
        # For the runner to score (and drop): the click + PnP pose and the first confirmed one.
        init = getattr(self.source, "init_cMo", None)
        if init is not None:
            extra["init_cMo"] = np.asarray(init).tolist()
        if self.confirm_cMo is not None and self.source.label == "vision":
            extra["confirm_cMo"] = self.confirm_cMo.tolist()
        final_px = float(vlog.norm[-1] * self.intr.fx) if vlog.norm else None
        return MethodResult(self.declared, conv, final_px, extra)


def _annotate(
    source: PoseSource,
    img: np.ndarray,
    est: PoseEstimate,
    intr: CameraIntrinsics,
    frames: list[np.ndarray],
    axis_m: float = 0.015,
) -> np.ndarray:
    """RGB overlay: projected cube model (green tracked / red lost), image centre (s* of the
    visibility task, yellow cross), and the x (red), y (green), z (blue) axes of ``frames``
    (poses in the camera optical frame)."""
    import cv2

    out = source.draw(np.ascontiguousarray(img.copy()), est)
    h, w = out.shape[:2]
    cv2.drawMarker(out, (w // 2, h // 2), (255, 255, 0), cv2.MARKER_CROSS, 8, 1)
    colors = ((255, 0, 0), (0, 255, 0), (0, 0, 255))
    for M in frames:
        pts = M[:3, 3] + np.vstack([np.zeros(3), axis_m * M[:3, :3].T])
        if np.any(pts[:, 2] < 0.02):
            continue
        uv = intr.project(pts)
        if not np.all(np.isfinite(uv)) or np.abs(uv).max() > 1e4:
            continue
        o = tuple(int(round(c * 16)) for c in uv[0])
        for k in range(3):
            p = tuple(int(round(c * 16)) for c in uv[k + 1])
            cv2.line(out, o, p, colors[k], 1, cv2.LINE_AA, shift=4)
    return out


def _saturate(qd: np.ndarray, qmax: np.ndarray, enabled: bool) -> tuple[np.ndarray, bool]:
    """``clip_joint_velocities`` when enabled; always reports whether a limit would be hit."""
    clipped, sat = clip_joint_velocities(qd, qmax)
    return (clipped if enabled else qd), sat


__all__ = [
    "ArmTaskConfig",
    "GraspConfig",
    "MbtConfig",
    "MbtMethod",
    "ServoConfig",
    "TrackerSection",
    "VisibilityTaskConfig",
]
