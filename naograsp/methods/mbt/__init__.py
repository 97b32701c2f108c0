"""Model-based-tracking (MBT) 3D visual servoing grasp (paper 001, eqs. 3-10, Tables I-II).

Three tasks run in parallel at the camera rate (20 Hz), each ``q̇ = (L_s J)⁺ ė`` (eq. 3) with
``ė`` from one gain law (eq. 4, 5 or 7, ``--gain``), saturated with ``clip_joint_velocities``:

* **visibility** (HeadYaw, HeadPitch): ``s = (x, y)``, the normalised image coordinates of the
  cube centre ``^cT_o``, ``s* = 0``, ``L_s`` eq. 9, ``J`` the LOCAL Jacobian of
  ``CameraBottom_optical_frame``;
* **pre-grasp**, then **grasp** (right arm, 5 joints): ``s = (t, θu)`` of the relative pose of the
  desired frame in the grasp control frame (``^CM_D``, ``methods.mbt.geometry``), 4 DOF (x, y, z, yaw)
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

Files: ``config.py`` (the configuration), ``geometry.py`` (control frame, targets, level-hand
direction), ``state.py`` (phases, what a run derives once, the state its parts share, the task
logs), and the run's parts, each an object given what it uses (composed, not inherited):
``perception.py`` (confirmation, coasting, overlays), ``head.py`` (the visibility task),
``arm.py`` (the arm's tasks, decisions and lift); ``run.py`` builds them and runs the loop and
the result; ``method.py`` (the method). Features, gain laws, eq. 3, the level-hand
task and the joint-limited solver are ``naograsp.control``'s.
"""

from naograsp.methods.mbt.config import (
    DEFAULT_TOML,
    GAIN_KINDS,
    ArmTaskConfig,
    GraspConfig,
    MbtConfig,
    ServoConfig,
    TrackerSection,
    VisibilityTaskConfig,
)
from naograsp.methods.mbt.method import MbtMethod
from naograsp.methods.mbt.state import ARM, HEAD

__all__ = [
    "ARM",
    "DEFAULT_TOML",
    "GAIN_KINDS",
    "HEAD",
    "ArmTaskConfig",
    "GraspConfig",
    "MbtConfig",
    "MbtMethod",
    "ServoConfig",
    "TrackerSection",
    "VisibilityTaskConfig",
]
