"""The model-based method's perception side: each frame's pose estimate checked by the image and
the gate (confirmed, or coasting on the last confirmed pose), the pose the tasks act on, the
lost-target rules, the frame's trace row, and the annotated camera frame."""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from naograsp.kinematics.model import NaoKinematics
from naograsp.methods.mbt import geometry as mt
from naograsp.methods.mbt.state import (
    PHASE_GRASP,
    PHASE_HOLD,
    PHASE_PREGRASP,
    SERVO_PHASES,
    RunSetup,
    RunState,
)
from naograsp.perception.camera import CameraIntrinsics
from naograsp.perception.edges import pose_distance
from naograsp.perception.pose_source import PoseEstimate, PoseSource
from naograsp.robot.interface import NaoRobot


class Perception:
    """Confirmation, coasting and the overlays (see the package docstring), on the pose source
    `source`; it writes the run state's perception fields (``RunState``)."""

    def __init__(
        self,
        setup: RunSetup,
        st: RunState,
        robot: NaoRobot,
        kin: NaoKinematics,
        source: PoseSource,
    ) -> None:
        self.setup, self.st, self.robot, self.kin, self.source = setup, st, robot, kin, source
        self.cfg = setup.cfg

    def perceive(self, t: float, est: PoseEstimate) -> dict[str, Any]:
        """This frame's estimate: confirmed or not, the pose acted on, coasting, lost_target;
        returns the frame's trace row."""
        st = self.st
        st.est = est
        st.tMc = self.kin.se3(self.setup.cam_frame)
        T_new = st.tMc.homogeneous @ est.cMo
        servo = st.phase in SERVO_PHASES
        gated = self._gated(est, T_new, servo)
        confirmed = est.ok and not gated
        st.confirmed_now = confirmed
        st.gated_frames += int(gated)
        st.rejected = gated
        self._acting_pose(t, est, T_new, confirmed)
        serving = self._coasting(t, confirmed, servo)
        self._check_lost(t, est, serving)
        return self._perception_row(t, est, gated, confirmed)

    def _gated(self, est: PoseEstimate, T_new: np.ndarray, servo: bool) -> bool:
        """The tracked pose (torso frame) rejected by the gate."""
        sv, st = self.cfg.servo, self.st
        gated = False
        if est.ok and st.confirmed_once and servo:
            # The cube does not move before the hand closes, so a tracked pose (torso frame) far
            # from the reference is the tracker drifting, e.g. on the occluding hand. Reference:
            # the last confirmed pose; in grasp, the pose at the end of pre-grasp (clear view).
            ref = st.T_ref if st.T_ref is not None else st.T_to
            dt, dr = pose_distance(T_new, ref)
            gated = dt > sv.gate_m or dr > sv.gate_deg
        return gated

    def _acting_pose(self, t: float, est: PoseEstimate, T_new: np.ndarray, confirmed: bool) -> None:
        """The cube pose the tasks act on (``cMo``, and ``T_to`` in the torso frame)."""
        st = self.st
        if confirmed:
            if not st.confirmed_once:
                st.confirmed_once, st.t_confirm = True, t
                st.confirm_cMo = est.cMo.copy()
            st.T_to = T_new
            st.cMo = est.cMo
            st.lost_run = 0
            st.t_last_confirmed = t
        else:
            st.lost_run += 1
            # Acting on: the last confirmed cube pose (torso frame; static until the hand closes)
            # seen from the current camera pose (encoders + kinematics). Before any confirmation:
            # the unconfirmed estimate, drawn in the overlays but never acted on.
            if st.confirmed_once:
                st.cMo = st.tMc.inverse().homogeneous @ st.T_to
            else:
                st.cMo = est.cMo

    def _coasting(self, t: float, confirmed: bool, servo: bool) -> bool:
        """The stretch without a confirmed pose, coasting, whether the tasks act; returns whether
        this is a servo frame after the first confirmation."""
        sv, st = self.cfg.servo, self.st
        st.coast_s = 0.0 if confirmed or not st.confirmed_once else t - st.t_last_confirmed
        serving = st.confirmed_once and servo
        if serving:
            st.servo_frames += 1
            st.confirmed_frames += int(confirmed)
            st.longest_coast[st.phase] = max(st.longest_coast[st.phase], st.coast_s)
        # Unconfirmed frames while servoing: coast on the last confirmed pose (or stand still).
        # After the hand closed (the cube moves with it), the head acts on confirmed poses only.
        may_coast = sv.coast_when_lost and (st.phase != PHASE_PREGRASP or sv.coast_in_pregrasp)
        st.coasting = serving and not confirmed and may_coast
        st.active = st.confirmed_once and (confirmed or st.coasting)
        st.coast_frames += int(st.coasting)
        return serving

    def _check_lost(self, t: float, est: PoseEstimate, serving: bool) -> None:
        """lost_target: no confirmed pose within confirm_timeout_s, or coasting too long."""
        sv, st = self.cfg.servo, self.st
        if not st.confirmed_once:
            if t - st.t_start >= sv.confirm_timeout_s - 1e-9:
                st.declared = "lost_target"
                st.lost_reason = (
                    f"no pose confirmed by the image within {sv.confirm_timeout_s:g} s"
                    f" ({est.reason or 'tracker not ok'})"
                )
        elif serving and st.coast_s > self._max_coast(st.phase) + 1e-9:
            st.declared = "lost_target"
            st.lost_reason = f"{st.phase}: no confirmed pose for {st.coast_s:.2f} s"

    def _perception_row(
        self, t: float, est: PoseEstimate, gated: bool, confirmed: bool
    ) -> dict[str, Any]:
        st = self.st
        T = st.T_to
        p, rv = est.cMo[:3, 3], pin.log3(est.cMo[:3, :3])
        return {
            "t": t,
            "phase": st.phase,
            "track_ok": bool(est.ok),
            "gated": bool(gated),
            "confirmed": bool(confirmed),
            "coasting": bool(st.coasting),
            "coast_s": st.coast_s,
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
        sv, st = self.cfg.servo, self.st
        img = st.img if st.img is not None else self.robot.get_image(sv.camera, sv.resolution)
        cMt = st.tMc.inverse().homogeneous
        poses = [st.cMo, cMt @ mt.control_pose(self.kin, self.setup.gMC).homogeneous]
        if st.T_tD is not None and st.phase in SERVO_PHASES:
            poses.append(cMt @ st.T_tD)
        return _annotate(self.source, img, st.est, self.setup.intr, poses)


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
