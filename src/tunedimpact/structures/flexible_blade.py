"""A flexible rotating blade (Euler–Bernoulli beam, Hermite finite elements) with a pendulum absorber.

The paper's blade is a rigid pendulum with one mode; its Section 6 asks for beam models with
several modes. Here the blade is a cantilever of length L whose root is clamped at hub
radius R on a hub spinning at Ω, bending in the plane of rotation (``plane="in_plane"``, the
paper's case) or out of it (``"flapwise"``), with bending stiffness EI(r) and mass per length
m(r) (uniform by default; any positive profiles). Lengths are in L (x = r/L), and

* the centrifugal tension T(x) = m_root Ω² L² t(x), t(x) = ∫ₓ¹ m̂(s)(δ + s) ds, gives the
  geometric stiffness ∫ T w'² (δ = R/L); in the plane of rotation the centrifugal force
  also has the softening term −∫ m Ω² w² (κ = 1; κ = 0 flapwise);
* a pendulum absorber of mass m_a, path radius d = γL, pivoted at station r_a = αL, swings
  through ψ relative to the blade's slope at r_a; it is coupled through the deflection w(r_a)
  and the slope w'(r_a) (Lagrangian in docs/theory.md, "A flexible blade"), and adds the
  tension m_aΩ²(R + r_a + d) on [0, r_a].

The beam is discretised by Hermite cubic elements (nodal deflection and slope; a node at
the absorber station) and reduced to its lowest ``n_modes`` non-rotating modes of the bare
blade (no absorber), each scaled to unit tip deflection. With the tip-normalised modal mass
m₁ = ∫ m φ₁² dr / L² of the first mode (¼ of the blade mass when uniform) and its frequency
ω_ref (the first bending frequency at rest, computed on the same mesh), the structure is
dimensionless as the paper's: τ = ω_ref t, σ = Ω/ω_ref, coordinates

    z = (x₁, …, x_m, y),  w(r, t) = ψ₀ Σ_k x_k φ_k(r),  φ_k(L) = L,  ψ = ψ₀ y,

so that x_k is mode k's tip deflection over Lψ₀ (the paper's x = θ/ψ₀ for a rigid blade),
μ = m_a/m₁, f = F L/(k_ref ψ₀) with k_ref = m₁L²ω_ref² (the paper's K_t), and

    M z'' + C z' + (K₀ + σ²K₁) z = f s cos(nστ),   stops at y = ±gap.

K₀ and K₁ do not depend on σ (the basis is fixed), so K(σ) is affine in σ² exactly and the
linear analysis, the simulator and the orbit solvers take the structure unchanged. The same
absorber coupling (``_absorber_block``) applied to a rigid blade hinged at the root with a
root spring (:func:`rigid_blade_matrices`) gives the paper's M and K (tests: 1e-13). Several
absorbers at several stations couple only through the blade, one engine constraint each.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import scipy.linalg

from ._structure import EngineOrderForcing, Stops, Structure
from .parameters import _BIG, _SMALL, ParameterError, check_damping_ratios, check_range

__all__ = [
    "BEAM_ROOTS",
    "FORCE_DISTRIBUTIONS",
    "PLANES",
    "BeamAbsorber",
    "BeamModel",
    "FlexibleBladeDesign",
    "beam_model",
    "convergence_report",
    "flexible_blade",
    "rigid_blade_matrices",
    "tapered",
    "tip_coordinates",
]

#: βL of the first five clamped-free (cantilever) bending modes: roots of 1 + cos βL cosh βL = 0.
BEAM_ROOTS = (1.8751040687119611, 4.6940911329741745, 7.8547574382376126,
              10.995540734875467, 14.137168391046471)
#: Bending planes: in the plane of rotation (with the −mΩ²w softening) or out of it.
PLANES = ("in_plane", "flapwise")

# Gauss–Legendre points per element: exact for polynomial profiles up to degree 6 in the
# integrands (a uniform or linearly tapered blade), and converged far below the
# discretisation error for smooth profiles.
_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(6)
_MAX_ELEMENTS = 2000
_MAX_MODES = 40


def _kappa(plane: str) -> float:
    if plane not in PLANES:
        raise ParameterError("plane", plane, f"one of {', '.join(PLANES)}", problem="is not valid")
    return 1.0 if plane == "in_plane" else 0.0


def _hermite(xi: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hermite cubic shape functions on [0, h] at local coordinates ξ ∈ [0, 1]: N, N', N''."""
    xi = np.asarray(xi, dtype=float)
    n = np.stack([1 - 3 * xi**2 + 2 * xi**3, h * (xi - 2 * xi**2 + xi**3),
                  3 * xi**2 - 2 * xi**3, h * (-xi**2 + xi**3)], axis=-1)
    d1 = np.stack([-6 * xi + 6 * xi**2, h * (1 - 4 * xi + 3 * xi**2),
                   6 * xi - 6 * xi**2, h * (-2 * xi + 3 * xi**2)], axis=-1) / h
    d2 = np.stack([-6 + 12 * xi, h * (-4 + 6 * xi), 6 - 12 * xi, h * (-2 + 6 * xi)],
                  axis=-1) / h**2
    return n, d1, d2


def _profile(field: str, prof: Any) -> Callable[[np.ndarray], np.ndarray]:
    if prof is None:
        return lambda x: np.ones_like(np.asarray(x, dtype=float))
    if not callable(prof):
        raise ParameterError(field, prof, "None (uniform) or a callable x ↦ value/root value",
                             problem="has the wrong type")
    probe = np.asarray(prof(np.linspace(0.0, 1.0, 33)), dtype=float)
    if probe.shape != (33,) or not np.all(np.isfinite(probe)) or not np.all(probe > 0):
        raise ParameterError(field, "<profile>", "positive and finite on [0, 1], vectorised "
                             "over an array of x")
    return prof


def _mesh(n_elements: int, stations: Sequence[float]) -> np.ndarray:
    """Node positions x ∈ [0, 1]: near-uniform, with a node at every absorber station."""
    cuts = np.unique([0.0, *[x for x in stations if 0.0 < x < 1.0], 1.0])
    lengths = np.diff(cuts)
    # largest-remainder allocation of the elements to the segments, at least one each
    share = lengths * n_elements
    count = np.maximum(1, np.floor(share).astype(int))
    while count.sum() < n_elements:
        count[np.argmax(share - count)] += 1
    while count.sum() > n_elements and np.any(count > 1):
        k = np.argmin(np.where(count > 1, share - count, np.inf))
        count[k] -= 1
    parts = [np.linspace(a, b, c + 1)[:-1] for a, b, c in zip(cuts[:-1], cuts[1:], count,
                                                               strict=True)]
    return np.concatenate([*parts, [1.0]])


