"""Travelling-wave orbits of a tuned bladed disk, found on one shift interval by symmetry.

Symmetry
    Blade j of a tuned disk (:func:`~tunedimpact.structures.bladed_disk`) is forced by
    Re(F e^{iωτ + 2πiqj/N}), ω = nσ, T = 2π/ω, with q ≡ −n (mod N) for the default backward
    wave (q ≡ n forward; :func:`tunedimpact.analysis.cyclic.forced_harmonic`). Let P shift the
    sectors by one, (Pz)_{j+1} = z_j (indices mod N). P commutes with M, C, K (block-circulant),
    maps every stop, impact direction and restitution onto its neighbour's, and moves the
    forcing in time: (P^r b)(τ) = b(τ + δ_r) with δ_r = ((−rq) mod N)·T/N. So if z(τ) is a
    motion, so is P^{−r}z(τ + δ_r), and a travelling-wave orbit is a motion with

        z(τ + δ) = P^r z(τ)   and   z(τ + T) = z(τ).

    With r = 1 this is the engine-order relation z(τ + Δ) = P z(τ), Δ = 2π/(Nσ) = nT/N
    (backward wave; Δ is taken mod T). The shortest interval is δ = gT/N with
    g = gcd(q, N) (g = N for q = 0), reached by the r ∈ [0, N) with −rq ≡ g (mod N)
    (the smallest such r that is coprime to g; r = 0, δ = T when q = 0 and for N = 1).
    The orbit is then fixed by the map s ↦ P^{−r} φ(τ₀ + δ, τ₀, s) over ONE interval δ, a
    fraction g/N of the period: the unknowns are the impacts of every absorber within
    [τ₀, τ₀ + δ), and the periodicity condition is that the first impact recurs at τ₀ + δ
    on the shifted absorber with the shifted state. L = N/g intervals make a period; a
    fixed point of this map satisfies z(τ₀ + T) = P^{rL} z(τ₀) = Q^r z(τ₀), Q = P^{N/g}, so
    (r coprime to g) it is T-periodic exactly when z = Qz, blades N/g apart moving
    identically, which the solver checks. With Qz = z the relation is equivalent to the
    engine-order relation z(τ + δ₁) = P z(τ).

Multipliers
    Let J_δ be the Jacobian over one interval (flights and the saltation matrix of every
    impact in it), based just before the first impact(s) at τ₀, where the state is the same
    on blades N/g apart, and W = P^{−r} as a permutation of the state. Because the flow from τ₀ + lδ is the flow from τ₀ conjugated by W^{−l}, the
    Jacobian over interval l is W^{−l} J_δ W^l, and the full-period monodromy is

        M_T = Π_{l=L−1..0} W^{−l} J_δ W^{l} = W^{−L} G^L,    G = W J_δ.

    W^{−L} = Q^r with Q = P^{L} (the blades L apart) commutes with G, and Q^g = I. In the
    Fourier basis of Q (vectors z_j = e^{2πipj/N} u_{j mod L}, Q-eigenvalue e^{−2πip/g},
    p = 0 … g−1: the sector harmonics q' ≡ p mod g) G is block-diagonal, and every Floquet
    multiplier of the full disk is μ = e^{−2πipr/g} ν^L with ν an eigenvalue of G's block
    p. For g = 1 (gcd(n, N) = 1) simply μ = ν^N. ν is the multiplier of one shift step: a
    perturbation with G v = ν v comes back after δ as ν P^r v. ν → +1 is a bifurcation
    within the travelling waves (a fold or a symmetry breaking of the wave's own motion,
    the new orbit still a travelling wave); any other ν on the unit circle breaks the
    travelling-wave symmetry (ν = −1: blades alternate along the wave; complex ν: a
    modulation along the wave; p ≠ 0: blades N/g apart stop moving alike): the onset of a
    localised response. The eigenvector's energy per nodal diameter is reported.

Simultaneous impacts
    Blades that the symmetry maps onto one another without a time shift (N/g apart, and
    for symmetric stops blades whose forcing is opposite) impact at the same instant. Their
    absorbers' impact laws act on different sectors (checked: c_a·U_b = 0), so the impacts
    commute and are rows of the impact list at one time with zero-length flights between.
    The products of their saltation matrices differ between orders by terms
    X_b A X_a + X_a A X_b (X_i = (1 + e)U_i c_iᵀ on the velocities), which vanish for undamped
    disks and sector-diagonal damping; the disk's modal damping couples the sectors through
    C (at O(ζκ)). The return map is then only piecewise smooth at such an orbit (a
    perturbation splits the simultaneous impacts, in an order that depends on its sign),
    and its one-sided Jacobians differ: the multipliers reported are those of the row order
    of the impact list carried along the wave (each interval takes its impacts in the
    shifted order of the first; the default seed: sectors ascending). Measured spread
    against other orders (``full_orbit().monodromy()`` with each group's rows permuted at
    random; reversing the order happens to change nothing, 1e-14): N = 12, ζ = 1 %,
    σ = 0.355: 3e-8; N = 6 (all six absorbers at one instant, neighbours included),
    ζ = 1 %, σ = 0.35: 2.5e-6. Undamped: 1e-14. For the same reason Q maps the row order
    onto another one, so G commutes with Q only to that size (‖QGQ⁻¹ − G‖/‖G‖ = 2e-6 at
    N = 6, 3e-8 at N = 12), and the block multipliers differ from the eigenvalues of
    W^{−L}G^L (the exact product in the carried order, :meth:`TravellingWaveOrbit.monodromy`)
    by 8e-8 resp. 7e-10 of |μ|max — inside the spread between orders.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import xarray as xr

from .._labels import cf_attrs, cf_variable
from ..structures import Structure
from ..structures.parameters import ParameterError, check_range, check_sigma
from ._orbitscan import stationary_points
from .orbits import (
    _MAX_ZEROS,
    Orbit,
    _constraint_reset,
    _fly,
    _stability_flags,
    _stays_inside,
    flight_model,
    impact_surfaces,
    saltation_matrix,
    shooting_residual,
)

__all__ = [
    "ShiftSymmetry",
    "force_stability_changes",
    "TravellingWaveOrbit",
    "shift_symmetry",
    "stability_changes",
    "travelling_wave_curve",
    "travelling_wave_guess",
    "travelling_wave_orbit",
]

# Impacts closer than this share of the period are one simultaneous group.
_SIMULTANEOUS = 1e-9
# Relative tolerance of the symmetry checks of the disk's matrices and forcing.
_SYM_RTOL = 1e-11


@dataclasses.dataclass(frozen=True, eq=False)
class ShiftSymmetry:
    """The space-time symmetry z(τ + δ) = P^r z(τ) of a tuned disk's travelling waves.

    Attributes
    ----------
    n_blades, sector_dof : int
        N and the coordinates per sector s.
    q : int
        Forced harmonic: blade j's force ∝ e^{2πiqj/N}, q in [0, N).
    h : int
        The nodal diameter min(q, N − q) of the wave.
    shift : int
        r, sectors per step: the smallest r ≥ 1 coprime to g with −rq ≡ g (mod N)
        (0 for q = 0 or N = 1).
    fraction : int
        g = gcd(q, N): δ = g·T/N.
    steps : int
        L = N/g steps per forcing period.
    perm : ndarray (2Ns,) of int
        (W s)[i] = s[perm[i]], W = P^{−r} on the state (z, z').
    constraint_image : ndarray (k,) of int
        The constraint P^r maps constraint i to (its absorber shifted r sectors on).
    """

    n_blades: int
    sector_dof: int
    q: int
    h: int
    shift: int
    fraction: int
    steps: int
    perm: np.ndarray
    constraint_image: np.ndarray

    def interval(self, omega: float) -> float:
        """δ = g·2π/(Nω), the shift interval.

        Parameters
        ----------
        omega : float
            Forcing frequency ω = nσ > 0 (per unit of dimensionless time τ).

        Returns
        -------
        float
            δ in dimensionless time τ, in (0, T], T = 2π/ω.
        """
        return self.fraction * 2.0 * math.pi / (self.n_blades * omega)

    def shifted(self, s: np.ndarray, steps: int = 1) -> np.ndarray:
        """P^{r·steps} applied to state(s): the orbit's state ``steps`` intervals later.

        Parameters
        ----------
        s : array_like (…, 2Ns)
            States (z, z').
        steps : int
            Number of shift steps (any integer).

        Returns
        -------
        ndarray
        """
        n, sd = self.n_blades, self.sector_dof
        idx = _sector_perm(n, sd, -self.shift * steps)
        return np.asarray(s)[..., idx]

    def image(self, constraint: Any, steps: int = 1) -> Any:
        """Constraint index(es) after ``steps`` shifts.

        Parameters
        ----------
        constraint : int or array_like of int
            Indices into the disk's constraints.
        steps : int
            Number of shift steps (≥ 0).

        Returns
        -------
        int or ndarray
        """
        c = np.asarray(constraint)
        for _ in range(steps % self.n_blades if self.n_blades > 1 else 0):
            c = self.constraint_image[c]
        return c


def _sector_perm(n: int, s: int, r: int) -> np.ndarray:
    """Index array of (P^{−r} s)[i] = s[perm[i]] on the state (z, z'), (P^{−r}z)_j = z_{j+r}."""
    j = np.arange(n)
    block = (((j + r) % n)[:, None] * s + np.arange(s)[None, :]).ravel()
    return np.concatenate([block, block + n * s])


def _speed(sigma: Any) -> float:
    """One rotor speed σ > 0 (a grid goes to :func:`travelling_wave_curve`)."""
    sig = check_sigma(sigma, positive=True)
    if sig.size != 1:
        raise ParameterError("sigma", f"<{sig.size} speeds>",
                             "one speed σ > 0 (travelling_wave_curve takes a grid)")
    return float(sig.reshape(()))


def _check_branch(branch: Any) -> int | None:
    if branch is None:
        return None
    if isinstance(branch, bool) or not isinstance(branch, int | np.integer) \
            or branch not in (0, 1):
        raise ParameterError("branch", branch, "None, 0 or 1")
    return int(branch)


def _check_disk(disk: Any) -> tuple[int, int]:
    if not isinstance(disk, Structure) or disk.attrs.get("structure") != "bladed_disk":
        raise ParameterError("disk", getattr(disk, "title", type(disk).__name__),
                             "a Structure built by bladed_disk", problem="has the wrong type")
    n, s = int(disk.attrs["n_blades"]), int(disk.attrs["sector_dof"])
    if n * s != disk.ndof:
        raise ParameterError("disk", disk.title, f"{n} sectors of {s} coordinates")
    if int(disk.attrs.get("mistuned", 0)):
        raise ParameterError("disk", f"<mistuned: {disk.attrs.get('mistuning')}>",
                             "a tuned disk (travelling waves need the cyclic symmetry)")
    if not disk.stops:
        raise ParameterError("disk.stops", "()", "at least one absorber with stops")
    return n, s


def shift_symmetry(disk: Structure, sigma: float) -> ShiftSymmetry:
    """The travelling-wave symmetry of a tuned disk at σ, checked on its matrices.

    Parameters
    ----------
    disk : Structure
        A tuned disk from :func:`~tunedimpact.structures.bladed_disk` (any sector).
    sigma : float
        σ > 0 (the modal damping and K(σ) are checked at this speed).

    Returns
    -------
    ShiftSymmetry
        r, g, L, the state permutation and the constraint map (module notes).

    Raises
    ------
    ParameterError
        Not a tuned bladed disk, or its matrices, stops or forcing do not have the symmetry.
    """
    from .cyclic import forced_harmonic

    n, s = _check_disk(disk)
    sig = _speed(sigma)
    q, h = forced_harmonic(disk)
    if n == 1 or q == 0:
        r, g = 0, n
    else:
        g = math.gcd(q, n)
        # r coprime to g, so that P^{rL} = Q^r generates the same group as Q = P^{N/g}: a
        # fixed point of the one-interval map is then T-periodic exactly when blades N/g
        # apart move alike (the smallest r with −rq ≡ g can share a factor with g, e.g.
        # N = 12, forward n = 3: r = 3, P^{rL} = I). One always exists: r ≡ r₀ (mod N/g)
        # with r₀ invertible mod N/g, and r₀ + k·N/g, k < g, avoids every prime of g.
        r = next(rr for rr in range(1, n) if (-rr * q) % n == g and math.gcd(rr, g) == 1)
    sysm = disk.at(sig)
    perm = _sector_perm(n, s, r)
    zperm = perm[:n * s]
    for name, a in (("mass", sysm.mass), ("damping", sysm.damping),
                    ("stiffness", sysm.stiffness)):
        scale = max(float(np.max(np.abs(a))), 1e-300)
        if np.max(np.abs(a[np.ix_(zperm, zperm)] - a)) > _SYM_RTOL * scale:
            raise ParameterError("disk", f"<{name} not cyclic>", "a tuned disk (block-circulant "
                                 "matrices)")
    omega = sysm.omega
    delta = g * 2.0 * math.pi / (n * omega)
    fc = sysm.complex_force
    # W b(τ + δ) = b(τ): the shifted forcing, one interval later, is the forcing.
    if np.max(np.abs(fc[zperm] * np.exp(1j * omega * delta) - fc)) > 1e-9 * max(
            float(np.max(np.abs(fc))), 1e-300):
        raise ParameterError("disk.forcing", "<phases>", "an engine-order travelling wave")
    cons = sysm.constraints
    image = np.empty(len(cons), dtype=np.int64)
    inv = np.argsort(zperm)  # (P^r c) = c[inv]
    for i, c in enumerate(cons):
        target = np.asarray(c.normal, float)[inv]
        u = np.asarray(c.direction, float)[inv]
        hit = [m for m, d in enumerate(cons)
               if np.allclose(np.asarray(d.normal, float), target, rtol=0, atol=1e-14)
               and np.allclose(np.asarray(d.direction, float), u, rtol=1e-12, atol=1e-14)
               and d.lower == c.lower and d.upper == c.upper
               and d.restitution == c.restitution]
        if len(hit) != 1:
            raise ParameterError("disk.stops", f"<stop {i}>", "the same stops on every sector")
        image[i] = hit[0]
    return ShiftSymmetry(n, s, int(q), int(h), int(r), int(g), int(n // g), perm, image)


# ---------------------------------------------------------------------------------------
# the orbit
# ---------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True, eq=False)
class TravellingWaveOrbit:
    """A travelling-wave orbit of a tuned disk, described over one shift interval.

    Attributes
    ----------
    disk : Structure
        The tuned disk.
    sigma : float
        Rotor speed σ.
    symmetry : ShiftSymmetry
        r, g, L and the maps (module notes).
    interval : float
        δ = g·T/N, T = 2π/(nσ) (dimensionless time).
    times : ndarray (k,)
        Impact times in [τ₀, τ₀ + δ), nondecreasing (simultaneous impacts share a time).
    states : ndarray (k, 2Ns)
        States (z, z') just after each impact (simultaneous ones applied in row order).
    stops, constraints : ndarray (k,) of int
        Side (±1) and constraint index of each impact.
    multipliers : ndarray (2Ns,) complex
        Floquet multipliers of the full disk over the period T, largest modulus first.
    shift_multipliers : ndarray (2Ns,) complex
        ν, eigenvalues of the one-step map G = W J_δ, in the order of ``multipliers``.
    harmonic_energy : ndarray (2Ns, ⌊N/2⌋+1)
        Share of each multiplier's eigenvector (at τ₀, just before the first impacts, where
        :meth:`shift_map` is based) per nodal
        diameter h (positions and velocities of all coordinates); rows sum to 1.
    block : ndarray (2Ns,) of int
        p: the Q-eigenspace of each multiplier (0 = blades N/g apart perturbed alike).
    stable, neutral, physical : bool
        All |μ| < 1 (beyond their accuracy); |μ|max = 1 to its accuracy; every absorber
        strictly inside its stops between impacts, arriving towards and leaving away from
        them (checked on the interval, which by symmetry covers the whole period).
    peak_blade, peak_absorber : float
        max |x_j| over blades and the period (blade coordinate), max |y_j| over the
        constrained coordinates (1 for a physical orbit with stops at ±1).
    residual : float
        Max-norm of the shooting conditions at the solution.
    iterations : int
        Newton iterations used.
    """

    disk: Structure
    sigma: float
    symmetry: ShiftSymmetry
    interval: float
    times: np.ndarray
    states: np.ndarray
    stops: np.ndarray
    constraints: np.ndarray
    multipliers: np.ndarray
    shift_multipliers: np.ndarray
    harmonic_energy: np.ndarray
    block: np.ndarray
    stable: bool
    neutral: bool
    physical: bool
    peak_blade: float
    peak_absorber: float
    residual: float
    iterations: int

    @property
    def period_time(self) -> float:
        """T = 2π/(nσ)."""
        return self.symmetry.steps * self.interval

    @property
    def max_multiplier(self) -> float:
        """|μ|max over all N-sector perturbations."""
        return float(abs(self.multipliers[0]))

    @property
    def critical_harmonic(self) -> int:
        """Nodal diameter carrying most of the leading multiplier's eigenvector."""
        return int(np.argmax(self.harmonic_energy[0]))

    @property
    def wave_modes(self) -> np.ndarray:
        """Per multiplier: whether its perturbation keeps the travelling-wave symmetry
        (ν real and positive, block 0), so that it can only leave the unit circle at ν = +1,
        a bifurcation within the travelling waves; the others break the symmetry (ν = −1,
        complex ν, or p ≠ 0) and start a localised response."""
        nu = self.shift_multipliers
        return (self.block == 0) & (np.abs(nu.imag) <= 1e-9 * np.abs(nu)) & (nu.real > 0)

    @property
    def symmetric_perturbation(self) -> bool:
        """Whether the leading multiplier's perturbation keeps the travelling-wave symmetry
        (:attr:`wave_modes`)."""
        return bool(self.wave_modes[0])

    @property
    def max_multiplier_breaking(self) -> float:
        """|μ|max over the perturbations that break the travelling-wave symmetry."""
        mu = np.abs(self.multipliers[~self.wave_modes])
        return float(mu.max()) if mu.size else 0.0

    @property
    def max_multiplier_wave(self) -> float:
        """|μ|max over the perturbations that keep the travelling-wave symmetry."""
        mu = np.abs(self.multipliers[self.wave_modes])
        return float(mu.max()) if mu.size else 0.0

    @property
    def stability(self) -> str:
        """``"stable"``, ``"neutral"`` or ``"unstable"``."""
        return "stable" if self.stable else "neutral" if self.neutral else "unstable"

    def shift_map(self) -> np.ndarray:
        """G = W J_δ, the Jacobian of one shift step (2Ns × 2Ns), based just before the
        first impact(s) at τ₀ (a state alike on blades N/g apart)."""
        fm = flight_model(self.disk, self.sigma)
        return _shift_jacobian(fm, self.symmetry, self.times, self.states, self.constraints,
                               self.interval)

    def monodromy(self) -> np.ndarray:
        """Full-period monodromy W^{−L} G^L, based just before the first impact(s) at τ₀."""
        g = self.shift_map()
        sym = self.symmetry
        gl = np.linalg.matrix_power(g, sym.steps)
        # W^{−L} = P^{rL}: row i of P^{rL} M is row inv[i] of M.
        inv = np.argsort(_sector_perm(sym.n_blades, sym.sector_dof, sym.shift * sym.steps))
        return gl[inv]

    def full_orbit(self) -> Orbit:
        """The orbit over the whole period T as an :class:`~tunedimpact.analysis.orbits.Orbit`.

        Impacts of every interval (the images P^{rl} of this one), simultaneous ones sorted by
        constraint index with their intermediate states recomputed, so that the list closes
        after T; ``multipliers`` are this orbit's.
        """
        times, states, stops, cons = _full_period(self)
        return Orbit(params=None, sigma=self.sigma, times=times, states=states, stops=stops,
                     periods=1, multipliers=self.multipliers, physical=self.physical,
                     stable=self.stable, peak_x=self.peak_blade, residual=self.residual,
                     neutral=self.neutral, structure=self.disk, constraints=cons)

    def to_dataset(self) -> xr.Dataset:
        """The orbit as a Dataset: impacts over δ, multipliers, their harmonics, flags."""
        d = self.disk
        names = [*d.names, *(f"{nm}_dot" for nm in d.names)]
        nh = self.harmonic_energy.shape[1]
        data = {
            "time": cf_variable(self.times, ("impact",), "impact time τ within one interval"),
            "state_after": cf_variable(self.states, ("impact", "component"),
                                       "state just after the impact"),
            "stop": cf_variable(self.stops.astype(np.int8), ("impact",), "side hit (+1/-1)"),
            "constraint": cf_variable(self.constraints, ("impact",), "constraint index"),
            "multiplier_real": cf_variable(self.multipliers.real, ("multiplier",),
                                           "Floquet multipliers over T (real part)"),
            "multiplier_imag": cf_variable(self.multipliers.imag, ("multiplier",),
                                           "Floquet multipliers over T (imaginary part)"),
            "shift_multiplier_real": cf_variable(self.shift_multipliers.real, ("multiplier",),
                                                 "one-step multipliers ν (real part)"),
            "shift_multiplier_imag": cf_variable(self.shift_multipliers.imag, ("multiplier",),
                                                 "one-step multipliers ν (imaginary part)"),
            "harmonic_energy": cf_variable(self.harmonic_energy, ("multiplier", "harmonic"),
                                           "share of the eigenvector per nodal diameter"),
            "block": cf_variable(self.block, ("multiplier",), "Q-eigenspace p"),
        }
        sym = self.symmetry
        attrs = {k: v for k, v in d.attrs.items() if isinstance(v, str | int | float)}
        attrs.update(sigma=self.sigma, interval=self.interval, period=self.period_time,
                     shift=sym.shift, fraction=sym.fraction, steps=sym.steps,
                     forced_harmonic=sym.q, nodal_diameter=sym.h,
                     stable=int(self.stable), neutral=int(self.neutral),
                     physical=int(self.physical), max_multiplier=self.max_multiplier,
                     critical_harmonic=self.critical_harmonic,
                     symmetric_perturbation=int(self.symmetric_perturbation),
                     peak_blade=self.peak_blade, peak_absorber=self.peak_absorber,
                     residual=self.residual,
                     title=f"Travelling-wave orbit of {d.title} at σ = {self.sigma:g}")
        return xr.Dataset(data, coords={
            "impact": ("impact", np.arange(len(self.times))),
            "component": ("component", np.array(names), cf_attrs("state component")),
            "multiplier": ("multiplier", np.arange(len(self.multipliers))),
            "harmonic": ("harmonic", np.arange(nh), cf_attrs("nodal diameter h")),
        }, attrs=attrs)


# ---------------------------------------------------------------------------------------
# shooting over one interval
# (the conditions are orbits.shooting_residual's, the last flight's state mapped by
# W = P^{−r} onto impact 0: ``wrap=sym.perm``)
# ---------------------------------------------------------------------------------------


def _shift_jacobian(fm, sym: ShiftSymmetry, times, states, cons, delta) -> np.ndarray:
    """G = W J_δ based just before the first impact(s) at τ₀, where the state is the same on
    blades N/g apart (so that G commutes with Q): the saltation of every impact of the
    interval and the flights between, up to just before the image impacts at τ₀ + δ."""
    k = len(times)
    pre = _fly(fm, times[-1], states[-1], times[0] + delta)[sym.perm]
    jac = saltation_matrix(fm, None, times[0], pre, int(cons[0]))
    for i in range(1, k):
        sm = _fly(fm, times[i - 1], states[i - 1], times[i])
        jac = (saltation_matrix(fm, None, times[i], sm, int(cons[i]))
               @ fm.transition(times[i] - times[i - 1]) @ jac)
    jac = fm.transition(times[0] + delta - times[-1]) @ jac
    return jac[sym.perm]


def _groups(times: np.ndarray, period: float) -> list[list[int]]:
    out: list[list[int]] = []
    for i, t in enumerate(times):
        if out and abs(t - times[out[-1][0]]) <= _SIMULTANEOUS * period:
            out[-1].append(i)
        else:
            out.append([i])
    return out


def _check_group_independent(sysm, cons: list[int]) -> None:
    """Simultaneous impacts must not act on each other's gaps (c_a·U_b = 0)."""
    for a in cons:
        for b in cons:
            if a != b:
                ca = np.asarray(sysm.constraints[a].normal, float)
                ub = np.asarray(sysm.constraints[b].direction, float)
                if abs(ca @ ub) > 1e-12:
                    raise ParameterError(
                        "guess", f"<simultaneous impacts on constraints {a} and {b}>",
                        "simultaneous impacts only on absorbers that do not act on each "
                        "other's gap")


def _checks(fm, sym: ShiftSymmetry, blade: int, times, states, stops, cons, delta):
    """(physical, peak blade, peak absorber) from the flights of one interval."""
    sysm = fm.system
    n = sysm.ndof
    groups = _groups(times, sym.steps * delta)
    for grp in groups:
        _check_group_independent(sysm, [int(cons[i]) for i in grp])
    surf = impact_surfaces(sysm)
    # Every impact leaves its stop (within a group the impacts commute, and one does not
    # change another's gap: each is checked on the state after it).
    ok = all(surf[int(c)].gap_rate(s) * st <= 0.0 for c, s, st in zip(cons, states, stops,
                                                                        strict=True))
    sdof = sym.sector_dof
    blades = [j * sdof + blade for j in range(sym.n_blades)]
    absorbers = sorted({c.coordinate for c in sysm.constraints if c.coordinate >= 0})
    peak_b = peak_a = 0.0
    buf = np.empty(_MAX_ZEROS)
    for gi, grp in enumerate(groups):
        ta, s_a = times[grp[-1]], states[grp[-1]]
        if gi + 1 < len(groups):
            nxt = groups[gi + 1]
            tb = times[nxt[0]]
            arriving = {int(cons[i]): int(stops[i]) for i in nxt}
        else:  # the image of the first group, one interval on
            tb = times[0] + delta
            arriving = {int(sym.constraint_image[cons[i]]): int(stops[i]) for i in groups[0]}
        departing = {int(cons[i]): int(stops[i]) for i in grp}
        sm = _fly(fm, ta, s_a, tb)
        if tb <= ta or any(surf[c].gap_rate(sm) * side <= 0.0 for c, side in arriving.items()):
            ok = False
        if ok:
            ok = all(_stays_inside(fm, con, ta, s_a, tb, departing.get(q, 0), arriving.get(q, 0))
                     for q, con in enumerate(sysm.constraints))
        for coords, which in ((blades, 0), (absorbers, 1)):
            for c in coords:
                d, p, _c = fm.gap_coefficients(np.eye(2 * n)[n + c], ta, s_a)
                cnt = stationary_points(np.ascontiguousarray(d), np.ascontiguousarray(fm.lam),
                                        complex(p), fm.omega, ta, tb, _MAX_ZEROS, buf)
                tt = np.concatenate([[ta, tb], buf[:cnt]])
                v = float(np.max(np.abs(fm.state(ta, s_a, tt)[:, c])))
                if which == 0:
                    peak_b = max(peak_b, v)
                else:
                    peak_a = max(peak_a, v)
    return ok, peak_b, peak_a


def _fourier_blocks(sym: ShiftSymmetry) -> list[np.ndarray]:
    """Orthonormal bases B_p (2Ns × 2Ns/g) of the eigenspaces of Q = P^{N/g}."""
    n, s, g, steps = sym.n_blades, sym.sector_dof, sym.fraction, sym.steps
    m = 2 * n * s
    out = []
    for p in range(g):
        cols = []
        for half in range(2):
            for loc in range(steps):
                for c in range(s):
                    v = np.zeros(m, dtype=complex)
                    for t in range(g):
                        j = loc + steps * t
                        v[half * n * s + j * s + c] = np.exp(2j * math.pi * p * j / n)
                    cols.append(v / math.sqrt(g))
        out.append(np.column_stack(cols))
    return out


def _harmonic_shares(sym: ShiftSymmetry, vecs: np.ndarray) -> np.ndarray:
    """Energy share per nodal diameter of state vectors (columns), (cols, ⌊N/2⌋+1)."""
    n, s = sym.n_blades, sym.sector_dof
    v = vecs.T.reshape(vecs.shape[1], 2, n, s)
    e = np.sum(np.abs(np.fft.fft(v, axis=2)) ** 2, axis=(1, 3))  # (cols, N) over harmonics
    out = np.zeros((vecs.shape[1], n // 2 + 1))
    for qq in range(n):
        out[:, min(qq, n - qq)] += e[:, qq]
    tot = out.sum(axis=1, keepdims=True)
    return out / np.where(tot > 0, tot, 1.0)


def _multipliers(sym: ShiftSymmetry, gmat: np.ndarray):
    """(μ, ν, harmonic shares, block) of the full disk from the one-step map G."""
    mus, nus, vecs, blocks = [], [], [], []
    for p, b in enumerate(_fourier_blocks(sym)):
        gp = b.conj().T @ gmat @ b
        nu, w = np.linalg.eig(gp)
        mus.append(np.exp(-2j * math.pi * p * sym.shift / sym.fraction) * nu ** sym.steps)
        nus.append(nu)
        vecs.append(b @ w)
        blocks.append(np.full(nu.shape, p))
    mu = np.concatenate(mus)
    nu = np.concatenate(nus)
    vec = np.concatenate(vecs, axis=1)
    blk = np.concatenate(blocks)
    order = np.argsort(-np.abs(mu), kind="stable")
    return mu[order], nu[order], _harmonic_shares(sym, vec[:, order]), blk[order]


# ---------------------------------------------------------------------------------------
# seeds
# ---------------------------------------------------------------------------------------
def travelling_wave_guess(disk: Structure, sigma: float, *, branch: int | None = None
                          ) -> dict[str, np.ndarray]:
    """A seed over one shift interval: the sector's symmetric orbit spread over the blades.

    The sector problem of the wave's nodal diameter h (:func:`tunedimpact.analysis.cyclic.
    sector_structure`: the sector with the coupling stiffness 2κ(1 − cos 2πh/N) that the
    wave's first harmonic feels) has the symmetric two-impact orbits of
    :func:`tunedimpact.analysis.structural_orbits.symmetric_orbits`; blade j of the wave moves
    as blade 0 delayed by j·Δ (Δ = ((−q) mod N)·T/N), z_j(τ) = z_0(τ − jΔ). The impacts of all
    blades in [τ₀, τ₀ + δ) (τ₀ blade 0's impact at +b) with the disk's state just after each
    (simultaneous impacts applied one after the other) are the seed.

    Parameters
    ----------
    disk : Structure
        A tuned disk whose sector has one constrained coordinate with symmetric stops ±b.
    sigma : float
        σ > 0.
    branch : int, optional
        Root of the sector's matching conditions (0: larger impact speed, 1). Default: a
        physical stable root if any, else a physical one, else root 0.

    Returns
    -------
    dict
        ``times`` (k,), ``states`` (k, 2Ns), ``stops`` (k,), ``constraints`` (k,).

    Raises
    ------
    ParameterError
        If the sector has no symmetric impacting orbit at σ, or its stops are not one
        symmetric pair.
    """
    from .cyclic import sector_structure
    from .structural_orbits import check_symmetric, symmetric_orbits

    sig = _speed(sigma)
    branch = _check_branch(branch)
    sym = shift_symmetry(disk, sig)
    sector = sector_structure(disk, sym.h)
    j, b = check_symmetric(sector)
    ds = symmetric_orbits(sector, np.array([sig]), stability=True).isel(sigma=0)
    sign_ok = ds["sign_ok"].values.astype(bool)
    phys = ds["physical"].values.astype(bool)
    stab = ds["stable"].values.astype(bool)
    if branch is None:
        pick = [k for k in range(2) if phys[k] and stab[k]] or [k for k in range(2) if phys[k]] \
            or [k for k in range(2) if sign_ok[k]]
        if not pick:
            raise ParameterError("sigma", sig, f"a speed where the sector of nodal diameter "
                                 f"{sym.h} has a symmetric impacting orbit (or give a guess)")
        br = pick[0]
    else:
        br = branch
        if not sign_ok[br]:
            raise ParameterError("branch", branch, f"a root that exists at σ = {sig:g}")
    t0 = float(ds["t0"].values[br])
    s0 = np.asarray(ds["state0"].values[br], float)
    fms = flight_model(sector, sig)
    fm = flight_model(disk, sig)
    sysm = fm.system
    n, s, g = sym.n_blades, sym.sector_dof, sym.fraction
    period = 2.0 * math.pi / fm.omega
    unit = period / (2 * n)
    d1 = (-sym.q) % n
    resets = [_constraint_reset(c, sysm.ndof) for c in sysm.constraints]
    cidx = {c.coordinate: i for i, c in enumerate(sysm.constraints)}

    def blade_state(u: int) -> np.ndarray:
        # Blade 0's state just before phase u·unit after its +b impact (left limit).
        if 0 < u <= n:
            return fms.state(t0, s0, np.array([t0 + u * unit]))[0]
        el = (u - n) % (2 * n)
        return fms.state(t0 + 0.5 * period, -s0, np.array([t0 + 0.5 * period + el * unit]))[0]

    times, states, stops, cons = [], [], [], []
    for a in range(2 * g):
        offs = [(a - 2 * blade * d1) % (2 * n) for blade in range(n)]
        hits = [(cidx[blade * s + j], 1 if u == 0 else -1) for blade, u in enumerate(offs)
                if u in (0, n)]
        if not hits:
            continue
        pre = np.zeros(2 * n * s)
        for blade, u in enumerate(offs):
            bs = blade_state(u)
            pre[blade * s:(blade + 1) * s] = bs[:s]
            pre[n * s + blade * s:n * s + (blade + 1) * s] = bs[s:]
        cur = pre
        for c, side in sorted(hits):
            cur = resets[c] @ cur
            times.append(t0 + a * unit)
            states.append(cur.copy())
            stops.append(side)
            cons.append(c)
    return {"times": np.array(times), "states": np.array(states),
            "stops": np.array(stops, dtype=np.int64), "constraints": np.array(cons, np.int64)}


def _sequential(sysm, times, pre, cons, period) -> np.ndarray:
    """Post-impact states applying simultaneous impacts one after the other, from the state
    before each group (a simulation logs the state before and after the whole group)."""
    resets = [_constraint_reset(c, sysm.ndof) for c in sysm.constraints]
    out = np.empty_like(pre)
    for grp in _groups(times, period):
        cur = pre[grp[0]]
        for i in grp:
            cur = resets[int(cons[i])] @ cur
            out[i] = cur
    return out


def _window(sym, times, states, stops, cons, period, delta, start):
    """The rows of one interval from a log of post-impact rows, from group ``start`` on."""
    eps = 1e-6 * period
    t_a = times[start]
    rows = np.flatnonzero((times >= t_a - _SIMULTANEOUS * period) & (times < t_a + delta - eps))
    full = np.flatnonzero((times >= t_a - _SIMULTANEOUS * period) & (times < t_a + period - eps))
    if rows.size == 0 or full.size != sym.steps * rows.size:
        raise ParameterError("guess", f"<{full.size} impacts per period, {rows.size} in one "
                             f"interval of {sym.steps}>",
                             "impacts of a travelling wave (the same impacts in every shift "
                             "interval)")
    img = int(sym.constraint_image[cons[rows[0]]])
    near = np.flatnonzero((cons == img) & (stops == stops[rows[0]])
                          & (np.abs(times - t_a - delta) < 0.05 * delta + eps))
    if near.size == 0:
        raise ParameterError("guess", "<no shifted image of the first impact>",
                             "impacts of a travelling wave (each impact recurs one interval "
                             "later on the shifted absorber)")
    return times[rows], states[rows], stops[rows], cons[rows]


def _seed(disk, sig, sym, fm, guess, branch):
    """(times, states, stops, constraints) over one interval from any accepted seed."""
    period = 2.0 * math.pi / fm.omega
    delta = sym.interval(fm.omega)
    sysm = fm.system
    if guess is None:
        g = travelling_wave_guess(disk, sig, branch=branch)
        return g["times"], g["states"], g["stops"], g["constraints"]
    if isinstance(guess, TravellingWaveOrbit):
        if guess.disk.ndof != disk.ndof or guess.symmetry.shift != sym.shift:
            raise ParameterError("guess", "<orbit of another disk>", "an orbit of this disk")
        # Same rotor angles at the new speed: τ scales as 1/σ.
        scale = guess.sigma / sig
        return (guess.times * scale, guess.states.copy(), guess.stops.copy(),
                guess.constraints.copy())
    if isinstance(guess, dict):
        try:
            return (np.asarray(guess["times"], float), np.asarray(guess["states"], float),
                    np.asarray(guess["stops"], np.int64), np.asarray(guess["constraints"],
                                                                     np.int64))
        except KeyError as exc:
            raise ParameterError("guess", f"<dict without {exc}>",
                                 "a dict with times, states, stops, constraints") from None
        except (TypeError, ValueError):
            raise ParameterError("guess", "<dict with non-numeric or ragged entries>",
                                 "times (k,), states (k, 2Ns), stops (k,), constraints (k,) "
                                 "as numbers") from None
    if isinstance(guess, Orbit):
        if guess.constraints is None or guess.states.shape[1] != 2 * disk.ndof:
            raise ParameterError("guess", "<orbit of another system>", "an orbit of this disk")
        k = guess.periods
        if k != 1:
            raise ParameterError("guess.periods", k, "1 (a travelling wave has the forcing period)")
        t = np.concatenate([guess.times, guess.times + period, guess.times + 2 * period])
        rep = lambda a: np.concatenate([a, a, a])
        return _window(sym, t, rep(guess.states), rep(guess.stops),
                       rep(np.asarray(guess.constraints, np.int64)), period, delta, 0)
    sim = getattr(guess, "simulation", guess)
    if hasattr(sim, "impact_time") and hasattr(sim, "impact_constraint"):
        t = np.asarray(sim.impact_time, float)
        if t.size == 0:
            raise ParameterError("guess", "<simulation without impacts>",
                                 "a simulation of the disk that impacts")
        if sim.impact_position.shape[1] != disk.ndof:
            raise ParameterError("guess", "<simulation of another system>",
                                 "a simulation of this disk")
        cons = np.asarray(sim.impact_constraint, np.int64)
        stops = np.asarray(sim.impact_stop, np.int64)
        pre = np.column_stack([sim.impact_position, sim.impact_velocity_before])
        post = _sequential(sysm, t, pre, cons, period)
        late = np.flatnonzero(t <= t[-1] - period - 2 * delta)
        if late.size == 0:
            raise ParameterError("guess", f"<{t[-1] - t[0]:.4g} time units of impacts>",
                                 "a simulation with impacts over more than a period")
        start = int(late[-1])
        while start > 0 and t[start] - t[start - 1] <= _SIMULTANEOUS * period:
            start -= 1
        return _window(sym, t, post, stops, cons, period, delta, start)
    raise ParameterError("guess", type(guess).__name__,
                         "None, a TravellingWaveOrbit, an Orbit, a Simulation or SteadyState "
                         "of the disk, or a dict (times, states, stops, constraints)")


# ---------------------------------------------------------------------------------------
# solver
# ---------------------------------------------------------------------------------------
def travelling_wave_orbit(disk: Structure, sigma: float, guess: Any = None, *,
                          branch: int | None = None, tol: float = 1e-12,
                          max_iter: int = 40) -> TravellingWaveOrbit:
    """A travelling-wave orbit of a tuned disk by Newton on one shift interval.

    The unknowns are the impact times and post-impact states of the impacts of all absorbers
    in [τ₀, τ₀ + δ), δ = g·T/N (module notes); the conditions are those of
    :func:`tunedimpact.analysis.orbits.periodic_orbit` between consecutive impacts, and for
    the last flight that it reaches the image of impact 0 at τ₀ + δ, where W = P^{−r} maps
    the state back onto impact 0. The Jacobian is analytic. Then non-penetration and peaks
    on the interval's flights (which by symmetry are every flight of the period), and the
    Floquet multipliers of the full disk from the one-step map (μ = e^{−2πipr/g}ν^L).

    Parameters
    ----------
    disk : Structure
        A tuned disk from :func:`~tunedimpact.structures.bladed_disk` (N ≥ 1, any engine
        order and wave direction); mistuned disks are refused.
    sigma : float
        σ > 0.
    guess : None, TravellingWaveOrbit, Orbit, Simulation, SteadyState or dict
        Seed. None: :func:`travelling_wave_guess` (the sector's symmetric orbit spread over
        the blades). A travelling-wave orbit at a nearby σ (continuation; times rescaled by
        σ_old/σ). A full-period :class:`~tunedimpact.analysis.orbits.Orbit` of the disk or a
        run of ``disk.at(σ)`` (its impacts over one interval late in the run are taken).
        A dict ``times``, ``states`` (k, 2Ns; just after each impact), ``stops``,
        ``constraints`` over one interval.
    branch : int, optional
        Root of the sector orbit for the default seed (0 or 1).
    tol : float
        Max-norm of the residual at convergence (> 0).
    max_iter : int
        Newton iterations (≥ 1), with step halving.

    Returns
    -------
    TravellingWaveOrbit

    Raises
    ------
    ParameterError
        Bad input (one line naming the field), a seed that is not a travelling wave, no
        convergence (the residual reached is named), or convergence to an orbit that is
        not T-periodic (blades N/g apart not alike).
    """
    sig = _speed(sigma)
    tol = check_range("tol", tol, 0.0, 1e-3, lo_open=True)
    if isinstance(max_iter, bool) or not isinstance(max_iter, int | np.integer) or max_iter < 1:
        raise ParameterError("max_iter", max_iter, "an integer ≥ 1")
    branch = _check_branch(branch)
    sym = shift_symmetry(disk, sig)
    fm = flight_model(disk, sig)
    sysm = fm.system
    m = 2 * sysm.ndof
    delta = sym.interval(fm.omega)
    period = 2.0 * math.pi / fm.omega
    times, states, stops, cons = _seed(disk, sig, sym, fm, guess, branch)
    k = len(times)
    if k < 1 or states.shape != (k, m) or stops.shape != (k,) or cons.shape != (k,):
        raise ParameterError("guess", f"<{k} times, states {states.shape}>",
                             f"k impacts with states of shape (k, {m}), k stops and constraints")
    if not np.all(np.isin(stops, (-1, 1))):
        raise ParameterError("guess.stops", stops.tolist()[:8], "each +1 or -1")
    if np.any(cons < 0) or np.any(cons >= sysm.n_constraints):
        raise ParameterError("guess.constraints", cons.tolist()[:8],
                             f"constraint indices in [0, {sysm.n_constraints - 1}]")
    if not (np.all(np.isfinite(times)) and np.all(np.isfinite(states))):
        raise ParameterError("guess", "<non-finite values>", "finite times and states")
    surf = impact_surfaces(sysm)
    if not all(np.isfinite(surf[int(c)].bound(int(st))) for c, st in zip(cons, stops,
                                                                            strict=True)):
        raise ParameterError("guess.stops", stops.tolist()[:8], "only stops that exist")
    z = np.column_stack([times, np.array([states[i, surf[int(c)].keep]
                                          for i, c in enumerate(cons)])])
    res, jac = shooting_residual(fm, z, stops, delta, cons, wrap=sym.perm)
    norm = float(np.max(np.abs(res)))
    it = 0
    while it < max_iter and not norm < tol:
        it += 1
        step = np.linalg.lstsq(jac, -res, rcond=None)[0].reshape(z.shape)
        lam = 1.0
        while True:
            trial = z + lam * step
            r_t, j_t = shooting_residual(fm, trial, stops, delta, cons, wrap=sym.perm)
            n_t = float(np.max(np.abs(r_t)))
            if n_t < norm or n_t < tol or lam <= 1e-4:
                break
            lam *= 0.5
        z, res, jac, norm = trial, r_t, j_t, n_t
    if not (math.isfinite(norm) and norm < max(tol, 1e-9)):
        raise ParameterError("guess", f"residual {norm:.3g} after {it} iterations",
                             "a seed close enough to a travelling wave with this impact sequence")
    shift_t = math.floor(z[0, 0] / period) * period
    times = z[:, 0] - shift_t
    states = np.array([surf[int(c)].state(z[i, 1:], int(stops[i])) for i, c in enumerate(cons)])
    # T-periodic: the state before the first impacts is the same on blades N/g apart.
    pre = _fly(fm, times[-1], states[-1], times[0] + delta)[sym.perm]
    qpre = pre[_sector_perm(sym.n_blades, sym.sector_dof, sym.steps)]
    if np.max(np.abs(qpre - pre)) > 1e-8 * max(1.0, float(np.max(np.abs(pre)))):
        raise ParameterError("guess", "<converged to an orbit of period g·T>",
                             f"a seed of a T-periodic wave (blades {sym.steps} apart alike)")
    blade = int(disk.attrs.get("blade_coordinate", 0))
    physical, peak_b, peak_a = _checks(fm, sym, blade, times, states, stops, cons, delta)
    gmat = _shift_jacobian(fm, sym, times, states, cons, delta)
    mu, nu, shares, blk = _multipliers(sym, gmat)
    mx = np.array([abs(mu[0])])
    if abs(mx[0] - 1.0) < 1e-6:
        inv = np.argsort(_sector_perm(sym.n_blades, sym.sector_dof, sym.shift * sym.steps))
        mono = np.linalg.matrix_power(gmat, sym.steps)[inv][None]
    else:
        mono = np.zeros((1, m, m))
    stable, neutral, _tol = _stability_flags(mx, mono, 1)
    return TravellingWaveOrbit(
        disk=disk, sigma=sig, symmetry=sym, interval=delta, times=times, states=states,
        stops=np.asarray(stops, np.int64).copy(), constraints=np.asarray(cons, np.int64).copy(),
        multipliers=mu, shift_multipliers=nu, harmonic_energy=shares, block=blk,
        stable=bool(stable[0]), neutral=bool(neutral[0]), physical=bool(physical),
        peak_blade=peak_b, peak_absorber=peak_a, residual=norm, iterations=it)


def _full_period(orb: TravellingWaveOrbit):
    """Impacts over [τ₀, τ₀ + T): every interval's images, simultaneous ones sorted by
    constraint with their intermediate states recomputed (the resets commute)."""
    fm = flight_model(orb.disk, orb.sigma)
    sysm = fm.system
    sym = orb.symmetry
    resets = [_constraint_reset(c, sysm.ndof) for c in sysm.constraints]
    groups = _groups(orb.times, orb.period_time)
    pres = []
    for gi, grp in enumerate(groups):
        if gi == 0:
            last = len(orb.times) - 1
            pre = _fly(fm, orb.times[last], orb.states[last], orb.times[0] + orb.interval)[sym.perm]
        else:
            prev = groups[gi - 1][-1]
            pre = _fly(fm, orb.times[prev], orb.states[prev], orb.times[grp[0]])
        pres.append(pre)
    times, states, stops, cons = [], [], [], []
    for step in range(sym.steps):
        for grp, pre in zip(groups, pres, strict=True):
            cur = sym.shifted(pre, step)
            rows = sorted((int(sym.image(orb.constraints[i], step)), int(orb.stops[i]))
                          for i in grp)
            t = orb.times[grp[0]] + step * orb.interval
            for c, side in rows:
                cur = resets[c] @ cur
                times.append(t)
                states.append(cur.copy())
                stops.append(side)
                cons.append(c)
    return (np.array(times), np.array(states), np.array(stops, np.int64),
            np.array(cons, np.int64))


# ---------------------------------------------------------------------------------------
# curves and stability changes
# ---------------------------------------------------------------------------------------
def travelling_wave_curve(disk: Structure, sigma: Any, guess: Any = None, *,
                          branch: int | None = None) -> xr.Dataset:
    """Travelling-wave orbits along a grid of speeds (each solution seeds the next).

    Parameters
    ----------
    disk : Structure
        A tuned disk (:func:`travelling_wave_orbit`).
    sigma : array_like
        σ > 0, one-dimensional, monotone.
    guess : optional
        Seed at the first speed (default: :func:`travelling_wave_guess`); where a speed
        fails, the next is seeded from :func:`travelling_wave_guess` again.
    branch : int, optional
        Root of the sector orbit for the default seeds.

    Returns
    -------
    xarray.Dataset
        On ``sigma``: ``converged``, ``physical``, ``stable`` (int8), ``max_multiplier``
        (|μ|max over all N-sector perturbations, NaN where not converged),
        ``max_multiplier_wave`` / ``max_multiplier_breaking`` (over the perturbations that
        keep / break the travelling-wave symmetry, :attr:`TravellingWaveOrbit.wave_modes`),
        ``shift_multiplier_real`` / ``_imag`` (ν of the leading multiplier), ``block``,
        ``critical_harmonic`` (nodal diameter of its eigenvector, −1 if none),
        ``symmetric_perturbation`` (1: ν real > 0 in block 0, the perturbation keeps the
        travelling-wave symmetry), ``peak_blade``, ``peak_absorber``, ``impacts`` (per
        interval).
    """
    return _curve(disk, _grid(sigma), guess, branch)[0]


def _grid(sigma: Any, name: str = "sigma") -> np.ndarray:
    sig = np.atleast_1d(check_sigma(sigma, positive=True, name=name)).astype(float)
    if sig.ndim != 1 or (sig.size > 1 and not (np.all(np.diff(sig) > 0)
                                               or np.all(np.diff(sig) < 0))):
        raise ParameterError(name, f"<grid of shape {sig.shape}>",
                             "a strictly monotone one-dimensional grid")
    return sig


def _with_force(disk: Structure, force: float) -> Structure:
    """The same disk with engine-order force amplitude f (attrs updated to match)."""
    attrs = dict(disk.attrs)
    if "force" in attrs:
        attrs["force"] = float(force)
    return dataclasses.replace(
        disk, forcing=dataclasses.replace(disk.forcing, amplitude=float(force)), attrs=attrs)


def _curve(disk, sig, guess, branch, solve=None, axis="sigma"):
    """(curve Dataset, orbit or None per point) by natural continuation along ``axis``
    (σ by default; ``solve(value, seed)`` gives the orbit at one point)."""
    branch = _check_branch(branch)
    _check_disk(disk)
    if solve is None:
        def solve(v, trial):
            return travelling_wave_orbit(disk, v, trial, branch=branch)
    keys = ("converged", "physical", "stable", "max_multiplier", "max_multiplier_wave",
            "max_multiplier_breaking", "shift_multiplier_real",
            "shift_multiplier_imag", "block", "critical_harmonic", "symmetric_perturbation",
            "peak_blade", "peak_absorber", "impacts")
    out = {k: np.full(sig.size, np.nan) for k in keys}
    orbits: list[TravellingWaveOrbit | None] = []
    seed = guess
    for i, s in enumerate(sig):
        orb = None
        for trial in ((seed, None) if seed is not None else (None,)):
            try:
                orb = solve(s, trial)
                break
            except ParameterError:
                orb = None
        seed = orb
        orbits.append(orb)
        out["converged"][i] = orb is not None
        if orb is None:
            continue
        nu = orb.shift_multipliers[0]
        vals = dict(physical=orb.physical, stable=orb.stable, max_multiplier=orb.max_multiplier,
                    max_multiplier_wave=orb.max_multiplier_wave,
                    max_multiplier_breaking=orb.max_multiplier_breaking,
                    shift_multiplier_real=nu.real, shift_multiplier_imag=nu.imag,
                    block=orb.block[0], critical_harmonic=orb.critical_harmonic,
                    symmetric_perturbation=orb.symmetric_perturbation,
                    peak_blade=orb.peak_blade, peak_absorber=orb.peak_absorber,
                    impacts=len(orb.times))
        for k, v in vals.items():
            out[k][i] = float(v)
    flags = ("converged", "physical", "stable", "symmetric_perturbation")
    desc = {
        "converged": "Newton converged", "physical": "non-penetrating",
        "stable": "all Floquet multipliers inside the unit circle",
        "max_multiplier": "largest Floquet multiplier modulus (all N-sector perturbations)",
        "max_multiplier_wave": "largest |μ| of the perturbations keeping the wave symmetry",
        "max_multiplier_breaking": "largest |μ| of the perturbations breaking the symmetry",
        "shift_multiplier_real": "one-step multiplier ν of the leading mode (real part)",
        "shift_multiplier_imag": "one-step multiplier ν of the leading mode (imaginary part)",
        "block": "Q-eigenspace p of the leading mode",
        "critical_harmonic": "nodal diameter carrying the leading mode",
        "symmetric_perturbation": "leading mode keeps the travelling-wave symmetry",
        "peak_blade": "max |x_j| over blades and the period",
        "peak_absorber": "max |y_j| over absorbers and the period",
        "impacts": "impacts per shift interval",
    }
    data = {}
    for k in keys:
        v = out[k]
        if k in flags:
            v = np.nan_to_num(v, nan=0).astype(np.int8)
        elif k in ("block", "critical_harmonic", "impacts"):
            v = np.nan_to_num(v, nan=-1).astype(np.int64)
        data[k] = cf_variable(v, (axis,), desc[k])
    attrs = {k: v for k, v in disk.attrs.items() if isinstance(v, str | int | float)}
    attrs["title"] = f"Travelling-wave orbits: {disk.title}"
    label = {"sigma": "rotor speed σ", "force": "engine-order force amplitude f"}[axis]
    ds = xr.Dataset(data, coords={axis: (axis, sig, cf_attrs(label))}, attrs=attrs)
    return ds, orbits


def stability_changes(disk: Structure, sigma: Any, guess: Any = None, *,
                      branch: int | None = None, xtol: float = 1e-10
                      ) -> tuple[xr.Dataset, list[dict[str, Any]]]:
    """Speeds where the travelling wave, or one class of its perturbations, changes stability.

    The curve of :func:`travelling_wave_curve` on ``sigma``; then each sign change of
    |μ|max − 1 between neighbouring converged points is solved by Brent's method, every
    evaluation a Newton solve seeded from the last orbit (starting from the curve's own), for
    three functions: all perturbations (``kind = "all"``, the orbit's own stability), those
    keeping the travelling-wave symmetry (``"wave"``) and those breaking it (``"breaking"``,
    :attr:`TravellingWaveOrbit.wave_modes`). A bracket across which the continuation changed
    branch (blade peak changing by more than a factor 1.5) is skipped.

    Parameters
    ----------
    disk : Structure
        A tuned disk.
    sigma : array_like
        σ > 0, strictly monotone, fine enough to separate neighbouring events.
    guess : optional
        Seed at the first speed (:func:`travelling_wave_orbit`).
    branch : int, optional
        Root of the sector orbit for the default seeds.
    xtol : float
        Tolerance on σ, in (0, 0.01].

    Returns
    -------
    curve : xarray.Dataset
        :func:`travelling_wave_curve` on ``sigma``.
    events : list of dict
        ``kind``, ``sigma``, ``stable_below`` (bool: that class is stable on the low-σ side),
        ``multiplier`` (the class's largest μ at the root), ``shift_multiplier`` (its ν),
        ``block``, ``critical_harmonic`` (nodal diameter of its eigenvector), ``physical``
        (the orbits at both ends of the bracket are; at the root itself Newton meets a
        singular Jacobian and converges only to ~1e-9) and ``peak_blade`` at the root;
        sorted by σ.
    """
    tol = check_range("xtol", xtol, 0.0, 1e-2, lo_open=True)
    curve, orbits = _curve(disk, _grid(sigma), guess, branch)

    def solve(v: float, seed: Any) -> TravellingWaveOrbit:
        return travelling_wave_orbit(disk, v, seed)

    return curve, _changes(curve, orbits, solve, "sigma", tol)


def _changes(curve, orbits, solve, axis, tol):
    """Stability changes between neighbouring converged points of a curve along ``axis``,
    each root by Brent's method with every evaluation seeded from the last orbit."""
    from scipy.optimize import brentq

    sig = curve[axis].values
    ok = curve["converged"].values.astype(bool)
    peak = curve["peak_blade"].values
    getters = {"all": lambda o: o.max_multiplier, "wave": lambda o: o.max_multiplier_wave,
               "breaking": lambda o: o.max_multiplier_breaking}
    columns = {"all": "max_multiplier", "wave": "max_multiplier_wave",
               "breaking": "max_multiplier_breaking"}
    recs = []
    for kind, get in getters.items():
        mm = curve[columns[kind]].values
        for i in range(sig.size - 1):
            if not (ok[i] and ok[i + 1]) or (mm[i] - 1.0) * (mm[i + 1] - 1.0) > 0:
                continue
            if max(peak[i], peak[i + 1]) > 1.5 * min(peak[i], peak[i + 1]):
                continue
            seed = {"orb": orbits[i]}

            def fun(s: float, seed=seed, get=get) -> float:
                o = solve(s, seed["orb"])
                seed["orb"] = o
                return get(o) - 1.0

            try:
                root = float(brentq(fun, sig[i], sig[i + 1], xtol=tol))
                o = solve(root, seed["orb"])
            except (ValueError, ParameterError):
                continue
            sel = np.ones(o.multipliers.size, bool) if kind == "all" else \
                (o.wave_modes if kind == "wave" else ~o.wave_modes)
            j = int(np.flatnonzero(sel)[0])
            lo = mm[i] if sig[i] < sig[i + 1] else mm[i + 1]
            recs.append({"kind": kind, axis: root, "stable_below": bool(lo < 1.0),
                         "multiplier": complex(o.multipliers[j]),
                         "shift_multiplier": complex(o.shift_multipliers[j]),
                         "block": int(o.block[j]),
                         "critical_harmonic": int(np.argmax(o.harmonic_energy[j])),
                         "physical": bool(curve["physical"].values[i]
                                          and curve["physical"].values[i + 1]),
                         "peak_blade": o.peak_blade})
    return sorted(recs, key=lambda r: r[axis])


def force_stability_changes(disk: Structure, sigma: float, force: Any, guess: Any = None, *,
                            branch: int | None = None, xtol: float = 1e-10
                            ) -> tuple[xr.Dataset, list[dict[str, Any]]]:
    """Force amplitudes where the travelling wave at one speed changes stability.

    The counterpart of :func:`stability_changes` along the engine-order force amplitude f
    at fixed σ: the disk with its force set to each f of the grid (the same sectors,
    coupling and wave), natural continuation in f (each orbit seeds the next, times
    unchanged), then every sign change of |μ|max − 1 of the three classes ``"all"``,
    ``"wave"``, ``"breaking"`` solved by Brent's method.

    Parameters
    ----------
    disk : Structure
        A tuned disk (:func:`travelling_wave_orbit`); its own force amplitude is ignored.
    sigma : float
        σ > 0.
    force : array_like
        f > 0 (≤ 1e6; dimensionless, as the paper's f), one-dimensional, strictly monotone,
        fine enough to separate neighbouring events.
    guess : optional
        Seed at the first force (:func:`travelling_wave_orbit`).
    branch : int, optional
        Root of the sector orbit for the default seeds.
    xtol : float
        Tolerance on f, in (0, 0.01].

    Returns
    -------
    curve : xarray.Dataset
        The variables of :func:`travelling_wave_curve` on ``force``, attribute ``sigma``.
    events : list of dict
        As :func:`stability_changes`, with ``force`` (the root) in place of ``sigma`` and
        ``stable_below`` meaning stable on the low-f side; sorted by f.
    """
    sig = _speed(sigma)
    tol = check_range("xtol", xtol, 0.0, 1e-2, lo_open=True)
    forces = _grid(force, name="force")
    branch = _check_branch(branch)

    def solve(f: float, seed: Any) -> TravellingWaveOrbit:
        return travelling_wave_orbit(_with_force(disk, f), sig, seed, branch=branch)

    curve, orbits = _curve(disk, forces, guess, branch, solve=solve, axis="force")
    curve.attrs.update(sigma=sig, title=f"Travelling-wave orbits at σ = {sig:g}: {disk.title}")
    curve.attrs.pop("force", None)
    return curve, _changes(curve, orbits, solve, "force", tol)
