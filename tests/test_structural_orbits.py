"""Symmetric orbits of any symmetric structure (issue 10, item 3).

For the paper's blade the generic construction equals ``orbits.response_curve`` (flags
identical, values to rounding). For a 3- and a 5-DOF flexible blade with an absorber it is
checked against three independent computations: a time-domain Newton shooting on the exact
flight (``engine.flight.FlightModel``), long simulations from the orbit's initial state (1,000
impacts), and the eigenvalues of the finite-difference Jacobian of the simulated half map.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tunedimpact import simulate
from tunedimpact import structural_orbits as so
from tunedimpact.analysis import orbits
from tunedimpact.engine.flight import FlightModel
from tunedimpact.figures.orbits import FIG8
from tunedimpact.structures import (
    EngineOrderForcing,
    Stops,
    Structure,
    impact_oscillator,
    paper_blade,
)
from tunedimpact.structures.parameters import ParameterError

SIGMA = np.linspace(0.30, 0.40, 200)


def flexible_blade(modes: int, *, damping: float = 0.0, restitution: float = 0.8,
                   force: float = 0.005) -> Structure:
    """A blade with ``modes`` bending modes carrying the paper's absorber (N = modes + 1).

    Mode k has frequency 1 + 1.9k at rest and the absorber a share (1+k)^-1.5 in it; with one
    mode this is the paper's model (μ = 0.024, α = 0.84, δ = 0.67, ñ = 3.007).
    """
    mu, a, d, tuning = 0.024, 0.84, 0.67, 3.007
    g = (a + d) / tuning**2
    n = modes + 1
    c = 1.0 / (1.0 + np.arange(modes)) ** 1.5
    wk = 1.0 + 1.9 * np.arange(modes)
    m = np.eye(n)
    m[:modes, :modes] += mu * (a + g) ** 2 * np.outer(c, c)
    m[:modes, modes] = m[modes, :modes] = mu * g * (a + g) * c
    m[modes, modes] = mu * g * g
    k0 = np.zeros((n, n))
    k0[:modes, :modes] = np.diag(wk**2)
    k1 = np.zeros((n, n))
    k1[:modes, :modes] = d * np.diag(1 + 0.3 * np.arange(modes)) + d * mu * (a + g) * np.outer(c, c)
    k1[:modes, modes] = k1[modes, :modes] = d * mu * g * c
    k1[modes, modes] = mu * g * (a + d)
    shape = np.zeros(n)
    shape[:modes] = 1.0 / (1.0 + np.arange(modes))
    return Structure(mass=m, stiffness0=k0, stiffness1=k1,
                     forcing=EngineOrderForcing(shape, order=3, amplitude=force),
                     stops=Stops(modes, -1.0, 1.0, restitution=restitution),
                     modal_damping=None if damping == 0 else [damping] * n,
                     title=f"{n}-DOF flexible blade with absorber")


def _rel(x, y) -> float:
    x, y = np.asarray(x, float), np.asarray(y, float)
    np.testing.assert_array_equal(np.isfinite(x), np.isfinite(y))
    fin = np.isfinite(y)
    return float(np.max(np.abs(x[fin] - y[fin]) / np.maximum(np.abs(y[fin]), 1.0)))


@pytest.mark.parametrize("p", [FIG8, FIG8.replace(damping=(0.01, 0.02), restitution=0.5, force=0.01),
                               FIG8.replace(impact_law="pivot", tuning=3.0)])
def test_paper_structure_equals_the_paper_orbits(p):
    a = orbits.response_curve(p, SIGMA)
    b = orbits.response_curve(paper_blade(p), SIGMA)
    for key in ("exists", "sign_ok", "physical", "stable"):
        np.testing.assert_array_equal(b[key].values, a[key].values, err_msg=key)
    assert _rel(b["phase"], a["phase"]) < 1e-10
    for k, name in ((0, "x0"), (2, "xdot0"), (3, "ydot0")):
        assert _rel(b["state0"][..., k], a[name]) < 1e-10, name
    assert _rel(b["v"], a["ydot_minus"]) < 1e-10
    ok = a["sign_ok"].values == 1
    assert _rel(b["max_multiplier"].values[ok], a["max_multiplier"].values[ok]) < 1e-9
    np.testing.assert_array_equal(b["neutral"].values, a["neutral"].values)
    # the peak and loop amplitudes of the paper's curve, by the structure's coordinates
    assert _rel(b["peak"].sel(coordinate="x"), a["peak_x"]) < 1e-10
    assert _rel(b["peak"].sel(coordinate="y"), a["peak_y"]) < 1e-10
    assert _rel(b["loop"], a["loop_y"]) < 1e-10
    # and its linear references
    assert _rel(b["Z_linear"].sel(coordinate="x"), a["X_linear"]) < 1e-12
    assert _rel(b["Z_linear"].sel(coordinate="y"), a["Y_linear"]) < 1e-12
    np.testing.assert_array_equal(b["impacts_required"].values, a["impacts_required"].values)
    assert _rel(b["a_cr"], a["f_cr"]) < 1e-12


def _pick(ds, count: int = 3):
    """(σ index, branch) of a few stable physical orbits spread over the grid."""
    good = np.argwhere((ds["physical"].values == 1) & (ds["stable"].values == 1))
    assert len(good) >= count, "no stable physical orbit to check"
    return [tuple(good[i]) for i in np.linspace(0, len(good) - 1, count).astype(int)]


def _reset(sys_, s):
    n = sys_.ndof
    out = s.copy()
    out[n:] -= (1 + sys_.restitution) * s[n + sys_.stop] * sys_.direction
    return out


def _fd_jacobian(fun, u: np.ndarray, rel: float) -> np.ndarray:
    """Central-difference Jacobian of ``fun`` at ``u``, steps rel·max(1, |u_k|)."""
    cols = []
    for k in range(u.size):
        e = np.zeros(u.size)
        e[k] = rel * max(1.0, abs(u[k]))
        cols.append((fun(u + e) - fun(u - e)) / (2 * e[k]))
    return np.column_stack(cols)


def _shoot(fm: FlightModel, sys_, span: float, tau0: float, s0: np.ndarray):
    """Newton on (τ₀, z₀ without z_j, z'₀): flight of Δ, impact at −1, then −s₀ again."""
    n, j = sys_.ndof, sys_.stop
    keep = [i for i in range(2 * n) if i != j]

    def unpack(u):
        s = np.empty(2 * n)
        s[keep] = u[1:]
        s[j] = 1.0
        return u[0], s

    def res(u):
        t, s = unpack(u)
        sm = fm.state(t, s, t + span)
        return np.concatenate([[sm[j] + 1.0], (_reset(sys_, sm) + s)[keep]])

    u = np.concatenate([[tau0], s0[keep]])
    for _ in range(30):
        r = res(u)
        if np.max(np.abs(r)) < 1e-14:
            break
        u = u - np.linalg.solve(_fd_jacobian(res, u, 1e-7), r)
    return unpack(u), float(np.max(np.abs(res(u))))


@pytest.mark.parametrize("modes", [2, 4])
@pytest.mark.parametrize("damped", [False, True])
def test_orbits_of_multi_dof_structures_equal_shooting_and_simulation(modes, damped):
    s = (flexible_blade(modes, damping=0.01, restitution=0.5, force=0.01) if damped
         else flexible_blade(modes))
    ds = so.symmetric_orbits(s, SIGMA)
    n = s.ndof
    for k, br in _pick(ds):
        sg = float(SIGMA[k])
        sys_ = s.at(sg)
        fm = FlightModel.build(sys_)
        span = math.pi / sys_.omega
        tau0 = float(ds["t0"].values[k, br])
        s0 = ds["state0"].values[k, br]
        # the matching conditions hold on the exact flight
        sm = fm.state(tau0, s0, tau0 + span)
        assert abs(sm[n - 1] + 1.0) < 1e-12
        np.testing.assert_allclose(_reset(sys_, sm), -s0, rtol=0, atol=1e-11 * np.max(np.abs(s0)))
        # an independent time-domain shooting from a perturbed start finds the same orbit
        (t_sh, s_sh), resid = _shoot(fm, sys_, span, tau0 + 1e-4, s0 * (1 + 1e-4))
        assert resid < 1e-13
        assert abs(t_sh - tau0) < 1e-10 * max(1.0, tau0)
        np.testing.assert_allclose(s_sh, s0, rtol=0, atol=1e-10 * np.max(np.abs(s0)))
        # a long simulation from it stays on it
        run = simulate(sys_, None, s0, t0=tau0, max_impacts=1000)
        assert run.n_impacts == 1000
        kk = np.arange(1, 1001)
        np.testing.assert_allclose(run.impact_time, tau0 + kk * span, rtol=1e-10)
        sign = np.where(kk % 2 == 1, -1.0, 1.0)[:, None]
        post = np.concatenate([run.impact_position, run.impact_velocity_after], axis=1)
        np.testing.assert_allclose(post, sign * s0, rtol=0, atol=1e-10 * np.max(np.abs(s0)))


@pytest.mark.parametrize("modes", [2, 4])
def test_multipliers_equal_the_simulated_half_map(modes):
    """κ² against the eigenvalues of the finite-difference Jacobian of the half Poincaré map
    (τ, state just after the +1 impact) ↦ (τ' − Δ, −state just after the next impact)."""
    s = flexible_blade(modes, damping=0.01, restitution=0.5, force=0.01)
    ds = so.symmetric_orbits(s, SIGMA)
    k, br = _pick(ds, 1)[0]
    sg = float(SIGMA[k])
    sys_ = s.at(sg)
    n, j = sys_.ndof, sys_.stop
    span = math.pi / sys_.omega
    keep = [i for i in range(2 * n) if i != j]
    tau0 = float(ds["t0"].values[k, br])
    s0 = ds["state0"].values[k, br]

    def half_map(u):
        st = np.empty(2 * n)
        st[keep] = u[1:]
        st[j] = 1.0
        run = simulate(sys_, None, st, t0=u[0], max_impacts=1)
        post = np.concatenate([run.impact_position[0], run.impact_velocity_after[0]])
        return np.concatenate([[run.impact_time[0] - span], -post[keep]])

    u0 = np.concatenate([[tau0], s0[keep]])
    kap = np.linalg.eigvals(_fd_jacobian(half_map, u0, 1e-6))
    fd = np.sort(np.abs(kap) ** 2)[::-1]
    mult = ds["multiplier_real"].values[k, br] + 1j * ds["multiplier_imag"].values[k, br]
    np.testing.assert_allclose(np.sort(np.abs(mult))[::-1], fd, rtol=1e-5, atol=1e-7)


def test_asymmetric_structures_are_refused():
    with pytest.raises(ParameterError, match="stops.lower"):
        so.symmetric_orbits(impact_oscillator(0.8, 1.0), [1.0])
    s = flexible_blade(2)
    with pytest.raises(ParameterError, match="stops.lower"):
        so.symmetric_orbits(s.replace(stops=Stops(2, -1.0, 2.0)), [0.3])
    with pytest.raises(ParameterError, match="period"):
        so.symmetric_orbits(s, [0.3], period=2)


def test_several_forces_share_the_speed_work():
    s = flexible_blade(2)
    both = so.symmetric_orbits(s, SIGMA[:20], [0.005, 0.01])
    for i, f in enumerate((0.005, 0.01)):
        one = so.symmetric_orbits(s.with_force(f), SIGMA[:20])
        np.testing.assert_array_equal(both["exists"].values[:, i], one["exists"].values)
        np.testing.assert_allclose(both["phase"].values[:, i], one["phase"].values, rtol=1e-14)


def test_a_common_forcing_phase_only_shifts_the_orbits():
    s = flexible_blade(2)
    ph = 0.7
    shifted = s.replace(forcing=EngineOrderForcing(s.forcing.shape, order=s.order,
                                                   phase=(ph,) * s.ndof,
                                                   amplitude=s.forcing.amplitude))
    a = so.symmetric_orbits(s, SIGMA[::10])
    b = so.symmetric_orbits(shifted, SIGMA[::10])
    np.testing.assert_array_equal(a["physical"].values, b["physical"].values)
    ok = a["exists"].values == 1
    dphi = np.mod(a["phase"].values[ok] - b["phase"].values[ok] - ph + np.pi, 2 * np.pi) - np.pi
    assert np.max(np.abs(dphi)) < 1e-11
    np.testing.assert_allclose(b["state0"].values[ok], a["state0"].values[ok], rtol=0, atol=1e-11)


@pytest.mark.parametrize("modes", [2, 4])
def test_shooting_from_the_symmetric_orbit_finds_it(modes):
    s = flexible_blade(modes, damping=0.01, restitution=0.5, force=0.01)
    ds = so.symmetric_orbits(s, SIGMA)
    for k, br in _pick(ds, 2):
        sg = float(SIGMA[k])
        t0 = float(ds["t0"].values[k, br])
        s0 = ds["state0"].values[k, br]
        span = math.pi / (s.order * sg)
        orb = orbits.periodic_orbit(s, sg, ([t0 + 1e-5, t0 + span], [s0 * (1 + 1e-4), -s0], [1, -1], 1),
                                tol=1e-14)
        assert orb.residual < 1e-12 and orb.physical and orb.stable
        assert abs(orb.times[0] - t0) < 1e-10 * max(1.0, t0)
        np.testing.assert_allclose(orb.states, [s0, -s0], rtol=0, atol=1e-10 * np.max(np.abs(s0)))
        mult = ds["multiplier_real"].values[k, br] + 1j * ds["multiplier_imag"].values[k, br]
        np.testing.assert_allclose(np.sort(np.abs(orb.multipliers)), np.sort(np.abs(mult)),
                                   rtol=1e-10, atol=1e-12)


def test_shooting_of_the_paper_structure_equals_orbits_periodic_orbit():
    """The one-sided motion of Fig. 7 (an asymmetric orbit) from a simulated steady state."""
    from tunedimpact.engine.simulate import steady_state

    p = FIG8.replace(restitution=0.5, force=0.01, damping=0.01)
    ss = steady_state(p, 0.17, np.zeros(4), transient_impacts=1000, record_impacts=100)
    a = orbits.periodic_orbit(p, 0.17, ss)
    b = orbits.periodic_orbit(paper_blade(p), 0.17, ss)
    np.testing.assert_allclose(b.times, a.times, rtol=1e-12)
    np.testing.assert_allclose(b.states, a.states, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.multipliers, a.multipliers, rtol=0, atol=1e-12)
    assert (b.physical, b.stable) == (a.physical, a.stable)


def test_bad_shooting_guesses_are_refused():
    s = flexible_blade(2)
    with pytest.raises(ParameterError, match="guess"):
        orbits.periodic_orbit(s, 0.34, ([0.0], [[0.0, 1.0, 0.0, 0.0]], [1], 1))  # 4 ≠ 2N = 6
    with pytest.raises(ParameterError, match="guess.stops"):
        orbits.periodic_orbit(s, 0.34, ([0.0], [np.zeros(6)], [2], 1))
    with pytest.raises(ParameterError, match="guess"):
        orbits.periodic_orbit(s, 0.34, "seed")


# ---------------------------------------------------------------------------------------
# response_curve, locate_bifurcations, periodic_orbit and peak_response take a structure
# ---------------------------------------------------------------------------------------
GRAZE_SIGMA = np.linspace(0.33, 0.39, 121)


def _flight_of(s, sg, br=0):
    ds = orbits.response_curve(s, [sg])
    sys_ = s.at(sg)
    return ds, sys_, FlightModel.build(sys_), float(ds.t0.values[0, br]), ds.state0.values[0, br]


def _sampled_margin(s, sg, br=0, points=20001) -> float:
    """1 − (largest interior local max of |z_j|)/b on a dense time sampling of the flight,
    each sampled maximum refined by a parabola: independent of the crossing search."""
    _, sys_, fm, t0, s0 = _flight_of(s, sg, br)
    tt = np.linspace(t0, t0 + math.pi / sys_.omega, points)
    y = np.abs(fm.state(t0, s0, tt)[:, sys_.stop]) / sys_.upper
    best = 0.0
    for i in np.flatnonzero((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:])) + 1:
        a, b, c = y[i - 1], y[i], y[i + 1]
        den = a - 2.0 * b + c
        best = max(best, b - (a - c) ** 2 / (8.0 * den) if den < 0 else b)
    return 1.0 - best


