"""Figures 2–6 of the paper: the linear (non-impacting) analysis of Section 3.

Each figure is a ``compute_figN(quick)`` returning an xarray Dataset (the plotted data, with
CF ``long_name``/``units`` attributes and the parameters in ``attrs``) and a ``plot_figN(ds)``
returning the matplotlib Figure; both are registered under the figure's number. Parameter
values are those of the captions; line styles follow the captions where they name them.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from ..analysis.linear import (
    campbell,
    critical_force,
    frequency_curves,
    no_resonance_band,
    resonance_vs_tuning,
)
from ..structures.parameters import Parameters
from . import register
from ._style import FREQUENCY, RATIO, SIGMA_LABEL, legend_outside

__all__ = [
    "PAPER",
    "compute_fig2",
    "compute_fig3",
    "compute_fig4",
    "compute_fig5",
    "compute_fig6",
    "plot_fig2",
    "plot_fig3",
    "plot_fig4",
    "plot_fig5",
    "plot_fig6",
]

#: The captions' parameter set (μ = 0.024, δ = 0.67, α = 0.84, ñ = 3.007, n = 3).
PAPER = Parameters(mass_ratio=0.024, alpha=0.84, delta=0.67, tuning=3.007, order=3)
FIGSIZE = (7.6, 4.2)  # room for the legend right of the axes

# Caption line styles (Fig. 2, reused for the ratios in Fig. 3).
STYLE = {"omega11": "--", "omega22": "-.", "omega1": "-", "omega2": ":"}
FIG6_TUNINGS = {2.993: "--", 3.0: "-", 3.007: ":"}


def _new_figure():
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=FIGSIZE, layout="constrained")
    return fig, ax


def _sigma(quick: bool, hi: float, n_full: int = 2001, n_quick: int = 201) -> np.ndarray:
    return np.linspace(0.0, hi, n_quick if quick else n_full)


# -- Figure 2: natural frequencies ---------------------------------------------------------
def compute_fig2(quick: bool = False) -> xr.Dataset:
    """ω₁, ω₂, ω₁₁, ω₂₂ over σ in [0, 1] for the caption's parameters.

    Parameters
    ----------
    quick : bool
        Coarser grid (for tests and previews).

    Returns
    -------
    xarray.Dataset
    """
    ds = frequency_curves(PAPER, _sigma(quick, 1.0))
    return ds[["omega1", "omega2", "omega11", "omega22"]]


def plot_fig2(ds: xr.Dataset):
    """Fig. 2: ω₁₁ dashed, ω₂₂ dash-dot, ω₁ solid, ω₂ dotted.

    Parameters
    ----------
    ds : xarray.Dataset
        The data of the matching ``compute`` function.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = _new_figure()
    sig = ds["sigma"].values
    labels = {
        "omega11": "ω₁₁ (absorber locked)",
        "omega22": "ω₂₂ = ñσ (blade locked)",
        "omega1": "ω₁ (in-phase)",
        "omega2": "ω₂ (out-of-phase)",
    }
    for key in ("omega11", "omega22", "omega1", "omega2"):
        ax.plot(sig, ds[key].values, STYLE[key], color="k", lw=1.3, label=labels[key], gid=key)
    ax.set_xlabel(SIGMA_LABEL)
    ax.set_ylabel(f"natural frequency ω {FREQUENCY}")
    ax.set_xlim(sig[0], sig[-1])
    ax.set_ylim(0.0, None)
    legend_outside(ax)
    ax.set_title(_caption(ds, "Fig. 2  natural frequencies"), fontsize=9)
    return fig


# -- Figure 3: modal ratios ----------------------------------------------------------------
def compute_fig3(quick: bool = False) -> xr.Dataset:
    """Modal ratios r₁, r₂ and the locked-mode references r₁₁, r₂₂ over σ in [0, 1].

    Parameters
    ----------
    quick : bool
        Coarser grid (for tests and previews).

    Returns
    -------
    xarray.Dataset
    """
    ds = frequency_curves(PAPER, _sigma(quick, 1.0))
    return ds[["r1", "r2", "r11", "r22"]]


