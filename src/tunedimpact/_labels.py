"""CF-labelled xarray variables, the one helper every result-building module shares.

Results are dimensionless (z = (θ/ψ₀, ψ/ψ₀), τ = ω₀t, σ = Ω/ω₀). CF ``units`` must be
UDUNITS strings, so a scaled quantity has ``units = "1"`` and its scale in ``comment``
(:data:`SCALES`); "psi0" and the like are never written as units.
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: The scales of the dimensionless results: name used in the code → CF ``comment``.
SCALES = {
    "psi0": "dimensionless: in units of the rattle angle ψ₀ (x = θ/ψ₀, y = ψ/ψ₀; "
            "times L for the tip displacement)",
    "psi0 omega0": "dimensionless: in units of ψ₀ω₀ (rate of x or y per unit of τ = ω₀t)",
    "1/omega0": "dimensionless time τ = ω₀t (in units of 1/ω₀)",
    "1/T": "dimensionless: per forcing period T = 2π/(nσ)",
    "omega0": "dimensionless: in units of ω₀, the blade's natural frequency at rest",
}


def cf_attrs(long_name: str, units: str = "1") -> dict[str, str]:
    """``{"long_name", "units"[, "comment"]}`` with a scale name of :data:`SCALES` written as
    ``units = "1"`` and the scale in ``comment``.

    Parameters
    ----------
    long_name : str
    units : str
        A UDUNITS string (``"1"``, ``"rad"``, ``"m"``) or a key of :data:`SCALES`.

    Returns
    -------
    dict
    """
    if units in SCALES:
        return {"long_name": long_name, "units": "1", "comment": SCALES[units]}
    return {"long_name": long_name, "units": units}


def cf_variable(values: Any, dims: tuple[str, ...] | str, long_name: str,
                units: str = "1") -> tuple:
    """``(dims, array, attrs)`` for an ``xarray.Dataset`` constructor (attrs: :func:`cf_attrs`)."""
    return (dims, np.asarray(values), cf_attrs(long_name, units))
