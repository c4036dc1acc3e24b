"""Tests of the event-driven simulator against an independent SciPy reference, analytic
results (1-DOF impact oscillator, linear response), energy laws and dense sampling."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from tunedimpact import Parameters, energy, mass_matrix, stiffness_matrix
from tunedimpact.engine.flight import FlightModel, first_crossing
from tunedimpact.engine.simulate import (
    HybridModel,
    Status,
    impact_map,
    simulate,
    steady_state,
)
from tunedimpact.structures import LinearSystem
from tunedimpact.structures.parameters import ParameterError

FIG7 = Parameters(restitution=0.5, force=0.01, damping=0.01)
FIG9 = Parameters(restitution=0.8, force=0.005)


# ---------------------------------------------------------------------------------------
# Independent reference: solve_ivp on the same equations, same impact and sticking rules
# ---------------------------------------------------------------------------------------
def _held_force(sysm, side, t, zr, vr):
    """Acceleration of the free coordinates and F_c, straight from M a = F − Cv − Kz + F_c e_j
    with a_j = 0 (the Appendix's elimination, done as one linear solve)."""
    n, j = sysm.ndof, sysm.stop
    keep = [i for i in range(n) if i != j]
    z = np.empty(n)
    v = np.empty(n)
    z[keep], v[keep] = zr, vr
    z[j] = sysm.upper if side == 1 else sysm.lower
    v[j] = 0.0
    rhs = (sysm.force * np.cos(sysm.omega * t + sysm.phase) + sysm.constant_force
           - sysm.damping @ v - sysm.stiffness @ z)
    a = np.zeros((n, n))
    a[:, : len(keep)] = sysm.mass[:, keep]
    a[j, -1] = -1.0
    sol = np.linalg.solve(a, rhs)
    return sol[: len(keep)], sol[-1]


def reference_run(sysm, t0, s0, n_impacts, stick_velocity=1e-6, rtol=1e-12, atol=1e-14,
                  t_end=np.inf):
    """Impacts (times, stops, post-impact states) and sticking intervals by DOP853."""
    n, j, e, u = sysm.ndof, sysm.stop, sysm.restitution, sysm.direction
    mi = np.linalg.inv(sysm.mass)

    def rhs(t, s):
        a = mi @ (sysm.force * np.cos(sysm.omega * t + sysm.phase) + sysm.constant_force
                  - sysm.damping @ s[n:] - sysm.stiffness @ s[:n])
        return np.concatenate([s[n:], a])

    def ev_hi(t, s):
        return s[j] - sysm.upper

    def ev_lo(t, s):
        return s[j] - sysm.lower

    ev_hi.terminal = ev_lo.terminal = True
    ev_hi.direction, ev_lo.direction = 1, -1
    period = 2 * np.pi / sysm.omega
    t, s = float(t0), np.array(s0, float)
    times, stops, post, stick = [], [], [], []
    mode = 0
    keep = [i for i in range(n) if i != j]
    m = len(keep)
    while len(times) < n_impacts and t < t_end:
        if mode == 0:
            evs = [f for f, b in ((ev_hi, sysm.upper), (ev_lo, sysm.lower)) if np.isfinite(b)]
            sol = solve_ivp(rhs, (t, min(t + 8 * period, t_end)), s, method="DOP853",
                            rtol=rtol, atol=atol, events=evs)
            hit = [(te[0], k) for k, te in enumerate(sol.t_events) if len(te)]
            if not hit:
                t, s = sol.t[-1], sol.y[:, -1]
                continue
            t, k = min(hit)
            side = 1 if evs[k] is ev_hi else -1
            s = sol.y_events[k][0].copy()
            s[j] = sysm.upper if side == 1 else sysm.lower
            s[n:] -= (1 + e) * s[n + j] * u
            times.append(t)
            stops.append(side)
            post.append(s.copy())
            if abs(s[n + j]) <= stick_velocity:
                s2 = s.copy()
                s2[n:] -= s[n + j] * u
                s2[n + j] = 0.0
                _, fc = _held_force(sysm, side, t, s2[keep], s2[n:][keep])
                if side * fc <= 0:
                    s, mode = s2, side
        else:
            side = mode

            def fcs(tt, r, side=side):
                return _held_force(sysm, side, tt, r[:m], r[m:])[1]

            r0 = np.concatenate([s[keep], s[n:][keep]])
            if m == 0:
                grid = np.linspace(t, t + 8 * period, 40001)
                vals = np.array([fcs(x, r0) for x in grid])
                idx = np.flatnonzero(side * vals > 0)
                if idx.size == 0:
                    t = grid[-1]
                    continue
                i = max(idx[0], 1)
                tr = brentq(lambda x, r0=r0: fcs(x, r0), grid[i - 1], grid[i], xtol=1e-15)
                r = r0
            else:
                def rhs_h(tt, r, side=side):
                    a, _ = _held_force(sysm, side, tt, r[:m], r[m:])
                    return np.concatenate([r[m:], a])

                ev = lambda tt, r: fcs(tt, r)
                ev.terminal, ev.direction = True, side
                sol = solve_ivp(rhs_h, (t, t + 8 * period), r0, method="DOP853", rtol=rtol,
                                atol=atol, events=[ev])
                if not len(sol.t_events[0]):
                    t = sol.t[-1]
                    s[keep], s[n:][keep] = sol.y[:m, -1], sol.y[m:, -1]
                    continue
                tr, r = sol.t_events[0][0], sol.y_events[0][0]
            stick.append((t, tr))
            t, mode = tr, 0
            s[keep], s[n:][keep] = r[:m], r[m:]
    return np.array(times), np.array(stops), np.array(post), stick


def _settled(p_or_sys, sigma, n=3000):
    """State just after the last of n impacts from rest (start of a periodic window)."""
    run = simulate(p_or_sys, sigma, None, max_impacts=n)
    return run.t_final, run.final_state


# ---------------------------------------------------------------------------------------
# Reference comparisons
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("label", "make"),
    [
        ("fig7_damped", lambda: LinearSystem.from_parameters(FIG7, 0.17)),
        ("fig9b_undamped", lambda: LinearSystem.from_parameters(FIG9, 0.34)),
        ("oscillator", lambda: LinearSystem.impact_oscillator(2.5, 0.8, 0.0)),
    ],
)
def test_impact_times_match_solve_ivp_on_periodic_cases(label, make):
    sysm = make()
    t0, s0 = _settled(sysm, None)
    ours = simulate(sysm, None, s0, t0=t0, max_impacts=200)
    t, stops, post, _ = reference_run(sysm, t0, s0, 200)
    assert ours.n_impacts == len(t) == 200
    np.testing.assert_array_equal(ours.impact_stop, stops)
    assert np.max(np.abs(ours.impact_time - t)) < 1e-8
    np.testing.assert_allclose(ours.impact_velocity_after, post[:, sysm.ndof:], atol=1e-7)


