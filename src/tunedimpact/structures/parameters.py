"""Dimensionless parameters, system matrices and the impact law (paper Section 2).

The blade is a pendulum of length L and tip mass M on a hub of radius R spinning at Ω;
the absorber is a pendulum of length d and mass m pivoted at αL along the blade. With
z = (x, y) = (θ/ψ₀, ψ/ψ₀) and τ = ω₀ t the motion between impacts is

    M z'' + C z' + K(σ) z = (f cos(nστ), 0),        |y| < 1,

and at |y| = 1 the velocities jump by the impact law (Eq. 3):

    x'⁺ = x'⁻ + E y'⁻,      y'⁺ = −e y'⁻.

Everything in this module is closed form and cheap; the heavier analyses live downstream
(`linear`, `flight`, `simulate`, `orbits`, `studies`).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from fractions import Fraction
from typing import Any, Literal

import numpy as np

__all__ = [
    "IMPACT_LAWS",
    "PARAMETER_FIELDS",
    "ParameterError",
    "Parameters",
    "mass_matrix",
    "stiffness_matrix",
    "damping_matrix",
    "modes",
    "mass_normalised_modes",
    "modal_damping_matrix",
    "impact_coefficient",
    "impact_direction",
    "apply_impact",
    "energy",
]

IMPACT_LAWS = ("paper", "pivot")

# Numerical range of the unbounded parameters (and of σ): far beyond any physical design,
# but small enough that γ, M, K and the particular solutions stay finite in float64.
_SMALL = 1e-12
_BIG = 1e6
#: Largest μ(α+γ)², about the condition of the mass matrix M (some 6 significant digits left).
_MAX_MASS_CONDITION = 1e10

#: The flat names of the parameters as they appear in design files, study specs, CLI options
#: and netCDF attributes: the fields of :class:`Parameters`, with ``gamma`` as an
#: alternative to ``tuning`` and ``zeta1``/``zeta2`` for the two damping ratios.
PARAMETER_FIELDS = (
    "mass_ratio",
    "alpha",
    "delta",
    "tuning",
    "gamma",
    "order",
    "restitution",
    "force",
    "zeta1",
    "zeta2",
    "impact_law",
)


class ParameterError(ValueError):
    """A parameter is out of its physical range, not finite, or of the wrong type.

    The message always names the field, the value given and the allowed range, e.g.
    ``restitution = 1.5 is out of range: must be in [0, 1]``.
    """

    def __init__(self, field: str, value: Any, allowed: str, *, problem: str = "is out of range"):
        if isinstance(value, np.generic):
            value = value.item()  # show 2.0, not np.float64(2.0)
        self.field = field
        self.value = value
        self.allowed = allowed
        super().__init__(f"{field} = {value!r} {problem}: must be {allowed}")


def _real(field: str, value: Any, allowed: str, *, fractions: bool = False) -> float:
    """Coerce to a finite float or raise a ParameterError naming the field.

    Only real numbers are accepted (bool and strings are refused), except that with
    ``fractions=True`` a :class:`~fractions.Fraction` or a string such as ``"3/2"`` is read
    as a simple fraction (the engine order n).
    """
    if fractions and isinstance(value, str | Fraction):
        try:
            value = float(Fraction(value))
        except (ValueError, ZeroDivisionError, OverflowError):
            raise ParameterError(field, value, f"a number or a fraction such as 3/2, {allowed}",
                                 problem="is not a number") from None
    if isinstance(value, bool) or not isinstance(value, numbers.Real | np.floating | np.integer):
        raise ParameterError(field, value, f"a real number, {allowed}", problem="has the wrong type")
    try:
        v = float(value)
    except OverflowError:
        v = math.inf
    if not math.isfinite(v):
        raise ParameterError(field, value, f"finite, {allowed}", problem="is not finite")
    return v


def check_range(
    field: str,
    value: Any,
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
    fractions: bool = False,
) -> float:
    """Validate a scalar against an interval; return it as float.

    Parameters
    ----------
    field : str
        Name used in the error message.
    value : real
        The value to check (NaN, inf, bool and non-numbers are refused).
    lo, hi : float or None
        Interval bounds (None: unbounded on that side).
    lo_open, hi_open : bool
        Whether the bound itself is excluded.
    fractions : bool
        Also accept a fraction given as a string or :class:`~fractions.Fraction` ("3/2").

    Returns
    -------
    float

    Raises
    ------
    ParameterError
        With the field, the value and the interval in the message.
    """
    left = "(" if (lo is None or lo_open) else "["
    right = ")" if (hi is None or hi_open) else "]"
    lo_s = "-inf" if lo is None else f"{lo:g}"
    hi_s = "inf" if hi is None else f"{hi:g}"
    allowed = f"in {left}{lo_s}, {hi_s}{right}"
    v = _real(field, value, allowed, fractions=fractions)
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise ParameterError(field, value, allowed)
    if hi is not None and (v > hi or (hi_open and v == hi)):
        raise ParameterError(field, value, allowed)
    return v


def check_damping_ratios(damping: Any, n: int) -> tuple[float, ...]:
    """Modal damping ratios for n modes: one ratio for all, or one per mode.

    Parameters
    ----------
    damping : float or sequence of float
        ζ in [0, 1), one value or ``n`` values (ascending frequency).
    n : int
        Number of modes, ≥ 1.

    Returns
    -------
    tuple of float
        The n ratios.

    Raises
    ------
    ParameterError
        On a wrong count (field ``damping``) or a ratio out of [0, 1) (``damping[k]``).
    """
    if isinstance(damping, str) or not hasattr(damping, "__len__"):
        damping = (damping,) * n
    if len(damping) != n:
        raise ParameterError("damping", damping,
                             f"one ratio, or {n} ratios (one per mode, ascending frequency)")
    return tuple(check_range(f"damping[{k}]", v, 0.0, 1.0, hi_open=True)
                 for k, v in enumerate(damping))


def check_sigma(sigma: Any, *, positive: bool = False, name: str = "sigma") -> np.ndarray:
    """Validate rotor speeds σ = Ω/ω₀ (array-like): finite, ≥ 0 (or > 0), not empty.

    Parameters
    ----------
    sigma : float or array_like
        Dimensionless rotor speed(s).
    positive : bool
        Refuse σ = 0 too (the simulator needs a forcing period 2π/(nσ)).
    name : str
        Name used in error messages.

    Returns
    -------
    numpy.ndarray
        ``float64`` array of the same shape.
    """
    try:
        arr = np.asarray(sigma, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(name, sigma, "a real number or an array of real numbers") from None
    if arr.size == 0:
        raise ParameterError(name, sigma, "a non-empty grid of speeds")
    bad = ~np.isfinite(arr) | ((arr <= 0) if positive else (arr < 0)) | (arr > _BIG)
    if bad.any():
        first = arr[bad].flat[0]
        raise ParameterError(name, float(first),
                             f"in (0, {_BIG:g}]" if positive else f"in [0, {_BIG:g}]")
    return arr


def check_speed_interval(sigma_min: Any, sigma_max: Any) -> tuple[float, float]:
    """Validate a search interval (σ_min, σ_max] of rotor speeds.

    Parameters
    ----------
    sigma_min : float
        Lower end, σ_min ≥ 0 (excluded from the interval).
    sigma_max : float
        Upper end, σ_min < σ_max ≤ inf (included).

    Returns
    -------
    (float, float)
        ``(σ_min, σ_max)`` as floats.
    """
    lo = check_range("sigma_min", sigma_min, 0.0)
    hi = math.inf if sigma_max == math.inf else check_range("sigma_max", sigma_max, 0.0)
    if hi <= lo:
        raise ParameterError("sigma_max", sigma_max, f"> sigma_min = {lo:g}")
    return lo, hi


@dataclasses.dataclass(frozen=True)
class Parameters:
    """Dimensionless parameters of the blade–absorber model (paper Section 2).

    Parameters
    ----------
    mass_ratio : float
        μ = m/M, absorber mass over effective blade mass; μ = 0 (the bare blade, linear
        analysis only) or 1e-12 ≤ μ ≤ 1e6.
    alpha : float
        α, absorber pivot position along the blade as a fraction of L; 0 < α < 1.
    delta : float
        δ = R/L, hub radius over blade length; 0 ≤ δ ≤ 1e6.
    tuning : float
        ñ = √((α+δ)/γ), the absorber's tuning order (Eq. 8); 1e-12 ≤ ñ ≤ 1e6. The path length
        ratio γ = d/L follows from Eq. (9): γ = (α+δ)/ñ². Use :meth:`from_gamma` to give γ.
        With μ > 0, also μ(α+γ)² ≤ 1e10 (beyond, the mass matrix is singular to working
        precision).
    order : float, int, Fraction or str
        n, the engine order of the excitation (integer or a simple fraction such as
        ``"3/2"``); 1e-12 ≤ n ≤ 1e6.
    restitution : float
        e, the coefficient of restitution at the stops; 0 ≤ e ≤ 1.
    force : float
        f = F L/(K_t ψ₀), dimensionless force amplitude; 0 ≤ f ≤ 1e6.
    damping : float or (float, float)
        Modal damping ratios (ζ₁, ζ₂) of the in-phase (lower) and out-of-phase (upper) modes,
        each in [0, 1). A scalar sets both. See :func:`damping_matrix` for the definition.
    impact_law : {"paper", "pivot"}
        ``"paper"``: E of Eq. (4) (default, reproduces the paper). ``"pivot"``:
        E = (1+e) M₁₂/M₁₁, which conserves the momentum conjugate to x and hence kinetic
        energy at e = 1. See :func:`impact_coefficient`.

    Examples
    --------
    >>> p = Parameters(mass_ratio=0.024, alpha=0.84, delta=0.67, tuning=3.007)
    >>> round(p.gamma, 5)
    0.167
    >>> p.replace(restitution=0.5).restitution
    0.5
    """

    mass_ratio: float = 0.024
    alpha: float = 0.84
    delta: float = 0.67
    tuning: float = 3.007
    order: float = 3.0
    restitution: float = 0.8
    force: float = 0.005
    damping: tuple[float, float] = (0.0, 0.0)
    impact_law: Literal["paper", "pivot"] = "paper"

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        mu = check_range("mass_ratio", self.mass_ratio, 0.0, _BIG)
        if 0.0 < mu < _SMALL:  # below this M is singular to working precision
            raise ParameterError("mass_ratio", mu, f"0 or in [{_SMALL:g}, {_BIG:g}]")
        set_(self, "mass_ratio", mu)
        set_(self, "alpha", check_range("alpha", self.alpha, 0.0, 1.0, lo_open=True, hi_open=True))
        set_(self, "delta", check_range("delta", self.delta, 0.0, _BIG))
        set_(self, "tuning", check_range("tuning", self.tuning, _SMALL, _BIG))
        set_(self, "order", check_range("order", self.order, _SMALL, _BIG, fractions=True))
        set_(self, "restitution", check_range("restitution", self.restitution, 0.0, 1.0))
        set_(self, "force", check_range("force", self.force, 0.0, _BIG))
        d = self.damping
        if isinstance(d, str) or not hasattr(d, "__len__"):
            d = (d, d)
        if len(d) != 2:
            raise ParameterError("damping", self.damping, "a ratio or a pair (zeta1, zeta2)")
        z = tuple(
            check_range(f"damping[{i}]", di, 0.0, 1.0, hi_open=True) for i, di in enumerate(d)
        )
        set_(self, "damping", z)
        if self.impact_law not in IMPACT_LAWS:
            raise ParameterError("impact_law", self.impact_law, f"one of {IMPACT_LAWS}")
        # Extreme but in-range values can still overflow the derived quantities (γ, M, K);
        # refuse them here rather than let a later computation fail obscurely.
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            try:
                derived = (self.gamma, float(self.order) ** 2, self.delta * self.order**2,
                           self.mass_ratio * (self.alpha + self.gamma) ** 2 * (1 + self.delta))
            except (OverflowError, ZeroDivisionError):
                derived = (math.inf,)
        if not all(math.isfinite(v) for v in derived) or self.gamma <= 0.0:
            worst = max(("tuning", self.tuning), ("delta", self.delta), ("order", self.order),
                        ("mass_ratio", self.mass_ratio), key=lambda kv: abs(math.log10(
                            max(abs(kv[1]), 1e-300))))
            raise ParameterError(worst[0], worst[1],
                                 "of a size that keeps γ, M and K finite (|log10| < ~150)")
        # M's relative determinant is 1/(1 + μ(α+γ)²): beyond this it is singular to working
        # precision (a huge γ, i.e. a tiny ñ) and every modal computation fails.
        if self.mass_ratio * (self.alpha + self.gamma) ** 2 > _MAX_MASS_CONDITION:
            raise ParameterError(
                "tuning", self.tuning,
                f"large enough that μ(α+γ)² ≤ {_MAX_MASS_CONDITION:g} (here γ = {self.gamma:.3g}"
                f", μ = {self.mass_ratio:g}): otherwise the mass matrix is singular to working "
                "precision",
            )

    # -- derived quantities -------------------------------------------------------------
    @property
    def gamma(self) -> float:
        """γ = d/L = (α + δ)/ñ² (Eq. 9)."""
        return (self.alpha + self.delta) / self.tuning**2

    @property
    def omega_ratio(self) -> float:
        """Alias of :attr:`order`, the excitation frequency per unit speed (nσ = ω)."""
        return self.order

    @classmethod
    def from_gamma(cls, gamma: float, **kwargs: Any) -> Parameters:
        """Build from the path-length ratio γ = d/L instead of the tuning order.

        Parameters
        ----------
        gamma : float
            γ > 0.
        **kwargs
            Any other field of :class:`Parameters` (``tuning`` excluded).

        Examples
        --------
        >>> round(Parameters.from_gamma(0.16, alpha=0.84, delta=0.67).tuning, 3)
        3.072
        """
        if "tuning" in kwargs:
            raise TypeError("give either gamma or tuning, not both")
        g = check_range("gamma", gamma, 0.0, lo_open=True)
        alpha = kwargs.get("alpha", cls.alpha)
        delta = kwargs.get("delta", cls.delta)
        a = check_range("alpha", alpha, 0.0, 1.0, lo_open=True, hi_open=True)
        dl = check_range("delta", delta, 0.0)
        return cls(tuning=math.sqrt((a + dl) / g), **kwargs)

    def replace(self, **changes: Any) -> Parameters:
        """Return a copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_attrs(self, **extra: float | str) -> dict[str, float | str]:
        """Flat, netCDF-safe attributes (str and float only) describing these parameters.

        Parameters
        ----------
        **extra
            More attributes to include (e.g. ``title``, ``sigma``).

        Returns
        -------
        dict
        """
        return {
            "mass_ratio": self.mass_ratio,
            "alpha": self.alpha,
            "delta": self.delta,
            "tuning": self.tuning,
            "gamma": self.gamma,
            "order": self.order,
            "restitution": self.restitution,
            "force": self.force,
            "zeta1": self.damping[0],
            "zeta2": self.damping[1],
            "impact_law": self.impact_law,
        } | extra

    def require_impacting(self) -> Parameters:
        """Return self, or raise if μ = 0 (no absorber: nothing can impact).

        Returns
        -------
        Parameters
        """
        if self.mass_ratio <= 0.0:
            raise ParameterError("mass_ratio", self.mass_ratio, "> 0 for impact dynamics")
        return self

    @classmethod
    def from_attrs(cls, attrs: dict[str, Any]) -> Parameters:
        """Inverse of :meth:`to_attrs` (extra keys are ignored)."""
        return cls(
            mass_ratio=float(attrs["mass_ratio"]),
            alpha=float(attrs["alpha"]),
            delta=float(attrs["delta"]),
            tuning=float(attrs["tuning"]),
            order=float(attrs["order"]),
            restitution=float(attrs["restitution"]),
            force=float(attrs["force"]),
            damping=(float(attrs["zeta1"]), float(attrs["zeta2"])),
            impact_law=str(attrs["impact_law"]),
        )


