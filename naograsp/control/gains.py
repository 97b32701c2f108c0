"""Error regulation laws of the paper: exponential (eq. 4), switching (eq. 5), adaptive (eq. 7).

Every law is ``ė = -λ(‖e‖) e`` with a scalar gain ``λ`` that depends only on the error norm, so a
law is a small frozen dataclass with one method ``gain(e_norm) -> λ``.

Units and time: ``λ`` is a continuous-time rate in s⁻¹ (the error of eq. 4 decays as
``e(t) = e0 exp(-λ t)``). The controller runs at 20 Hz (``dt = 0.05`` s); commanding
``ė = -λ e`` for one period and holding it is the explicit Euler step
``e_{k+1} = (1 - λ dt) e_k``, which decays monotonically for ``λ dt < 1`` and is stable for
``λ dt < 2``. Per step the Euler factor ``1 - λ dt`` is slightly smaller than ``exp(-λ dt)``, so the
discrete law converges a little faster than the continuous one (by ~λ dt / 2 in relative terms);
:func:`continuous_convergence_time` gives the continuous-time theory and
:func:`discrete_convergence_time` the 20 Hz Euler recursion.

Because ``ė`` is parallel to ``e``, the norm obeys the same scalar law ``d‖e‖/dt = -λ(‖e‖) ‖e‖``,
which is what the convergence-time helpers integrate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from naograsp.control.linalg import norm


@runtime_checkable
class GainLaw(Protocol):
    """Anything giving the gain λ (s⁻¹) as a function of the error norm."""

    def gain(self, e_norm: float) -> float: ...


def _check(owner: str, name: str, value: float, *, strict: bool) -> None:
    """Raise ValueError unless ``value`` is finite and > 0 (strict) or >= 0."""
    ok = math.isfinite(value) and (value > 0.0 if strict else value >= 0.0)
    if not ok:
        bound = "> 0" if strict else ">= 0"
        raise ValueError(f"{owner}.{name} must be finite and {bound}, got {value!r}")


@dataclass(frozen=True)
class ExponentialGain:
    """Classical exponential decrease, eq. 4: ``ė = -λ e`` with a constant ``λ`` (s⁻¹)."""

    lam: float

    def __post_init__(self) -> None:
        _check("ExponentialGain", "lam", self.lam, strict=True)

    def gain(self, e_norm: float) -> float:
        """λ, independent of the error norm (eq. 4)."""
        return self.lam


@dataclass(frozen=True)
class SwitchingGain:
    """First proposition, eq. 5: ``λ0`` while ``‖e‖ >= e_lim``, then the faster ``λ1`` below."""

    lam0: float
    lam1: float
    e_lim: float

    def __post_init__(self) -> None:
        _check("SwitchingGain", "lam0", self.lam0, strict=True)
        _check("SwitchingGain", "lam1", self.lam1, strict=True)
        _check("SwitchingGain", "e_lim", self.e_lim, strict=True)
        if self.lam1 < self.lam0:
            raise ValueError(
                f"SwitchingGain.lam1 must be >= lam0 (eq. 5), got lam1={self.lam1!r} "
                f"< lam0={self.lam0!r}"
            )

    def gain(self, e_norm: float) -> float:
        """Eq. 5: λ0 for ``e_norm >= e_lim``, λ1 for ``e_norm < e_lim``."""
        return self.lam0 if e_norm >= self.e_lim else self.lam1


@dataclass(frozen=True)
class AdaptiveGain:
    """Second proposition, eq. 7: ``λ(‖e‖) = λ0 + a exp(-b ‖e‖)``.

    ``λ(0) = λ0 + a`` (largest, near convergence) and ``λ(∞) = λ0``. ``b`` has the inverse unit of
    the error norm. Same law as ViSP's ``vpAdaptiveGain`` (see :meth:`from_visp`).
    """

    lam0: float
    a: float
    b: float

    def __post_init__(self) -> None:
        _check("AdaptiveGain", "lam0", self.lam0, strict=True)
        _check("AdaptiveGain", "a", self.a, strict=False)
        _check("AdaptiveGain", "b", self.b, strict=False)

    def gain(self, e_norm: float) -> float:
        """Eq. 7: ``λ0 + a exp(-b e_norm)``."""
        return self.lam0 + self.a * math.exp(-self.b * e_norm)

    @classmethod
    def from_visp(
        cls, gain_at_zero: float, gain_at_inf: float, slope_at_zero: float
    ) -> AdaptiveGain:
        """Build from ViSP's ``vpAdaptiveGain(gain_at_zero, gain_at_inf, slope_at_zero)``.

        ViSP writes ``λ(x) = a exp(-b x) + c`` with ``c = gain_at_inf``,
        ``a = gain_at_zero - gain_at_inf`` and ``b = slope_at_zero / a``; ``slope_at_zero`` is the
        magnitude of ``dλ/dx`` at ``x = 0``, i.e. ``a b``. With ``a = 0`` the gain is constant.
        """
        a = gain_at_zero - gain_at_inf
        if a < 0.0:
            raise ValueError(
                f"AdaptiveGain.from_visp: gain_at_zero ({gain_at_zero!r}) must be >= "
                f"gain_at_inf ({gain_at_inf!r})"
            )
        _check("AdaptiveGain.from_visp", "slope_at_zero", slope_at_zero, strict=False)
        b = slope_at_zero / a if a > 0.0 else 0.0
        return cls(lam0=gain_at_inf, a=a, b=b)

    @property
    def gain_at_zero(self) -> float:
        """``λ(0) = λ0 + a`` (ViSP's ``gain_at_zero``)."""
        return self.lam0 + self.a

    @property
    def gain_at_inf(self) -> float:
        """``λ(∞) = λ0`` (ViSP's ``gain_at_inf``)."""
        return self.lam0

    @property
    def slope_at_zero(self) -> float:
        """``|dλ/d‖e‖|`` at 0, ``= a b`` (ViSP's ``slope_at_zero``)."""
        return self.a * self.b


def regulated_error_rate(gain: GainLaw, e: np.ndarray, e_norm: float | None = None) -> np.ndarray:
    """Desired error derivative ``ė = -λ(‖e‖) e`` (eqs. 4, 5, 7).

    ``e_norm`` is the norm the gain is scheduled on; by default the Euclidean norm of ``e``. Tasks
    whose error mixes metres and radians pass the translation norm instead (see ``Task``).
    """
    e = np.asarray(e, dtype=float)
    n = norm(e) if e_norm is None else float(e_norm)
    return -gain.gain(n) * e


def switching_time_ratio(lam0: float, lam1: float, e0: float, e_lim: float, e_inf: float) -> float:
    """Eq. 6: ``t1 / tf``, switching-law time over exponential-law time (continuous time).

    ``t1/tf = λ0/λ1 + (1 - λ0/λ1) log(e0/e_lim) / log(e0/e_inf)``, valid for
    ``e_inf <= e_lim <= e0`` and ``e_inf < e0``. The time improvement is ``1 - t1/tf``.
    """
    if not (0.0 < e_inf <= e_lim <= e0 and e_inf < e0):
        raise ValueError(
            f"switching_time_ratio needs 0 < e_inf <= e_lim <= e0 and e_inf < e0, "
            f"got e0={e0!r}, e_lim={e_lim!r}, e_inf={e_inf!r}"
        )
    r = lam0 / lam1
    return r + (1.0 - r) * math.log(e0 / e_lim) / math.log(e0 / e_inf)


def _log_quadrature(gain: GainLaw, e_lo: float, e_hi: float, panels: int = 32) -> float:
    """``∫_{e_lo}^{e_hi} de / (λ(e) e) = ∫ du / λ(exp u)``, composite Gauss–Legendre in u = ln e."""
    nodes, weights = np.polynomial.legendre.leggauss(16)
    edges = np.linspace(math.log(e_lo), math.log(e_hi), panels + 1)
    total = 0.0
    for u0, u1 in zip(edges[:-1], edges[1:], strict=True):
        half = 0.5 * (u1 - u0)
        us = 0.5 * (u0 + u1) + half * nodes
        inv = np.array([1.0 / gain.gain(math.exp(u)) for u in us])
        total += half * float(weights @ inv)
    return total


def continuous_convergence_time(gain: GainLaw, e0: float, e_inf: float) -> float:
    """Time for ``‖e‖`` to fall from ``e0`` to ``e_inf`` under ``d‖e‖/dt = -λ(‖e‖) ‖e‖``.

    ``t = ∫_{e_inf}^{e0} de / (λ(e) e)``. Closed form for eq. 4 (``ln(e0/e_inf)/λ``) and eq. 5
    (``ln(e0/e_lim)/λ0 + ln(e_lim/e_inf)/λ1`` when ``e_inf < e_lim < e0``, the basis of eq. 6);
    numerical quadrature for eq. 7 and any other law. Returns 0 if ``e0 <= e_inf``.
    """
    if e_inf <= 0.0:
        raise ValueError(f"e_inf must be > 0, got {e_inf!r}")
    if e0 <= e_inf:
        return 0.0
    if isinstance(gain, ExponentialGain):
        return math.log(e0 / e_inf) / gain.lam
    if isinstance(gain, SwitchingGain):
        t = 0.0
        if e0 > gain.e_lim:  # segment above e_lim at λ0
            t += math.log(e0 / max(gain.e_lim, e_inf)) / gain.lam0
        if e_inf < gain.e_lim:  # segment below e_lim at λ1
            t += math.log(min(e0, gain.e_lim) / e_inf) / gain.lam1
        return t
    return _log_quadrature(gain, e_inf, e0)


def discrete_convergence_time(
    gain: GainLaw,
    e0: float,
    e_inf: float,
    dt: float,
    max_steps: int = 1_000_000,
) -> float:
    """Time ``k dt`` of the first Euler step with ``‖e_k‖ <= e_inf``, ``e_{k+1} = (1 - λ dt) e_k``.

    The counterpart of :func:`continuous_convergence_time` at the control period `dt` (the
    robot's: ``naograsp.robot.interface.CONTROL_PERIOD_S``; ideal actuation, no delay).
    Raises ValueError if the recursion is unstable (``λ dt >= 2``) or needs more than ``max_steps``.
    """
    e = float(e0)
    for k in range(max_steps + 1):
        if e <= e_inf:
            return k * dt
        factor = 1.0 - gain.gain(e) * dt
        if abs(factor) >= 1.0:
            raise ValueError(f"unstable Euler step: λ dt = {gain.gain(e) * dt:.3g} >= 2")
        e = abs(factor) * e
    raise ValueError(f"no convergence to e_inf={e_inf!r} within {max_steps} steps")


_KINDS: dict[str, type] = {
    "exponential": ExponentialGain,
    "switching": SwitchingGain,
    "adaptive": AdaptiveGain,
}
# The error regulations by name (eq. 4, 5, 7), in the papers' order: the one list of gain names
# (config validation, the mbt method, the compare-gains study and its report read it).
GAIN_KINDS: tuple[str, ...] = tuple(_KINDS)
DEFAULT_GAIN = GAIN_KINDS[0]


def make_gain(kind: str, **params: Any) -> GainLaw:
    """Factory: ``make_gain("exponential", lam=...)``, ``make_gain("switching", lam0=..., lam1=...,
    e_lim=...)`` or ``make_gain("adaptive", lam0=..., a=..., b=...)``."""
    try:
        cls = _KINDS[kind]
    except KeyError:
        raise ValueError(f"unknown gain kind {kind!r}; expected one of {sorted(_KINDS)}") from None
    return cls(**params)
