"""The classic one-degree-of-freedom impact oscillator as a structure.

x'' + 2ζx' + x = cos ωτ with a stop at x = s and x'⁺ = −r x'⁻ there. It does not rotate:
K₁ = 0 and the forcing has order 1, so the "rotor speed" σ of :meth:`Structure.at` is the
forcing frequency ω, and ``impact_oscillator(r, s, ζ).at(ω)`` equals
``LinearSystem.impact_oscillator(ω, r, s, ζ)`` bit for bit.
"""

from __future__ import annotations

import math

from ._structure import EngineOrderForcing, Stops, Structure
from .parameters import check_range

__all__ = ["impact_oscillator"]


def impact_oscillator(restitution: float, stop: float, zeta: float = 0.0) -> Structure:
    """x'' + 2ζx' + x = cos ωτ, x ≤ s, impact law x'⁺ = −r x'⁻ (σ plays ω).

    Parameters
    ----------
    restitution : float
        r in [0, 1].
    stop : float
        Stop position s (finite; s > 0 puts the rest position inside the gap).
    zeta : float
        Damping ratio ζ in [0, 1) (a given damping matrix [[2ζ]]).

    Returns
    -------
    Structure
        One coordinate ``x``, one-sided stop (−∞, s].

    Examples
    --------
    >>> impact_oscillator(0.8, 1.0).at(2.0).omega
    2.0
    """
    s = check_range("stop", stop, -1e6, 1e6)
    z = check_range("zeta", zeta, 0.0, 1.0, hi_open=True)
    return Structure(
        mass=[[1.0]],
        stiffness0=[[1.0]],
        stiffness1=[[0.0]],
        forcing=EngineOrderForcing((1.0,), order=1.0),
        stops=Stops(0, -math.inf, s, restitution=restitution, direction=(1.0,), law="newton"),
        damping=[[2.0 * z]],
        names=("x",),
        title="impact oscillator",
        attrs={"structure": "impact_oscillator", "restitution": float(restitution),
               "stop": s, "zeta": z},
    )
