"""Figure 8 of the paper (symmetric impacting response through resonance) and the predicted
orbit overlay for Figure 9's phase planes.

``compute_fig8(quick)`` returns the :func:`tunedimpact.analysis.orbits.response_curve` Dataset with the
located bifurcations added on an ``event`` dimension; ``plot_fig8(ds)`` draws the four panels:
stable physical orbits solid, unstable dashed, neutral (e = 1 undamped: multipliers on the
unit circle to their computed accuracy) dotted, the part of a branch that violates
non-penetration (Eq. 16) in a pale colour, the absorber-locked linear reference dotted, and
the located bifurcations marked.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from ..analysis.orbits import bifurcations_dataset, locate_bifurcations, orbit_curve, response_curve
from ..structures.parameters import Parameters
from . import register
from ._style import ANGLE, SIGMA_LABEL, VELOCITY, case_text, legend_outside, unit_suffix

__all__ = ["FIG8", "compute_fig8", "plot_fig8", "plot_orbit_overlay", "plot_structure_response"]

#: Caption of Fig. 8 (and Fig. 9): δ = 0.67, α = 0.84, e = 0.8, μ = 0.024, ñ = 3.007,
#: f = 0.005, n = 3; no damping is stated.
FIG8 = Parameters(mass_ratio=0.024, alpha=0.84, delta=0.67, tuning=3.007, order=3,
                  restitution=0.8, force=0.005)

_MARKERS = {"grazing_saddle_node": "v", "grazing_loop": "o", "fold": "s",
            "symmetry_breaking": "D", "period_doubling": "^", "neimark_sacker": "*"}


def compute_fig8(quick: bool = False) -> xr.Dataset:
    """Symmetric orbits for σ in [0.30, 0.40] (2,000 points; 400 when ``quick``).

    Parameters
    ----------
    quick : bool
        Coarser σ grid.

    Returns
    -------
    xarray.Dataset
        :func:`~tunedimpact.analysis.orbits.response_curve` variables plus the bifurcation table
        (``event_kind``, ``event_sigma``, ``event_branch``) on dimension ``event``.
    """
    sig = np.linspace(0.30, 0.40, 400 if quick else 2000)
    ds = response_curve(FIG8, sig)
    ev = bifurcations_dataset(locate_bifurcations(FIG8, sig, curve=ds))
    for name in ("kind", "sigma", "branch"):
        ds[f"event_{name}"] = ev[name]
    ds.attrs["title"] = "Fig. 8: symmetric impacting response near resonance"
    return ds


def _split(ds: xr.Dataset, var: str, br: int, transform=None):
    y = ds[var].values[:, br]
    if transform is not None:
        with np.errstate(divide="ignore", invalid="ignore"):
            y = transform(y)
    phys = ds["physical"].values[:, br] == 1
    stab = ds["stable"].values[:, br] == 1
    neut = (ds["neutral"].values[:, br] == 1) if "neutral" in ds else np.zeros_like(stab)
    sign = ds["sign_ok"].values[:, br] == 1
    return (np.where(phys & stab, y, np.nan), np.where(phys & ~stab & ~neut, y, np.nan),
            np.where(phys & neut, y, np.nan), np.where(sign & ~phys, y, np.nan), y)


def plot_fig8(ds: xr.Dataset):
    """Draw Fig. 8 (a) log₁₀|x₀|, (b) ẋ₀, (c) ẏ₀, (d) forcing phase nστ₀ at the impact.

    Parameters
    ----------
    ds : xarray.Dataset
        From :func:`compute_fig8`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(10.5, 6.5), layout="constrained", sharex=True)
    sig = ds["sigma"].values
    panels = [
        ("x0", lambda v: np.log10(np.abs(v)), f"(a) log₁₀|x| at impact, x in {ANGLE}"),
        ("xdot0", None, f"(b) ẋ at impact {VELOCITY}"),
        ("ydot0", None, f"(c) ẏ just after impact {VELOCITY}"),
        ("phase", None, "(d) forcing phase nστ₀ [rad]"),
    ]
    seen: set[str] = set()
    for ax, (var, tr, label) in zip(axes.flat, panels, strict=True):
        for br in range(ds.sizes["branch"]):
            stable, unstable, neutral, penetrating, full = _split(ds, var, br, tr)
            if all(np.all(np.isnan(v)) for v in (stable, unstable, neutral, penetrating)):
                continue
            ax.plot(sig, stable, "-", color="C0", lw=1.4,
                    label="stable" if br == 0 else None)
            ax.plot(sig, unstable, "--", color="C3", lw=1.2,
                    label="unstable" if br == 0 else None)
            if np.isfinite(neutral).any():
                ax.plot(sig, neutral, ":", color="C2", lw=1.4, gid="neutral",
                        label="neutral (|μ| = 1)" if "neutral" not in seen else None)
                seen.add("neutral")
            ax.plot(sig, penetrating, "-", color="0.7", lw=1.0,
                    label="penetrating (Eq. 16 fails)" if br == 0 else None)
            for k in range(ds.sizes.get("event", 0)):
                kind = str(ds["event_kind"].values[k])
                b = int(ds["event_branch"].values[k])
                if b != br and b != -1:
                    continue
                s = float(ds["event_sigma"].values[k])
                yv = np.interp(s, sig, np.nan_to_num(full, nan=np.nan))
                lab = kind.replace("_", " ")
                show = var == "x0" and lab not in seen
                seen.add(lab)
                ax.plot([s], [yv], _MARKERS.get(kind, "x"), color="k", ms=5, mfc="none",
                        label=lab if show else None)
        if var == "x0":
            with np.errstate(divide="ignore"):
                ax.plot(sig, np.log10(ds["X_locked"].values), ":", color="k", lw=1.2,
                        label="absorber locked (linear)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    # One legend for all panels, right of the grid, collected from every panel (a neutral
    # stretch may show only in some).
    handles: dict = {}
    for ax in axes.flat:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(lab, h)
    labels = list(handles)
    legend_outside(axes[0, 1], handles=[handles[k] for k in labels], labels=labels)
    for ax in axes[1]:
        ax.set_xlabel(SIGMA_LABEL)
    periods = sorted({int(v) for v in ds["period_n"].values}) if "period_n" in ds.coords else [1]
    fig.suptitle("Symmetric impacting orbits (N = "
                 f"{', '.join(map(str, periods))}): {case_text(ds.attrs)}", fontsize=10)
    return fig


def plot_orbit_overlay(ax, params: Parameters, sigma: float, *, branch: int = 0,
                       period: int = 1, **line_kw):
    """Overlay the predicted symmetric orbit's (y, ẏ) cycle on a phase-plane axis (Fig. 9).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Axis of a simulated (y, ẏ) phase plane.
    params : Parameters
    sigma : float
        σ > 0.
    branch : int
        Root of the matching conditions (0: larger impact speed).
    period : int
        Odd N.
    **line_kw
        Passed to ``ax.plot`` (default: thin dashed black).

    Returns
    -------
    xarray.Dataset
        The curve drawn (:func:`tunedimpact.analysis.orbits.orbit_curve`).
    """
    ds = orbit_curve(params, sigma, branch=branch, period=period)
    kw = {"ls": "--", "color": "k", "lw": 0.8, "label": "predicted symmetric orbit"}
    kw.update(line_kw)
    ax.plot(ds["y"].values, ds["ydot"].values, **kw)
    return ds


def plot_structure_response(structure, ds: xr.Dataset, coordinate: int | str | None = None,
                            ax=None):
    """Peak of one coordinate of a structure's symmetric orbits versus σ (as Fig. 8 (a)).

    Stable physical orbits solid, unstable or penetrating ones dotted, the non-impacting
    response dashed where it stays inside the stops; the axes are labelled by the
    structure's own coordinate names and units (:meth:`Structure.label`).

    Parameters
    ----------
    structure : Structure
        The structure the curve was computed for (names and units).
    ds : xarray.Dataset
        :func:`tunedimpact.analysis.orbits.response_curve` of ``structure`` at one force.
    coordinate : int or str, optional
        Which coordinate, by index or name (default: the first without stops, else the
        constrained one).
    ax : matplotlib Axes, optional
        Where to draw (default: a new figure).

    Returns
    -------
    matplotlib.axes.Axes
    """
    import matplotlib.pyplot as plt

    from ..structures.parameters import ParameterError

    if "peak" not in ds or "force" in ds.dims:
        raise ParameterError("ds", "<dataset>", "a structure's response_curve at one force")
    names = list(structure.names)
    if coordinate is None:
        k = structure.free[0] if structure.free else structure.constrained[0]
    elif isinstance(coordinate, str) and coordinate in names:
        k = names.index(coordinate)
    elif (isinstance(coordinate, int | np.integer) and not isinstance(coordinate, bool)
          and 0 <= coordinate < len(names)):
        k = int(coordinate)
    else:
        raise ParameterError("coordinate", coordinate,
                             f"a coordinate name ({', '.join(names)}) or an index")
    if ax is None:
        _fig, ax = plt.subplots(figsize=(6.0, 4.0), layout="constrained")
    sig = ds["sigma"].values
    pk = ds["peak"].values[..., k]  # (sigma, branch)
    good = (ds["stable"].values == 1) & (ds["physical"].values == 1)
    for br in range(pk.shape[-1]):
        ax.plot(sig, np.where(good[:, br], pk[:, br], np.nan), "-", lw=1.4, color="k",
                gid=f"stable:{br}", label="stable, physical" if br == 0 else None)
        ax.plot(sig, np.where(~good[:, br], pk[:, br], np.nan), ":", lw=1.0, color="0.4",
                gid=f"other:{br}", label="unstable or penetrating" if br == 0 else None)
    lin = ds["Z_linear"].values[:, k]
    fits = ds["impacts_required"].values == 0
    ax.plot(sig, np.where(fits, lin, np.nan), "--", color="tab:blue", gid="linear",
            label="non-impacting response")
    ax.set_xlabel(SIGMA_LABEL)
    ax.set_ylabel(f"peak |{names[k]}| {unit_suffix(structure.units[k])}")
    ax.set_title(structure.title or "structure", fontsize=9)
    legend_outside(ax, fontsize=7)
    return ax


register(8, "Symmetric impacting response through resonance")(compute_fig8, plot_fig8)