def test_transient_from_rest_matches_solve_ivp():
    # Damped, with transients and both stops, from rest. This transient is sensitive (the
    # reference's 1e-12 tolerance errors are amplified by near-grazing impacts), so the
    # first 12 impacts are held to 1e-9, all 60 to 1e-6 with the same stop sequence.
    sysm = LinearSystem.from_parameters(Parameters(restitution=0.7, force=0.01,
                                                   damping=(0.02, 0.01)), 0.3)
    ours = simulate(sysm, None, [0, 0.5, 0, 0], max_impacts=60)
    t, stops, _, _ = reference_run(sysm, 0.0, [0, 0.5, 0, 0], 60)
    np.testing.assert_array_equal(ours.impact_stop, stops)
    assert np.max(np.abs(ours.impact_time[:12] - t[:12])) < 1e-9
    assert np.max(np.abs(ours.impact_time - t)) < 1e-6


# ---------------------------------------------------------------------------------------
# Chatter, sticking, release
# ---------------------------------------------------------------------------------------
def test_chatter_sticks_and_releases_where_fc_vanishes():
    sysm = LinearSystem.impact_oscillator(0.5, 0.5, 0.2)
    run = simulate(sysm, None, [0.0, 0.0], t_end=200.0, max_impacts=100_000)
    assert run.status is Status.T_END
    iv = run.sticking_intervals
    assert iv.shape[0] >= 5
    held = HybridModel.build(sysm).held_upper
    for start, end, side in iv[:-1]:
        assert side == 1 and end > start
        # F_c = K s − cos ωτ for the 1-DOF oscillator; zero at release, ≤ 0 while held.
        assert abs(1.0 * 0.2 - math.cos(0.5 * end)) < 1e-12
        assert abs(held.constraint_force(start, np.zeros(0), end)) < 1e-12
        inside = np.linspace(start, end, 50)[1:-1]
        assert np.all(0.2 - np.cos(0.5 * inside) <= 1e-12)
        # Released with zero relative velocity at the stop.
        s = run.trajectory([end])[0]
        assert s[0] == 0.2 and s[1] == 0.0


