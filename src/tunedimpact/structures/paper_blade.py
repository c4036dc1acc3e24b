"""The paper's blade with its pendulum absorber as a :class:`~tunedimpact.structures.Structure`.

Coordinates z = (x, y) = (θ/ψ₀, ψ/ψ₀), stops at y = ±1, forcing f cos(nστ) on the blade
(paper Section 2). The matrices are those of :mod:`tunedimpact.structures.parameters`: M as
:func:`~tunedimpact.structures.parameters.mass_matrix`, and K(σ) = K₀ + σ²K₁ with

    K₀ = diag(1, 0),    K₁ = [[δ(1 + μ(α+γ)), δμγ], [δμγ, μγ(α+δ)]],

checked against :func:`~tunedimpact.structures.parameters.stiffness_matrix` at σ = 0, 1, 2 when the
structure is built; the engine gets stiffness_matrix itself, so
``paper_blade(p).at(σ)`` equals ``LinearSystem.from_parameters(p, σ)`` bit for bit.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ._structure import EngineOrderForcing, Stops, Structure, TuningFamily
from .parameters import (
    ParameterError,
    Parameters,
    impact_direction,
    mass_matrix,
    stiffness_matrix,
)

__all__ = ["paper_blade", "paper_blade_tuning", "paper_parameters"]


def _parameters(source: Any) -> tuple[Parameters, dict[str, Any]]:
    if isinstance(source, Parameters):
        return source, {}
    design = getattr(source, "design", None)  # a DesignFile from load_design
    params = getattr(source, "parameters", None)
    if isinstance(params, Parameters):
        source = design if design is not None else params
        if design is None:
            return params, {}
    to_parameters = getattr(source, "to_parameters", None)
    if to_parameters is None:
        raise ParameterError("source", type(source).__name__,
                             "Parameters, a Design or a DesignFile (load_design)",
                             problem="has the wrong type")
    physical = {}
    for key in ("blade_length", "hub_radius", "omega0", "rattle_angle"):
        v = getattr(source, key, None)
        if isinstance(v, int | float) and v is not None:
            physical[f"design_{key}"] = float(v)
    return to_parameters(), physical


def paper_blade(source: Any) -> Structure:
    """The paper's blade–absorber model (Eqs. 1–4) as a structure.

    Parameters
    ----------
    source : Parameters, Design or DesignFile
        The dimensionless parameters, or a physical design (``structures.units.Design``, or the result
        of ``structures.units.load_design``) whose :meth:`to_parameters` gives them. Needs μ > 0 (the
        mass matrix of the bare blade, μ = 0, is singular: use :mod:`tunedimpact.analysis.linear`).

    Returns
    -------
    Structure
        Coordinates ``x``, ``y`` in units of ψ₀; stops on ``y`` at ±1 with the parameters'
        restitution and impact law (``impact_law``); modal damping ``p.damping``; forcing
        f·(1, 0) of order n. ``attrs`` hold the parameters (and the design's physical scales
        ``design_omega0`` [rad/s], ``design_rattle_angle`` [rad] … when built from one).

    Examples
    --------
    >>> s = paper_blade(Parameters())
    >>> s.names, s.constrained, s.order
    (('x', 'y'), (1,), 3.0)
    """
    p, physical = _parameters(source)
    if p.mass_ratio <= 0.0:
        raise ParameterError("mass_ratio", p.mass_ratio, "> 0 for the blade–absorber structure")
    mu, a, g, d = p.mass_ratio, p.alpha, p.gamma, p.delta
    k1 = np.array([[d * (1.0 + mu * (a + g)), d * mu * g], [d * mu * g, mu * g * (a + d)]])
    return Structure(
        mass=mass_matrix(p),
        stiffness0=np.diag([1.0, 0.0]),
        stiffness1=k1,
        forcing=EngineOrderForcing((1.0, 0.0), order=p.order, amplitude=p.force),
        stops=Stops(1, -1.0, 1.0, restitution=p.restitution,
                    direction=tuple(impact_direction(p)), law=p.impact_law),
        modal_damping=p.damping,
        names=("x", "y"),
        units=("psi0", "psi0"),
        title="blade with pendulum absorber (paper)",
        exact_stiffness=lambda sigma: stiffness_matrix(p, sigma),
        attrs={"structure": "paper_blade", **p.to_attrs(), **physical},
    )


def paper_blade_tuning(source: Any) -> TuningFamily:
    """The paper's structures as a family in the absorber tuning ñ (γ = (α+δ)/ñ², Eq. 9).

    M and K₁ are quadratic in γ and K₀ does not depend on it, which is what
    :func:`tunedimpact.analysis.structural_linear.no_resonance_band` needs.

    Parameters
    ----------
    source : Parameters, Design or DesignFile
        As for :func:`paper_blade`; every field but the tuning is held fixed.

    Returns
    -------
    TuningFamily
        t = ñ ∈ (0, ∞).
    """
    p, _ = _parameters(source)
    ad = p.alpha + p.delta
    return TuningFamily(
        build=lambda nt: paper_blade(p.replace(tuning=float(nt))),
        name="tuning",
        to_variable=lambda nt: ad / nt**2,
        from_variable=lambda gm: math.sqrt(ad / gm),
        degree=2,
        reference=p.tuning,
    )


def paper_parameters(structure: Structure) -> Parameters:
    """The :class:`~tunedimpact.structures.parameters.Parameters` a :func:`paper_blade` structure describes.

    For the analyses that read the paper's own quantities (e.g. the blade-angle peak of
    :func:`tunedimpact.analysis.sweeps.peak_response`): the structure must be one that
    :func:`paper_blade` builds, with any forcing amplitude (``Structure.with_force``).

    Parameters
    ----------
    structure : Structure

    Returns
    -------
    Parameters
        With ``force`` the structure's forcing amplitude; ``paper_blade`` of it rebuilds
        the same matrices, forcing, stops and damping.

    Raises
    ------
    ParameterError
        If the structure is not (or no longer, after ``replace``) the paper's blade.
    """
    if not isinstance(structure, Structure):
        raise ParameterError("structure", type(structure).__name__, "a Structure",
                             problem="has the wrong type")
    attrs = structure.attrs
    if attrs.get("structure") == "paper_blade":
        p = Parameters.from_attrs(attrs).replace(force=structure.forcing.amplitude)
        ref = paper_blade(p)
        if (np.array_equal(ref.mass, structure.mass)
                and np.array_equal(ref.stiffness0, structure.stiffness0)
                and np.array_equal(ref.stiffness1, structure.stiffness1)
                and ref.forcing == structure.forcing and ref.stops == structure.stops
                and ref.modal_damping == structure.modal_damping
                and structure.damping is None):
            return p
    raise ParameterError("structure", structure.title or "<untitled>",
                         "the paper's blade as built by paper_blade (this analysis reads the "
                         "paper's blade angle x)")
