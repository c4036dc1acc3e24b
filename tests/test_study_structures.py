"""Studies, design files, peak response, figures and the CLI on any structure (issue 10,
item 4): the builder registry, ``[structure]`` specs, the structure key of design files,
and peak_response on the 1-DOF impact oscillator and a 3-DOF structure checked against
closed forms, response_curve and simulation."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from _cli import run_cli

from tunedimpact import Parameters
from tunedimpact.analysis import structural_linear as sl
from tunedimpact.analysis.orbits import response_curve
from tunedimpact.analysis.sweeps import peak_response
from tunedimpact.structures import (
    BUILDERS,
    EngineOrderForcing,
    Stops,
    Structure,
    StructureBuilder,
    build_structure,
    paper_blade,
    register_builder,
)
from tunedimpact.structures.builders import BuilderParameter
from tunedimpact.structures.parameters import ParameterError
from tunedimpact.structures.units import load_design
from tunedimpact.studies.study import SpecError, parse_spec, run_study

OSC = {"builder": "impact_oscillator", "two_sided": True, "zeta": 0.05}


def osc(**changes) -> Structure:
    """The two-sided oscillator of :data:`OSC` with some parameters changed."""
    return build_structure("impact_oscillator",
                           {k: v for k, v in {**OSC, **changes}.items() if k != "builder"})


def three_dof(zeta: float = 0.05, e: float = 0.5, gap: float = 0.3) -> Structure:
    """A 3-DOF chain, engine order 2, symmetric stops ±gap on its last coordinate."""
    return Structure(
        mass=np.diag([1.0, 0.4, 0.05]),
        stiffness0=np.array([[2.0, -1.0, 0.0], [-1.0, 1.6, -0.6], [0.0, -0.6, 0.6]]),
        stiffness1=np.diag([0.3, 0.1, 0.05]),
        forcing=EngineOrderForcing((1.0, 0.0, 0.0), order=2.0),
        stops=Stops(2, -gap, gap, restitution=e), modal_damping=(zeta,) * 3,
        names=("theta", "q", "psi"), units=("rad", "1", "1"), title="3-DOF chain")


# -- the registry ---------------------------------------------------------------------------
def test_paper_builder_is_paper_blade_bit_for_bit():
    kw = {"mass_ratio": 0.012, "restitution": 0.5, "zeta1": 0.01, "zeta2": 0.02,
          "gamma": 0.2}
    a = build_structure("paper_blade", kw)
    p = Parameters.from_gamma(0.2, mass_ratio=0.012, restitution=0.5, damping=(0.01, 0.02))
    b = paper_blade(p)
    for field in ("mass", "stiffness0", "stiffness1"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    assert a.forcing == b.forcing and a.stops == b.stops and a.modal_damping == b.modal_damping
    np.testing.assert_array_equal(a.at(0.34).stiffness, b.at(0.34).stiffness)
    assert a.names == ("x", "y") and a.label(0) == "x [psi0]"


def test_oscillator_builder_two_sided_and_defaults():
    one = build_structure("impact_oscillator")
    assert (one.stops[0].lower, one.stops[0].upper) == (-math.inf, 1.0)
    two = build_structure("impact_oscillator", {"stop": 0.5, "two_sided": True})
    assert (two.stops[0].lower, two.stops[0].upper) == (-0.5, 0.5)
    assert two.attrs["structure"] == "impact_oscillator" and two.attrs["two_sided"] == 1
    assert two.at(1.2).omega == 1.2


@pytest.mark.parametrize(("name", "params", "words"), [
    ("nope", {}, ["structure.builder", "'nope'", "impact_oscillator", "paper_blade"]),
    ("impact_oscillator", {"gap": 1.0}, ["structure.gap", "restitution, stop, zeta"]),
    ("impact_oscillator", {"restitution": 1.5}, ["structure.restitution", "1.5", "[0, 1]"]),
    ("impact_oscillator", {"two_sided": 1}, ["structure.two_sided", "true or false"]),
    ("impact_oscillator", {"two_sided": True, "stop": -1.0}, ["structure.stop", "> 0"]),
    ("paper_blade", {"impact_law": "soft"}, ["structure.impact_law", "paper, pivot"]),
])
def test_bad_builder_or_parameter_is_one_line(name, params, words):
    with pytest.raises(ParameterError) as info:
        build_structure(name, params)
    msg = str(info.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg


def test_a_new_builder_is_one_registration():
    def build(v):
        return Structure(mass=[[1.0]], stiffness0=[[v["k"]]], stiffness1=[[0.0]],
                         forcing=EngineOrderForcing((1.0,), order=1.0),
                         stops=Stops(0, -1.0, 1.0), names=("u",), units=("m",))

    register_builder(StructureBuilder("test_spring", build,
                                      (BuilderParameter("k", 1.0, 0.0, None, lo_open=True),)))
    try:
        assert build_structure("test_spring", {"k": 4.0}).stiffness(0.0)[0, 0] == 4.0
        spec = parse_spec({"analysis": "modes", "structure": {"builder": "test_spring"},
                           "grid": {"k": [1.0, 4.0], "sigma": [0.5]}})
        assert spec.builder == "test_spring"
    finally:
        del BUILDERS["test_spring"]


# -- design files ---------------------------------------------------------------------------
_PARAMS = "[parameters]\nmass_ratio = 0.024\nalpha = 0.84\ndelta = 0.67\ntuning = 3\norder = 3\n"


def test_design_file_names_its_structure(tmp_path):
    plain = tmp_path / "plain.toml"
    plain.write_text(_PARAMS)
    named = tmp_path / "named.toml"
    named.write_text('structure = "paper_blade"\n' + _PARAMS)
    a, b = load_design(plain), load_design(named)
    assert a.structure == b.structure == "paper_blade" and a.parameters == b.parameters
    np.testing.assert_array_equal(b.to_structure().mass, paper_blade(b.parameters).mass)


@pytest.mark.parametrize("value", ['"impact_oscillator"', '"blade9"', "3"])
def test_design_file_with_unknown_structure_is_refused(tmp_path, value):
    f = tmp_path / "d.toml"
    f.write_text(f"structure = {value}\n" + _PARAMS)
    # the structures a design file describes (flexible_blade and paper_blade today)
    with pytest.raises(ParameterError,
                       match=r"^structure = .* must be one of flexible_blade, paper_blade"):
        load_design(f)
    code, _out, err = run_cli(["linear", "--design", str(f)])
    assert code == 2 and err.count("\n") == 1 and "structure = " in err


# -- study specs ----------------------------------------------------------------------------
def test_paper_blade_structure_table_is_the_old_spec(tmp_path):
    old = {"analysis": "modes", "parameters": {"alpha": 0.84, "restitution": 0.5},
           "grid": {"mass_ratio": [0.012, 0.024], "sigma": [0.2, 0.3]}}
    new = {"analysis": "modes",
           "structure": {"builder": "paper_blade", "alpha": 0.84, "restitution": 0.5},
           "grid": {"mass_ratio": [0.012, 0.024], "sigma": [0.2, 0.3]}}
    half = {"analysis": "modes", "structure": {"builder": "paper_blade"},
            "parameters": {"alpha": 0.84, "restitution": 0.5},
            "grid": {"mass_ratio": [0.012, 0.024], "sigma": [0.2, 0.3]}}
    a, b, c = parse_spec(old), parse_spec(new), parse_spec(half)
    assert a.digest == b.digest == c.digest and b.structure is None and b.builder == "paper_blade"
    # a store of the old spec resumes with the new one (same digest): nothing recomputed
    run_study(a, tmp_path / "s.zarr")
    ds = run_study(b, tmp_path / "s.zarr")
    assert list(ds.data_vars) and "omega1" in ds and "structure" not in ds.attrs


def test_oscillator_peak_study_equals_direct_calls(tmp_path):
    sig = {"start": 0.6, "stop": 1.4, "num": 41}
    spec = parse_spec({"analysis": "peak_response", "structure": dict(OSC),
                       "grid": {"restitution": [0.5, 0.8]},
                       "sweep": {"sigma": sig, "force": [0.05, 0.2]}})
    ds = run_study(spec, tmp_path / "p.zarr")
    assert (ds["status"] == 0).all()
    for e in (0.5, 0.8):
        s = osc(restitution=e)
        want = peak_response(s, [0.05, 0.2], np.linspace(0.6, 1.4, 41))
        for k in ("x_max_periodic", "x_max_physical", "x_max_linear"):
            np.testing.assert_array_equal(ds[k].sel(restitution=e).values, want[k].values)
    assert ds["x_max_physical"].attrs["long_name"].startswith("peak |x|")
    assert ds["restitution"].attrs["long_name"] == "coefficient of restitution r"
    assert ds.attrs["structure"] == "impact_oscillator" and ds.attrs["structure_two_sided"]
    assert "mu" not in ds  # the paper's derived groups belong to the paper's blade


def test_orbit_and_modes_studies_label_by_coordinate(tmp_path):
    spec = parse_spec({"analysis": "symmetric_orbit", "structure": dict(OSC),
                       "grid": {"stop": [0.5, 1.0], "sigma": [0.8, 0.9]}})
    ds = run_study(spec, tmp_path / "o.zarr")
    s = osc(stop=0.5)
    rc = response_curve(s, [0.9])
    np.testing.assert_array_equal(ds["peak_x"].sel(stop=0.5, sigma=0.9).values,
                                  rc["peak"].values[0, :, 0])
    assert float(ds["a_cr"].sel(stop=0.5, sigma=0.9)) == float(rc["a_cr"][0])
    assert ds["Z_linear_x"].attrs["long_name"] == "non-impacting amplitude |x|"
    modes = run_study(parse_spec({"analysis": "modes",
                                  "structure": {"builder": "impact_oscillator"},
                                  "grid": {"zeta": [0.0, 0.1], "sigma": [0.5]}}),
                      tmp_path / "m.zarr")
    assert modes["omega"].dims == ("zeta", "sigma", "mode")
    np.testing.assert_allclose(modes["omega"].values, 1.0, rtol=1e-15)


def test_multi_absorber_modes_study(tmp_path):
    """A builder whose parameter is a list of tables ([[structure.absorbers]])."""
    absorbers = [{"mass_ratio": 0.012, "tuning": 2.95},
                 {"mass_ratio": 0.012, "tuning": 3.05, "alpha": 0.6, "gap": 0.8}]
    table = {"builder": "multi_absorber_blade", "absorbers": absorbers, "damping": 0.001}
    spec = parse_spec({"analysis": "modes", "structure": table,
                       "grid": {"delta": [0.5, 0.67], "sigma": [0.2, 0.3]}})
    ds = run_study(spec, tmp_path / "m.zarr")
    want = build_structure("multi_absorber_blade", {"absorbers": absorbers, "delta": 0.5,
                                                    "damping": 0.001}).modes([0.2, 0.3])[0]
    np.testing.assert_array_equal(ds["omega"].sel(delta=0.5).values, want)
    bad = {**table, "absorbers": [{"mass_ratio": -1.0}]}
    with pytest.raises(SpecError, match=r"^structure\.absorbers\[0\]\.mass_ratio = -1\.0"):
        parse_spec({"analysis": "modes", "structure": bad, "grid": {"sigma": [0.2]}})
    with pytest.raises(SpecError, match="exactly one"):  # two absorbers: two stops
        parse_spec({"analysis": "peak_response", "structure": table, "grid": {"delta": [0.5]},
                    "sweep": {"sigma": [0.3], "force": [0.01]}})


@pytest.mark.parametrize(("change", "words"), [
    ({"structure": {"builder": "blade9"}}, ["structure.builder", "blade9", "paper_blade"]),
    ({"structure": {"two_sided": True}}, ["structure.builder", "is missing"]),
    ({"structure": {**OSC, "stiff": 2}}, ["structure.stiff", "restitution, stop, zeta"]),
    ({"structure": {**OSC, "zeta": 1.0}}, ["structure.zeta", "[0, 1)"]),
    ({"grid": {"mass_ratio": [0.1]}}, ["grid.mass_ratio", "restitution, stop, zeta, sigma"]),
    ({"grid": {"restitution": [0.5, 1.5]}}, ["grid.restitution", "1.5", "[0, 1]"]),
    ({"grid": {"zeta": [0.1]}}, ["grid.zeta", "not also fixed in [structure]"]),
    ({"parameters": {"force": 0.1}}, ["parameters", "absent with [structure]"]),
    ({"analysis": "bifurcation"}, ["analysis", "bifurcation", "peak_response"]),
    ({"structure": {"builder": "impact_oscillator"}}, ["structure", "symmetric two-sided"]),
])
def test_bad_structure_specs_name_the_key(change, words):
    spec = {"analysis": "peak_response", "structure": dict(OSC),
            "grid": {"restitution": [0.5, 0.8]},
            "sweep": {"sigma": [0.8, 1.0], "force": [0.1]}}
    spec.update(change)
    if spec["analysis"] == "bifurcation":
        spec["sweep"] = {"sigma": [0.8, 1.0]}
    with pytest.raises(SpecError) as info:
        parse_spec(spec)
    msg = str(info.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, msg


def test_cli_study_bad_builder_exits_2(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('analysis = "modes"\n[structure]\nbuilder = "disk"\n[grid]\nsigma = [0.5]\n')
    code, _out, err = run_cli(["study", str(f), "--out", str(tmp_path / "s.zarr"),
                               "--workers", "1"])
    assert code == 2 and err.count("\n") == 1
    assert "structure.builder = 'disk'" in err and "impact_oscillator" in err


def test_cli_structures_lists_builders():
    code, out, _err = run_cli(["structures", "--json"])
    assert code == 0
    doc = {b["builder"]: b for b in json.loads(out)["builders"]}
    assert doc["paper_blade"]["coordinates"] == ["x [psi0]", "y [psi0]"]
    stop = next(q for q in doc["impact_oscillator"]["parameters"] if q["name"] == "stop")
    assert stop["allowed"] == "in [-1e+06, 1e+06]" and stop["gridded"]
    code, out, _err = run_cli(["structures", "impact_oscillator"])
    assert code == 0 and "two_sided" in out and "paper_blade" not in out


# -- peak response of any symmetric structure ------------------------------------------------
def test_oscillator_peak_against_closed_form():
    """1-DOF, stops ±b: the linear peak is max a|H(σ)|, H = 1/(1 − σ² + 2iζσ), where a|H| ≤ b;
    where impacts are required the constrained coordinate's peak is the stop itself."""
    zeta, b = 0.05, 0.8
    s = build_structure("impact_oscillator", {"two_sided": True, "zeta": zeta, "stop": b})
    sig = np.linspace(0.6, 1.4, 161)
    forces = np.array([0.02, 0.1, 0.2])
    ds = peak_response(s, forces, sig)
    h = np.abs(1.0 / (1.0 - sig**2 + 2j * zeta * sig))
    amp = forces[None, :] * h[:, None]
    lin = np.where(amp <= b, amp, -np.inf).max(axis=0)
    np.testing.assert_allclose(ds["x_max_linear"].values, lin, rtol=1e-12)
    np.testing.assert_allclose(ds["impact_fraction"].values, (amp > b).mean(axis=0),
                               rtol=0, atol=0)
    impacting = (amp > b).any(axis=0)
    assert impacting.tolist() == [False, True, True]
    np.testing.assert_allclose(ds["x_max_physical"].values[impacting], b, rtol=1e-12)
    assert np.isnan(ds["x_max_locked"].values).all()  # the only coordinate is the held one
    assert ds.attrs["coordinate"] == "x" and ds.attrs["constrained_coordinate"] == "x"
    # simulated sweeps (the event-driven motion, an independent route) give the same peaks
    sim = peak_response(s, forces, sig[60:100:4], "simulation", transient_periods=150,
                        record_periods=30)
    orb = peak_response(s, forces, sig[60:100:4])
    np.testing.assert_allclose(sim["x_max_simulated"].values, orb["x_max_physical"].values,
                               rtol=2e-3)


