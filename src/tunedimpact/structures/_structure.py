"""The rotating-structure type: a linear structure as a function of rotor speed σ.

A :class:`Structure` is everything that is *modelled*: N coordinates with names and units,

    M z'' + C(σ) z' + (K₀ + σ² K₁) z = a · Re(F e^{i(nστ)}),      F_k = s_k e^{iφ_k},

and the coordinates limited by stops with their impact laws. The analyses (linear analysis,
orbits, simulation) take a structure; :meth:`Structure.at` hands one rotor speed to the
engine as a :class:`~tunedimpact.structures.LinearSystem`.

Why K(σ) = K₀ + σ²K₁ always holds: in the frame rotating with the rotor at Ω, the
centrifugal potential is −½Ω² Σ m r(q)² — quadratic in Ω, and its Hessian at the
equilibrium gives the stiffening Ω²K_c; the structural stiffness does not depend on Ω.
Made dimensionless with σ = Ω/ω₀, the stiffness is K₀ + σ²K₁ exactly (no other power of σ
can appear for a structure linearised about a fixed equilibrium). A builder that has a
closed form K(σ) of its own (the paper's :func:`tunedimpact.structures.parameters.stiffness_matrix`) gives
it as ``exact_stiffness``; the constructor checks at three speeds that it is affine in σ²
with the given K₀, K₁, and :meth:`Structure.stiffness` uses it, so that the engine sees the
same matrices, bit for bit, as before structures existed.

Damping is either modal — ratios ζᵢ per mode (ascending frequency), C(σ) = MΦ diag(2ζᵢωᵢ)ΦᵀM
recomputed at every σ from the mass-normalised modes of (K(σ), M), exactly as
:func:`tunedimpact.structures.parameters.damping_matrix` (the same functions,
:func:`~tunedimpact.structures.parameters.mass_normalised_modes` and
:func:`~tunedimpact.structures.parameters.modal_damping_matrix`) — or a given constant matrix C.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from .linear_system import Constraint, LinearSystem
from .parameters import (
    ParameterError,
    check_range,
    check_sigma,
    mass_normalised_modes,
    modal_damping_matrix,
)

__all__ = ["EngineOrderForcing", "Stops", "Structure"]

# Relative tolerance of the affine-in-σ² check of an exact stiffness (rounding only).
_AFFINE_RTOL = 1e-12
# Speeds at which the check is made (σ² = 0, 1, 4: distinct, and exact in binary).
_AFFINE_SIGMAS = (0.0, 1.0, 2.0)


def _matrix(field: str, value: Any, n: int | None, *, symmetric: bool = True) -> np.ndarray:
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(field, value, "a real square matrix") from None
    if a.ndim != 2 or a.shape[0] != a.shape[1] or a.shape[0] == 0:
        raise ParameterError(field, f"<array of shape {a.shape}>",
                             "a square matrix" + ("" if n is None else f" of shape ({n}, {n})"))
    if n is not None and a.shape != (n, n):
        raise ParameterError(field, f"<matrix of shape {a.shape}>", f"of shape ({n}, {n})")
    if not np.all(np.isfinite(a)):
        raise ParameterError(field, f"<matrix with {np.sum(~np.isfinite(a))} non-finite entries>",
                             "finite")
    if symmetric:
        asym = float(np.max(np.abs(a - a.T)))
        scale = float(np.max(np.abs(a)))
        if asym > 1e-12 * scale:
            raise ParameterError(field, f"<matrix with |A − Aᵀ| = {asym:.3g}>",
                                 "symmetric (to 1e-12 relative)")
    a.setflags(write=False)
    return a


@dataclasses.dataclass(frozen=True)
class Stops:
    """A coordinate limited by stops, and its impact law.

    ``lower ≤ z[coordinate] ≤ upper``; at a stop the velocities jump by
    z'⁺ = z'⁻ − (1 + e) z'⁻[coordinate] u with u[coordinate] = 1.

    Parameters
    ----------
    coordinate : int
        Index j of the constrained coordinate, in [0, N).
    lower, upper : float
        Stop positions, lower < upper (``-inf``/``inf`` for a one-sided stop), in the
        coordinate's unit.
    restitution : float
        e in [0, 1].
    direction : sequence of float, optional
        The impact direction u (length N, u[j] = 1). Default: the momentum-conserving
        u = M⁻¹eⱼ/(M⁻¹)ⱼⱼ, which conserves kinetic energy at e = 1.
    law : str
        Name of the impact law (for labels and records), e.g. ``"paper"``.

    Examples
    --------
    >>> Stops(1, -1.0, 1.0, restitution=0.8).gap
    1.0
    """

    coordinate: int
    lower: float = -1.0
    upper: float = 1.0
    restitution: float = 0.8
    direction: tuple[float, ...] | None = None
    law: str = "momentum"

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        j = self.coordinate
        if isinstance(j, bool) or not isinstance(j, int | np.integer) or j < 0:
            raise ParameterError("stops.coordinate", j, "an index in [0, N)")
        set_(self, "coordinate", int(j))
        lo, hi = self.lower, self.upper
        for name, v in (("stops.lower", lo), ("stops.upper", hi)):
            if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
                raise ParameterError(name, v, "a real number (or ±inf)", problem="has the wrong type")
            if math.isnan(v):
                raise ParameterError(name, v, "a number or ±inf", problem="is not a number")
        if not float(lo) < float(hi) or lo == math.inf or hi == -math.inf:
            raise ParameterError("stops.upper", hi, f"> stops.lower = {lo:g}")
        set_(self, "lower", float(lo))
        set_(self, "upper", float(hi))
        set_(self, "restitution", check_range("stops.restitution", self.restitution, 0.0, 1.0))
        if self.direction is not None:
            u = np.asarray(self.direction, dtype=float)
            if u.ndim != 1 or not np.all(np.isfinite(u)):
                raise ParameterError("stops.direction", self.direction, "a finite vector")
            set_(self, "direction", tuple(float(x) for x in u))
        if not isinstance(self.law, str) or not self.law:
            raise ParameterError("stops.law", self.law, "a non-empty name")

    @property
    def gap(self) -> float:
        """Distance from z_j = 0 to the nearer stop (≤ 0 if 0 is not between the stops)."""
        return min(-self.lower, self.upper)


@dataclasses.dataclass(frozen=True)
class EngineOrderForcing:
    """Engine-order forcing a · s_k cos(nστ + φ_k) on each coordinate k.

    Parameters
    ----------
    shape : sequence of float
        s, the force on each coordinate at unit amplitude (length N, not all zero).
    order : float, int or str
        Engine order n > 0 (``"3/2"`` allowed): the forcing frequency is ω = nσ.
    phase : sequence of float, optional
        φ_k [rad] per coordinate (default all 0), e.g. 2πnk/N_blades for a bladed disk.
    amplitude : float
        a ≥ 0, the force level (the paper's f).

    Examples
    --------
    >>> EngineOrderForcing((1.0, 0.0), order=3, amplitude=0.005).complex_shape
    array([1.+0.j, 0.+0.j])
    """

    shape: tuple[float, ...]
    order: float
    phase: tuple[float, ...] | None = None
    amplitude: float = 1.0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        s = np.atleast_1d(np.asarray(self.shape, dtype=float))
        if s.ndim != 1 or s.size == 0 or not np.all(np.isfinite(s)) or not np.any(s):
            raise ParameterError("forcing.shape", self.shape, "a finite, non-zero vector")
        set_(self, "shape", tuple(float(x) for x in s))
        set_(self, "order", check_range("forcing.order", self.order, 1e-12, 1e6, fractions=True))
        ph = np.zeros(s.size) if self.phase is None else np.atleast_1d(
            np.asarray(self.phase, dtype=float))
        if ph.shape != s.shape or not np.all(np.isfinite(ph)):
            raise ParameterError("forcing.phase", self.phase,
                                 f"finite phases [rad], one per coordinate ({s.size})")
        set_(self, "phase", tuple(float(x) for x in ph))
        set_(self, "amplitude", check_range("forcing.amplitude", self.amplitude, 0.0, 1e6))

    @property
    def complex_shape(self) -> np.ndarray:
        """F_k = s_k e^{iφ_k} (unit amplitude), so that the force is a·Re(F e^{inστ})."""
        s = np.asarray(self.shape)
        ph = np.asarray(self.phase)
        return np.where(ph == 0.0, s + 0j, s * np.exp(1j * ph))

    def real_form(self) -> tuple[np.ndarray, float]:
        """(F, φ₀) with a·s_k cos(ωτ + φ_k) = F_k cos(ωτ + φ₀): one phase for the engine.

        Returns
        -------
        force : ndarray, shape (N,)
            a·s_k·(±1).
        phase : float
            φ₀ [rad].

        Raises
        ------
        ParameterError
            If the phases of the forced coordinates differ by other than 0 or π (the
            simulator takes one forcing phase; the linear analysis takes any).
        """
        s = np.asarray(self.shape)
        ph = np.asarray(self.phase)
        forced = np.flatnonzero(s)
        p0 = float(ph[forced[0]])
        rel = np.mod(ph[forced] - p0 + math.pi / 2, math.pi) - math.pi / 2
        if np.any(np.abs(rel) > 1e-12):
            raise ParameterError("forcing.phase", self.phase,
                                 "equal up to π on the forced coordinates for the simulator "
                                 "(one forcing phase)")
        sign = np.ones(s.size)
        flip = np.abs(np.mod(ph - p0 + math.pi, 2 * math.pi) - math.pi) > math.pi / 2
        sign[flip] = -1.0
        return self.amplitude * s * sign, p0


@dataclasses.dataclass(frozen=True, eq=False)
class Structure:
    """A linear rotating structure as a function of rotor speed σ.

    Parameters
    ----------
    mass : array_like, shape (N, N)
        M, symmetric positive definite (dimensionless or in the coordinates' units).
    stiffness0 : array_like, shape (N, N)
        K₀, the stiffness at rest, symmetric.
    stiffness1 : array_like, shape (N, N)
        K₁, the centrifugal stiffening per σ², symmetric: K(σ) = K₀ + σ²K₁.
    forcing : EngineOrderForcing
        Engine-order forcing (shape, order n, per-coordinate phase, amplitude).
    stops : Stops or sequence of Stops
        The constrained coordinates (distinct), each with its stops and impact law; may be
        empty for a purely linear structure.
    modal_damping : sequence of float, optional
        ζᵢ in [0, 1) for each mode in ascending order of frequency (length N); C(σ) is
        recomputed at each σ (module notes). Default: undamped.
    damping : array_like, shape (N, N), optional
        A given constant damping matrix C instead (not together with ``modal_damping``).
    names : sequence of str, optional
        One name per coordinate (default ``z0, z1, …``).
    units : sequence of str, optional
        One unit per coordinate (default ``"1"``, dimensionless).
    title : str
        What the structure is (for labels).
    exact_stiffness : callable, optional
        σ ↦ K(σ), shape ``σ.shape + (N, N)``: a closed form equal to K₀ + σ²K₁ up to
        rounding (checked at σ = 0, 1, 2 to 1e-12), used by :meth:`stiffness`.
    attrs : dict, optional
        Flat description of how the structure was built (builder and its parameters).

    Examples
    --------
    >>> s = Structure(mass=[[1.0]], stiffness0=[[1.0]], stiffness1=[[0.5]],
    ...               forcing=EngineOrderForcing((1.0,), order=2), stops=Stops(0, -1.0, 1.0))
    >>> s.ndof, float(s.stiffness(2.0)[0, 0])
    (1, 3.0)
    """

    mass: np.ndarray
    stiffness0: np.ndarray
    stiffness1: np.ndarray
    forcing: EngineOrderForcing
    stops: tuple[Stops, ...] = ()
    modal_damping: tuple[float, ...] | None = None
    damping: np.ndarray | None = None
    names: tuple[str, ...] | None = None
    units: tuple[str, ...] | None = None
    title: str = ""
    exact_stiffness: Callable[[Any], np.ndarray] | None = dataclasses.field(
        default=None, repr=False)
    attrs: dict[str, Any] = dataclasses.field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        m = _matrix("mass", self.mass, None)
        n = m.shape[0]
        try:
            np.linalg.cholesky(m)
        except np.linalg.LinAlgError:
            raise ParameterError("mass", f"<{n}x{n} matrix, eigenvalues "
                                 f"{np.round(np.linalg.eigvalsh(m), 6).tolist()}>",
                                 "positive definite") from None
        set_(self, "mass", m)
        set_(self, "stiffness0", _matrix("stiffness0", self.stiffness0, n))
        set_(self, "stiffness1", _matrix("stiffness1", self.stiffness1, n))
        if not isinstance(self.forcing, EngineOrderForcing):
            raise ParameterError("forcing", self.forcing, "an EngineOrderForcing",
                                 problem="has the wrong type")
        if len(self.forcing.shape) != n:
            raise ParameterError("forcing.shape", self.forcing.shape, f"of length N = {n}")
        stops = (self.stops,) if isinstance(self.stops, Stops) else tuple(self.stops)
        seen = set()
        for st in stops:
            if not isinstance(st, Stops):
                raise ParameterError("stops", st, "Stops instances", problem="has the wrong type")
            if st.coordinate >= n:
                raise ParameterError("stops.coordinate", st.coordinate, f"an index in [0, {n})")
            if st.coordinate in seen:
                raise ParameterError("stops.coordinate", st.coordinate,
                                     "distinct (one Stops per constrained coordinate)")
            seen.add(st.coordinate)
            if st.direction is not None and (len(st.direction) != n
                                             or st.direction[st.coordinate] != 1.0):
                raise ParameterError("stops.direction", st.direction,
                                     f"of length {n} with u[{st.coordinate}] = 1")
        set_(self, "stops", stops)
        if self.modal_damping is not None and self.damping is not None:
            raise ParameterError("damping", "<matrix>",
                                 "given either as modal_damping ratios or as a matrix, not both")
        if self.modal_damping is not None:
            z = np.atleast_1d(np.asarray(self.modal_damping, dtype=float))
            if z.shape != (n,):
                raise ParameterError("modal_damping", self.modal_damping,
                                     f"{n} ratios, one per mode")
            ratios = tuple(check_range(f"modal_damping[{i}]", v, 0.0, 1.0, hi_open=True)
                           for i, v in enumerate(z))
            set_(self, "modal_damping", ratios)
        if self.damping is not None:
            set_(self, "damping", _matrix("damping", self.damping, n))
        for field, default in (("names", "z{}"), ("units", "1")):
            v = getattr(self, field)
            v = tuple(default.format(i) for i in range(n)) if v is None else tuple(v)
            if len(v) != n or not all(isinstance(x, str) and x for x in v):
                raise ParameterError(field, v, f"{n} non-empty strings, one per coordinate")
            set_(self, field, v)
        if len(set(self.names)) != n:
            raise ParameterError("names", self.names, "distinct")
        if self.exact_stiffness is not None:
            self._check_affine()

    def _check_affine(self) -> None:
        """The exact K(σ) must be K₀ + σ²K₁ (centrifugal stiffening is affine in σ²)."""
        for sg in _AFFINE_SIGMAS:
            k = np.asarray(self.exact_stiffness(sg), dtype=float)
            want = self.stiffness0 + sg * sg * self.stiffness1
            err = float(np.max(np.abs(k - want)))
            scale = float(np.max(np.abs(self.stiffness0)) + sg * sg * np.max(np.abs(self.stiffness1)))
            if k.shape != want.shape or not err <= _AFFINE_RTOL * max(scale, 1e-300):
                raise ParameterError("exact_stiffness", f"<K({sg:g}) off by {err:.3g}>",
                                     "equal to stiffness0 + σ²·stiffness1 (affine in σ²)")

    # -- shape -------------------------------------------------------------------------
    @property
    def ndof(self) -> int:
        """Number of coordinates N."""
        return self.mass.shape[0]

    @property
    def constrained(self) -> tuple[int, ...]:
        """Indices of the constrained coordinates, in the order of :attr:`stops`."""
        return tuple(st.coordinate for st in self.stops)

    @property
    def free(self) -> tuple[int, ...]:
        """Indices of the coordinates without stops."""
        return tuple(i for i in range(self.ndof) if i not in self.constrained)

    @property
    def order(self) -> float:
        """Engine order n of the forcing."""
        return self.forcing.order

    @property
    def is_damped(self) -> bool:
        """Whether C ≠ 0."""
        if self.damping is not None:
            return bool(np.any(self.damping))
        return self.modal_damping is not None and any(self.modal_damping)

    def replace(self, **changes: Any) -> Structure:
        """A copy with some fields changed (validated again).

        Parameters
        ----------
        **changes
            Fields of :class:`Structure`.

        Returns
        -------
        Structure
        """
        return dataclasses.replace(self, **changes)

    def with_force(self, amplitude: float) -> Structure:
        """A copy with another forcing amplitude a.

        Parameters
        ----------
        amplitude : float
            a ≥ 0.

        Returns
        -------
        Structure
        """
        return self.replace(forcing=dataclasses.replace(self.forcing, amplitude=amplitude))

    # -- matrices over σ ---------------------------------------------------------------
    def stiffness(self, sigma: Any) -> np.ndarray:
        """K(σ) = K₀ + σ²K₁, shape ``sigma.shape + (N, N)``.

        Parameters
        ----------
        sigma : float or array_like
            σ ≥ 0.

        Returns
        -------
        ndarray
        """
        sig = check_sigma(sigma)
        if self.exact_stiffness is not None:
            return np.asarray(self.exact_stiffness(sig), dtype=float)
        s2 = (sig * sig)[..., None, None]
        return self.stiffness0 + s2 * self.stiffness1

    def modes(self, sigma: Any) -> tuple[np.ndarray, np.ndarray]:
        """Natural frequencies and mass-normalised modes at each σ (batched).

        Parameters
        ----------
        sigma : float or array_like
            σ ≥ 0.

        Returns
        -------
        omega : ndarray, shape ``sigma.shape + (N,)``
            Ascending ω ≥ 0.
        phi : ndarray, shape ``sigma.shape + (N, N)``
            Columns with Φᵀ M Φ = I; each mode's component on the first constrained
            coordinate (coordinate 0 if none) is made non-negative.
        """
        row = self.constrained[0] if self.stops else 0
        return mass_normalised_modes(self.mass, self.stiffness(sigma), sign_row=row)

    def damping_at(self, sigma: Any) -> np.ndarray:
        """C(σ): the given matrix, or the modal damping matrix at each σ.

        Parameters
        ----------
        sigma : float or array_like
            σ ≥ 0.

        Returns
        -------
        ndarray, shape ``sigma.shape + (N, N)``
        """
        sig = check_sigma(sigma)
        n = self.ndof
        if self.damping is not None:
            return np.broadcast_to(self.damping, sig.shape + (n, n)).copy()
        if not self.is_damped:
            return np.zeros(sig.shape + (n, n))
        w, phi = self.modes(sig)
        return modal_damping_matrix(self.mass, w, phi, self.modal_damping)

    # -- the engine --------------------------------------------------------------------
    def at(self, sigma: float) -> LinearSystem:
        """The structure at one rotor speed, for the simulator and the orbit solvers.

        Every :class:`Stops` becomes one constraint of the engine (a coordinate stop); with
        exactly one the system is the single-stop form the orbit solvers read. Forcing
        phases that differ by other than 0 or π become per-coordinate phases.

        Parameters
        ----------
        sigma : float
            σ > 0 (the forcing frequency is ω = nσ).

        Returns
        -------
        LinearSystem
        """
        s = float(check_sigma(sigma, positive=True))
        try:
            force, phase = self.forcing.real_form()
            force_phase = None
        except ParameterError:
            # several phases (e.g. engine-order excitation of several blades)
            force = self.forcing.amplitude * np.asarray(self.forcing.shape, dtype=float)
            phase = 0.0
            force_phase = np.asarray(self.forcing.phase, dtype=float)
        common = dict(mass=self.mass, damping=self.damping_at(s), stiffness=self.stiffness(s),
                      force=force, omega=self.forcing.order * s, phase=phase,
                      force_phase=force_phase)
        if len(self.stops) == 1:
            st = self.stops[0]
            return LinearSystem(
                **common,
                stop=st.coordinate,
                lower=st.lower,
                upper=st.upper,
                restitution=st.restitution,
                direction=None if st.direction is None else np.array(st.direction),
            )
        n = self.mass.shape[0]
        cons = [Constraint(np.eye(n)[st.coordinate], st.lower, st.upper, st.restitution,
                           None if st.direction is None else np.array(st.direction),
                           law=st.law)
                for st in self.stops]
        return LinearSystem(**common, constraints=cons)

    def label(self, i: int) -> str:
        """``"name [unit]"`` of coordinate i, for axes and tables.

        Parameters
        ----------
        i : int
            Coordinate index in [0, N).

        Returns
        -------
        str
        """
        return self.names[i] if self.units[i] == "1" else f"{self.names[i]} [{self.units[i]}]"


@dataclasses.dataclass(frozen=True, eq=False)
class TuningFamily:
    """Structures that depend on one tuning parameter t (the paper's ñ).

    M and K₁ must be polynomials of degree ≤ ``degree`` in a variable g = g(t) (the paper:
    g = γ = (α+δ)/ñ², degree 2), and K₀ must not depend on t; the analysis then finds the
    band edges of :func:`tunedimpact.analysis.structural_linear.no_resonance_band` from one polynomial
    eigenproblem, and checks the polynomial form at an extra node.

    Parameters
    ----------
    build : callable
        t ↦ :class:`Structure`.
    name : str
        Name of t (e.g. ``"tuning"``).
    to_variable, from_variable : callable
        t ↦ g and g ↦ t, inverse monotonic maps between (``t_min``, ``t_max``) and g > 0.
    degree : int
        Polynomial degree in g, ≥ 1.
    reference : float
        A typical value of t (sets the interpolation nodes).
    t_min, t_max : float
        The range of t, ``t_max`` may be ``inf``.
    """

    build: Callable[[float], Structure]
    name: str
    to_variable: Callable[[float], float]
    from_variable: Callable[[float], float]
    degree: int
    reference: float
    t_min: float = 0.0
    t_max: float = math.inf

    def __post_init__(self) -> None:
        if isinstance(self.degree, bool) or not isinstance(self.degree, int) or self.degree < 1:
            raise ParameterError("degree", self.degree, "an integer ≥ 1")
        check_range("reference", self.reference, self.t_min, self.t_max, lo_open=True)