def plot_fig3(ds: xr.Dataset):
    """Fig. 3: same styles as Fig. 2 (r₁₁ dashed, r₂₂ dash-dot, r₁ solid, r₂ dotted).

    Parameters
    ----------
    ds : xarray.Dataset
        The data of the matching ``compute`` function.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = _new_figure()
    sig = ds["sigma"].values
    spec = {
        "r11": ("omega11", "r₁₁ (ω₁₁ mode, μ → 0)"),
        "r22": ("omega22", "r₂₂ = 0 (blade locked)"),
        "r1": ("omega1", "r₁ (in-phase)"),
        "r2": ("omega2", "r₂ (out-of-phase)"),
    }
    for key, (style_key, label) in spec.items():
        ax.plot(sig, ds[key].values, STYLE[style_key], color="k", lw=1.3, label=label, gid=key)
    ax.set_xlabel(SIGMA_LABEL)
    ax.set_ylabel(f"modal ratio rᵢ = (x/y)ᵢ = (θ/ψ)ᵢ {RATIO}")
    ax.set_xlim(sig[0], sig[-1])
    legend_outside(ax)
    ax.set_title(_caption(ds, "Fig. 3  modal amplitude ratios"), fontsize=9)
    return fig


# -- Figure 4: Campbell diagram ------------------------------------------------------------
def compute_fig4(quick: bool = False) -> xr.Dataset:
    """Bare blade (μ = 0, δ = 0.67): ω₁₁ = √(1 + δσ²) and order lines n = 1…4, σ in [0, 0.5].

    Parameters
    ----------
    quick : bool
        Coarser grid (for tests and previews).

    Returns
    -------
    xarray.Dataset
    """
    p = PAPER.replace(mass_ratio=0.0)
    ds = campbell(p, _sigma(quick, 0.5), orders=(1, 2, 3, 4))
    ds = ds[["omega11", "excitation", "resonance_sigma", "resonance_omega"]]
    # With the absorber removed only the blade frequency is plotted; σ_r outside the plotted
    # range (n = 1, 2) stays in the data.
    return ds


def plot_fig4(ds: xr.Dataset):
    """Fig. 4: ω₁₁ solid, order lines nσ dashed (grey), resonances marked.

    Parameters
    ----------
    ds : xarray.Dataset
        The data of the matching ``compute`` function.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = _new_figure()
    sig = ds["sigma"].values
    ax.plot(
        sig, ds["omega11"].values, "-", color="k", lw=1.6, label="ω₁₁ = √(1 + δσ²)", gid="omega11"
    )
    for n in ds["order"].values:
        line = ds["excitation"].sel(order=n).values
        ax.plot(sig, line, "--", color="0.45", lw=1.0, gid=f"order{n:g}")
        # Label each order line where it leaves the axes.
        top = 1.45
        x_lab = min(sig[-1], top / n) * 0.97
        ax.annotate(f"n = {n:g}", (x_lab, n * x_lab), fontsize=8, ha="right", va="bottom")
        sr = float(ds["resonance_sigma"].sel(order=n))
        if np.isfinite(sr) and sr <= sig[-1]:
            ax.plot([sr], [n * sr], "o", color="k", ms=4, gid=f"resonance{n:g}")
    ax.set_xlabel(SIGMA_LABEL)
    ax.set_ylabel(f"frequency ω {FREQUENCY}")
    ax.set_xlim(sig[0], sig[-1])
    ax.set_ylim(0.0, 1.6)
    ax.plot([], [], "--", color="0.45", label="order lines nσ")
    ax.plot([], [], "o", color="k", ms=4, label="resonance nσ = ω₁₁")
    legend_outside(ax)
    ax.set_title(f"Fig. 4  Campbell diagram of the bare blade (μ = 0, δ = {ds.attrs['delta']:g})",
                 fontsize=9)
    return fig


# -- Figure 5: resonance frequency versus tuning ----------------------------------------
def compute_fig5(quick: bool = False) -> xr.Dataset:
    """ω_r(ñ) for n = 3, ñ in [2.8, 3.2], with the no-resonance band in ``attrs``.

    Parameters
    ----------
    quick : bool
        Coarser grid (for tests and previews).

    Returns
    -------
    xarray.Dataset
    """
    nt = np.linspace(2.8, 3.2, 401 if quick else 4001)
    ds = resonance_vs_tuning(PAPER, nt)
    band = [b for b in no_resonance_band(PAPER) if b[1] >= nt[0] and b[0] <= nt[-1]]
    ds.attrs["band_lower"] = band[0][0] if band else np.nan
    ds.attrs["band_upper"] = band[0][1] if band else np.nan
    return ds


