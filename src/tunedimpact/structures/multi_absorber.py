"""The paper's pendulum blade carrying m ≥ 1 pendulum absorbers, as a structure.

The blade (tip mass M on a massless bar of length L, torsional spring K_t, pivot at hub
radius R) carries absorber i, a pendulum of mass m_i = μ_i M and length d_i = γ_i L pivoted at
α_i L along the bar, swinging through the angle ψ_i relative to the blade; every absorber
touches the blade only (at its own stops), never another absorber. With
z = (x, y₁, …, y_m) = (θ, ψ₁, …, ψ_m)/ψ₀, τ = ω₀t and σ = Ω/ω₀ the same Lagrangian as the
paper's Section 2 gives (docs/theory.md, "Several absorbers on one blade")

    M₀₀ = 1 + Σ μ_i(α_i+γ_i)²,  M₀ᵢ = μ_iγ_i(α_i+γ_i),  Mᵢᵢ = μ_iγ_i²,  Mᵢⱼ = 0 (i ≠ j),
    K₀ = diag(1, 0, …, 0),
    K₁,₀₀ = δ(1 + Σ μ_i(α_i+γ_i)),  K₁,₀ᵢ = δμ_iγ_i,  K₁,ᵢᵢ = μ_iγ_i(α_i+δ),  K₁,ᵢⱼ = 0,

with γ_i = (α_i+δ)/ñ_i² (Eq. 9 for each absorber: with the blade held, absorber i swings at
ñ_iσ). For m = 1 these are the paper's matrices, computed by the same floating-point
operations, so ``multi_absorber_blade([Absorber(...)])`` gives the engine the matrices of
:func:`~tunedimpact.structures.paper_blade` bit for bit.

At a stop of absorber i only the blade and that absorber exchange an impulse; the others
keep their absolute velocities. The jump z'⁺ = z'⁻ − (1+e_i) y_i'⁻ u⁽ⁱ⁾ then has
u⁽ⁱ⁾₀ = −ε_i, u⁽ⁱ⁾ᵢ = 1 and u⁽ⁱ⁾ⱼ = ε_i(α_j+γ_j)/γ_j (j ≠ i), where ε_i is the one-absorber
coefficient of the chosen law for absorber i alone (:func:`~tunedimpact.structures.parameters.impact_direction`):
``"pivot"`` (momentum-consistent: u⁽ⁱ⁾ = M⁻¹eᵢ/(M⁻¹)ᵢᵢ, kinetic energy conserved at e = 1)
or ``"paper"`` (the hub-centre angular momentum of Eq. 4).

:func:`multi_absorber_tuning` gives the structures as a
:class:`~tunedimpact.structures.TuningFamily` in one absorber's tuning, for
:func:`tunedimpact.analysis.structural_linear.no_resonance_band`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ._structure import EngineOrderForcing, Stops, Structure, TuningFamily
from .parameters import (
    _BIG,
    _MAX_MASS_CONDITION,
    _SMALL,
    IMPACT_LAWS,
    ParameterError,
    check_damping_ratios,
    check_range,
    check_sigma,
)

__all__ = ["Absorber", "multi_absorber_blade", "multi_absorber_tuning"]


@dataclasses.dataclass(frozen=True)
class Absorber:
    """One pendulum absorber on the paper's blade: mass, tuning, placement, stops.

    Parameters
    ----------
    mass_ratio : float
        μ_i = m_i/M, absorber mass over the blade's tip mass; 1e-12 ≤ μ_i ≤ 1e6.
    tuning : float
        ñ_i, the absorber's tuning order: with the blade held it swings at ñ_iσ. Its path
        length ratio is γ_i = d_i/L = (α_i+δ)/ñ_i² (Eq. 9); 1e-12 ≤ ñ_i ≤ 1e6.
    alpha : float
        α_i, the pivot position along the blade as a fraction of L; 0 < α_i < 1.
    gap : float
        Rattle space: stops at y_i = ±gap, in units of the reference angle ψ₀ (the paper's
        absorber: 1, i.e. ±ψ₀); 1e-12 ≤ gap ≤ 1e6.
    restitution : float
        e_i, the coefficient of restitution at its stops; 0 ≤ e_i ≤ 1.

    Examples
    --------
    >>> Absorber(mass_ratio=0.012, tuning=2.95).gap
    1.0
    """

    mass_ratio: float = 0.024
    tuning: float = 3.007
    alpha: float = 0.84
    gap: float = 1.0
    restitution: float = 0.8

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "mass_ratio", check_range("mass_ratio", self.mass_ratio, _SMALL, _BIG))
        set_(self, "tuning", check_range("tuning", self.tuning, _SMALL, _BIG))
        set_(self, "alpha", check_range("alpha", self.alpha, 0.0, 1.0, lo_open=True,
                                        hi_open=True))
        set_(self, "gap", check_range("gap", self.gap, _SMALL, _BIG))
        set_(self, "restitution", check_range("restitution", self.restitution, 0.0, 1.0))

    def gamma(self, delta: float) -> float:
        """γ_i = d_i/L = (α_i + δ)/ñ_i² on a blade of hub radius ratio δ (Eq. 9).

        Parameters
        ----------
        delta : float
            δ = R/L ≥ 0.

        Returns
        -------
        float
        """
        return (self.alpha + delta) / self.tuning**2


_ABSORBER_FIELDS = tuple(f.name for f in dataclasses.fields(Absorber))


def _absorber(i: int, item: Any) -> Absorber:
    """An Absorber from an Absorber or a mapping, errors naming ``absorbers[i].field``."""
    if isinstance(item, Absorber):
        return item
    if not isinstance(item, Mapping):
        raise ParameterError(f"absorbers[{i}]", item, "an Absorber or a mapping of its fields",
                             problem="has the wrong type")
    unknown = sorted(set(item) - set(_ABSORBER_FIELDS))
    if unknown:
        raise ParameterError(f"absorbers[{i}]", unknown[0], f"one of {_ABSORBER_FIELDS}",
                             problem="is not a field")
    try:
        return Absorber(**item)
    except ParameterError as err:
        # Same message, the field named by its place ("is not finite" etc. kept).
        head = f"{err.field} = {err.value!r} "
        problem = str(err)[len(head):].rsplit(": must be ", 1)[0]
        raise ParameterError(f"absorbers[{i}].{err.field}", err.value, err.allowed,
                             problem=problem) from None


def _absorbers(absorbers: Any) -> list[Absorber]:
    if isinstance(absorbers, Absorber | Mapping | str) or not isinstance(absorbers, Sequence):
        raise ParameterError("absorbers", absorbers, "a sequence of at least one Absorber",
                             problem="has the wrong type")
    ab = [_absorber(i, a) for i, a in enumerate(absorbers)]
    if not ab:
        raise ParameterError("absorbers", [], "a sequence of at least one Absorber")
    return ab


def multi_absorber_blade(
    absorbers: Sequence[Absorber | Mapping[str, Any]],
    *,
    delta: float = 0.67,
    order: float | int | str = 3.0,
    force: float = 0.005,
    damping: float | Sequence[float] = 0.0,
    impact_law: str = "pivot",
) -> Structure:
    """The paper's blade with m ≥ 1 pendulum absorbers (module notes) as a structure.

    Parameters
    ----------
    absorbers : sequence of Absorber (or of mappings of its fields)
        The m ≥ 1 absorbers, each with its own μ_i, ñ_i, α_i, rattle space and e_i; their
        order is that of the coordinates y₁ … y_m.
    delta : float
        δ = R/L, hub radius over blade length (shared by all absorbers); 0 ≤ δ ≤ 1e6.
    order : float, int or str
        Engine order n of the excitation (``"3/2"`` allowed); 1e-12 ≤ n ≤ 1e6.
    force : float
        f = F L/(K_t ψ₀), the dimensionless force amplitude on the blade; 0 ≤ f ≤ 1e6.
    damping : float or sequence of float
        Modal damping ratios ζ_k in [0, 1), one per mode in ascending order of frequency
        (m + 1 of them), or one ratio for all: C(σ) = MΦ diag(2ζ_kω_k)ΦᵀM with the
        mass-normalised modes at each σ, the paper's "simple modal damping" as
        :func:`~tunedimpact.structures.parameters.damping_matrix` defines it for m = 1.
    impact_law : {"pivot", "paper"}
        ``"pivot"`` (default): momentum-consistent impacts, u = M⁻¹eᵢ/(M⁻¹)ᵢᵢ, which
        conserve kinetic energy at e = 1. ``"paper"``: the paper's Eq. (4) for the struck
        absorber (module notes). Either way the other absorbers keep their absolute velocity.

    Returns
    -------
    Structure
        Coordinates ``x, y1, …, ym`` in units of ψ₀; one :class:`Stops` per absorber at
        ±gap_i with e_i; forcing f·(1, 0, …, 0) of order n on the blade; the modal damping
        above; ``attrs`` with every parameter (``mass_ratio_1``, ``gamma_1``, …).

    Raises
    ------
    ParameterError
        Naming the field (``absorbers[1].tuning``, ``delta``, …), its value and its range.

    Examples
    --------
    >>> s = multi_absorber_blade([Absorber(0.012, 2.95), Absorber(0.012, 3.05)])
    >>> s.names, s.constrained
    (('x', 'y1', 'y2'), (1, 2))
    """
    ab = _absorbers(absorbers)
    m = len(ab)
    d = check_range("delta", delta, 0.0, _BIG)
    n_order = check_range("order", order, _SMALL, _BIG, fractions=True)
    f = check_range("force", force, 0.0, _BIG)
    if impact_law not in IMPACT_LAWS:
        raise ParameterError("impact_law", impact_law, f"one of {IMPACT_LAWS}")
    zeta = check_damping_ratios(damping, m + 1)

    mu = [a.mass_ratio for a in ab]
    al = [a.alpha for a in ab]
    g = [a.gamma(d) for a in ab]
    for i, a in enumerate(ab):
        # As for the paper's Parameters: beyond this absorber i's block of M is singular to
        # working precision (a huge γ_i, i.e. a tiny ñ_i).
        size = mu[i] * (al[i] + g[i]) ** 2 if math.isfinite(g[i]) else math.inf
        if not g[i] > 0.0 or not size <= _MAX_MASS_CONDITION:
            raise ParameterError(
                f"absorbers[{i}].tuning", a.tuning,
                f"large enough that μ(α+γ)² ≤ {_MAX_MASS_CONDITION:g} (here γ = {g[i]:.3g}, "
                f"μ = {mu[i]:g}): otherwise the mass matrix is singular to working precision")

    # The expressions below are those of parameters.mass_matrix / stiffness_matrix /
    # impact_direction term by term, so that m = 1 reproduces them bit for bit.
    mass = np.zeros((m + 1, m + 1))
    m00 = 1.0
    for i in range(m):
        m00 = m00 + mu[i] * (al[i] + g[i]) ** 2
        mass[0, i + 1] = mass[i + 1, 0] = mu[i] * g[i] * (al[i] + g[i])
        mass[i + 1, i + 1] = mu[i] * g[i] ** 2
    mass[0, 0] = m00
    c00 = 1.0  # K₁,₀₀ = δ·c00
    for i in range(m):
        c00 = c00 + mu[i] * (al[i] + g[i])
    k1 = np.zeros((m + 1, m + 1))
    k1[0, 0] = d * c00
    for i in range(m):
        k1[0, i + 1] = k1[i + 1, 0] = d * mu[i] * g[i]
        k1[i + 1, i + 1] = mu[i] * g[i] * (al[i] + d)
    k0 = np.zeros((m + 1, m + 1))
    k0[0, 0] = 1.0

    def exact_stiffness(sigma: Any) -> np.ndarray:
        s2 = check_sigma(sigma) ** 2
        k = np.zeros(s2.shape + (m + 1, m + 1))
        k[..., 0, 0] = 1.0 + d * s2 * c00
        for i in range(m):
            k[..., 0, i + 1] = k[..., i + 1, 0] = d * mu[i] * g[i] * s2
            k[..., i + 1, i + 1] = mu[i] * g[i] * s2 * (al[i] + d)
        return k

    stops = []
    for i, a in enumerate(ab):
        if impact_law == "paper":
            eps = g[i] * mu[i] * (al[i] + d + g[i]) / (
                1.0 + d + mu[i] * (al[i] + g[i]) * (al[i] + g[i] + d))
        else:
            eps = mass[0, i + 1] / (1.0 + mu[i] * (al[i] + g[i]) ** 2)
        u = [-eps] + [eps * (al[j] + g[j]) / g[j] for j in range(m)]
        u[i + 1] = 1.0
        stops.append(Stops(i + 1, -a.gap, a.gap, restitution=a.restitution,
                           direction=tuple(u), law=impact_law))

    attrs: dict[str, Any] = {"structure": "multi_absorber_blade", "n_absorbers": m,
                             "delta": d, "order": n_order, "force": f,
                             "impact_law": impact_law}
    for k, z in enumerate(zeta):
        attrs[f"zeta{k + 1}"] = z
    for i, a in enumerate(ab):
        for name in _ABSORBER_FIELDS:
            attrs[f"{name}_{i + 1}"] = getattr(a, name)
        attrs[f"gamma_{i + 1}"] = g[i]
    return Structure(
        mass=mass,
        stiffness0=k0,
        stiffness1=k1,
        forcing=EngineOrderForcing((1.0,) + (0.0,) * m, order=n_order, amplitude=f),
        stops=tuple(stops),
        modal_damping=zeta,
        names=("x",) + tuple(f"y{i + 1}" for i in range(m)),
        units=("psi0",) * (m + 1),
        title=f"blade with {m} pendulum absorber{'s' if m > 1 else ''}",
        exact_stiffness=exact_stiffness,
        attrs=attrs,
    )


def multi_absorber_tuning(
    absorbers: Sequence[Absorber | Mapping[str, Any]], which: int = 0, **blade: Any
) -> TuningFamily:
    """The structures of :func:`multi_absorber_blade` as a family in one absorber's tuning.

    Only ñ_w of absorber ``which`` varies; M and K₁ are quadratic in its γ_w = (α_w+δ)/ñ_w²
    and K₀ does not depend on it, which is what
    :func:`tunedimpact.analysis.structural_linear.no_resonance_band` needs. For one absorber
    it is :func:`~tunedimpact.structures.paper_blade_tuning`.

    Parameters
    ----------
    absorbers : sequence of Absorber (or of mappings of its fields)
        As for :func:`multi_absorber_blade`; absorber ``which``'s tuning is the reference.
    which : int
        Index of the absorber whose tuning varies, in [0, m).
    **blade
        The other keywords of :func:`multi_absorber_blade` (``delta``, ``order``, …).

    Returns
    -------
    TuningFamily
        t = ñ_w ∈ (0, ∞).

    Examples
    --------
    >>> fam = multi_absorber_tuning([Absorber(0.012, 2.95), Absorber(0.012, 3.05)], which=1)
    >>> fam.reference
    3.05
    """
    ab = _absorbers(absorbers)
    if isinstance(which, bool) or not isinstance(which, int | np.integer) or not (
            0 <= which < len(ab)):
        raise ParameterError("which", which, f"an absorber index in [0, {len(ab)})")
    which = int(which)
    ref = multi_absorber_blade(ab, **blade)  # validates the blade keywords once, here
    ad = ab[which].alpha + ref.attrs["delta"]

    def build(nt: float) -> Structure:
        tuned = list(ab)
        tuned[which] = dataclasses.replace(ab[which], tuning=float(nt))
        return multi_absorber_blade(tuned, **blade)

    return TuningFamily(
        build=build,
        name=f"tuning_{which + 1}",
        to_variable=lambda nt: ad / nt**2,
        from_variable=lambda gm: math.sqrt(ad / gm),
        degree=2,
        reference=ab[which].tuning,
    )
