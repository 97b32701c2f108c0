import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import pytest  # noqa: E402

# naograsp loads LibQi (qi) before anything loads Pinocchio's collision library: loaded after it,
# a failed qi connect is never reported and closing that session hangs (naograsp/__init__.py).
# Test modules import pinocchio at their top, so the package is imported here, before them.
import naograsp  # noqa: E402, F401


@pytest.fixture(scope="session")
def world():
    from naograsp.sim.world import SimWorld

    return SimWorld()


@pytest.fixture(scope="session")
def kin():
    from naograsp.kinematics.model import NaoKinematics

    return NaoKinematics()
