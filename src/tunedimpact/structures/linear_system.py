"""A linear system with harmonic + constant forcing and stops on one coordinate.

This is what a structure hands the engine at one speed (:meth:`Structure.at
<tunedimpact.structures.Structure.at>`, :meth:`LinearSystem.from_parameters` for the paper's
blade, :meth:`LinearSystem.impact_oscillator` for the classic 1-DOF oscillator): plain arrays,
validated once. It lives with the structures, so that they depend on nothing above them; the
engine (:mod:`tunedimpact.engine.flight`) compiles it into its flight records.
"""

from __future__ import annotations

import dataclasses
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

__all__ = ["LinearSystem"]


@dataclasses.dataclass(frozen=True)
class LinearSystem:
    """A linear system with harmonic + constant forcing and stops on one coordinate.

    M z'' + C z' + K z = F cos(ωτ + φ) + F₀, with ``lower ≤ z[stop] ≤ upper`` and the impact
    law z'⁺ = z'⁻ − (1 + e) z'⁻[stop] u (u[stop] = 1).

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
        if not (0 <= int(self.stop) < n):
            raise ParameterError("stop", self.stop, f"an index in [0, {n - 1}]")
        if not np.allclose(m, m.T) or np.any(np.linalg.eigvalsh(m) <= 0):
            raise ParameterError("mass", m.tolist(), "symmetric positive definite")
        om = float(self.omega)
        if not (math.isfinite(om) and om > 0):
            raise ParameterError("omega", self.omega, "finite and > 0")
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
        for k, v in arrays.items():
            set_(self, k, v)
        set_(self, "omega", om)
        set_(self, "phase", float(self.phase))
        set_(self, "stop", j)
        set_(self, "lower", lo)
        set_(self, "upper", hi)
        set_(self, "restitution", e)
        set_(self, "direction", u)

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

    def with_phase(self, phase: float) -> LinearSystem:
        """Copy with another forcing phase φ."""
        return dataclasses.replace(self, phase=phase)