# -- matrices ---------------------------------------------------------------------------
def mass_matrix(p: Parameters) -> np.ndarray:
    """Dimensionless mass matrix M (Section 2.1), shape (2, 2).

    M₁₁ = 1 + μ(α+γ)², M₁₂ = μγ(α+γ), M₂₂ = μγ².

    Parameters
    ----------
    p : Parameters

    Returns
    -------
    ndarray, shape (2, 2)
    """
    mu, a, g = p.mass_ratio, p.alpha, p.gamma
    return np.array([[1.0 + mu * (a + g) ** 2, mu * g * (a + g)], [mu * g * (a + g), mu * g**2]])


def stiffness_matrix(p: Parameters, sigma: Any) -> np.ndarray:
    """Dimensionless stiffness matrix K(σ) (Section 2.1), shape ``sigma.shape + (2, 2)``.

    K₁₁ = 1 + δσ²(1 + μ(α+γ)), K₁₂ = δμγσ², K₂₂ = μγσ²(α+δ).

    Parameters
    ----------
    p : Parameters
    sigma : float or array_like
        σ = Ω/ω₀ ≥ 0.
    """
    s2 = check_sigma(sigma) ** 2
    mu, a, g, d = p.mass_ratio, p.alpha, p.gamma, p.delta
    k = np.empty(s2.shape + (2, 2))
    k[..., 0, 0] = 1.0 + d * s2 * (1.0 + mu * (a + g))
    k[..., 0, 1] = k[..., 1, 0] = d * mu * g * s2
    k[..., 1, 1] = mu * g * s2 * (a + d)
    return k


