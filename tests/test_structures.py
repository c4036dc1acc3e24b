"""Rotating structures and their linear analysis (issue 10, items 1 and 2).

* the paper's builder hands the engine the very systems of ``LinearSystem.from_parameters``
  (bit for bit), the impact oscillator those of ``LinearSystem.impact_oscillator``;
* the generic linear analysis of the paper's structure equals the closed forms of
  :mod:`tunedimpact.analysis.linear` to 1e-13 (near a resonance, to the conditioning of the
  matrices: see ``_response_tolerance``);
* resonance speeds from the σ² eigenproblem equal a dense determinant scan refined by
  Brent's method, for seeded random 2- to 6-DOF structures;
* bad input gives one ParameterError naming the field.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from tunedimpact import LinearSystem, Parameters, simulate
from tunedimpact import structural_linear as sl
from tunedimpact.analysis import linear
from tunedimpact.structures import (
    EngineOrderForcing,
    Stops,
    Structure,
    impact_oscillator,
    paper_blade,
    paper_blade_tuning,
)
from tunedimpact.structures.parameters import ParameterError

EPS = np.finfo(float).eps
SIGMA = np.linspace(0.0, 0.6, 601)
PAPER_SETS = [
    Parameters(),
    Parameters(tuning=2.9, damping=(0.01, 0.02)),
    Parameters(tuning=3.0, mass_ratio=0.1, delta=0.3, order=2),
    Parameters(tuning=3.2, alpha=0.3, delta=2.0, impact_law="pivot"),
    Parameters(mass_ratio=0.006, tuning=3.28, restitution=0.3, force=0.02),
]


def _rel(got, want) -> float:
    """Largest |got − want| / max(|want|, 1); NaN/inf positions must agree."""
    got, want = np.asarray(got), np.asarray(want)
    np.testing.assert_array_equal(np.isfinite(got), np.isfinite(want))
    fin = np.isfinite(want)
    if not fin.any():
        return 0.0
    return float(np.max(np.abs(got[fin] - want[fin]) / np.maximum(np.abs(want[fin]), 1.0)))


# -- the structure and the engine ----------------------------------------------------------
@pytest.mark.parametrize("p", PAPER_SETS)
@pytest.mark.parametrize("sigma", [0.01, 0.17, 0.343, 1.7])
def test_paper_structure_gives_the_engine_identical_systems(p, sigma):
    a = paper_blade(p).at(sigma)
    b = LinearSystem.from_parameters(p, sigma)
    for field in ("mass", "damping", "stiffness", "force", "constant_force", "direction"):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field
    for field in ("omega", "phase", "stop", "lower", "upper", "restitution"):
        assert getattr(a, field) == getattr(b, field), field


@pytest.mark.parametrize(("omega", "r", "s", "zeta"), [(0.7, 0.8, 1.0, 0.0), (2.3, 0.5, 0.2, 0.05)])
def test_impact_oscillator_structure_gives_the_engine_identical_systems(omega, r, s, zeta):
    a = impact_oscillator(r, s, zeta).at(omega)
    b = LinearSystem.impact_oscillator(omega, r, s, zeta)
    for field in ("mass", "damping", "stiffness", "force", "direction"):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field
    for field in ("omega", "phase", "stop", "lower", "upper", "restitution"):
        assert getattr(a, field) == getattr(b, field), field


def test_simulation_through_the_structure_is_the_same_run():
    p = Parameters(restitution=0.8, force=0.005)
    a = simulate(paper_blade(p).at(0.343), None, np.zeros(4), max_impacts=300)
    b = simulate(p, 0.343, np.zeros(4), max_impacts=300)
    assert np.array_equal(a.impact_time, b.impact_time)
    assert np.array_equal(a.impact_velocity_after, b.impact_velocity_after)


def test_paper_stiffness_is_affine_in_sigma_squared():
    p = Parameters(mass_ratio=0.05, delta=1.3)
    s = paper_blade(p)
    for sg in (0.0, 0.3, 1.0, 2.5, 40.0):
        want = s.stiffness0 + sg**2 * s.stiffness1
        np.testing.assert_allclose(s.stiffness(sg), want, rtol=1e-14, atol=1e-14 * sg**2)


def test_a_stiffness_that_is_not_affine_in_sigma_squared_is_refused():
    with pytest.raises(ParameterError, match="exact_stiffness"):
        Structure(mass=np.eye(2), stiffness0=np.eye(2), stiffness1=np.eye(2),
                  forcing=EngineOrderForcing((1.0, 0.0), order=2),
                  exact_stiffness=lambda sg: np.eye(2) * (1 + np.asarray(sg)[..., None, None]
                                                           ** 3))


def test_design_builder_matches_its_parameters(tmp_path):
    from tunedimpact.structures.units import Design

    d = Design(blade_length="6 in", hub_radius="4 in", trough_radius="1.031 in",
               ball_radius="0.0625 in", placement="tip", mass_ratio=0.024, omega0="282 rad/s",
               order=3)
    a, b = paper_blade(d), paper_blade(d.to_parameters())
    for field in ("mass", "stiffness0", "stiffness1"):
        assert np.array_equal(getattr(a, field), getattr(b, field))
    assert a.attrs["design_omega0"] == pytest.approx(282.0)
    assert a.attrs["tuning"] == b.attrs["tuning"]


def test_design_file_builder_matches_its_parameters():
    from pathlib import Path

    from tunedimpact.structures.units import load_design

    rig = load_design(Path(__file__).resolve().parents[1] / "examples" / "nasa_rig_order3.toml")
    a, b = paper_blade(rig), paper_blade(rig.parameters)
    for field in ("mass", "stiffness0", "stiffness1"):
        assert np.array_equal(getattr(a, field), getattr(b, field))
    assert "design_omega0" in a.attrs


def test_modal_damping_is_recomputed_per_speed_and_gives_the_ratios():
    p = Parameters(damping=(0.01, 0.04))
    s = paper_blade(p)
    sig = np.array([0.1, 0.5, 1.3])
    w, phi = s.modes(sig)
    c = s.damping_at(sig)
    modal = np.swapaxes(phi, -1, -2) @ c @ phi
    np.testing.assert_allclose(np.diagonal(modal, axis1=-2, axis2=-1), 2 * np.array([0.01, 0.04]) * w,
                               rtol=1e-12)


# -- the paper's structure against linear.py ---------------------------------------------
def _response_tolerance(p: Parameters, sigma: np.ndarray) -> np.ndarray:
    """1e-13, widened near a resonance to the first-order error of the matrix form.

    The structure holds M and K₁ as floats, so G = K₁ − n²M carries a rounding error
    ε·κ_G relative (κ_G: the cancellation in its entries, ≈ 140 for ñ = 3.007, n = 3, from
    the absorber term μγ(α+δ − n²γ)). A resonance root s_r then moves by ~ε·κ_G·s_r and
    the response by that divided by |s − s_r|; linear.py's factored closed form avoids it.
    """
    s = paper_blade(p)
    n = p.order
    g = s.stiffness1 - n * n * s.mass
    with np.errstate(divide="ignore"):
        kappa = float(np.max((np.abs(s.stiffness1) + n * n * np.abs(s.mass)) / np.abs(g)))
    tol = np.full(sigma.shape, 1e-13)
    for sr in linear.resonance_speeds(p):
        with np.errstate(divide="ignore"):
            tol += 8 * EPS * kappa * sr**2 / np.abs(sigma**2 - sr**2)
    return tol


@pytest.mark.parametrize("p", PAPER_SETS)
def test_paper_linear_analysis_equals_linear_py(p):
    s = paper_blade(p)
    w = sl.natural_frequencies(s, SIGMA)
    w1, w2 = linear.natural_frequencies(p, SIGMA)
    assert _rel(w[:, 0], w1) < 1e-13 and _rel(w[:, 1], w2) < 1e-13
    _, shapes = sl.mode_shapes(s, SIGMA)
    r1, r2 = linear.modal_ratios(p, SIGMA)
    assert _rel(shapes[:, 0, 0], r1) < 1e-13 and _rel(shapes[:, 0, 1], r2) < 1e-13
    np.testing.assert_array_equal(shapes[:, 1, :], 1.0)
    lf, lc = sl.locked_frequencies(s, SIGMA)
    w11, w22 = linear.locked_frequencies(p, SIGMA)
    assert _rel(lf[:, 0], w11) < 1e-13 and _rel(lc[:, 0], w22) < 1e-13
    assert _rel(sl.critical_force(s, SIGMA, damped=False)[:, 0],
                linear.critical_force(p, SIGMA, damped=False)) < 1e-13
    for zeta in (None, 0.001):
        assert _rel(sl.locked_response(s, SIGMA, zeta=zeta)[:, 0],
                    linear.locked_response(p, SIGMA, zeta=zeta)) < 1e-13
    for n in (1.0, 1.5, 2.0, 3.0, 4.0):
        a, b = sl.resonance_speeds(s, order=n), linear.resonance_speeds(p, order=n)
        assert a.size == b.size and _rel(a, b) < 1e-13


@pytest.mark.parametrize("p", PAPER_SETS)
def test_paper_forced_response_equals_linear_py(p):
    s = paper_blade(p)
    tol = _response_tolerance(p, SIGMA)
    z = sl.steady_state(s, SIGMA)
    x, y = linear.steady_state(p, SIGMA)
    for got, want in ((z[:, 0], x), (z[:, 1], y)):
        err = np.abs(got - want) / np.maximum(np.abs(want), 1.0)
        assert np.all(err <= tol), float(np.max(err / tol))
    zc = sl.complex_amplitudes(s, SIGMA, amplitude=1.0)
    xc, yc = linear.complex_amplitudes(p, SIGMA, force=1.0)
    ok = np.isfinite(xc)  # linear.py's Cramer form is 0/0 at σ = 0 with damping
    np.testing.assert_array_equal(np.isfinite(zc[:, 0]), ok)
    for got, want in ((zc[ok, 0], xc[ok]), (zc[ok, 1], yc[ok])):
        err = np.abs(got - want) / np.maximum(np.abs(want), 1.0)
        assert np.all(err <= tol[ok]), float(np.max(err / tol[ok]))
    fd = sl.critical_force(s, SIGMA, damped=True)[:, 0]
    fl = linear.critical_force(p, SIGMA, damped=True)
    ok = np.isfinite(fl)
    err = np.abs(fd[ok] - fl[ok]) / np.maximum(np.abs(fl[ok]), 1.0)
    assert np.all(err <= tol[ok])


def test_rest_limit_is_the_small_speed_limit():
    s = paper_blade(Parameters())
    np.testing.assert_allclose(sl.steady_state(s, 0.0), sl.steady_state(s, 1e-6), rtol=1e-10)
    # damped, the limit depends on how the rigid mode's damping vanishes: NaN, as linear.py
    assert np.all(np.isnan(sl.complex_amplitudes(paper_blade(Parameters(damping=0.02)), 0.0)))


@pytest.mark.parametrize("p", [Parameters(), Parameters(tuning=2.9), Parameters(order=2, tuning=3.0,
                                                                              mass_ratio=0.1, delta=0.3)])
def test_no_resonance_band_equals_linear_py(p):
    a = sl.no_resonance_band(paper_blade_tuning(p))
    b = linear.no_resonance_band(p)
    assert len(a) == len(b)
    for (alo, ahi), (blo, bhi) in zip(a, b, strict=True):
        # Edges below ñ = √(α+δ) (γ > 1, absorber paths far longer than the blade) lie at
        # γ ≈ 10²–10³ where the matrices lose about three digits; the physical band is exact.
        tol = 1e-15 if blo >= math.sqrt(p.alpha + p.delta) else 1e-12
        assert abs(alo - blo) <= tol * max(1.0, blo) and abs(ahi - bhi) <= tol * max(1.0, bhi)


# -- random structures -------------------------------------------------------------------
def _random_structure(rng: np.random.Generator, n: int, *, unstiffened: int = 0) -> Structure:
    a = rng.normal(size=(n, n))
    m = a @ a.T + n * np.eye(n)
    b = rng.normal(size=(n, n))
    k0 = b @ b.T + 0.5 * np.eye(n)
    if unstiffened:  # coordinates with no stiffness at rest (like the paper's absorber)
        q = np.linalg.qr(rng.normal(size=(n, n)))[0]
        lam = rng.uniform(0.5, 3.0, size=n)
        lam[:unstiffened] = 0.0
        k0 = (q * lam) @ q.T
        k0 = 0.5 * (k0 + k0.T)
    c = rng.normal(size=(n, n))
    k1 = 0.5 * (c + c.T) + rng.uniform(0, 2) * np.eye(n)  # stiffening, possibly indefinite
    return Structure(mass=m, stiffness0=k0, stiffness1=k1,
                     forcing=EngineOrderForcing(rng.normal(size=n), order=float(rng.integers(1, 5))),
                     stops=Stops(int(rng.integers(n)), -1.0, 1.0))


def _scan_speeds(s: Structure, order: float, sigma_max: float) -> np.ndarray:
    """Sign changes of det(K₀ + σ²(K₁ − n²M)) on a dense σ grid, refined by brentq."""
    g = s.stiffness1 - order**2 * s.mass

    def det(sg):
        return np.linalg.det(s.stiffness0 + np.multiply.outer(np.square(sg), g))

    grid = np.linspace(1e-4, sigma_max, 200_001)
    d = det(grid)
    idx = np.flatnonzero(np.sign(d[:-1]) * np.sign(d[1:]) < 0)
    return np.array([brentq(lambda x: float(det(np.array(x))), grid[i], grid[i + 1],
                            xtol=1e-15, rtol=4 * EPS) for i in idx])


@pytest.mark.parametrize("seed", range(30))
def test_resonance_speeds_equal_a_determinant_scan(seed):
    rng = np.random.default_rng(seed)
    n = 2 + seed % 5
    s = _random_structure(rng, n, unstiffened=(seed // 5) % 2 * int(rng.integers(1, n)))
    order = s.order
    sigma_max = 6.0
    got = sl.resonance_speeds(s, 1e-4, sigma_max, order=order)
    want = _scan_speeds(s, order, sigma_max)
    assert got.size == want.size, (got, want)
    np.testing.assert_allclose(got, want, rtol=1e-10)
    # and each is a root: the smallest singular value of K₀ + σ²G vanishes there
    g = s.stiffness1 - order**2 * s.mass
    for sr in got:
        sv = np.linalg.svd(s.stiffness0 + sr**2 * g, compute_uv=False)
        assert sv[-1] <= 1e-12 * sv[0]


@pytest.mark.parametrize("seed", range(10))
def test_forced_response_of_random_structures(seed):
    rng = np.random.default_rng(100 + seed)
    n = 2 + seed % 5
    s = _random_structure(rng, n, unstiffened=seed % 2)
    sig = np.linspace(0.05, 3.0, 97)
    w = s.order * sig
    dyn = s.stiffness(sig) - (w * w)[:, None, None] * s.mass
    want = np.linalg.solve(dyn, np.broadcast_to(s.forcing.complex_shape.real, sig.shape + (n,))[..., None])[..., 0]
    got = sl.steady_state(s, sig)
    cond = np.linalg.cond(dyn)
    err = np.max(np.abs(got - want), axis=1) / np.max(np.abs(want), axis=1)
    assert np.all(err <= 1e-14 * cond)
    sd = s.replace(modal_damping=tuple(rng.uniform(0.001, 0.1, size=n)))
    dynd = dyn + 1j * w[:, None, None] * sd.damping_at(sig)
    want = np.linalg.solve(dynd, np.broadcast_to(s.forcing.complex_shape, sig.shape + (n,))[..., None])[..., 0]
    np.testing.assert_allclose(sl.complex_amplitudes(sd, sig), want, rtol=1e-10)


def test_a_structure_without_stops_is_a_system_without_constraints():
    assert _good(stops=()).at(0.5).n_constraints == 0


def test_per_coordinate_phases_superpose():
    rng = np.random.default_rng(7)
    s = _random_structure(rng, 3)
    ph = (0.0, 1.1, -2.0)
    sp = s.replace(forcing=EngineOrderForcing(s.forcing.shape, order=s.order, phase=ph))
    sig = np.array([0.3, 0.7])
    z = sl.steady_state(sp, sig)
    want = 0
    for k in range(3):  # each coordinate's force alone, rotated by its phase
        shape = np.zeros(3)
        shape[k] = s.forcing.shape[k]
        one = s.replace(forcing=EngineOrderForcing(shape, order=s.order))
        want = want + sl.steady_state(one, sig) * np.exp(1j * ph[k])
    np.testing.assert_allclose(z, want, rtol=1e-12)
    # the engine takes per-coordinate phases: F̂_k = a s_k e^{iφ_k}
    np.testing.assert_allclose(sp.at(0.5).complex_force,
                               sp.forcing.amplitude * np.asarray(sp.forcing.shape)
                               * np.exp(1j * np.asarray(ph)), rtol=1e-15)
    flipped = s.replace(forcing=EngineOrderForcing(s.forcing.shape, order=s.order,
                                                   phase=(0.3, 0.3 + math.pi, 0.3)))
    sys_ = flipped.at(0.5)
    assert sys_.phase == 0.3
    np.testing.assert_allclose(sys_.force, np.array(s.forcing.shape) * [1, -1, 1], rtol=1e-15)


def test_veering_of_two_coupled_modes():
    c = 0.05
    s = Structure(mass=np.eye(2), stiffness0=[[1.0, c], [c, 4.0]], stiffness1=[[1.0, 0], [0, 0]],
                  forcing=EngineOrderForcing((1.0, 0.0), order=1))
    ds = sl.veering(s, np.linspace(0.5, 3.0, 101))
    fine = np.linspace(1.6, 1.9, 300_001)
    w = sl.natural_frequencies(s, fine)
    k = np.argmin(w[:, 1] - w[:, 0])
    assert ds["interior"].item() == 1
    assert abs(ds["sigma_veering"].item() - fine[k]) < 2e-6
    assert abs(ds["gap"].item() - (w[k, 1] - w[k, 0])) < 1e-12


def test_campbell_lists_every_resonance():
    rng = np.random.default_rng(3)
    s = _random_structure(rng, 4)
    ds = sl.campbell(s, np.linspace(0, 2, 21), orders=(1, 2, 3))
    assert ds["omega"].shape == (21, 4)
    for i, n in enumerate((1, 2, 3)):
        r = sl.resonance_speeds(s, order=n)
        np.testing.assert_array_equal(ds["resonance_sigma"].values[i, :r.size], r)
        assert np.all(np.isnan(ds["resonance_sigma"].values[i, r.size:]))


def test_critical_force_of_a_one_sided_stop():
    s = impact_oscillator(0.8, 0.5)
    sig = np.array([0.5, 2.0])
    np.testing.assert_allclose(sl.critical_force(s, sig)[:, 0], 0.5 * np.abs(1 - sig**2),
                               rtol=1e-15)
    assert sl.critical_force(impact_oscillator(0.8, -0.1), sig)[0, 0] == 0.0


# -- validation --------------------------------------------------------------------------
def _good(**kw):
    base = dict(mass=np.eye(2), stiffness0=np.eye(2), stiffness1=np.eye(2),
                forcing=EngineOrderForcing((1.0, 0.0), order=2), stops=Stops(1))
    return Structure(**(base | kw))


@pytest.mark.parametrize(("kw", "field"), [
    ({"mass": [[1.0, 0.0], [0.0, -1.0]]}, "mass"),
    ({"mass": [[1.0, 2.0], [0.0, 1.0]]}, "mass"),
    ({"mass": np.eye(3)}, "stiffness0"),
    ({"stiffness1": [[1.0, np.nan], [np.nan, 1.0]]}, "stiffness1"),
    ({"stops": Stops(2)}, "stops.coordinate"),
    ({"stops": (Stops(1), Stops(1, -2.0, 2.0))}, "stops.coordinate"),
    ({"stops": Stops(1, direction=(0.5, 2.0))}, "stops.direction"),
    ({"modal_damping": (0.1,)}, "modal_damping"),
    ({"modal_damping": (0.1, 1.0)}, "modal_damping[1]"),
    ({"modal_damping": (0.1, 0.1), "damping": np.eye(2)}, "damping"),
    ({"forcing": EngineOrderForcing((1.0, 0.0, 0.0), order=2)}, "forcing.shape"),
    ({"names": ("x", "x")}, "names"),
    ({"units": ("1",)}, "units"),
])
def test_bad_structures_are_refused_naming_the_field(kw, field):
    with pytest.raises(ParameterError) as err:
        _good(**kw)
    assert err.value.field == field
    assert "must be" in str(err.value)


@pytest.mark.parametrize(("make", "field"), [
    (lambda: Stops(0, 1.0, -1.0), "stops.upper"),
    (lambda: Stops(0, np.nan, 1.0), "stops.lower"),
    (lambda: Stops(0, restitution=1.5), "stops.restitution"),
    (lambda: Stops(-1), "stops.coordinate"),
    (lambda: EngineOrderForcing((0.0, 0.0), order=1), "forcing.shape"),
    (lambda: EngineOrderForcing((1.0,), order=0), "forcing.order"),
    (lambda: EngineOrderForcing((1.0,), order=1, phase=(0.0, 1.0)), "forcing.phase"),
    (lambda: EngineOrderForcing((1.0,), order=1, amplitude=-1), "forcing.amplitude"),
    (lambda: paper_blade(Parameters(mass_ratio=0.0)), "mass_ratio"),
    (lambda: paper_blade("design.toml"), "source"),
    (lambda: _good().at(0.0), "sigma"),
    (lambda: sl.resonance_speeds(_good(), 1.0, 0.5), "sigma_max"),
    (lambda: sl.mode_shapes(_good(), 0.5, coordinate=5), "coordinate"),
    (lambda: sl.veering(_good(), [0.1, 0.2]), "sigma"),
])
def test_bad_input_is_refused_naming_the_field(make, field):
    with pytest.raises(ParameterError) as err:
        make()
    assert err.value.field == field


def _three_dof_family(tuning: float) -> Structure:
    """A 2-mode blade with the paper's absorber, as a function of the tuning ñ (the second
    mode is stiffened enough by rotation, δ·15 > n², never to meet order 3)."""
    mu, a, d = 0.024, 0.84, 0.67
    g = (a + d) / tuning**2
    c = np.array([1.0, 0.35])
    m = np.eye(3)
    m[:2, :2] += mu * (a + g) ** 2 * np.outer(c, c)
    m[:2, 2] = m[2, :2] = mu * g * (a + g) * c
    m[2, 2] = mu * g * g
    k1 = np.zeros((3, 3))
    k1[:2, :2] = d * np.diag([1.0, 15.0]) + d * mu * (a + g) * np.outer(c, c)
    k1[:2, 2] = k1[2, :2] = d * mu * g * c
    k1[2, 2] = mu * g * (a + d)
    return Structure(mass=m, stiffness0=np.diag([1.0, 8.0, 0.0]), stiffness1=k1,
                     forcing=EngineOrderForcing((1.0, 0.5, 0.0), order=3), stops=Stops(2))


def test_no_resonance_band_of_a_three_dof_family_matches_a_scan():
    from tunedimpact.structures import TuningFamily

    fam = TuningFamily(build=_three_dof_family, name="tuning",
                       to_variable=lambda t: 1.51 / t**2, from_variable=lambda g: math.sqrt(1.51 / g),
                       degree=2, reference=3.0)
    bands = sl.no_resonance_band(fam)
    assert bands, "the family has a resonance-free band"
    inside = lambda t: any(lo <= t <= hi for lo, hi in bands)
    for t in np.linspace(1.3, 6.0, 400):
        assert inside(t) == (sl.resonance_speeds(_three_dof_family(float(t))).size == 0), t
    for lo, hi in bands:  # each finite edge separates resonant from resonance-free tunings
        for edge, outside in ((lo, lo * (1 - 1e-7)), (hi, hi * (1 + 1e-7))):
            if 1.3 < edge < 6.0:
                assert sl.resonance_speeds(_three_dof_family(outside)).size > 0
                assert sl.resonance_speeds(_three_dof_family(edge * (1 + (1e-7 if edge == lo
                                                                            else -1e-7)))).size == 0


def test_a_family_of_the_wrong_degree_is_refused():
    from tunedimpact.structures import TuningFamily

    fam = TuningFamily(build=lambda t: _good(stiffness1=np.eye(2) * (1 + t**3)), name="t",
                       to_variable=lambda t: t, from_variable=lambda g: g, degree=2, reference=1.0)
    with pytest.raises(ParameterError, match="family.degree"):
        sl.no_resonance_band(fam)
