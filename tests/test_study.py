"""Studies: spec validation, serial vs 2-worker Dask cluster, SIGKILL and resume."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from tunedimpact.cli import main
from tunedimpact.structures.parameters import modes
from tunedimpact.studies.study import SpecError, load_spec, parse_spec, run_study

BASE = {
    "analysis": "modes",
    "parameters": {"alpha": 0.84, "delta": 0.67},
    "grid": {"mass_ratio": [0.012, 0.024], "sigma": {"start": 0.1, "stop": 0.5, "num": 21}},
    "execution": {"block": 4},
}


def _spec(**changes):
    d = {k: (dict(v) if isinstance(v, dict) else v) for k, v in BASE.items()}
    d.update(changes)
    return d


def test_serial_result_matches_direct_computation(tmp_path):
    ds = run_study(parse_spec(_spec()), tmp_path / "a.zarr")
    assert ds.sizes == {"mass_ratio": 2, "sigma": 21}
    assert (ds["status"] == 0).all()
    from tunedimpact import Parameters

    for mu in ds.mass_ratio.values:
        w, _ = modes(Parameters(mass_ratio=mu, alpha=0.84, delta=0.67), ds.sigma.values)
        np.testing.assert_array_equal(ds["omega1"].sel(mass_ratio=mu).values, w[:, 0])
        np.testing.assert_array_equal(ds["omega2"].sel(mass_ratio=mu).values, w[:, 1])
    assert ds.attrs["analysis"] == "modes" and "spec_sha256" in ds.attrs


def test_local_cluster_two_workers_identical_to_serial(tmp_path):
    distributed = pytest.importorskip("distributed")
    spec = parse_spec(_spec())
    serial = run_study(spec, tmp_path / "s.zarr")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster, distributed.Client(cluster) as client:
        par = run_study(spec, tmp_path / "p.zarr", executor=client.get_executor(pure=False))
    assert serial.identical(par)


def test_rerun_computes_nothing_and_other_spec_refused(tmp_path):
    spec = parse_spec(_spec())
    run_study(spec, tmp_path / "a.zarr")
    calls = []
    run_study(spec, tmp_path / "a.zarr", progress=lambda d, t: calls.append((d, t)))
    assert calls == [(42, 42)]  # everything was already done: one report, no work
    other = parse_spec(_spec(grid={"mass_ratio": [0.012], "sigma": [0.2]}))
    with pytest.raises(SpecError, match="different"):
        run_study(other, tmp_path / "a.zarr")


def test_failed_point_recorded_not_fatal(tmp_path):
    # mass_ratio 0 is a valid Parameters value but the coupled modes need mu > 0
    ds = run_study(parse_spec(_spec(grid={"mass_ratio": [0.0, 0.024], "sigma": [0.2, 0.3]})),
                   tmp_path / "f.zarr")
    assert (ds["status"].sel(mass_ratio=0.0) == 1).all()
    assert "mass_ratio" in str(ds["message"].sel(mass_ratio=0.0).values[0])
    assert (ds["status"].sel(mass_ratio=0.024) == 0).all()


@pytest.mark.parametrize(
    ("changes", "key"),
    [
        ({"bogus": 1}, "bogus"),
        ({"analysis": "nope"}, "analysis"),
        ({"parameters": {"alpha": 0.84, "colour": 2}}, "parameters.colour"),
        ({"grid": {"mass_ratio": [0.01], "sigma": [0.1], "spin": [1]}}, "grid.spin"),
        ({"grid": {"mass_ratio": [-0.01], "sigma": [0.1]}}, "grid.mass_ratio"),
        ({"grid": {"mass_ratio": [0.01], "sigma": {"start": 0.1, "stop": 0.2}}}, "grid.sigma"),
        ({"grid": {"mass_ratio": [0.01, float("nan")], "sigma": [0.1]}}, "grid.mass_ratio"),
        ({"grid": {"mass_ratio": [0.01]}}, "grid.sigma"),
        ({"grid": {}}, "grid"),
        ({"parameters": {"alpha": 1.5}}, "parameters.alpha"),
        ({"execution": {"block": -1}}, "execution.block"),
        ({"options": {"x": 1}}, "options.x"),
        ({"grid": {"mass_ratio": [0.01], "sigma": "0.3"}}, "grid.sigma"),
        ({"grid": {"mass_ratio": [True], "sigma": [0.1]}}, "grid.mass_ratio"),
        ({"grid": {"mass_ratio": [0.01], "sigma": {"start": 0.1, "stop": 0.5,
                                                    "num": 10**12}}}, "grid.sigma.num"),
        ({"grid": {"mass_ratio": [0.01], "sigma": {"start": 0.1, "stop": 0.5, "num": 3,
                                                    "log": "yes"}}}, "grid.sigma.log"),
        ({"title": 3}, "title"),
    ],
)
def test_malformed_specs_name_the_key(changes, key):
    with pytest.raises(SpecError) as err:
        parse_spec(_spec(**changes))
    assert err.value.field == key
    assert key in str(err.value)


def test_cli_bad_spec_one_line_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('analysis = "modes"\n[grid]\nmass_ratio = [0.01]\nsigma = [0.1]\nfoo = [1]\n')
    with pytest.raises(SystemExit) as ex:
        main(["study", str(bad), "--out", str(tmp_path / "x.zarr"), "--workers", "1"])
    assert ex.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "grid.foo" in err[0]
    broken = tmp_path / "broken.toml"
    broken.write_text("analysis = [\n")
    with pytest.raises(SystemExit) as ex:
        main(["study", str(broken), "--out", str(tmp_path / "y.zarr"), "--workers", "1"])
    assert ex.value.code == 2


def test_sigkill_midway_then_resume_equals_uninterrupted(tmp_path):
    spec_text = (
        'analysis = "modes"\n[parameters]\nalpha = 0.84\ndelta = 0.67\n'
        "[grid]\nmass_ratio = {start = 0.001, stop = 0.03, num = 30}\n"
        "sigma = {start = 0.05, stop = 0.6, num = 40}\n[execution]\nblock = 2\n"
    )
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text(spec_text)
    store = tmp_path / "killed.zarr"
    cmd = [sys.executable, "-m", "tunedimpact", "study", str(spec_path), "--out", str(store),
           "--workers", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    done_dir = store / "progress" / "done" / "c"
    deadline = time.time() + 180
    while time.time() < deadline:
        if done_dir.exists() and len(list(done_dir.iterdir())) >= 20:
            break
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    spec = load_spec(spec_path)
    n_done_before = len(list(done_dir.iterdir()))
    nblocks = 30 * 20
    assert 0 < n_done_before < nblocks, "the kill must land midway"
    calls = []
    resumed = run_study(spec, store, progress=lambda d, t: calls.append(d))
    assert calls[0] == 2 * n_done_before
    # only the missing blocks were computed: one progress report per remaining block
    assert len(calls) - 1 == nblocks - calls[0] // 2
    fresh = run_study(spec, tmp_path / "fresh.zarr")
    assert resumed.identical(fresh)


def test_grid_axis_that_the_analysis_produces_is_refused():
    spec = {
        "analysis": "peak_response",
        "parameters": {"alpha": 0.84, "delta": 0.67, "tuning": 3.007},
        "grid": {"restitution": [0.8], "force": [0.005]},
        "sweep": {"sigma": {"start": 0.3, "stop": 0.4, "num": 11}, "force": [0.004, 0.005]},
    }
    with pytest.raises(SpecError) as err:
        parse_spec(spec)
    assert err.value.field == "grid.force" and "[sweep]" in str(err.value)


def test_gridded_physical_force_of_a_peak_response_study_is_refused():
    """The swept forces are what a peak-response study computes at every grid point, so a
    gridded tip force in newtons was silently ignored (identical results per value)."""
    design = {
        "blade_length": "6 in", "hub_radius": "4 in", "trough_radius": "1.031 in",
        "ball_radius": "0.0625 in", "placement": "tip", "mass_ratio": 0.024,
        "omega0": "282 rad/s", "modal_mass": "21.9 g", "rattle_angle": "6 deg", "order": 3,
    }
    spec = {
        "analysis": "peak_response", "design": design,
        "grid": {"force_amplitude": ["0.1 N", "0.2 N"]},
        "sweep": {"sigma": ["900 rpm", "920 rpm"], "force": [0.004]},
    }
    with pytest.raises(SpecError) as err:
        parse_spec(spec)
    assert err.value.field == "grid.force_amplitude" and "[sweep]" in str(err.value)


def test_grid_over_physical_design_quantities(tmp_path):
    """A [design] base with a grid in physical units: each point converts to Parameters."""
    from tunedimpact import Parameters
    from tunedimpact.structures.units import Design

    design = {
        "blade_length": "6 in", "trough_radius": "1.031 in", "ball_radius": "0.0625 in",
        "placement": "tip", "mass_ratio": 0.024, "omega0": "282 rad/s", "order": 3,
    }
    spec = parse_spec({
        "analysis": "modes",
        "design": design,
        "grid": {"hub_radius": ["3 in", "4 in", "5 in"], "sigma": [0.2, 0.3]},
    })
    ds = run_study(spec, tmp_path / "d.zarr")
    np.testing.assert_allclose(ds["hub_radius"].values, np.array([3, 4, 5]) * 0.0254)
    assert ds["hub_radius"].attrs["units"] == "m"
    for r_in in (3, 4, 5):
        p = Design(**design, hub_radius=f"{r_in} in").to_parameters()
        assert isinstance(p, Parameters)
        w, _ = modes(p, np.array([0.2, 0.3]))
        np.testing.assert_array_equal(
            ds["omega1"].sel(hub_radius=r_in * 0.0254).values, w[:, 0])
    import xarray as xr

    with xr.open_zarr(tmp_path / "d.zarr") as plain:  # consolidated, no internal arrays
        assert "done" not in plain.variables and "omega1" in plain


@pytest.mark.parametrize(
    ("design_changes", "grid", "key"),
    [
        ({"colour": 1}, {"sigma": [0.2]}, "design.colour"),
        ({}, {"hub_radius": ["4 parsecs"], "sigma": [0.2]}, "grid.hub_radius"),
        ({}, {"blade_length": ["6 in"], "sigma": [0.2]}, "grid.blade_length"),
        ({"blade_length": 6}, {"sigma": [0.2]}, "design.blade_length"),
        ({"hub_radius": None}, {"sigma": [0.2]}, "design.hub_radius"),
        ({"blade_length": "-6 in"}, {"sigma": [0.2]}, "design.blade_length"),
    ],
)
def test_bad_design_specs_name_the_key(design_changes, grid, key):
    design = {"blade_length": "6 in", "path_radius": "0.9685 in", "hub_radius": "4 in",
              "placement": "tip", "mass_ratio": 0.024, "omega0": "282 rad/s", "order": 3}
    for k, v in design_changes.items():  # None: leave the quantity out
        if v is None:
            design.pop(k)
        else:
            design[k] = v
    with pytest.raises(SpecError) as err:
        parse_spec({"analysis": "modes", "design": design, "grid": grid})
    assert err.value.field == key


def test_range_with_both_num_and_step_is_refused():
    with pytest.raises(SpecError) as err:
        parse_spec(_spec(grid={"mass_ratio": [0.01],
                               "sigma": {"start": 0.3, "stop": 0.4, "num": 20, "step": 3}}))
    assert err.value.field == "grid.sigma.step"
