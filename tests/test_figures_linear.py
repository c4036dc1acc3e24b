"""Figures 2–6: files are written and the line styles follow the captions."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest
import xarray as xr

from tunedimpact.analysis.linear import no_resonance_band
from tunedimpact.figures import FIGURES, make_figure
from tunedimpact.structures.parameters import Parameters


@pytest.mark.parametrize("number", [2, 3, 4, 5, 6])
def test_make_figure_writes_files(number, tmp_path):
    paths = make_figure(number, tmp_path, quick=True)
    names = sorted(p.name for p in paths)
    assert names == sorted(f"fig{number}.{ext}" for ext in ("png", "pdf", "nc"))
    for p in paths:
        assert p.stat().st_size > 1000
    ds = xr.open_dataset(tmp_path / f"fig{number}.nc")
    assert ds.attrs["mass_ratio"] in (0.024, 0.0)
    ds.close()


def _styles(number):
    spec = FIGURES[str(number)]
    fig = spec.plot(spec.compute(quick=True))
    ax = fig.axes[0]
    styles = {ln.get_gid(): ln.get_linestyle() for ln in ax.get_lines() if ln.get_gid()}
    labels = (ax.get_xlabel(), ax.get_ylabel())
    legend = ax.get_legend()
    size = tuple(fig.get_size_inches())
    plt.close(fig)
    return styles, labels, legend, size


def test_fig2_styles():
    styles, labels, legend, _ = _styles(2)
    assert styles == {"omega11": "--", "omega22": "-.", "omega1": "-", "omega2": ":"}
    assert "σ" in labels[0] and "ω" in labels[1] and legend is not None


def test_fig3_styles():
    styles, labels, legend, _ = _styles(3)
    assert styles == {"r11": "--", "r22": "-.", "r1": "-", "r2": ":"}
    assert "σ" in labels[0] and "r" in labels[1] and legend is not None


def test_fig4_campbell():
    styles, labels, legend, _ = _styles(4)
    assert styles["omega11"] == "-"
    assert all(styles[f"order{n}"] == "--" for n in (1, 2, 3, 4))
    # only orders 3 and 4 resonate within σ <= 0.5 (Section 3.1)
    assert {"resonance3", "resonance4"} <= set(styles) and "resonance2" not in styles
    assert "σ" in labels[0] and legend is not None


def test_fig5_gap():
    styles, labels, _legend, _ = _styles(5)
    assert styles["branch1"] == "-" and styles["branch2"] == ":"
    assert "ñ" in labels[0] and "ω_r" in labels[1]
    ds = FIGURES["5"].compute(quick=True)
    lo, hi = no_resonance_band(Parameters())[-1]
    assert ds.attrs["band_lower"] == lo and ds.attrs["band_upper"] == hi
    inside = (ds.tuning > lo) & (ds.tuning < hi)
    assert np.all(np.isnan(ds.omega_r.values[inside.values]))
    assert np.all(np.isfinite(ds.omega_r.values[(ds.tuning > 3.0).values]))


def test_fig6_styles():
    styles, labels, legend, _ = _styles(6)
    assert styles == {"tuning2.993": "--", "tuning3": "-", "tuning3.007": ":"}
    assert "f_cr" in labels[1] and "σ" in labels[0] and legend is not None


def test_consistent_size():
    sizes = {_styles(n)[3] for n in (2, 3, 4, 5, 6)}
    assert len(sizes) == 1