@pytest.mark.parametrize("modes", [2, 4])
def test_grazing_of_multi_dof_structures_against_a_dense_scan_and_simulation(modes):
    from scipy.optimize import brentq

    from tunedimpact import structural_linear as sl

    s = flexible_blade(modes)
    curve = orbits.response_curve(s, GRAZE_SIGMA)
    recs = orbits.locate_bifurcations(s, GRAZE_SIGMA, curve=curve)
    loops = [r for r in recs if r["kind"] == "grazing_loop"]
    nodes = [r for r in recs if r["kind"] == "grazing_saddle_node"]
    assert len(loops) == 2 and len(nodes) == 1, [r["kind"] for r in recs]
    for r in loops:
        sg, br = r["sigma"], r["branch"]
        assert r["physical_below"] != r["physical_above"]
        # the margin sampled densely in time changes sign at the located speed
        lo, hi = sg * (1 - 1e-4), sg * (1 + 1e-4)
        m_lo, m_hi = _sampled_margin(s, lo, br), _sampled_margin(s, hi, br)
        assert (m_lo > 0) == r["physical_below"] and (m_hi > 0) == r["physical_above"]
        root = brentq(lambda x, br=br: _sampled_margin(s, x, br), lo, hi, xtol=1e-15)
        assert abs(root - sg) < 1e-9 * sg
        # simulation: on the physical side the orbit persists; on the other its loop hits
        # a stop before the end of the flight
        for side, phys in ((-1e-3, r["physical_below"]), (1e-3, r["physical_above"])):
            x = sg * (1 + side)
            _, sys_, _, t0, s0 = _flight_of(s, x, br)
            span = math.pi / sys_.omega
            run = simulate(sys_, None, s0, t0=t0, max_impacts=200 if phys else 1)
            if phys:
                np.testing.assert_allclose(run.impact_time, t0 + span * np.arange(1, 201),
                                           rtol=1e-10)
            else:
                assert run.impact_time[0] < t0 + span * (1 - 1e-3)
    # zero-velocity impact where the linear response reaches the stops, |Z_j(σ)| = b
    node = nodes[0]
    assert abs(node["sigma"] - node["sigma_Y1"]) < 1e-10
    j = s.constrained[0]
    zj = lambda x: abs(sl.complex_amplitudes(s, x)[j]) - 1.0
    dense = np.linspace(node["sigma"] - 1e-3, node["sigma"] + 1e-3, 2001)
    zz = np.array([zj(x) for x in dense])
    k = int(np.flatnonzero(np.sign(zz[:-1]) != np.sign(zz[1:]))[0])
    assert dense[k] <= node["sigma"] <= dense[k + 1]
    # above it the linear response fits between the stops: simulated, it never impacts
    above = node["sigma"] * (1 + 1e-3)
    z = sl.steady_state(s, above, amplitude=s.forcing.amplitude)
    sys_ = s.at(above)
    start = np.concatenate([z, np.zeros(s.ndof)])
    run = simulate(sys_, None, start, t_end=50 * 2 * math.pi / sys_.omega, max_impacts=10)
    assert run.n_impacts == 0 and zj(above) < 0