def test_three_dof_peak_against_response_curve_and_simulation():
    s = three_dof()
    sig = np.linspace(0.3, 0.55, 126)
    forces = np.array([0.01, 0.04])
    ds = peak_response(s, forces, sig)
    assert ds.attrs["coordinate_label"] == "theta [rad]"
    assert ds["x_max_physical"].attrs == {
        "long_name": "peak |theta|, stable and physical symmetric orbits only", "units": "rad"}
    # The envelope rebuilt from the public response curve and the linear amplitudes.
    rc = response_curve(s, sig, forces)
    pk = rc["peak"].sel(coordinate="theta").values  # (sigma, force, branch)
    ok = (rc["sign_ok"] == 1).values & (rc["stable"] == 1).values
    phys = np.where(ok & (rc["physical"] == 1).values, pk, -np.inf).max(axis=-1)
    z = np.abs(sl.complex_amplitudes(s, sig, amplitude=1.0))
    fits = z[:, 2:3] * forces[None, :] <= 0.3
    lin = np.where(fits, z[:, 0:1] * forces[None, :], -np.inf)
    env = np.maximum(phys, lin)
    np.testing.assert_array_equal(ds["x_max_physical"].values, env.max(axis=0))
    np.testing.assert_array_equal(ds["sigma_physical"].values, sig[env.argmax(axis=0)])
    # f = 0.04: the peak is a stable, physical impacting orbit above the linear response
    assert float(ds["x_max_physical"][1]) > float(ds["x_max_linear"][1])
    # ... and the simulated motion at that speed settles on it (sampling error < 0.12 %).
    s_pk = float(ds["sigma_physical"][1])
    sim = peak_response(s, [0.04], [s_pk], "simulation", transient_periods=200,
                        record_periods=40)
    assert float(sim["x_settled"].max()) == pytest.approx(float(ds["x_max_physical"][1]),
                                                          rel=2e-3)
    # The locked reference (psi held at 0, ζ = 0.1 % on the locked modes) resonates above
    # this range; over a range around it, its refined peak is the maximum of a dense scan.
    wide = peak_response(s, forces, np.linspace(0.5, 0.7, 41))
    at = float(wide["sigma_locked"][0])
    assert 0.51 < at < 0.69
    fine = np.linspace(at - 2e-3, at + 2e-3, 40_001)
    dense = np.abs(sl.locked_response(s, fine, zeta=1e-3, amplitude=1.0)[:, 0]).max()
    np.testing.assert_allclose(wide["x_max_locked"].values, forces * dense, rtol=1e-7)


