"""``tunedimpact disk linear`` and ``disk mistuning``: the JSON numbers are the Python API's
(tunedimpact.analysis.cyclic) unchanged, bad input is one line with exit 2, --plot writes
an image."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _cli import run_cli

from tunedimpact.analysis import cyclic as cy
from tunedimpact.structures.bladed_disk import bladed_disk
from tunedimpact.structures.parameters import Parameters

TOL = 1e-12


def _json(args: list[str]) -> dict:
    code, out, err = run_cli([*args, "--json"])
    assert code == 0, err[-2000:]
    doc = json.loads(out)
    assert doc["command"] == f"disk {args[1]}" and doc["status"] == "ok"
    return doc


def test_disk_linear_json_equals_the_cyclic_analysis():
    p = Parameters(damping=(0.01, 0.02))
    n, kappa, speeds = 12, 0.05, [0.15, 0.3]
    doc = _json(["disk", "linear", "-N", str(n), "--coupling", str(kappa), "--zeta1", "0.01",
                 "--zeta2", "0.02", "--sigma-max", "2", *sum((["--speed", str(s)]
                                                             for s in speeds), [])])
    disk = bladed_disk(p, n, kappa)
    assert doc["n_blades"] == n and doc["coupling"] == kappa and doc["speeds"] == speeds
    assert doc["excited_harmonic"] == cy.excited_harmonic(3, n) == 3
    assert doc["sigma_range"] == [0.0, 2.0]
    res = cy.cyclic_resonance_speeds(disk, 0.0, 2.0)
    freq = cy.cyclic_frequencies(disk, np.array(speeds))
    assert [row["h"] for row in doc["harmonics"]] == list(range(n // 2 + 1))
    for row in doc["harmonics"]:
        h = row["h"]
        assert row["excited"] == (h == 3)
        want = res["resonance_sigma"].values[h]
        got = [r["sigma"] for r in row["resonances"]]
        np.testing.assert_allclose(got, want[np.isfinite(want)], rtol=TOL, atol=0)
        assert len(got) >= 1
        np.testing.assert_allclose(row["frequencies"], freq[:, h], rtol=TOL, atol=0)
    fcr = cy.cyclic_critical_force(disk, np.array(speeds))[:, 0]
    fcr_u = cy.cyclic_critical_force(disk, np.array(speeds), damped=False)[:, 0]
    np.testing.assert_allclose([r["f_cr"] for r in doc["critical_force"]], fcr, rtol=TOL)
    np.testing.assert_allclose([r["f_cr_undamped"] for r in doc["critical_force"]], fcr_u,
                               rtol=TOL)
    assert doc["files"] == []


def test_disk_mistuning_json_equals_the_monte_carlo():
    n, kappa, levels = 8, 0.05, [0.01, 0.04]
    doc = _json(["disk", "mistuning", "-N", str(n), "--coupling", str(kappa),
                 "--level", "0.01", "--level", "0.04", "--samples", "30", "--seed", "7",
                 "--absorbers", "locked", "--zeta", "0.01", "--sigma-min", "0.3",
                 "--sigma-max", "0.42", "--points", "121", "--field", "stiffness",
                 "--distribution", "uniform"])
    sig = np.linspace(0.3, 0.42, 121)
    ds = cy.mistuning_study(Parameters(), n, kappa, levels, sig, samples=30, seed=7,
                            locked=True, zeta=0.01, distribution="uniform")
    a = ds["amplification"].values
    assert doc["whitehead_bound"] == cy.whitehead_bound(n)
    assert doc["tuned_peak"] == pytest.approx(ds.attrs["tuned_peak"], rel=TOL)
    assert doc["sigma_range"] == [0.3, 0.42] and doc["points"] == 121
    assert [r["level"] for r in doc["levels"]] == levels
    for i, row in enumerate(doc["levels"]):
        np.testing.assert_allclose(row["amplification"], a[i], rtol=TOL, atol=0)
        for key, q in (("median", 50), ("p95", 95), ("p99", 99)):
            assert row[key] == pytest.approx(np.percentile(a[i], q), rel=TOL)
        assert row["max"] == pytest.approx(a[i].max(), rel=TOL)
        k = int(np.argmax(a[i]))
        assert row["worst"]["seed"] == 7 + k
        assert row["worst"]["blade"] == int(ds["blade"].values[i, k])
        assert row["worst"]["sigma"] == pytest.approx(ds["sigma_peak"].values[i, k], rel=TOL)
        # Locked absorbers: one coordinate per blade, Whitehead's bound holds.
        assert row["max"] <= doc["whitehead_bound"] and row["above_bound"] == 0
    assert doc["levels"][1]["median"] > doc["levels"][0]["median"] > 1.0


def test_disk_mistuning_free_absorbers_uses_the_free_model():
    doc = _json(["disk", "mistuning", "-N", "6", "--level", "0.03", "--samples", "5",
                 "--zeta1", "0.01", "--zeta2", "0.01", "--sigma-min", "0.12",
                 "--sigma-max", "0.45", "--points", "80"])
    ds = cy.mistuning_study(Parameters(damping=(0.01, 0.01)), 6, 0.05, [0.03],
                            np.linspace(0.12, 0.45, 80), samples=5)
    np.testing.assert_allclose(doc["levels"][0]["amplification"],
                               ds["amplification"].values[0], rtol=TOL, atol=0)
    assert doc["absorbers"] == "free"


@pytest.mark.parametrize(("args", "option"), [
    (["linear", "--blades", "0"], "--blades = 0"),
    (["linear", "--blades", "600"], "--blades = 600"),
    (["linear", "--coupling", "-0.1"], "--coupling = -0.1"),
    (["linear", "--coupling", "nan"], "--coupling = nan"),
    (["linear", "--order", "3/2"], "--order = 1.5"),
    (["linear", "--wave", "sideways"], "--wave = 'sideways'"),
    (["linear", "--sigma-min", "0.5", "--sigma-max", "0.2"], "--sigma-max = 0.2"),
    (["linear", "--diagram", "bode"], "--diagram = 'bode'"),
    (["mistuning", "--level", "1.5", "--zeta1", "0.01"], "--level = 1.5"),
    (["mistuning", "--samples", "0"], "--samples = 0"),
    (["mistuning", "--field", "colour"], "--field = 'colour'"),
    (["mistuning", "--distribution", "cauchy"], "--distribution = 'cauchy'"),
    (["mistuning", "--absorbers", "loose"], "--absorbers = 'loose'"),
    (["mistuning", "--absorbers", "locked", "--zeta", "1"], "--zeta = 1.0"),
    (["mistuning", "--seed", "-3"], "--seed = -3"),
    (["mistuning", "--points", "1"], "--points = 1"),
    (["mistuning"], "--zeta1/--zeta2 = 0"),
    (["mistuning", "--zeta1", "0.01", "--sigma-min", "0", "--sigma-max", "1"],
     "--sigma-min = 0.0"),
])
def test_bad_input_is_one_line_with_exit_2(args, option):
    code, out, err = run_cli(["disk", *args])
    lines = err.strip().splitlines()
    assert code == 2 and out == ""
    assert len(lines) == 1 and lines[0].startswith(f"error: {option}"), err
    assert "must be" in lines[0] and "Traceback" not in err


@pytest.mark.parametrize("diagram", ["campbell", "zzenf"])
def test_disk_linear_plot_writes_a_png(tmp_path, diagram):
    png = tmp_path / f"{diagram}.png"
    doc = _json(["disk", "linear", "-N", "8", "--speed", "0.3", "--plot", str(png),
                 "--diagram", diagram])
    assert doc["files"] == [str(png)]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_disk_mistuning_plot_and_table(tmp_path):
    png = tmp_path / "amp.png"
    code, out, err = run_cli(["disk", "mistuning", "-N", "6", "--level", "0", "--level",
                              "0.02", "--samples", "4", "--absorbers", "locked", "--zeta",
                              "0.01", "--points", "60", "--plot", str(png)])
    assert code == 0, err
    # the console wraps long lines (a long temporary path) at its width
    flat = out.replace("\n", "")
    assert "Amplification factor" in out and "Whitehead" in out and f"wrote {png}" in flat
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_disk_orbit_json_equals_the_travelling_wave_orbit(tmp_path):
    """`disk orbit --json` prints travelling_wave_orbit's numbers; --out writes its dataset."""
    import xarray as xr

    from tunedimpact.analysis.travelling_wave import travelling_wave_orbit

    nc = tmp_path / "wave.nc"
    doc = _json(["disk", "orbit", "-N", "12", "--coupling", "0.05", "--speed", "0.355",
                 "--out", str(nc)])
    o = travelling_wave_orbit(bladed_disk(Parameters(), 12, 0.05), 0.355)
    assert doc["files"] == [str(nc)] and doc["sigma"] == 0.355 and doc["n_blades"] == 12
    assert doc["interval"] == pytest.approx(o.interval, rel=TOL)
    assert doc["steps"] == o.symmetry.steps and doc["impacts"] == len(o.times)
    for key in ("peak_blade", "peak_absorber", "max_multiplier", "max_multiplier_wave",
                "max_multiplier_breaking"):
        assert doc[key] == pytest.approx(getattr(o, key), rel=TOL), key
    assert doc["multiplier"] == pytest.approx([o.multipliers[0].real, o.multipliers[0].imag],
                                              rel=TOL)
    assert (doc["physical"], doc["stable"]) == (o.physical, o.stable)
    kind = "wave-keeping" if o.symmetric_perturbation else "symmetry-breaking"
    assert doc["critical_mode"] == {"kind": kind, "nodal_diameter": o.critical_harmonic,
                                    "block": int(o.block[0])}
    with xr.open_dataset(nc) as ds:
        np.testing.assert_allclose(ds["multiplier_real"].values, o.multipliers.real,
                                   rtol=TOL, atol=1e-15)
        np.testing.assert_allclose(ds["time"].values, o.times, rtol=TOL)