def test_structure_orbits_follow_the_neutral_rule():
    s = flexible_blade(2, restitution=1.0)
    ds = orbits.response_curve(s, SIGMA[::4])
    neutral = ds["neutral"].values == 1
    assert neutral.any(), "the conservative structure has elliptic orbits"
    assert not np.any(neutral & (ds["stable"].values == 1))
    gap = np.abs(ds["max_multiplier"].values - 1.0)
    assert np.all(gap[neutral] <= ds["multiplier_tol"].values[neutral])
    k, br = np.argwhere(neutral & (ds["physical"].values == 1))[0]
    sg, t0, s0 = float(ds.sigma[k]), float(ds.t0.values[k, br]), ds.state0.values[k, br]
    span = math.pi / (s.order * sg)
    orb = orbits.periodic_orbit(s, sg, ([t0, t0 + span], [s0, -s0], [1, -1], 1))
    assert orb.structure is s and orb.params is None
    assert orb.neutral and not orb.stable and orb.stability == "neutral"


@pytest.mark.parametrize("modes", [2, 4])
def test_bifurcating_orbit_and_branches_of_a_structure(modes):
    s = flexible_blade(modes)
    sb = [r for r in orbits.locate_bifurcations(s, GRAZE_SIGMA)
          if r["kind"] == "symmetry_breaking"][0]
    _, sys_, _, t0, s0 = _flight_of(s, sb["sigma"], sb["branch"])
    span = math.pi / sys_.omega
    sym = orbits.periodic_orbit(s, sb["sigma"], ([t0, t0 + span], [s0, -s0], [1, -1], 1))
    asym = orbits.bifurcating_orbit(s, sym, amplitude=1e-3)
    assert asym.residual < 1e-11 and asym.states.shape == (2, 2 * s.ndof)
    # an asymmetric orbit: the second impact is not the mirror image of the first
    assert np.max(np.abs(asym.states[1] + asym.states[0])) > 1e-5
    near = orbits.follow_branch(s, asym, asym.sigma * (1 + np.array([1e-5, 2e-5])))
    assert len(near) == 2 and all(o.structure is s for o in near)
    ds = orbits.periodic_orbit(s, near[0].sigma, near[0]).trajectory(50)
    assert set(ds.data_vars) == {*s.names, *(f"{n}_dot" for n in s.names)}