def modes(p: Parameters, sigma: Any) -> tuple[np.ndarray, np.ndarray]:
    """Natural frequencies and mass-normalised mode shapes of the free (non-impacting) system.

    Parameters
    ----------
    p : Parameters
        Needs μ > 0 (with μ = 0 the mass matrix is singular; use :mod:`tunedimpact.analysis.linear`).
    sigma : float or array_like
        σ ≥ 0.

    Returns
    -------
    omega : ndarray, shape ``sigma.shape + (2,)``
        ω₁ ≤ ω₂.
    phi : ndarray, shape ``sigma.shape + (2, 2)``
        Columns are modes with Φᵀ M Φ = I and Φᵀ K Φ = diag(ω²); the sign is fixed so
        that the y-component (row 1) of each mode is positive.
    """
    if p.mass_ratio <= 0.0:
        raise ParameterError("mass_ratio", p.mass_ratio, "> 0 for the coupled modes")
    return mass_normalised_modes(mass_matrix(p), stiffness_matrix(p, sigma), sign_row=1)


def mass_normalised_modes(mass: Any, stiffness: Any, *, sign_row: int = 0
                          ) -> tuple[np.ndarray, np.ndarray]:
    """Natural frequencies and mass-normalised modes of any pencil (K, M), batched over K.

    The generalised symmetric eigenproblem K φ = ω² M φ is reduced with the Cholesky factor
    L of M (computed once, M does not depend on σ) to the standard one L⁻¹KL⁻ᵀ u = ω² u.
    This is the computation behind :func:`modes` and :func:`damping_matrix`, and the one the
    rotating structures of :mod:`tunedimpact.structures` use for any number of DOF.

    Parameters
    ----------
    mass : array_like, shape (N, N)
        M, symmetric positive definite.
    stiffness : array_like, shape (..., N, N)
        K, symmetric (a stack over σ, say); negative eigenvalues are clipped to ω = 0.
    sign_row : int
        Row (coordinate) made non-negative in every mode, in [0, N).

    Returns
    -------
    omega : ndarray, shape (..., N)
        Ascending frequencies ω ≥ 0.
    phi : ndarray, shape (..., N, N)
        Columns are modes with Φᵀ M Φ = I and Φᵀ K Φ = diag(ω²).
    """
    m = np.asarray(mass, dtype=float)
    k = np.asarray(stiffness, dtype=float)
    lc = np.linalg.cholesky(m)
    li = np.linalg.inv(lc)
    a = li @ k @ li.T
    w2, u = np.linalg.eigh(a)
    phi = li.T @ u
    sign = np.where(phi[..., sign_row:sign_row + 1, :] < 0, -1.0, 1.0)
    phi = phi * sign
    return np.sqrt(np.clip(w2, 0.0, None)), phi


