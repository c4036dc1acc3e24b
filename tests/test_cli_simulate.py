"""``tunedimpact simulate``: runs, netCDF and plot output, and one-line errors (exit 2)."""

from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from _cli import run_cli

from tunedimpact import Parameters
from tunedimpact.engine.simulate import simulate

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_run_writes_netcdf_matching_the_api(tmp_path):
    nc = tmp_path / "run.nc"
    code, out, err = run_cli(["simulate", "--sigma", "0.343", "--impacts", "500", "--out", str(nc),
                              "--restitution", "0.8", "--force", "0.005"])
    assert code == 0, err
    assert "MAX_IMPACTS" in out and "500" in out
    ds = xr.open_dataset(nc)
    ref = simulate(Parameters(restitution=0.8, force=0.005), 0.343, None, max_impacts=500)
    np.testing.assert_array_equal(ds["impact_time"].values, ref.impact_time)
    assert ds.attrs["sigma"] == 0.343 and ds.attrs["status"] == "MAX_IMPACTS"
    ds.close()


@pytest.mark.parametrize("kind", ["phase", "time", "poincare"])
def test_plots(kind, tmp_path):
    png = tmp_path / f"{kind}.png"
    code, _, err = run_cli(["simulate", "--sigma", "0.34", "--impacts", "300", "--transient", "200",
                          "--plot", kind, "--png", str(png)])
    assert code == 0, err
    assert png.stat().st_size > 5000


def test_design_file_and_t_end():
    code, out, err = run_cli(["simulate", "--design", str(EXAMPLES / "nasa_rig_order3.toml"),
                              "--sigma", "900rpm",
                              "--t-end", "50"])
    assert code == 0, err
    assert "T_END" in out


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["simulate", "--initial", "0,1.5,0,0"], "initial_state[1]"),
        (["simulate", "--initial", "0,a"], "--initial"),
        (["simulate", "--plot", "bode"], "--plot"),
        (["simulate", "--restitution", "1.5"], "restitution"),
        (["simulate", "--sigma", "-1"], "--sigma"),
        (["simulate", "--impacts", "0"], "--impacts"),
    ],
)
def test_errors_are_one_line(argv, needle):
    code, _, err = run_cli(argv)
    assert code == 2
    assert needle in err and err.count("\n") == 1
