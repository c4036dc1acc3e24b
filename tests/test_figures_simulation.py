"""Figures 7, 9 and 10 (quick mode): files, data and labelled axes."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest
import xarray as xr

from tunedimpact.figures import FIGURES, make_figure
from tunedimpact.figures.simulation import FIG9_SIGMAS


@pytest.mark.parametrize("number", [7, 9, 10])
def test_make_figure_writes_files(number, tmp_path):
    paths = make_figure(number, tmp_path, quick=True)
    assert sorted(p.name for p in paths) == sorted(f"fig{number}.{e}" for e in ("png", "pdf", "nc"))
    ds = xr.open_dataset(tmp_path / f"fig{number}.nc")
    assert ds.attrs["tuning"] == 3.007 and ds.attrs["order"] == 3.0
    ds.close()


def test_fig7_data_inside_stops_and_labelled():
    spec = FIGURES["7"]
    ds = spec.compute(quick=True)
    assert ds.attrs["restitution"] == 0.5 and ds.attrs["zeta1"] == 0.01
    assert np.all(np.abs(ds["y"]) <= 1 + 1e-12)
    fig = spec.plot(ds)
    labels = [(a.get_xlabel(), a.get_ylabel()) for a in fig.axes]
    assert labels == [("blade angle x [ψ₀]", "blade velocity ẋ [ψ₀ω₀]"),
                      ("absorber angle y [ψ₀]", "absorber velocity ẏ [ψ₀ω₀]")]
    plt.close(fig)


def test_fig9_six_panels():
    spec = FIGURES["9"]
    ds = spec.compute(quick=True)
    np.testing.assert_array_equal(ds["sigma"].values, FIG9_SIGMAS)
    assert np.all(np.abs(ds["y"]) <= 1 + 1e-12)
    fig = spec.plot(ds)
    assert len(fig.axes) == 6
    assert all(a.get_ylabel() == "absorber velocity ẏ [ψ₀ω₀]" for a in fig.axes)
    # Every entry of the shared legend is told apart by its style, so a reader can tell a
    # stable physical orbit from a stable penetrating one.
    (legend,) = fig.legends
    styles = [(h.get_linestyle(), matplotlib.colors.to_hex(h.get_color()))
              for h in legend.legend_handles]
    assert len(set(styles)) == len(styles)
    plt.close(fig)


def test_fig10_section_at_upper_stop():
    spec = FIGURES["10"]
    ds = spec.compute(quick=True)
    assert ds.attrs["sigma"] == 0.343
    assert ds.sizes["impact"] > 100
    assert np.all((ds["t0"] >= 0) & (ds["t0"] < ds.attrs["forcing_period"]))
    assert np.all(ds["ydot"] <= 0)  # rebounds from y = +1 point inward
    fig = spec.plot(ds)
    assert [a.get_xlabel() for a in fig.axes] == [
        "time τ = ω₀t [1/ω₀]", "blade angle x at impact [ψ₀]", "impact time τ₀ mod 2π/ω [1/ω₀]"]
    plt.close(fig)