def test_disk_orbit_scan_reports_the_stability_changes():
    """--scan gives stability_changes's curve and located speeds; the table names them."""
    from tunedimpact.analysis.travelling_wave import stability_changes

    doc = _json(["disk", "orbit", "-N", "5", "--scan", "0.362", "0.368", "--points", "4"])
    curve, events = stability_changes(bladed_disk(Parameters(), 5, 0.05),
                                      np.linspace(0.362, 0.368, 4))
    sc = doc["scan"]
    assert sc["axis"] == "sigma" and sc["points"] == 4 and doc["sigma"] is None
    np.testing.assert_allclose([r["max_multiplier"] for r in sc["curve"]],
                               curve["max_multiplier"].values, rtol=TOL)
    assert [r["stable"] for r in sc["curve"]] == curve["stable"].values.astype(bool).tolist()
    assert events and [(e["kind"], e["stable_below"]) for e in sc["events"]] == [
        (e["kind"], e["stable_below"]) for e in events]
    np.testing.assert_allclose([e["sigma"] for e in sc["events"]],
                               [e["sigma"] for e in events], rtol=TOL)
    code, out, err = run_cli(["disk", "orbit", "-N", "5", "--scan", "0.362", "0.368",
                              "--points", "4"])
    assert code == 0, err
    assert "Stability changes along σ" in out and f"{events[0]['sigma']:.10g}" in out


@pytest.mark.parametrize(("args", "option"), [
    # the example design file's disk is mistuned (2 % blade stiffness)
    (["--design", "examples/bladed_disk_design.toml", "-N", "5"], "--level = 0.02"),
    (["-N", "5", "--speed", "0.355", "--level", "0.01"], "--level = 0.01"),
    (["-N", "5", "--scan", "0.4", "0.3"], "--scan = 0.4 0.3"),
    (["-N", "5", "--speed", "0.355", "--branch", "2"], "--branch = 2"),
    (["-N", "5", "--speed", "5"], "--speed = 5.0"),
])
def test_disk_orbit_refuses_mistuned_and_bad_input_in_one_line(args, option):
    from pathlib import Path

    args = [str(Path(__file__).parents[1] / a) if a.endswith(".toml") else a for a in args]
    code, out, err = run_cli(["disk", "orbit", *args])
    lines = err.strip().splitlines()
    assert code == 2 and out == ""
    assert len(lines) == 1 and lines[0].startswith(f"error: {option}"), err
    assert "must be" in lines[0] and "Traceback" not in err