def test_chatter_matches_reference_release_times():
    sysm = LinearSystem.impact_oscillator(0.5, 0.5, 0.2)
    run = simulate(sysm, None, [0.0, 0.0], t_end=60.0, max_impacts=10_000)
    _, _, _, stick = reference_run(sysm, 0.0, [0.0, 0.0], 10_000, t_end=60.0)
    ref = np.array(stick)
    assert len(stick) >= 3 and run.sticking_intervals.shape[0] == len(stick)
    # Releases are located exactly in both (F_c = 0). The onsets are not compared: the
    # reference's event detection cannot resolve the last hops of a chatter sequence
    # (a whole hop fits in one DOP853 step), which is exactly why the kernel ends chatter
    # analytically; the onset is checked against the accumulation point below.
    np.testing.assert_allclose(run.sticking_intervals[:, 1], ref[:, 1], atol=1e-9)


def test_chatter_onset_is_the_accumulation_point():
    # Near the stop the relative acceleration a is almost constant, so after a rebound at
    # speed v the remaining chatter lasts 2v/(|a|(1 − e)): the onset must sit there.
    sysm = LinearSystem.impact_oscillator(0.5, 0.5, 0.2)
    run = simulate(sysm, None, [0.0, 0.0], t_end=30.0, max_impacts=10_000)
    start = run.sticking_intervals[0, 0]
    k = np.flatnonzero(run.impact_time < start - 1e-12)[-5]
    t_k, v_k = run.impact_time[k], -run.ydot_after[k]
    acc = math.cos(0.5 * t_k) - 0.2  # x'' at the stop: pushes the mass onto it
    assert acc > 0
    predicted = t_k + 2 * v_k / (acc * (1 - 0.5))
    # The hold starts at the first rebound slower than stick_velocity, i.e. before the
    # accumulation point by at most the skipped chatter time 2 v_s/(|a|(1 − e)).
    skipped = 2 * 1e-6 / (acc * (1 - 0.5))
    assert -1e-9 <= predicted - start <= 1.5 * skipped + 1e-3 * (predicted - t_k)


def test_restitution_zero_sticks_at_once():
    sysm = LinearSystem.impact_oscillator(0.5, 0.0, 0.2)
    run = simulate(sysm, None, [0.0, 0.0], t_end=100.0, stick_velocity=0.0)
    assert run.status is Status.T_END and run.n_impacts > 0
    assert np.all(run.ydot_after == 0.0)
    iv = run.sticking_intervals
    # Sticking starts at an impact (when F_c pushes onto the stop; otherwise the mass leaves
    # at once with zero velocity), and every release is at F_c = s − cos ωτ = 0.
    assert iv.shape[0] >= 5
    assert np.all(np.isin(iv[:, 0], np.append(run.impact_time, 0.0)))
    np.testing.assert_allclose(0.2 - np.cos(0.5 * iv[:-1, 1]), 0.0, atol=1e-12)


def test_paper_model_restitution_zero_departs_or_sticks():
    p = Parameters(restitution=0.0, force=0.01, damping=0.01)
    run = simulate(p, 0.3, [0, 0.5, 0, 0], t_end=400.0, stick_velocity=0.0)
    assert run.status is Status.T_END and run.n_impacts > 10
    assert np.all(run.ydot_after == 0.0)
    _assert_inside(run)