def plot_fig5(ds: xr.Dataset):
    """Fig. 5: ω_r versus ñ; solid where the in-phase mode resonates, dotted for out-of-phase.

    Parameters
    ----------
    ds : xarray.Dataset
        The data of the matching ``compute`` function.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = _new_figure()
    nt = ds["tuning"].values
    wr = ds["omega_r"].values
    br = ds["branch"].values
    for b, style, label in ((1, "-", "in-phase mode (ω₁)"), (2, ":", "out-of-phase mode (ω₂)")):
        y = np.where(br == b, wr, np.nan)
        ax.plot(nt, y, style, color="k", lw=1.5, label=label, gid=f"branch{b}")
    lo, hi = ds.attrs["band_lower"], ds.attrs["band_upper"]
    if np.isfinite(lo):
        ax.axvspan(lo, hi, color="0.88", lw=0, label=f"no resonance: {lo:.4f} ≤ ñ ≤ {hi:.4f}")
    ax.axvline(ds.attrs["excitation_order"], color="0.5", lw=0.8, ls="-.", gid="order")
    ax.set_xlabel(f"absorber tuning order ñ {RATIO}")
    ax.set_ylabel(f"resonance frequency ω_r = nσ_r {FREQUENCY}")
    ax.set_xlim(nt[0], nt[-1])
    ax.set_ylim(0.0, 2.5)
    legend_outside(ax)
    ax.set_title(
        _caption(ds, "Fig. 5  resonance frequency versus tuning", tuning=False), fontsize=9
    )
    return fig


# -- Figure 6: critical force --------------------------------------------------------------
def compute_fig6(quick: bool = False) -> xr.Dataset:
    """f_cr(σ) for ñ = 2.993, 3, 3.007 (dimension ``tuning``), σ in [0, 0.6].

    Parameters
    ----------
    quick : bool
        Coarser grid (for tests and previews).

    Returns
    -------
    xarray.Dataset
    """
    sig = _sigma(quick, 0.6, n_full=6001, n_quick=601)
    tunings = np.array(list(FIG6_TUNINGS))
    fcr = np.stack([critical_force(PAPER.replace(tuning=float(t)), sig) for t in tunings])
    attrs = PAPER.to_attrs()
    del attrs["tuning"], attrs["gamma"]
    return xr.Dataset(
        {
            "f_cr": (
                ("tuning", "sigma"),
                fcr,
                {"long_name": "critical force f_cr (impacts must occur above)", "units": "1"},
            )
        },
        coords={
            "tuning": ("tuning", tunings, {"long_name": "absorber tuning order ñ", "units": "1"}),
            "sigma": ("sigma", sig, {"long_name": "rotor speed σ = Ω/ω₀", "units": "1"}),
        },
        attrs={**attrs, "title": "Critical force versus rotor speed"},
    )


def plot_fig6(ds: xr.Dataset):
    """Fig. 6: ñ = 2.993 dashed, 3 solid, 3.007 dotted.

    Parameters
    ----------
    ds : xarray.Dataset
        The data of the matching ``compute`` function.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = _new_figure()
    sig = ds["sigma"].values
    for t in ds["tuning"].values:
        style = FIG6_TUNINGS[min(FIG6_TUNINGS, key=lambda k: abs(k - t))]
        ax.plot(
            sig,
            ds["f_cr"].sel(tuning=t).values,
            style,
            color="k",
            lw=1.4,
            label=f"ñ = {t:g}",
            gid=f"tuning{t:g}",
        )
    ax.set_xlabel(SIGMA_LABEL)
    ax.set_ylabel(f"critical force f_cr {RATIO}")
    ax.set_xlim(sig[0], sig[-1])
    ax.set_ylim(0.0, 0.01)
    legend_outside(ax)
    a = ds.attrs
    ax.set_title(
        f"Fig. 6  f_cr (μ = {a['mass_ratio']:g}, δ = {a['delta']:g}, α = {a['alpha']:g}, "
        f"n = {a['order']:g}, undamped)",
        fontsize=9,
    )
    return fig


def _caption(ds: xr.Dataset, head: str, tuning: bool = True) -> str:
    a = ds.attrs
    parts = [f"μ = {a['mass_ratio']:g}", f"δ = {a['delta']:g}", f"α = {a['alpha']:g}"]
    parts.append(f"ñ = {a['tuning']:g}" if tuning else f"n = {a['order']:g}")
    return f"{head}  ({', '.join(parts)})"


register(2, "Natural frequencies versus rotor speed")(compute_fig2, plot_fig2)
register(3, "Modal amplitude ratios versus rotor speed")(compute_fig3, plot_fig3)
register(4, "Campbell diagram of the bare blade")(compute_fig4, plot_fig4)
register(5, "Resonance frequency versus absorber tuning")(compute_fig5, plot_fig5)
register(6, "Critical force for impacts versus rotor speed")(compute_fig6, plot_fig6)
