"""Figures of a bladed disk: Campbell diagram, ZZENF diagram, blade × speed response map and
the amplification factor against the mistuning level (its percentiles, or its distribution
per model).

Each ``plot_*`` takes the Dataset of the matching analysis in
:mod:`tunedimpact.analysis.cyclic` (the plotted data, with CF attributes) and returns a
Matplotlib Figure; :func:`response_map` computes the map's data.
"""

from __future__ import annotations

import textwrap

import numpy as np
import xarray as xr

from .._labels import cf_variable
from ..analysis.cyclic import disk_response
from ..structures import Structure
from ..structures.parameters import ParameterError, check_sigma
from ._style import FREQUENCY, RATIO, SIGMA_LABEL, legend_outside

__all__ = ["plot_amplification", "plot_amplification_distribution", "plot_disk_campbell",
           "plot_response_map", "plot_zzenf", "response_map"]

FIGSIZE = (7.6, 4.2)


def _new_figure():
    import matplotlib.pyplot as plt

    return plt.subplots(figsize=FIGSIZE, layout="constrained")


def plot_disk_campbell(ds: xr.Dataset):
    """Campbell diagram of a tuned disk: ω(σ) of every nodal diameter, the engine-order
    lines nσ, and a marker where order n meets the nodal diameter it excites.

    Parameters
    ----------
    ds : xarray.Dataset
        From :func:`tunedimpact.analysis.cyclic.cyclic_campbell`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib as mpl

    fig, ax = _new_figure()
    sig = ds["sigma"].values
    nh = ds.sizes["harmonic"]
    cmap = mpl.colormaps["viridis"]
    for h in range(nh):
        colour = cmap(h / max(nh - 1, 1))
        for f in range(ds.sizes["family"]):
            ax.plot(sig, ds["omega"].values[:, h, f], color=colour, lw=1.0,
                    label=f"h = {h}" if f == 0 and (nh <= 8 or h in (0, nh - 1)) else None)
    for i, n in enumerate(ds["order"].values):
        ax.plot(sig, ds["excitation"].values[i], "k--", lw=0.8)
        hx = int(ds["excited_harmonic"].values[i])
        r = ds["resonance_sigma"].values[i]
        r = r[np.isfinite(r) & (r <= sig[-1])]
        ax.plot(r, n * r, "o", mfc="none", mec="C3", ms=6,
                label=f"n = {n:g} on h = {hx}" if r.size else None)
    top = float(np.nanmax(ds["omega"].values)) * 1.05
    for n in ds["order"].values:  # label each order line where it leaves the axes
        end = min(sig[-1], top / n) if n > 0 else sig[-1]
        ax.annotate(f"{n:g}σ", (end, n * end), fontsize=7, xytext=(2, -8),
                    textcoords="offset points", annotation_clip=False)
    ax.set_ylim(0.0, top)
    ax.set_xlim(sig[0], sig[-1])
    ax.set_xlabel(SIGMA_LABEL)
    ax.set_ylabel(f"frequency ω {FREQUENCY}")
    ax.set_title(f"Campbell diagram, N = {ds.attrs.get('n_blades', '?')} blades", fontsize=9)
    legend_outside(ax)
    return fig


def plot_zzenf(ds: xr.Dataset):
    """ZZENF (zig-zag) diagram: frequency vs nodal diameter at one speed, with the engine
    orders nσ placed on the nodal diameter each excites (the zig-zag line).

    Parameters
    ----------
    ds : xarray.Dataset
        From :func:`tunedimpact.analysis.cyclic.zzenf`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = _new_figure()
    h = ds["harmonic"].values
    for f in range(ds.sizes["family"]):
        ax.plot(h, ds["omega"].values[:, f], "o-", ms=4, label=f"family {f + 1}")
    hx = ds["excited_harmonic"].values
    ex = ds["excitation"].values
    ax.plot(hx, ex, color="0.4", lw=0.8, ls="--", marker="x", label="engine orders nσ")
    for n, x, y in zip(ds["order"].values, hx, ex, strict=True):
        ax.annotate(f"{n:g}", (x, y), fontsize=7, xytext=(3, 2), textcoords="offset points")
    ax.set_ylim(0.0, 1.1 * max(float(np.nanmax(ds["omega"].values)), float(ex.max())))
    ax.set_xticks(h)
    ax.set_xlabel(f"nodal diameter h {RATIO}")
    ax.set_ylabel(f"frequency ω {FREQUENCY}")
    ax.set_title(f"ZZENF diagram at σ = {ds.attrs.get('sigma', float('nan')):g}, "
                 f"N = {ds.attrs.get('n_blades', '?')}", fontsize=9)
    legend_outside(ax)
    return fig


