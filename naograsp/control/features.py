"""Visual features of the papers' tasks, each with its error and interaction matrix.

Conventions shared by every feature (eq. 1, ``ṡ = L V``):

* ``V = (v, ω)`` is the velocity screw of the *moving* sensor frame (camera for the visibility
  task, gripper control point for the arm tasks), linear part first, **expressed in that moving
  frame** (pinocchio's ``LOCAL`` convention, the same ordering as ``pin.Motion``/``pin.exp6``).
* The observed point / target frame is static in the world.
* Camera frame = optical frame (z forward, x right, y down), as in ``perception.camera``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import pinocchio as pin

from naograsp.control import compiled
from naograsp.control.linalg import norm, pinv, skew3

ALL_DOFS: tuple[int, ...] = (0, 1, 2, 3, 4, 5)
"""Rows of the pose feature: (tx, ty, tz, θux, θuy, θuz)."""
XYZ_YAW: tuple[int, ...] = (0, 1, 2, 5)
"""The paper's 4-DOF pre-grasp/grasp selection: position + rotation about z (θu_z).

θu_z equals the yaw angle exactly when the relative rotation is about z only, and approximately
when roll and pitch are small."""


def _skew(w: np.ndarray) -> np.ndarray:
    return skew3(np.asarray(w, dtype=float))


@dataclass(frozen=True)
class PointFeature:
    """Normalised image point ``s = (x, y) = (X/Z, Y/Z)`` of a 3D point ``(X, Y, Z)`` in the camera
    (optical) frame; desired value ``s*`` (``(0, 0)`` centres the point, visibility task).

    ``Z`` is the point depth (> 0). The interaction matrix is eq. 9, for the camera velocity screw
    ``(v, ω)`` expressed in the camera frame::

        L = [[-1/Z,    0, x/Z,     x y, -(1 + x²),  y],
             [   0, -1/Z, y/Z, 1 + y²,      -x y, -x]]

    Eq. 9 as printed has ``-(1 + y²)`` and ``1 + x²`` in the ω_y / ω_x entries (x and y swapped);
    that is a typo: the entries above are the textbook ones (Chaumette & Hutchinson 2006) and match
    finite differences of the projection (``tests/test_control_features.py``).
    """

    x: float
    y: float
    Z: float
    s_star: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        if not self.Z > 0.0:
            raise ValueError(
                f"PointFeature.Z must be > 0 (point in front of camera), got {self.Z!r}"
            )

    @classmethod
    def from_point(
        cls, P_c: Sequence[float] | np.ndarray, s_star: Sequence[float] = (0.0, 0.0)
    ) -> PointFeature:
        """Project a 3D point given in the camera optical frame."""
        X, Y, Z = np.asarray(P_c, dtype=float).reshape(3).tolist()
        if not Z > 0.0:
            raise ValueError(f"PointFeature.from_point: depth Z must be > 0, got {Z!r}")
        out = object.__new__(cls)  # (the fields set as __init__ would, Z checked above)
        out.__dict__.update(x=X / Z, y=Y / Z, Z=Z, s_star=(float(s_star[0]), float(s_star[1])))
        return out

    @property
    def s(self) -> np.ndarray:
        return np.array([self.x, self.y])

    def error(self) -> np.ndarray:
        """``e = s - s*`` (2-vector, dimensionless)."""
        s0, s1 = self.s_star
        return np.array([self.x - float(s0), self.y - float(s1)])

    def interaction_matrix(self) -> np.ndarray:
        """Eq. 9, the 2×6 matrix with ``ṡ = L (v, ω)`` (camera screw in the camera frame)."""
        x, y, iz = self.x, self.y, 1.0 / self.Z
        return np.array(
            [
                [-iz, 0.0, x * iz, x * y, -(1.0 + x * x), y],
                [0.0, -iz, y * iz, 1.0 + y * y, -x * y, -x],
            ]
        )


def _sinc(x: float) -> float:
    """sin(x)/x with its Taylor expansion near 0."""
    if abs(x) < 1e-4:
        return 1.0 - x * x / 6.0
    return float(np.sin(x) / x)


def rotation_block(theta_u: np.ndarray) -> np.ndarray:
    """``L_ω = I - θ/2 [u]× + (1 - sinc θ / sinc²(θ/2)) [u]×²`` of eq. 10 (3×3).

    Written with ``[θu]×`` to stay smooth at θ → 0: ``θ/2 [u]× = ½[θu]×`` and the last term is
    ``c(θ)/θ² [θu]×²`` with ``c(θ)/θ² → 1/12`` as θ → 0.
    """
    tu = np.asarray(theta_u, dtype=float).reshape(3)
    theta = norm(tu)
    W = _skew(tu)
    if theta < 1e-4:
        k = 1.0 / 12.0 + theta * theta / 720.0
    else:
        k = (1.0 - _sinc(theta) / _sinc(theta / 2.0) ** 2) / (theta * theta)
    return np.eye(3) - 0.5 * W + k * (W @ W)


@lru_cache(maxsize=64)
def _row_index(dofs: tuple[int, ...]) -> np.ndarray:
    out = np.array(dofs, dtype=np.int64)
    out.setflags(write=False)
    return out


_VALID_DOFS: dict[tuple, tuple[int, ...]] = {}  # the dofs tuples already checked


def _checked_dofs(dofs: Sequence[int]) -> tuple[int, ...]:
    """``dofs`` as a tuple of distinct indices in 0..5 (``ValueError`` otherwise); a tuple of
    ints seen before is not checked again (the loops build a feature with the same rows every
    period)."""
    key = dofs if type(dofs) is tuple and all(type(i) is int for i in dofs) else None
    out = _VALID_DOFS.get(key) if key is not None else None
    if out is None:
        out = tuple(int(i) for i in dofs)
        if not out or len(set(out)) != len(out) or any(i not in ALL_DOFS for i in out):
            raise ValueError(f"PoseFeature.dofs must be distinct indices in 0..5, got {dofs!r}")
        if key is not None:
            _VALID_DOFS[key] = out
    return out


@dataclass(frozen=True, init=False)
class PoseFeature:
    """Pose feature ``s = (t, θu)`` of the relative pose ``^cM_d`` of the **desired** frame ``d``
    expressed in the **current** (moving) frame ``c`` — the paper's ``^gM_pg`` (pre-grasp) and
    ``^gM_o`` (grasp) — regulated to zero (``s* = 0``, so ``e = s``).

    ``t = ^c t_d`` (m) and ``θu = log3(^c R_d)`` (rad). The velocity screw ``(v, ω)`` is that of
    the current frame, expressed in the current frame. Its exact derivative (target static) is

        ṫ   = -v + [t]× ω
        θu̇  = -L_ω(θu) ω

    i.e. ``L = [[-I, [t]×], [0, -L_ω]]`` with ``L_ω`` written as in eq. 10 (:func:`rotation_block`).

    Sign note: eq. 10 as printed has ``+L_ω`` in the rotation block. That is the form of the
    Chaumette–Hutchinson tutorial, which pairs ``t = ^c t_d`` with the θu of the *inverse* rotation;
    for the θu of ``^c R_d`` itself (the paper's text: the relative pose ``^gM_pg`` regulated to
    zero) the block is ``-L_ω``, as ViSP's ``vpFeatureThetaU`` with ``cRcd`` computes
    (``Lw = [θu/2]× - (I + α[u]×²)``). This sign is verified against finite differences in
    ``tests/test_control_features.py``; with ``+L_ω`` the rotation would diverge under eq. 3.

    ``dofs`` selects rows of ``(tx, ty, tz, θux, θuy, θuz)``; the paper's arm tasks use
    :data:`XYZ_YAW`. Note ``log3`` is ambiguous at θ = π (a 180° error has no preferred direction).
    """

    M: pin.SE3
    dofs: tuple[int, ...] = field(default=ALL_DOFS)

    def __init__(self, M: pin.SE3 | np.ndarray, dofs: Sequence[int] = ALL_DOFS) -> None:
        d = self.__dict__  # (frozen: the fields and caches are written through __dict__)
        if isinstance(M, pin.SE3):
            d["M"] = pin.SE3(M)
        else:
            H = np.asarray(M, dtype=float)
            if H.shape != (4, 4):
                raise ValueError(f"PoseFeature.M must be a pin.SE3 or a 4x4 matrix, got {H.shape}")
            # t and θu straight from the matrix (M itself is made when first read: the servo
            # loops only need t and θu)
            R, t = H[:3, :3].copy(), H[:3, 3].copy()
            tu = np.array(pin.log3(R), dtype=float)
            t.setflags(write=False)
            tu.setflags(write=False)
            d["_R"], d["_t_cache"], d["_tu_cache"] = R, t, tu
        d["dofs"] = _checked_dofs(dofs)

    def __getattr__(self, name: str):
        """``M`` on its first read, from the matrix the feature was given (then a field)."""
        d = self.__dict__
        if name != "M" or "_R" not in d:
            raise AttributeError(name)
        M = d["M"] = pin.SE3(d["_R"], d["_t_cache"])
        return M

    @classmethod
    def from_poses(cls, oMc: pin.SE3, oMd: pin.SE3, dofs: Sequence[int] = ALL_DOFS) -> PoseFeature:
        """From the world poses of the current and desired frames: ``^cM_d = (^oM_c)⁻¹ ^oM_d``."""
        return cls(oMc.actInv(oMd), dofs)

    def select(self, dofs: Sequence[int]) -> PoseFeature:
        """The same relative pose restricted to rows ``dofs`` of (tx, ty, tz, θux, θuy, θuz)."""
        return PoseFeature(self.M, dofs)

    def _value(self, key: str, compute) -> np.ndarray:
        """``compute()`` once per feature (the feature is immutable): the error, its norms and the
        interaction matrix all need ``t`` and ``log3``. The cached array itself (read-only)."""
        d = self.__dict__
        v = d.get(key)
        if v is None:
            v = compute()
            v.setflags(write=False)
            d[key] = v
        return v

    def _t(self) -> np.ndarray:
        return self._value("_t_cache", lambda: np.array(self.M.translation, dtype=float))

    def _tu(self) -> np.ndarray:
        return self._value("_tu_cache", lambda: np.array(pin.log3(self.M.rotation), dtype=float))

    def _rows(self) -> tuple[list[int], list[int], list[int]]:
        """(the selected rows, those of t, those of θu (0..2)), once per feature."""
        rows = self.__dict__.get("_row_lists")
        if rows is None:
            dofs = list(self.dofs)
            rows = (dofs, [i for i in dofs if i < 3], [i - 3 for i in dofs if i >= 3])
            self.__dict__["_row_lists"] = rows
        return rows

    def _row_index(self) -> np.ndarray:
        """The selected rows as an index array (the compiled ``L``), one per ``dofs`` tuple."""
        return _row_index(self.dofs)

    @property
    def translation(self) -> np.ndarray:
        """``t = ^c t_d`` (m), all three components."""
        return self._t().copy()

    @property
    def theta_u(self) -> np.ndarray:
        """``θu = log3(^c R_d)`` (rad), all three components."""
        return self._tu().copy()

    def full_error(self) -> np.ndarray:
        """The 6-vector ``(t, θu)`` before row selection."""
        return np.concatenate([self._t(), self._tu()])

    def error(self) -> np.ndarray:
        """``e = s - s* = s`` restricted to ``dofs`` (metres then radians)."""
        return self._value("_e_cache", lambda: self.full_error()[self._rows()[0]]).copy()

    def interaction_matrix(self) -> np.ndarray:
        """``L = [[-I, [t]×], [0, -L_ω]]`` restricted to the rows ``dofs`` (len(dofs)×6); see the
        class docstring for why the rotation block is ``-L_ω`` of eq. 10."""

        def compute() -> np.ndarray:
            return compiled.pose_interaction_matrix(self._t(), self._tu(), self._row_index())

        return self._value("_L_cache", compute).copy()

    def translation_norm(self) -> float:
        """Norm of the selected translation rows (m): what the gain laws are scheduled on for the
        arm tasks, since Table I gives ``e_lim`` in metres only."""
        rows = self._rows()[1]
        return norm(self._t()[rows]) if rows else 0.0

    def rotation_norm(self) -> float:
        """Norm of the selected θu rows (rad); equals |yaw| for :data:`XYZ_YAW` and a z rotation."""
        rows = self._rows()[2]
        return norm(self._tu()[rows]) if rows else 0.0

    def regulation_norm(self) -> float:
        """Norm used by ``Task`` to schedule the gain: :meth:`translation_norm`."""
        return self.translation_norm()


class ConstantInteractionFeature:
    """Paper 000's servo feature: an image point ``s`` (pixels) regulated to a goal ``s*`` with a
    **constant** interaction matrix ``L̂`` (m×k, ``ṡ ≈ L̂ v``, ``v`` the velocity of the controlled
    point in k directions: the virtual thumb's pixel and the hand's velocity in the
    table-parallel plane, px per m). Paper 000 estimates ``L̂`` "by a few exploratory movements,
    observing the changes of s" (:meth:`estimate`); its [5]: a constant ``L`` is eligible in a
    small workspace.

    ``e = s - s*``; the velocity is ``control.law.constant_matrix_velocity`` (``v = -λ L̂⁺ e``)
    with ``L̂⁺`` (:attr:`L_pinv`) computed once. :meth:`at` gives the feature of a new
    measurement with the same ``L̂``.
    """

    __slots__ = ("L", "L_pinv", "s", "s_star")

    def __init__(
        self,
        L: np.ndarray,
        s: Sequence[float] | np.ndarray | None = None,
        s_star: Sequence[float] | np.ndarray | None = None,
    ) -> None:
        L = np.array(L, dtype=float)
        if L.ndim != 2:
            raise ValueError(f"ConstantInteractionFeature.L must be 2-D, got shape {L.shape}")
        L_pinv = pinv(L)
        L.setflags(write=False)
        L_pinv.setflags(write=False)
        self.L, self.L_pinv = L, L_pinv
        zero = np.zeros(L.shape[0])
        self.s = zero if s is None else np.asarray(s, dtype=float)
        self.s_star = zero if s_star is None else np.asarray(s_star, dtype=float)

    def at(
        self, s: Sequence[float] | np.ndarray, s_star: Sequence[float] | np.ndarray
    ) -> ConstantInteractionFeature:
        """The feature of measurement ``s`` and goal ``s*``, with this ``L̂`` and ``L̂⁺``."""
        out = object.__new__(ConstantInteractionFeature)
        out.L, out.L_pinv = self.L, self.L_pinv
        out.s, out.s_star = np.asarray(s, dtype=float), np.asarray(s_star, dtype=float)
        return out

    def error(self) -> np.ndarray:
        """``e = s - s*`` (pixels)."""
        return self.s - self.s_star

    def interaction_matrix(self) -> np.ndarray:
        """The constant ``L̂`` (read-only)."""
        return self.L

    @classmethod
    def estimate(
        cls, X: np.ndarray, S: np.ndarray, rank_tol: float
    ) -> tuple[ConstantInteractionFeature, float] | None:
        """``L̂`` from exploratory moves: displacements ``X`` (N×k, measured) and observed
        features ``S`` (N×m); least squares ``ΔS = ΔX L̂ᵀ`` on the samples centred on their
        means. Returns (feature, rms residual of the fit) or None when the displacements do not
        span the k directions (rank below k at tolerance ``rank_tol``)."""
        X, S = np.asarray(X, dtype=float), np.asarray(S, dtype=float)
        Xc, Sc = X - X.mean(0), S - S.mean(0)
        if np.linalg.matrix_rank(Xc, tol=rank_tol) < X.shape[1]:
            return None
        Lt, *_ = np.linalg.lstsq(Xc, Sc, rcond=None)  # Sc = Xc L^T
        rms = float(np.sqrt(np.mean((Sc - Xc @ Lt) ** 2)))
        return cls(Lt.T), rms
