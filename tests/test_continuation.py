"""Pseudo-arclength continuation of symmetric orbits and two-parameter bifurcation curves
(tunedimpact.analysis.continuation), checked against the one-parameter tools of
tunedimpact.analysis.orbits and the closed-form impact threshold."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _cli import run_cli

from tunedimpact.analysis import linear
from tunedimpact.analysis.continuation import (
    continuation_parameters,
    continue_bifurcation,
    continue_orbits,
)
from tunedimpact.analysis.orbits import locate_bifurcations, response_curve
from tunedimpact.structures.parameters import ParameterError, Parameters

P2 = Parameters(force=0.002)  # has folds near resonance (docs/theory.md, item 9)


@pytest.fixture(scope="module")
def branch_f002():
    return continue_orbits(P2, "sigma", 0.30, (0.30, 0.40))


def _events_match(ds, recs, name="sigma", tol=1e-10):
    """Every record of locate_bifurcations has an event of its kind within tol."""
    kinds = ds["event_kind"].values
    vals = ds[f"event_{name}"].values
    for r in recs:
        same = vals[kinds == r["kind"]]
        assert same.size, f"no {r['kind']} event on the branch"
        assert np.min(np.abs(same - r["sigma"])) < tol, (r["kind"], r["sigma"], same)


def test_branch_equals_response_curve_through_the_fold(branch_f002):
    ds = branch_f002
    # The branch turns at the fold and comes back on the other root (tangent sign change).
    assert np.any(np.diff(np.sign(ds["tangent_parameter"].values)) != 0)
    assert ds.attrs["stop_reason"] == "reached sigma = 0.3"
    assert float(ds["residual"].max()) < 1e-12
    rc = response_curve(P2, ds["sigma"].values)
    root = np.argmin(np.abs(rc["x0"].values - ds["x0"].values[:, None]), axis=1)
    take = lambda key: rc[key].values[np.arange(root.size), root]
    for key in ("x0", "xdot0", "ydot0", "ydot_minus", "peak_x", "peak_y", "max_multiplier"):
        assert np.max(np.abs(take(key) - ds[key].values)) < 1e-10, key
    dphase = np.angle(np.exp(1j * (take("phase") - ds["phase"].values)))
    assert np.max(np.abs(dphase)) < 1e-10
    for key in ("physical", "stable", "sign_ok"):
        assert np.array_equal(take(key), ds[key].values), key
    # Both roots are visited: the continuation crosses from branch 0 to branch 1.
    assert set(root.tolist()) == {0, 1}


def test_events_equal_locate_bifurcations(branch_f002):
    grid = np.linspace(0.30, 0.40, 2001)
    recs = [r for r in locate_bifurcations(P2, grid) if r["sigma"] <= 0.3428]
    assert {r["kind"] for r in recs} >= {"fold", "grazing_loop", "symmetry_breaking"}
    _events_match(branch_f002, recs)
    # The paper's set: SB, the two near-resonance loop grazings, SB, zero-velocity grazing.
    p = Parameters()
    ds = continue_orbits(p, "sigma", 0.30, (0.30, 0.40))
    recs = locate_bifurcations(p, grid)
    assert [r["kind"] for r in recs] == ["symmetry_breaking", "grazing_loop", "grazing_loop",
                                         "symmetry_breaking", "grazing_saddle_node"]
    _events_match(ds, recs)
    for i in range(ds.sizes["event"]):
        assert abs(float(ds["event_residual"].values[i])) < 1e-9


def test_continuation_in_force_and_restitution_meets_the_sigma_events():
    p = Parameters()
    ds = continue_orbits(p, "force", 0.005, (0.003, 0.02), sigma=0.34)
    graze = ds["event_force"].values[ds["event_kind"].values == "grazing_loop"]
    assert graze.size == 1
    # At that force, the σ-tools find the same loop grazing at σ = 0.34.
    recs = locate_bifurcations(p.replace(force=float(graze[0])),
                               np.linspace(0.335, 0.345, 201))
    near = [r["sigma"] for r in recs if r["kind"] == "grazing_loop"]
    assert min(abs(s - 0.34) for s in near) < 1e-10
    # e ends exactly on its physical bound (differences one-sided there).
    de = continue_orbits(p, "restitution", 0.8, (0.5, 1.0), sigma=0.34)
    assert de["restitution"].values[-1] == 1.0
    assert float(de["residual"].max()) < 1e-12


def test_structure_builder_gives_the_paper_branch():
    ds = continue_orbits(("paper_blade", {}), "sigma", 0.335, (0.335, 0.35))
    recs = locate_bifurcations(Parameters(), np.linspace(0.335, 0.35, 601))
    _events_match(ds, recs)
    assert "restitution" in continuation_parameters(("paper_blade", {}))


def test_grazing_curve_is_the_impact_threshold():
    p = Parameters()
    cv = continue_bifurcation(p, "grazing_saddle_node", ("sigma", "force"), (0.36, 0.005),
                              ((0.30, 0.45), (0.002, 0.012)), max_points=200,
                              max_step=0.01)
    assert cv.sizes["point"] >= 20
    fcr = linear.critical_force(p, cv["sigma"].values)
    assert np.max(np.abs(cv["force"].values / fcr - 1.0)) < 1e-8
    assert float(cv["residual"].max()) < 1e-12


def test_damped_branch_and_threshold():
    # Modal damping 1 %: the events equal the grid tool's, the grazing curve the damped f_cr.
    p = Parameters(damping=(0.01, 0.01))
    ds = continue_orbits(p, "sigma", 0.30, (0.30, 0.40))
    _events_match(ds, locate_bifurcations(p, np.linspace(0.30, 0.40, 2001)))
    cv = continue_bifurcation(p, "grazing_saddle_node", ("sigma", "force"), (0.36, 0.005),
                              ((0.33, 0.40), (0.003, 0.008)), max_step=0.01)
    fcr = linear.critical_force(p, cv["sigma"].values)
    assert np.max(np.abs(cv["force"].values / fcr - 1.0)) < 1e-8


def test_fold_curve_passes_through_located_folds():
    cv = continue_bifurcation(P2, "fold", ("sigma", "force"), (0.30, 0.002),
                              ((0.30, 0.40), (0.001, 0.0045)), max_points=400)
    n = cv.sizes["point"]
    assert n > 10 and float(cv["residual"].max()) < 1e-12
    for i in (n // 4, n // 2, 3 * n // 4):
        s, f = float(cv["sigma"][i]), float(cv["force"][i])
        recs = locate_bifurcations(P2.replace(force=f), np.linspace(s - 1e-3, s + 1e-3, 201))
        folds = [r["sigma"] for r in recs if r["kind"] == "fold"]
        assert folds and min(abs(x - s) for x in folds) < 1e-10, (s, f, folds)
    # The two folds at f = 0.002 join where the curve turns in f (a cusp), and the curve
    # crosses the loop-grazing curve there too.
    kinds = set(cv["codim2_kind"].values.tolist())
    assert "extremum_force" in kinds and "fold+grazing_loop" in kinds


def test_grazing_loop_curve_in_sigma_tuning():
    p = Parameters()
    cv = continue_bifurcation(p, "grazing_loop", ("sigma", "tuning"), (0.335, 3.007),
                              ((0.33, 0.35), (3.0, 3.02)), max_points=40)
    assert cv.sizes["point"] >= 3
    i = cv.sizes["point"] // 2
    s, nt = float(cv["sigma"][i]), float(cv["tuning"][i])
    recs = locate_bifurcations(p.replace(tuning=nt), np.linspace(s - 1e-3, s + 1e-3, 201))
    near = [r["sigma"] for r in recs if r["kind"] == "grazing_loop"]
    assert min(abs(x - s) for x in near) < 1e-10


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"parameter": "speed"}, "parameter"),
    ({"parameter": "restitution", "start": 0.8, "bounds": (0.5, 1.0)}, "sigma"),
    ({"start": 0.5}, "start"),
    ({"bounds": (0.4, 0.3)}, "bounds"),
    ({"branch": 2}, "branch"),
    ({"max_points": 1}, "max_points"),
    ({"events": ["chaos"]}, "events"),
])
def test_bad_input_is_one_line(kwargs, field):
    with pytest.raises(ParameterError) as err:
        continue_orbits(Parameters(), **kwargs)
    assert err.value.field == field
    assert "\n" not in str(err.value) and "must be" in str(err.value)


def test_bad_curve_input_is_one_line():
    with pytest.raises(ParameterError, match="kind = 'chaos'"):
        continue_bifurcation(Parameters(), "chaos", ("sigma", "force"), (0.3, 0.005),
                             ((0.3, 0.4), (0.001, 0.01)))
    with pytest.raises(ParameterError, match="must be one of sigma, force"):
        continue_orbits(("paper_blade", {}), "nothing", 0.3, (0.3, 0.4), sigma=0.3)


def test_cli_json_and_errors(tmp_path):
    code, out, err = run_cli(["continue", "--force", "0.002", "--start", "0.335", "--min",
                              "0.335", "--max", "0.345", "--json",
                              "--out", str(tmp_path / "b.nc"), "--plot", str(tmp_path / "b.png")])
    assert code == 0, err
    doc = json.loads(out)
    assert doc["command"] == "continue" and doc["parameter"] == "sigma"
    kinds = [e["kind"] for e in doc["events"]]
    assert "fold" in kinds and "grazing_loop" in kinds
    assert doc["files"] == [str(tmp_path / "b.nc"), str(tmp_path / "b.png")]
    import xarray as xr

    with xr.open_dataset(tmp_path / "b.nc") as back:
        assert back["sigma"].attrs["units"] == "1" and "long_name" in back["x0"].attrs
        assert back.sizes["event"] == len(doc["events"])
    code, out, err = run_cli(["continue", "--curve", "grazing_saddle_node", "--start", "0.36",
                              "--min", "0.3", "--max", "0.45", "--second-min", "0.004",
                              "--second-max", "0.006", "--json"])
    assert code == 0, err
    doc = json.loads(out)
    assert doc["kind"] == "grazing_saddle_node" and doc["points"] >= 3
    for args, word in ((["--restitution", "2"], "restitution"),
                       (["--parameter", "restitution", "--start", "0.8", "--min", "0.5",
                         "--max", "1"], "--sigma"),
                       (["--start", "0.5"], "--start"),
                       (["--curve", "chaos"], "--curve"),
                       (["--structure", "paper_blade", "--set", "foo=1"], "foo")):
        code, out, err = run_cli(["continue", *args])
        assert code == 2 and err.count("\n") == 1 and word in err, (args, err)


def test_impact_oscillator_grazing_curve_is_the_closed_form():
    # x'' + 2ζx' + x = A cos ωτ with stops at ±1: the zero-velocity grazing curve is where
    # the non-impacting amplitude A/|1 − ω² + 2iζω| reaches 1, through the resonance.
    zeta = 0.05
    system = ("impact_oscillator", {"two_sided": True, "stop": 1.0, "zeta": zeta,
                                    "restitution": 0.7})
    cv = continue_bifurcation(system, "grazing_saddle_node", ("sigma", "force"), (1.4, 1.5),
                              ((0.8, 3.0), (0.05, 3.0)), branch=1, max_step=0.02,
                              direction=-1)
    w, a = cv["sigma"].values, cv["force"].values
    assert cv.sizes["point"] >= 20 and w.min() == 0.8
    assert np.max(np.abs(a / np.abs(1 - w**2 + 2j * zeta * w) - 1.0)) < 1e-8
    # The curve's lowest force is the resonance peak, ω = √(1 − 2ζ²), A = 2ζ√(1 − ζ²).
    ext = cv["codim2_kind"].values == "extremum_force"
    assert ext.sum() == 1
    assert abs(float(cv["codim2_sigma"].values[ext][0]) - np.sqrt(1 - 2 * zeta**2)) < 1e-10
    assert abs(float(cv["codim2_force"].values[ext][0])
               - 2 * zeta * np.sqrt(1 - zeta**2)) < 1e-10


def test_symmetry_breaking_curve_in_sigma_restitution():
    p = Parameters()
    cv = continue_bifurcation(p, "symmetry_breaking", ("sigma", "restitution"), (0.30, 0.8),
                              ((0.30, 0.34), (0.7, 0.9)), max_points=30)
    assert cv.sizes["point"] >= 3 and float(cv["residual"].max()) < 1e-12
    i = cv.sizes["point"] // 2
    s, e = float(cv["sigma"][i]), float(cv["restitution"][i])
    recs = locate_bifurcations(p.replace(restitution=e), np.linspace(s - 1e-3, s + 1e-3, 201))
    near = [r["sigma"] for r in recs if r["kind"] == "symmetry_breaking"]
    assert min(abs(x - s) for x in near) < 1e-10


def test_general_orbit_continuation_finds_the_symmetric_events_and_the_asymmetric_loop():
    from tunedimpact.analysis.continuation import continue_periodic_orbit
    from tunedimpact.analysis.orbits import bifurcating_orbit, symmetric_orbits

    # The symmetric orbit continued as a general two-impact orbit: its symmetry breakings
    # are branch points (a multiplier through +1), the fold and grazings the same.
    gen = continue_periodic_orbit(P2, symmetric_orbits(P2, 0.334)[0], (0.334, 0.345))
    sym = continue_orbits(P2, "sigma", 0.334, (0.334, 0.345))
    rename = {"branch_point": "symmetry_breaking", "grazing": "grazing_loop"}
    got = sorted((rename.get(k, k), v) for k, v in zip(gen["event_kind"].values,
                                                      gen["event_sigma"].values, strict=True))
    want = sorted(zip(sym["event_kind"].values, sym["event_sigma"].values, strict=True))
    assert [k for k, _ in got] == [k for k, _ in want]
    assert max(abs(a[1] - b[1]) for a, b in zip(got, want, strict=True)) < 1e-10
    assert float(gen["residual"].max()) < 1e-12
    # The asymmetric pair born at the first symmetry breaking is a closed curve with its
    # fold (the two mirror images turn at the same σ).
    s_sb = float(sym["event_sigma"].values[sym["event_kind"].values == "symmetry_breaking"][0])
    seed = bifurcating_orbit(P2, symmetric_orbits(P2, s_sb)[0], amplitude=1e-2)
    loop = continue_periodic_orbit(P2, seed, (0.30, 0.40))
    assert loop.attrs["stop_reason"].startswith("closed curve")
    folds = loop["event_sigma"].values[loop["event_kind"].values == "fold"]
    assert folds.size == 2 and abs(folds[0] - folds[1]) < 1e-10