def response_map(disk: Structure, sigma, *, locked: bool = False) -> xr.Dataset:
    """|x_j|(σ) of every blade of a (mistuned) disk, for :func:`plot_response_map`.

    Parameters
    ----------
    disk : Structure
        From :func:`tunedimpact.structures.bladed_disk`.
    sigma : array_like
        σ > 0, one-dimensional.
    locked : bool
        Absorbers held (as :func:`tunedimpact.analysis.cyclic.disk_response`).

    Returns
    -------
    xarray.Dataset
        ``blade_amplitude`` (``sigma``, ``blade``) in ψ₀.
    """
    if not isinstance(disk, Structure) or disk.attrs.get("structure") != "bladed_disk":
        raise ParameterError("disk", type(disk).__name__, "a Structure built by bladed_disk",
                             problem="has the wrong type")
    sig = np.atleast_1d(check_sigma(sigma, positive=True))
    s = int(disk.attrs["sector_dof"])
    z = disk_response(disk, sig, locked=locked)[0]
    x = np.abs(z if locked else z[:, int(disk.attrs["blade_coordinate"])::s])
    return xr.Dataset(
        {"blade_amplitude": cf_variable(x, ("sigma", "blade"), "blade amplitude |x_j|",
                                        units="psi0")},
        coords={"sigma": cf_variable(sig, ("sigma",), "rotor speed σ = Ω/ω₀"),
                "blade": cf_variable(np.arange(x.shape[1]), ("blade",), "blade j")},
        attrs={"title": disk.title, "locked": int(locked)})


def plot_response_map(ds: xr.Dataset):
    """Blade × speed map of the blade amplitudes (localisation shows as a few bright rows).

    Parameters
    ----------
    ds : xarray.Dataset
        From :func:`response_map`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = _new_figure()
    sig = ds["sigma"].values
    x = ds["blade_amplitude"].values
    im = ax.pcolormesh(sig, ds["blade"].values, x.T, shading="nearest", cmap="magma")
    fig.colorbar(im, ax=ax, label="|x_j| [ψ₀]")
    ax.set_xlabel(SIGMA_LABEL)
    ax.set_ylabel(f"blade j {RATIO}")
    ax.set_title(textwrap.fill(ds.attrs.get("title", ""), 90), fontsize=8)
    return fig


def plot_amplification(ds: xr.Dataset):
    """Amplification factor vs mistuning level: median, 95 %, 99 % and largest sample, and
    Whitehead's bound (1 + √N)/2.

    Parameters
    ----------
    ds : xarray.Dataset
        From :func:`tunedimpact.analysis.cyclic.mistuning_study`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = _new_figure()
    lv = ds["level"].values
    a = ds["amplification"].values  # (level, sample)
    for q, style in ((50, "-"), (95, "--"), (99, ":")):
        ax.plot(lv, np.percentile(a, q, axis=1), "k" + style, label=f"{q} %")
    ax.plot(lv, a.max(axis=1), "C3o", ms=4, label="largest sample")
    ax.axhline(ds.attrs["whitehead_bound"], color="C0", lw=1.0,
               label=f"Whitehead (1 + √N)/2 = {ds.attrs['whitehead_bound']:.3g}")
    ax.set_xlabel(f"mistuning level of {ds.attrs.get('field', '?')} {RATIO}")
    ax.set_ylabel(f"amplification factor {RATIO}")
    ax.set_title(f"N = {ds.attrs.get('n_blades', '?')}, "
                 f"{'absorbers locked' if ds.attrs.get('locked') else 'absorbers free'}, "
                 f"{ds.sizes['sample']} samples per level", fontsize=9)
    legend_outside(ax)
    return fig


