import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import pytest  # noqa: E402

try:  # LibQi before any test module imports pinocchio (naograsp.robot.naoqi.check_load_order)
    import qi  # noqa: E402, F401
except ImportError:
    pass


@pytest.fixture(scope="session")
def world():
    from naograsp.sim.world import SimWorld

    return SimWorld()


@pytest.fixture(scope="session")
def kin():
    from naograsp.kinematics.model import NaoKinematics

    return NaoKinematics()
