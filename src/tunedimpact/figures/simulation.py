"""Figures 7, 9 and 10 of the paper: simulated steady states (exact event-driven runs).

Every run starts at rest at z = 0 (τ = 0) and discards a transient; the recorded window is
sampled from the closed-form trajectory (held segments included).
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

from ..model import Parameters
from ..simulate import steady_state
from . import register

__all__ = [
    "FIG9_SIGMAS",
    "compute_fig7",
    "compute_fig9",
    "compute_fig10",
    "plot_fig7",
    "plot_fig9",
    "plot_fig10",
]

#: Rotor speeds of Fig. 9 (a)–(f).
FIG9_SIGMAS = (0.17, 0.34, 0.3415, 0.3416, 0.34348, 0.35)

_FIG7 = Parameters(mass_ratio=0.024, delta=0.67, alpha=0.84, tuning=3.007, order=3,
                   restitution=0.5, force=0.01, damping=0.01)
_FIG9 = Parameters(mass_ratio=0.024, delta=0.67, alpha=0.84, tuning=3.007, order=3,
                   restitution=0.8, force=0.005)
_SAMPLES_PER_PERIOD = 200
_D = "1"  # dimensionless units



def _window(ss, periods: float) -> tuple[np.ndarray, np.ndarray]:
    sim = ss.simulation
    period = 2.0 * math.pi / sim.system.omega
    t = sim.t_final - periods * period + period / _SAMPLES_PER_PERIOD * np.arange(
        int(periods * _SAMPLES_PER_PERIOD) + 1)
    t = t[t >= sim.t0]
    return t, sim.trajectory(t)


def compute_fig7(quick: bool = False) -> xr.Dataset:
    """Fig. 7 data: the steady state at σ = 0.17, e = 0.5, f = 0.01, ζ = 1 %.

    Parameters
    ----------
    quick : bool
        Shorter transient (for tests).

    Returns
    -------
    xarray.Dataset
        x, ẋ, y, ẏ over the last two forcing periods (dimension ``time``) and the
        classification in attrs.
    """
    ss = steady_state(_FIG7, 0.17, np.zeros(4), transient_impacts=500 if quick else 5000,
                      record_impacts=40 if quick else 200)
    t, s = _window(ss, 2.0)
    names = (("x", "primary displacement x"), ("y", "absorber displacement y"),
             ("xdot", "primary velocity ẋ"), ("ydot", "absorber velocity ẏ"))
    ds = xr.Dataset(
        {k: ("time", s[:, i], {"long_name": ln, "units": _D}) for i, (k, ln) in enumerate(names)},
        coords={"time": ("time", t, {"long_name": "time τ", "units": _D})},
        attrs=_FIG7.to_attrs(sigma=0.17, steady_state=ss.kind,
                     period_impacts=ss.period_impacts, period_forcing=ss.period_forcing),
    )
    return ds


def plot_fig7(ds: xr.Dataset):
    """Fig. 7: (a) ẋ vs x, (b) ẏ vs y.

    Parameters
    ----------
    ds : xarray.Dataset
        From :func:`compute_fig7`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(8.0, 3.6), layout="constrained")
    a.plot(ds["x"], ds["xdot"], lw=1.0)
    a.set_xlabel("x")
    a.set_ylabel("ẋ")
    a.set_title("(a)")
    a.ticklabel_format(style="sci", scilimits=(-2, 2))
    b.plot(ds["y"], ds["ydot"], lw=1.0)
    b.set_xlabel("y")
    b.set_ylabel("ẏ")
    b.set_title("(b)")
    b.axvline(-1, color="0.6", lw=0.8)
    b.axvline(1, color="0.6", lw=0.8)
    k, m = int(ds.attrs["period_impacts"]), int(ds.attrs["period_forcing"])
    fig.suptitle(f"σ = {ds.attrs['sigma']:g}: {ds.attrs['steady_state']} "
                 f"({k} impact{'s' if k != 1 else ''} per {m} forcing period{'s' if m != 1 else ''})",
                 fontsize=10)
    return fig


