"""The model-based method's perception side: each frame's pose estimate checked by the image and
the gate (confirmed, or coasting on the last confirmed pose), the pose the tasks act on, the
lost-target rules, the frame's trace row, and the annotated camera frame."""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from naograsp.methods.mbt import geometry as mt
from naograsp.methods.mbt.state import (
    PHASE_GRASP,
    PHASE_HOLD,
    PHASE_PREGRASP,
    SERVO_PHASES,
    _RunState,
)
from naograsp.perception.camera import CameraIntrinsics
from naograsp.perception.edges import pose_distance
from naograsp.perception.pose_source import PoseEstimate, PoseSource


class _Perception(_RunState):
    """Confirmation, coasting and the overlays (see the package docstring)."""

    def _perceive(self, t: float, est: PoseEstimate) -> dict[str, Any]:
        """This frame's estimate: confirmed or not, the pose acted on, coasting, lost_target;
        returns the frame's trace row."""
        self.est = est
        self.tMc = self.kin.se3(self.cam_frame)
        T_new = self.tMc.homogeneous @ est.cMo
        servo = self.phase in SERVO_PHASES
        gated = self._gated(est, T_new, servo)
        confirmed = est.ok and not gated
        self.confirmed_now = confirmed
        self.gated_frames += int(gated)
        self.rejected = gated
        self._acting_pose(t, est, T_new, confirmed)
        serving = self._coasting(t, confirmed, servo)
        self._check_lost(t, est, serving)
        return self._perception_row(t, est, gated, confirmed)

    def _gated(self, est: PoseEstimate, T_new: np.ndarray, servo: bool) -> bool:
        """The tracked pose (torso frame) rejected by the gate."""
        sv = self.cfg.servo
        gated = False
        if est.ok and self.confirmed_once and servo:
            # The cube does not move before the hand closes, so a tracked pose (torso frame) far
            # from the reference is the tracker drifting, e.g. on the occluding hand. Reference:
            # the last confirmed pose; in grasp, the pose at the end of pre-grasp (clear view).
            ref = self.T_ref if self.T_ref is not None else self.T_to
            dt, dr = pose_distance(T_new, ref)
            gated = dt > sv.gate_m or dr > sv.gate_deg
        return gated

    def _acting_pose(self, t: float, est: PoseEstimate, T_new: np.ndarray, confirmed: bool) -> None:
        """The cube pose the tasks act on (``cMo``, and ``T_to`` in the torso frame)."""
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

    def _coasting(self, t: float, confirmed: bool, servo: bool) -> bool:
        """The stretch without a confirmed pose, coasting, whether the tasks act; returns whether
        this is a servo frame after the first confirmation."""
        sv = self.cfg.servo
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
        return serving

    def _check_lost(self, t: float, est: PoseEstimate, serving: bool) -> None:
        """lost_target: no confirmed pose within confirm_timeout_s, or coasting too long."""
        sv = self.cfg.servo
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

    def _perception_row(
        self, t: float, est: PoseEstimate, gated: bool, confirmed: bool
    ) -> dict[str, Any]:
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


# What each mark of `_annotate` means, for a legend beside the saved frames: (mark, RGB, meaning).
OVERLAY_LEGEND: tuple[tuple[str, tuple[int, int, int], str], ...] = (
    ("box", (0, 255, 0), "cube model where tracked (red: lost)"),
    ("cross", (255, 255, 0), "image centre: visibility goal s*"),
    ("line", (255, 0, 0), "x axes of the cube, gripper and target frames"),
    ("line", (0, 255, 0), "y axes"),
    ("line", (0, 0, 255), "z axes"),
)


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
