"""Figure 8 of the paper (symmetric impacting response through resonance) and the predicted
orbit overlay for Figure 9's phase planes.

``compute_fig8(quick)`` returns the :func:`tunedimpact.orbits.response_curve` Dataset with the
located bifurcations added on an ``event`` dimension; ``plot_fig8(ds)`` draws the four panels:
stable physical orbits solid, unstable dashed, the part of a branch that violates
non-penetration (Eq. 16) in a pale colour, the absorber-locked linear reference dotted, and
the located bifurcations marked.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from ..model import Parameters
from ..orbits import bifurcations_dataset, locate_bifurcations, orbit_curve, response_curve
from . import register

__all__ = ["FIG8", "compute_fig8", "plot_fig8", "plot_orbit_overlay"]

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
        :func:`~tunedimpact.orbits.response_curve` variables plus the bifurcation table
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
    sign = ds["sign_ok"].values[:, br] == 1
    return (np.where(phys & stab, y, np.nan), np.where(phys & ~stab, y, np.nan),
            np.where(sign & ~phys, y, np.nan), y)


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

    fig, axes = plt.subplots(2, 2, figsize=(9.0, 6.5), layout="constrained", sharex=True)
    sig = ds["sigma"].values
    panels = [
        ("x0", lambda v: np.log10(np.abs(v)), "(a) log$_{10}|x|$ at impact"),
        ("xdot0", None, r"(b) $\dot x$ at impact"),
        ("ydot0", None, r"(c) $\dot y$ just after impact"),
        ("phase", None, r"(d) forcing phase $n\sigma t_0$ (rad)"),
    ]
    seen: set[str] = set()
    for ax, (var, tr, label) in zip(axes.flat, panels, strict=True):
        for br in range(ds.sizes["branch"]):
            stable, unstable, penetrating, full = _split(ds, var, br, tr)
            if np.all(np.isnan(stable)) and np.all(np.isnan(unstable)) and np.all(
                    np.isnan(penetrating)):
                continue
            ax.plot(sig, stable, "-", color="C0", lw=1.4,
                    label="stable" if br == 0 else None)
            ax.plot(sig, unstable, "--", color="C3", lw=1.2,
                    label="unstable" if br == 0 else None)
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
            ax.legend(fontsize=7, loc="upper left")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel(r"rotor speed $\sigma$")
    fig.suptitle(r"Symmetric impacting response: $\mu$=0.024, $\tilde n$=3.007, e=0.8, "
                 "f=0.005, n=3", fontsize=10)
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
        The curve drawn (:func:`tunedimpact.orbits.orbit_curve`).
    """
    ds = orbit_curve(params, sigma, branch=branch, period=period)
    kw = {"ls": "--", "color": "k", "lw": 0.8, "label": "predicted symmetric orbit"}
    kw.update(line_kw)
    ax.plot(ds["y"].values, ds["ydot"].values, **kw)
    return ds


register(8, "Symmetric impacting response through resonance")(compute_fig8, plot_fig8)
