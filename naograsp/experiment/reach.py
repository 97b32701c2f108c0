"""The seated arm's reach over the table, from the kinematics alone (never from trial outcomes).

A cube position is *reachable* when the right arm can put the grasp point above the cube centre,
with the fingers and thumb side by side (wrist z axis parallel to the table), at both heights the
grasp needs — the servo height and the grasp height — inside the joint limits and without the
hand or forearm entering the table, the torso or the thighs. It is the boundary drawn on the
success map (paper 000, Fig. 1(c)) and the share of the sampled region the arm can reach.

Planning and plotting only: this module uses the simulator's geometry and is never a controller
input (the methods declare `unreachable` from their own kinematics and encoders).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from naograsp import campaign as camp
from naograsp.control.linalg import norm, solve
from naograsp.kinematics.model import NaoKinematics, default_kinematics
from naograsp.robot.interface import arm_joints
from naograsp.robot.postures import posture

ARM = arm_joints("R")
# Tolerances of the virtual-thumb method's own moves (configs/virtual_thumb.toml
# position_tol_m, orientation_tol_deg): a pose within them counts as reached.
POSITION_TOL_M = 0.003
WRIST_TILT_TOL_DEG = 4.0
# Penetration allowed before a contact counts as a collision: the palm may rest on the table
# (the grasp height puts the palm's lower face at the table top), not go through it.
PENETRATION_TOL_M = 0.002
# Weights of the IK rows: grasp point (3), wrist z . n, and the soft finger-axis row.
_IK_WEIGHTS = np.array([1.0, 1.0, 1.0, 0.05, 0.3 * 0.05])


def _cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of two 3-vectors (the same products and differences, without its
    axis handling, which was a third of the reach grid's time)."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0))


@dataclass(frozen=True)
class ReachGrid:
    """Reachability on a grid of cube positions (F_n): ``mask[i, j]`` for (xs[j], ys[i])."""

    xs: np.ndarray
    ys: np.ndarray
    mask: np.ndarray

    def as_tuple(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.xs, self.ys, self.mask

    def share_inside(self, vertices: np.ndarray) -> float:
        """Share of the grid points inside the polygon ``vertices`` that are reachable."""
        from naograsp.campaign.sampling import points_in_polygon

        gx, gy = np.meshgrid(self.xs, self.ys, indexing="xy")
        inside = points_in_polygon(np.column_stack([gx.ravel(), gy.ravel()]), vertices)
        if not inside.any():
            return 0.0
        return float(self.mask.ravel()[inside].mean())


class ReachChecker:
    """Level-hand IK at a cube position, then a collision check of the solution in MuJoCo."""

    def __init__(
        self,
        table_height: float,
        cube_size: float,
        grasp_point: tuple[float, float, float],
        heights: tuple[float, ...],
        kin: NaoKinematics | None = None,
    ) -> None:
        from naograsp.sim.scene import SceneConfig, TableConfig
        from naograsp.sim.world import GroundTruth, SimWorld

        self.kin = kin or default_kinematics()
        scene = SceneConfig(table=TableConfig(height=table_height), cube_xy=(0.0, 0.25))
        self.world = SimWorld(scene)  # cube parked at the table's far side, out of the arm's way
        self.T_nt = GroundTruth(self.world).torso_pose()  # torso in F_n (the world frame)
        self.table_height = table_height
        self.cube_size = cube_size
        self.grasp_point = np.asarray(grasp_point, dtype=float)
        self.heights = tuple(heights)
        self.idx = self.kin.index(ARM)
        self.lo, self.hi = self.kin.lower[self.idx], self.kin.upper[self.idx]
        q = posture("SitReady")
        self.q0 = np.array([q.get(n, 0.0) for n in self.kin.joint_names])
        self._damping = 1e-6 * np.eye(len(self.idx))

    # -- IK ----------------------------------------------------------------------------------
    def _solve(
        self, q: np.ndarray, target_t: np.ndarray, n_t: np.ndarray
    ) -> tuple[np.ndarray, bool]:
        """Damped Gauss-Newton on (grasp point - target, wrist z . n, 0.3 x finger axis . n); the
        finger pitch row is soft (the 5-joint arm often cannot hold it with the other four)."""
        kin, idx = self.kin, self.idx
        x = q.copy()
        w, w_col, damping = _IK_WEIGHTS, _IK_WEIGHTS[:, None], self._damping
        r, A = np.empty(5), np.empty((5, len(idx)))
        gp, lo, hi = self.grasp_point, self.lo, self.hi
        for _ in range(80):
            kin.update(x)
            T = kin.pose("r_gripper")
            R, p = T[:3, :3], T[:3, 3]
            J = kin.jacobian("r_gripper", ARM, local=False)
            Jw = J[3:]
            g = R @ gp + p
            z, xf = R[:, 2], R[:, 0]
            np.subtract(g, target_t, out=r[:3])
            r[3], r[4] = z @ n_t, xf @ n_t
            A[:3] = J[:3] - pin.skew(g - p) @ Jw
            A[3] = _cross3(z, n_t) @ Jw
            A[4] = _cross3(xf, n_t) @ Jw
            rw, Aw = w * r, w_col * A
            if norm(r[:3]) < 1e-4 and abs(r[3]) < 1e-3:
                break
            dq = -solve(Aw.T @ Aw + damping, Aw.T @ rw)
            step = float(np.max(np.abs(dq)))
            if step > 0.2:
                dq *= 0.2 / step
            x[idx] = np.clip(x[idx] + dq, lo, hi)
        kin.update(x)
        T = kin.pose("r_gripper")
        g = T[:3, :3] @ self.grasp_point + T[:3, 3]
        tilt = np.degrees(np.arcsin(min(1.0, abs(T[:3, 2] @ n_t))))
        ok = np.linalg.norm(g - target_t) < POSITION_TOL_M and tilt < WRIST_TILT_TOL_DEG
        return x, bool(ok)

    # -- collisions ----------------------------------------------------------------------------
    def _collides(self, q: np.ndarray) -> bool:
        angles = dict(zip(self.kin.joint_names, map(float, q), strict=True))
        return self.world.arm_pose_collides(angles, "R", PENETRATION_TOL_M)

    def reachable(
        self, xy: tuple[float, float], seeds: list[np.ndarray]
    ) -> tuple[bool, np.ndarray | None]:
        """(reachable, the grasp-height solution) for a cube centred at ``xy`` (F_n)."""
        R_tn = self.T_nt[:3, :3].T
        n_t = R_tn @ np.array([0.0, 0.0, 1.0])
        sol = None
        for h in self.heights:
            target_n = np.array([xy[0], xy[1], self.table_height + h])
            target_t = R_tn @ (target_n - self.T_nt[:3, 3])
            found = None
            for s in seeds if sol is None else [sol, *seeds]:
                x, ok = self._solve(s, target_t, n_t)
                if ok and not self._collides(x):
                    found = x
                    break
            if found is None:
                return False, None
            sol = found
        return True, sol


_JOBS: dict[tuple, camp.SideTask] = {}  # per process: one job (and its grid) per geometry


def reach_grid_job(
    table_height: float,
    cube_size: float,
    grasp_point: tuple[float, float, float],
    heights: tuple[float, ...],
    extent: tuple[float, float, float, float],
    step: float = 0.01,
) -> ReachJob:
    """`compute_reach_grid` as a side task (``campaign.background``): on a free worker of an
    open pool, so that a sweep's campaign need not wait for it; else here, when its result is
    asked for. Once per process for the same geometry (a reproduction's two sweeps of one method
    share it)."""
    key = (
        float(table_height),
        float(cube_size),
        tuple(float(v) for v in grasp_point),
        tuple(float(h) for h in heights),
        tuple(float(v) for v in extent),
        float(step),
    )
    job = _JOBS.get(key)
    if job is None:
        if len(_JOBS) > 8:
            _JOBS.clear()
        job = _JOBS[key] = camp.background(compute_reach_grid, *key)
    return ReachJob(job)


def reach_grid(*args, **kwargs) -> ReachGrid:
    """The grid of ``reach_grid_job(...)`` (same arguments), now; its arrays are read-only."""
    return reach_grid_job(*args, **kwargs).result()


class ReachJob:
    """A reach grid being computed (``reach_grid_job``); ``result()`` gives it, its arrays
    read-only (a grid from a worker arrives writable)."""

    def __init__(self, job: camp.SideTask) -> None:
        self._job = job

    def result(self) -> ReachGrid:
        grid = self._job.result()
        for a in (grid.xs, grid.ys, grid.mask):
            a.setflags(write=False)
        return grid


def compute_reach_grid(
    table_height: float,
    cube_size: float,
    grasp_point: tuple[float, float, float],
    heights: tuple[float, ...],
    extent: tuple[float, float, float, float],
    step: float = 0.01,
) -> ReachGrid:
    """Reachability on a ``step`` grid over ``extent`` = (x0, x1, y0, y1) of F_n. Each point is
    solved from SitReady's arm and from its grid neighbours' solutions (continuation), so the
    answer depends on the geometry only, not on the order of a sweep."""
    chk = ReachChecker(table_height, cube_size, grasp_point, heights)
    x0, x1, y0, y1 = extent
    xs = np.arange(x0 + step / 2, x1, step)
    ys = np.arange(y0 + step / 2, y1, step)
    mask = np.zeros((len(ys), len(xs)), dtype=bool)
    sols: dict[tuple[int, int], np.ndarray] = {}
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            seeds = [sols[k] for k in ((i - 1, j), (i, j - 1)) if k in sols] + [chk.q0]
            ok, q = chk.reachable((float(x), float(y)), seeds)
            mask[i, j] = ok
            if ok:
                sols[(i, j)] = q
    return ReachGrid(xs, ys, mask)
