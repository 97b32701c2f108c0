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

Files: ``config.py`` (the configuration), ``geometry.py`` (table plane <-> image, the goal's
footprint), ``arm.py`` (hand state, the arm's tasks and their solve), ``touch.py`` (touch from
the encoders), ``state.py`` (what a run derives once, the state its parts share, the declared
failure), and the run's parts, each an object given what it uses (composed, not inherited):
``perception.py`` (encoders, blob, virtual thumb, clock, trace and frames), ``moves.py`` (the
arm's Cartesian moves), ``phases.py`` (start, approach, exploration), ``servo.py`` (the servo),
``grasp.py`` (descent to the touch, re-servo, closing with the encoder check, lift); ``run.py``
(the method; one run builds the parts and runs the phases in order). The servo law, the
constant-L feature, the level-hand task and the joint-limited solver are ``naograsp.control``'s.
"""

from naograsp.methods.virtual_thumb.arm import (
    ARM,
    CAMERA_FRAME,
    GRIPPER_FRAME,
    HandState,
    arm_limits,
    arm_tasks,
    arm_velocities,
    hand_state,
    orientation_error_deg,
)
from naograsp.methods.virtual_thumb.config import VirtualThumbConfig
from naograsp.methods.virtual_thumb.geometry import (
    CameraView,
    blob_from_oracle,
    fit_footprint,
    footprint_centre,
    predicted_extent,
)
from naograsp.methods.virtual_thumb.phases import HEAD
from naograsp.methods.virtual_thumb.run import VirtualThumbMethod

__all__ = [
    "ARM",
    "CAMERA_FRAME",
    "GRIPPER_FRAME",
    "HEAD",
    "CameraView",
    "HandState",
    "VirtualThumbConfig",
    "VirtualThumbMethod",
    "arm_limits",
    "arm_tasks",
    "arm_velocities",
    "blob_from_oracle",
    "fit_footprint",
    "footprint_centre",
    "hand_state",
    "orientation_error_deg",
    "predicted_extent",
]