def modal_damping_matrix(mass: Any, omega: Any, phi: Any, ratios: Any) -> np.ndarray:
    """C = M Φ diag(2ζᵢωᵢ) Φᵀ M from mass-normalised modes: mode i decays with ratio ζᵢ.

    Parameters
    ----------
    mass : array_like, shape (N, N)
        M.
    omega, phi : ndarray, shapes (..., N) and (..., N, N)
        As returned by :func:`mass_normalised_modes`.
    ratios : array_like, shape (N,)
        ζᵢ in [0, 1), for the modes in ascending order of frequency.

    Returns
    -------
    ndarray, shape (..., N, N)
    """
    m = np.asarray(mass, dtype=float)
    diag = 2.0 * np.asarray(ratios, dtype=float) * omega  # (..., N)
    mphi = m @ phi
    return (mphi * diag[..., None, :]) @ np.swapaxes(mphi, -1, -2)


def damping_matrix(p: Parameters, sigma: Any) -> np.ndarray:
    """Modal (proportional) damping matrix C(σ), shape ``sigma.shape + (2, 2)``.

    C = M Φ diag(2ζᵢωᵢ) Φᵀ M with the mass-normalised modes Φ of :func:`modes`, so that
    each free mode i decays with ratio ζᵢ exactly (ζ₁ for the lower frequency). This is the
    standard reading of the paper's "simple modal damping".

    Parameters
    ----------
    p : Parameters
        Uses ``p.damping`` = (ζ₁, ζ₂); needs μ > 0 unless both ratios are zero.
    sigma : float or array_like
        σ ≥ 0.

    Returns
    -------
    ndarray, shape ``sigma.shape + (2, 2)``
    """
    sig = check_sigma(sigma)
    if p.damping == (0.0, 0.0):
        return np.zeros(sig.shape + (2, 2))
    w, phi = modes(p, sig)
    return modal_damping_matrix(mass_matrix(p), w, phi, p.damping)