def plot_amplification_distribution(ds: xr.Dataset):
    """The distribution of the amplification factor over the samples at each mistuning
    level, per model (absorbers locked, free, impacting): one violin per level and model,
    with the 50/95/99 % percentiles marked, and Whitehead's bound (1 + √N)/2 of the locked
    model.

    Parameters
    ----------
    ds : xarray.Dataset
        A ``disk_mistuning`` study (``amplification_<model>`` on a level dimension such as
        ``mistuning_stiffness`` and ``sample``; :func:`tunedimpact.studies.study.open_study`)
        or a :func:`tunedimpact.analysis.cyclic.mistuning_study` result (``amplification``
        on ``level``, ``sample``).

    Returns
    -------
    matplotlib.figure.Figure
    """
    models = [m for m in ("locked", "free", "impacting") if f"amplification_{m}" in ds]
    if models:
        arrays = {m: ds[f"amplification_{m}"] for m in models}
    elif "amplification" in ds:
        m = "locked" if ds.attrs.get("locked") else "free"
        arrays = {m: ds["amplification"]}
    else:
        raise ParameterError("ds", list(ds.data_vars)[:6], "a Dataset with amplification "
                             "variables (a disk_mistuning study or mistuning_study)")
    first = next(iter(arrays.values()))
    if "sample" not in first.dims or first.ndim > 2:
        raise ParameterError("ds", dict(first.sizes), "amplification on (level, sample)")
    level_dim = next((d for d in first.dims if d != "sample"), None)
    levels = (np.asarray(ds[level_dim].values, dtype=float) if level_dim is not None
              else np.array([0.0]))
    fig, ax = _new_figure()
    # categorical positions: the levels need not be evenly spaced
    width = 0.8 / len(arrays)
    for i, (m, a) in enumerate(arrays.items()):
        vals = a.transpose(..., "sample").values.reshape(levels.size, -1)
        pos = np.arange(levels.size) + (i - (len(arrays) - 1) / 2) * width
        good = [v[np.isfinite(v)] for v in vals]
        keep = [k for k, v in enumerate(good) if v.size]
        if not keep:
            continue
        parts = ax.violinplot([good[k] for k in keep], positions=pos[keep], widths=width,
                              showextrema=False)
        for body in parts["bodies"]:
            body.set_facecolor(f"C{i}")
            body.set_alpha(0.35)
        ax.plot([], [], "s", color=f"C{i}", alpha=0.5, label=f"absorbers {m}")
        for q, mk in ((50, "_"), (95, "x"), (99, "+")):
            ax.plot(pos[keep], [np.percentile(good[k], q) for k in keep], mk, color=f"C{i}",
                    ms=9 if q == 50 else 6)
        ax.plot(pos[keep], [good[k].max() for k in keep], ".", color=f"C{i}", ms=5)
    for mk, what in (("_", "median"), ("x", "95 %"), ("+", "99 %"), (".", "largest")):
        ax.plot([], [], mk, color="0.3", label=what)
    ax.set_xticks(np.arange(levels.size), [f"{v:g}" for v in levels])
    n = ds.attrs.get("n_blades", ds.attrs.get("structure_n_blades"))
    if n is not None:
        bound = 0.5 * (1.0 + np.sqrt(float(n)))
        ax.axhline(bound, color="0.3", lw=0.9, ls="--",
                   label=f"Whitehead (1 + √N)/2 = {bound:.3g} (locked)")
    ax.axhline(1.0, color="0.6", lw=0.6)
    ax.set_xlabel(f"mistuning level {RATIO}" if level_dim is None
                  else f"{level_dim.replace('_', ' ')} {RATIO}")
    ax.set_ylabel(f"amplification factor {RATIO}")
    ax.set_title(f"Amplification factor over {first.sizes['sample']} mistuning samples per "
                 "level", fontsize=9)
    legend_outside(ax)
    return fig
