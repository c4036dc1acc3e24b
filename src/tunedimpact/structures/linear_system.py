"""A linear system with harmonic + constant forcing and any number of stops.

This is what a structure hands the engine at one speed (:meth:`Structure.at
<tunedimpact.structures.Structure.at>`, :meth:`LinearSystem.from_parameters` for the paper's
blade, :meth:`LinearSystem.impact_oscillator` for the classic 1-DOF oscillator): plain arrays,
validated once. It lives with the structures, so that they depend on nothing above them; the
engine (:mod:`tunedimpact.engine.flight`) compiles it into its flight records.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from .parameters import (
    ParameterError,
    Parameters,
    check_sigma,
    damping_matrix,
    impact_direction,
    mass_matrix,
    stiffness_matrix,
)

__all__ = ["Constraint", "LinearSystem"]


@dataclasses.dataclass(frozen=True)
class Constraint:
    """One gap function g(z) = c·z limited by stops, and its impact law.

    ``lower ≤ c·z ≤ upper`` (one bound may be infinite: a one-sided stop). An impact on it
    changes the velocities by z'⁺ = z'⁻ − (1 + e)(c·z'⁻) U, with c·U = 1; the default
    U = M⁻¹c / (cᵀM⁻¹c) is the momentum-consistent generalised Newton law (it conserves
    kinetic energy at e = 1; for c = e_j it is the paper's ``"pivot"`` law). The system's
    mass matrix is needed for that default, so :class:`LinearSystem` fills it in.

    Parameters
    ----------
    normal : array_like, shape (N,)
        c, finite and non-zero.
    lower, upper : float
        Bounds of c·z, lower < upper (``-inf`` / ``inf`` for a one-sided stop).
    restitution : float
        e in [0, 1].
    direction : array_like, shape (N,), optional
        The impact direction U (c·U = 1 to 1e-12).
    law : str
        Name of the impact law (for labels and records).

    Examples
    --------
    >>> Constraint([0.0, 1.0, -1.0], upper=0.5).normal
    array([ 0.,  1., -1.])
    """

    normal: np.ndarray
    lower: float = -math.inf
    upper: float = math.inf
    restitution: float = 0.8
    direction: np.ndarray | None = None
    law: str = "momentum"

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        c = np.atleast_1d(np.asarray(self.normal, dtype=float)).copy()
        if c.ndim != 1 or not np.all(np.isfinite(c)) or not np.any(c):
            raise ParameterError("constraint.normal", c.tolist(), "a finite, non-zero vector")
        lo, hi = float(self.lower), float(self.upper)
        if math.isnan(lo) or math.isnan(hi) or not lo < hi or lo == math.inf \
                or hi == -math.inf:
            raise ParameterError("constraint.lower/upper", (lo, hi), "lower < upper")
        e = float(self.restitution)
        if not (0.0 <= e <= 1.0):
            raise ParameterError("constraint.restitution", self.restitution, "in [0, 1]")
        if self.direction is not None:
            u = np.atleast_1d(np.asarray(self.direction, dtype=float)).copy()
            if u.shape != c.shape or not np.all(np.isfinite(u)) \
                    or abs(float(c @ u) - 1.0) > 1e-12:
                raise ParameterError("constraint.direction", u.tolist(),
                                     f"a finite vector of length {c.size} with c·U = 1")
            u.setflags(write=False)
            set_(self, "direction", u)
        if not isinstance(self.law, str) or not self.law:
            raise ParameterError("constraint.law", self.law, "a non-empty name")
        c.setflags(write=False)
        set_(self, "normal", c)
        set_(self, "lower", lo)
        set_(self, "upper", hi)
        set_(self, "restitution", e)

    @functools.cached_property
    def coordinate(self) -> int:
        """j if c = e_j (a stop on one coordinate, as in the paper), else −1."""
        nz = np.flatnonzero(self.normal)
        return int(nz[0]) if nz.size == 1 and self.normal[nz[0]] == 1.0 else -1

    def _with_direction(self, mass_inverse: np.ndarray) -> Constraint:
        if self.direction is not None:
            return self
        mc = mass_inverse @ self.normal
        j = self.coordinate
        # For c = e_j exactly the column of M⁻¹ over its diagonal entry (bit for bit the
        # direction single-stop systems always had).
        u = mass_inverse[:, j] / mass_inverse[j, j] if j >= 0 else mc / float(self.normal @ mc)
        return dataclasses.replace(self, direction=u)


@dataclasses.dataclass(frozen=True)
class LinearSystem:
    """A linear system with harmonic + constant forcing and k ≥ 0 constraints.

    M z'' + C z' + K z = F cos(ωτ + φ + φ_i) + F₀ (per-coordinate phases φ_i), with gap
    functions ``lower_i ≤ c_i·z ≤ upper_i`` (:class:`Constraint`). The single-stop
    shorthand (``stop``, ``lower``, ``upper``, ``restitution``, ``direction``) describes
    k = 1 with c = e_stop and the impact law z'⁺ = z'⁻ − (1 + e) z'⁻[stop] u (u[stop] = 1);
    ``constraints`` replaces it by any number of them.

    Parameters
    ----------
    mass, damping, stiffness : ndarray, shape (N, N)
        M symmetric positive definite; C, K real.
    force : ndarray, shape (N,)
        Harmonic force amplitude F.
    omega : float
        Forcing frequency ω > 0 (dimensionless).
    phase : float
        Forcing phase φ (rad).
    constant_force : ndarray, shape (N,), optional
        Constant force F₀.
    stop : int
        Index j of the coordinate limited by the stops.
    lower, upper : float
        Stop positions (±inf for a one-sided stop); lower < upper.
    restitution : float
        e in [0, 1].
    direction : ndarray, shape (N,), optional
        Impact direction u (u[stop] = 1). Default: momentum-conserving u = M⁻¹eⱼ/(M⁻¹)ⱼⱼ.
    constraints : sequence of Constraint, optional
        The constraints (k ≥ 0, at most 62). Given, the single-stop fields above must keep
        their defaults; they then describe constraint 0 when it is a coordinate stop
        (``stop`` = −1 otherwise).
    force_phase : ndarray, shape (N,), optional
        Extra phase φ_i of the forcing on coordinate i (rad), e.g. engine-order excitation
        of several blades.
    """

    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    force: np.ndarray
    omega: float
    phase: float = 0.0
    constant_force: np.ndarray | None = None
    stop: int = 1
    lower: float = -1.0
    upper: float = 1.0
    restitution: float = 0.8
    direction: np.ndarray | None = None
    constraints: tuple[Constraint, ...] | None = None
    force_phase: np.ndarray | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        m = np.atleast_2d(np.asarray(self.mass, dtype=float))
        n = m.shape[0]
        arrays = {}
        for name in ("mass", "damping", "stiffness"):
            a = np.atleast_2d(np.asarray(getattr(self, name), dtype=float))
            if a.shape != (n, n) or not np.all(np.isfinite(a)):
                raise ParameterError(name, a.tolist(), f"a finite {n}x{n} matrix")
            arrays[name] = a
        for name in ("force", "constant_force"):
            v = getattr(self, name)
            v = np.zeros(n) if v is None else np.atleast_1d(np.asarray(v, dtype=float))
            if v.shape != (n,) or not np.all(np.isfinite(v)):
                raise ParameterError(name, v.tolist(), f"a finite vector of length {n}")
            arrays[name] = v
        if not np.allclose(m, m.T) or np.any(np.linalg.eigvalsh(m) <= 0):
            raise ParameterError("mass", m.tolist(), "symmetric positive definite")
        om = float(self.omega)
        if not (math.isfinite(om) and om > 0):
            raise ParameterError("omega", self.omega, "finite and > 0")
        if self.force_phase is not None:
            ph = np.atleast_1d(np.asarray(self.force_phase, dtype=float))
            if ph.shape != (n,) or not np.all(np.isfinite(ph)):
                raise ParameterError("force_phase", ph.tolist(), f"{n} finite phases (rad)")
            set_(self, "force_phase", None if not np.any(ph) else ph)
        if self.constraints is None:
            if not (0 <= int(self.stop) < n):
                raise ParameterError("stop", self.stop, f"an index in [0, {n - 1}]")
            lo, hi = float(self.lower), float(self.upper)
            if math.isnan(lo) or math.isnan(hi) or not lo < hi:
                raise ParameterError("lower/upper", (lo, hi), "lower < upper")
            e = float(self.restitution)
            if not (0.0 <= e <= 1.0):
                raise ParameterError("restitution", self.restitution, "in [0, 1]")
            j = int(self.stop)
            if self.direction is None:
                mi = np.linalg.inv(m)
                u = mi[:, j] / mi[j, j]
            else:
                u = np.atleast_1d(np.asarray(self.direction, dtype=float))
                if u.shape != (n,) or not np.all(np.isfinite(u)) or u[j] != 1.0:
                    raise ParameterError("direction", u.tolist(), f"length {n} with u[{j}] = 1")
            cons = (Constraint(np.eye(n)[j], lo, hi, e, u),)
        else:
            try:
                cons = tuple(self.constraints)
            except TypeError:
                raise ParameterError("constraints", self.constraints,
                                     "a sequence of Constraint") from None
            if len(cons) > 62:
                raise ParameterError("constraints", f"<{len(cons)} constraints>", "at most 62")
            mi = np.linalg.inv(m)
            checked = []
            for i, c in enumerate(cons):
                if not isinstance(c, Constraint):
                    raise ParameterError(f"constraints[{i}]", type(c).__name__, "a Constraint")
                if c.normal.shape != (n,):
                    raise ParameterError(f"constraints[{i}].normal", c.normal.tolist(),
                                         f"of length {n}")
                checked.append(c._with_direction(mi))
            cons = tuple(checked)
            first = cons[0] if cons else None
            if len(cons) == 1 and first.coordinate >= 0:
                j, lo, hi, e, u = (first.coordinate, first.lower, first.upper,
                                   first.restitution, first.direction)
            else:
                j, lo, hi, e = -1, -math.inf, math.inf, 0.0
                u = np.zeros(n)
            # The shorthand fields describe constraint 0 (so dataclasses.replace works); a
            # value other than its default or that description is a contradiction.
            defaults = {f.name: f.default for f in dataclasses.fields(LinearSystem)}
            for name, derived in (("stop", j), ("lower", lo), ("upper", hi),
                                  ("restitution", e), ("direction", u)):
                v = getattr(self, name)
                if name == "direction":
                    ok = v is None or np.array_equal(np.asarray(v, dtype=float), derived)
                else:
                    ok = v == defaults[name] or v == derived
                if not ok:
                    raise ParameterError(name, v if name != "direction" else list(v),
                                         "left at its default when constraints are given")
        for k, v in arrays.items():
            set_(self, k, v)
        set_(self, "omega", om)
        set_(self, "phase", float(self.phase))
        set_(self, "stop", j)
        set_(self, "lower", lo)
        set_(self, "upper", hi)
        set_(self, "restitution", e)
        set_(self, "direction", u)
        set_(self, "constraints", cons)

    @property
    def n_constraints(self) -> int:
        """Number k of constraints."""
        return len(self.constraints)

    @property
    def complex_force(self) -> np.ndarray:
        """F̂ with the forcing Re(F̂ e^{iωτ}): F e^{iφ}, times e^{iφ_i} per coordinate."""
        if self.force_phase is None:
            return self.force * np.exp(1j * self.phase)
        return self.force * np.exp(1j * (self.phase + self.force_phase))

    @property
    def ndof(self) -> int:
        """Number of degrees of freedom N."""
        return self.mass.shape[0]

    @classmethod
    def from_parameters(cls, p: Parameters, sigma: float) -> LinearSystem:
        """The paper's blade–absorber model at rotor speed σ (Eqs. 1–4).

        Coordinates z = (x, y); stops at y = ±1; forcing f cos(nστ); impact direction from
        the chosen impact law (:func:`tunedimpact.structures.parameters.impact_direction`).

        Parameters
        ----------
        p : Parameters
            Needs μ > 0.
        sigma : float
            σ > 0.
        """
        s = float(check_sigma(sigma, positive=True))
        if p.mass_ratio <= 0:
            raise ParameterError("mass_ratio", p.mass_ratio, "> 0 for impact dynamics")
        return cls(
            mass=mass_matrix(p),
            damping=damping_matrix(p, s),
            stiffness=stiffness_matrix(p, s),
            force=np.array([p.force, 0.0]),
            omega=p.order * s,
            stop=1,
            lower=-1.0,
            upper=1.0,
            restitution=p.restitution,
            direction=impact_direction(p),
        )

    @classmethod
    def impact_oscillator(
        cls, omega: float, restitution: float, stop: float, zeta: float = 0.0
    ) -> LinearSystem:
        """Classic one-degree-of-freedom impact oscillator x'' + 2ζx' + x = cos ωτ, x ≤ s.

        Impact law x'⁺ = −r x'⁻ at x = s.
        """
        return cls(
            mass=[[1.0]],
            damping=[[2.0 * zeta]],
            stiffness=[[1.0]],
            force=[1.0],
            omega=omega,
            stop=0,
            lower=-np.inf,
            upper=stop,
            restitution=restitution,
            direction=[1.0],
        )

