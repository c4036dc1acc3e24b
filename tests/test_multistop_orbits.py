"""Orbits, multipliers, Lyapunov exponents and the impact map for k constraints (issue 11 item 5).

References: two uncoupled copies of the paper's system assembled into one 4-DOF system with two
constraints (everything must split into the two k = 1 answers), a 3-DOF chain with a
non-coordinate gap c = (0, 1, −1) (a long simulation, finite differences of the simulator's
impact map, and an independent flight + root-finding + impact-law map for the saltation matrix).
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest
from scipy.linalg import block_diag
from scipy.optimize import brentq

from tunedimpact import Constraint, LinearSystem, Parameters, simulate
from tunedimpact.analysis.orbits import (
    _surfaces,
    impact_lyapunov_exponent,
    periodic_orbit,
    saltation_matrix,
    symmetric_orbits,
)
from tunedimpact.analysis.sweeps import lyapunov_exponent
from tunedimpact.engine.flight import FlightModel
from tunedimpact.engine.simulate import impact_map, steady_state
from tunedimpact.structures.parameters import ParameterError

P9 = Parameters(mass_ratio=0.024, alpha=0.84, delta=0.67, tuning=3.007, order=3,
                restitution=0.8, force=0.005)
PA = P9.replace(damping=0.01)
PB = P9.replace(restitution=0.6, force=0.006, damping=0.005)
SIGMA = 0.34
PHASE_B = 1.3  # copy b forced later: its impacts never coincide with a's


# ---------------------------------------------------------------------------------------
# Helpers
# ---------------------------------------------------------------------------------------
def _set_distance(a, b) -> float:
    """Largest distance from a point of one set of complex numbers to the other set."""
    a, b = np.asarray(a), np.asarray(b)
    d = np.abs(a[:, None] - b[None, :])
    return float(max(d.min(axis=1).max(), d.min(axis=0).max()))


def _state_on_orbit(orbit, fm, t):
    """State of a k = 1 orbit at time t (inside a flight)."""
    period = orbit.period_time
    tau = (t - orbit.times[0]) % period + orbit.times[0]
    i = int(np.searchsorted(orbit.times, tau, side="right")) - 1
    return fm.state(orbit.times[i], orbit.states[i], np.array([tau]))[0]


@functools.lru_cache(maxsize=1)
def _pair():
    """The two copies as k = 1 LinearSystems, their orbits, the 4-DOF pair and the pair's
    exact post-impact data assembled from the two k = 1 orbits."""
    sa = LinearSystem.from_parameters(PA, SIGMA)
    sb = dataclasses.replace(LinearSystem.from_parameters(PB, SIGMA), phase=PHASE_B)
    oa = periodic_orbit(sa, None, symmetric_orbits(PA, SIGMA)[0])
    sym_b = symmetric_orbits(PB, SIGMA)[0]
    ob = periodic_orbit(sb, None, {"times": sym_b.times - PHASE_B / sb.omega,
                                   "states": sym_b.states, "stops": sym_b.stops,
                                   "periods": 1})
    eye = np.eye(4)
    pair = LinearSystem(
        block_diag(sa.mass, sb.mass), block_diag(sa.damping, sb.damping),
        block_diag(sa.stiffness, sb.stiffness), np.r_[sa.force, sb.force], sa.omega,
        force_phase=np.array([0.0, 0.0, PHASE_B, PHASE_B]),
        constraints=[Constraint(eye[1], -1.0, 1.0, sa.restitution, np.r_[sa.direction, 0, 0]),
                     Constraint(eye[3], -1.0, 1.0, sb.restitution, np.r_[0, 0, sb.direction])])
    fa, fb = FlightModel.build(sa), FlightModel.build(sb)
    period = oa.period_time
    rows = []
    for i, t in enumerate(oa.times):
        s_b = _state_on_orbit(ob, fb, t)
        rows.append((t, np.r_[oa.states[i][:2], s_b[:2], oa.states[i][2:], s_b[2:]],
                     oa.stops[i], 0))
    for i, t in enumerate(ob.times):
        s_a = _state_on_orbit(oa, fa, t)
        rows.append(((t - oa.times[0]) % period + oa.times[0],
                     np.r_[s_a[:2], ob.states[i][:2], s_a[2:], ob.states[i][2:]],
                     ob.stops[i], 1))
    rows.sort(key=lambda r: r[0])
    exact = {"times": np.array([r[0] for r in rows]), "states": np.array([r[1] for r in rows]),
             "stops": np.array([r[2] for r in rows]), "periods": 1,
             "constraints": np.array([r[3] for r in rows])}
    return sa, sb, oa, ob, pair, exact


def _chain3(damping):
    """Ground–k₁–m₁–k₂–m₂–k₃–m₃ (M, C Rayleigh, K)."""
    m = np.diag([1.0, 0.3, 0.2])
    k1, k2, k3 = 1.0, 0.6, 0.4
    k = np.array([[k1 + k2, -k2, 0.0], [-k2, k2 + k3, -k3], [0.0, -k3, k3]])
    return m, damping * (m + k), k


@functools.lru_cache(maxsize=1)
def _three_dof():
    """3 DOF, constraint 0 the relative gap |z₁ − z₂| ≤ 0.3, constraint 1 the one-sided
    stop z₀ ≤ 0.4; its attractor from rest is a period-one orbit with three impacts on both."""
    m, c, k = _chain3(0.03)
    cons = [Constraint([0.0, 1.0, -1.0], -0.3, 0.3, 0.7),
            Constraint([1.0, 0.0, 0.0], -np.inf, 0.4, 0.6)]
    sysm = LinearSystem(m, c, k, [0.25, 0.0, 0.05], 0.9, force_phase=[0.0, 0.0, 0.5],
                        constraints=cons)
    ss = steady_state(sysm, transient_impacts=300, record_impacts=60, max_period=8)
    return sysm, ss


# ---------------------------------------------------------------------------------------
# Two uncoupled copies: orbit, multipliers, Lyapunov exponent
# ---------------------------------------------------------------------------------------
def test_uncoupled_pair_orbit_is_the_two_k1_orbits():
    sa, sb, oa, ob, pair, exact = _pair()
    # The k = 1 shooting on a LinearSystem reproduces the symmetric orbits' multipliers.
    for o, p in ((oa, PA), (ob, PB)):
        assert o.physical and o.stable and o.constraints.tolist() == [0, 0]
        assert _set_distance(o.multipliers, symmetric_orbits(p, SIGMA)[0].multipliers) < 1e-10
    # Newton from a seed off by ~1e-4 in every unknown.
    rng = np.random.default_rng(3)
    seed = dict(exact)
    seed["times"] = exact["times"] + 1e-4 * rng.standard_normal(4)
    seed["states"] = exact["states"] + 1e-4 * rng.standard_normal((4, 8))
    orbit = periodic_orbit(pair, None, seed)
    assert orbit.constraints.tolist() == [0, 1, 0, 1]
    assert orbit.stops.tolist() == exact["stops"].tolist()
    assert orbit.physical and orbit.stable and orbit.residual < 1e-12
    assert orbit.linear_system is pair and math.isnan(orbit.sigma)
    np.testing.assert_allclose(orbit.times, exact["times"], rtol=0, atol=1e-10)
    np.testing.assert_allclose(orbit.states, exact["states"], rtol=0, atol=1e-10)
    union = np.r_[oa.multipliers, ob.multipliers]
    assert _set_distance(orbit.multipliers, union) < 1e-8
    # The monodromy itself is block-diagonal in (z_a, z'_a) | (z_b, z'_b).
    mono = orbit.monodromy()
    a_rows = [0, 1, 4, 5]
    b_rows = [2, 3, 6, 7]
    assert np.max(np.abs(mono[np.ix_(a_rows, b_rows)])) < 1e-12
    assert np.max(np.abs(mono[np.ix_(b_rows, a_rows)])) < 1e-12
    # The orbit's closed-form trajectory covers the cycle.
    traj = orbit.trajectory(50)
    assert set(traj.data_vars) >= {"z0", "z3", "z3_dot"}
    assert np.all(np.abs(traj["z1"].values) <= 1.0 + 1e-12)


def test_uncoupled_pair_lyapunov_is_the_larger_copy():
    sa, sb, oa, ob, pair, exact = _pair()
    t1 = exact["times"][0]
    t_end = t1 + 1000.0 * oa.period_time
    rp = simulate(pair, initial_state=exact["states"][0], t0=t1, t_end=t_end,
                  max_impacts=100_000)
    ra = simulate(sa, initial_state=oa.states[0], t0=oa.times[0], t_end=t_end,
                  max_impacts=100_000)
    # b's first impact of the cycle one period earlier, so that both runs see the same
    # impacts of b
    rb = simulate(sb, initial_state=ob.states[0], t0=ob.times[0] - ob.period_time,
                  t_end=t_end, max_impacts=100_000)
    assert rp.n_impacts == ra.n_impacts + rb.n_impacts
    lp, la, lb = (impact_lyapunov_exponent(r) for r in (rp, ra, rb))
    # Each exponent is its orbit's ln|μ|max per period; b's (≈ −0.045) is the larger, a's
    # (≈ −0.069) far below it, and the pair gives b's. Measured: all within 1.1e-3 of each
    # other and of the Floquet values (the finite-window error of the Benettin average).
    floquet_a, floquet_b = (math.log(abs(o.multipliers[0])) for o in (oa, ob))
    assert abs(la - floquet_a) < 2e-3 and abs(lb - floquet_b) < 2e-3
    assert floquet_b - floquet_a > 0.02
    assert abs(lp - max(la, lb)) < 2e-3
    # Every step of the pair's product is block-diagonal with the copies' own saltation.
    fm = FlightModel.build(pair)
    i = 5
    s_minus = np.r_[rp.impact_position[i], rp.impact_velocity_before[i]]
    con = int(rp.impact_constraint[i])
    salt = saltation_matrix(fm, pair, rp.impact_time[i], s_minus, con)
    own, rows = (sa, [0, 1, 4, 5]) if con == 0 else (sb, [2, 3, 6, 7])
    other = [r for r in range(8) if r not in rows]
    ref = saltation_matrix(FlightModel.build(own), None, rp.impact_time[i], s_minus[rows])
    np.testing.assert_allclose(salt[np.ix_(rows, rows)], ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(salt[np.ix_(other, other)], np.eye(4), rtol=0, atol=1e-15)
    assert np.max(np.abs(salt[np.ix_(rows, other)])) == 0.0
    # k = 1: the same number as the paper-only lyapunov_exponent.
    run = simulate(PA, SIGMA, oa.states[0], t0=oa.times[0], max_impacts=400)
    assert impact_lyapunov_exponent(run) == lyapunov_exponent(run)


# ---------------------------------------------------------------------------------------
# 3 DOF, two constraints, one of them a relative gap
# ---------------------------------------------------------------------------------------
def test_three_dof_orbit_matches_long_simulation_and_fd_multipliers():
    sysm, ss = _three_dof()
    assert ss.kind == "periodic" and ss.period_impacts == 3 and ss.period_forcing == 1
    period = 2.0 * math.pi / sysm.omega
    orbit = periodic_orbit(sysm, None, ss)
    assert set(orbit.constraints.tolist()) == {0, 1}
    assert orbit.physical and orbit.stable and orbit.residual < 1e-12
    # A seed off by 1e-3 converges to the same orbit.
    rng = np.random.default_rng(7)
    rough = {"times": orbit.times + 1e-3 * rng.standard_normal(3),
             "states": orbit.states + 1e-3 * rng.standard_normal((3, 6)),
             "stops": orbit.stops, "periods": 1, "constraints": orbit.constraints}
    again = periodic_orbit(sysm, None, rough)
    np.testing.assert_allclose(again.times, orbit.times, rtol=0, atol=1e-10)
    np.testing.assert_allclose(again.states, orbit.states, rtol=0, atol=1e-10)
    # A long run settles onto it.
    rec = ss.simulation
    run = simulate(sysm, initial_state=rec.final_state, t0=rec.t_final, max_impacts=1500)
    last = slice(run.n_impacts - 3, run.n_impacts)
    np.testing.assert_array_equal(run.impact_constraint[last], orbit.constraints)
    np.testing.assert_array_equal(run.impact_stop[last], orbit.stops)
    shift = round((run.impact_time[last][0] - orbit.times[0]) / period) * period
    np.testing.assert_allclose(run.impact_time[last] - shift, orbit.times, rtol=0, atol=1e-8)
    sim_states = np.column_stack([run.impact_position[last], run.impact_velocity_after[last]])
    np.testing.assert_allclose(sim_states, orbit.states, rtol=0, atol=1e-8)
    # Finite differences of the simulator's impact map over one cycle, in the unknowns
    # (τ, state without z₀) after the impact on the coordinate stop z₀ = 0.4.
    i0 = int(np.flatnonzero(orbit.constraints == 1)[0])
    surf = _surfaces(sysm)[1]
    expected = np.roll(orbit.constraints, -i0 - 1).tolist()

    def cycle(z):
        t, s = z[0], surf.state(z[1:], 1)
        seen = []
        for _ in range(3):
            t, s, _side, con = impact_map(sysm, t, s, return_constraint=True)
            seen.append(con)
        assert seen == expected
        return np.r_[t - period, s[surf.keep]]

    z0 = np.r_[orbit.times[i0], orbit.states[i0][surf.keep]]
    np.testing.assert_allclose(cycle(z0), z0, rtol=0, atol=1e-11)
    h = 1e-5
    jac = np.empty((6, 6))
    for j in range(6):
        dz = np.zeros(6)
        dz[j] = h
        jac[:, j] = (cycle(z0 + dz) - cycle(z0 - dz)) / (2.0 * h)
    assert _set_distance(np.linalg.eigvals(jac), orbit.multipliers) < 1e-6
    # The Lyapunov exponent of the settled run is the orbit's ln|μ|max per period.
    lam = impact_lyapunov_exponent(run)
    assert abs(lam - math.log(abs(orbit.multipliers[0]))) < 5e-3


def test_saltation_of_a_relative_gap_against_finite_differences():
    """Ψ: s(t_a) → s(t_b) across one impact on c·z = 0.3, c = (0, 1, −1), by an
    independent map (closed-form flight, brentq on the gap, impact law), against
    Φ(t_b − τ) S Φ(τ − t_a)."""
    sysm, _ = _three_dof()
    fm = FlightModel.build(sysm)
    con = sysm.constraints[0]
    c = np.asarray(con.normal)
    # An early impact: at small τ the impact time is resolved to ~1e-16 (absolute), which the
    # central difference divides by 2h.
    rec = simulate(sysm, initial_state=np.zeros(6), max_impacts=20)
    i = int(np.flatnonzero((rec.impact_constraint == 0) & (rec.impact_stop == 1))[0])
    t_imp = rec.impact_time[i]
    s_minus = np.r_[rec.impact_position[i], rec.impact_velocity_before[i]]
    dt = 0.05
    t_a, t_b = t_imp - dt, t_imp + dt
    s_a = fm.state(t_imp, s_minus, np.array([t_a]))[0]  # flown back along the free flight

    def psi(s0):
        gap = lambda t: float(c @ fm.state(t_a, s0, np.array([t]))[0][:3]) - con.upper
        tau = brentq(gap, t_a + 1e-3, t_b - 1e-3, xtol=1e-15, rtol=1e-15)
        sm = fm.state(t_a, s0, np.array([tau]))[0]
        sp = sm.copy()
        sp[3:] -= (1.0 + con.restitution) * (c @ sm[3:]) * np.asarray(con.direction)
        return fm.state(tau, sp, np.array([t_b]))[0], tau

    _, tau0 = psi(s_a)
    assert abs(tau0 - t_imp) < 1e-12
    h = 1e-6
    jac = np.empty((6, 6))
    for j in range(6):
        ds = np.zeros(6)
        ds[j] = h
        jac[:, j] = (psi(s_a + ds)[0] - psi(s_a - ds)[0]) / (2.0 * h)
    salt = saltation_matrix(fm, sysm, t_imp, s_minus, 0)
    ours = fm.transition(t_b - t_imp) @ salt @ fm.transition(t_imp - t_a)
    np.testing.assert_allclose(jac, ours, rtol=0, atol=1e-8)  # measured 5e-10
    # One constraint index per impact (batched) gives the same matrices.
    s1 = saltation_matrix(fm, None, [t_imp, t_imp], np.stack([s_minus, s_minus]), [0, 0])
    np.testing.assert_allclose(s1[0], salt, rtol=0, atol=1e-14)


# ---------------------------------------------------------------------------------------
# API: impact map, steady state, dataset, errors
# ---------------------------------------------------------------------------------------
def test_impact_map_returns_the_constraint_and_leaves_a_relative_gap():
    sysm, ss = _three_dof()
    orbit = periodic_orbit(sysm, None, ss)
    # From just after an impact on the relative gap the next impact is the orbit's next one
    # (not a zero-time re-impact of the same gap).
    i = int(np.flatnonzero(orbit.constraints == 0)[0])
    nxt = (i + 1) % 3
    t1, s1, side, con = impact_map(sysm, orbit.times[i], orbit.states[i],
                                   return_constraint=True)
    t_next = orbit.times[nxt] + (orbit.period_time if nxt == 0 else 0.0)
    assert (side, con) == (int(orbit.stops[nxt]), int(orbit.constraints[nxt]))
    assert abs(t1 - t_next) < 1e-10
    np.testing.assert_allclose(s1, orbit.states[nxt], rtol=0, atol=1e-10)
    # Single stop: the three-value return is unchanged; the fourth value is 0.
    sa = LinearSystem.from_parameters(PA, SIGMA)
    o = symmetric_orbits(PA, SIGMA)[0]
    three = impact_map(sa, o.times[0], o.states[0])
    four = impact_map(sa, o.times[0], o.states[0], return_constraint=True)
    assert len(three) == 3 and len(four) == 4 and four[3] == 0
    assert three[0] == four[0] and three[2] == four[2] == -1
    np.testing.assert_array_equal(three[1], four[1])
    # No impact before t_max: constraint −1.
    t_none, _, side_none, con_none = impact_map(sa, o.times[0], o.states[0],
                                                t_max=o.times[0] + 1e-3, return_constraint=True)
    assert (side_none, con_none) == (0, -1) and t_none == pytest.approx(o.times[0] + 1e-3)


def test_dataset_describes_every_constraint(tmp_path):
    sysm, ss = _three_dof()
    ds = ss.simulation.to_dataset()
    assert ds.attrs["n_constraints"] == 2
    for name in ("stop_index", "stop_lower", "stop_upper", "system_restitution"):
        assert name not in ds.attrs
    assert "ydot_before" not in ds and "x" not in ds
    np.testing.assert_array_equal(ds["constraint_normal"].values,
                                  [[0.0, 1.0, -1.0], [1.0, 0.0, 0.0]])
    np.testing.assert_array_equal(ds["constraint_upper"].values, [0.3, 0.4])
    assert ds["constraint_lower"].values[1] == -np.inf
    np.testing.assert_array_equal(ds["constraint_restitution"].values, [0.7, 0.6])
    np.testing.assert_allclose(ds["constraint_normal"].values[0]
                               @ ds["constraint_direction"].values[0], 1.0, atol=1e-12)
    assert set(np.unique(ds["impact_constraint"].values)) == {0, 1}
    ds.to_netcdf(tmp_path / "k2.nc")
    # Single stop: the description stays, and agrees with the constraint variables.
    run = simulate(PA, SIGMA, None, max_impacts=20)
    d1 = run.to_dataset(dense=False)
    assert d1.attrs["stop_index"] == 1 and d1.attrs["system_restitution"] == 0.8
    assert d1["constraint_upper"].values.tolist() == [1.0] and "ydot_before" in d1
    # The Poincaré section of one constraint.
    sec = ss.simulation.poincare(constraint=1)
    assert sec.sizes["impact"] > 0 and np.all(sec["impact_constraint"] == 1)
    with pytest.raises(ParameterError, match="constraint"):
        ss.simulation.poincare(constraint=2)


def test_steady_state_period_includes_the_constraint():
    sysm, ss = _three_dof()
    rec = ss.simulation
    k = ss.period_impacts
    # One period of the sequence of (constraint, side) repeats over the recorded window.
    seq = list(zip(rec.impact_constraint.tolist(), rec.impact_stop.tolist(), strict=True))
    assert all(seq[i] == seq[i + k] for i in range(len(seq) - k))
    assert {con for con, _side in seq[:k]} == {0, 1}


def test_periodic_orbit_needs_the_constraint_sequence():
    sysm, ss = _three_dof()
    orbit = periodic_orbit(sysm, None, ss)
    base = {"times": orbit.times, "states": orbit.states, "stops": orbit.stops, "periods": 1}
    with pytest.raises(ParameterError, match="guess.constraints"):
        periodic_orbit(sysm, None, base)
    with pytest.raises(ParameterError, match="guess.constraints"):
        periodic_orbit(sysm, None, {**base, "constraints": [0, 1, 2]})
    with pytest.raises(ParameterError, match="guess.stops"):
        # constraint 1 has no lower stop
        periodic_orbit(sysm, None, {**base, "stops": [-1, -1, -1], "constraints": [1, 1, 1]})
    with pytest.raises(ParameterError, match="sigma"):
        periodic_orbit(sysm, 0.3, {**base, "constraints": orbit.constraints})
    with pytest.raises(ParameterError, match="constraint"):
        saltation_matrix(FlightModel.build(sysm), None, 0.0, orbit.states[0], 5)


def test_paper_views_of_a_run_refuse_several_constraints():
    # x / ẋ / ẏ mean the paper's blade and absorber: with two constraints they would read
    # the last coordinate silently; they name the problem instead, and the dataset has none.
    from tunedimpact import Constraint, LinearSystem, simulate
    from tunedimpact.structures.parameters import ParameterError

    sysm = LinearSystem(mass=np.eye(3), damping=0.02 * np.eye(3), stiffness=np.eye(3),
                        force=[0.0, 1.0, 0.5], omega=0.9,
                        constraints=[Constraint([0.0, 1.0, -1.0], -0.3, 0.3, 0.8),
                                     Constraint([1.0, 0.0, 0.0], upper=0.4, restitution=0.8)])
    run = simulate(sysm, initial_state=np.zeros(6), max_impacts=20)
    assert run.n_impacts == 20
    for name in ("x", "xdot_before", "xdot_after", "ydot_before", "ydot_after"):
        with pytest.raises(ParameterError, match="single coordinate stop"):
            getattr(run, name)
    ds = run.to_dataset()
    assert "x" not in ds and ds["impact_constraint"].shape == (20,)