def compute_fig9(quick: bool = False) -> xr.Dataset:
    """Fig. 9 data: absorber phase planes at the six σ of the caption (e = 0.8, f = 0.005).

    Parameters
    ----------
    quick : bool
        Shorter transients and windows (for tests).

    Returns
    -------
    xarray.Dataset
        y, ẏ over the last 30 (quick: 6) forcing periods, dimensions (``sigma``, ``sample``);
        the steady-state kind and period per σ.
    """
    periods = 6.0 if quick else 30.0
    ys, yds, kinds, pk, pf = [], [], [], [], []
    for sg in FIG9_SIGMAS:
        ss = steady_state(_FIG9, sg, np.zeros(4), transient_impacts=1000 if quick else 20000,
                          record_impacts=100 if quick else 600)
        _, s = _window(ss, periods)
        ys.append(s[:, 1])
        yds.append(s[:, 3])
        kinds.append(ss.kind)
        pk.append(ss.period_impacts)
        pf.append(ss.period_forcing)
    n = min(len(v) for v in ys)
    # The symmetric orbit that theory predicts at each σ (root 0, the larger impact speed),
    # drawn over the simulated motion so the two can be compared; NaN where none exists.
    from ..orbits import orbit_curve

    npts = 200  # per half cycle; orbit_curve returns the full cycle (2 * npts samples)
    oy = np.full((len(FIG9_SIGMAS), 2 * npts), np.nan)
    oyd = np.full_like(oy, np.nan)
    ostable = np.zeros(len(FIG9_SIGMAS), dtype=np.int8)
    ophys = np.zeros(len(FIG9_SIGMAS), dtype=np.int8)
    for i, sg in enumerate(FIG9_SIGMAS):
        try:
            oc = orbit_curve(_FIG9, sg, branch=0, points=npts)
        except (ValueError, IndexError):
            continue
        oy[i], oyd[i] = oc["y"].values, oc["ydot"].values
        ostable[i], ophys[i] = int(oc.attrs["stable"]), int(oc.attrs["physical"])
    ds = xr.Dataset(
        {
            "orbit_y": (("sigma", "orbit_sample"), oy,
                        {"long_name": "predicted symmetric orbit y", "units": _D}),
            "orbit_ydot": (("sigma", "orbit_sample"), oyd,
                           {"long_name": "predicted symmetric orbit ẏ", "units": _D}),
            "orbit_stable": ("sigma", ostable, {"long_name": "predicted orbit is stable"}),
            "orbit_physical": ("sigma", ophys,
                               {"long_name": "predicted orbit respects the stops (Eq. 16)"}),
            "y": (("sigma", "sample"), np.array([v[-n:] for v in ys]),
                  {"long_name": "absorber displacement y", "units": _D}),
            "ydot": (("sigma", "sample"), np.array([v[-n:] for v in yds]),
                     {"long_name": "absorber velocity ẏ", "units": _D}),
            "steady_state": ("sigma", np.array(kinds, dtype=str)),
            "period_impacts": ("sigma", np.array(pk)),
            "period_forcing": ("sigma", np.array(pf)),
        },
        coords={"sigma": ("sigma", np.array(FIG9_SIGMAS),
                          {"long_name": "rotor speed σ", "units": _D})},
        attrs=_FIG9.to_attrs(window_periods=periods),
    )
    return ds


