"""Periodic impacting orbits (analysis/orbits.py): matching conditions, stability, bifurcations.

Parameters are the paper's Fig. 8/9 set (μ = 0.024, α = 0.84, δ = 0.67, ñ = 3.007, n = 3,
e = 0.8, f = 0.005) unless stated.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import fsolve

from tunedimpact.analysis import linear
from tunedimpact.analysis.orbits import (
    bifurcating_orbit,
    bifurcations_dataset,
    follow_branch,
    locate_bifurcations,
    orbit_curve,
    periodic_orbit,
    response_curve,
    symmetric_orbits,
)
from tunedimpact.engine.flight import FlightModel
from tunedimpact.structures import LinearSystem
from tunedimpact.structures.parameters import ParameterError, Parameters, impact_direction

P9 = Parameters(mass_ratio=0.024, alpha=0.84, delta=0.67, tuning=3.007, order=3,
                restitution=0.8, force=0.005)


def _fly_and_impact(p, sigma, o):
    """Independent check: exact flight (FlightModel.state) then the impact law."""
    fm = FlightModel.build(LinearSystem.from_parameters(p, sigma))
    s0 = o.states[0]
    sm = fm.state(o.times[0], s0, np.array([o.times[1]]))[0]
    u = np.array([0.0, 0.0, impact_direction(p)[0], 1.0])
    sp = sm - (1.0 + p.restitution) * sm[3] * u
    return sm, sp, s0


@pytest.mark.parametrize("law", ["paper", "pivot"])
@pytest.mark.parametrize(("sigma", "period", "damping", "e"), [
    (0.30, 1, 0.0, 0.8), (0.34, 1, 0.0, 0.8), (0.3435, 1, 0.01, 0.5), (0.36, 3, 0.0, 0.8),
    (0.33, 1, 0.0, 0.0),
])
def test_matching_conditions_independent_flight(sigma, period, damping, e, law):
    p = P9.replace(damping=damping, restitution=e, impact_law=law)
    orbits = symmetric_orbits(p, sigma, period)
    assert len(orbits) == 2
    for o in orbits:
        sm, sp, s0 = _fly_and_impact(p, sigma, o)
        assert abs(sm[1] + 1.0) < 1e-12  # reaches y = −1 exactly at N·T/2
        np.testing.assert_allclose(sp, -s0, atol=1e-11)  # post-impact state is −s₀
        assert o.ydot0 == pytest.approx(e * o.ydot_minus, abs=1e-15)
        assert o.residual < 1e-11
        assert 0.0 <= o.phase < 2.0 * math.pi
        assert o.times[1] - o.times[0] == pytest.approx(period * math.pi / (p.order * sigma))


def test_zero_restitution_leaves_stop_at_rest():
    p = P9.replace(restitution=0.0)
    for o in symmetric_orbits(p, 0.33):
        assert o.ydot0 == 0.0
        assert o.ydot_minus != 0.0


def test_roots_agree_with_fsolve_from_several_phases():
    sigma = 0.34
    fm = FlightModel.build(LinearSystem.from_parameters(P9, sigma))
    u = np.array([0.0, 0.0, impact_direction(P9)[0], 1.0])
    span = math.pi / fm.omega

    def eqs(z):
        x0, xd0, yd0, th = z
        t0 = th / fm.omega
        s0 = np.array([x0, 1.0, xd0, yd0])
        sm = fm.state(t0, s0, np.array([t0 + span]))[0]
        return sm - (1.0 + P9.restitution) * sm[3] * u + s0

    found = []
    for th in np.linspace(0.0, 2.0 * math.pi, 8, endpoint=False):
        for x0 in (0.5, -0.05):
            z, _, ier, _ = fsolve(eqs, [x0, 0.0, -1.0, th], full_output=True, xtol=1e-13)
            if ier == 1 and np.max(np.abs(eqs(z))) < 1e-10:
                key = (round(z[0], 7), round(z[2], 7), round(math.fmod(z[3], 2 * math.pi)
                                                           % (2 * math.pi), 6))
                if key not in found:
                    found.append(key)
    ours = {(round(o.x0, 7), round(o.ydot0, 7), round(o.phase, 6))
            for o in symmetric_orbits(P9, sigma)}
    assert set(found) <= ours and len(ours) == 2
    assert len(set(found)) >= 1


def test_batched_flight_matches_flight_model():
    from tunedimpact.analysis.orbits import _batch, _matching_system

    for damping in (0.0, (0.01, 0.02)):
        p = P9.replace(damping=damping)
        b = _batch(p, np.array([0.2, 0.34]), 1)
        for k, s in enumerate((0.2, 0.34)):
            fm = FlightModel.build(LinearSystem.from_parameters(p.replace(force=1.0), s))
            np.testing.assert_allclose(b.trans[k], fm.transition(b.span[k]), atol=1e-12)
            pf, _q = fm.forced_response(b.span[k])
            hm, _ = _matching_system(b, k)
            np.testing.assert_allclose(hm[:, 3:], pf, atol=1e-11)


@pytest.mark.parametrize(("sigma", "damping", "law"), [
    (0.34, 0.0, "paper"), (0.30, 0.0, "paper"), (0.34, 0.01, "paper"), (0.33, 0.02, "pivot"),
    (0.345, 0.005, "pivot"),
])
def test_multipliers_match_simulator_impact_map(sigma, damping, law):
    from tunedimpact.engine.simulate import impact_map

    prm = P9.replace(damping=damping, impact_law=law)
    # Physical orbits only: where the orbit penetrates, the simulator's map has extra impacts.
    # (Close to a grazing the map is smooth only on a tiny scale and a 1e-6 central
    # difference is not accurate to 1e-6; e.g. at σ = 0.17 with 1 % damping it converges to
    # our multipliers only as h → 1e-7.)
    orbits = [o for o in symmetric_orbits(prm, sigma) if o.physical]
    assert orbits
    for o in orbits[:1]:
        system = LinearSystem.from_parameters(prm, sigma)
        period = 2.0 * math.pi / system.omega

        def cycle(z, system=system, period=period):
            t, s = z[0], np.array([z[1], 1.0, z[2], z[3]])
            t1, s1, k1 = impact_map(system, t, s)
            t2, s2, k2 = impact_map(system, t1, s1)
            assert (k1, k2) == (-1, 1)
            return np.array([t2 - period, s2[0], s2[2], s2[3]])

        z0 = np.array([o.times[0], o.x0, o.xdot0, o.ydot0])
        np.testing.assert_allclose(cycle(z0), z0, atol=1e-10)
        jac = np.zeros((4, 4))
        h = 1e-6
        for j in range(4):
            dz = np.zeros(4)
            dz[j] = h
            jac[:, j] = (cycle(z0 + dz) - cycle(z0 - dz)) / (2 * h)
        fd = np.sort_complex(np.linalg.eigvals(jac))
        ours = np.sort_complex(o.multipliers)
        np.testing.assert_allclose(fd, ours, atol=1e-6)
        # The general (shooting) monodromy gives the same multipliers.
        np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(o.monodromy())), ours,
                                   atol=1e-10)


def test_stable_orbit_attracts_and_unstable_repels():
    from tunedimpact.engine.simulate import simulate

    # Most strongly attracting physical point of the stable window (|μ|max ≈ 0.9938).
    o = symmetric_orbits(P9, 0.3315)[0]
    assert o.physical and o.stable
    kick = np.array([1e-7, 0.0, -1e-7, 0.0])
    sim = simulate(P9, 0.3315, o.states[0] + kick, t0=o.times[0], max_impacts=3000)
    plus = sim.impact_stop == 1
    last = np.concatenate([sim.impact_position[plus][-1], sim.impact_velocity_after[plus][-1]])
    assert np.max(np.abs(last - o.states[0])) < 1e-9
    period = 2.0 * math.pi / (P9.order * 0.3315)
    dphase = math.remainder(sim.impact_time[plus][-1] - o.times[0], period)
    assert abs(dphase) < 1e-9

    u = symmetric_orbits(P9, 0.30)[0]
    assert u.physical and not u.stable
    sim = simulate(P9, 0.30, u.states[0] + kick, t0=u.times[0], max_impacts=200)
    plus = sim.impact_stop == 1
    last = np.concatenate([sim.impact_position[plus][-1], sim.impact_velocity_after[plus][-1]])
    assert np.max(np.abs(last - u.states[0])) > 1e-4


@pytest.mark.parametrize("sigma", [0.25, 0.33, 0.36])
def test_fcr_above_impacts_below_linear(sigma):
    from tunedimpact.engine.simulate import steady_state

    fcr = float(linear.critical_force(P9, sigma))
    # Above f_cr: from rest, from small and from large random states, the motion keeps
    # impacting (the non-impacting response would need |Y| > 1).
    above = P9.replace(force=1.5 * fcr, damping=0.01)
    rng = np.random.default_rng(int(sigma * 1000))
    starts = [None, [0.001, 0.2, 0.0, 0.0]] + [
        [rng.normal(0, 0.05), rng.uniform(-1, 1), rng.normal(0, 0.01), rng.normal(0, 1)]
        for _ in range(4)
    ]
    for s0 in starts:
        st = steady_state(above, sigma, s0, transient_impacts=300, record_impacts=40)
        assert st.kind != "non-impacting"
    # Below f_cr: a small initial state reaches the linear response (no impacts).
    below = P9.replace(force=0.5 * fcr, damping=0.02)
    st = steady_state(below, sigma, [0.0, 0.0, 0.0, 0.0], transient_impacts=50,
                      record_impacts=10)
    assert st.kind == "non-impacting"


def test_locate_bifurcations_fig9():
    sig = np.linspace(0.30, 0.40, 801)
    recs = locate_bifurcations(P9, sig)
    kinds = [r["kind"] for r in recs]
    loops = [r for r in recs if r["kind"] == "grazing_loop"]
    assert len(loops) == 2
    # The paper's Fig. 9c, e: near σ = 0.3415 and 0.34348.
    assert loops[0]["sigma"] == pytest.approx(0.3415, abs=2e-4)
    assert loops[1]["sigma"] == pytest.approx(0.34348, abs=2e-4)
    assert loops[0]["physical_below"] and not loops[0]["physical_above"]
    assert not loops[1]["physical_below"] and loops[1]["physical_above"]
    # Both tangency conditions hold at the located σ, checked with an independent flight.
    for rec in loops:
        o = symmetric_orbits(P9, rec["sigma"])[0]
        fm = FlightModel.build(LinearSystem.from_parameters(P9, rec["sigma"]))
        t = np.linspace(o.times[0], o.times[1], 20001)[1:-1]
        st = fm.state(o.times[0], o.states[0], t)
        k = np.argmin(1.0 - np.abs(st[:, 1]))
        from scipy.optimize import brentq

        tz = brentq(lambda tt, fm=fm, o=o: fm.state(o.times[0], o.states[0], np.array([tt]))[0, 3],
                    t[k - 2], t[k + 2], xtol=1e-15)
        assert abs(abs(fm.state(o.times[0], o.states[0], np.array([tz]))[0, 1]) - 1.0) < 1e-9
        # Located to 1e-10 in σ: moving σ by 1e-10 either way moves the loop height by
        # more than the residual.
        assert abs(rec["residual"]) < 1e-11
    gsn = [r for r in recs if r["kind"] == "grazing_saddle_node"]
    assert len(gsn) == 1
    assert gsn[0]["sigma"] == pytest.approx(gsn[0]["sigma_Y1"], abs=1e-10)
    assert abs(float(np.abs(linear.complex_amplitudes(P9, gsn[0]["sigma"])[1])) - 1.0) < 1e-9
    assert "symmetry_breaking" in kinds
    ds = bifurcations_dataset(recs)
    assert ds.sizes["event"] == len(recs)


def test_response_curve_shapes_and_force_reuse():
    sig = np.linspace(0.30, 0.40, 101)
    fs = np.array([0.002, 0.005])
    ds = response_curve(P9, sig, forces=fs)
    assert dict(ds.sizes)["sigma"] == 101 and ds.sizes["branch"] == 2 and ds.sizes["force"] == 2
    one = response_curve(P9.replace(force=0.005), sig)
    np.testing.assert_allclose(ds["x0"].sel(force=0.005).values, one["x0"].values, atol=1e-13)
    np.testing.assert_allclose(ds["X_linear"].sel(force=0.005).values, one["X_linear"].values)
    # Periods 1 and 3 together: four branches.
    ds3 = response_curve(P9, sig, period=[1, 3])
    assert ds3.sizes["branch"] == 4 and list(ds3["period_n"].values) == [1, 1, 3, 3]
    # A σ with no root (small force, far above resonance) is NaN-padded.
    small = response_curve(P9.replace(force=1e-4), np.array([0.2, 1.2]))
    assert small["exists"].values[0].all() and not small["exists"].values[1].any()
    assert np.isnan(small["x0"].values[1]).all() and np.isnan(small["peak_x"].values[1]).all()


def test_peak_x_is_the_max_of_the_closed_form():
    o = symmetric_orbits(P9, 0.342)[0]
    fm = FlightModel.build(LinearSystem.from_parameters(P9, 0.342))
    t = np.linspace(o.times[0], o.times[1], 200001)
    dense = np.max(np.abs(fm.state(o.times[0], o.states[0], t)[:, 0]))
    assert o.peak_x >= dense - 1e-14
    assert o.peak_x - dense < 1e-9


def test_periodic_orbit_reproduces_symmetric_and_branches():
    o = symmetric_orbits(P9, 0.34)[0]
    g = periodic_orbit(P9, 0.34, o)
    assert g.residual < 1e-12 and g.physical == o.physical and g.stable == o.stable
    np.testing.assert_allclose(np.sort_complex(g.multipliers), np.sort_complex(o.multipliers),
                               atol=1e-10)
    # A neighbouring speed from this seed (continuation).
    branch = follow_branch(P9, g, [0.3401, 0.3402])
    assert len(branch) == 2 and all(b.residual < 1e-12 for b in branch)
    # Symmetry breaking at the located κ = −1: an asymmetric pair branches off.
    rec = next(r for r in locate_bifurcations(P9, np.linspace(0.344, 0.3452, 25))
           if r["kind"] == "symmetry_breaking")
    sym = symmetric_orbits(P9, rec["sigma"])[0]
    a = bifurcating_orbit(P9, sym, amplitude=2e-2)
    s = symmetric_orbits(P9, a.sigma)[0]
    assert a.sigma > rec["sigma"]  # supercritical: the pair exists above
    assert abs(a.states[0, 0] + a.states[1, 0]) > 1e-5  # x₀ ≠ −x₁: not symmetric
    assert np.max(np.abs(a.states - s.states)) > 1e-3
    assert a.physical and a.stable and not s.stable


def test_two_orbits_coexist_for_perfect_tuning():
    # Paper (Section 4): for ñ = 3 a stable and an unstable symmetric impacting orbit coexist
    # over part of the speed range. It holds only in a narrow band near σ ≈ 0.34 and only
    # for small forces; see docs/theory.md (Periodic orbits) for the numbers.
    sig = np.linspace(0.25, 0.40, 1501)

    def pairs(force):
        ds = response_curve(P9.replace(tuning=3.0, force=force), sig)
        both = (ds.physical.values[:, 0] == 1) & (ds.physical.values[:, 1] == 1)
        return both & (ds.stable.values[:, 0] == 1) & (ds.stable.values[:, 1] == 0)

    pair = pairs(0.002)
    assert pair.any()
    # measured: the stable/unstable physical pair exists for σ in about [0.3351, 0.3423]
    assert 0.33 < sig[pair].min() and sig[pair].max() < 0.345
    # At the paper's f = 0.005 the statement does not hold: no σ has such a pair (the
    # second root has ẏ⁻ > 0 everywhere) — written down as a discrepancy in the docs.
    assert not pairs(0.005).any()


def test_non_penetration_window_near_resonance():
    sig = np.linspace(0.335, 0.35, 3001)
    ds = response_curve(P9, sig)
    bad = (ds.sign_ok.values[:, 0] == 1) & (ds.physical.values[:, 0] == 0)
    assert bad.any()
    width = sig[bad].max() - sig[bad].min()
    assert 1e-3 < width < 3e-3  # narrow: about 0.0019 wide, around resonance


def test_orbit_curve_and_errors():
    ds = orbit_curve(P9, 0.34, points=50)
    assert ds.sizes["tau"] == 100 and abs(float(ds.y.max()) - 1.0) < 1e-12
    with pytest.raises(ParameterError, match="period"):
        symmetric_orbits(P9, 0.3, period=2)
    with pytest.raises(ParameterError, match="sigma"):
        symmetric_orbits(P9, -0.3)
    with pytest.raises(ParameterError, match="guess"):
        periodic_orbit(P9, 0.3, object())


def test_simulated_steady_states_fig7_fig9():
    """Which motion the model settles on (recorded honestly; see docs)."""
    from tunedimpact.engine.simulate import steady_state

    # Fig. 9(b) σ = 0.34: the stable symmetric orbit is predicted; from near it, the
    # simulation stays on it.
    o = symmetric_orbits(P9, 0.34)[0]
    st = steady_state(P9, 0.34, o.states[0], t0=o.times[0], transient_impacts=200,
                      record_impacts=20, tol=1e-6)
    assert st.kind == "periodic" and st.period_impacts == 2
    sim = st.simulation
    np.testing.assert_allclose(sim.impact_velocity_after[sim.impact_stop == 1][-1],
                               o.states[0, 2:], atol=1e-6)
    # Fig. 7 (e = 0.5, f = 0.01, ζ = 1 %, σ = 0.17): the symmetric orbit is physical but
    # unstable (|μ| = 1.28, κ real): the model does not settle on it.
    p7 = Parameters(restitution=0.5, force=0.01, damping=0.01)
    o7 = symmetric_orbits(p7, 0.17)[0]
    assert o7.physical and not o7.stable
    assert o7.kappa[0].real < -1.0  # symmetry-breaking instability (κ real, < −1)
    # It settles instead on a one-sided motion: one impact per forcing period, all at y = +1,
    # which periodic_orbit recovers from the simulated steady state as stable and physical.
    st7 = steady_state(p7, 0.17, None, transient_impacts=3000, record_impacts=100)
    assert st7.kind == "periodic" and (st7.period_impacts, st7.period_forcing) == (1, 1)
    g7 = periodic_orbit(p7, 0.17, st7)
    assert list(g7.stops) == [1] and g7.physical and g7.stable and g7.residual < 1e-12
    # Fig. 9(a) σ = 0.17 (undamped): the symmetric orbit is unstable and from next to it the
    # model does not settle on a periodic motion within the recorded window.
    o9 = symmetric_orbits(P9, 0.17)[0]
    assert o9.physical and not o9.stable


def test_cli_orbits_json_out_plot(tmp_path):
    import json as _json

    from typer.testing import CliRunner

    from tunedimpact.cli import app

    out, png = tmp_path / "curve.nc", tmp_path / "curve.png"
    res = CliRunner().invoke(app, ["orbits", "--points", "200", "--json", "--out", str(out),
                                   "--plot", str(png)])
    assert res.exit_code == 0, res.output
    data = _json.loads(res.output)
    kinds = {b["kind"] for b in data["bifurcations"]}
    assert "grazing_loop" in kinds and "grazing_saddle_node" in kinds
    assert out.stat().st_size > 0 and png.stat().st_size > 0
    import xarray as xr

    with xr.open_dataset(out) as ds:
        assert ds.sizes["branch"] == 2 and "event_sigma" in ds


def test_cli_orbits_bad_period_is_one_line():
    from tunedimpact.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["orbits", "--period", "2", "--points", "10"])
    assert exc.value.code == 2


def test_figure8_quick_artists():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tunedimpact.figures import FIGURES

    spec = FIGURES["8"]
    ds = spec.compute(quick=True)
    fig = spec.plot(ds)
    ax = fig.axes[0]
    styles = {line.get_linestyle() for line in ax.get_lines()}
    assert {"-", "--", ":"} <= styles  # stable solid, unstable dashed, locked reference dotted
    # one legend for the four panels, right of the top-right one
    legend = next(a.get_legend() for a in fig.axes if a.get_legend() is not None)
    labels = {t.get_text() for t in legend.get_texts()}
    assert "grazing loop" in labels
    plt.close(fig)
