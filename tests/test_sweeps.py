"""Sweeps: peak response (Fig. 11) against simulation, studies, bifurcation diagrams.

The relations asserted between the orbit-based readings and the simulated peaks were
*measured* first (docs/theory.md, "Parameter studies", has the full table); the tolerances
below leave a margin around those measurements, they are not taken from the paper.
"""

from __future__ import annotations

import numpy as np
import pytest

from tunedimpact import Parameters, symmetric_orbits
from tunedimpact.analysis.sweeps import bifurcation_diagram, lyapunov_exponent, peak_response
from tunedimpact.engine.simulate import simulate
from tunedimpact.studies.study import SpecError, parse_spec, run_study

BASE = {"alpha": 0.84, "delta": 0.67, "order": 3}
ORBIT_SIGMA = np.linspace(0.30, 0.40, 2000)
SIM_SIGMA = np.linspace(0.325, 0.365, 61)
# Five force levels where impacts are required near resonance (at f = 0.002 a sweep that
# starts on the linear response at σ = 0.325 never leaves it, see the docs).
FORCES = np.array([0.004, 0.006, 0.01, 0.015, 0.02])


def _pair(**kw):
    p = Parameters(**{"mass_ratio": 0.024, "restitution": 0.8, "tuning": 3.007, **BASE, **kw})
    orb = peak_response(p, FORCES, ORBIT_SIGMA)
    sim = peak_response(p, FORCES, SIM_SIGMA, "simulation", transient_periods=600,
                        record_periods=200)
    return orb, sim


def _ratios(orb, sim):
    s = sim["x_max_simulated"].values
    return orb["x_max_periodic"].values / s, orb["x_max_physical"].values / s


def test_orbit_readings_are_ordered_and_linear_is_below_threshold():
    p = Parameters(restitution=0.5, **BASE)
    ds = peak_response(p, [0.0005, 0.004, 0.02], ORBIT_SIGMA)
    assert (ds.x_max_physical <= ds.x_max_periodic).all()
    lin = ds.x_max_linear.values
    # NaN at f = 0.02: the linear response fits nowhere in the σ range
    assert np.isnan(lin[2]) and np.all(lin[:2] <= ds.x_max_physical.values[:2])
    # the reference damping makes the locked peak finite: f/(2 ζ K11) at resonance
    k11 = 1.0 + 0.67 * ds.sigma_locked.values**2 * (1 + 0.024 * (0.84 + p.gamma))
    np.testing.assert_allclose(ds.x_max_locked.values, ds.force.values / (2e-3 * k11),
                               rtol=2e-3)
    assert {"x_max_periodic", "x_max_physical", "x_max_locked"} <= set(ds.data_vars)


def test_panel_a_paper_reading_underestimates_simulation():
    # e = 0.5 (panel a), 61 σ, 600 + 200 periods: measured sim x_max = 1.32, 7.82, 19.65,
    # 32.87, 40.96 against the paper's reading 0.67, 1.01, 1.68, 2.51, 3.35, i.e.
    # periodic/sim = 0.51, 0.13, 0.085, 0.076, 0.082 and physical/sim = 0.43-0.014. The
    # simulated peaks for f >= 0.006 are not converged (they grow with the record, see
    # test_simulated_peak_is_locked_blade_resonance), so only the one-sided relation is
    # asserted: the paper's reading is well below the simulated peak.
    orb, sim = _pair(restitution=0.5)
    per, phys = _ratios(orb, sim)
    assert per[0] < 0.7 and np.all(per[1:] < 0.25), per
    assert np.all(phys <= per), (phys, per)
    # the simulated peak sits at the absorber-locked blade's resonance σ ≈ 0.34234 (measured
    # at 0.3417-0.3430 for every f)
    assert np.all(np.abs(sim.sigma_simulated.values - sim.sigma_locked.values) < 1e-3)