def plot_fig9(ds: xr.Dataset):
    """Fig. 9 (a)–(f): ẏ vs y at each σ.

    Parameters
    ----------
    ds : xarray.Dataset
        From :func:`compute_fig9`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(10.0, 6.0), layout="constrained", sharex=True)
    for i, ax in enumerate(axes.flat):
        d = ds.isel(sigma=i)
        ax.plot(d["y"], d["ydot"], lw=0.5, color="C0", label="simulated steady state")
        if np.isfinite(d["orbit_y"].values).any():
            stable, physical = bool(d["orbit_stable"]), bool(d["orbit_physical"])
            what = ("stable" if stable else "unstable") + ("" if physical else ", penetrating")
            ax.plot(d["orbit_y"], d["orbit_ydot"], color="k", lw=0.9,
                    ls="-" if stable else "--", label=f"predicted orbit ({what})")
        ax.legend(fontsize=6, loc="lower center")
        kind = str(d["steady_state"].values)
        label = kind if kind != "periodic" else (
            f"periodic {int(d['period_impacts'])}/{int(d['period_forcing'])}T")
        ax.set_title(f"({'abcdef'[i]}) σ = {float(d['sigma']):g}: {label}", fontsize=9)
        ax.set_xlabel("y")
        ax.set_ylabel("ẏ")
        ax.set_xlim(-1.1, 1.1)
    return fig


def compute_fig10(quick: bool = False) -> xr.Dataset:
    """Fig. 10 data: σ = 0.343, 12,000 transient impacts, then 3,000 recorded.

    Parameters
    ----------
    quick : bool
        2,000 transient + 500 recorded impacts (for tests).

    Returns
    -------
    xarray.Dataset
        x(τ) over the recorded impacts (dimension ``time``, 50 samples per forcing period)
        and the Poincaré section at y = +1 (dimension ``impact``: x, ẋ, ẏ after impact and
        the forcing phase τ₀ mod 2π/ω).
    """
    sigma = 0.343
    ss = steady_state(_FIG9, sigma, np.zeros(4), transient_impacts=2000 if quick else 12000,
                      record_impacts=500 if quick else 3000, dense_dt=None)
    sim = ss.simulation
    period = 2.0 * math.pi / sim.system.omega
    t = np.arange(sim.t0, sim.t_final, period / 50.0)
    x = sim.trajectory(t)[:, 0]
    sec = sim.poincare()
    ds = xr.Dataset(
        {
            "x_t": ("time", x, {"long_name": "primary displacement x", "units": _D}),
            "x": ("impact", sec["x"].values,
                  {"long_name": "x at impact (y = +1)", "units": _D}),
            "xdot": ("impact", sec["xdot_after"].values,
                     {"long_name": "ẋ just after impact (y = +1)", "units": _D}),
            "ydot": ("impact", sec["ydot_after"].values,
                     {"long_name": "ẏ just after impact (y = +1)", "units": _D}),
            "t0": ("impact", np.mod(sec["impact_time"].values, period),
                   {"long_name": "forcing phase τ₀ mod 2π/ω", "units": _D}),
        },
        coords={"time": ("time", t, {"long_name": "time τ", "units": _D})},
        attrs=_FIG9.to_attrs(sigma=sigma, steady_state=ss.kind,
                     transient_impacts=2000 if quick else 12000,
                     recorded_impacts=sim.n_impacts, forcing_period=period),
    )
    return ds


def plot_fig10(ds: xr.Dataset):
    """Fig. 10: (a) x(τ), (b) ẋ vs x and (c) ẏ vs τ₀ mod 2π/ω at the impacts at y = +1.

    Parameters
    ----------
    ds : xarray.Dataset
        From :func:`compute_fig10`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(10.0, 6.5), layout="constrained")
    gs = fig.add_gridspec(2, 2)
    a = fig.add_subplot(gs[0, :])
    a.plot(ds["time"], ds["x_t"], lw=0.3)
    a.set_xlabel("τ")
    a.set_ylabel("x")
    a.set_title(f"(a) σ = {ds.attrs['sigma']:g}, {ds.attrs['recorded_impacts']} impacts after "
                f"{ds.attrs['transient_impacts']}: {ds.attrs['steady_state']}", fontsize=9)
    b = fig.add_subplot(gs[1, 0])
    b.plot(ds["x"], ds["xdot"], ".", ms=1.5)
    b.set_xlabel("x")
    b.set_ylabel("ẋ")
    b.set_title("(b) impacts at y = +1", fontsize=9)
    c = fig.add_subplot(gs[1, 1])
    c.plot(ds["t0"], ds["ydot"], ".", ms=1.5)
    c.set_xlabel("τ₀ mod 2π/ω")
    c.set_ylabel("ẏ")
    c.set_title("(c) impacts at y = +1", fontsize=9)
    return fig


register(7, "Symmetric periodic impacting response (simulation)")(compute_fig7, plot_fig7)
register(9, "Absorber phase planes through resonance (simulation)")(compute_fig9, plot_fig9)
register(10, "Chaotic response near resonance (simulation)")(compute_fig10, plot_fig10)
