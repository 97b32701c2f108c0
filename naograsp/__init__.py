"""naograsp — simulated vision-based grasping with the Nao humanoid robot.

Packages:
  sim         MuJoCo world, renderer, simulated robot (the only package importing mujoco)
  robot       the robot interface a controller talks to (ALMotion / ALVideoDevice-shaped)
  kinematics  Pinocchio model built from scenes/nao.xml
  perception  camera model, blob detector, model-based edge tracker
  control     gain laws (eq. 4, 5, 7), visual features (eq. 9, 10), tasks, control law (eq. 3)
  methods     the two grasp methods (virtual thumb, model-based servo)
  experiment  configs, trials, campaigns, reports
"""

import os
import sys

if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY") and sys.platform != "darwin":
    # Offscreen software rendering through Mesa's EGL on headless machines.
    os.environ["MUJOCO_GL"] = "egl"
if os.environ.get("MUJOCO_GL") == "egl":
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

__version__ = "0.1.0"
