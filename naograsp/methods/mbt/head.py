"""The model-based method's head: the visibility task (HeadYaw, HeadPitch) keeping the cube
centre at the image centre, ``s = (x, y)`` of ``^cT_o``, ``s* = 0``, eq. 9 through the LOCAL
Jacobian of the camera frame (package docstring)."""

from __future__ import annotations

from typing import Any

import numpy as np

from naograsp.control import GainLaw, PointFeature, Task
from naograsp.control.linalg import norm
from naograsp.kinematics.model import NaoKinematics
from naograsp.methods.mbt.state import HEAD, RunSetup, RunState


class HeadTask:
    """The visibility task on the pose the perception acts on (``RunState.cMo``), with its
    gain law; it logs the task's error for its convergence time."""

    def __init__(self, setup: RunSetup, st: RunState, kin: NaoKinematics, gain: GainLaw) -> None:
        self.setup, self.st, self.kin = setup, st, kin
        self.task = Task(gain, damping=setup.cfg.servo.damping)

    def step(self, t: float, row: dict[str, Any]) -> np.ndarray:
        """This frame's head joint velocities (before the speed limit); its columns of the
        trace row (``vis_*``)."""
        st = self.st
        P_c = st.cMo[:3, 3]
        if not st.confirmed_once or not P_c[2] > 1e-3:  # the task starts on a confirmed pose
            return np.zeros(len(HEAD))
        feat = PointFeature.from_point(P_c)
        e = feat.error()
        en = norm(e)
        row.update(vis_ex=e[0], vis_ey=e[1], vis_norm=en, vis_lam=self.task.gain.gain(en))
        if st.vis_logging:
            st.logs["visibility"].add(t, en)
        if not st.active:
            return np.zeros(len(HEAD))
        J = self.kin.jacobian(self.setup.cam_frame, HEAD, local=True)
        return self.task.step(feat, J, t)
