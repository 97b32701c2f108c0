"""Gain laws (eqs. 4, 5, 7), eq. 6 and the convergence-time theory, against hand formulas."""

import math

import numpy as np
import pytest

from naograsp.control import (
    AdaptiveGain,
    ExponentialGain,
    SwitchingGain,
    continuous_convergence_time,
    discrete_convergence_time,
    make_gain,
    regulated_error_rate,
    switching_time_ratio,
)


def test_exponential_gain_is_constant():
    g = ExponentialGain(0.7)
    for n in (0.0, 1e-3, 0.5, 10.0):
        assert g.gain(n) == 0.7


def test_switching_gain_and_discontinuity_at_e_lim():
    g = SwitchingGain(lam0=1.0, lam1=4.0, e_lim=0.05)
    assert g.gain(0.3) == 1.0
    assert g.gain(0.05) == 1.0  # ||e|| >= e_lim -> λ0
    assert g.gain(0.05 - 1e-12) == 4.0
    assert g.gain(0.0) == 4.0


def test_adaptive_gain_formula_and_limits():
    g = AdaptiveGain(lam0=0.4, a=3.6, b=8.0)
    for n in (0.0, 0.01, 0.1, 0.5):
        assert g.gain(n) == pytest.approx(0.4 + 3.6 * math.exp(-8.0 * n))
    assert g.gain(0.0) == pytest.approx(4.0)  # λ0 + a
    assert g.gain(100.0) == pytest.approx(0.4, abs=1e-12)  # → λ0
    # monotone decreasing in the norm
    vals = [g.gain(n) for n in np.linspace(0, 1, 50)]
    assert all(x > y for x, y in zip(vals, vals[1:], strict=False))


def test_visp_mapping_hand_case_and_round_trip():
    g = AdaptiveGain.from_visp(gain_at_zero=4.0, gain_at_inf=0.4, slope_at_zero=30.0)
    assert g.lam0 == pytest.approx(0.4)
    assert g.a == pytest.approx(3.6)
    assert g.b == pytest.approx(30.0 / 3.6)  # 8.333...
    assert (g.gain_at_zero, g.gain_at_inf, g.slope_at_zero) == pytest.approx((4.0, 0.4, 30.0))
    # slope_at_zero is |dλ/d||e||| at 0: check with a finite difference
    h = 1e-7
    assert (g.gain(0.0) - g.gain(h)) / h == pytest.approx(30.0, rel=1e-5)
    h2 = AdaptiveGain(lam0=1.2, a=4.8, b=40.0)
    back = AdaptiveGain.from_visp(h2.gain_at_zero, h2.gain_at_inf, h2.slope_at_zero)
    assert (back.lam0, back.a, back.b) == pytest.approx((1.2, 4.8, 40.0))
    flat = AdaptiveGain.from_visp(1.0, 1.0, 0.0)
    assert flat.gain(0.0) == flat.gain(5.0) == 1.0


@pytest.mark.parametrize(
    "ctor, field",
    [
        (lambda: ExponentialGain(-1.0), "lam"),
        (lambda: SwitchingGain(-1.0, 2.0, 0.1), "lam0"),
        (lambda: SwitchingGain(1.0, 2.0, 0.0), "e_lim"),
        (lambda: SwitchingGain(2.0, 1.0, 0.1), "lam1"),
        (lambda: AdaptiveGain(1.0, -0.5, 1.0), "a"),
        (lambda: AdaptiveGain(1.0, 0.5, -1.0), "b"),
        (lambda: AdaptiveGain(-1.0, 0.5, 1.0), "lam0"),
    ],
)
def test_validation_names_the_field(ctor, field):
    with pytest.raises(ValueError, match=rf"\.{field} ") as info:
        ctor()
    assert "\n" not in str(info.value)


def test_make_gain_factory():
    assert make_gain("exponential", lam=2.0) == ExponentialGain(2.0)
    assert make_gain("switching", lam0=1.0, lam1=5.0, e_lim=0.05) == SwitchingGain(1.0, 5.0, 0.05)
    assert make_gain("adaptive", lam0=1.0, a=2.0, b=3.0) == AdaptiveGain(1.0, 2.0, 3.0)
    with pytest.raises(ValueError, match="unknown gain kind"):
        make_gain("pid", lam=1.0)


def test_regulated_error_rate():
    e = np.array([0.03, -0.04, 0.5])
    g = SwitchingGain(1.0, 5.0, 0.1)
    np.testing.assert_allclose(regulated_error_rate(g, e), -1.0 * e)  # ||e|| ≈ 0.503 >= 0.1
    np.testing.assert_allclose(regulated_error_rate(g, e, e_norm=0.05), -5.0 * e)


