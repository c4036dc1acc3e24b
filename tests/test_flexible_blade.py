"""The flexible blade (issue 12): rotating Hermite-element beam, absorber coupling, reduction."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize

from tunedimpact import simulate
from tunedimpact.analysis.structural_linear import campbell, natural_frequencies, resonance_speeds
from tunedimpact.structures import build_structure
from tunedimpact.structures.flexible_blade import (
    BEAM_ROOTS,
    BeamAbsorber,
    FlexibleBladeDesign,
    beam_model,
    convergence_report,
    flexible_blade,
    rigid_blade_matrices,
    tapered,
)
from tunedimpact.structures.parameters import (
    ParameterError,
    Parameters,
    impact_direction,
    mass_matrix,
    stiffness_matrix,
)

BETA = np.array(BEAM_ROOTS[:3])


# -- the beam ------------------------------------------------------------------------------
def test_cantilever_beta_l_converges_to_analytic():
    # (βL)² = ω/λ at rest; 128 Hermite elements reach 1e-8 in βL for the first three modes
    w = beam_model(128, delta=0.0).frequencies(3)
    np.testing.assert_allclose(np.sqrt(w), BETA, rtol=1e-8, atol=0)


def test_hermite_convergence_order_is_four():
    # cubic Hermite elements: frequency error O(h⁴) (Strang & Fix), i.e. ×16 per halving
    err = np.array([beam_model(n, delta=0.0).frequencies(3) / BETA**2 - 1 for n in (16, 32, 64)])
    order = np.log2(err[:-1] / err[1:])
    assert np.all(err > 0)  # Rayleigh–Ritz: from above
    np.testing.assert_allclose(order, 4.0, atol=0.03)


def _ritz(spin, delta, kappa, profile=None, terms=14):
    """Rayleigh–Ritz with the basis x²P_j(2x−1) (Legendre), independent of the elements."""
    gx, gw = np.polynomial.legendre.leggauss(60)
    x, w = (gx + 1) / 2, gw / 2
    prof = (lambda s: np.ones_like(s)) if profile is None else profile[0]
    stiff = (lambda s: np.ones_like(s)) if profile is None else profile[1]
    # T(x)/(m₀Ω²L²) = ∫ₓ¹ m̂(s)(δ+s) ds by nested Gauss
    s = x[:, None] + (1 - x[:, None]) * x[None, :]
    t = (1 - x) * np.sum(w * prof(s) * (delta + s), axis=1)
    phi, d1, d2 = [], [], []
    for j in range(terms):
        p = np.polynomial.Legendre.basis(j, domain=[0, 1])
        p0, p1, p2 = p(x), p.deriv(1)(x), p.deriv(2)(x) if j >= 2 else 0 * x
        phi.append(x**2 * p0)
        d1.append(2 * x * p0 + x**2 * p1)
        d2.append(2 * p0 + 4 * x * p1 + x**2 * p2)
    phi, d1, d2 = map(np.array, (phi, d1, d2))
    m = (phi * w * prof(x)) @ phi.T
    k = (d2 * w * stiff(x)) @ d2.T + spin**2 * ((d1 * w * t) @ d1.T - kappa * m)
    return np.sqrt(scipy.linalg.eigh(k, m, eigvals_only=True)[:3])


@pytest.mark.parametrize("plane", ["in_plane", "flapwise"])
@pytest.mark.parametrize(("delta", "spin"), [(0.0, 2.0), (0.67, 1.0), (0.67, 5.0), (2.0, 8.0)])
def test_rotating_frequencies_match_independent_ritz(plane, delta, spin):
    fe = beam_model(48, delta=delta, plane=plane).frequencies(3, spin)
    ritz = _ritz(spin, delta, 1.0 if plane == "in_plane" else 0.0)
    np.testing.assert_allclose(fe, ritz, rtol=1e-6)


def test_tapered_rotating_frequencies_match_ritz():
    prof = tapered(0.5)
    fe = beam_model(48, delta=0.5, plane="flapwise", mass_profile=prof[0],
                    stiffness_profile=prof[1]).frequencies(3, 3.0)
    np.testing.assert_allclose(fe, _ritz(3.0, 0.5, 0.0, prof), rtol=1e-6)


def test_southwell_values_of_the_literature():
    # flapwise uniform cantilever, δ = 0, ω₁/λ at Ω/λ = 1 … 5 (e.g. Wright et al. 1982)
    fe = [beam_model(32, delta=0.0, plane="flapwise").frequencies(1, s)[0] for s in range(1, 6)]
    np.testing.assert_allclose(fe, [3.6816, 4.1373, 4.7973, 5.5850, 6.4495], atol=6e-5)


# -- the rigid-blade limit and the absorber coupling ---------------------------------------
@pytest.mark.parametrize("kw", [{}, {"mass_ratio": 0.006, "tuning": 2.81},
                                {"alpha": 0.3, "delta": 2.0, "tuning": 5.0},
                                {"mass_ratio": 0.5, "alpha": 0.99, "delta": 0.0}])
def test_rigid_blade_limit_is_the_paper(kw):
    p = Parameters(impact_law="pivot", **kw)
    m, k0, k1 = rigid_blade_matrices(p.mass_ratio, p.alpha, p.gamma, p.delta)
    np.testing.assert_allclose(m, mass_matrix(p), rtol=0, atol=1e-13 * np.abs(m).max())
    for sg in (0.0, 0.3, 1.0, 3.0):
        k = k0 + sg**2 * k1
        np.testing.assert_allclose(k, stiffness_matrix(p, sg), rtol=0,
                                   atol=1e-13 * np.abs(k).max())
    # the momentum-consistent impact direction M⁻¹e_y/(M⁻¹)_yy is the paper's pivot law
    u = np.linalg.solve(m, [0.0, 1.0])
    np.testing.assert_allclose(u / u[1], impact_direction(p), rtol=0, atol=1e-13)


def test_flapwise_absorber_tuning():
    # with the blade held, ñ² = K₁,yy/M_yy = (δ+α+γ)/γ out of the plane, (δ+α)/γ in it
    for plane, extra in (("in_plane", 0.0), ("flapwise", 1.0)):
        m, _, k1 = rigid_blade_matrices(0.02, 0.8, 0.2, 0.6, plane)
        assert k1[1, 1] / m[1, 1] == pytest.approx((0.6 + 0.8) / 0.2 + extra, rel=1e-14)
        s = flexible_blade(2, plane=plane, absorber=BeamAbsorber(tuning=3.2, station=0.7))
        assert s.stiffness1[2, 2] / s.mass[2, 2] == pytest.approx(3.2**2, rel=1e-13)


# -- the structure -------------------------------------------------------------------------
def test_structure_frequencies_are_the_beam_frequencies_in_omega_ref():
    s = flexible_blade(None, n_elements=16, absorber=None)
    beam = beam_model(16, delta=0.67)
    c1 = beam.frequencies(1)[0]
    for sg in (0.0, 0.4, 2.0):
        np.testing.assert_allclose(natural_frequencies(s, sg)[:3],
                                   beam.frequencies(3, c1 * sg) / c1, rtol=1e-9)
    # first mode at rest is the unit (σ = Ω/ω_ref) and the tip force loads every mode by 1
    m = flexible_blade(4, n_elements=96, absorber=None)
    assert natural_frequencies(m, 0.0)[0] == pytest.approx(1.0, rel=1e-12)
    np.testing.assert_allclose(m.forcing.shape, 1.0, rtol=1e-12)
    np.testing.assert_allclose(np.diag(m.mass), 1.0, rtol=1e-6)  # uniform: all ¼ blade mass


def test_stiffness_is_affine_in_sigma_squared():
    s = flexible_blade(3)
    k = [s.stiffness(sg) for sg in (0.0, 1.0, 2.0, 3.0)]
    np.testing.assert_allclose(k[0], s.stiffness0, rtol=0, atol=1e-15)
    for sg, ks in zip((1.0, 2.0, 3.0), k[1:], strict=True):
        np.testing.assert_allclose((ks - k[0]) / sg**2, s.stiffness1, rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("order", [1, 2, 3, 4, 5])
def test_resonance_speeds_match_determinant_scan(order):
    s = flexible_blade(4)
    g = s.stiffness1 - order**2 * s.mass

    def det(sg):
        return np.linalg.slogdet(s.stiffness0 + sg**2 * g)

    grid = np.linspace(1e-3, 4.0, 4001)
    sign = np.array([det(x)[0] for x in grid])
    roots = [scipy.optimize.brentq(lambda x: det(x)[0] * np.exp(det(x)[1]), a, b, xtol=1e-14)
             for a, b, sa, sb in zip(grid[:-1], grid[1:], sign[:-1], sign[1:], strict=True)
             if sa != sb]
    got = resonance_speeds(s, 0.0, 4.0, order=order)
    np.testing.assert_allclose(got, roots, rtol=1e-10)
    assert got.size >= (order > 1)  # the order-1 line crosses no mode


def test_modal_reduction_converges_to_full_model():
    rep = convergence_report((0.0, 0.5), n_elements=(4, 8), n_modes=(1, 2, 4, 8), count=2)
    e = np.abs(rep.modal_error.sel(sigma=0.5, mode=2).values)  # the blade's first mode
    assert np.all(np.diff(e) < 0) and e[-1] < 1e-5
    mesh = rep.mesh_error.sel(sigma=0.5).values
    assert np.all(mesh[1] < mesh[0] / 10)


def test_campbell_and_simulation_take_the_structure_unchanged():
    s = flexible_blade(2, damping=0.001)
    ds = campbell(s, np.linspace(0, 1, 11), orders=(3, 4))
    assert ds.omega.shape == (11, 3)
    sim = simulate(s.at(0.15), initial_state=np.zeros(6), t_end=300.0)
    assert sim.impact_time.size > 0


def test_impacts_conserve_momentum_and_energy_at_e1():
    s = flexible_blade(4, absorber=BeamAbsorber(restitution=1.0), force=0.02)
    sim = simulate(s.at(0.15), initial_state=np.zeros(10), t_end=200.0)
    vb, va = sim.impact_velocity_before, sim.impact_velocity_after
    assert vb.shape[0] > 5
    e_b = 0.5 * np.einsum("ni,ij,nj->n", vb, s.mass, vb)
    e_a = 0.5 * np.einsum("ni,ij,nj->n", va, s.mass, va)
    np.testing.assert_allclose(e_a, e_b, rtol=1e-10)
    # the momenta conjugate to the blade's modal coordinates do not jump
    np.testing.assert_allclose((va @ s.mass)[:, :4], (vb @ s.mass)[:, :4], rtol=0,
                               atol=1e-10 * np.abs(vb @ s.mass).max())


# -- design, registry, errors --------------------------------------------------------------
def _nasa(**kw):
    base = dict(length="6 in", chord="1.7 in", youngs_modulus="200 GPa",
                density="7850 kg/m^3", hub_radius="4 in", omega0="282 rad/s",
                trough_radius="1.031 in", ball_radius="0.0625 in", n_modes=2)
    return FlexibleBladeDesign(**{**base, **kw})


def test_nasa_like_design():
    d = _nasa()
    s = d.structure()
    assert s.attrs["design_omega_ref"] == pytest.approx(282.0, rel=1e-6)
    assert d.thickness_m == pytest.approx(1.2784e-3, rel=1e-4)
    assert s.attrs["station"] + s.attrs["gamma"] == pytest.approx(1.0, rel=1e-12)  # ball at tip
    assert s.attrs["tuning"] == pytest.approx(3.0537, rel=1e-4)
    # unit tip deflection of mode 1 alone is Lψ₀ at the tip
    z = np.array([1.0, 0.0, 0.0])
    assert d.tip_deflection(z, s) == pytest.approx(d.length * d.rattle_angle)
    assert d.root_stress(z, s) > 0


def test_builder_registry_entry_builds():
    s = build_structure("flexible_blade", {"n_modes": 3, "station": 0.6, "taper": 0.7,
                                           "plane": "flapwise"})
    assert s.names == ("x1", "x2", "x3", "y") and s.attrs["station"] == 0.6


@pytest.mark.parametrize(("call", "field"), [
    (lambda: flexible_blade(0), "n_modes"),
    (lambda: flexible_blade(2, n_elements=0), "n_elements"),
    (lambda: flexible_blade(2, plane="edgewise"), "plane"),
    (lambda: flexible_blade(2, damping=(0.1, 0.2)), "damping"),
    (lambda: BeamAbsorber(station=1.5), "absorber.station"),
    (lambda: BeamAbsorber(tuning=3.0, path=0.2), "absorber.path"),
    (lambda: flexible_blade(2, plane="flapwise", absorber=BeamAbsorber(tuning=0.9)),
     "absorber.tuning"),
    (lambda: build_structure("flexible_blade", {"n_modes": 2.5}), "structure.n_modes"),
    (lambda: _nasa(thickness="1 mm"), "thickness"),
    (lambda: _nasa(length="6 kg"), "length"),
    (lambda: _nasa(absorber_station="7 in"), "absorber_station"),
])
def test_bad_input_is_one_line(call, field):
    with pytest.raises(ParameterError) as err:
        call()
    msg = str(err.value)
    assert msg.startswith(field) and "\n" not in msg


def test_nasa_example_runs(capsys):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "flexible_blade_nasa.py"
    spec = importlib.util.spec_from_file_location("flexible_blade_nasa", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = mod.main(["--modes", "2"])
    assert out["thickness_mm"] == pytest.approx(1.2784, rel=1e-4)
    assert 0.3 < out["resonance_order3"][0] < out["sigma_locked"] < 0.36
    couplings = [row[1] for row in out["stations"]]
    assert np.all(np.diff(couplings) > 0)  # farther out, more coupling to mode 1
    assert "Southwell" in capsys.readouterr().out


def test_two_absorbers_at_two_stations():
    one = BeamAbsorber(mass_ratio=0.012, station=0.84, tuning=3.0)
    other = BeamAbsorber(mass_ratio=0.012, station=0.62, tuning=3.1, gap=0.7)
    s = flexible_blade(3, n_elements=96, absorber=[one, other])
    assert s.names == ("x1", "x2", "x3", "y1", "y2") and s.constrained == (3, 4)
    assert s.mass[3, 4] == 0.0 and s.stiffness1[3, 4] == 0.0  # coupled only through the blade
    # each absorber's own block is that of the blade carrying it alone (to the mesh
    # difference: the pair's mesh has a node at both stations)
    for k, ab in enumerate((one, other)):
        alone = flexible_blade(3, n_elements=96, absorber=ab)
        np.testing.assert_allclose(s.mass[3 + k, :3], alone.mass[3, :3], rtol=1e-7)
        np.testing.assert_allclose(s.stiffness1[3 + k, 3 + k], alone.stiffness1[3, 3],
                                   rtol=1e-12)
        assert s.stiffness1[3 + k, 3 + k] / s.mass[3 + k, 3 + k] == pytest.approx(
            ab.tuning**2, rel=1e-12)
    sim = simulate(s.at(0.3), initial_state=np.zeros(10), t_end=300.0)
    assert set(np.unique(sim.impact_constraint)) <= {0, 1} and sim.impact_time.size > 0


def test_rigid_blade_limit_simulates_the_paper_impact_sequence():
    from tunedimpact.structures import EngineOrderForcing, Stops, Structure, paper_blade

    p = Parameters(impact_law="pivot", force=0.01)
    m, k0, k1 = rigid_blade_matrices(p.mass_ratio, p.alpha, p.gamma, p.delta)
    rigid = Structure(mass=m, stiffness0=k0, stiffness1=k1,
                      forcing=EngineOrderForcing((1.0, 0.0), order=3, amplitude=p.force),
                      stops=Stops(1, -1.0, 1.0, restitution=p.restitution, law="pivot"))
    a = simulate(rigid.at(0.34), initial_state=np.zeros(4), t_end=200.0)
    b = simulate(paper_blade(p).at(0.34), initial_state=np.zeros(4), t_end=200.0)
    assert a.impact_time.size == b.impact_time.size > 20
    np.testing.assert_array_equal(a.impact_stop, b.impact_stop)
    # matrices equal to 1e-18; the difference is rounding carried through 60 impacts
    np.testing.assert_allclose(a.impact_time, b.impact_time, rtol=0, atol=1e-10)
    np.testing.assert_allclose(a.impact_velocity_after, b.impact_velocity_after, rtol=0,
                               atol=1e-10)
