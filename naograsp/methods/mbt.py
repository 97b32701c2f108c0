"""Model-based-tracking (MBT) 3D visual servoing grasp (paper 001, eqs. 3-10, Tables I-II).

Three tasks run in parallel at the camera rate (20 Hz), each ``q̇ = (L_s J)⁺ ė`` (eq. 3) with
``ė`` from one gain law (eq. 4, 5 or 7, ``--gain``):

* **visibility** (HeadYaw, HeadPitch): ``s = (x, y)``, the normalised image coordinates of the
  cube centre ``^cT_o``, ``s* = 0``, ``L_s`` eq. 9, ``J`` the LOCAL Jacobian of
  ``CameraBottom_optical_frame``;
* **pre-grasp**, then **grasp** (right arm, 5 joints): ``s = (t, θu)`` of the relative pose of the
  desired frame in the grasp control frame (``^CM_D``, ``methods.mbt_tasks``), 4 DOF (x, y, z, yaw)
  = ``PoseFeature`` rows ``XYZ_YAW``, ``L_s`` eq. 10, ``J`` the LOCAL Jacobian of the control
  frame. The remaining arm DOF keeps the wrist z axis horizontal, in the null space of the task.

The targets are rebuilt every frame from the pose source's ``^cM_o`` composed with the camera
pose from encoders and kinematics (torso frame). Pre-grasp switches to grasp when its error is
below its e_inf (Table I, metres and degrees); the hand closes when the grasp error is below the
grasp e_inf (and the visibility task has converged, ``servo.wait_for_visibility``), then the arm
lifts the cube by a Cartesian move through the same Jacobian.

What is measured: the convergence time of each task (``control.convergence_time``, relative to
the task's own start; arm tasks: the later of the metres and degrees criteria). The visibility
trace used for it stops when the hand starts closing (the cube is static until then).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from naograsp.control import (
    XYZ_YAW,
    PointFeature,
    PoseFeature,
    Task,
    clip_joint_velocities,
    convergence_time,
    gain_from_task_config,
)
from naograsp.kinematics.model import HEAD_CHAIN, NaoKinematics, arm_joints
from naograsp.methods import mbt_tasks as mt
from naograsp.methods.base import MethodContext, MethodResult
from naograsp.paths import CONFIGS_DIR
from naograsp.perception.edge_tracker import TrackerConfig
from naograsp.perception.pose_source import (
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
class VisibilityTaskConfig:
    """``[tasks.visibility]``: norms of the normalised-image-coordinate error."""

    e0: float
    e_inf: float
    e_lim: float
    lam: float
    lam0: float
    lam1: float
    adaptive_a: float
    adaptive_b: float

    def gain_params(self) -> dict[str, float]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class ArmTaskConfig:
    """``[tasks.pregrasp]`` / ``[tasks.grasp]``: translation norm (m) and yaw (deg)."""

    e0_m: float
    e0_deg: float
    e_inf_m: float
    e_inf_deg: float
    e_lim_m: float
    lam: float
    lam0: float
    lam1: float
    adaptive_a: float
    adaptive_b: float

    def gain_params(self) -> dict[str, float]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class ServoConfig:
    camera: str = "CameraBottom"
    resolution: str = "320x240"
    saturate: bool = True
    velocity_limit_fraction: float = 1.0
    damping: float = 0.0
    roll_gain: float = 1.2
    wait_for_visibility: bool = True
    visibility_wait_max_s: float = 45.0
    max_lost_frames: int = 20
    arm_phase_timeout_s: float = 25.0
    initial_head_offset_rad: tuple[float, float] = (0.0, 0.0)


@dataclass(frozen=True)
class TrackerSection:
    init_error_m: float = 0.005
    init_error_deg: float = 3.0
    config: tuple[tuple[str, Any], ...] = ()  # TrackerConfig overrides, as (field, value) pairs

    def tracker_config(self) -> TrackerConfig:
        return TrackerConfig(**dict(self.config))


@dataclass(frozen=True)
class GraspConfig:
    grasp_point_in_gripper: tuple[float, float, float] = (0.037, 0.0, -0.005)
    height_offset_m: float = 0.008
    yaw_offset_deg: float = 20.0
    pregrasp_height_m: float = 0.05
    normal_source: str = "cube"
    close_time_s: float = 1.2
    lift_height_m: float = 0.05
    lift_speed_m_s: float = 0.04
    lift_timeout_s: float = 4.0


@dataclass(frozen=True)
class MbtConfig:
    """The method's configuration: ``configs/mbt.toml`` ([tasks.*] = Table I + chosen λ1, a, b;
    [servo], [tracker], [grasp] = this implementation's choices)."""

    visibility: VisibilityTaskConfig
    pregrasp: ArmTaskConfig
    grasp_task: ArmTaskConfig
    control_rate_hz: float = 20.0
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
        known = {"control_rate_hz", "tasks", "servo", "tracker", "grasp"}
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
        if grasp.normal_source not in ("cube", "feet"):
            raise ValueError(
                f"mbt.grasp.normal_source must be 'cube' or 'feet', got {grasp.normal_source!r}"
            )
        return cls(vis, pre, gr, float(d.get("control_rate_hz", 20.0)), servo, tracker, grasp)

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
_NAN = float("nan")


