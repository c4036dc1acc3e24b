"""Tests of the exact free flight, the held (constrained) motion and the crossing search."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from tunedimpact import Parameters
from tunedimpact.engine.flight import (
    EXIT_LOWER,
    EXIT_NONE,
    EXIT_STICK,
    EXIT_UPPER,
    FlightModel,
    HeldModel,
    LinearSystem,
    first_crossing,
)


@pytest.mark.parametrize("zeta", [0.0, 0.02])
def test_flight_matches_solve_ivp(zeta):
    sysm = LinearSystem.from_parameters(Parameters(damping=zeta, force=0.01), 0.3)
    fm = FlightModel.build(sysm)
    s0 = np.array([0.01, 0.3, -0.02, 0.5])
    mi = np.linalg.inv(sysm.mass)

    def rhs(t, s):
        a = mi @ (sysm.force * np.cos(sysm.omega * t) - sysm.damping @ s[2:]
                  - sysm.stiffness @ s[:2])
        return np.concatenate([s[2:], a])

    tt = np.linspace(1.0, 30.0, 40)
    sol = solve_ivp(rhs, (1.0, 30.0), s0, method="DOP853", rtol=1e-13, atol=1e-15, t_eval=tt)
    np.testing.assert_allclose(fm.state(1.0, s0, tt), sol.y.T, atol=1e-11)


def test_undamped_exponents_are_imaginary():
    fm = FlightModel.build(LinearSystem.from_parameters(Parameters(), 0.33))
    assert np.all(fm.lam.real == 0.0)


def test_held_constraint_force_matches_equations():
    # Held at y = ±1: M11 x'' + C11 x' + K11 x + K12 y = f cos ωτ, and the stop force is
    # F_c = M21 x'' + C21 x' + K21 x + K22 y − 0 (second row of Eq. 1 with y'' = 0).
    p = Parameters(damping=(0.01, 0.03), force=0.01)
    sysm = LinearSystem.from_parameters(p, 0.3)
    m, c, k, w = sysm.mass, sysm.damping, sysm.stiffness, sysm.omega
    for value in (1.0, -1.0, 0.0):
        held = HeldModel.build(sysm, value)
        r0 = np.array([0.02, -0.01])
        tt = np.linspace(2.0, 20.0, 25)
        fc = held.constraint_force(2.0, r0, tt)
        xs = held.flight.state(2.0, r0, tt)
        x, xd = xs[:, 0], xs[:, 1]
        xdd = (p.force * np.cos(w * tt) - c[0, 0] * xd - k[0, 0] * x - k[0, 1] * value) / m[0, 0]
        direct = m[1, 0] * xdd + c[1, 0] * xd + k[1, 0] * x + k[1, 1] * value
        np.testing.assert_allclose(fc, direct, atol=1e-13)


def test_held_one_dof_force():
    sysm = LinearSystem.impact_oscillator(0.5, 0.5, 0.2)
    held = HeldModel.build(sysm, 0.2)
    tt = np.linspace(0, 10, 11)
    np.testing.assert_allclose(held.constraint_force(0.0, np.zeros(0), tt),
                               0.2 - np.cos(0.5 * tt), atol=1e-15)


def _q(d, lam, p, omega, c, t0, t):
    t = np.asarray(t)
    return (np.exp(np.multiply.outer(t - t0, lam)) @ d).real + (p * np.exp(1j * omega * t)).real + c


@settings(max_examples=60, deadline=None)
@given(amp=st.floats(0.1, 2.0), w=st.floats(0.3, 3.0), phase=st.floats(0, 2 * np.pi),
       amp2=st.floats(0.0, 1.0), w2=st.floats(0.3, 3.0), c=st.floats(-0.5, 0.5),
       hi=st.floats(0.2, 2.5))
def test_first_crossing_never_skips(amp, w, phase, amp2, w2, c, hi):
    # q = amp cos(w τ + phase) + amp2 cos(w2 τ) + c, compared with dense sampling.
    lam = np.array([1j * w, -1j * w])
    d = 0.5 * amp * np.array([np.exp(1j * phase), np.exp(-1j * phase)])
    assume(abs(_q(d, lam, amp2, w2, c, 0.0, 0.0)) < hi - 1e-9)
    res = first_crossing(d, lam, amp2, w2, c, 0.0, 40.0, lower=-hi, upper=hi)
    tt = np.linspace(0.0, res.time, 20001)
    q = _q(d, lam, amp2, w2, c, 0.0, tt)
    assert np.all(np.abs(q[:-1]) < hi + 1e-12)
    if res.code in (EXIT_UPPER, EXIT_LOWER):
        qc = _q(d, lam, amp2, w2, c, 0.0, res.time)
        assert abs(qc - res.code * hi) < 1e-11
    else:
        assert res.code == EXIT_NONE
        tt = np.linspace(0.0, 40.0, 200001)
        assert np.all(np.abs(_q(d, lam, amp2, w2, c, 0.0, tt)) < hi + 1e-9)


@pytest.mark.parametrize("miss", [1e-6, 1e-10, -1e-10, -1e-6])
def test_near_grazing_crossings(miss):
    # q = −cos(τ − τ₀) against a bound at 1 + miss (miss < 0: a shallow crossing pair
    # around τ₀ + π; miss > 0: a near miss that must not be reported).
    lam = np.array([1j, -1j])
    d = np.array([-0.5, -0.5], dtype=complex)
    res = first_crossing(d, lam, 0j, 1.0, 0.0, 0.5, 5.0, upper=1.0 + miss)
    if miss > 0:
        assert res.code == EXIT_NONE
    else:
        assert res.code == EXIT_UPPER
        assert abs(res.time - (0.5 + math.acos(-(1.0 + miss)))) < 1e-9
    assert res.steps < 200


def test_departure_rules():
    lam = np.array([1j, -1j])
    # q = cos τ at τ = 0 sits at the upper bound 1 with q' = 0, q'' < 0: leaves downward.
    d = np.array([0.5, 0.5], dtype=complex)
    res = first_crossing(d, lam, 0j, 1.0, 0.0, 0.0, 20.0, lower=-0.9, upper=1.0, depart=1)
    assert res.code == EXIT_LOWER and abs(res.time - math.acos(-0.9)) < 1e-12
    # q = −cos τ + 2 at the upper bound 1 with q'' > 0: pushed onto the stop → stick.
    res = first_crossing(-d, lam, 0j, 1.0, 2.0, 0.0, 20.0, upper=1.0, depart=1)
    assert res.code == EXIT_STICK
    # Starting at the upper bound, moving up: an impact at once.
    d2 = np.array([-0.5j, 0.5j])  # q = sin τ
    res = first_crossing(d2, lam, 0j, 1.0, 1.0, 0.0, 20.0, upper=1.0, depart=1)
    assert res.code == EXIT_UPPER and res.time == 0.0


@settings(max_examples=60, deadline=None)
@given(amp=st.floats(0.2, 2.0), w=st.floats(0.3, 3.0), u=st.floats(-0.95, 0.95),
       start=st.floats(0.01, 0.9))
def test_transversal_crossing_closed_form(amp, w, u, start):
    # q = amp sin(wτ) rises from −amp at τ = −π/2w; it first reaches amp·u at asin(u)/w.
    lam = np.array([1j * w, -1j * w])
    t_root = math.asin(u) / w
    t0 = (-math.pi / 2 + start * (math.asin(u) + math.pi / 2)) / w
    d = np.array([-0.5j * amp, 0.5j * amp]) * np.exp(lam * t0)  # referred to τ₀
    res = first_crossing(d, lam, 0j, w, 0.0, t0, t0 + 50.0, lower=-amp - 1.0, upper=amp * u)
    assert res.code == EXIT_UPPER
    assert abs(res.time - t_root) < 1e-12
    assert res.steps <= 12


def _harmonic_derivatives(a1, w1, a2, w2, t, order):
    """q⁽ᵏ⁾(t), k < order, of q = a1 sin(w1 τ) + a2 cos(w2 τ), and the bound of q⁽ᵒʳᵈᵉʳ⁾."""
    der = np.array([a1 * w1**k * math.sin(w1 * t + k * math.pi / 2)
                    + a2 * w2**k * math.cos(w2 * t + k * math.pi / 2) for k in range(order)])
    return der, abs(a1) * w1**order + abs(a2) * w2**order


@settings(max_examples=200, deadline=None)
@given(a1=st.floats(0.1, 2.0), w1=st.floats(0.3, 3.0), a2=st.floats(0.0, 1.0),
       w2=st.floats(0.3, 5.0), t=st.floats(0.0, 10.0), target=st.floats(-2.5, 2.5))
# Found by hypothesis: q′ ≈ 0 at t, Newton on P had not converged after 12 steps and its h
# was returned as P's root (the bracket was still true, the estimate 0.21 off).
@example(a1=1.0, w1=2.8125, a2=0.0, w2=1.0, t=2.8125, target=0.0)
def test_monotone_bracket_certificate_is_true(a1, w1, a2, w2, t, target):
    # Whenever the bracket is certified, q must move monotonically to the target and past
    # it within [t, t + H] (checked by dense sampling of the exact q and q′).
    from tunedimpact.engine.flight import _ORDER, _monotone_bracket

    der, bm = _harmonic_derivatives(a1, w1, a2, w2, t, _ORDER)
    sgn = 1.0 if der[1] > 0 else -1.0
    h, hc = _monotone_bracket(der, bm, target, sgn, 1e-13, 1e-13, 20.0, np.empty(_ORDER))
    if hc == 0.0:
        return
    s = np.linspace(0.0, hc, 4001)
    q = a1 * np.sin(w1 * (t + s)) + a2 * np.cos(w2 * (t + s))
    q1 = a1 * w1 * np.cos(w1 * (t + s)) - a2 * w2 * np.sin(w2 * (t + s))
    assert np.all(sgn * q1 > 0.0)
    assert sgn * (target - q[0]) > 0.0 and sgn * (q[-1] - target) > 0.0
    # The estimate h (root of the Taylor polynomial) is off by at most the margin H − h
    # that the certificate added for the remainder, up to the sampling resolution.
    root = s[np.argmax(sgn * (q - target) >= 0.0)]
    assert 0.0 < h <= hc and abs(root - h) <= 2.0 * (hc - h) + hc / 4000