def test_simulated_peak_is_locked_blade_resonance():
    # Why the undamped simulated peak does not converge: at the locked blade's resonance the
    # absorber sticks most of the time, and the blade grows like the undamped locked blade,
    # at (sticking fraction) × f/(2 M11 ω) = stick × 2π ζ x_locked(ζ) per forcing period,
    # without bound. Measured (e = 0.5, f = 0.01): block maxima 3.8, 7.7, ..., 40.5 over
    # 10 × 200 periods, growth / (stick × locked rate) = 0.93-0.99, sticking 0.25 → 0.78.
    # With 0.1 % modal damping the same run saturates at x = 2.903 (sticking 0.42), below the
    # locked ζ = 0.1 % peak 4.63.
    from tunedimpact.engine.simulate import simulate

    def blocks(p, s):
        period = 2 * np.pi / (3 * s)
        state, t, mx, st = np.zeros(4), 0.0, [], []
        for _ in range(10):
            r = simulate(p, s, state, t0=t, t_end=t + 200 * period, max_impacts=10**6)
            xs = r.trajectory(np.linspace(r.t0, r.t_final, 200 * 64 + 1))[:, 0]
            mx.append(np.abs(xs).max())
            si = r.sticking_intervals
            st.append(np.sum(si[:, 1] - si[:, 0]) / (r.t_final - r.t0))
            state, t = r.final_state, r.t_final
        return np.array(mx), np.array(st)

    kw = {"mass_ratio": 0.024, "restitution": 0.5, "tuning": 3.007, "force": 0.01, **BASE}
    ref = peak_response(Parameters(**kw), [0.01], np.linspace(0.34, 0.345, 11))
    s, locked = float(ref.sigma_locked[0]), float(ref.x_max_locked[0])
    rate = 2 * np.pi * 1e-3 * locked * 200  # undamped locked growth per 200 periods
    mx, st = blocks(Parameters(**kw), s)
    growth = np.diff(mx)[3:] / (st[4:] * rate)
    assert np.all((growth > 0.85) & (growth < 1.05)), growth
    assert st[-1] > 0.7 and mx[-1] > 8 * locked
    mxd, std = blocks(Parameters(**kw, damping=1e-3), s)
    assert abs(mxd[-1] - mxd[-3]) < 1e-3 * mxd[-1] and mxd[-1] < 0.7 * locked, mxd
    assert 0.35 < std[-1] < 0.5


def test_panel_b_paper_reading_overestimates_for_small_mass():
    # μ = 0.006 (panel b): measured periodic/sim = 1.14-1.38, physical/sim = 0.02-0.15 (before
    # the engine held rebounds below the gap's round-off floor, unresolved chatter cut the
    # records for f ≥ 0.006 short and the ratios read 1.4-3.7 against those lower bounds).
    orb, sim = _pair(mass_ratio=0.006)
    per, phys = _ratios(orb, sim)
    assert np.all((per > 1.05) & (per < 4.5)), per
    assert np.all(phys < 0.25), phys


def test_panel_c_undertuned_orbits_miss_the_simulated_peak():
    # ñ = 2.81 (panel c): the large symmetric orbit is unstable, the stable one stays at
    # x ≈ 0.21 for every f, while the simulation reaches 2.7-10.7: both readings ≤ 0.1 sim.
    orb, sim = _pair(tuning=2.81)
    per, phys = _ratios(orb, sim)
    assert np.all(per < 0.12) and np.all(phys < 0.12), (per, phys)
    np.testing.assert_allclose(orb["x_max_periodic"].values, 0.209, atol=0.01)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("kw", "lo", "hi"),
    [({"restitution": 0.9}, 0.35, 0.85), ({"restitution": 0.7}, 0.08, 0.65),
     ({"restitution": 0.3}, 0.02, 0.45), ({"tuning": 3.28}, 0.02, 0.6), ({}, 0.12, 0.7),
     ({"mass_ratio": 0.018}, 0.3, 0.9), ({"mass_ratio": 0.012}, 0.25, 0.8)],
)
def test_every_fig11_curve_against_simulation(kw, lo, hi):
    # Measured periodic/sim over f = 0.004-0.02 (61 σ, 600 + 200 periods): e = 0.9
    # 0.48-0.62, e = 0.7 0.14-0.43, e = 0.3 0.04-0.33, ñ = 3.28 0.05-0.37, e = 0.8
    # 0.23-0.43, μ = 0.018 0.44-0.67, μ = 0.012 0.42-0.54 (docs/theory.md, "Measured: orbit
    # readings against the simulated peak"). The undamped simulated peak near the locked
    # blade's resonance grows with the dwell time (not converged), so the paper's reading is a
    # lower estimate there (hi < 1) for μ ≥ 0.012. Physical/sim measured <= 0.43 everywhere.
    orb, sim = _pair(**kw)
    per, phys = _ratios(orb, sim)
    assert np.all((per > lo) & (per < hi)), per
    assert np.all(phys < 0.5) and np.all(phys <= per), phys