class _TaskLog:
    """Times and error norms of one task, from its start to its end (for convergence times)."""

    def __init__(self) -> None:
        self.t: list[float] = []
        self.norm: list[float] = []  # visibility: ‖(x, y)‖; arm: translation norm (m)
        self.ang: list[float] = []  # arm: |θu_z| (rad)
        self.t_start: float | None = None
        self.t_end: float | None = None

    def add(self, t: float, norm: float, ang: float = 0.0) -> None:
        if self.t_start is None:
            self.t_start = t
        self.t.append(t)
        self.norm.append(norm)
        self.ang.append(ang)

    def convergence(self, e_inf: float, e_inf_ang: float | None = None) -> float | None:
        if not self.t or self.t_start is None:
            return None
        tc = convergence_time(self.t, self.norm, e_inf)
        if tc is None:
            return None
        if e_inf_ang is not None:
            ta = convergence_time(self.t, self.ang, e_inf_ang)
            if ta is None:
                return None
            tc = max(tc, ta)
        return tc - self.t_start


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
            "pregrasp": gain_from_task_config(gain_kind, c.pregrasp.gain_params()),
            "grasp": gain_from_task_config(gain_kind, c.grasp_task.gain_params()),
        }
        # Test hook: called as image_hook(t, image) -> image on every camera frame before the pose
        # source sees it (e.g. to paint an occlusion). None in trials.
        self.image_hook = None

    # -------------------------------------------------------------------------------------------
    def _pose_source(self, robot: NaoRobot, ctx: MethodContext) -> PoseSource:
        s = self.config.servo
        intr = robot.intrinsics(s.camera, s.resolution)
        if ctx.perception == "oracle":
            if ctx.oracle_cube_in_camera is None:
                raise ValueError("perception 'oracle' needs ctx.oracle_cube_in_camera")
            return OraclePoseSource(ctx.cube_size, intr, ctx.oracle_cube_in_camera)
        if ctx.perception != "vision":
            raise ValueError(f"unknown perception {ctx.perception!r}")
        # The click stand-in: truth at t = 0 only. MethodContext.initial_cube_in_camera_hint is the
        # door meant for it; the oracle door is accepted as a fallback for runners without it.
        hint = ctx.initial_cube_in_camera_hint or ctx.oracle_cube_in_camera
        if hint is None:
            raise ValueError("perception 'vision' needs ctx.initial_cube_in_camera_hint")
        t = self.config.tracker
        return TrackerPoseSource(
            ctx.cube_size, intr, hint, ctx.rng, t.init_error_m, t.init_error_deg, t.tracker_config()
        )

    # -------------------------------------------------------------------------------------------
    def run(self, robot: NaoRobot, kin: NaoKinematics, ctx: MethodContext) -> MethodResult:
        cfg = self.config
        sv, gc = cfg.servo, cfg.grasp
        head, arm = HEAD_CHAIN, arm_joints("R")
        vmax = max_velocities()
        qmax_head = sv.velocity_limit_fraction * np.array([vmax[n] for n in head])
        qmax_arm = sv.velocity_limit_fraction * np.array([vmax[n] for n in arm])
        cam_frame = f"{sv.camera}_optical_frame"
        gMC = mt.control_offset(gc.grasp_point_in_gripper)
        yaw_off = math.radians(gc.yaw_offset_deg)
        e_inf_pre = (cfg.pregrasp.e_inf_m, math.radians(cfg.pregrasp.e_inf_deg))
        e_inf_gr = (cfg.grasp_task.e_inf_m, math.radians(cfg.grasp_task.e_inf_deg))

        robot.open_hand("R")
        if any(sv.initial_head_offset_rad):
            q0 = robot.get_angles(head) + np.asarray(sv.initial_head_offset_rad)
            robot.set_angles(head, q0, 0.3)
            for _ in range(40):
                robot.wait_cycle()

        source = self._pose_source(robot, ctx)
        vis_task = Task(self.gains["visibility"], damping=sv.damping)
        arm_task = {
            PHASE_PREGRASP: Task(self.gains["pregrasp"], damping=sv.damping),
            PHASE_GRASP: Task(self.gains["grasp"], damping=sv.damping),
        }
        logs = {"visibility": _TaskLog(), PHASE_PREGRASP: _TaskLog(), PHASE_GRASP: _TaskLog()}
        want_images = source.needs_image or ctx.video_frame is not None

        phase = PHASE_PREGRASP
        phase_t0 = robot.time
        t_start = robot.time
        vis_done = False  # visibility log closed (hand started closing)
        grasp_converged_t: float | None = None
        lost_run = 0
        saturated = {"head": 0, "arm": 0}
        declared: str | None = None
        x_ref: np.ndarray | None = None
        T_to: np.ndarray | None = None  # last valid cube pose in the torso frame
        lift_start: np.ndarray | None = None
        close_t0 = lift_t0 = None
        est: PoseEstimate | None = None
        n_steps = 0
        arm_hist: list[tuple[float, float]] = []
        target_log: dict[str, Any] = {}

        while True:
            t = robot.time
            q_all = robot.get_angles()
            q = kin.full_configuration(robot.joint_names, q_all)
            kin.update(q)
            img = robot.get_image(sv.camera, sv.resolution) if want_images else None
            if img is not None and self.image_hook is not None:
                img = self.image_hook(t, img)
            est = source.start(img) if est is None else source.update(img)
            if est.ok:
                lost_run = 0
            else:
                lost_run += 1
            tMc = kin.se3(cam_frame)
            if est.ok:
                T_to = tMc.homogeneous @ est.cMo
            needs_vision = phase in (PHASE_PREGRASP, PHASE_GRASP, PHASE_HOLD)
            if needs_vision and lost_run > sv.max_lost_frames:
                declared = "lost_target"

            row: dict[str, Any] = {"t": t, "phase": phase, "track_ok": bool(est.ok)}
            row.update(
                n_good=est.n_good, residual_px=est.residual_px, reinit=bool(est.reinitialized)
            )

            # ---- visibility task (head) ------------------------------------------------------
            qd_head = np.zeros(2)
            P_c = est.cMo[:3, 3]
            if P_c[2] > 1e-3:
                feat = PointFeature.from_point(P_c)
                e = feat.error()
                en = float(np.linalg.norm(e))
                row.update(vis_ex=e[0], vis_ey=e[1], vis_norm=en)
                row["vis_lam"] = self.gains["visibility"].gain(en)
                if est.ok:
                    J_head = kin.jacobian(cam_frame, head, local=True)
                    qd_head = vis_task.step(feat, J_head, t)
                if not vis_done:
                    logs["visibility"].add(t, en)
            qd_head, sat = _saturate(qd_head, qmax_head, sv.saturate)
            saturated["head"] += int(sat)

            # ---- arm tasks -----------------------------------------------------------------
            qd_arm = np.zeros(5)
            tMC = mt.control_pose(kin, gMC)
            J_C = mt.control_jacobian(kin, arm, gMC)
            up_feet = kin.pose("r_sole")[:3, 2]
            if x_ref is None:
                x_ref = tMC.rotation[:, 0]
            if phase in (PHASE_PREGRASP, PHASE_GRASP, PHASE_HOLD) and T_to is not None:
                normal = up_feet if gc.normal_source == "feet" else None
                T_tD, n = mt.grasp_target(T_to, up_feet, x_ref, yaw_off, gc.height_offset_m, normal)
                x_ref = T_tD[:3, 0]
                if phase == PHASE_PREGRASP:
                    T_tD = mt.raised(T_tD, n, gc.pregrasp_height_m)
                target_log["n"] = n
                feat = PoseFeature(tMC.inverse().homogeneous @ T_tD, XYZ_YAW)
                e = feat.error()
                tn, yn = feat.translation_norm(), feat.rotation_norm()
                key = "grasp" if phase == PHASE_HOLD else phase
                prefix = "pre" if key == PHASE_PREGRASP else "grasp"
                row.update({f"{prefix}_ex": e[0], f"{prefix}_ey": e[1], f"{prefix}_ez": e[2]})
                row[f"{prefix}_eyaw"] = e[3]
                row[f"{prefix}_norm_m"] = tn
                row[f"{prefix}_lam"] = self.gains[key].gain(tn)
                if est.ok:
                    A1 = feat.interaction_matrix() @ J_C
                    qd_arm = arm_task[key].step(feat, J_C, t)
                    if sv.roll_gain > 0:
                        er, A2 = mt.roll_task(tMC, J_C, n)
                        row["roll_err"] = er
                        qd_arm = qd_arm + mt.nullspace_correction(
                            A1, qd_arm, A2, np.array([-sv.roll_gain * er])
                        )
                if phase != PHASE_HOLD:
                    logs[phase].add(t, tn, yn)
                    arm_hist.append((t, tn))
                e_inf = e_inf_pre if phase == PHASE_PREGRASP else e_inf_gr
                if est.ok and tn <= e_inf[0] and yn <= e_inf[1]:
                    if phase == PHASE_PREGRASP:
                        logs[PHASE_PREGRASP].t_end = t
                        phase, phase_t0 = PHASE_GRASP, t
                        arm_hist = []
                    elif phase == PHASE_GRASP:
                        logs[PHASE_GRASP].t_end = t
                        grasp_converged_t = t
                        phase = PHASE_HOLD
                if phase == PHASE_HOLD:
                    vis_ok = (
                        not sv.wait_for_visibility
                        or row.get("vis_norm", np.inf) <= cfg.visibility.e_inf
                        or t - grasp_converged_t >= sv.visibility_wait_max_s
                    )
                    if vis_ok:
                        phase, close_t0 = PHASE_CLOSE, t
                        vis_done = True
                        robot.close_hand("R")
                        if ctx.save_frame is not None and img is not None:
                            ctx.save_frame("grasp", self._annotate(source, img, est))
                elif t - phase_t0 > sv.arm_phase_timeout_s:
                    declared = self._stalled(robot, kin, arm, arm_hist)
            elif phase == PHASE_CLOSE:
                if t - close_t0 >= gc.close_time_s:
                    phase, lift_t0 = PHASE_LIFT, t
                    lift_start = tMC.translation.copy()
            if phase == PHASE_LIFT:
                n = target_log.get("n", up_feet)
                goal = lift_start + gc.lift_height_m * n
                err = goal - tMC.translation
                row["lift_err_m"] = float(np.linalg.norm(err))
                if np.linalg.norm(err) < 0.002 or t - lift_t0 > gc.lift_timeout_s:
                    break
                v = 2.0 * err
                sp = np.linalg.norm(v)
                if sp > gc.lift_speed_m_s:
                    v *= gc.lift_speed_m_s / sp
                A = J_C[[0, 1, 2, 5]]
                qd_arm = np.linalg.pinv(A) @ np.r_[tMC.rotation.T @ v, 0.0]
                if sv.roll_gain > 0:
                    er, A2 = mt.roll_task(tMC, J_C, n)
                    qd_arm = qd_arm + mt.nullspace_correction(
                        A, qd_arm, A2, np.array([-sv.roll_gain * er])
                    )
            qd_arm, sat = _saturate(qd_arm, qmax_arm, sv.saturate)
            saturated["arm"] += int(sat)

            # ---- trace, frames, command -------------------------------------------------------
            for n_, v_ in zip(
                head + arm, np.r_[q_all[_idx(robot, head)], q_all[_idx(robot, arm)]], strict=True
            ):
                row[f"q_{n_}"] = float(v_)
            ctx.trace.add(**row)
            if n_steps == 0 and ctx.save_frame is not None and img is not None:
                ctx.save_frame("tracking_start", self._annotate(source, img, est))
            if ctx.video_frame is not None and img is not None:
                ctx.video_frame(self._annotate(source, img, est))
            if declared is None and t - t_start >= ctx.sim_time_budget_s:
                declared = "timeout"
            if declared is not None:
                robot.set_velocities(head + arm, np.zeros(7))
                break
            robot.set_velocities(head, qd_head)
            robot.set_velocities(arm, qd_arm)
            robot.wait_cycle()
            n_steps += 1

        conv = {
            "visibility": logs["visibility"].convergence(cfg.visibility.e_inf),
            "pregrasp": logs[PHASE_PREGRASP].convergence(*e_inf_pre),
            "grasp": logs[PHASE_GRASP].convergence(*e_inf_gr),
        }
        vlog = logs["visibility"]
        extra: dict[str, Any] = {
            **source.stats(),
            "perception": source.label,
            "gain_kind": self.gain_kind,
            "saturated_steps": saturated["head"] + saturated["arm"],
            "saturated_steps_head": saturated["head"],
            "saturated_steps_arm": saturated["arm"],
            "saturation_enabled": sv.saturate,
            "steps": n_steps,
            "final_phase": phase,
            "visibility_e0": vlog.norm[0] if vlog.norm else None,
            "pregrasp_e0_m": logs[PHASE_PREGRASP].norm[0] if logs[PHASE_PREGRASP].norm else None,
            "grasp_e0_m": logs[PHASE_GRASP].norm[0] if logs[PHASE_GRASP].norm else None,
            "task_start_s": {k: v.t_start for k, v in logs.items()},
        }
        if "n" in target_log:
            extra["table_normal_torso"] = [float(x) for x in target_log["n"]]
        final_px = None
        if vlog.norm:
            intr = robot.intrinsics(sv.camera, sv.resolution)
            final_px = float(vlog.norm[-1] * intr.fx)
        return MethodResult(declared, conv, final_px, extra)

    # -------------------------------------------------------------------------------------------
    @staticmethod
    def _annotate(source: PoseSource, img: np.ndarray, est: PoseEstimate) -> np.ndarray:
        import cv2

        out = source.draw(np.ascontiguousarray(img.copy()), est)
        h, w = out.shape[:2]
        cv2.drawMarker(out, (w // 2, h // 2), (255, 255, 0), cv2.MARKER_CROSS, 8, 1)
        return out

    @staticmethod
    def _stalled(robot: NaoRobot, kin: NaoKinematics, arm, hist) -> str:
        """An arm task did not converge in time: 'unreachable' if the arm sits at a joint limit or
        the error has stopped decreasing (< 10 % over the last 5 s), else 'timeout'."""
        q = robot.get_angles(arm)
        i = kin.index(arm)
        at_limit = np.any((q - kin.lower[i] < 0.02) | (kin.upper[i] - q < 0.02))
        if hist:
            t_last = hist[-1][0]
            old = [e for (tt, e) in hist if tt <= t_last - 5.0]
            stalled = bool(old) and hist[-1][1] > 0.9 * old[-1]
        else:
            stalled = True
        return "unreachable" if (at_limit or stalled) else "timeout"


def _saturate(qd: np.ndarray, qmax: np.ndarray, enabled: bool) -> tuple[np.ndarray, bool]:
    clipped, sat = clip_joint_velocities(qd, qmax)
    return (clipped if enabled else qd), sat


def _idx(robot: NaoRobot, names: tuple[str, ...]) -> list[int]:
    pos = {n: i for i, n in enumerate(robot.joint_names)}
    return [pos[n] for n in names]


__all__ = [
    "ArmTaskConfig",
    "GraspConfig",
    "MbtConfig",
    "MbtMethod",
    "ServoConfig",
    "TrackerSection",
    "VisibilityTaskConfig",
]