def test_peak_response_of_the_paper_structure_equals_its_parameters():
    from tunedimpact.analysis.sweeps import peak_response
    from tunedimpact.structures import paper_parameters

    p = FIG8.replace(restitution=0.5, damping=(0.01, 0.01))
    s = paper_blade(p).with_force(0.3)  # the forcing amplitude is ignored, as p.force
    assert paper_parameters(s) == p.replace(force=0.3)
    sig = np.linspace(0.30, 0.40, 201)
    a = peak_response(p, [0.002, 0.01], sig)
    b = peak_response(s, [0.002, 0.01], sig)
    xr_testing = pytest.importorskip("xarray.testing")
    xr_testing.assert_identical(a.drop_attrs() if hasattr(a, "drop_attrs") else a,
                                b.drop_attrs() if hasattr(b, "drop_attrs") else b)
    both = peak_response([p, s], [0.01], sig)
    np.testing.assert_array_equal(both["x_max_physical"].values[0],
                                  both["x_max_physical"].values[1])
    # Any other structure with symmetric stops takes the structure route (issue 10, item 4;
    # it was refused before): the peak of its first coordinate without stops.
    assert peak_response(flexible_blade(2), [0.01], sig).attrs["coordinate"] == "z0"
    other = peak_response(paper_blade(p).replace(stops=Stops(1, -1.0, 1.0, restitution=0.9)),
                          [0.01], sig)
    assert other.attrs["coordinate"] == "x" and "restitution" not in other.coords  # stale
    with pytest.raises(ParameterError, match="stops.lower"):
        peak_response(paper_blade(p).replace(stops=Stops(1, -1.0, 2.0)), [0.01], sig)


