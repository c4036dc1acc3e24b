"""Operating maps: the regions and continued curves of
:func:`tunedimpact.analysis.operating_map.operating_map`, and the brute-force map of the
``operating_point`` study drawn over the same curves.

``plot_operating_map(map)`` draws the regions as a colour map with the continued curves on
top (grazing saddle-node = the impact threshold f_cr(σ) of the paper's Fig. 6, folds,
symmetry breaking, interior-loop grazing) and the codimension-two points;
``plot_map_comparison(comparison, map)`` draws the continued and the simulated regions side
by side with the cells where they differ marked by the reason
(:func:`tunedimpact.analysis.operating_map.compare_maps`).
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from ..analysis.operating_map import REGIONS

__all__ = ["plot_map_comparison", "plot_operating_map"]

_REGION_COLOURS = ("#dfe9f5", "#b9d7a8", "#f3d7a6", "#e9a3a3")
_CURVE_STYLE = {"grazing_saddle_node": ("k", "-"), "fold": ("tab:blue", "--"),
                "symmetry_breaking": ("tab:purple", "-."), "grazing_loop": ("tab:red", ":"),
                "period_doubling": ("tab:green", "--"), "neimark_sacker": ("tab:olive", "--")}


def _regions(ax, ds: xr.Dataset, var: str, p1: str, p2: str) -> None:
    from matplotlib.colors import BoundaryNorm, ListedColormap

    cmap = ListedColormap(_REGION_COLOURS)
    norm = BoundaryNorm(np.arange(-0.5, len(REGIONS) + 0.5), cmap.N)
    ax.pcolormesh(ds[p1].values, ds[p2].values, ds[var].transpose(p2, p1).values,
                  cmap=cmap, norm=norm, shading="nearest", rasterized=True)


def _curves(ax, ds: xr.Dataset, p1: str, p2: str, legend: bool = True) -> None:
    if "curve_kind" not in ds:
        return
    seen = set()
    for i in range(ds.sizes["curve"]):
        kind = str(ds["curve_kind"].values[i])
        colour, style = _CURVE_STYLE.get(kind, ("k", "-"))
        ax.plot(ds[f"curve_{p1}"].values[i], ds[f"curve_{p2}"].values[i], style, color=colour,
                lw=1.2, label=None if kind in seen else kind.replace("_", " "))
        seen.add(kind)
    if ds.sizes.get("codim2", 0):
        ax.plot(ds[f"codim2_{p1}"].values, ds[f"codim2_{p2}"].values, "ko", ms=3,
                label="codimension-two points")
    if legend:
        ax.legend(fontsize=6, loc="upper right")


def _region_legend(ax) -> None:
    from matplotlib.patches import Patch

    handles = [Patch(color=c, label=r.replace("_", " "))
               for c, r in zip(_REGION_COLOURS, REGIONS, strict=True)]
    ax.legend(handles=handles, fontsize=6, loc="lower left")


def plot_operating_map(ds: xr.Dataset):
    """Draw an operating map: regions, continued curves and codimension-two points.

    Parameters
    ----------
    ds : xarray.Dataset
        From :func:`tunedimpact.analysis.operating_map.operating_map`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    p1, p2 = ds.attrs["parameters"].split(",")
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    _regions(ax, ds, "region", p1, p2)
    _curves(ax, ds, p1, p2)
    ax.set_xlim(float(ds[p1][0]), float(ds[p1][-1]))
    ax.set_ylim(float(ds[p2][0]), float(ds[p2][-1]))
    ax.set_xlabel(ds[p1].attrs.get("long_name", p1))
    ax.set_ylabel(ds[p2].attrs.get("long_name", p2))
    ax.set_title("operating map from continuation", fontsize=9)
    leg = ax.get_legend()
    _region_legend(ax)
    if leg is not None:
        ax.add_artist(leg)
    fig.tight_layout()
    return fig


def plot_map_comparison(comparison: xr.Dataset, continued: xr.Dataset):
    """The continued and the simulated regions side by side, over the continued curves.

    Parameters
    ----------
    comparison : xarray.Dataset
        From :func:`tunedimpact.analysis.operating_map.compare_maps`.
    continued : xarray.Dataset
        The :func:`~tunedimpact.analysis.operating_map.operating_map` it was compared with
        (for the curves).

    Returns
    -------
    matplotlib.figure.Figure
        Cells where the maps differ away from the curves are marked: × coexisting
        attractor, + long transient, ○ unexplained.
    """
    import matplotlib.pyplot as plt

    p1, p2 = continued.attrs["parameters"].split(",")
    fig, axes = plt.subplots(1, 2, figsize=(11.0, 4.4), sharey=True)
    for ax, var, title in ((axes[0], "region_continued", "from continuation"),
                           (axes[1], "region_simulated", "by simulation (study)")):
        _regions(ax, comparison, var, p1, p2)
        _curves(ax, continued, p1, p2, legend=ax is axes[0])
        ax.set_title(title, fontsize=9)
        ax.set_xlabel(continued[p1].attrs.get("long_name", p1))
        ax.set_xlim(float(comparison[p1][0]), float(comparison[p1][-1]))
        ax.set_ylim(float(comparison[p2][0]), float(comparison[p2][-1]))
    code = comparison["agreement"].transpose(p1, p2).values
    s1, s2 = np.meshgrid(comparison[p1].values, comparison[p2].values, indexing="ij")
    for value, marker in ((2, "x"), (3, "+"), (4, "o")):
        sel = code == value
        if sel.any():
            axes[1].plot(s1[sel], s2[sel], marker, color="k", ms=3, mfc="none")
    axes[0].set_ylabel(continued[p2].attrs.get("long_name", p2))
    _region_legend(axes[1])
    frac = comparison.attrs.get("agreement_fraction")
    if frac is not None:
        fig.suptitle(f"cells agreeing or within one cell of a curve: {100 * frac:.1f} %",
                     fontsize=9)
    fig.tight_layout()
    return fig