def test_paper_blade_through_the_structure_route_matches_the_paper_route():
    """A paper blade that is not recognised as one (attrs dropped) takes the general route:
    the same numbers to rounding and the same labels."""
    p = Parameters(restitution=0.5, damping=(0.01, 0.01))
    sig = np.linspace(0.30, 0.40, 101)
    a = peak_response(p, [0.002, 0.01], sig)
    b = peak_response(paper_blade(p).replace(attrs={}), [0.002, 0.01], sig)
    for k in ("x_max_periodic", "x_max_physical", "x_max_locked"):
        np.testing.assert_allclose(b[k].values, a[k].values, rtol=1e-12)
        assert b[k].attrs["units"] == a[k].attrs["units"] == "1"
        assert b[k].attrs["comment"] == a[k].attrs["comment"]  # ψ₀
    for k in ("x_max_periodic", "x_max_physical"):
        assert b[k].attrs == a[k].attrs  # x by the blade's own name: the same labels
    assert b["x_max_locked"].attrs["long_name"] == "peak |x| with y held at 0 (ζ = 0.001)"
    np.testing.assert_array_equal(b["sigma_physical"].values, a["sigma_physical"].values)
    y = peak_response(paper_blade(p), [0.01], sig, coordinate="y")
    assert y.attrs["coordinate"] == "y" and np.isnan(y["x_max_locked"].values).all()