def test_paper_model_chatter_releases_with_fc_zero():
    p = Parameters(restitution=0.5, force=0.2, damping=0.01)
    run = simulate(p, 0.3, [0, 0.5, 0, 0], t_end=1000.0, max_impacts=100_000)
    assert run.status is Status.T_END
    iv = run.sticking_intervals
    assert iv.shape[0] > 3
    model = run.model
    for start, end, side in iv[:-1]:
        held = model.held_upper if side == 1 else model.held_lower
        s_rel = run.trajectory([end])[0]
        assert abs(held.constraint_force(end, s_rel[[0, 2]], end)) < 1e-10
        inner = np.linspace(start, end, 9)[1:-1]
        s_in = run.trajectory(inner)
        assert np.all(s_in[:, 1] == side) and np.all(s_in[:, 3] == 0.0)
        fc = held.constraint_force(start, run.trajectory([start])[0][[0, 2]], inner)
        assert np.all(side * fc <= 1e-12)
    _assert_inside(run)


# ---------------------------------------------------------------------------------------
# The 1-DOF impact oscillator: closed-form period-one orbit
# ---------------------------------------------------------------------------------------
def period_one_velocity(omega, r, s):
    """Impact velocity V and forcing phase φ of the period-one orbit of x'' + x = cos ωτ,
    x ≤ s, x'⁺ = −r x'⁻ (docs/theory.md, Simulation: closed form)."""
    period = 2 * np.pi / omega
    gam = 1.0 / (1.0 - omega**2)
    cot = 1.0 / math.tan(period / 2)
    a = ((1 + r) * cot / 2) ** 2 + ((1 - r) / (2 * omega)) ** 2
    b = s * (1 + r) * cot
    c = s * s - gam * gam
    v = (-b + math.sqrt(b * b - 4 * a * c)) / (2 * a)
    phi = math.atan2(-v * (1 - r) / (2 * gam * omega), (s + v * (1 + r) * cot / 2) / gam)
    return v, phi % (2 * np.pi)


@pytest.mark.parametrize(("omega", "r", "s"), [(2.5, 0.8, 0.0), (2.0, 0.8, 0.0),
                                               (1.8, 0.8, 0.0), (2.2, 0.7, 0.1)])
def test_impact_oscillator_reaches_closed_form_period_one(omega, r, s):
    v, phi = period_one_velocity(omega, r, s)
    run = simulate(LinearSystem.impact_oscillator(omega, r, s), None, [0.0, 0.0],
                   max_impacts=4000)
    tail = slice(-20, None)
    assert np.max(np.abs(run.ydot_before[tail] - v)) < 1e-9
    dphi = np.angle(np.exp(1j * (run.impact_phase[tail] - phi)))
    assert np.max(np.abs(dphi)) < 1e-9


def test_steady_state_classifies_period_one_and_chaos():
    ss = steady_state(LinearSystem.impact_oscillator(2.5, 0.8, 0.0), None, [0, 0],
                      transient_impacts=3000, record_impacts=60, tol=1e-9)
    assert (ss.kind, ss.period_impacts, ss.period_forcing) == ("periodic", 1, 1)
    # ω = 3.5: one impact every second forcing period.
    ss = steady_state(LinearSystem.impact_oscillator(3.5, 0.5, 0.0), None, [0, 0],
                      transient_impacts=3000, record_impacts=60, tol=1e-9)
    assert (ss.kind, ss.period_impacts, ss.period_forcing) == ("periodic", 1, 2)
    ss = steady_state(FIG9, 0.343, transient_impacts=3000, record_impacts=400)
    assert ss.kind == "not periodic" and ss.mismatch > 1e-3 and not ss.sticks
    ss = steady_state(FIG9, 0.34, transient_impacts=20000, record_impacts=100)
    assert (ss.kind, ss.period_impacts, ss.period_forcing) == ("periodic", 2, 1)


