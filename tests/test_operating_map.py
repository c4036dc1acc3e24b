"""Operating maps (tunedimpact.analysis.operating_map): the continued boundaries against the
closed forms and the one-parameter tools, the paper's Fig. 6 and Fig. 8 statements as
special cases, the brute-force map as a study against the continued one, basins, the public
hooks of tunedimpact.analysis.orbits, and ``tunedimpact map``."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _cli import run_cli

from tunedimpact.analysis import linear
from tunedimpact.analysis.operating_map import (
    ATTRACTORS,
    basin_fractions,
    compare_maps,
    operating_map,
    simulate_point,
    simulated_regions,
)
from tunedimpact.analysis.orbits import (
    batch_matching,
    locate_bifurcations,
    matching_conditions,
    orbit_checks,
    symmetric_batch,
    symmetric_orbit_arrays,
)
from tunedimpact.structures.parameters import ParameterError, Parameters

PAPER = Parameters()  # the paper's design: ñ = 3.007, e = 0.8, f = 0.005


@pytest.fixture(scope="module")
def paper_map():
    return operating_map(PAPER, grid=(24, 12))


def _curve(m, i, p2="force"):
    a, b = m["curve_sigma"].values[i], m[f"curve_{p2}"].values[i]
    ok = np.isfinite(a)
    return a[ok], b[ok]


@pytest.mark.parametrize("tuning", [2.993, 3.0, 3.007])
def test_grazing_boundary_is_the_fig6_threshold(tuning):
    # Fig. 6: the impact threshold f_cr(σ) of three tunings is the map's grazing
    # saddle-node curve, and "impacts required" is exactly f > f_cr on the grid.
    p = Parameters(tuning=tuning)
    m = operating_map(p, bounds=((0.30, 0.40), (0.001, 0.012)), grid=(30, 20),
                      kinds=("grazing_saddle_node",))
    graz = np.nonzero(m["curve_kind"].values == "grazing_saddle_node")[0]
    assert graz.size >= 1
    s, f = np.concatenate([_curve(m, i)[0] for i in graz]), \
        np.concatenate([_curve(m, i)[1] for i in graz])
    assert s.size >= 20
    assert np.max(np.abs(f / linear.critical_force(p, s) - 1.0)) < 1e-8
    fcr = linear.critical_force(p, m["sigma"].values)
    want = m["force"].values[None, :] > fcr[:, None]
    assert np.array_equal(m["impacts_required"].values.astype(bool), want)
    if tuning == 2.993:
        # "below approximately f = 0.004 the non-impacting response is feasible": the
        # threshold spans 0.0033 to 0.0051 over the speeds near resonance.
        assert 0.003 < f.min() < 0.004 < f.max() < 0.006


def test_impact_oscillator_grazing_curve_is_the_closed_form():
    # x'' + 2ζx' + x = A cos ωτ, stops at ±1: grazing where A/|1 − ω² + 2iζω| = 1.
    zeta = 0.05
    system = ("impact_oscillator", {"two_sided": True, "stop": 1.0, "zeta": zeta,
                                    "restitution": 0.7})
    m = operating_map(system, bounds=((0.8, 3.0), (0.05, 3.0)), grid=(20, 10),
                      kinds=("grazing_saddle_node",))
    graz = np.nonzero(m["curve_kind"].values == "grazing_saddle_node")[0]
    w = np.concatenate([_curve(m, i)[0] for i in graz])
    a = np.concatenate([_curve(m, i)[1] for i in graz])
    assert w.size >= 20
    assert np.max(np.abs(a / np.abs(1 - w**2 + 2j * zeta * w) - 1.0)) < 1e-8


def test_map_curves_pass_through_the_located_points(paper_map):
    m = paper_map
    kinds = set(m["curve_kind"].values.tolist())
    assert {"grazing_saddle_node", "grazing_loop", "symmetry_breaking", "fold"} <= kinds
    for i in range(m.sizes["curve"]):
        kind = str(m["curve_kind"].values[i])
        s, f = _curve(m, i)
        k = s.size // 3  # a point away from the seeds' levels
        recs = locate_bifurcations(PAPER.replace(force=float(f[k])),
                                   np.linspace(s[k] - 1e-3, s[k] + 1e-3, 201))
        near = [r["sigma"] for r in recs if r["kind"] == kind]
        assert near and min(abs(x - s[k]) for x in near) < 1e-10, (kind, s[k], f[k])
    # The two folds at f ≈ 0.002 join in a cusp, where the fold curve meets the grazing
    # saddle-node curve (the pair of orbits is annihilated with the linear response).
    c2 = set(m["codim2_kind"].values.tolist())
    assert "extremum_force" in c2 and any("grazing_saddle_node" in k for k in c2)


def test_fig8_statements_are_a_row_of_the_map():
    # Fig. 8/9 (f = 0.005, ñ = 3.007): a stable symmetric impacting orbit through
    # resonance, lost in a narrow chaotic window between the two near-resonance loop
    # grazings; every change of region along the row is at a located bifurcation.
    sig = np.linspace(0.33, 0.36, 601)
    m = operating_map(PAPER, bounds=((0.33, 0.36), (0.003, 0.007)), grid=(601, 3),
                      curves=False)
    assert float(m["force"][1]) == pytest.approx(0.005, abs=1e-15)
    row = m["region"].values[:, 1]
    recs = locate_bifurcations(PAPER, sig)
    loops = [r["sigma"] for r in recs if r["kind"] == "grazing_loop"]
    assert len(loops) == 2 and loops[1] - loops[0] < 0.002
    inside = (sig > loops[0]) & (sig < loops[1])
    assert np.all(row[inside] == 3)  # chaos / chatter window: no stable symmetric orbit
    assert row[np.searchsorted(sig, 0.340)] == 2 and row[np.searchsorted(sig, 0.3436)] == 2
    located = np.array([r["sigma"] for r in recs])
    h = sig[1] - sig[0]
    for i in np.nonzero(np.diff(row) != 0)[0]:
        assert np.min(np.abs(located - 0.5 * (sig[i] + sig[i + 1]))) <= h, sig[i]


def test_brute_force_study_agrees_with_the_continued_map(tmp_path):
    from tunedimpact.studies.study import parse_spec, run_study

    grid = {"sigma": {"start": 0.32, "stop": 0.38, "num": 7},
            "force": {"start": 0.002, "stop": 0.010, "num": 5}}
    spec = parse_spec({"analysis": "operating_point", "parameters": {
        "mass_ratio": 0.024, "alpha": 0.84, "delta": 0.67, "tuning": 3.007, "order": 3,
        "restitution": 0.8}, "grid": grid,
        "options": {"transient_impacts": 300, "record_impacts": 60}})
    sim = run_study(spec, tmp_path / "map.zarr")
    assert int(sim["status"].sum()) == 0
    cont = operating_map(PAPER, bounds=((0.32, 0.38), (0.002, 0.010)), grid=(7, 5),
                         curves=False)
    cmp = compare_maps(cont, sim)
    code = cmp["agreement"].values
    # Agreement everywhere but next to a curve, and where not, a reason is given.
    assert cmp.attrs["agreement_fraction"] >= 0.9
    assert not np.any(code == 4), cmp["agreement"]
    assert np.array_equal(sim["region"].values.astype(np.int8),
                          simulated_regions(sim["attractor"].values))
    # The stored study resumes without recomputing anything.
    again = run_study(spec, tmp_path / "map.zarr")
    assert again["attractor"].equals(sim["attractor"])


def test_attractors_from_the_starts():
    # Below the threshold on the coexistence band the non-impacting start stays
    # non-impacting while the symmetric start keeps the stable symmetric orbit.
    p = PAPER.replace(force=0.003)
    out = simulate_point(p, 0.336, transient_impacts=300, record_impacts=60)
    assert ATTRACTORS[int(out["attractor"][0])] == "non_impacting"
    assert ATTRACTORS[int(out["attractor"][1])] == "symmetric"
    assert simulated_regions(out["attractor"][None, :])[0] == 1  # coexistence
    with pytest.raises(ParameterError):
        simulated_regions(np.zeros((2, 2)))


def test_basins_study(tmp_path):
    from tunedimpact.studies.study import parse_spec, run_study

    spec = parse_spec({"analysis": "basins", "parameters": {"force": 0.003},
                       "grid": {"sigma": [0.336]},
                       "sweep": {"y0": [-0.5, 0.0, 0.5], "ydot0": [-0.05, 0.05]},
                       "options": {"transient_impacts": 200, "record_impacts": 40}})
    ds = run_study(spec, tmp_path / "basins.zarr")
    fr = basin_fractions(ds)
    assert fr.sizes["attractor"] == len(ATTRACTORS)
    assert np.allclose(fr.sum("attractor").values, 1.0)


def test_public_hooks_reproduce_the_closed_form():
    # orbit_checks on the roots of symmetric_orbit_arrays gives its numbers bit for bit;
    # matching_conditions is batch_matching of symmetric_batch, without the rest.
    sig = np.linspace(0.33, 0.35, 7)
    ref = symmetric_orbit_arrays(PAPER, sig, [0.005])
    b = symmetric_batch(PAPER, sig)
    for br in range(2):
        ok = np.isfinite(ref["v"][:, 0, br])
        sub = symmetric_batch(PAPER, sig[ok])
        got = orbit_checks(sub, 0.005, ref["state0"][ok, 0, br], ref["v"][ok, 0, br],
                           ref["phase"][ok, 0, br])
        for key in ("physical", "stable", "peak", "loop", "max_multiplier"):
            assert np.array_equal(got[key], ref[key][ok, 0, br], equal_nan=True), key
    h, r = matching_conditions(PAPER, sig)
    h2, r2 = batch_matching(b)
    assert np.array_equal(h, h2) and np.array_equal(r, r2)
    xi = np.concatenate([ref["state0"][:, 0, 0, [0, 2]], ref["v"][:, 0, 0, None],
                         0.005 * np.cos(ref["phase"][:, 0, 0, None]),
                         0.005 * np.sin(ref["phase"][:, 0, 0, None])], axis=1)
    ok = np.isfinite(xi).all(axis=1)
    assert np.max(np.abs(np.einsum("kij,kj->ki", h[ok], xi[ok]) - r[ok])) < 1e-12


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"parameters": ("force", "sigma")}, "parameters[0]"),
    ({"parameters": ("sigma", "speed")}, "parameters[1]"),
    ({"bounds": ((0.4, 0.3), (0.001, 0.01))}, "bounds[0]"),
    ({"grid": (1, 10)}, "grid"),
])
def test_bad_input_is_one_line(kwargs, field):
    with pytest.raises(ParameterError) as err:
        operating_map(PAPER, **{"curves": False, **kwargs})
    assert err.value.field == field
    assert "\n" not in str(err.value)


def test_cli_map_json_plot_and_errors(tmp_path):
    design = tmp_path / "design.toml"
    design.write_text("[parameters]\nmass_ratio = 0.024\nalpha = 0.84\ndelta = 0.67\n"
                      "tuning = 3.007\norder = 3\nrestitution = 0.8\nforce = 0.005\n")
    code, out, err = run_cli(["map", str(design), "--points", "12", "--second-points", "6",
                              "--no-curves", "--json", "--out", str(tmp_path / "m.nc"),
                              "--plot", str(tmp_path / "m.png")])
    assert code == 0, err
    doc = json.loads(out)
    assert doc["command"] == "map" and doc["parameters"] == ["sigma", "force"]
    assert abs(sum(doc["region_fractions"].values()) - 1.0) < 1e-12
    assert doc["files"] == [str(tmp_path / "m.nc"), str(tmp_path / "m.png")]
    for args, word in ((["--points", "1"], "--points"), (["--second", "speed"], "--second"),
                       (["--sigma-min", "0.5", "--sigma-max", "0.4"], "--sigma-min"),
                       ([str(tmp_path / "missing.toml")], "missing.toml")):
        code, out, err = run_cli(["map", *args, "--no-curves"])
        assert code == 2 and err.count("\n") == 1 and word in err, (args, err)


def test_neimark_sacker_curve_keeps_a_pair_on_the_unit_circle():
    # The torus test det(K ⊙ K − I) as a defining condition: at f = 0.005 an already
    # unstable symmetric orbit has a complex pair of multipliers leaving the unit circle
    # near σ = 0.3578; along its curve in (σ, f) the pair stays on the circle.
    from tunedimpact.analysis.continuation import continue_bifurcation

    cv = continue_bifurcation(PAPER, "neimark_sacker", ("sigma", "force"), (0.355, 0.005),
                              ((0.34, 0.40), (0.003, 0.008)), max_points=40)
    assert cv.sizes["point"] >= 5 and float(cv["residual"].max()) < 1e-12
    mu = cv["multiplier_real"].values + 1j * cv["multiplier_imag"].values
    on = np.abs(np.abs(mu) - 1.0) < 1e-9
    assert np.all(on.sum(axis=1) == 2)
    pair = mu[on].reshape(-1, 2)
    assert np.all(np.abs(pair[:, 0].imag) > 1e-3)  # complex, not a real reciprocal pair
