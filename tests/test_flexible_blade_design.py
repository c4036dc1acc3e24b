"""The flexible blade's design files, CLI commands, tip coordinates and the issue-12 checks
not covered by tests/test_flexible_blade.py (rigid limit to 1e-14, e = 1 for every m, an
independent solve_bvp check of the rotating frequencies)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
from _cli import run_cli

from tunedimpact import load_design, simulate
from tunedimpact.analysis import structural_linear as sl
from tunedimpact.structures import BeamAbsorber, flexible_blade
from tunedimpact.structures.flexible_blade import (
    beam_model,
    rigid_blade_matrices,
    tip_coordinates,
)
from tunedimpact.structures.parameters import (
    ParameterError,
    Parameters,
    impact_direction,
    mass_matrix,
    stiffness_matrix,
)

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "flexible_blade_nasa.toml"
AB = BeamAbsorber(mass_ratio=0.024, station=0.84, tuning=3.007, restitution=0.8)


# -- tip coordinates ------------------------------------------------------------------------
def test_tip_coordinates_are_the_same_blade():
    s = flexible_blade(4, absorber=AB, damping=0.002, force=0.005)
    t = tip_coordinates(s)
    assert t.names == ("tip", "x2", "x3", "x4", "y") and t.constrained == s.constrained
    np.testing.assert_allclose(sl.natural_frequencies(t, [0.0, 0.35, 2.0]),
                               sl.natural_frequencies(s, [0.0, 0.35, 2.0]), rtol=1e-11,
                               atol=1e-12)
    a = simulate(s.at(0.345), initial_state=np.zeros(10), t_end=400.0)
    b = simulate(t.at(0.345), initial_state=np.zeros(10), t_end=400.0)
    assert a.n_impacts == b.n_impacts > 20
    np.testing.assert_array_equal(a.impact_stop, b.impact_stop)
    np.testing.assert_allclose(a.impact_time, b.impact_time, rtol=0, atol=1e-9)
    tt = np.linspace(0.0, 400.0, 3001)
    np.testing.assert_allclose(b.trajectory(tt)[:, 0], a.trajectory(tt)[:, :4].sum(1),
                               rtol=0, atol=1e-9)
    # the linear tip amplitude is the sum of the modal ones
    za, zb = sl.complex_amplitudes(s, 0.34), sl.complex_amplitudes(t, 0.34)
    assert abs(zb[0] - za[:4].sum()) < 1e-10 * abs(za[:4].sum())


def test_tip_coordinates_refuse_other_structures():
    for bad in (flexible_blade(None, n_elements=2), tip_coordinates(flexible_blade(2))):
        with pytest.raises(ParameterError) as err:
            tip_coordinates(bad)
        assert str(err.value).startswith("structure")


# -- issue 12 checks -------------------------------------------------------------------------
@pytest.mark.parametrize("kw", [{}, {"mass_ratio": 0.006, "tuning": 2.81},
                                {"alpha": 0.3, "delta": 2.0, "tuning": 5.0}])
def test_rigid_limit_matrices_and_impact_law_to_1e14(kw):
    p = Parameters(impact_law="pivot", **kw)
    m, k0, k1 = rigid_blade_matrices(p.mass_ratio, p.alpha, p.gamma, p.delta)
    np.testing.assert_allclose(m, mass_matrix(p), rtol=0, atol=1e-14 * np.abs(m).max())
    for sg in (0.0, 0.345, 1.0, 3.0):
        k = k0 + sg**2 * k1
        np.testing.assert_allclose(k, stiffness_matrix(p, sg), rtol=0,
                                   atol=1e-14 * np.abs(k).max())
    u = np.linalg.solve(m, [0.0, 1.0])
    np.testing.assert_allclose(u / u[1], impact_direction(p), rtol=0, atol=1e-14)


def test_rigid_limit_impact_sequence_to_1e14():
    from tunedimpact.structures import EngineOrderForcing, Stops, Structure, paper_blade

    p = Parameters(impact_law="pivot", force=0.01)
    m, k0, k1 = rigid_blade_matrices(p.mass_ratio, p.alpha, p.gamma, p.delta)
    rigid = Structure(mass=m, stiffness0=k0, stiffness1=k1,
                      forcing=EngineOrderForcing((1.0, 0.0), order=3, amplitude=p.force),
                      stops=Stops(1, -1.0, 1.0, restitution=p.restitution, law="pivot"))
    a = simulate(rigid.at(0.34), initial_state=np.zeros(4), t_end=200.0)
    b = simulate(paper_blade(p).at(0.34), initial_state=np.zeros(4), t_end=200.0)
    assert a.n_impacts == b.n_impacts > 50
    np.testing.assert_array_equal(a.impact_stop, b.impact_stop)
    # relative to the impact times (up to 200): the rounding of the eigen-decompositions
    np.testing.assert_allclose(a.impact_time, b.impact_time, rtol=1e-14, atol=0)
    v = np.abs(b.impact_velocity_after).max()
    np.testing.assert_allclose(a.impact_velocity_after, b.impact_velocity_after, rtol=0,
                               atol=1e-12 * v)


@pytest.mark.parametrize("modes", [1, 2, 6])
def test_e1_conserves_energy_and_blade_momenta_for_m_modes(modes):
    s = flexible_blade(modes, absorber=BeamAbsorber(restitution=1.0), force=0.02)
    sim = simulate(s.at(0.15), initial_state=np.zeros(2 * s.ndof), t_end=200.0)
    vb, va = sim.impact_velocity_before, sim.impact_velocity_after
    assert vb.shape[0] > 5
    e_b = 0.5 * np.einsum("ni,ij,nj->n", vb, s.mass, vb)
    e_a = 0.5 * np.einsum("ni,ij,nj->n", va, s.mass, va)
    np.testing.assert_allclose(e_a, e_b, rtol=1e-10)
    pm = np.abs(vb @ s.mass).max()
    np.testing.assert_allclose((va @ s.mass)[:, :modes], (vb @ s.mass)[:, :modes], rtol=0,
                               atol=1e-10 * pm)


def _bvp_frequency(spin, delta, kappa, guess):
    """ω/λ of the uniform rotating cantilever by collocation (solve_bvp), not by elements.

    w'''' − s²(t w')' − κ s² w = Λ w, t(x) = δ(1 − x) + (1 − x²)/2; w(0) = w'(0) = 0,
    w''(1) = w'''(1) = 0 (t(1) = 0), normalised by w''(0) = 1; Λ = (ω/λ)² is the unknown.
    """
    s2 = spin**2

    def rhs(x, y, p):
        t = delta * (1 - x) + (1 - x**2) / 2
        dt = -delta - x
        w, w1, w2, w3 = y
        # (t w')' = t' w' + t w''
        return np.vstack([w1, w2, w3, s2 * (dt * w1 + t * w2) + kappa * s2 * w + p[0] * w])

    def bc(ya, yb, p):
        return np.array([ya[0], ya[1], ya[2] - 1.0, yb[2], yb[3]])

    beam = beam_model(64, delta=delta, plane="in_plane" if kappa else "flapwise")
    x = np.linspace(0, 1, 101)
    # the FE mode shape as the initial guess (deflection and its derivatives)
    k = beam.bending + s2 * (beam.tension - kappa * beam.mass)
    _, vec = scipy.linalg.eigh(k, beam.mass, subset_by_index=[guess, guess])
    y0 = np.array([[beam.shape_at(xi, d) @ vec[:, 0] for xi in x] for d in (0, 1, 2)])
    y0 = np.vstack([y0, np.gradient(y0[2], x)]) / y0[2, 0]
    lam0 = beam.frequencies(guess + 1, spin)[guess] ** 2
    sol = scipy.integrate.solve_bvp(rhs, bc, x, y0, p=[lam0], tol=1e-10, max_nodes=100000)
    assert sol.success, sol.message
    return math.sqrt(sol.p[0])


@pytest.mark.parametrize("plane", ["in_plane", "flapwise"])
@pytest.mark.parametrize(("delta", "spin"), [(0.0, 3.0), (0.67, 2.0), (2.0, 6.0)])
def test_rotating_frequencies_match_solve_bvp(plane, delta, spin):
    kappa = 1.0 if plane == "in_plane" else 0.0
    fe = beam_model(64, delta=delta, plane=plane).frequencies(2, spin)
    bvp = [_bvp_frequency(spin, delta, kappa, k) for k in range(2)]
    np.testing.assert_allclose(fe, bvp, rtol=1e-6)


# -- design files ------------------------------------------------------------------------------
def test_example_design_file_reads_in_units():
    d = load_design(EXAMPLE)
    assert d.structure == "flexible_blade" and d.design is None
    b = d.blade
    assert b.thickness_m == pytest.approx(1.2784e-3, rel=1e-4)
    s = d.to_structure()
    assert s.names == ("x1", "x2", "x3", "x4", "y")
    w_ref = s.attrs["design_omega_ref"]
    assert w_ref == pytest.approx(282.0, rel=1e-6)
    np.testing.assert_allclose(d.sigmas, np.array([880.0, 960.0]) * 2 * math.pi / 60 / w_ref,
                               rtol=1e-12)
    # the rigid comparison has the same dimensionless numbers
    p = d.parameters
    assert p.mass_ratio == s.attrs["mass_ratio"] and p.alpha == s.attrs["station"]
    assert p.gamma == pytest.approx(s.attrs["gamma"], rel=1e-12)
    # the force given in N: f = F L/(m₁ L² ω_ref² ψ₀)
    k_ref = s.attrs["design_modal_mass"] * b.length**2 * w_ref**2
    assert s.forcing.amplitude == pytest.approx(0.05 * b.length / (k_ref * b.rattle_angle),
                                                rel=1e-12)


BASE = """structure = "flexible_blade"
[design]
length = "6 in"
chord = "1.7 in"
youngs_modulus = "200 GPa"
density = "7850 kg/m^3"
hub_radius = "4 in"
omega0 = "282 rad/s"
n_modes = 2
"""


@pytest.mark.parametrize(("change", "field"), [
    ('length = 0.15', "design.length"),
    ('length = "6 kg"', "design.length"),
    ('length = "-6 in"', "design.length"),
    ('thickness = "1 mm"', "design.thickness"),
    ('n_modes = 0', "design.n_modes"),
    ('n_modes = 2.5', "design.n_modes"),
    ('restitution = 1.5', "design.restitution"),
    ('damping = [0.1, 0.2]', "design.damping"),
    ('plane = "edgewise"', "design.plane"),
    ('absorber_station = "7 in"', "design.absorber_station"),
    ('colour = "red"', "design.colour"),
    ('chord = ""', "design.chord"),
])
def test_bad_design_is_one_line_naming_the_field(tmp_path, change, field):
    lines = [ln for ln in BASE.splitlines() if not ln.startswith(change.split(" =")[0] + " ")]
    path = tmp_path / "bad.toml"
    path.write_text("\n".join(lines + [change]) + "\n")
    with pytest.raises(ParameterError) as err:
        load_design(path)
    msg = str(err.value)
    assert msg.startswith(field) and "\n" not in msg
    code, out, errtext = run_cli(["linear", "--design", str(path)])
    assert code == 2 and out == ""
    assert errtext.strip().count("\n") == 0 and field in errtext


def test_missing_field_and_parameters_table_refused(tmp_path):
    path = tmp_path / "x.toml"
    path.write_text(BASE.replace('chord = "1.7 in"\n', ""))
    with pytest.raises(ParameterError, match=r"^design\.chord"):
        load_design(path)
    path.write_text('structure = "flexible_blade"\n[parameters]\nmass_ratio = 0.02\n')
    with pytest.raises(ParameterError, match=r"^design"):
        load_design(path)


# -- the commands -----------------------------------------------------------------------------
def _json(args):
    code, out, err = run_cli(args + ["--json"])
    assert code == 0, err
    return json.loads(out)


def test_cli_linear_in_physical_units():
    out = _json(["linear", "--design", str(EXAMPLE)])
    d = load_design(EXAMPLE)
    s = d.to_structure()
    w_ref = s.attrs["design_omega_ref"]
    res = sl.resonance_speeds(s, *d.sigma_range)
    assert [r["sigma"] for r in out["resonances"]] == pytest.approx(res.tolist(), rel=1e-12)
    assert out["resonances"][0]["rpm"] == pytest.approx(res[0] * w_ref * 30 / math.pi)
    assert 850 < out["resonances"][0]["rpm"] < 900 < out["locked_resonances"][0]["rpm"] < 1000
    op = out["operating"][0]
    z = sl.complex_amplitudes(s, d.sigmas[0])
    b = d.blade
    assert op["linear_tip_mm"] == pytest.approx(
        abs(z[:4].sum()) * b.length * b.rattle_angle * 1e3, rel=1e-10)
    # the root stress from the modal root curvatures, E t/2 · w''(0)
    kap = np.array([s.attrs[f"root_curvature_{k + 1}"] for k in range(4)])
    sigma_root = b.youngs_modulus * b.thickness_m / 2 * b.rattle_angle / b.length * abs(
        z[:4] @ kap)
    assert op["linear_root_stress_mpa"] == pytest.approx(sigma_root / 1e6, rel=1e-10)
    assert op["f_cr"] == pytest.approx(float(sl.critical_force(s, d.sigmas[0])[0]), rel=1e-12)
    assert len(op["frequencies_hz"]) == 5


def test_cli_simulate_in_physical_units(tmp_path):
    out = _json(["simulate", "--design", str(EXAMPLE), "--sigma", "880 rpm", "--t-end",
                 "600", "--out", str(tmp_path / "run.nc")])
    d = load_design(EXAMPLE)
    s = d.to_structure()
    sig = 880 * 2 * math.pi / 60 / s.attrs["design_omega_ref"]
    assert out["sigma"] == pytest.approx(sig, rel=1e-12)
    # the motion near resonance is sensitive to the last bit of σ: the command's own
    sim = simulate(s.at(out["sigma"]), initial_state=np.zeros(10), t_end=600.0)
    assert out["impacts"] == sim.n_impacts > 0
    tt = np.linspace(0, 600, 200_000)
    tip = np.abs(sim.trajectory(tt)[:, :4].sum(1)).max() * d.blade.length * d.blade.rattle_angle
    assert out["peak_tip_mm"] == pytest.approx(tip * 1e3, rel=2e-3)
    assert out["peak_absorber_deg"] == pytest.approx(10.0, rel=1e-9)  # it reaches its stops
    assert out["peak_root_stress_mpa"] > 0 and (tmp_path / "run.nc").stat().st_size > 0


def test_cli_peak_in_physical_units():
    out = _json(["peak", "--design", str(EXAMPLE), "--forces", "0.05 N", "--points", "5",
                 "--cluster-points", "4", "--transient", "100", "--record", "20"])
    r = out["designs"][0]
    x = r["results"][0]
    assert x["force_N"] == pytest.approx(0.05, rel=1e-12)
    assert x["tip_simulated_mm"] > 0 and x["tip_locked_mm"] > 0
    assert x["root_stress_at_peak_mpa"] > 0
    assert 800 <= x["rpm_peak"] <= 1050  # the file's speed range


@pytest.mark.parametrize("args", [["orbits"], ["linear", "--mass-ratio", "0.01"],
                                  ["simulate", "--plot", "phase"],
                                  ["simulate", "--initial", "1,2,3"],
                                  ["simulate", "--sigma", "-3 rpm"]])
def test_cli_refusals_are_one_line(args):
    code, out, err = run_cli([args[0], "--design", str(EXAMPLE), *args[1:]])
    assert code == 2, (out, err)
    assert err.strip() and err.strip().count("\n") == 0


def test_root_curvatures_of_every_mode():
    from tunedimpact.cli._flexible import root_curvatures

    s = flexible_blade(10, n_elements=48, absorber=AB)
    k = root_curvatures(s)
    np.testing.assert_array_equal(k[:8], [s.attrs[f"root_curvature_{i + 1}"] for i in range(8)])
    # uniform cantilever: w''(0)·L/w(L) = ±(β_kL)² (root curvature 2β², tip deflection ±2)
    beta = np.array([1.8751040687, 4.6940911330, 7.8547574382, 10.9955407349, 14.1371683910]
                    + [(2 * k - 1) * math.pi / 2 for k in range(6, 11)])
    np.testing.assert_allclose(k, (-1.0) ** np.arange(10) * beta**2, rtol=1e-2)


def test_contact_inertia_share_falls_with_mesh_and_modes():
    # (M⁻¹)_yy = (1 + μ cᵀM_b⁻¹c)/(μγ²) (Sherman–Morrison), c the blade point the absorber
    # rides on: the share of its inertia the impact law sees falls as that point is resolved
    # (why the full FE model chatters at its first impact; docs/theory.md)
    def share(s):
        n = s.ndof - 1
        g = s.attrs["gamma"]
        mu = s.attrs["mass_ratio"]
        c = s.mass[:n, n] / (mu * g)
        mb = s.mass[:n, :n] - mu * np.outer(c, c)
        yy = np.linalg.inv(s.mass)[n, n]
        assert yy == pytest.approx((1 + mu * c @ np.linalg.solve(mb, c)) / (mu * g * g),
                                   rel=1e-10)
        return 1.0 / (yy * mu * g * g)

    full = [share(flexible_blade(None, n_elements=ne, absorber=AB)) for ne in (2, 4, 8, 16)]
    modal = [share(flexible_blade(m, n_elements=48, absorber=AB)) for m in (1, 2, 4, 8, 12)]
    assert np.all(np.diff(full) < 0) and full[-1] < 0.02
    assert np.all(np.diff(modal) < 0) and modal[0] > 0.97