# ---------------------------------------------------------------------------------------
# Energy
# ---------------------------------------------------------------------------------------
def test_energy_conserved_elastic_pivot_law_over_1e5_impacts():
    p = Parameters(restitution=1.0, force=0.0, impact_law="pivot")
    sigma = 0.3
    s0 = np.array([0.02, 0.0, 0.01, 2.0])
    run = simulate(p, sigma, s0, max_impacts=100_000)
    assert run.n_impacts == 100_000
    states = np.column_stack([run.impact_position, run.impact_velocity_after])
    e0 = float(energy(p, sigma, s0))
    en = energy(p, sigma, states)
    assert np.max(np.abs(en - e0)) / e0 < 1e-10


@pytest.mark.parametrize("case", ["restitution", "damping"])
def test_energy_never_increases_without_forcing(case):
    kw = {"restitution": 0.7} if case == "restitution" else {"restitution": 1.0,
                                                            "damping": 0.01}
    p = Parameters(force=0.0, impact_law="pivot", **kw)
    sigma = 0.3
    s0 = np.array([0.02, 0.0, 0.01, 2.0])
    run = simulate(p, sigma, s0, max_impacts=300, t_end=400.0, dense_dt=0.05)
    before = np.column_stack([run.impact_position, run.impact_velocity_before])
    after = np.column_stack([run.impact_position, run.impact_velocity_after])
    eb, ea = energy(p, sigma, before), energy(p, sigma, after)
    scale = float(energy(p, sigma, s0))
    assert run.n_impacts > 10
    assert np.all(ea <= eb + 1e-13 * scale)
    assert np.all(np.diff(energy(p, sigma, run.dense_state)) <= 1e-12 * scale)
    seq = np.concatenate([[scale], np.column_stack([eb, ea]).ravel()])
    assert np.all(np.diff(seq) <= 1e-12 * scale)


# ---------------------------------------------------------------------------------------
# Below the critical force: the linear steady state
# ---------------------------------------------------------------------------------------
def test_settles_onto_linear_response_below_critical_force():
    p = Parameters(force=0.0002, damping=0.05)
    sigma = 0.2
    sysm = LinearSystem.from_parameters(p, sigma)
    w = p.order * sigma
    m, k = mass_matrix(p), stiffness_matrix(p, sigma)
    c = sysm.damping
    z = np.linalg.solve(k - w * w * m + 1j * w * c, np.array([p.force, 0.0]))
    assert abs(z[1]) < 0.9  # below f_cr: the linear motion fits in the rattle space
    run = simulate(p, sigma, None, t_end=3000.0, max_impacts=10_000)
    t = run.t_final - np.linspace(0, 2 * np.pi / w, 50)
    got = run.trajectory(t)
    want = (z[None, :] * np.exp(1j * w * t)[:, None]).real
    np.testing.assert_allclose(got[:, :2], want, atol=1e-9)
    # And for the undamped system, the X, Y of Eq. (11) from (K − ω²M) Z = F: a run started
    # exactly on it stays on it.
    p0 = p.replace(damping=0.0)
    z0 = np.linalg.solve(stiffness_matrix(p0, sigma) - w * w * mass_matrix(p0), [p.force, 0])
    run0 = simulate(p0, sigma, [z0[0], z0[1], 0, 0], t_end=500.0)
    assert run0.n_impacts == 0
    tt = np.linspace(0, 500, 300)
    np.testing.assert_allclose(run0.trajectory(tt)[:, :2],
                               np.outer(np.cos(w * tt), z0), atol=1e-10)


