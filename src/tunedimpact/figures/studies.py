"""Figure 11 of the paper (peak response versus force) and plots of sweep results.

``compute_fig11(quick)`` evaluates the caption's eleven curves with
:func:`tunedimpact.analysis.sweeps.peak_response` — both orbit-based readings and the absorber-locked
reference (ζ = 0.1 %) — and overlays simulated peaks (up and down σ sweeps of the undamped
model) on panel (a): four curves in the full mode, two in the quick mode.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from .._labels import SCALES, cf_attrs
from ..analysis.sweeps import (
    LOCKED_DAMPING,
    READING_CONVERGED,
    READING_NO_SIMULATION,
    peak_response,
)
from ..structures.parameters import Parameters
from . import register
from ._style import (
    ANGLE,
    FORCE_LABEL,
    RATIO,
    SIGMA_LABEL,
    case_text,
    legend_below,
    legend_outside,
    unit_suffix,
)

__all__ = [
    "FIG11_CASES",
    "compute_fig11",
    "fig11_cases",
    "plot_bifurcation_diagram",
    "plot_fig11",
    "plot_peak_response",
]

_BASE = {"alpha": 0.84, "delta": 0.67, "order": 3}
#: (panel, varied field, values) of the caption; the other two design values are fixed at
#: μ = 0.024, e = 0.8, ñ = 3.007 except where the caption fixes them otherwise.
FIG11_CASES = (
    ("a", "restitution", (0.9, 0.7, 0.5, 0.3)),
    ("b", "mass_ratio", (0.024, 0.018, 0.012, 0.006)),
    ("c", "tuning", (2.81, 3.007, 3.28)),
)
_SYMBOL = {"restitution": "e", "mass_ratio": "μ", "tuning": "ñ"}
#: σ range swept through the n = 3 resonance (σ_res ≈ 0.345; every curve peaks in 0.33–0.35).
FIG11_SIGMA = (0.30, 0.40)
#: σ range of the simulated sweeps (narrower: the simulated peaks lie in 0.335–0.35).
FIG11_SIM_SIGMA = (0.325, 0.365)


def fig11_cases() -> list[tuple[str, str, Parameters]]:
    """The eleven Fig. 11 parameter sets as (panel, legend label, Parameters).

    Returns
    -------
    list of (str, str, Parameters)
        Panel ``"a"``/``"b"``/``"c"``, a label such as ``"e = 0.9"``, and the parameters
        (δ = 0.67, α = 0.84, n = 3, undamped).
    """
    out = []
    for panel, field, values in FIG11_CASES:
        for v in values:
            kw = {"mass_ratio": 0.024, "restitution": 0.8, "tuning": 3.007, **_BASE}
            kw[field] = v
            out.append((panel, f"{_SYMBOL[field]} = {v:g}", Parameters(**kw)))
    return out


def compute_fig11(quick: bool = False) -> xr.Dataset:
    """Peak response x_max versus f for the eleven curves of Fig. 11, with simulated points.

    Parameters
    ----------
    quick : bool
        Coarse grids (10 forces, 300 σ) and simulated points for two curves of panel (a)
        only, for tests and previews; the full mode uses 40 forces, 2000 σ points and
        simulated peaks at 5 forces (0.004–0.02) on the four panel (a) curves (about 45 s
        on one core).

    Returns
    -------
    xarray.Dataset
        On ``case`` × ``force``: ``x_max_periodic`` (paper's reading), ``x_max_physical``,
        ``x_max_linear``, ``x_max_locked``; on ``case`` × ``sim_force``:
        ``x_max_simulated`` (NaN where not simulated) with its recommended reading
        ``x_max_recommended``, ``reading_status`` and ``recommended_reason`` (see
        :func:`tunedimpact.analysis.sweeps.peak_response`; undamped, as here, the simulated peaks are
        flagged as not converged, and unsimulated cases carry the orbit method's
        ``no_simulation``). ``panel`` and ``label`` on ``case``.
    """
    cases = fig11_cases()
    params = [c[2] for c in cases]
    forces = np.linspace(0.0005, 0.02, 10 if quick else 40)
    sig = np.linspace(*FIG11_SIGMA, 300 if quick else 2000)
    orb = peak_response(params, forces, sig, "orbits", locked_damping=LOCKED_DAMPING)
    sim_forces = np.array([0.004, 0.012]) if quick else np.array(
        [0.004, 0.006, 0.01, 0.015, 0.02])
    # Simulated points on panel (a) only (4 curves × 5 forces, ~35 s): the undamped simulated
    # peak is not grid-converged (docs/theory.md, "Parameter studies"), so more curves would
    # add time, not certainty.
    sim_sel = [0, 3] if quick else [i for i, c in enumerate(cases) if c[0] == "a"]
    sim_sig = np.linspace(*FIG11_SIM_SIGMA, 31 if quick else 61)
    tr, rec = (300, 100) if quick else (600, 200)
    sim = peak_response([params[i] for i in sim_sel], sim_forces, sim_sig, "simulation",
                        transient_periods=tr, record_periods=rec)
    xs = np.full((len(cases), sim_forces.size), np.nan)
    xs[sim_sel] = sim["x_max_simulated"].values
    ds = orb[["x_max_periodic", "x_max_physical", "x_max_linear", "x_max_locked",
              "sigma_periodic", "sigma_physical"]]
    ds = ds.assign_coords(
        panel=("case", np.array([c[0] for c in cases]), {"long_name": "panel of Fig. 11"}),
        label=("case", np.array([c[1] for c in cases]), {"long_name": "curve label"}),
        sim_force=("sim_force", sim_forces, cf_attrs("simulated force amplitude f")),
    )
    ds["x_max_simulated"] = (("case", "sim_force"), xs,
                             cf_attrs("simulated peak |x| (up and down sweeps)", "psi0"))
    ds.attrs.update(title="Fig. 11: peak response vs force amplitude",
                    sim_sigma_min=float(sim_sig[0]), sim_sigma_max=float(sim_sig[-1]),
                    sim_sigma_points=int(sim_sig.size), sim_transient_periods=tr,
                    sim_record_periods=rec)
    # The recommended reading at each simulated point (the orbit curves recommend none).
    status = np.full(xs.shape, READING_NO_SIMULATION, dtype=np.int8)
    status[sim_sel] = sim["reading_status"].values
    reason = np.full(xs.shape, str(orb["recommended_reason"].values[0, 0]), dtype=object)
    reason[sim_sel] = sim["recommended_reason"].values
    best = np.full(xs.shape, np.nan)
    best[sim_sel] = sim["x_max_recommended"].values
    ds["x_max_recommended"] = (("case", "sim_force"), best, cf_attrs(
        "recommended peak |x|: the simulated peak where converged, NaN otherwise", "psi0"))
    ds["reading_status"] = (("case", "sim_force"), status,
                            {**sim["reading_status"].attrs,
                             "long_name": "status of the recommended reading"})
    ds["recommended_reason"] = (("case", "sim_force"), reason,
                                {"long_name": "why the reading is (not) the design answer"})
    return ds


def plot_peak_response(ds: xr.Dataset, ax=None, *, color=None, label: str = ""):
    """Draw one peak-response curve set (a :func:`peak_response` result without ``case``).

    The paper's blade is labelled x_max in ψ₀ against f; any other structure by the name and
    unit of the coordinate read (the result's ``coordinate`` attribute) against its forcing
    amplitude a.

    Parameters
    ----------
    ds : xarray.Dataset
        From :func:`tunedimpact.analysis.sweeps.peak_response` (orbits or simulation).
    ax : matplotlib Axes, optional
        Where to draw (default: a new figure).
    color : color, optional
        Line colour.
    label : str
        Legend prefix.

    Returns
    -------
    matplotlib.axes.Axes
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _fig, ax = plt.subplots(figsize=(5.5, 4.0), layout="constrained")
    f = ds["force"].values
    pre = f"{label}: " if label else ""
    if "x_max_periodic" in ds:
        ax.plot(f, ds["x_max_periodic"].values, "-", color=color, gid="periodic",
                label=f"{pre}periodic (paper)")
        ax.plot(f, ds["x_max_physical"].values, "--", color=color, gid="physical",
                label=f"{pre}stable & physical")
    if "x_max_simulated" in ds:
        ax.plot(f, ds["x_max_simulated"].values, "o", color=color, gid="simulated",
                label=f"{pre}simulated")
    zl = ds.attrs.get("locked_damping", LOCKED_DAMPING)
    name = ds.attrs.get("coordinate")
    if name is None:  # the paper's blade: x in ψ₀, the absorber locked
        ax.plot(f, ds["x_max_locked"].values, ":", color="0.4", gid="locked",
                label=f"locked (ζ = {zl:g})")
        ax.set_xlabel(FORCE_LABEL)
        ax.set_ylabel(f"peak blade response x_max {ANGLE}")
    else:  # another structure: its read coordinate's own name and unit
        if np.isfinite(ds["x_max_locked"].values).any():
            held = ds.attrs.get("constrained_coordinate", "constrained coordinate")
            ax.plot(f, ds["x_max_locked"].values, ":", color="0.4", gid="locked",
                    label=f"{held} held at 0 (ζ = {zl:g})")
        ax.set_xlabel(f"forcing amplitude a {RATIO}")
        unit = ds["x_max_locked"].attrs.get("units", "1")
        if ds["x_max_locked"].attrs.get("comment") == SCALES["psi0"]:
            unit = "psi0"
        ax.set_ylabel(f"peak response max|{name}| {unit_suffix(unit)}")
    legend_outside(ax, fontsize=7)
    return ax


def plot_fig11(ds: xr.Dataset):
    """Fig. 11 (a, b, c): x_max versus f; solid: paper's reading, dashed: stable & physical,
    markers: simulation, dotted grey: blade with the absorber locked (ζ = 0.1 %).

    Parameters
    ----------
    ds : xarray.Dataset
        From :func:`compute_fig11`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15.0, 6.0), layout="constrained", sharey=True)
    f = ds["force"].values
    fsim = ds["sim_force"].values
    panels = [p for p, _f, _v in FIG11_CASES]
    for ax, panel in zip(axes, panels, strict=True):
        idx = np.flatnonzero(ds["panel"].values == panel)
        colors = plt.cm.viridis(np.linspace(0.0, 0.85, idx.size))
        for c, i in zip(colors, idx, strict=True):
            lab = str(ds["label"].values[i])
            row = ds.isel(case=i)
            ax.plot(f, row["x_max_periodic"].values, "-", color=c, lw=1.4,
                    gid=f"periodic:{lab}", label=f"{lab} periodic (paper)")
            ax.plot(f, row["x_max_physical"].values, "--", color=c, lw=1.2,
                    gid=f"physical:{lab}", label=f"{lab} stable & physical")
            ys = row["x_max_simulated"].values
            if np.isfinite(ys).any():
                # Filled: the recommended reading (converged); open: not converged.
                ok = (row["reading_status"].values == READING_CONVERGED
                      if "reading_status" in row else np.zeros(ys.shape, dtype=bool))
                if (np.isfinite(ys) & ~ok).any():
                    ax.plot(fsim[~ok], ys[~ok], "o", color=c, ms=5, mfc="none",
                            gid=f"simulated:{lab}", label=f"{lab} simulated, not converged")
                if ok.any():
                    ax.plot(fsim[ok], ys[ok], "o", color=c, ms=5, gid=f"recommended:{lab}",
                            label=f"{lab} simulated, converged")
        ref = ds.isel(case=idx[0])
        ax.plot(f, ref["x_max_locked"].values, ":", color="0.35", lw=1.4, gid="locked",
                label=f"absorber locked, ζ = {ds.attrs.get('locked_damping', LOCKED_DAMPING):g}")
        ax.set_yscale("log")
        ax.set_xlim(0.0, f[-1] * 1.02)
        ax.set_xlabel(FORCE_LABEL)
        field = next(fd for pn, fd, _v in FIG11_CASES if pn == panel)
        fixed = ", ".join(f"{_SYMBOL[k]} = {v:g}" for k, v in
                          (("mass_ratio", 0.024), ("restitution", 0.8), ("tuning", 3.007))
                          if k != field)
        ax.set_title(f"({panel}) {_SYMBOL[field]} varied ({fixed})", fontsize=9)
        ax.grid(True, which="both", alpha=0.25)
        legend_below(ax, fontsize=6.5, bbox_to_anchor=(0.5, -0.2))
    axes[0].set_ylabel(f"peak blade response x_max {ANGLE}")
    fig.suptitle(
        f"Fig. 11  peak blade response over σ ∈ [{FIG11_SIGMA[0]:g}, {FIG11_SIGMA[1]:g}] "
        f"versus force: δ = {_BASE['delta']:g}, α = {_BASE['alpha']:g}, "
        f"n = {_BASE['order']:g}, undamped", fontsize=10)
    if "reading_status" in ds:
        st = ds["reading_status"].values[np.isfinite(ds["x_max_simulated"].values)]
        n_ok = int((st == READING_CONVERGED).sum())
        # Below everything (constrained layout places it): the figure's design answer.
        fig.supxlabel(
            f"Recommended reading: the simulated peak with the design's damping where it is "
            f"converged in dwell time and on the σ grid (filled markers; {n_ok} of {st.size} "
            "here). Undamped, the rest are not converged (open): add modal damping. The "
            "orbit curves are not a design answer (docs/theory.md).", fontsize=7.5)
    return fig


def plot_bifurcation_diagram(ds: xr.Dataset, ax=None):
    """Poincaré x versus σ (up sweep black, down sweep red) with chatter/sticking marks.

    Parameters
    ----------
    ds : xarray.Dataset
        From :func:`tunedimpact.analysis.sweeps.bifurcation_diagram`.
    ax : matplotlib Axes, optional
        Where to draw (default: a new figure with a Lyapunov panel below).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    if ax is None:
        fig, (ax, ax2) = plt.subplots(2, 1, figsize=(7.0, 6.0), sharex=True,
                                      height_ratios=(3, 1), layout="constrained")
    else:
        fig, ax2 = ax.figure, None
    sig = ds["sigma"].values
    colors = {"up": "k", "down": "tab:red"}
    for sw in ds["sweep"].values:
        d = ds.sel(sweep=sw)
        x = d["x"].values
        ss = np.broadcast_to(sig[:, None], x.shape)
        ax.plot(ss.ravel(), x.ravel(), ",", color=colors[str(sw)], alpha=0.7, gid=f"poincare:{sw}")
        ax.plot([], [], "o", ms=3, color=colors[str(sw)], label=f"sweep {sw}")
        flag = (d["chatter"].values > 0) | (d["sticking"].values > 0)
        if flag.any():
            ax.plot(sig[flag], np.nanmax(x[flag], axis=1), "v", ms=4, mfc="none",
                    color=colors[str(sw)], gid=f"chatter:{sw}",
                    label=f"chatter / sticking ({sw})")
        if ax2 is not None:
            ax2.plot(sig, d["lyapunov"].values, ".-", ms=3, lw=0.8, color=colors[str(sw)])
    ax.set_ylabel(f"blade angle x at impacts at y = +1 {ANGLE}")
    legend_outside(ax)
    if ax2 is not None:
        ax2.axhline(0.0, color="0.5", lw=0.8)
        ax2.set_ylabel("Lyapunov λ [1/T]")
        ax2.set_xlabel(SIGMA_LABEL)
    else:
        ax.set_xlabel(SIGMA_LABEL)
    a = ds.attrs
    if "mass_ratio" in a and ax2 is not None:
        fig.suptitle(f"Bifurcation diagram: {case_text(a)}", fontsize=9)
    return fig


register(11, "Peak response vs force amplitude (e, μ, ñ)")(compute_fig11, plot_fig11)