def test_eq6_paper_visibility_case_gives_45_percent():
    # Table I visibility values, λ1 = 5 λ0: 0.2 + 0.8 ln(6)/ln(60) = 0.5501 -> 45 % (Section IV-B)
    r = switching_time_ratio(lam0=1.0, lam1=5.0, e0=0.3, e_lim=0.05, e_inf=0.005)
    assert r == pytest.approx(0.2 + 0.8 * math.log(6) / math.log(60))
    assert 1 - r == pytest.approx(0.45, abs=0.005)


def _simulated_time(gain, e0, e_inf, dt):
    """First time the scalar Euler recursion e <- e (1 - λ(e) dt) reaches e_inf."""
    e, t = e0, 0.0
    while e > e_inf:
        e *= 1.0 - gain.gain(e) * dt
        t += dt
    return t


@pytest.mark.parametrize(
    "lam0, lam1, e0, e_lim, e_inf",
    [(1.0, 5.0, 0.3, 0.05, 0.005), (1.2, 6.0, 0.25, 0.05, 0.005), (2.0, 3.0, 1.0, 0.5, 0.01)],
)
def test_eq6_matches_simulated_switching_law(lam0, lam1, e0, e_lim, e_inf):
    dt = 2e-5
    t1 = _simulated_time(SwitchingGain(lam0, lam1, e_lim), e0, e_inf, dt)
    tf = _simulated_time(ExponentialGain(lam0), e0, e_inf, dt)
    assert t1 / tf == pytest.approx(switching_time_ratio(lam0, lam1, e0, e_lim, e_inf), abs=2e-3)


def test_eq6_domain():
    with pytest.raises(ValueError):
        switching_time_ratio(1.0, 2.0, e0=0.01, e_lim=0.05, e_inf=0.005)


def _rk4_time(gain, e0, e_inf, dt=1e-3):
    """RK4 on u = ln e, du/dt = -λ(e^u); linear interpolation of the crossing of ln e_inf."""
    f = lambda u: -gain.gain(math.exp(u))  # noqa: E731
    u, t, target = math.log(e0), 0.0, math.log(e_inf)
    while True:
        k1 = f(u)
        k2 = f(u + dt / 2 * k1)
        k3 = f(u + dt / 2 * k2)
        k4 = f(u + dt * k3)
        u_new = u + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if u_new <= target:
            return t + dt * (u - target) / (u - u_new)
        u, t = u_new, t + dt


def test_continuous_convergence_time_closed_forms():
    assert continuous_convergence_time(ExponentialGain(0.5), 0.3, 0.005) == pytest.approx(
        math.log(60) / 0.5
    )
    g = SwitchingGain(0.5, 2.5, 0.05)
    assert continuous_convergence_time(g, 0.3, 0.005) == pytest.approx(
        math.log(6) / 0.5 + math.log(10) / 2.5
    )
    # the ratio of the two closed forms is eq. 6
    ratio = continuous_convergence_time(g, 0.3, 0.005) / continuous_convergence_time(
        ExponentialGain(0.5), 0.3, 0.005
    )
    assert ratio == pytest.approx(switching_time_ratio(0.5, 2.5, 0.3, 0.05, 0.005))
    assert continuous_convergence_time(g, 0.04, 0.005) == pytest.approx(math.log(8) / 2.5)
    assert continuous_convergence_time(g, 0.3, 0.1) == pytest.approx(math.log(3) / 0.5)
    assert continuous_convergence_time(g, 0.004, 0.005) == 0.0


@pytest.mark.parametrize(
    "gain, e0, e_inf",
    [
        (AdaptiveGain(0.156, 0.624, 17.5), 0.3, 0.005),
        (AdaptiveGain(1.2, 4.8, 40.0), 0.25, 0.005),
        (AdaptiveGain(1.2, 4.8, 520.0), 0.005, 0.001),
    ],
)
def test_continuous_convergence_time_adaptive_vs_rk4(gain, e0, e_inf):
    assert continuous_convergence_time(gain, e0, e_inf) == pytest.approx(
        _rk4_time(gain, e0, e_inf), rel=1e-6
    )


def test_adaptive_with_zero_a_is_exponential():
    assert continuous_convergence_time(AdaptiveGain(0.8, 0.0, 3.0), 0.3, 0.005) == pytest.approx(
        math.log(60) / 0.8, rel=1e-9
    )


def test_discrete_convergence_time_exponential_closed_form():
    lam, dt = 0.4, 0.05
    k = math.ceil(math.log(0.3 / 0.005) / -math.log(1 - lam * dt))
    assert discrete_convergence_time(ExponentialGain(lam), 0.3, 0.005, dt) == pytest.approx(k * dt)
    with pytest.raises(ValueError, match="unstable"):
        discrete_convergence_time(ExponentialGain(50.0), 0.3, 0.005, dt)