# -- impacts ----------------------------------------------------------------------------
def impact_coefficient(p: Parameters) -> float:
    """E of the impact law x'⁺ = x'⁻ + E y'⁻ (Eq. 3).

    ``"paper"`` (Eq. 4)::

        E = γμ(1+e)(α+δ+γ) / (1 + δ + μ(α+γ)(α+γ+δ))

    ``"pivot"``: conservation of the momentum conjugate to x, p_x = M₁₁x' + M₁₂y'::

        E = (1+e) M₁₂/M₁₁ = (1+e) μγ(α+γ) / (1 + μ(α+γ)²)

    which makes the kinetic energy ½ z'ᵀMz' exactly conserved for e = 1. At the paper's
    values (μ = 0.024, α = 0.84, δ = 0.67, ñ = 3.007, e = 0.8) the two differ by 0.3 %.

    Parameters
    ----------
    p : Parameters

    Returns
    -------
    float
        E (dimensionless, ≥ 0).
    """
    mu, a, d, g, e = p.mass_ratio, p.alpha, p.delta, p.gamma, p.restitution
    if p.impact_law == "paper":
        return g * mu * (1.0 + e) * (a + d + g) / (1.0 + d + mu * (a + g) * (a + g + d))
    m = mass_matrix(p)
    return (1.0 + e) * m[0, 1] / m[0, 0]


