"""The simulator: scene, world, renderer, simulated robot (the only package importing MuJoCo).

MuJoCo's default warning handler appends every warning to ``MUJOCO_LOG.TXT`` in the working
directory. Importing this package routes them to the ``naograsp.sim`` logger instead (stderr by
default): nothing is written where the user happens to run a command, and a simulation that
diverges is still caught by the trial and recorded as ``sim_error``.
"""

import logging

import mujoco

_log = logging.getLogger("naograsp.sim")


def _mujoco_warning(message: str) -> None:
    _log.warning("MuJoCo warning: %s", message.strip())


mujoco.set_mju_user_warning(_mujoco_warning)