def _study_spec(**changes):
    spec = {
        "analysis": "peak_response",
        "parameters": {"alpha": 0.84, "delta": 0.67, "tuning": 3.007, "mass_ratio": 0.024},
        "grid": {"restitution": [0.9, 0.7, 0.5, 0.3]},
        "sweep": {"sigma": {"start": 0.3, "stop": 0.4, "num": 300},
                  "force": {"start": 0.001, "stop": 0.02, "num": 8}},
        "execution": {"block": 1},
    }
    spec.update(changes)
    return spec


def _worker_malloc_env(_):
    import os

    return os.environ.get("MALLOC_TRIM_THRESHOLD_"), os.environ.get("OMP_NUM_THREADS")


def test_peak_response_study_serial_equals_two_worker_cluster(tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    import os

    from tunedimpact.studies.study import make_executor

    spec = parse_spec(_study_spec())
    serial = run_study(spec, tmp_path / "s.zarr")
    # As left behind by any earlier default LocalCluster in this process (its nannies write
    # Dask's pre-spawn variables into os.environ).
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "65536")
    # The embedded 2-worker LocalCluster exactly as a study gets it.
    with make_executor(workers=2) as ex:
        par = run_study(spec, tmp_path / "p.zarr", executor=ex)
        # Its workers run with glibc's own malloc thresholds (see LOCAL_CLUSTER_CONFIG).
        assert set(ex.map(_worker_malloc_env, range(4))) == {(None, "1")}
    assert os.environ["MALLOC_TRIM_THRESHOLD_"] == "65536"  # this process's env restored
    assert serial.identical(par)
    assert (serial["status"] == 0).all()
    direct = peak_response(Parameters(restitution=0.7, tuning=3.007, **BASE),
                           serial.force.values, np.linspace(0.3, 0.4, 300))
    np.testing.assert_array_equal(serial["x_max_periodic"].sel(restitution=0.7).values,
                                  direct["x_max_periodic"].values)


@pytest.mark.parametrize(
    ("changes", "key"),
    [({"sweep": {"sigma": [0.3, 0.4]}}, "sweep.force"),
     ({"options": {"methd": "orbits"}}, "options.methd"),
     ({"options": {"locked_damping": "x"}}, "options.locked_damping"),
     ({"grid": {"restitution": [0.5], "sigma": [0.3]}}, "grid.sigma")],
)
def test_malformed_peak_response_spec_names_the_key(changes, key):
    with pytest.raises(SpecError) as err:
        parse_spec(_study_spec(**changes))
    msg = str(err.value)
    assert key in msg and "\n" not in msg


def test_bad_method_refused_before_any_work(tmp_path):
    # Refused while the spec is parsed, so no store is ever created.
    with pytest.raises(SpecError, match="options.method"):
        run_study(parse_spec(_study_spec(options={"method": "guess"})), tmp_path / "bad.zarr")
    assert not (tmp_path / "bad.zarr").exists()