def impact_direction(p: Parameters) -> np.ndarray:
    """Vector u with z'⁺ = z'⁻ − (1+e) y'⁻ u (u_y = 1), the form the engine uses.

    For the paper's law u = (−E/(1+e), 1); for the pivot law u = (−M₁₂/M₁₁, 1).
    Independent of e (E is proportional to 1+e), which matters for e = 0.

    Parameters
    ----------
    p : Parameters

    Returns
    -------
    ndarray, shape (2,)
    """
    mu, a, d, g = p.mass_ratio, p.alpha, p.delta, p.gamma
    if p.impact_law == "paper":
        ex = g * mu * (a + d + g) / (1.0 + d + mu * (a + g) * (a + g + d))
    else:
        m = mass_matrix(p)
        ex = m[0, 1] / m[0, 0]
    return np.array([-ex, 1.0])


def apply_impact(p: Parameters, velocity: Any) -> np.ndarray:
    """Velocities just after an impact from those just before (Eq. 3).

    Parameters
    ----------
    p : Parameters
    velocity : array_like, shape (..., 2)
        (x'⁻, y'⁻).

    Returns
    -------
    ndarray, shape (..., 2)
        (x'⁻ + E y'⁻, −e y'⁻).
    """
    v = np.asarray(velocity, dtype=float)
    out = np.empty_like(v)
    out[..., 0] = v[..., 0] + impact_coefficient(p) * v[..., 1]
    out[..., 1] = -p.restitution * v[..., 1]
    return out


def energy(p: Parameters, sigma: Any, state: Any) -> np.ndarray:
    """Mechanical energy ½ z'ᵀMz' + ½ zᵀK(σ)z of states (x, y, x', y').

    Parameters
    ----------
    p : Parameters
    sigma : float
        σ ≥ 0 (the stiffness includes the centrifugal terms).
    state : array_like, shape (..., 4)

    Returns
    -------
    ndarray, shape (...)
    """
    s = np.asarray(state, dtype=float)
    m = mass_matrix(p)
    k = stiffness_matrix(p, sigma)
    z, v = s[..., :2], s[..., 2:]
    return 0.5 * np.einsum("...i,ij,...j->...", v, m, v) + 0.5 * np.einsum(
        "...i,...ij,...j->...", z, k, z
    )
