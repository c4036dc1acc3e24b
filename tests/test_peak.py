"""The recommended reading of a peak response and ``tunedimpact peak``.

The rule (docs/theory.md, "Which number is the design answer"): the simulated peak with the
design's damping is the answer when it is converged in dwell time (the peaks over the two
halves of each record agree) and on the σ grid (the even and odd σ points agree), with no
record cut short; otherwise it is flagged, with what to do. Each flag is checked against an
independent computation that shows the flag was right.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from _cli import run_cli

from tunedimpact import Parameters
from tunedimpact.analysis.registry import _peak_compute, _peak_outputs
from tunedimpact.analysis.sweeps import (
    PEAK_GRID_TOLERANCE,
    PEAK_TOLERANCE,
    READING_STATUS,
    _recommend,
    peak_grid,
    peak_response,
)
from tunedimpact.engine.simulate import simulate
from tunedimpact.structures.units import dimensionless_force, load_design

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
NASA = EXAMPLES / "nasa_rig_order3.toml"
#: The paper's reference set (Figs. 8-11): μ = 0.024, α = 0.84, δ = 0.67, ñ = 3.007, e = 0.8.
PAPER = Parameters(mass_ratio=0.024, alpha=0.84, delta=0.67, tuning=3.007, order=3,
                   restitution=0.8)
CODE = {v: k for k, v in READING_STATUS.items()}


# -- the rule -------------------------------------------------------------------------------
def test_rule_flags_in_order_of_severity():
    """Synthetic peaks: cut record > dwell change > grid change > converged."""
    sig = np.linspace(0.33, 0.335, 6)  # step 0.001 resolves ζ₁ = 1 % (half-width 0.0034)
    smooth = np.array([1.0, 1.2, 1.5, 1.49, 1.2, 1.0])  # even max 1.5, odd 1.49
    spiky = np.array([1.0, 1.0, 3.0, 1.0, 1.0, 1.0])    # only one point sees the peak
    one = np.stack([np.stack([smooth, smooth]), np.stack([spiky, spiky]),
                    np.stack([smooth, smooth]), np.stack([smooth, smooth])])
    peak = np.stack([one, one, one])  # ζ₁ = 1 %, 0.1 %, undamped
    best = peak.max(axis=(2, 3))
    first = best.copy()
    second = best.copy()
    second[:, 2] *= 1.0 + 2 * PEAK_TOLERANCE  # grew between the halves of the record
    cut = np.array([[False, False, False, True]] * 3)
    cases = [PAPER.replace(damping=0.01), PAPER.replace(damping=0.001), PAPER]
    out = _recommend(peak, first, second, cut, cases, PEAK_TOLERANCE, PEAK_GRID_TOLERANCE,
                     200, sig, transient=800)
    status = out["reading_status"][1]
    assert [READING_STATUS[int(s)] for s in status[0]] == [
        "converged", "grid_too_coarse", "not_converged", "record_cut_short"]
    # ζ₁ = 0.1 %: the sub-grids agree, but a step of 0.001 cannot resolve a resonance of
    # half-width 0.00033, so the smooth case is not converged on the grid either.
    assert READING_STATUS[int(status[1, 0])] == "grid_too_coarse"
    value = out["x_max_recommended"][1]
    assert value[0, 0] == pytest.approx(1.5) and np.isnan(value[0, 1:]).all()
    assert np.isnan(value[1:]).all()
    reasons = out["recommended_reason"][1]
    assert "converged" in reasons[0, 0] and "refine the grid near σ = 0.332" in reasons[0, 1]
    assert "grew by 4 %" in reasons[0, 2] and "lengthen the dwell" in reasons[0, 2]
    assert "impact cap" in reasons[0, 3]
    assert "half-width ζ₁σ = 0.00033" in reasons[1, 0]
    # Undamped: the free motion never decays, so even agreeing halves are no answer.
    assert READING_STATUS[int(status[2, 0])] == "not_converged"
    assert "never decays" in reasons[2, 0] and "modal damping" in reasons[2, 0]
    # A transient shorter than 4/(2πζ₁) periods (64 at ζ₁ = 1 %) is not enough either.
    short = _recommend(peak[:1], first[:1], second[:1], cut[:1], cases[:1], PEAK_TOLERANCE,
                       PEAK_GRID_TOLERANCE, 200, sig, transient=50)
    assert READING_STATUS[int(short["reading_status"][1][0, 0])] == "not_converged"
    assert "at least 64" in short["recommended_reason"][1][0, 0]


def test_converged_damped_peak_agrees_with_an_independent_longer_run():
    """ζ = 1 %: converged; a doubled dwell and a long run from rest give the same peak."""
    p = PAPER.replace(damping=0.01)
    grid = peak_grid(p, 0.335, 0.35, 11, cluster_points=17)
    ds = peak_response(p, [0.005], grid, "simulation", transient_periods=300,
                       record_periods=100).isel(force=0)
    assert int(ds.reading_status) == CODE["converged"]
    x = float(ds.x_max_recommended)
    assert x == float(ds.x_max_simulated)
    assert abs(float(ds.peak_change)) <= PEAK_TOLERANCE
    longer = peak_response(p, [0.005], grid, "simulation", transient_periods=600,
                           record_periods=400).isel(force=0)
    assert float(longer.x_max_simulated) == pytest.approx(x, rel=PEAK_TOLERANCE)
    # Independent of the sweep: one run from rest at the peak's speed, 1500 periods.
    s = float(ds.sigma_simulated)
    period = 2 * math.pi / (3 * s)
    run_ = simulate(p.replace(force=0.005), s, np.zeros(4), t_end=1500 * period,
                    max_impacts=10**6)
    ts = np.linspace(1000 * period, 1500 * period, 500 * 64)
    assert float(np.abs(run_.trajectory(ts)[:, 0]).max()) == pytest.approx(x, rel=PEAK_TOLERANCE)


def test_undamped_peak_near_the_locked_resonance_is_flagged_and_keeps_growing():
    """Undamped, e = 0.5, f = 0.01 next to σ_locked: flagged; four times the record gives
    a far larger peak, so the short one was no answer."""
    p = PAPER.replace(restitution=0.5)
    ds = peak_response(p, [0.01], [0.3423], "simulation", transient_periods=200,
                       record_periods=200).isel(force=0)
    assert int(ds.reading_status) == CODE["not_converged"]
    assert np.isnan(float(ds.x_max_recommended))
    assert float(ds.peak_change) > PEAK_TOLERANCE  # grew from the first to the second half
    reason = str(ds.recommended_reason.values)
    assert "undamped" in reason and "modal damping" in reason
    longer = peak_response(p, [0.01], [0.3423], "simulation", transient_periods=200,
                           record_periods=800).isel(force=0)
    assert float(longer.x_max_simulated) > (1 + 10 * PEAK_TOLERANCE) * float(ds.x_max_simulated)


def test_coarse_grid_is_flagged_and_the_refined_grid_moves_the_peak():
    """ζ = 0.1 %: 41 uniform σ miss the ≈ ζσ-wide resonance (flagged); the refined grid of
    peak_grid resolves it and the peak moves by more than the tolerance."""
    p = PAPER.replace(damping=0.001)
    coarse = peak_response(p, [0.01], np.linspace(0.33, 0.355, 41), "simulation").isel(force=0)
    assert int(coarse.reading_status) == CODE["grid_too_coarse"]
    # The two sub-grids sit on the same flank and agree: only the step rule catches it.
    assert abs(float(coarse.grid_change)) < PEAK_GRID_TOLERANCE
    reason = str(coarse.recommended_reason.values)
    assert "refine the grid" in reason and "half-width ζ₁σ" in reason
    fine = peak_response(p, [0.01], peak_grid(p, 0.33, 0.355), "simulation").isel(force=0)
    assert int(fine.reading_status) == CODE["converged"]
    assert float(fine.x_max_recommended) > (1 + PEAK_TOLERANCE) * float(coarse.x_max_simulated)
    # ... and below the locked blade with the same damping: the absorber buys a reduction.
    assert float(fine.x_max_recommended) < float(fine.x_max_locked)


def test_orbit_method_recommends_no_number():
    ds = peak_response(PAPER, [0.005, 0.01], np.linspace(0.30, 0.40, 101))
    assert (ds.reading_status.values == CODE["no_simulation"]).all()
    assert np.isnan(ds.x_max_recommended.values).all()
    assert "method='simulation'" in str(ds.recommended_reason.values[0])
    assert list(ds.reading_status.attrs["flag_values"]) == sorted(READING_STATUS)


def test_peak_grid_refines_at_the_resonances_and_avoids_the_exact_one():
    from tunedimpact.analysis.linear import locked_resonance_speeds

    p = PAPER.replace(damping=0.002)
    g = peak_grid(p, 0.30, 0.40, 21, cluster_points=33)
    s_l = locked_resonance_speeds(p)[0]
    near = g[np.abs(g - s_l) < 0.002 * s_l * 33 / 8]
    assert near.size >= 33 and np.all(np.diff(g) > 0)
    assert np.diff(near).max() == pytest.approx(0.002 * s_l / 4, rel=1e-6)
    assert np.abs(g - s_l).min() > 0.0  # never exactly on the resonance
    # A uniform grid centred on the resonance (the command's default range) has its middle
    # point on it; undamped, the simulator would refuse that speed, so it is moved off.
    g0 = peak_grid(PAPER, 0.95 * s_l, 1.05 * s_l, 41, cluster_points=0)
    assert g0.size == 41 and np.abs(g0 - s_l).min() >= 0.001 * s_l / 8 * (1 - 1e-9)
    ds = peak_response(PAPER, [0.002], g0[19:22], "simulation", transient_periods=20,
                       record_periods=20)
    assert np.isfinite(ds.x_max_simulated.values).all()


def test_study_analysis_outputs_carry_the_recommended_reading():
    sweep = {"sigma": np.linspace(0.335, 0.35, 11), "force": np.array([0.005])}
    p = PAPER.replace(damping=0.01)
    for method in ("orbits", "simulation"):
        opts = {"method": method, "locked_damping": 1e-3, "transient_periods": 300,
                "record_periods": 100}
        outs = _peak_outputs(sweep, opts)
        got = _peak_compute(p, None, sweep, opts)
        assert set(got) == set(outs)
        assert {"x_max_recommended", "reading_status"} <= set(outs)
        assert outs["reading_status"][2]["flag_meanings"].split() == [
            READING_STATUS[k] for k in sorted(READING_STATUS)]
        ds = peak_response(p, sweep["force"], sweep["sigma"], method, transient_periods=300,
                           record_periods=100)
        np.testing.assert_array_equal(got["reading_status"], ds.reading_status.values)
        np.testing.assert_array_equal(got["x_max_recommended"], ds.x_max_recommended.values)


def test_fig11_data_and_plot_carry_the_reading():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tunedimpact.figures.studies import compute_fig11, plot_fig11

    ds = compute_fig11(quick=True)
    simulated = np.isfinite(ds.x_max_simulated.values)
    st = ds.reading_status.values
    # Undamped (the paper's model): no simulated point is a converged design answer.
    assert simulated.any() and (st[simulated] != CODE["converged"]).all()
    assert (st[~simulated] == CODE["no_simulation"]).all()
    assert all("modal damping" in r for r in ds.recommended_reason.values[simulated])
    fig = plot_fig11(ds)
    labels = [ln.get_label() for ax in fig.axes for ln in ax.lines]
    assert any(lab.endswith("simulated, not converged") for lab in labels)
    texts = [t.get_text() for t in fig.findobj(matplotlib.text.Text)]
    assert any(t.startswith("Recommended reading") and "0 of 4" in t for t in texts)
    plt.close(fig)


# -- the command ----------------------------------------------------------------------------
_FAST = ["--points", "11", "--cluster-points", "17", "--transient", "300", "--record", "100"]


def test_cli_json_is_the_recommended_reading():
    code, out, err = run_cli(["peak", "--zeta1", "0.01", "--zeta2", "0.01", "--forces",
                              "0.005,0.01", "--speed-min", "0.335", "--speed-max", "0.35", *_FAST,
                              "--json"])
    assert code == 0, err
    doc = json.loads(out)
    assert doc["command"] == "peak" and len(doc["designs"]) == 1
    d = doc["designs"][0]
    assert d["locked_damping"] == 0.01 and d["physical"] is False
    p = Parameters(damping=0.01)
    grid = peak_grid(p, 0.335, 0.35, 11, cluster_points=17)
    ref = peak_response(p, [0.005, 0.01], grid, "simulation", transient_periods=300,
                        record_periods=100, locked_damping=0.01, impacts_per_period=400)
    assert d["grid_points"] == grid.size
    for j, row in enumerate(d["results"]):
        assert row["status"] == "converged" and row["reading"] == "simulated"
        assert row["x_peak"] == pytest.approx(float(ref.x_max_recommended[j]), rel=1e-12)
        assert row["x_locked"] == pytest.approx(float(ref.x_max_locked[j]), rel=1e-12)
        assert row["reduction"] == pytest.approx(row["x_locked"] / row["x_peak"])
        assert row["theta_deg"] is None and row["rpm_peak"] is None  # no physical design
        assert "converged" in row["reason"]


def test_cli_undamped_design_is_flagged_with_what_to_do():
    code, out, err = run_cli(["peak", "--restitution", "0.5", "--forces", "0.01", "--speed-min",
                              "0.3423", "--speed-max", "0.34231", "--points", "2",
                              "--cluster-points", "0", "--transient", "200", "--record", "200"])
    assert code == 0, err
    assert "NOT CONVERGED" in out and "modal damping" in out
    assert "locked blade" in out and "ζ = 0.001" in out  # undamped: the 0.1 % reference


def test_cli_compares_two_physical_designs_side_by_side(tmp_path):
    # A second rig: the same blade with half the absorber mass ratio.
    other = tmp_path / "half_mass.toml"
    other.write_text(NASA.read_text().replace("mass_ratio = 0.024", "mass_ratio = 0.012"))
    png = tmp_path / "peaks.png"
    code, out, err = run_cli(["peak", "--design", str(NASA), "--compare", str(other),
                              "--zeta1", "0.01", "--zeta2", "0.01", "--forces", "0.14 N",
                              "--speed-min", "900 rpm", "--speed-max", "945 rpm", *_FAST,
                              "--plot", str(png), "--json"])
    assert code == 0, err
    doc = json.loads(out)
    assert [d["label"] for d in doc["designs"]] == ["nasa_rig_order3", "half_mass"]
    assert doc["files"] == [str(png)] and png.stat().st_size > 10_000
    design = load_design(NASA).design
    psi0, length = design.rattle_angle, design.blade_length
    rows = [d["results"][0] for d in doc["designs"]]
    for d, row in zip(doc["designs"], rows, strict=True):
        assert d["physical"] is True and d["rpm_range"] == pytest.approx([900.0, 945.0])
        assert row["f"] == pytest.approx(dimensionless_force("0.14 N", design), rel=1e-12)
        assert row["force_N"] == pytest.approx(0.14, rel=1e-12)
        assert row["status"] == "converged"
        assert row["theta_deg"] == pytest.approx(math.degrees(row["x_peak"] * psi0), rel=1e-12)
        assert row["tip_mm"] == pytest.approx(row["x_peak"] * psi0 * length * 1e3, rel=1e-12)
        assert row["rpm_peak"] == pytest.approx(row["sigma_peak"] * 282 * 30 / math.pi,
                                                rel=1e-12)
    # The designs differ, and the table shows both columns.
    assert rows[0]["x_peak"] != pytest.approx(rows[1]["x_peak"], rel=1e-3)
    code, out, err = run_cli(["peak", "--design", str(NASA), "--compare", str(other), "--zeta1",
                              "0.01", "--zeta2", "0.01", "--speed-min", "900 rpm", "--speed-max",
                              "945 rpm", *_FAST])
    assert code == 0, err
    assert "nasa_rig_order3" in out and "half_mass" in out and "°" in out and "mm" in out


@pytest.mark.parametrize(("argv", "needle"), [
    (["--forces", "-1"], "--forces"),
    (["--forces", "0.1 N"], "physical design"),
    (["--forces", "abc"], "not a number or a force"),
    (["--design", str(NASA), "--forces", "1 kg"], "--forces '1 kg'"),
    (["--compare", str(NASA)] * 8, "at most 8"),
    (["--points", "1"], "--points"),
    (["--record", "1"], "--record"),
    (["--tolerance", "2"], "--tolerance"),
    (["--speed-min", "0.36", "--speed-max", "0.35"], "--speed-min"),
    (["--speed-min", "900 rpm"], "physical design"),
    (["--compare", "no_such_design.toml"], "no_such_design.toml"),
    (["--plot", "peaks.txt"], "--plot"),
    (["--zeta1", "1.5"], "damping"),
])
def test_cli_bad_input_is_one_line_exit_2(argv, needle, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run_cli(["peak", *argv])
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and needle in lines[0], err
    assert "Traceback" not in err + out


def test_cli_default_transient_outlasts_the_decay_of_a_lightly_damped_design():
    code, out, err = run_cli(["peak", "--zeta1", "0.0005", "--zeta2", "0.0005", "--speed-min",
                              "0.30", "--speed-max", "0.301", "--points", "2", "--cluster-points",
                              "0", "--record", "2", "--json"])
    assert code == 0, err
    d = json.loads(out)["designs"][0]
    assert d["transient_periods"] == math.ceil(4 / (2 * math.pi * 0.0005)) == 1274
    # The dwell test passes with that transient (800 would be too short); two speeds 0.001
    # apart do not resolve a resonance of half-width 0.00015, which is flagged instead.
    assert d["results"][0]["status"] == "grid_too_coarse"


def test_plot_shows_the_locked_blade_and_the_speed_range_for_a_single_force():
    """With one force the locked-blade reference is one point: it must still be drawn (a
    dashed line alone shows nothing), and the title names the swept speed range."""
    import matplotlib

    matplotlib.use("Agg")
    from tunedimpact.cli.peak import plot_peaks

    row = {"f": 0.005, "force_N": 0.14, "x_simulated": 0.8, "x_locked": 1.17,
           "status": "converged"}
    results = [{"label": "rig", "rattle_angle_deg": 6.0, "locked_damping": 0.002,
                "results": [row], "sigma_range": [0.3194, 0.3602],
                "rpm_range": [860.0, 970.0]}]
    fig = plot_peaks(results)
    (ax,) = fig.axes
    (locked,) = [ln for ln in ax.get_lines() if ln.get_gid() == "locked:rig"]
    assert locked.get_marker() not in ("None", "", None, " ")
    assert locked.get_ydata()[0] == pytest.approx(1.17 * 6.0)
    assert "860–970 rpm" in ax.get_title()