def test_cli_one_line_error(tmp_path, capsys):
    from tunedimpact.cli import main

    path = tmp_path / "bad.toml"
    path.write_text('analysis = "peak_response"\n[grid]\nrestitution = [0.5]\n'
                    '[sweep]\nsigma = [0.3, 0.4]\n')
    with pytest.raises(SystemExit) as ex:
        main(["study", str(path), "--out", str(tmp_path / "o.zarr"), "--workers", "1"])
    assert ex.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "sweep.force" in err


def test_bifurcation_periodic_and_chaotic():
    p = Parameters(restitution=0.8, force=0.005, **BASE)
    # σ = 0.336: stable physical symmetric orbit (|μ| = 0.994, slow contraction, hence the
    # long transient); σ = 0.343: the chaotic motion of Fig. 10. The finite-time exponent of
    # the chaos fluctuates strongly over short windows (measured -0.17 over 200 impacts,
    # 0.91 over 1000, 0.46 over 2000), hence the 1000-impact record.
    ds = bifurcation_diagram(p, [0.336, 0.343], "up", 12000, 1000)
    per, cha = ds.isel(sweep=0, sigma=0), ds.isel(sweep=0, sigma=1)
    assert per.n_points == 500 and float(per.x_spread) < 1e-6
    orbit = next(o for o in symmetric_orbits(p, 0.336) if o.stable)
    np.testing.assert_allclose(per.x.values[:500], orbit.x0, atol=1e-6)  # x at y = +1
    assert float(cha.x_spread) > 0.5
    assert float(cha.lyapunov) > 0.3 and abs(float(per.lyapunov)) < 0.03


def test_lyapunov_matches_floquet_multiplier_on_a_periodic_orbit():
    p = Parameters(restitution=0.8, force=0.005, **BASE)
    o = next(o for o in symmetric_orbits(p, 0.336) if o.stable)
    run = simulate(p, 0.336, o.states[0], t0=o.times[0], max_impacts=4000)
    assert lyapunov_exponent(run) == pytest.approx(np.log(np.abs(o.multipliers).max()),
                                                   abs=2e-4)


def test_bifurcation_both_directions_and_flags():
    p = Parameters(restitution=0.8, force=0.005, **BASE)
    ds = bifurcation_diagram(p, np.linspace(0.338, 0.346, 5), "both", 1500, 100)
    assert list(ds.sweep.values) == ["up", "down"]
    assert ds.x.shape == (2, 5, 100)
    assert set(np.unique(ds.chatter.values)) <= {0, 1}
    assert (ds.n_points > 0).all()
    # hysteresis: the two sweeps disagree somewhere in this window (measured at 0.340-0.344)
    assert np.nanmax(np.abs(ds.peak_x.sel(sweep="up") - ds.peak_x.sel(sweep="down"))) > 0.5


def test_bifurcation_cli_writes_files(tmp_path):
    from tunedimpact.cli import main

    out, png = tmp_path / "b.nc", tmp_path / "b.png"
    main(["bifurcation", "--sigma-min", "0.34", "--sigma-max", "0.345", "--points", "3",
          "--transient", "300", "--record", "40", "--restitution", "0.8", "--force", "0.005",
          "--out", str(out), "--plot", str(png)])
    assert out.stat().st_size > 1000 and png.stat().st_size > 1000


def test_fig11_quick(tmp_path):
    from tunedimpact.figures import make_figure

    paths = make_figure(11, tmp_path, quick=True)
    assert sorted(p.name for p in paths) == ["fig11.nc", "fig11.pdf", "fig11.png"]


def test_invalid_arguments_name_the_field():
    p = Parameters()
    from tunedimpact.structures.parameters import ParameterError

    with pytest.raises(ParameterError, match="method"):
        peak_response(p, [0.01], [0.3, 0.4], "guess")
    with pytest.raises(ParameterError, match="sigma"):
        peak_response(p, [0.01], [0.4, 0.3])
    with pytest.raises(ParameterError, match="direction"):
        bifurcation_diagram(p, [0.3], "sideways")
