"""Nao's kinematics with Pinocchio, built from the same scenes/nao.xml the simulator loads.

All poses are expressed in the `torso` frame (the root of the kinematic tree, NAOqi's FRAME_TORSO).
Joint vectors follow the model's joint order (`NaoKinematics.joint_names`), which is also the
MuJoCo order, so encoder readings map one to one.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from functools import lru_cache
from pathlib import Path

import numpy as np
import pinocchio as pin

from naograsp.paths import NAO_XML


def hand_couplings(xml_path: Path | str) -> dict[str, tuple[tuple[str, ...], float]]:
    """The joints each hand motor drives, from the model file's equality couplings
    (``joint1 = polycoef[1] x joint2``, written from the facts sheet's ~1.0 x Hand by
    naograsp.modelgen.nao_xml): ``{"RHand": (finger and thumb joints, ratio), ...}``."""
    followers: dict[str, list[str]] = {}
    ratios: dict[str, set[float]] = {}
    for eq in ET.parse(xml_path).getroot().iter("equality"):
        for c in eq.iter("joint"):
            driver = c.get("joint2", "")
            if driver.endswith("Hand"):
                followers.setdefault(driver, []).append(c.get("joint1", ""))
                ratios.setdefault(driver, set()).add(float(c.get("polycoef", "").split()[1]))
    out = {}
    for driver, names in followers.items():
        if len(ratios[driver]) != 1:
            raise ValueError(f"{xml_path}: the joints of {driver} follow it by different ratios")
        out[driver] = (tuple(names), ratios[driver].pop())
    return out


class NaoKinematics:
    """Forward kinematics and frame Jacobians of Nao (fixed base at `torso`)."""

    def __init__(self, xml_path: Path | str = NAO_XML) -> None:
        self.model = pin.buildModelFromMJCF(str(xml_path))
        self._hands = hand_couplings(xml_path)
        self.data = self.model.createData()
        self.joint_names: tuple[str, ...] = tuple(self.model.names[1:])
        self._joint_index = {n: i for i, n in enumerate(self.joint_names)}
        self.lower = self.model.lowerPositionLimit.copy()
        self.upper = self.model.upperPositionLimit.copy()
        self._q = np.zeros(self.model.nq)
        # Name lookups cached: the control loops ask for the same frames and joint lists every step.
        self._frame_ids: dict[str, int] = {}
        self._indices: dict[tuple[str, ...], np.ndarray] = {}
        self._plans: dict[tuple[str, ...], tuple[np.ndarray, np.ndarray]] = {}
        self._readings: dict[int, np.ndarray] = {}  # full_configuration's buffers
        self._placed: set[int] = set()  # frames placed since the last update()

    @property
    def nq(self) -> int:
        return self.model.nq

    def index(self, names: tuple[str, ...] | list[str]) -> np.ndarray:
        """Positions of the named joints in the model's joint order (a read-only array, cached per
        name tuple)."""
        key = tuple(names)
        idx = self._indices.get(key)
        if idx is None:
            idx = np.array([self._joint_index[n] for n in key], dtype=int)
            idx.setflags(write=False)
            self._indices[key] = idx
        return idx

    def full_configuration(self, names: tuple[str, ...], angles: np.ndarray) -> np.ndarray:
        """Model configuration from NAOqi joint readings: the finger joints follow their hand
        value and RHipYawPitch follows LHipYawPitch (one motor each)."""
        key = names if type(names) is tuple else tuple(names)
        plan = self._plans.get(key)
        if plan is None:
            plan = self._plans[key] = self._configuration_plan(key)
        source, factor = plan
        # q_j = factor_j * reading[source_j]: 1 for a read joint, the coupling ratio for a
        # follower, 0 (times the appended 0) for a joint nobody reads
        n = len(key)
        buf = self._readings.get(n)
        if buf is None:
            buf = self._readings[n] = np.zeros(n + 1)
        buf[:n] = angles  # (the readings and a 0 after them, in a buffer kept per length)
        return buf[source] * factor

    def _configuration_plan(self, names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
        """(for each model joint, the position in ``names`` of the reading it takes (the hand's
        for a finger, LHipYawPitch's for RHipYawPitch, ``len(names)`` -- the appended 0 -- for a
        joint not read), and the factor it is multiplied by)."""
        ji = self._joint_index
        source = np.full(self.model.nq, len(names), dtype=int)
        factor = np.zeros(self.model.nq)
        at = {n: k for k, n in enumerate(names)}
        for n, k in at.items():
            source[ji[n]], factor[ji[n]] = k, 1.0
        for s in "LR":
            if f"{s}Hand" in at:
                followers, ratio = self._hands[f"{s}Hand"]
                for f in followers:
                    source[ji[f]], factor[ji[f]] = at[f"{s}Hand"], ratio
        if "LHipYawPitch" in at and "RHipYawPitch" not in at:
            source[ji["RHipYawPitch"]], factor[ji["RHipYawPitch"]] = at["LHipYawPitch"], 1.0
        source.setflags(write=False)
        factor.setflags(write=False)
        return source, factor

    def frame_id(self, name: str) -> int:
        fid = self._frame_ids.get(name)
        if fid is None:
            fid = self.model.getFrameId(name)
            if fid >= self.model.nframes:
                raise KeyError(f"no frame named {name!r} in {self.model.name}")
            self._frame_ids[name] = fid
        return fid

    def update(self, q: np.ndarray) -> None:
        """Compute forward kinematics and joint Jacobians for configuration q (full vector).

        Frame placements are computed when a frame is first asked for after the update (the
        same ``oMi[parent] * placement`` as ``pin.updateFramePlacements``, for that frame only:
        the loops ask for three or four of the model's ~100 frames)."""
        self._q[:] = q
        pin.computeJointJacobians(self.model, self.data, self._q)
        self._placed.clear()

    def _placement(self, fid: int) -> pin.SE3:
        if fid not in self._placed:
            pin.updateFramePlacement(self.model, self.data, fid)
            self._placed.add(fid)
        return self.data.oMf[fid]

    def pose(self, frame: str) -> np.ndarray:
        """4x4 pose of `frame` in the torso frame, at the configuration of the last update()."""
        return self._placement(self.frame_id(frame)).homogeneous

    def se3(self, frame: str) -> pin.SE3:
        return self._placement(self.frame_id(frame))

    def jacobian(self, frame: str, joints: tuple[str, ...], local: bool = True) -> np.ndarray:
        """6xk Jacobian of `frame`'s velocity screw (v, w) w.r.t. the given joints.

        local=True expresses the screw in the frame itself (what eq. 3 of paper 001 needs for a
        camera or gripper frame); local=False in the torso frame axes at the frame origin."""
        ref = pin.ReferenceFrame.LOCAL if local else pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        fid = self.frame_id(frame)
        J = pin.getFrameJacobian(self.model, self.data, fid, ref)  # (places the frame too)
        self._placed.add(fid)
        return J[:, self.index(joints)]

    def transform(self, q: np.ndarray, frame_a: str, frame_b: str) -> np.ndarray:
        """Pose of frame_b expressed in frame_a, ^aT_b (4x4)."""
        self.update(q)
        return np.linalg.inv(self.pose(frame_a)) @ self.pose(frame_b)


@lru_cache(maxsize=1)
def default_kinematics() -> NaoKinematics:
    """One kinematics model per process."""
    return NaoKinematics()
