"""Several absorbers on one blade (issue 11, item 6): the simulated peak response and its
study analysis.

* Two identical absorbers of μ/2 started alike keep equal motions (their impacts are
  simultaneous), so the blade moves exactly as with one absorber of μ: trajectories and the
  simulated peak response agree to 1e-9, under either impact law.
* The study analysis ``peak_response`` runs from a ``[structure] builder =
  "multi_absorber_blade"`` spec with ``method = "simulation"``; for m = 1 it equals the
  paper's own peak-response study (1e-12).
* Bad specs are refused with one line naming the key.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from _cli import run_cli

from tunedimpact.analysis.sweeps import peak_grid, peak_response
from tunedimpact.engine.simulate import simulate
from tunedimpact.structures import Absorber, multi_absorber_blade
from tunedimpact.structures.parameters import ParameterError
from tunedimpact.studies.study import SpecError, parse_spec, run_study

MU, NT, SIGMA = 0.024, 3.007, 0.336


def blades(law: str, force: float = 0.01):
    """One absorber of μ and two identical ones of μ/2 (ζ = 0.1 % on every mode)."""
    kw = dict(delta=0.67, order=3, damping=1e-3, impact_law=law, force=force)
    return (multi_absorber_blade([Absorber(MU, NT)], **kw),
            multi_absorber_blade([Absorber(MU / 2, NT)] * 2, **kw))


@pytest.mark.parametrize("law", ["paper", "pivot"])
def test_identical_pair_is_one_absorber_of_twice_the_mass(law):
    one, two = blades(law)
    period = 2 * math.pi / (3 * SIGMA)
    # Any start with y₁ = y₂ (here off the attractor: impacts from the first periods on).
    s1 = np.array([0.4, 0.7, 0.0, 0.3])
    s2 = np.array([0.4, 0.7, 0.7, 0.0, 0.3, 0.3])
    r1 = simulate(one.at(SIGMA), None, s1, t_end=300 * period, max_impacts=10**6)
    r2 = simulate(two.at(SIGMA), None, s2, t_end=300 * period, max_impacts=10**6)
    assert r1.n_impacts > 300 and r2.n_impacts == 2 * r1.n_impacts
    # Each impact of the single absorber is a simultaneous pair: one row per constraint.
    np.testing.assert_allclose(r2.impact_time[::2], r1.impact_time, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(r2.impact_time[::2], r2.impact_time[1::2])
    assert set(r2.impact_constraint[::2]) | set(r2.impact_constraint[1::2]) == {0, 1}
    ts = np.linspace(0.0, 300 * period, 6001)
    z1, z2 = r1.trajectory(ts), r2.trajectory(ts)
    np.testing.assert_allclose(z2[:, 0], z1[:, 0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(z2[:, 1], z1[:, 1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(z2[:, 2], z2[:, 1], rtol=0, atol=1e-9)
    # The swept peak response: the sweeps start on the (equal) linear state or at rest.
    # Speeds where the motion is not sensitive to its start: in a chaotic transient (from
    # rest at σ = 0.30-0.32) the two systems' different roundings grow to 1e-3 within ~80
    # periods, while y₁ = y₂ still holds to 1e-14 (docs/theory.md).
    sig = np.array([0.336, 0.338])
    kw = dict(transient_periods=150, record_periods=50)
    a = peak_response(one, [0.01], sig, "simulation", **kw)
    b = peak_response(two, [0.01], sig, "simulation", **kw)
    np.testing.assert_allclose(b.x_settled.values, a.x_settled.values, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.x_max_locked.values, a.x_max_locked.values, rtol=1e-12)
    assert b.attrs["constrained_coordinate"] == "y1, y2"
    assert "y1, y2 held at 0" in b.x_max_locked.attrs["long_name"]


def _run(tmp_path, name, spec):
    return run_study(parse_spec(spec), tmp_path / f"{name}.zarr")


SWEEP = {"sigma": [0.335, 0.342, 0.35], "force": [0.002, 0.01]}
OPTIONS = {"method": "simulation", "transient_periods": 120, "record_periods": 40}


def test_multi_absorber_peak_study_m1_equals_paper_study(tmp_path):
    paper = _run(tmp_path, "paper", {
        "analysis": "peak_response", "parameters": {"zeta2": 0.001},
        "grid": {"zeta1": [0.001]}, "sweep": SWEEP, "options": OPTIONS})
    multi = _run(tmp_path, "multi", {
        "analysis": "peak_response",
        "structure": {"builder": "multi_absorber_blade", "impact_law": "paper",
                      "absorbers": [{"mass_ratio": MU, "tuning": NT}]},
        "grid": {"damping": [0.001]}, "sweep": SWEEP, "options": OPTIONS})
    assert (paper["status"] == 0).all() and (multi["status"] == 0).all()
    for k in ("x_max_simulated", "x_max_locked", "peak_change", "grid_change",
              "x_max_recommended", "reading_status"):
        a, b = paper[k].values.ravel(), multi[k].values.ravel()
        np.testing.assert_allclose(b, a, rtol=1e-12, atol=0, equal_nan=True, err_msg=k)
    assert np.all(multi["x_max_simulated"].values > 0)
    assert multi["x_max_simulated"].attrs["long_name"].startswith("simulated peak |x|")
    assert multi.attrs["structure"] == "multi_absorber_blade"


def test_two_absorber_peak_study_from_spec(tmp_path):
    """Two absorbers tuned apart: the study stores what the direct call gives."""
    absorbers = [{"mass_ratio": MU / 2, "tuning": 2.95}, {"mass_ratio": MU / 2, "tuning": 3.06}]
    ds = _run(tmp_path, "two", {
        "analysis": "peak_response",
        "structure": {"builder": "multi_absorber_blade", "absorbers": absorbers},
        "grid": {"damping": [0.001, 0.003]}, "sweep": SWEEP, "options": OPTIONS})
    assert (ds["status"] == 0).all()
    st = multi_absorber_blade([Absorber(**a) for a in absorbers], damping=0.003)
    want = peak_response(st, SWEEP["force"], SWEEP["sigma"], "simulation",
                         transient_periods=120, record_periods=40)
    np.testing.assert_array_equal(ds["x_max_simulated"].sel(damping=0.003).values,
                                  want.x_max_simulated.values)
    assert "y1, y2 held at 0" in ds["x_max_locked"].attrs["long_name"]


def test_example_spec_parses():
    from pathlib import Path

    from tunedimpact.studies.study import load_spec

    spec = load_spec(Path(__file__).resolve().parents[1] / "examples" / "two_absorbers_peak.toml")
    assert spec.analysis == "peak_response" and spec.builder == "multi_absorber_blade"
    assert spec.options["method"] == "simulation" and len(spec.structure["absorbers"]) == 2


def test_peak_grid_clusters_at_a_structures_resonances():
    """A structure's grid refines at the locked blade's resonance and at a coupled one."""
    st = multi_absorber_blade([Absorber(MU / 2, 2.95), Absorber(MU / 2, 3.06)], damping=1e-3)
    g = peak_grid(st, 0.3252, 0.3595)
    for sr in (0.342333, 0.354705):  # locked blade; coupled (resonance_speeds)
        near = g[np.abs(g - sr) < 0.01 * sr]
        assert near.size > 60 and np.diff(near).min() < 1e-4


@pytest.mark.parametrize(("change", "words"), [
    ({"options": {"method": "orbits"}}, ["options.method", "'orbits'", "simulation",
                                         "2 constrained coordinates"]),
    ({"options": {}}, ["options.method", "simulation"]),  # the default is orbits
    ({"structure": {"builder": "multi_absorber_blade"}},
     ["structure.absorbers", "is missing"]),
    ({"structure": {"builder": "multi_absorber_blade",
                    "absorbers": [{"mass_ratio": 0.012, "tuning": -3.0}]}},
     ["structure.absorbers[0].tuning", "-3.0"]),
    ({"structure": {"builder": "multi_absorber_blade",
                    "absorbers": [{"mass_ratio": 0.012, "mass": 1.0}]}},
     ["structure.absorbers[0]", "'mass'", "mass_ratio"]),
    ({"grid": {"force": [0.01]}}, ["grid.force", "output dimensions"]),
    ({"sweep": {"sigma": [0.34, 0.33], "force": [0.01]}}, ["sweep.sigma", "increasing"]),
])
def test_bad_multi_absorber_specs_one_line(change, words):
    spec = {"analysis": "peak_response",
            "structure": {"builder": "multi_absorber_blade",
                          "absorbers": [{"mass_ratio": 0.012, "tuning": 2.95},
                                        {"mass_ratio": 0.012, "tuning": 3.06}]},
            "grid": {"damping": [0.001]}, "sweep": dict(SWEEP), "options": dict(OPTIONS)}
    spec.update(change)
    with pytest.raises(SpecError) as info:
        parse_spec(spec)
    msg = str(info.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, msg


def test_peak_response_refuses_orbits_for_several_stops():
    _one, two = blades("pivot")
    with pytest.raises(ParameterError, match=r"^method = 'orbits' .*simulation") as info:
        peak_response(two, [0.01], [0.33, 0.34])
    assert "\n" not in str(info.value)


def test_cli_study_orbits_on_two_absorbers_exits_2(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('analysis = "peak_response"\n'
                 '[structure]\nbuilder = "multi_absorber_blade"\n'
                 '[[structure.absorbers]]\nmass_ratio = 0.012\ntuning = 2.95\n'
                 '[[structure.absorbers]]\nmass_ratio = 0.012\ntuning = 3.06\n'
                 '[grid]\ndamping = [0.001]\n'
                 '[sweep]\nsigma = [0.33, 0.34]\nforce = [0.01]\n')
    code, _out, err = run_cli(["study", str(f), "--out", str(tmp_path / "s.zarr"),
                               "--workers", "1"])
    assert code == 2 and err.count("\n") == 1
    assert "options.method = 'orbits'" in err and "simulation" in err
