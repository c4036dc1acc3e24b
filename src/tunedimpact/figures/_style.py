"""Shared conventions of the figures: case titles, units in axis labels, legends placed
outside the data, and phase paths that show the impacts.

Every quantity is dimensionless (paper Section 2.1); the bracket after a label names the
scale it is measured in: x, y in ψ₀ (the rattle-space half angle), time τ = ω₀t in 1/ω₀,
velocities in ψ₀ω₀, frequencies in ω₀, and ``[–]`` for pure ratios.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

#: Unit suffixes of the axis labels.
RATIO = "[–]"
ANGLE = "[ψ₀]"
VELOCITY = "[ψ₀ω₀]"
TIME = "[1/ω₀]"
FREQUENCY = "[ω₀]"

SIGMA_LABEL = f"rotor speed σ = Ω/ω₀ {RATIO}"
FORCE_LABEL = f"force amplitude f {RATIO}"
#: Bracket of a structure coordinate's unit (``Structure.units``) in an axis label.
_UNIT_SUFFIX = {"1": RATIO, "psi0": ANGLE, "psi0 omega0": VELOCITY}


def unit_suffix(unit: str) -> str:
    """The bracket after an axis label for a structure coordinate's unit.

    Parameters
    ----------
    unit : str
        ``Structure.units[i]`` (``"1"``: dimensionless, ``"psi0"``: the paper's ψ₀, or a
        UDUNITS string such as ``"m"``).

    Returns
    -------
    str
        ``[–]``, ``[ψ₀]``, or ``[unit]``.
    """
    return _UNIT_SUFFIX.get(unit, f"[{unit}]")

_SYMBOLS = (("mass_ratio", "μ"), ("delta", "δ"), ("alpha", "α"), ("tuning", "ñ"),
            ("order", "n"), ("restitution", "e"), ("force", "f"), ("sigma", "σ"))


def case_text(attrs: Mapping[str, Any], keys: Iterable[str] | None = None, *,
              damping: bool = True) -> str:
    """``"μ = 0.024, δ = 0.67, …, ζ = 1 %"`` from a dataset's parameter attrs.

    Parameters
    ----------
    attrs : mapping
        :meth:`tunedimpact.structures.parameters.Parameters.to_attrs` keys (missing ones are skipped).
    keys : iterable of str, optional
        Which of mass_ratio, delta, alpha, tuning, order, restitution, force, sigma to show
        (default: all present).
    damping : bool
        Append the modal damping (``undamped`` when ζ₁ = ζ₂ = 0).

    Returns
    -------
    str
    """
    wanted = None if keys is None else set(keys)
    parts = [f"{sym} = {float(attrs[k]):g}" for k, sym in _SYMBOLS
             if k in attrs and (wanted is None or k in wanted)]
    if damping and "zeta1" in attrs:
        z1, z2 = float(attrs["zeta1"]), float(attrs.get("zeta2", attrs["zeta1"]))
        if z1 == z2 == 0.0:
            parts.append("undamped")
        elif z1 == z2:
            parts.append(f"ζ = {100 * z1:g} %")
        else:
            parts.append(f"ζ₁ = {100 * z1:g} %, ζ₂ = {100 * z2:g} %")
    return ", ".join(parts)


def legend_outside(ax, **kw):
    """Legend to the right of the axes, outside the data (constrained layout makes room).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    **kw
        Passed to ``ax.legend``.

    Returns
    -------
    matplotlib.legend.Legend
    """
    opts = {"loc": "upper left", "bbox_to_anchor": (1.02, 1.0), "borderaxespad": 0.0,
            "frameon": False, "fontsize": 8}
    opts.update(kw)
    return ax.legend(**opts)


def legend_below(ax, **kw):
    """Legend under the axes (below the x label), outside the data.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    **kw
        Passed to ``ax.legend``.

    Returns
    -------
    matplotlib.legend.Legend
    """
    opts = {"loc": "upper center", "bbox_to_anchor": (0.5, -0.16), "borderaxespad": 0.0,
            "frameon": False, "fontsize": 7, "ncol": 2}
    opts.update(kw)
    return ax.legend(**opts)


def with_impacts(t: np.ndarray, states: np.ndarray, sim) -> tuple[np.ndarray, np.ndarray]:
    """Insert the exact pre- and post-impact states into a sampled trajectory.

    Dense samples joined by straight lines cut a chord across every impact, so a plotted
    loop seems not to reach the stop. Here each impact inside the window adds the state
    just before and the state just after it, both at the impact time (so the times repeat
    exactly there; :func:`break_at_impacts` turns that into a gap in the plotted line).

    Parameters
    ----------
    t : ndarray (k,)
        Increasing sample times τ.
    states : ndarray (k, 4)
        (x, y, ẋ, ẏ) at ``t``.
    sim : tunedimpact.engine.simulate.SimulationResult
        The run the samples come from (its impact log).

    Returns
    -------
    t, states : ndarray
        Non-decreasing times and the states with the impacts inserted.
    """
    ti = np.asarray(sim.impact_time, dtype=float)
    # Closed window: a run that stops on its last impact ends exactly at an impact time.
    inside = (ti >= t[0]) & (ti <= t[-1])
    ti = ti[inside]
    pos = np.asarray(sim.impact_position)[inside]
    pre = np.column_stack([pos, np.asarray(sim.impact_velocity_before)[inside]])
    post = np.column_stack([pos, np.asarray(sim.impact_velocity_after)[inside]])
    # A sample exactly at an impact time (measure zero) is dropped: it would duplicate one
    # of the two impact states and make the repeated time ambiguous.
    keep = ~np.isin(t, ti)
    tt = np.concatenate([t[keep], ti, ti])
    ss = np.concatenate([states[keep], pre, post])
    rank = np.concatenate([np.zeros(int(keep.sum())), np.zeros(ti.size), np.ones(ti.size)])
    order = np.lexsort((rank, tt))
    return tt[order], ss[order]


def break_at_impacts(t: np.ndarray, *cols: np.ndarray) -> list[np.ndarray]:
    """Columns with a NaN inserted between the two states of each impact (equal times).

    Parameters
    ----------
    t : ndarray (k,)
        Non-decreasing times from :func:`with_impacts`.
    *cols : ndarray (k,)
        Values to plot.

    Returns
    -------
    list of ndarray
        Each column with NaN where the velocity jumps, so the line breaks instead of
        drawing a chord.
    """
    t = np.asarray(t, dtype=float)
    jump = np.flatnonzero(np.diff(t) == 0.0) + 1
    return [np.insert(np.asarray(c, dtype=float), jump, np.nan) for c in cols]
