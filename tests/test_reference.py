"""Today's numbers are kept: the current code against the reference files of tests/reference.

The files were written by ``tests/reference/make_reference.py`` from a pristine checkout of
the commit stored in each file (``provenance``), before the structure refactor of issue 10.
Everything is compared to 1e-12 (relative, absolute below 1), the 1,000-impact sequences too
(the k-constraint engine of issue 11 reproduces them bit for bit). A reference that changes because of a deliberate fix must be regenerated with that
script and the change stated in the commit, never loosened here.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

REF = Path(__file__).parent / "reference"
# The generator is a script, not a package module: load it by path so its functions
# recompute the references with the code under test.
_spec = importlib.util.spec_from_file_location("make_reference", REF / "make_reference.py")
ref = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ref)


def _load(name: str) -> dict[str, np.ndarray]:
    with np.load(REF / f"{name}.npz") as data:
        return {k: data[k] for k in data.files}


def assert_close(name: str, got, want, tol: float = 1e-12) -> float:
    """|got − want| ≤ tol·max(|want|, 1) elementwise (NaN and ±inf must match exactly)."""
    got = np.asarray(got)
    want = np.asarray(want)
    assert got.shape == want.shape, f"{name}: shape {got.shape} != {want.shape}"
    if want.dtype.kind in "USb" or want.dtype.kind in "iu":
        np.testing.assert_array_equal(got, want, err_msg=name)
        return 0.0
    g = got.astype(complex).ravel()
    w = want.astype(complex).ravel()
    for part in (np.real, np.imag):
        gp, wp = part(g), part(w)
        special = ~np.isfinite(wp)
        np.testing.assert_array_equal(gp[special], wp[special], err_msg=f"{name}: NaN/inf")
        assert np.all(np.isfinite(gp[~special])), f"{name}: non-finite where the reference is not"
    fin = np.isfinite(w)
    err = np.abs(g[fin] - w[fin]) / np.maximum(np.abs(w[fin]), 1.0)
    worst = float(err.max()) if err.size else 0.0
    assert worst <= tol, f"{name}: max relative error {worst:.3g} > {tol:g}"
    return worst


def test_reference_files_are_small_and_documented():
    files = sorted(REF.glob("*.npz"))
    assert {f.stem for f in files} == set(ref.MAKERS)
    assert sum(f.stat().st_size for f in files) < 2 * 1024**2
    for f in files:
        prov = json.loads(str(_load(f.stem)["provenance"]))
        assert len(prov["commit"]) == 40 and prov["dirty"] == "False", f.name


def test_linear_reference():
    want = _load("linear")
    got = ref.linear_reference()
    for key in ("omega1", "omega2", "omega11", "omega22", "r1", "r2", "X", "Y", "f_cr",
                "X_locked", "damped_X", "damped_Y", "damped_X_locked", "resonance_sigma",
                "no_resonance_band"):
        assert_close(key, got[key], want[key])


def test_damped_critical_force_reference():
    """f_cr with damping as computed today (1/|Y_damped|); kept apart from the raw damped
    amplitudes above so that a deliberate change of its definition shows up here alone."""
    want = _load("linear")
    got = ref.linear_reference()
    np.testing.assert_allclose(1.0 / np.abs(want["damped_Y"]), want["fcr_damped_today"],
                               rtol=1e-15)
    assert_close("fcr_damped_today", got["fcr_damped_today"], want["fcr_damped_today"])


def test_fig8_reference():
    want = _load("fig8")
    got = ref.fig8_reference()
    for key, w in want.items():
        if key != "provenance":
            assert_close(key, got[key], w)


def test_impact_sequences_reference():
    want = _load("impacts")
    got = ref.impacts_reference()
    for key, w in want.items():
        if key != "provenance":
            assert_close(key, got[key], w, tol=1e-12)


def test_fig11_panel_reference():
    want = _load("fig11a")
    got = ref.fig11_reference()
    for key, w in want.items():
        if key != "provenance":
            assert_close(key, got[key], w)


@pytest.mark.parametrize("bad", [1.0 + 1e-11, np.nan])
def test_comparison_catches_a_difference(bad):
    with pytest.raises(AssertionError):
        assert_close("x", np.array([bad, 2.0]), np.array([1.0, 2.0]))


def test_structure_path_reproduces_the_references():
    """The same numbers through the structure type: the paper's blade built by
    ``structures.paper_blade`` and analysed by ``structural_linear`` / simulated via
    ``Structure.at`` (the forced response is compared in tests/test_structures.py, with the
    conditioning of the matrix form near the resonance)."""
    from tunedimpact import structural_linear as sl
    from tunedimpact.engine.simulate import simulate
    from tunedimpact.figures.orbits import FIG8
    from tunedimpact.reproduce import PAPER
    from tunedimpact.structures import paper_blade, paper_blade_tuning

    want = _load("linear")
    s = paper_blade(PAPER)
    sig = want["sigma"]
    w = sl.natural_frequencies(s, sig)
    assert_close("omega1", w[:, 0], want["omega1"])
    assert_close("omega2", w[:, 1], want["omega2"])
    _, shapes = sl.mode_shapes(s, sig)
    assert_close("r1", shapes[:, 0, 0], want["r1"])
    assert_close("r2", shapes[:, 0, 1], want["r2"])
    lf, lc = sl.locked_frequencies(s, sig)
    assert_close("omega11", lf[:, 0], want["omega11"])
    assert_close("omega22", lc[:, 0], want["omega22"])
    assert_close("f_cr", sl.critical_force(s, sig, damped=False)[:, 0], want["f_cr"])
    assert_close("X_locked", sl.locked_response(s, sig, zeta=0.001)[:, 0], want["X_locked"])
    res = np.full(want["resonance_sigma"].shape, np.nan)
    for i, t in enumerate(want["resonance_tunings"]):
        for j, n in enumerate(want["resonance_orders"]):
            r = sl.resonance_speeds(paper_blade(PAPER.replace(tuning=float(t))), order=float(n))
            if r.size:
                res[i, j] = r[0]
    assert_close("resonance_sigma", res, want["resonance_sigma"])
    band = np.array(sl.no_resonance_band(paper_blade_tuning(PAPER.replace(tuning=3.0))))
    assert_close("no_resonance_band", band, want["no_resonance_band"])
    imp = _load("impacts")
    for name, sg in ref.IMPACT_CASES:
        run = simulate(paper_blade(FIG8).at(sg), None, np.zeros(4), max_impacts=ref.N_IMPACTS)
        assert_close(f"{name}_time", run.impact_time, imp[f"{name}_time"], tol=1e-12)
        assert_close(f"{name}_velocity_after", run.impact_velocity_after,
                     imp[f"{name}_velocity_after"], tol=1e-12)
