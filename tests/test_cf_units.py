"""Every variable and coordinate of every file the tool writes has CF ``long_name`` and
``units`` that a real units parser (cf-xarray's UDUNITS-flavoured pint registry) reads,
dimensionless results say "1" with their scale in ``comment``, and ``flag_values`` are arrays
(issue 9, §4)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from tunedimpact.cli import main
from tunedimpact.figures import FIGURES, make_figure
from tunedimpact.studies.study import parse_spec, run_study

cf_units = pytest.importorskip("cf_xarray.units").units

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
NASA = str(EXAMPLES / "nasa_rig_order3.toml")

_STUDIES = {
    "modes_design": {
        "analysis": "modes",
        "design": {"blade_length": "6 in", "trough_radius": "1.031 in", "ball_radius": "0.0625 in",
                   "placement": "tip", "mass_ratio": 0.024, "omega0": "282 rad/s"},
        "grid": {"hub_radius": ["3 in", "4 in"], "sigma": [0.2, 0.3]},
    },
    "peak": {
        "analysis": "peak_response",
        "parameters": {"mass_ratio": 0.024, "alpha": 0.84, "delta": 0.67, "tuning": 3.007},
        "grid": {"restitution": [0.8]},
        "sweep": {"sigma": {"start": 0.33, "stop": 0.36, "num": 40}, "force": [0.002, 0.005]},
    },
    "bifurcation": {
        "analysis": "bifurcation",
        "parameters": {"mass_ratio": 0.024, "alpha": 0.84, "delta": 0.67, "tuning": 3.007},
        "grid": {"restitution": [0.8]},
        "sweep": {"sigma": [0.33, 0.34]},
        "options": {"transient_impacts": 10, "record_impacts": 5},
    },
}


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """Every netCDF file of the quick reproduction's figures, the CLI's --out files, and one
    study store per built-in analysis kind: ``{name: path}``."""
    out = tmp_path_factory.mktemp("cf")
    files = {}
    for n in sorted(FIGURES, key=int):
        for p in make_figure(n, out, quick=True):
            if p.suffix == ".nc":
                files[p.name] = p
    runs = {
        "orbits.nc": ["orbits", "--design", NASA, "--points", "20"],
        "simulate.nc": ["simulate", "--design", NASA, "--sigma", "0.3", "--impacts", "30",
                        "--dense-dt", "0.5"],
        "bifurcation.nc": ["bifurcation", "--sigma-min", "0.33", "--sigma-max", "0.34", "--points", "3",
                           "--transient", "10", "--record", "5"],
    }
    for name, argv in runs.items():
        with pytest.raises(SystemExit) as info:
            main([*argv, "--out", str(out / name)])
            raise SystemExit(0)
        assert info.value.code in (0, None), name
        files[name] = out / name
    for name, spec in _STUDIES.items():
        store = out / f"{name}.zarr"
        run_study(parse_spec(spec), store)
        files[store.name] = store
    return files


def _open(path: Path) -> xr.Dataset:
    if path.suffix == ".zarr":
        return xr.open_zarr(path, consolidated=False, decode_cf=False)
    return xr.open_dataset(path, decode_cf=False)


def _problems(ds: xr.Dataset) -> list[str]:
    bad = []
    for name, var in ds.variables.items():
        attrs = var.attrs
        if not str(attrs.get("long_name", "")).strip():
            bad.append(f"{name}: no long_name")
        if var.dtype.kind in "OSUT":
            continue  # labels (strings): a unit would mean nothing
        units = attrs.get("units")
        if units is None:
            bad.append(f"{name}: no units")
            continue
        try:
            cf_units.Unit(units)
        except Exception as exc:
            bad.append(f"{name}: units {units!r} are not UDUNITS ({type(exc).__name__})")
        if "flag_values" in attrs and isinstance(attrs["flag_values"], str):
            bad.append(f"{name}: flag_values is a string, not an array")
    return bad


def test_every_output_variable_has_cf_units_and_long_name(written):
    assert {f"fig{n}.nc" for n in FIGURES} <= set(written)
    bad = {}
    for name, path in written.items():
        with _open(path) as ds:
            problems = _problems(ds)
        if problems:
            bad[name] = problems
    assert not bad, bad


def test_scaled_quantities_say_their_scale(written):
    """No made-up unit names: what is in units of ψ₀ says "1" and names ψ₀ in its comment."""
    with _open(written["fig8.nc"]) as ds:
        for name in ("x0", "peak_x", "X_linear", "xdot0"):
            assert ds[name].attrs["units"] == "1"
            assert "ψ₀" in ds[name].attrs["comment"]
    with _open(written["peak.zarr"]) as ds:
        assert ds["x_max_locked"].attrs["units"] == "1"
        assert "ψ₀" in ds["x_max_locked"].attrs["comment"]


def test_flag_values_are_arrays(written):
    with _open(written["peak.zarr"]) as ds:
        fv = ds["status"].attrs["flag_values"]
        assert not isinstance(fv, str)
        np.testing.assert_array_equal(np.asarray(fv), [-1, 0, 1])
        assert ds["status"].attrs["flag_meanings"].split() == ["not_computed", "ok", "failed"]


def test_physical_coordinates_convert_with_a_units_library(written):
    """The design study's physical coordinate converts with pint to the value given."""
    with _open(written["modes_design.zarr"]) as ds:
        hub = cf_units.Quantity(ds["hub_radius"].values, ds["hub_radius"].attrs["units"])
        np.testing.assert_allclose(hub.to("inch").magnitude, [3.0, 4.0], rtol=1e-14)