# ---------------------------------------------------------------------------------------
# No missed impacts
# ---------------------------------------------------------------------------------------
def _assert_inside(run, per_segment=400):
    """|y| ≤ 1 + 1e-12 densely inside every piece of motion, and every logged impact is
    where the exact flight before it meets the stop with the logged velocity."""
    fm = run.model.flight
    j = run.system.stop
    for k in range(run.n_impacts):
        i = np.searchsorted(run.segment_time, run.impact_time[k], side="left") - 1
        if i < 0 or run.segment_mode[i] != 0:
            continue
        s = fm.state(run.segment_time[i], run.segment_state[i], run.impact_time[k])
        assert abs(s[j] - run.impact_position[k, j]) < 1e-9
        np.testing.assert_allclose(s[run.system.ndof:], run.impact_velocity_before[k],
                                   atol=1e-8)
    seg = np.append(run.segment_time, run.t_final)
    ts = [np.linspace(a, b, per_segment) for a, b in itertools.pairwise(seg) if b > a]
    if not ts:
        return
    t = np.concatenate(ts)
    y = run.trajectory(t)[:, run.system.stop]
    assert np.all(np.abs(y) <= 1 + 1e-12)
    # Between samples: refine every sampled local maximum of |y| (a near-graze hides there)
    # by a bounded scalar maximisation on the exact trajectory.
    from scipy.optimize import minimize_scalar

    a = np.abs(y)
    peaks = np.flatnonzero((a[1:-1] >= a[:-2]) & (a[1:-1] >= a[2:]) & (a[1:-1] > 0.99)) + 1
    for i in peaks[:200]:
        lo, hi = t[i - 1], t[i + 1]
        if hi <= lo:
            continue
        r = minimize_scalar(lambda tt: -abs(run.trajectory([tt])[0, run.system.stop]),
                            bounds=(lo, hi), method="bounded", options={"xatol": 1e-13})
        assert -r.fun <= 1 + 1e-12


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    mu=st.floats(0.005, 0.05), tuning=st.floats(2.8, 3.2), sigma=st.floats(0.1, 0.5),
    e=st.floats(0.0, 1.0), f=st.floats(0.0, 0.02), zeta=st.floats(0.0, 0.05),
    y0=st.floats(-1.0, 1.0), v0=st.floats(-1.0, 1.0), x0=st.floats(-0.05, 0.05),
    law=st.sampled_from(["paper", "pivot"]),
)
def test_no_missed_impacts_random(mu, tuning, sigma, e, f, zeta, y0, v0, x0, law):
    p = Parameters(mass_ratio=mu, tuning=tuning, restitution=e, force=f, damping=zeta,
                   impact_law=law)
    run = simulate(p, sigma, [x0, y0, 0.0, v0], max_impacts=60, t_end=400.0)
    assert run.status.successful
    _assert_inside(run, per_segment=1000)
    assert np.all(np.abs(run.impact_position[:, 1]) == 1.0)


@pytest.mark.parametrize("miss", [1e-9, -1e-9, 1e-13])
def test_grazing_free_oscillation(miss):
    # x'' + x = 0 (no forcing: force coefficient 0) with amplitude A and a stop at A + miss.
    a = 0.7
    sysm = LinearSystem(mass=[[1.0]], damping=[[0.0]], stiffness=[[1.0]], force=[0.0],
                        omega=1.3, stop=0, lower=-np.inf, upper=a + miss, restitution=0.9,
                        direction=[1.0])
    run = simulate(sysm, None, [0.0, a], t_end=3.0)
    if miss < 0:
        assert run.n_impacts == 1
        assert abs(run.impact_time[0] - math.asin((a + miss) / a)) < 1e-7
    else:
        assert run.n_impacts == 0
    y = run.trajectory(np.linspace(0, run.t_final, 20001))[:, 0]
    assert np.all(y <= a + miss + 1e-12)




# ---------------------------------------------------------------------------------------
# API: impact map, results, validation
# ---------------------------------------------------------------------------------------
def test_impact_map_matches_simulation_and_is_smooth():
    sysm = LinearSystem.from_parameters(FIG9, 0.34)
    run = simulate(sysm, None, None, max_impacts=3001)
    t0 = run.impact_time[-2]
    s0 = np.concatenate([run.impact_position[-2], run.impact_velocity_after[-2]])
    t1, s1, stop = impact_map(sysm, t0, s0)
    assert stop == run.impact_stop[-1]
    assert abs(t1 - run.impact_time[-1]) < 1e-9
    np.testing.assert_allclose(s1[2:], run.impact_velocity_after[-1], atol=1e-9)
    # Finite differences converge (the map is smooth away from grazing).
    h = 1e-6
    sp = s0.copy()
    sp[0] += h
    tp, _, _ = impact_map(sysm, t0, sp)
    sm = s0.copy()
    sm[0] -= h
    tm, _, _ = impact_map(sysm, t0, sm)
    d1 = (tp - tm) / (2 * h)
    sp[0] = s0[0] + 2 * h
    tp2, _, _ = impact_map(sysm, t0, sp)
    sm[0] = s0[0] - 2 * h
    tm2, _, _ = impact_map(sysm, t0, sm)
    d2 = (tp2 - tm2) / (4 * h)
    assert abs(d1 - d2) < 1e-4 * max(1.0, abs(d1))