@dataclasses.dataclass(frozen=True, eq=False)
class BeamModel:
    """The finite-element matrices of a rotating cantilever, in units of m_root L³.

    With w = L ŵ and q the free nodal values (ŵ, ŵ') of nodes 1 … n (the root node is
    clamped), the kinetic energy is ½ m_root L³ q'ᵀ M q and the potential
    ½ m_root L³ qᵀ(λ² E + Ω²(G − κ M)) q, with λ² = EI_root/(m_root L⁴).

    Parameters
    ----------
    nodes : ndarray
        Node positions x = r/L, from 0 (root) to 1 (tip).
    mass : ndarray
        M = ∫ m̂ NNᵀ dx.
    bending : ndarray
        E = ∫ ê N''N''ᵀ dx.
    tension : ndarray
        G = ∫ t N'N'ᵀ dx, t(x) = ∫ₓ¹ m̂(s)(δ + s) ds.
    delta : float
        δ = R/L.
    kappa : float
        1 in the plane of rotation, 0 flapwise.
    mass_profile, stiffness_profile : callable
        m̂(x) = m(x)/m(0) and ê(x) = EI(x)/EI(0).
    """

    nodes: np.ndarray
    mass: np.ndarray
    bending: np.ndarray
    tension: np.ndarray
    delta: float
    kappa: float
    mass_profile: Callable[[np.ndarray], np.ndarray]
    stiffness_profile: Callable[[np.ndarray], np.ndarray]

    @property
    def ndof(self) -> int:
        """Number of free nodal values, 2 × (number of elements)."""
        return self.mass.shape[0]

    def shape_at(self, x: float, derivative: int = 0) -> np.ndarray:
        """Row vector v with ŵ⁽ᵈ⁾(x) = v · q (d = 0, 1, 2: deflection, slope, curvature).

        Parameters
        ----------
        x : float
            Station x = r/L in [0, 1].
        derivative : int
            0, 1 or 2.

        Returns
        -------
        ndarray, shape (ndof,)
        """
        nodes = self.nodes
        e = int(min(max(np.searchsorted(nodes, x, side="right") - 1, 0), nodes.size - 2))
        h = nodes[e + 1] - nodes[e]
        vals = _hermite(np.array([(x - nodes[e]) / h]), h)[derivative][0]
        full = np.zeros(2 * nodes.size)
        full[2 * e:2 * e + 4] = vals
        return full[2:]

    def sampling(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Gauss-point weights and the maps q ↦ ŵ, ŵ', ŵ'' at every Gauss point.

        Returns
        -------
        weights : ndarray, shape (n_points,)
            Quadrature weights (dx) of all elements.
        value, slope, curvature : ndarray, shape (n_points, ndof)
        """
        nodes = self.nodes
        ne = nodes.size - 1
        ng = _GAUSS_X.size
        maps = [np.zeros((ne * ng, 2 * nodes.size)) for _ in range(3)]
        weights = np.zeros(ne * ng)
        for e in range(ne):
            h = nodes[e + 1] - nodes[e]
            rows = slice(e * ng, (e + 1) * ng)
            weights[rows] = h / 2 * _GAUSS_W
            for m, v in zip(maps, _hermite((_GAUSS_X + 1) / 2, h), strict=True):
                m[rows, 2 * e:2 * e + 4] = v
        return weights, maps[0][:, 2:], maps[1][:, 2:], maps[2][:, 2:]

    def frequencies(self, count: int = 3, spin: float = 0.0) -> np.ndarray:
        """Lowest bending frequencies ω/λ at the spin Ω/λ, λ = √(EI_root/(m_root L⁴)).

        The eigenvectors come from the assembled matrices; each frequency is then the
        Rayleigh quotient evaluated element by element from the curvature, slope and
        deflection at the Gauss points. That avoids the cancellation of the assembled
        stiffness (a fourth difference, relative rounding ~ε/h⁴) and leaves only that of a
        second difference (~ε/h²), so fine meshes stay accurate to ~1e-12.

        Parameters
        ----------
        count : int
            How many, 1 … ndof.
        spin : float
            Ω/λ ≥ 0.

        Returns
        -------
        ndarray, shape (count,)
            Ascending ω/λ (for a uniform blade at rest: (βL)²).
        """
        if isinstance(count, bool) or not isinstance(count, int | np.integer) or not (
                1 <= count <= self.ndof):
            raise ParameterError("count", count, f"an integer in [1, {self.ndof}]")
        s2 = check_range("spin", spin, 0.0, _BIG) ** 2
        k = self.bending + s2 * (self.tension - self.kappa * self.mass)
        _, vec = scipy.linalg.eigh(k, self.mass, subset_by_index=[0, int(count) - 1])
        w, v0, v1, v2 = self.sampling()
        x = self._points()
        e_b = np.asarray(self.stiffness_profile(x), dtype=float)
        e_m = np.asarray(self.mass_profile(x), dtype=float)
        e_t = _tension_profile(self.mass_profile, self.delta)(x)
        a0, a1, a2 = v0 @ vec, v1 @ vec, v2 @ vec
        num = (w * e_b) @ a2**2 + s2 * ((w * e_t) @ a1**2 - self.kappa * (w * e_m) @ a0**2)
        den = (w * e_m) @ a0**2
        return np.sort(np.sqrt(num / den))

    def _points(self) -> np.ndarray:
        nodes = self.nodes
        ng = _GAUSS_X.size
        ne = nodes.size - 1
        return np.repeat(nodes[:-1], ng) + np.repeat(np.diff(nodes), ng) * np.tile(
            (_GAUSS_X + 1) / 2, ne)

    def slope_gram(self, x_end: float) -> np.ndarray:
        """∫₀^{x_end} N'N'ᵀ dx (the foreshortening of the absorber pivot), exact.

        Parameters
        ----------
        x_end : float
            Upper limit in [0, 1] (the absorber station α).

        Returns
        -------
        ndarray, shape (ndof, ndof)
        """
        nodes = self.nodes
        full = np.zeros((2 * nodes.size, 2 * nodes.size))
        for e in range(nodes.size - 1):
            a, b = nodes[e], min(nodes[e + 1], x_end)
            if b <= a:
                break
            h = nodes[e + 1] - nodes[e]
            # N'N'ᵀ is of degree 4: the 6-point rule on [a, b] is exact.
            x = a + (b - a) * (_GAUSS_X + 1) / 2
            w = (b - a) / 2 * _GAUSS_W
            _, d1, _ = _hermite((x - nodes[e]) / h, h)
            full[2 * e:2 * e + 4, 2 * e:2 * e + 4] += np.einsum("q,qi,qj->ij", w, d1, d1)
        return full[2:, 2:]


def _tension_profile(mass_profile, delta: float) -> Callable[[np.ndarray], np.ndarray]:
    """t(x) = ∫ₓ¹ m̂(s)(δ + s) ds by Gauss–Legendre on [x, 1] (exact for polynomial m̂ ≤ deg 9)."""
    gx, gw = np.polynomial.legendre.leggauss(12)

    def t(x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        s = x[..., None] + (1.0 - x[..., None]) * (gx + 1) / 2
        w = (1.0 - x[..., None]) / 2 * gw
        return np.sum(w * np.asarray(mass_profile(s), dtype=float) * (delta + s), axis=-1)

    return t


def beam_model(n_elements: int = 24, *, delta: float = 0.67, plane: str = "in_plane",
               mass_profile: Callable[[np.ndarray], np.ndarray] | None = None,
               stiffness_profile: Callable[[np.ndarray], np.ndarray] | None = None,
               station: float | Sequence[float] | None = None) -> BeamModel:
    """Assemble the Hermite finite-element matrices of a rotating cantilever.

    Parameters
    ----------
    n_elements : int
        Number of elements, 1 … 2000.
    delta : float
        δ = R/L, hub radius over blade length; 0 ≤ δ ≤ 1e6.
    plane : {"in_plane", "flapwise"}
        Bending in the plane of rotation (with the −mΩ²w softening) or out of it.
    mass_profile, stiffness_profile : callable, optional
        m(x)/m(0) and EI(x)/EI(0) as functions of x = r/L (vectorised, positive on [0, 1]);
        default uniform.
    station : float or sequence of float, optional
        Stations x in (0, 1] that must be nodes (the absorbers'); at least one element per
        segment between them.

    Returns
    -------
    BeamModel

    Examples
    --------
    >>> b = beam_model(32, delta=0.0)
    >>> round(float(b.frequencies(1)[0]), 7)  # (β₁L)² = 3.5160153
    3.5160153
    """
    if isinstance(n_elements, bool) or not isinstance(n_elements, int | np.integer) or not (
            1 <= n_elements <= _MAX_ELEMENTS):
        raise ParameterError("n_elements", n_elements, f"an integer in [1, {_MAX_ELEMENTS}]")
    n_elements = int(n_elements)
    d = check_range("delta", delta, 0.0, _BIG)
    kappa = _kappa(plane)
    mp = _profile("mass_profile", mass_profile)
    ep = _profile("stiffness_profile", stiffness_profile)
    stations = [] if station is None else [
        check_range("station", x, 0.0, 1.0, lo_open=True) for x in np.atleast_1d(station)]
    segments = len({x for x in stations if x < 1.0}) + 1
    if n_elements < segments:
        raise ParameterError("n_elements", n_elements,
                             f"≥ {segments} (one element per segment between absorbers)")
    nodes = _mesh(n_elements, stations)
    tp = _tension_profile(mp, d)
    size = 2 * nodes.size
    mass, bend, ten = (np.zeros((size, size)) for _ in range(3))
    for e in range(n_elements):
        a, b = nodes[e], nodes[e + 1]
        h = b - a
        x = a + h * (_GAUSS_X + 1) / 2
        w = h / 2 * _GAUSS_W
        n, d1, d2 = _hermite((_GAUSS_X + 1) / 2, h)
        sl = slice(2 * e, 2 * e + 4)
        mass[sl, sl] += np.einsum("q,qi,qj->ij", w * mp(x), n, n)
        bend[sl, sl] += np.einsum("q,qi,qj->ij", w * ep(x), d2, d2)
        ten[sl, sl] += np.einsum("q,qi,qj->ij", w * tp(x), d1, d1)
    sym = [(m[2:, 2:] + m[2:, 2:].T) / 2 for m in (mass, bend, ten)]
    for m in sym:
        m.setflags(write=False)
    return BeamModel(nodes, sym[0], sym[1], sym[2], d, kappa, mp, ep)


def _absorber_block(m_b: np.ndarray, k1_b: np.ndarray, absorbers: Sequence[tuple],
                    delta: float, kappa: float) -> tuple[np.ndarray, np.ndarray]:
    """Border the blade's M and K₁ with absorbers (docs/theory.md, "A flexible blade").

    ``absorbers`` holds (n_w, n_t, G, μ, α, γ) per absorber. Absorber i's mass sits at
    (δ + α − ½∫₀^α ŵ'² + γ cos(ŵ'(α) + ψ), ŵ(α) + γ sin(ŵ'(α) + ψ)) in the rotating frame
    (lengths in L). To second order its kinetic energy is ½μ(c·q' + γψ')² with
    c = n_w + γ n_t, and its centrifugal potential
    ½σ²μ[(δ+α+γ)(qᵀGq + γ(n_t·q + ψ)²) − κ(c·q + γψ)²], G = ∫₀^α N'N'ᵀ. The absorbers are
    coupled only through the blade (an arrow-shaped M and K₁).
    """
    n = m_b.shape[0]
    size = n + len(absorbers)
    mass = np.zeros((size, size))
    k1 = np.zeros((size, size))
    mass[:n, :n] = m_b
    k1[:n, :n] = k1_b
    for i, (n_w, n_t, gram, mu, alpha, gamma) in enumerate(absorbers):
        j = n + i
        c = n_w + gamma * n_t
        lever = delta + alpha + gamma
        mass[:n, :n] += mu * np.outer(c, c)
        mass[:n, j] = mass[j, :n] = mu * gamma * c
        mass[j, j] = mu * gamma**2
        k1[:n, :n] += mu * (lever * (gram + gamma * np.outer(n_t, n_t))
                            - kappa * np.outer(c, c))
        k1[:n, j] = k1[j, :n] = mu * gamma * (lever * n_t - kappa * c)
        k1[j, j] = mu * gamma * (lever - kappa * gamma)
    return mass, k1


def rigid_blade_matrices(mass_ratio: float, alpha: float, gamma: float, delta: float,
                         plane: str = "in_plane") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """M, K₀, K₁ of a rigid blade hinged at the root with a root spring, by the beam's derivation.

    The blade is the paper's: a massless rigid bar of length L with tip mass M, root spring
    K_t, deflection ŵ(x) = θx (so slope θ, curvature 0). Its kinetic energy ½ML²θ'², the
    spring ½K_tθ², the tip mass's tension MΩ²(R + L) on [0, L] and softening −κMΩ²L²θ² give
    the blade's 1×1 matrices; the absorber is added by exactly the coupling the flexible
    blade uses. With ω₀² = K_t/(ML²) the result is the paper's Section 2.1 (in the plane of
    rotation).

    Parameters
    ----------
    mass_ratio : float
        μ = m/M > 0.
    alpha : float
        α, pivot station over L, in (0, 1].
    gamma : float
        γ = d/L > 0.
    delta : float
        δ = R/L ≥ 0.
    plane : {"in_plane", "flapwise"}
        The bending plane.

    Returns
    -------
    mass, stiffness0, stiffness1 : ndarray, shape (2, 2)

    Examples
    --------
    >>> m, k0, k1 = rigid_blade_matrices(0.024, 0.84, 0.167, 0.67)
    >>> round(float(k1[1, 1]), 6)
    0.006052
    """
    mu = check_range("mass_ratio", mass_ratio, _SMALL, _BIG)
    a = check_range("alpha", alpha, 0.0, 1.0, lo_open=True)
    g = check_range("gamma", gamma, _SMALL, _BIG)
    d = check_range("delta", delta, 0.0, _BIG)
    kappa = _kappa(plane)
    one = np.ones((1, 1))
    # tension of the tip mass, (δ + 1)·∫₀¹ (ŵ')² dx, minus the softening κ ŵ(1)²
    k1_b = (d + 1.0) * one - kappa * one
    mass, k1 = _absorber_block(one, k1_b, [(np.array([a]), np.array([1.0]), a * one,
                                            mu, a, g)], d, kappa)
    k0 = np.zeros((2, 2))
    k0[0, 0] = 1.0
    return mass, k0, k1


@dataclasses.dataclass(frozen=True)
class BeamAbsorber:
    """A pendulum absorber on the flexible blade.

    Parameters
    ----------
    mass_ratio : float
        μ = m_a/m₁, absorber mass over the tip-normalised modal mass of the bare blade's first
        mode (¼ of the blade's mass when uniform); 1e-12 ≤ μ ≤ 1e6.
    station : float
        α = r_a/L, the pivot's station along the span from the root; 0 < α ≤ 1.
    tuning : float, optional
        ñ, the order at which it swings with the blade held: ñ² = (δ + α)/γ in the plane of
        rotation, (δ + α + γ)/γ flapwise (so ñ > 1 there). Default 3.007 when ``path`` is
        not given either.
    path : float, optional
        γ = d/L, the path radius over L (instead of ``tuning``); 1e-12 ≤ γ ≤ 1e6.
    gap : float
        Rattle space: stops at y = ±gap (units of ψ₀); 1e-12 ≤ gap ≤ 1e6.
    restitution : float
        e in [0, 1].

    Examples
    --------
    >>> round(BeamAbsorber(station=0.84, tuning=3.0).gamma(0.67, "in_plane"), 6)
    0.167778
    """

    mass_ratio: float = 0.024
    station: float = 0.84
    tuning: float | None = None
    path: float | None = None
    gap: float = 1.0
    restitution: float = 0.8

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "mass_ratio", check_range("absorber.mass_ratio", self.mass_ratio, _SMALL, _BIG))
        set_(self, "station", check_range("absorber.station", self.station, 0.0, 1.0,
                                          lo_open=True))
        if self.tuning is not None and self.path is not None:
            raise ParameterError("absorber.path", self.path, "absent when tuning is given "
                                 "(one of them)")
        if self.tuning is not None:
            set_(self, "tuning", check_range("absorber.tuning", self.tuning, _SMALL, _BIG))
        if self.path is not None:
            set_(self, "path", check_range("absorber.path", self.path, _SMALL, _BIG))
        set_(self, "gap", check_range("absorber.gap", self.gap, _SMALL, _BIG))
        set_(self, "restitution", check_range("absorber.restitution", self.restitution, 0.0, 1.0))

    def gamma(self, delta: float, plane: str) -> float:
        """γ = d/L from the path or the tuning on a blade of hub ratio δ.

        Parameters
        ----------
        delta : float
            δ = R/L ≥ 0.
        plane : {"in_plane", "flapwise"}
            The plane in which the blade bends and the absorber swings.

        Returns
        -------
        float
        """
        kappa = _kappa(plane)
        if self.path is not None:
            return self.path
        nt = 3.007 if self.tuning is None else self.tuning
        denom = nt * nt - (1.0 - kappa)
        if not denom > 0.0:
            raise ParameterError("absorber.tuning", nt, "> 1 for a flapwise absorber "
                                 "(ñ² = 1 + (δ+α)/γ)")
        return (delta + self.station) / denom

    def tuning_order(self, delta: float, plane: str) -> float:
        """ñ, the absorber's frequency over σ with the blade held.

        Parameters
        ----------
        delta : float
            δ = R/L ≥ 0.
        plane : {"in_plane", "flapwise"}
            The bending plane.

        Returns
        -------
        float
        """
        g = self.gamma(delta, plane)
        return math.sqrt((delta + self.station + (1.0 - _kappa(plane)) * g) / g)


def _modes(beam: BeamModel, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Lowest non-rotating modes of the bare beam, each scaled to unit tip deflection."""
    w2, phi = scipy.linalg.eigh(beam.bending, beam.mass, subset_by_index=[0, count - 1])
    tip = beam.shape_at(1.0) @ phi
    return np.sqrt(w2), phi / tip


#: Where the engine-order force acts: all at the tip, or spread evenly along the span.
FORCE_DISTRIBUTIONS = ("tip", "uniform")


def tapered(thickness_ratio: float) -> tuple[Callable[[np.ndarray], np.ndarray],
                                              Callable[[np.ndarray], np.ndarray]]:
    """Mass and stiffness profiles of a plate whose thickness varies linearly root to tip.

    Parameters
    ----------
    thickness_ratio : float
        t_tip/t_root in (0, 10]; 1 is uniform.

    Returns
    -------
    mass_profile, stiffness_profile : callable
        m(x)/m(0) = τ(x) and EI(x)/EI(0) = τ(x)³, τ(x) = 1 − (1 − ratio)·x.

    Examples
    --------
    >>> m, e = tapered(0.5)
    >>> float(m(1.0)), float(e(1.0))
    (0.5, 0.125)
    """
    r = check_range("thickness_ratio", thickness_ratio, 0.0, 10.0, lo_open=True)

    def tau(x: np.ndarray) -> np.ndarray:
        return 1.0 - (1.0 - r) * np.asarray(x, dtype=float)

    return tau, (lambda x: tau(x) ** 3)


def flexible_blade(
    n_modes: int | None = 4,
    *,
    n_elements: int = 24,
    delta: float = 0.67,
    plane: str = "in_plane",
    absorber: BeamAbsorber | Sequence[BeamAbsorber] | None = BeamAbsorber(),
    order: float | int | str = 3.0,
    force: float = 0.005,
    force_distribution: str = "tip",
    damping: float | Sequence[float] = 0.0,
    mass_profile: Callable[[np.ndarray], np.ndarray] | None = None,
    stiffness_profile: Callable[[np.ndarray], np.ndarray] | None = None,
) -> Structure:
    """The rotating flexible blade with a pendulum absorber (module notes) as a structure.

    Parameters
    ----------
    n_modes : int or None
        m, the number of non-rotating blade modes kept (1 … min(40, 2·n_elements)); None keeps
        the full finite-element model (coordinates: nodal deflections and slopes).
    n_elements : int
        Hermite elements along the span, 1 … 2000 (≥ 2 with an absorber inside the span).
    delta : float
        δ = R/L, hub radius over blade length; 0 ≤ δ ≤ 1e6.
    plane : {"in_plane", "flapwise"}
        Bending (and absorber swing) in the plane of rotation, the paper's case, or out of it.
    absorber : BeamAbsorber, sequence of BeamAbsorber, or None
        The absorber, or several (each at its own station with its own stops; coupled only
        through the blade; one engine constraint each); None for the bare blade (no stops).
    order : float, int or str
        Engine order n of the excitation (``"3/2"`` allowed); 1e-12 ≤ n ≤ 1e6.
    force : float
        f = F L/(k_ref ψ₀) ≥ 0, k_ref = m₁L²ω_ref² (the paper's f for a rigid blade).
    force_distribution : {"tip", "uniform"}
        Total force F at the tip, or spread evenly along the span.
    damping : float or sequence of float
        Modal damping ratios ζ in [0, 1), one per mode of the structure in ascending order of
        frequency (N of them), or one for all.
    mass_profile, stiffness_profile : callable, optional
        m(x)/m(0) and EI(x)/EI(0), x = r/L (default uniform).

    Returns
    -------
    Structure
        Coordinates ``x1 … xm`` (tip deflection of each mode over Lψ₀) and ``y`` (ψ/ψ₀;
        ``y1 … yk`` for k absorbers) with stops at y = ±gap and the momentum-consistent impact
        law; forcing f·s of order n. With several absorbers their ``attrs`` carry ``_i``.
        ``attrs`` hold the parameters, ``omega_ref_per_lambda`` (ω_ref/√(EI_root/(m_root L⁴))),
        ``modal_mass_ratio`` (m₁/(m_root L)), the rest frequencies ``omega_k`` of the bare
        blade (in ω_ref) and ``root_curvature_k``, L·φ_k''(0)/φ_k(L): the root curvature
        w''(0) is (ψ₀/L) Σ_k x_k·root_curvature_k (first 8 modes).

    Raises
    ------
    ParameterError
        Naming the field, the value and the allowed range.

    Examples
    --------
    >>> s = flexible_blade(2)
    >>> s.names, s.constrained
    (('x1', 'x2', 'y'), (2,))
    """
    if absorber is None:
        absorbers: list[BeamAbsorber] = []
    elif isinstance(absorber, BeamAbsorber):
        absorbers = [absorber]
    elif isinstance(absorber, Sequence) and absorber and all(
            isinstance(x, BeamAbsorber) for x in absorber):
        absorbers = list(absorber)
    else:
        raise ParameterError("absorber", absorber,
                             "a BeamAbsorber, a non-empty sequence of them, or None",
                             problem="has the wrong type")
    station = [x.station for x in absorbers] or None
    beam = beam_model(n_elements, delta=delta, plane=plane, mass_profile=mass_profile,
                      stiffness_profile=stiffness_profile, station=station)
    limit = min(_MAX_MODES, beam.ndof)
    if n_modes is not None and (isinstance(n_modes, bool) or not isinstance(
            n_modes, int | np.integer) or not 1 <= n_modes <= limit):
        raise ParameterError("n_modes", n_modes,
                             f"an integer in [1, {limit}] (or None: the full model)")
    n_order = check_range("order", order, _SMALL, _BIG, fractions=True)
    f = check_range("force", force, 0.0, _BIG)
    if force_distribution not in FORCE_DISTRIBUTIONS:
        raise ParameterError("force_distribution", force_distribution,
                             f"one of {', '.join(FORCE_DISTRIBUTIONS)}", problem="is not valid")
    count = limit if n_modes is None else int(n_modes)
    _, phi = _modes(beam, count)
    basis = np.eye(beam.ndof) if n_modes is None else phi
    # The modal matrices from the curvature, slope and deflection at the Gauss points (the
    # same quadrature as the assembly): φᵀKφ through the assembled K would cancel to ~ε/h⁴.
    wq, v0, v1, v2 = beam.sampling()
    xq = beam._points()
    wm = wq * beam.mass_profile(xq)
    we = wq * beam.stiffness_profile(xq)
    wt = wq * _tension_profile(beam.mass_profile, beam.delta)(xq)

    def gram(weights: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        g = (a * weights[:, None]).T @ b
        return (g + g.T) / 2

    p0, p2 = v0 @ phi[:, 0], v2 @ phi[:, 0]
    m1 = float(wm @ p0**2)
    w_ref = math.sqrt(float(we @ p2**2) / m1)
    a0, a1, a2 = v0 @ basis, v1 @ basis, v2 @ basis
    # Units: mass m₁ (tip-normalised modal mass), stiffness m₁ω_ref² (all in m_root L³).
    m_b = gram(wm, a0, a0) / m1
    k0_b = gram(we, a2, a2) / (m1 * w_ref**2)
    k1_b = (gram(wt, a1, a1) - beam.kappa * gram(wm, a0, a0)) / m1
    w_rest = np.sqrt(np.diag(gram(we, v2 @ phi, v2 @ phi)) / np.diag(gram(wm, v0 @ phi,
                                                                          v0 @ phi)))
    if force_distribution == "tip":
        load = beam.shape_at(1.0)
    else:
        nodes = beam.nodes
        full = np.zeros(2 * nodes.size)
        for e in range(nodes.size - 1):
            h = nodes[e + 1] - nodes[e]
            full[2 * e:2 * e + 4] += h / 2 * _GAUSS_W @ _hermite((_GAUSS_X + 1) / 2, h)[0]
        load = full[2:]
    shape = basis.T @ load
    if n_modes is None:
        names = tuple(f"{kind}{i}" for i in range(1, beam.nodes.size) for kind in ("w", "t"))
    else:
        names = tuple(f"x{k + 1}" for k in range(count))
    curvature = beam.shape_at(0.0, 2) @ phi
    attrs: dict[str, Any] = {
        "structure": "flexible_blade", "n_modes": 0 if n_modes is None else count,
        "n_elements": int(n_elements), "delta": beam.delta, "plane": plane,
        "order": n_order, "force": f, "force_distribution": force_distribution,
        "omega_ref_per_lambda": w_ref, "modal_mass_ratio": m1,
        **{f"omega_{k + 1}": float(w_rest[k] / w_ref) for k in range(min(count, 8))},
        **{f"root_curvature_{k + 1}": float(curvature[k]) for k in range(min(count, 8))},
    }
    if not absorbers:
        zeta = check_damping_ratios(damping, basis.shape[1])
        return Structure(
            mass=m_b, stiffness0=k0_b, stiffness1=k1_b,
            forcing=EngineOrderForcing(tuple(shape), order=n_order, amplitude=f),
            stops=(), modal_damping=zeta, names=names, units=("psi0",) * len(names),
            title=f"flexible blade ({plane}, {len(names)} coordinates)", attrs=attrs)
    nb = basis.shape[1]
    na = len(absorbers)
    blocks = []
    for i, ab in enumerate(absorbers):
        g = ab.gamma(beam.delta, plane)
        a = ab.station
        blocks.append((beam.shape_at(a) @ basis, beam.shape_at(a, 1) @ basis,
                       basis.T @ beam.slope_gram(a) @ basis, ab.mass_ratio, a, g))
        suffix = "" if na == 1 else f"_{i + 1}"
        attrs.update({f"mass_ratio{suffix}": ab.mass_ratio, f"station{suffix}": a,
                      f"gamma{suffix}": g, f"tuning{suffix}": ab.tuning_order(beam.delta, plane),
                      f"gap{suffix}": ab.gap, f"restitution{suffix}": ab.restitution})
    if na > 1:
        attrs["n_absorbers"] = na
    mass, k1 = _absorber_block(m_b, k1_b, blocks, beam.delta, beam.kappa)
    k0 = np.zeros((nb + na, nb + na))
    k0[:nb, :nb] = k0_b
    zeta = check_damping_ratios(damping, nb + na)
    ynames = ("y",) if na == 1 else tuple(f"y{i + 1}" for i in range(na))
    return Structure(
        mass=(mass + mass.T) / 2, stiffness0=(k0 + k0.T) / 2, stiffness1=(k1 + k1.T) / 2,
        forcing=EngineOrderForcing(tuple(shape) + (0.0,) * na, order=n_order, amplitude=f),
        stops=tuple(Stops(nb + i, -ab.gap, ab.gap, restitution=ab.restitution, law="pivot")
                    for i, ab in enumerate(absorbers)),
        modal_damping=zeta, names=names + ynames, units=("psi0",) * (nb + na),
        title=f"flexible blade ({plane}, {nb} {'modes' if n_modes else 'FE dofs'}) "
              f"with {na} pendulum absorber{'s' if na > 1 else ''}",
        attrs=attrs)


def tip_coordinates(structure: Structure) -> Structure:
    """The same flexible blade in the coordinates (tip, x₂, …, x_m, y): tip = Σ_k x_k.

    The congruence z' = T z (T the identity but for its first row of ones over the blade
    modes) changes no physics: M' = T⁻ᵀMT⁻¹, K' likewise, the forcing shape T⁻ᵀs, the same
    modal damping ratios (the modes transform with T) and the same momentum-consistent
    impact direction (T leaves the absorber's row and column alone). Analyses that read one
    coordinate (peak response, orbit peaks) then read the tip deflection over Lψ₀.

    Parameters
    ----------
    structure : Structure
        A modal :func:`flexible_blade` (``attrs["n_modes"]`` ≥ 1), with or without absorbers.

    Returns
    -------
    Structure
        Names ``tip, x2 … xm`` and the absorbers' ``y``; ``attrs["coordinates"] = "tip"``.

    Examples
    --------
    >>> s = tip_coordinates(flexible_blade(3))
    >>> s.names
    ('tip', 'x2', 'x3', 'y')
    """
    m = int(structure.attrs.get("n_modes", 0)) if isinstance(structure, Structure) else 0
    if m < 1 or structure.attrs.get("structure") != "flexible_blade" or \
            structure.attrs.get("coordinates") == "tip":
        raise ParameterError("structure", getattr(structure, "title", structure),
                             "a modal flexible_blade structure in its own coordinates "
                             "(x1 … xm, y)", problem="is not valid")
    n = structure.ndof
    t = np.eye(n)
    t[0, :m] = 1.0
    ti = np.linalg.inv(t)  # exact: T⁻¹ has a first row (1, −1, …, −1, 0 …)

    def congruent(a: np.ndarray) -> np.ndarray:
        b = ti.T @ a @ ti
        return (b + b.T) / 2

    forcing = dataclasses.replace(structure.forcing,
                                  shape=tuple(float(v) for v in ti.T @ np.asarray(
                                      structure.forcing.shape, dtype=float)))
    if structure.forcing.phase is not None and np.ptp(structure.forcing.phase) != 0:
        raise ParameterError("structure.forcing.phase", structure.forcing.phase,
                             "one common phase (the transform mixes the coordinates)")
    names = ("tip",) + tuple(structure.names[1:])
    return dataclasses.replace(
        structure, mass=congruent(structure.mass), stiffness0=congruent(structure.stiffness0),
        stiffness1=congruent(structure.stiffness1), forcing=forcing,
        damping=None if structure.damping is None else congruent(structure.damping),
        names=names, exact_stiffness=None,
        attrs={**structure.attrs, "coordinates": "tip"})


def convergence_report(sigma: Any = (0.0, 0.5, 1.0), *, n_elements: Sequence[int] = (4, 8, 16, 32),
                       n_modes: Sequence[int] = (1, 2, 3, 4, 6), count: int = 3,
                       **blade: Any):
    """Convergence of the flexible blade's frequencies with the mesh and with the modal basis.

    Parameters
    ----------
    sigma : array_like
        Rotor speeds σ = Ω/ω_ref ≥ 0 at which frequencies are compared.
    n_elements : sequence of int
        Meshes of the bare blade, compared with one of 4·max(n_elements) elements.
    n_modes : sequence of int
        Sizes m of the modal basis of the blade with its absorber, compared with the full
        finite-element model on the mesh of ``blade["n_elements"]`` (default 24).
    count : int
        Number of frequencies compared, ≥ 1 (at most min(n_modes) + 1 for the modal part).
    **blade
        Keywords of :func:`flexible_blade` (``delta``, ``plane``, ``absorber`` …).

    Returns
    -------
    xarray.Dataset
        ``mesh_error`` (``n_elements``, ``sigma``, ``mode``): relative error of the bare
        blade's frequencies; ``modal_error`` (``n_modes``, ``sigma``, ``mode``): error of the
        reduced structure's frequencies against the full model, over max(ω, 1) (the
        absorber's frequency is 0 at rest; NaN where m + 1 < count); ``omega`` (``sigma``,
        ``mode``): the full model's frequencies.
    """
    import xarray as xr

    sig = np.atleast_1d(np.asarray(sigma, dtype=float))
    if sig.ndim != 1 or not np.all(np.isfinite(sig)) or np.any(sig < 0):
        raise ParameterError("sigma", sigma, "a one-dimensional array of speeds ≥ 0")
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise ParameterError("count", count, "an integer ≥ 1")
    plane = blade.get("plane", "in_plane")
    shape = {k: blade[k] for k in ("delta", "mass_profile", "stiffness_profile") if k in blade}
    fine = beam_model(4 * max(n_elements), plane=plane, **shape)
    c1 = float(fine.frequencies(1)[0])  # ω_ref/λ
    ref = np.array([fine.frequencies(count, c1 * s) for s in sig])
    mesh = np.array([[beam_model(int(n), plane=plane, **shape).frequencies(count, c1 * s)
                      for s in sig] for n in n_elements]) / ref - 1.0
    full = flexible_blade(None, **blade)
    mods = [int(m) for m in n_modes]

    def freqs(s: Structure) -> np.ndarray:
        # NaN where the reduced model has fewer than ``count`` frequencies
        k = s.stiffness0[None] + (sig**2)[:, None, None] * s.stiffness1[None]
        w = np.sqrt(np.abs(np.array([scipy.linalg.eigh(kk, s.mass, eigvals_only=True)
                                     for kk in k])))[:, :count]
        return np.pad(w, ((0, 0), (0, count - w.shape[1])), constant_values=np.nan)

    w_full = freqs(full)
    # relative to max(ω, 1): the absorber's frequency is 0 at rest
    modal = (np.array([freqs(flexible_blade(int(m), **blade)) for m in mods]) - w_full
             ) / np.maximum(w_full, 1.0)
    return xr.Dataset(
        {"mesh_error": (("n_elements", "sigma", "mode"), mesh),
         "modal_error": (("n_modes", "sigma", "mode"), modal),
         "omega": (("sigma", "mode"), w_full)},
        coords={"n_elements": list(n_elements), "n_modes": mods, "sigma": sig,
                "mode": np.arange(1, count + 1)},
        attrs={"title": "flexible blade: frequency convergence", "plane": plane,
               "reference_elements": 4 * max(n_elements)},
    )


def _physical(value: Any, unit: str, field: str, *, positive: bool = True) -> float:
    """A quantity in SI: a float (taken as SI) or a string with a unit, read by pint."""
    from .units import unit_registry

    if isinstance(value, str):
        import pint

        ureg = unit_registry()
        try:
            q = ureg.Quantity(value.replace("·", "*"))
            si = float(q.to(unit).magnitude)
        except (pint.errors.PintError, AttributeError, TypeError, ValueError, SyntaxError,
                AssertionError):
            raise ParameterError(field, value, f"a quantity with a unit convertible to {unit}",
                                 problem="is not valid") from None
    else:
        si = check_range(field, value)
    if not math.isfinite(si) or (positive and not si > 0) or si < 0:
        raise ParameterError(field, value, "> 0" if positive else "≥ 0")
    return si


@dataclasses.dataclass(frozen=True)
class FlexibleBladeDesign:
    """A physical flexible blade (a uniform plate bending as a beam) with a ball absorber.

    Every dimensional field is a float in SI units or a string with a unit (``"6 in"``,
    ``"200 GPa"``, ``"7850 kg/m^3"``, ``"282 rad/s"``), converted by pint once, here.

    Parameters
    ----------
    length : float or str
        L > 0 [m], root to tip.
    chord : float or str
        c > 0 [m] (sets the mass, not the bending frequency of a beam).
    youngs_modulus : float or str
        E > 0 [Pa].
    density : float or str
        ρ > 0 [kg/m³] of the blade.
    hub_radius : float or str
        R ≥ 0 [m], rotation axis to the blade root.
    thickness : float or str, optional
        t > 0 [m]; or
    omega0 : float or str, optional
        the first bending frequency at rest [rad/s], from which t follows
        (t = ω₀L²√(12ρ/E)/(β₁L)²). Exactly one of ``thickness`` and ``omega0``.
    trough_radius, ball_radius : float or str
        The ball rolls in a circular trough: path radius d = trough − ball > 0 [m].
    absorber_station : float or str, optional
        r_a [m], root to the trough's centre (the pendulum pivot), 0 < r_a ≤ L; default: the
        ball at the tip, r_a = L − d (the paper's NASA rig, Section 5.1).
    absorber_mass : float or str, optional
        m_a > 0 [kg]; default: a ball of the blade's density, ρ·(4/3)πb³.
    rattle_angle : float or str
        ψ₀ > 0 [rad], the stops at |ψ| = ψ₀ (one rattle-space half angle).
    restitution : float
        e in [0, 1].
    order : float or str
        Engine order n > 0.
    force_amplitude : float or str
        F₀ ≥ 0 [N] at the tip.
    damping : float or sequence of float
        Modal damping ratio(s) ζ per mode of the structure (N = n_modes + 1), in [0, 1).
    plane : {"in_plane", "flapwise"}
        Bending plane.
    n_modes : int
        Blade modes kept, ≥ 1.
    n_elements : int
        Hermite elements along the span.

    Examples
    --------
    >>> d = FlexibleBladeDesign(length="6 in", chord="1.7 in", youngs_modulus="200 GPa",
    ...                         density="7850 kg/m^3", hub_radius="4 in", omega0="282 rad/s",
    ...                         trough_radius="1.031 in", ball_radius="0.0625 in")
    >>> round(d.thickness_m * 1e3, 4)
    1.2784
    """

    length: Any
    chord: Any
    youngs_modulus: Any
    density: Any
    hub_radius: Any
    thickness: Any = None
    omega0: Any = None
    trough_radius: Any = "1.031 in"
    ball_radius: Any = "0.0625 in"
    absorber_station: Any = None
    absorber_mass: Any = None
    rattle_angle: Any = "10 deg"
    restitution: float = 0.8
    order: Any = 3.0
    force_amplitude: Any = "0.1 N"
    damping: Any = 0.0
    plane: str = "in_plane"
    n_modes: int = 4
    n_elements: int = 24

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name, unit in (("length", "m"), ("chord", "m"), ("youngs_modulus", "Pa"),
                           ("density", "kg/m**3"), ("trough_radius", "m"), ("ball_radius", "m")):
            set_(self, name, _physical(getattr(self, name), unit, name))
        set_(self, "hub_radius", _physical(self.hub_radius, "m", "hub_radius", positive=False))
        if (self.thickness is None) == (self.omega0 is None):
            raise ParameterError("thickness", self.thickness,
                                 "given, or omega0 given instead (exactly one of them)",
                                 problem="conflicts" if self.thickness is not None else
                                 "is missing")
        if self.thickness is not None:
            set_(self, "thickness", _physical(self.thickness, "m", "thickness"))
        else:
            set_(self, "omega0", _physical(self.omega0, "rad/s", "omega0"))
        if not self.trough_radius > self.ball_radius:
            raise ParameterError("trough_radius", self.trough_radius,
                                 f"> ball_radius = {self.ball_radius:g} m")
        d = self.trough_radius - self.ball_radius
        if self.absorber_station is None:
            station = self.length - d
        else:
            station = _physical(self.absorber_station, "m", "absorber_station")
        if not 0.0 < station <= self.length:
            raise ParameterError("absorber_station", self.absorber_station,
                                 f"in (0, L = {self.length:g} m]")
        set_(self, "absorber_station", station)
        if self.absorber_mass is None:
            set_(self, "absorber_mass", self.density * 4.0 / 3.0 * math.pi * self.ball_radius**3)
        else:
            set_(self, "absorber_mass", _physical(self.absorber_mass, "kg", "absorber_mass"))
        set_(self, "rattle_angle", _physical(self.rattle_angle, "rad", "rattle_angle"))
        set_(self, "force_amplitude", _physical(self.force_amplitude, "N", "force_amplitude",
                                                positive=False))
        set_(self, "restitution", check_range("restitution", self.restitution, 0.0, 1.0))
        _kappa(self.plane)

    @property
    def path_radius(self) -> float:
        """d = trough − ball radius [m]."""
        return self.trough_radius - self.ball_radius

    @property
    def thickness_m(self) -> float:
        """t [m], given or from ω₀ (uniform cantilever, (β₁L)² = 3.5160…)."""
        if self.thickness is not None:
            return self.thickness
        return self.omega0 * self.length**2 * math.sqrt(12.0 * self.density
                                                        / self.youngs_modulus) / BEAM_ROOTS[0]**2

    @property
    def lam(self) -> float:
        """λ = √(EI/(m L⁴)) [rad/s], the beam's frequency scale (ω₁ = (β₁L)²λ)."""
        t = self.thickness_m
        return math.sqrt(self.youngs_modulus * t**2 / (12.0 * self.density)) / self.length**2

    @property
    def blade_mass(self) -> float:
        """ρ c t L [kg]."""
        return self.density * self.chord * self.thickness_m * self.length

    def structure(self) -> Structure:
        """The dimensionless structure of this design (:func:`flexible_blade`).

        Returns
        -------
        Structure
            ``attrs`` add ``design_omega_ref`` [rad/s], ``design_modal_mass`` m₁ [kg],
            ``design_length`` [m], ``design_rattle_angle`` [rad], ``design_thickness`` [m].
        """
        L = self.length
        probe = flexible_blade(1, n_elements=self.n_elements, delta=self.hub_radius / L,
                               plane=self.plane, absorber=None)
        m1 = probe.attrs["modal_mass_ratio"] * self.blade_mass
        w_ref = probe.attrs["omega_ref_per_lambda"] * self.lam
        k_ref = m1 * L**2 * w_ref**2
        ab = BeamAbsorber(mass_ratio=self.absorber_mass / m1, station=self.absorber_station / L,
                          path=self.path_radius / L, restitution=self.restitution)
        s = flexible_blade(self.n_modes, n_elements=self.n_elements, delta=self.hub_radius / L,
                           plane=self.plane, absorber=ab, order=self.order,
                           force=self.force_amplitude * L / (k_ref * self.rattle_angle),
                           damping=self.damping)
        return s.replace(attrs={**s.attrs, "design_omega_ref": w_ref, "design_modal_mass": m1,
                                "design_length": L, "design_rattle_angle": self.rattle_angle,
                                "design_thickness": self.thickness_m})

    def tip_deflection(self, z: Any, structure: Structure) -> np.ndarray:
        """Blade tip deflection w(L) [m] of states z of ``structure``.

        Parameters
        ----------
        z : array_like, shape (..., N)
            Coordinates (x₁ … x_m, y) (the first N entries of a state).
        structure : Structure
            :meth:`structure` of this design.

        Returns
        -------
        ndarray, shape (...)
        """
        m = structure.attrs["n_modes"]
        return self.length * self.rattle_angle * np.sum(np.asarray(z)[..., :m], axis=-1)

    def root_stress(self, z: Any, structure: Structure) -> np.ndarray:
        """Bending stress at the blade root surface, E·(t/2)·w''(0) [Pa].

        Parameters
        ----------
        z : array_like, shape (..., N)
            Coordinates (x₁ … x_m, y).
        structure : Structure
            :meth:`structure` of this design (its ``root_curvature_k``).

        Returns
        -------
        ndarray, shape (...)
        """
        m = structure.attrs["n_modes"]
        kap = np.array([structure.attrs[f"root_curvature_{k + 1}"] for k in range(m)])
        curvature = self.rattle_angle / self.length * (np.asarray(z)[..., :m] @ kap)
        return self.youngs_modulus * self.thickness_m / 2.0 * curvature