def test_saltation_matrix_takes_parameters_structure_or_system():
    p = FIG8.replace(damping=(0.01, 0.02), impact_law="pivot")
    s = paper_blade(p)
    fm = FlightModel.build(s.at(0.34))
    sm = np.array([[0.3, 1.0, 0.2, 0.7], [-0.1, -1.0, 0.4, -0.5]])
    want = orbits.saltation_matrix(fm, None, [1.0, 2.5], sm)
    for who in (p, s, s.at(0.34)):
        np.testing.assert_array_equal(orbits.saltation_matrix(fm, who, [1.0, 2.5], sm), want)
    # S carries the flow direction before the impact to the one after it, S F⁻ = F⁺, and
    # acts as the reset R on perturbations inside the impact surface (δz_j = 0)
    sys_ = s.at(0.34)
    rmat = np.eye(4) - (1 + p.restitution) * np.outer([0, 0, *sys_.direction], np.eye(4)[3])
    bvec = np.concatenate([[0, 0], np.linalg.solve(sys_.mass, sys_.force)])
    for t, m_, salt in zip([1.0, 2.5], sm, want, strict=True):
        field = lambda st, t=t: fm.a @ st + bvec * np.cos(fm.omega * t + sys_.phase)
        np.testing.assert_allclose(salt @ field(m_), field(rmat @ m_), rtol=1e-13, atol=1e-14)
        tangent = np.array([0.3, 0.0, -0.2, 0.5])
        np.testing.assert_allclose(salt @ tangent, rmat @ tangent, rtol=1e-14, atol=1e-15)
    with pytest.raises(ParameterError, match="restitution"):
        orbits.saltation_matrix(fm, p.replace(restitution=0.3), 1.0, sm[0])