def test_dataset_poincare_and_netcdf(tmp_path):
    run = simulate(FIG9, 0.343, None, max_impacts=300, dense_dt=0.1)
    ds = run.to_dataset()
    assert ds.sizes["impact"] == 300
    assert ds["x"].attrs["long_name"] and ds["impact_time"].attrs["units"] == "1"
    assert ds.attrs["restitution"] == 0.8 and ds.attrs["sigma"] == 0.343
    assert ds.attrs["status"] == "MAX_IMPACTS"
    np.testing.assert_allclose(ds["z"].values[:, 1], run.dense_state[:, 1])
    path = tmp_path / "run.nc"
    ds.to_netcdf(path)
    sec = run.poincare()
    assert np.all(sec["impact_stop"] == 1) and sec.sizes["impact"] > 100
    phase = run.impact_phase
    assert np.all((phase >= 0) & (phase < 2 * np.pi))
    np.testing.assert_allclose(phase, np.mod(p_omega(run) * run.impact_time, 2 * np.pi))


def p_omega(run):
    return run.system.omega


def test_dense_trajectory_is_exact_closed_form():
    run = simulate(FIG7, 0.17, None, max_impacts=20, dense_dt=0.01)
    fm = run.model.flight
    k = 10
    a, b = run.impact_time[k], run.impact_time[k + 1]
    s_k = np.concatenate([run.impact_position[k], run.impact_velocity_after[k]])
    tt = run.dense_time[(run.dense_time > a) & (run.dense_time < b)]
    np.testing.assert_allclose(run.trajectory(tt), fm.state(a, s_k, tt), atol=1e-13)


def test_limits_and_progress_callback():
    calls = []
    run = simulate(FIG9, 0.343, None, max_impacts=5000, chunk=1000,
                   progress=lambda n, t: calls.append(n))
    assert run.status is Status.MAX_IMPACTS and run.n_impacts == 5000
    assert calls[:5] == [1000, 2000, 3000, 4000, 5000]
    run = simulate(FIG9, 0.343, None, max_impacts=5000, chunk=1000,
                   progress=lambda n, t: n >= 2000)
    assert run.status is Status.INTERRUPTED and run.n_impacts == 2000
    assert "progress callback" in run.message
    run = simulate(FIG9, 0.343, None, t_end=100.0)
    assert run.status is Status.T_END and run.t_final == 100.0
    run = simulate(FIG9, 0.343, None, max_steps=50)
    assert run.status is Status.MAX_STEPS and "max_steps" in run.message
    # Continuing from a chunk boundary is seamless.
    whole = simulate(FIG9, 0.343, None, max_impacts=400, chunk=7)
    ref = simulate(FIG9, 0.343, None, max_impacts=400)
    np.testing.assert_array_equal(whole.impact_time, ref.impact_time)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"initial_state": [0, 1.5, 0, 0]}, "initial_state[1]"),
        ({"initial_state": [0, 0, 0]}, "initial_state"),
        ({"initial_state": [0, 0, np.nan, 0]}, "initial_state"),
        ({"t_end": -1.0}, "t_end"),
        ({"t_end": float("nan")}, "t_end"),
        ({"max_impacts": -3}, "max_impacts"),
        ({"max_impacts": 2.5}, "max_impacts"),
        ({"dense_dt": 0.0}, "dense_dt"),
        ({"stick_velocity": -1e-3}, "stick_velocity"),
        ({"t0": float("inf")}, "t0"),
    ],
)
def test_invalid_inputs_name_the_field(kwargs, field):
    kw = {"initial_state": [0, 0, 0, 0], "t_end": 10.0, **kwargs}
    s0 = kw.pop("initial_state")
    with pytest.raises(ParameterError) as err:
        simulate(FIG9, 0.33, s0, **kw)
    assert err.value.field == field


