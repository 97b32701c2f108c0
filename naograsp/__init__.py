"""naograsp — simulated vision-based grasping with the Nao humanoid robot.

Packages, lowest layer first (an import goes only down; tests/test_layering.py):
  paths, paper_reference  the shipped files; every published figure of the two papers
  control     gain laws (eq. 4, 5, 7), visual features (eq. 9, 10), tasks, control law (eq. 3)
  kinematics  Pinocchio model built from scenes/nao.xml
  perception  camera model, blob detector, table plane, model-based edge tracker
  robot       the robot interface a controller talks to (ALMotion / ALVideoDevice-shaped),
              realism profiles, postures, Nao's published facts
  methods     the two grasp methods (virtual thumb, model-based servo), the plugin registry
  sim         MuJoCo world, renderer, simulated robot (the only package importing mujoco)
  modelgen    the generator of scenes/nao.xml
  campaign    the campaign engine (parallel, resumable; imports nothing else of naograsp)
  experiment  configs, trials, the papers' studies
  reports     figures, tables, the reproduction's report
  commands    the library API of the commands; bench: `naograsp bench`
  cli         the command line
"""

import os
import sys

if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY") and sys.platform != "darwin":
    # Offscreen software rendering through Mesa's EGL on headless machines.
    os.environ["MUJOCO_GL"] = "egl"
if os.environ.get("MUJOCO_GL") == "egl":
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

if "qi" not in sys.modules and "coal" not in sys.modules:
    # LibQi (the optional `naoqi` extra: naograsp.robot.naoqi) must be loaded before Pinocchio's
    # collision library `coal`: loaded after it, a qi.Session's failed connect is never reported
    # (its future times out instead of "connection refused") and closing that session hangs
    # for ever (measured with qi 3.1.5 and the cmeel pin wheels). Loading it first costs ~0.1 s.
    try:
        import qi  # noqa: F401
    except ImportError:
        pass

__version__ = "0.1.0"
