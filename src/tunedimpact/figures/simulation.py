"""Figures 7, 9 and 10 of the paper: simulated steady states (exact event-driven runs).

Every run starts at rest at z = 0 (τ = 0) and discards a transient; the recorded window is
sampled from the closed-form trajectory (held segments included), with the exact states just
before and just after every impact inserted from the impact log, so the phase portraits
reach the stops and break at each velocity jump instead of cutting a chord across it.
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

from .._labels import cf_attrs
from ..engine.simulate import steady_state
from ..structures.parameters import Parameters
from . import register
from ._style import ANGLE, TIME, VELOCITY, break_at_impacts, case_text, legend_below, with_impacts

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


def _window(ss, periods: float) -> tuple[np.ndarray, np.ndarray]:
    sim = ss.simulation
    period = 2.0 * math.pi / sim.system.omega
    t = sim.t_final - periods * period + period / _SAMPLES_PER_PERIOD * np.arange(
        int(periods * _SAMPLES_PER_PERIOD) + 1)
    t = t[t >= sim.t0]
    return with_impacts(t, sim.trajectory(t), sim)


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
        {k: ("time", s[:, i], cf_attrs(ln, "psi0" if i < 2 else "psi0 omega0"))
         for i, (k, ln) in enumerate(names)},
        coords={"time": ("time", t, cf_attrs("time τ", "1/omega0"))},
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

    fig, (a, b) = plt.subplots(1, 2, figsize=(8.0, 4.2), layout="constrained")
    x, xd, y, yd = break_at_impacts(ds["time"].values, ds["x"].values, ds["xdot"].values,
                                    ds["y"].values, ds["ydot"].values)
    a.plot(x, xd, lw=1.0, gid="phase_x")
    a.set_xlabel(f"blade angle x {ANGLE}")
    a.set_ylabel(f"blade velocity ẋ {VELOCITY}")
    a.set_title("(a) blade", fontsize=9)
    a.ticklabel_format(style="sci", scilimits=(-2, 2))
    b.plot(y, yd, lw=1.0, gid="phase_y", label="simulated (gaps: impacts)")
    b.set_xlabel(f"absorber angle y {ANGLE}")
    b.set_ylabel(f"absorber velocity ẏ {VELOCITY}")
    b.set_title("(b) absorber", fontsize=9)
    b.axvline(-1, color="0.6", lw=0.8, label="stops y = ±1")
    b.axvline(1, color="0.6", lw=0.8)
    legend_below(b)
    k, m = int(ds.attrs["period_impacts"]), int(ds.attrs["period_forcing"])
    yv = ds["y"].values
    sides = ("two-sided" if np.nanmax(yv) >= 1.0 and np.nanmin(yv) <= -1.0 else
             f"one-sided (y = {'+1' if np.nanmax(yv) >= 1.0 else '−1'} only)")
    fig.suptitle(
        f"Fig. 7  simulated from rest: {case_text(ds.attrs)}\n"
        f"The model's attractor: {ds.attrs['steady_state']}, {sides}, {k} impact"
        f"{'s' if k != 1 else ''} per {m} forcing period{'s' if m != 1 else ''}.\n"
        "The paper draws a symmetric orbit; in this model that orbit is unstable "
        "(docs/theory.md, discrepancy 7).",
        fontsize=9)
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
    ts, ys, yds, kinds, pk, pf = [], [], [], [], [], []
    for sg in FIG9_SIGMAS:
        ss = steady_state(_FIG9, sg, np.zeros(4), transient_impacts=1000 if quick else 20000,
                          record_impacts=100 if quick else 600)
        t, s = _window(ss, periods)
        ts.append(t)
        ys.append(s[:, 1])
        yds.append(s[:, 3])
        kinds.append(ss.kind)
        pk.append(ss.period_impacts)
        pf.append(ss.period_forcing)
    n = min(len(v) for v in ys)
    # The symmetric orbit that theory predicts at each σ (root 0, the larger impact speed),
    # drawn over the simulated motion so the two can be compared; NaN where none exists.
    from ..analysis.orbits import orbit_curve

    npts = 200  # per half cycle; orbit_curve returns the full cycle (2 * npts samples)
    oy = np.full((len(FIG9_SIGMAS), 2 * npts), np.nan)
    oyd = np.full_like(oy, np.nan)
    ot = np.full_like(oy, np.nan)
    ostable = np.zeros(len(FIG9_SIGMAS), dtype=np.int8)
    oneutral = np.zeros(len(FIG9_SIGMAS), dtype=np.int8)
    ophys = np.zeros(len(FIG9_SIGMAS), dtype=np.int8)
    for i, sg in enumerate(FIG9_SIGMAS):
        try:
            oc = orbit_curve(_FIG9, sg, branch=0, points=npts)
        except (ValueError, IndexError):
            continue
        oy[i], oyd[i], ot[i] = oc["y"].values, oc["ydot"].values, oc["tau"].values
        ostable[i], ophys[i] = int(oc.attrs["stable"]), int(oc.attrs["physical"])
        oneutral[i] = int(oc.attrs.get("neutral", 0))
    ds = xr.Dataset(
        {
            "orbit_y": (("sigma", "orbit_sample"), oy,
                        cf_attrs("predicted symmetric orbit y", "psi0")),
            "orbit_ydot": (("sigma", "orbit_sample"), oyd,
                           cf_attrs("predicted symmetric orbit ẏ", "psi0 omega0")),
            "orbit_tau": (("sigma", "orbit_sample"), ot,
                          cf_attrs("time τ on the predicted orbit (repeats at impacts)", "1/omega0")),
            "orbit_stable": ("sigma", ostable, cf_attrs("predicted orbit is stable (0/1)")),
            "orbit_neutral": ("sigma", oneutral,
                              cf_attrs("predicted orbit is neutral (|μ| = 1) (0/1)")),
            "orbit_physical": ("sigma", ophys,
                               cf_attrs("predicted orbit respects the stops (Eq. 16) (0/1)")),
            "time": (("sigma", "sample"), np.array([v[-n:] for v in ts]),
                     cf_attrs("time τ (repeats at each impact: states before, after)", "1/omega0")),
            "y": (("sigma", "sample"), np.array([v[-n:] for v in ys]),
                  cf_attrs("absorber displacement y", "psi0")),
            "ydot": (("sigma", "sample"), np.array([v[-n:] for v in yds]),
                     cf_attrs("absorber velocity ẏ", "psi0 omega0")),
            "steady_state": ("sigma", np.array(kinds, dtype=str),
                             {"long_name": "kind of the simulated steady state"}),
            "period_impacts": ("sigma", np.array(pk),
                               cf_attrs("impacts per period of the steady state")),
            "period_forcing": ("sigma", np.array(pf),
                               cf_attrs("forcing periods per period of the steady state")),
        },
        coords={"sigma": ("sigma", np.array(FIG9_SIGMAS),
                          cf_attrs("rotor speed σ", "omega0"))},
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

    fig, axes = plt.subplots(2, 3, figsize=(10.0, 7.0), layout="constrained", sharex=True)
    handles: dict = {}
    for i, ax in enumerate(axes.flat):
        d = ds.isel(sigma=i)
        if "time" in d:
            y, yd = break_at_impacts(d["time"].values, d["y"].values, d["ydot"].values)
        else:  # data written before the impact states were inserted
            y, yd = d["y"].values, d["ydot"].values
        ax.plot(y, yd, lw=0.5, color="C0", gid="simulated",
                label="simulated steady state (gaps: impacts)")
        if np.isfinite(d["orbit_y"].values).any():
            stable, physical = bool(d["orbit_stable"]), bool(d["orbit_physical"])
            neutral = bool(d["orbit_neutral"]) if "orbit_neutral" in d else False
            what = ("stable" if stable else "neutral" if neutral else "unstable") + (
                "" if physical else ", penetrating")
            oy, oyd = d["orbit_y"].values, d["orbit_ydot"].values
            if "orbit_tau" in d:
                oy, oyd = break_at_impacts(d["orbit_tau"].values, oy, oyd)
            # Grey for a penetrating orbit (not realisable): otherwise a stable penetrating
            # orbit would look exactly like a stable physical one in the shared legend.
            ax.plot(oy, oyd, color="k" if physical else "0.55", lw=0.9, gid="predicted",
                    ls="-" if stable else ":" if neutral else "--",
                    label=f"predicted symmetric orbit ({what})")
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(lab, h)
        kind = str(d["steady_state"].values)
        if kind == "periodic":
            k, m = int(d["period_impacts"]), int(d["period_forcing"])
            label = (f"periodic, {k} impact{'s' * (k != 1)} per "
                     + ("forcing period" if m == 1 else f"{m} forcing periods"))
        else:
            label = kind.replace("_", " ")
        ax.set_title(f"({'abcdef'[i]}) σ = {float(d['sigma']):g}: {label}", fontsize=9)
        ax.set_xlabel(f"absorber angle y {ANGLE}")
        ax.set_ylabel(f"absorber velocity ẏ {VELOCITY}")
        ax.set_xlim(-1.1, 1.1)
    fig.legend(list(handles.values()), list(handles), loc="outside lower center", ncol=2,
               fontsize=8, frameon=False)
    a = ds.attrs
    fig.suptitle(
        f"Fig. 9  absorber phase planes, simulated from rest (last {a['window_periods']:g} "
        f"forcing periods): {case_text(a, ('mass_ratio', 'delta', 'alpha', 'tuning', 'order', 'restitution', 'force'))}\n"
        "Each panel shows the model's attractor after the transient. (a): the paper draws a "
        "symmetric periodic orbit; in this model it is unstable\nand the motion impacts one "
        "stop only, converging very slowly (docs/theory.md, simulated steady states).",
        fontsize=9)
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
            "x_t": ("time", x, cf_attrs("primary displacement x", "psi0")),
            "x": ("impact", sec["x"].values,
                  cf_attrs("x at impact (y = +1)", "psi0")),
            "xdot": ("impact", sec["xdot_after"].values,
                     cf_attrs("ẋ just after impact (y = +1)", "psi0 omega0")),
            "ydot": ("impact", sec["ydot_after"].values,
                     cf_attrs("ẏ just after impact (y = +1)", "psi0 omega0")),
            "t0": ("impact", np.mod(sec["impact_time"].values, period),
                   cf_attrs("forcing phase τ₀ mod 2π/ω", "1/omega0")),
        },
        coords={"time": ("time", t, cf_attrs("time τ", "1/omega0"))},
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
    a.set_xlabel(f"time τ = ω₀t {TIME}")
    a.set_ylabel(f"blade angle x {ANGLE}")
    a.set_title(f"(a) {ds.attrs['recorded_impacts']} impacts after "
                f"{ds.attrs['transient_impacts']}: {ds.attrs['steady_state']}", fontsize=9)
    b = fig.add_subplot(gs[1, 0])
    b.plot(ds["x"], ds["xdot"], ".", ms=1.5)
    b.set_xlabel(f"blade angle x at impact {ANGLE}")
    b.set_ylabel(f"blade velocity ẋ after impact {VELOCITY}")
    b.set_title("(b) Poincaré section: impacts at y = +1", fontsize=9)
    c = fig.add_subplot(gs[1, 1])
    c.plot(ds["t0"], ds["ydot"], ".", ms=1.5)
    c.set_xlabel(f"impact time τ₀ mod 2π/ω {TIME}")
    c.set_ylabel(f"absorber velocity ẏ after impact {VELOCITY}")
    c.set_title("(c) Poincaré section: impacts at y = +1", fontsize=9)
    fig.suptitle(f"Fig. 10  simulated from rest: {case_text(ds.attrs)}", fontsize=10)
    return fig


register(7, "Symmetric periodic impacting response (simulation)")(compute_fig7, plot_fig7)
register(9, "Absorber phase planes through resonance (simulation)")(compute_fig9, plot_fig9)
register(10, "Chaotic response near resonance (simulation)")(compute_fig10, plot_fig10)