def test_sigma_rules():
    with pytest.raises(ParameterError, match="sigma"):
        simulate(FIG9, None, None)
    with pytest.raises(ParameterError, match="sigma"):
        simulate(FIG9, -0.1, None)
    with pytest.raises(ParameterError, match="sigma"):
        simulate(LinearSystem.impact_oscillator(2.0, 0.8, 0.0), 0.3, [0, 0])
    with pytest.raises(TypeError):
        simulate(FIG9, 0.3, None, unknown_option=1)


# A chatter sequence of the chaotic window (σ ≈ 0.3422, the state carried by a σ-sweep)
# whose last rebounds, ~1e-6, hop below the round-off floor of the gap (modal amplitudes
# ~180 cancel to |y| ≤ 1). The search used to place the hop's return a hair *before* its
# start (Newton step with a round-off-negative gap over a 1e-6 speed) and the run cycled
# zero-impulse "impacts" at one instant until it ended STAGNATED.
_SUBRES_SIGMA = 0.34225000000000005
_SUBRES_T = 2159.17006868576
_SUBRES_STATE = [-4.659928639372415, -1.0, 8.000861484572463, 1.078926925401902e-06]


def test_sub_resolution_chatter_sticks_instead_of_stagnating():
    p = Parameters(mass_ratio=0.024, alpha=0.84, delta=0.67, tuning=3.007, order=3,
                   restitution=0.8, force=0.005)
    run = simulate(p, _SUBRES_SIGMA, _SUBRES_STATE, t0=_SUBRES_T, max_impacts=2000)
    assert run.status == Status.MAX_IMPACTS
    assert run.t_final >= run.t0
    assert np.all(np.diff(run.impact_time) > 0)
    assert run.sticking_intervals.shape[0] > 0
    # The first held interval starts within the unresolvable hop (~1e-7 after t0).
    assert run.sticking_intervals[0, 0] - _SUBRES_T < 1e-6
    run.trajectory(np.linspace(run.t0, run.t_final, 50))


def test_first_crossing_never_returns_before_its_start():
    p = Parameters(mass_ratio=0.024, alpha=0.84, delta=0.67, tuning=3.007, order=3,
                   restitution=0.8, force=0.005)
    fm = FlightModel.build(LinearSystem.from_parameters(p, _SUBRES_SIGMA))
    t0 = _SUBRES_T - 4 * 64 * 2 * np.pi / fm.omega  # the kernel's local time
    d, pc, c = fm.gap_coefficients([0, 1, 0, 0], t0, _SUBRES_STATE)
    up = fm.lam.imag > 0  # one eigenvalue per conjugate pair, as the simulator passes them
    res = first_crossing(2 * d[up], fm.lam[up], pc, fm.omega, c, t0, t0 + 100.0, -1.0, 1.0,
                         depart=-1)
    assert res.code == -1
    assert res.time >= t0


def test_paper_law_energy_without_forcing_decays_up_to_its_small_gain():
    """The paper's impact law is not momentum-consistent (see test_model): an impact can gain
    up to ~1.6e-6 of the energy at e = 0.8; over a run the energy still decays."""
    p = Parameters(force=0.0, restitution=0.8)  # impact_law="paper", the default
    sigma = 0.3
    s0 = np.array([0.02, 0.0, 0.01, 2.0])
    run = simulate(p, sigma, s0, max_impacts=300, t_end=400.0)
    before = np.column_stack([run.impact_position, run.impact_velocity_before])
    after = np.column_stack([run.impact_position, run.impact_velocity_after])
    eb, ea = energy(p, sigma, before), energy(p, sigma, after)
    assert run.n_impacts > 10
    assert np.all(ea <= eb * (1 + 3e-6))
    assert ea[-1] < 0.5 * float(energy(p, sigma, s0))