def test_peak_response_refuses_asymmetric_or_unknown_coordinate():
    with pytest.raises(ParameterError, match="stops.lower"):
        peak_response(build_structure("impact_oscillator"), [0.1], [0.9, 1.0])
    with pytest.raises(ParameterError, match="coordinate = 'phi'.*theta, q, psi"):
        peak_response(three_dof(), [0.1], [0.4], coordinate="phi")
    with pytest.raises(ParameterError, match="not a mix"):
        peak_response([Parameters(), three_dof()], [0.1], [0.4])


def test_peak_figure_labels_by_coordinate():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tunedimpact.figures.orbits import plot_structure_response
    from tunedimpact.figures.studies import plot_peak_response

    sig = np.linspace(0.33, 0.36, 21)
    ax = plot_peak_response(peak_response(three_dof(), [0.01, 0.02], sig))
    assert ax.get_ylabel() == "peak response max|theta| [rad]"
    assert ax.get_xlabel().startswith("forcing amplitude a")
    paper = plot_peak_response(peak_response(Parameters(), [0.002, 0.004], sig))
    assert paper.get_ylabel() == "peak blade response x_max [ψ₀]"
    s = three_dof().with_force(0.04)
    rc = response_curve(s, np.linspace(0.37, 0.44, 36))
    ax = plot_structure_response(s, rc, "q")
    assert ax.get_ylabel() == "peak |q| [–]"
    line = next(ln for ln in ax.lines if ln.get_gid() == "stable:0")
    drawn = np.asarray(line.get_ydata(), dtype=float)
    assert np.isfinite(drawn).any()  # the stable physical orbits of this range are drawn
    np.testing.assert_array_equal(drawn[np.isfinite(drawn)],
                                  rc["peak"].values[:, 0, 1][np.isfinite(drawn)])
    assert plot_structure_response(paper_blade(Parameters()), response_curve(
        paper_blade(Parameters()), sig)).get_ylabel() == "peak |x| [ψ₀]"
    with pytest.raises(ParameterError, match="coordinate = 'phi'"):
        plot_structure_response(s, rc, "phi")
    plt.close("all")
