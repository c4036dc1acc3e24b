"""Linear (non-impacting) analysis of the blade–absorber system (paper Sections 2.1 and 3).

Everything here is closed form and vectorised over arrays of the dimensionless rotor speed
σ = Ω/ω₀; there are no Python loops over σ.

Two facts carry the whole module.

1. Dividing the absorber row of ``K − λM`` by μ gives matrices K̃, M̃ that stay regular at
   μ = 0, with ``det(K − λM) = μ det(K̃ − λM̃)`` and ``det M̃ = γ²``. The natural frequencies
   are therefore the roots of the quadratic ``γ²λ² + b λ + c`` in λ = ω², which is valid for
   μ = 0 too (it then gives ω₁₁ and ω₂₂ exactly).
2. At the excitation frequency λ = (nσ)² the determinant factors as

       det(K̃ − (nσ)²M̃) = γ s D(s),    s = σ²,    D(s) = A + B s,

   with A = α + δ − n²γ = (α+δ)(ñ² − n²)/ñ², P = n²(α+γ) − δ and
   B = (δ(1 + μ(α+γ)) − n²M₁₁) A − μγP². D is the paper's −Γ (Eq. 11), so X = fA/D,
   Y = fP/D, and there is at most one resonance, at s* = −A/B (when positive): the paper's
   "at most a single resonance" is an algebraic fact of the model.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
import xarray as xr

from .._labels import cf_variable
from ..structures.parameters import (
    ParameterError,
    Parameters,
    check_range,
    check_sigma,
    check_speed_interval,
    damping_matrix,
    mass_matrix,
)

__all__ = [
    "campbell",
    "complex_amplitudes",
    "critical_force",
    "frequency_curves",
    "linear_response",
    "locked_frequencies",
    "locked_resonance_speeds",
    "locked_response",
    "modal_ratios",
    "natural_frequencies",
    "no_resonance_band",
    "perfect_tuning_amplitude",
    "resonance_speeds",
    "resonance_vs_tuning",
    "response_denominator",
    "steady_state",
]


# -- helpers -----------------------------------------------------------------------------
def _order(p: Parameters, order: Any) -> float:
    if order is None:
        return p.order
    return check_range("order", order, 0.0, lo_open=True)


def _tilde(p: Parameters, s: np.ndarray):
    """Entries of K − λM with the absorber row divided by μ (regular at μ = 0).

    Returns the stiffness row entries (k11, k12, kt21, kt22) and mass entries
    (m11, m12, mt21, mt22), each broadcast with ``s = σ²``.
    """
    mu, a, d, g = p.mass_ratio, p.alpha, p.delta, p.gamma
    k11 = 1.0 + d * s * (1.0 + mu * (a + g))
    k12 = d * mu * g * s
    kt21 = d * g * s
    kt22 = g * s * (a + d)
    m11 = 1.0 + mu * (a + g) ** 2
    m12 = mu * g * (a + g)
    mt21 = g * (a + g)
    mt22 = g * g
    return k11, k12, kt21, kt22, m11, m12, mt21, mt22


def _eigenvalues(p: Parameters, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """λ₁ ≤ λ₂ (λ = ω²) of the pencil (K, M) for s = σ², valid for μ ≥ 0."""
    k11, k12, kt21, kt22, m11, m12, mt21, mt22 = _tilde(p, s)
    a2 = mt22 * m11 - m12 * mt21  # = γ², independent of μ
    a1 = -(k11 * mt22 + kt22 * m11 - k12 * mt21 - m12 * kt21)
    a0 = k11 * kt22 - k12 * kt21
    # Discriminant written as a square plus a term proportional to μ: at μ = 0 it is an exact
    # square, so the crossing of ω₁₁ and ω₂₂ is resolved to rounding instead of √eps.
    disc = (k11 * mt22 - kt22 * m11) ** 2 + 4.0 * p.mass_ratio * (kt21 * m11 - k11 * mt21) * (
        kt21 * mt22 - kt22 * mt21
    )
    root = np.sqrt(np.clip(disc, 0.0, None))
    # Citardauq form: no cancellation between −a1 and √disc for the small root.
    q = -0.5 * (a1 - np.where(a1 <= 0.0, 1.0, -1.0) * root)
    with np.errstate(divide="ignore", invalid="ignore"):
        lam_big = q / a2
        lam_small = np.where(q != 0.0, a0 / q, 0.0)
    lo = np.minimum(lam_small, lam_big)
    hi = np.maximum(lam_small, lam_big)
    return np.clip(lo, 0.0, None), np.clip(hi, 0.0, None)


def _ratio(p: Parameters, s: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """x/y of the mode with eigenvalue λ, from the better-conditioned row of K − λM."""
    k11, k12, kt21, kt22, m11, m12, mt21, mt22 = _tilde(p, s)
    r1a, r1b = k11 - lam * m11, k12 - lam * m12
    r2a, r2b = kt21 - lam * mt21, kt22 - lam * mt22
    # Each row gives (x, y) ∝ (row_b, −row_a); the row with the larger norm (relative to the
    # size of its terms) is the one least affected by rounding in λ.
    sc1 = np.abs(k11) + np.abs(k12) + lam * (m11 + m12)
    sc2 = np.abs(kt21) + np.abs(kt22) + lam * (mt21 + mt22)
    with np.errstate(divide="ignore", invalid="ignore"):
        n1 = np.where(sc1 > 0, (np.abs(r1a) + np.abs(r1b)) / sc1, 0.0)
        n2 = np.where(sc2 > 0, (np.abs(r2a) + np.abs(r2b)) / sc2, 0.0)
    use1 = n1 >= n2
    num = np.where(use1, r1b, r2b)
    den = np.where(use1, r1a, r2a)
    with np.errstate(divide="ignore", invalid="ignore"):
        return -num / den


def _coefficients(p: Parameters, n: float) -> tuple[float, float, float]:
    """A, B, P of D(s) = A + B s and Y = f P / D for excitation order n."""
    mu, a, d, g, nt = p.mass_ratio, p.alpha, p.delta, p.gamma, p.tuning
    # A written with (ñ − n) as a factor: exact zero at perfect tuning, no cancellation near it.
    big_a = (a + d) * (nt - n) * (nt + n) / nt**2
    big_p = n * n * (a + g) - d
    m11 = 1.0 + mu * (a + g) ** 2
    big_b = (d * (1.0 + mu * (a + g)) - n * n * m11) * big_a - mu * g * big_p**2
    return big_a, big_b, big_p


# -- natural frequencies and modes -------------------------------------------------------
def natural_frequencies(p: Parameters, sigma: Any) -> tuple[np.ndarray, np.ndarray]:
    """Natural frequencies ω₁ ≤ ω₂ of the free, undamped, non-impacting system.

    Parameters
    ----------
    p : Parameters
        μ = 0 is allowed: the frequencies are then ω₁₁ = √(1 + δσ²) and ω₂₂ = ñσ, sorted.
    sigma : float or array_like
        Rotor speed σ = Ω/ω₀ ≥ 0 (dimensionless).

    Returns
    -------
    omega1, omega2 : ndarray
        Dimensionless frequencies ω/ω₀, same shape as ``sigma``; ω₁ is the in-phase (lower)
        mode, ω₂ the out-of-phase (upper) mode.

    Examples
    --------
    >>> w1, w2 = natural_frequencies(Parameters(mass_ratio=0.0, delta=0.67), 0.5)
    >>> bool(abs(w1 - math.sqrt(1 + 0.67 * 0.25)) < 1e-15), round(float(w2), 4)
    (True, 1.5035)
    """
    s = check_sigma(sigma) ** 2
    lo, hi = _eigenvalues(p, s)
    return np.sqrt(lo), np.sqrt(hi)


def locked_frequencies(p: Parameters, sigma: Any) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies of the two locked subsystems (Sections 3.1 and 3.2).

    Parameters
    ----------
    p : Parameters
    sigma : float or array_like
        σ ≥ 0.

    Returns
    -------
    omega11 : ndarray
        ω₁₁ = √(K₁₁/M₁₁), the blade with the absorber locked at y = 0 (Eq. 5).
    omega22 : ndarray
        ω₂₂ = ñσ, the absorber with the blade locked at x = 0 (Eq. 7).
    """
    sig = check_sigma(sigma)
    k11, *_rest = _tilde(p, sig**2)
    m11 = mass_matrix(p)[0, 0]
    return np.sqrt(k11 / m11), p.tuning * sig


def modal_ratios(p: Parameters, sigma: Any) -> tuple[np.ndarray, np.ndarray]:
    """Modal amplitude ratios rᵢ = (x/y)ᵢ = (θ/ψ)ᵢ of the two modes (paper Fig. 3).

    Parameters
    ----------
    p : Parameters
        μ ≥ 0.
    sigma : float or array_like
        σ ≥ 0.

    Returns
    -------
    r1, r2 : ndarray
        Ratios for the in-phase (ω₁) and out-of-phase (ω₂) modes; ±inf where a mode has no
        absorber motion relative to the blade (y = 0). At σ = 0 the rigid-body absorber mode
        has r₁ = 0 and the other r₂ = −γ/(α+γ).
    """
    s = check_sigma(sigma) ** 2
    lo, hi = _eigenvalues(p, s)
    return _ratio(p, s, lo), _ratio(p, s, hi)


def frequency_curves(p: Parameters, sigma: Any) -> xr.Dataset:
    """ω₁, ω₂, ω₁₁, ω₂₂ and the modal ratios over σ (data of the paper's Figs. 2 and 3).

    Parameters
    ----------
    p : Parameters
    sigma : array_like
        σ ≥ 0, one-dimensional.

    Returns
    -------
    xarray.Dataset
        Variables ``omega1``, ``omega2``, ``omega11``, ``omega22``, ``r1``, ``r2`` and the
        reference ratios ``r11`` (the μ → 0 limit of the mode that follows ω₁₁, i.e. the
        absorber driven by the blade) and ``r22`` (= 0, blade at rest), on dimension
        ``sigma``; ``attrs`` hold the parameters.
    """
    sig = np.atleast_1d(check_sigma(sigma))
    w1, w2 = natural_frequencies(p, sig)
    w11, w22 = locked_frequencies(p, sig)
    r1, r2 = modal_ratios(p, sig)
    r11 = _ratio(p.replace(mass_ratio=0.0), sig**2, w11**2)
    dims = ("sigma",)
    return xr.Dataset(
        {
            "omega1": cf_variable(w1, dims, "in-phase natural frequency ω₁"),
            "omega2": cf_variable(w2, dims, "out-of-phase natural frequency ω₂"),
            "omega11": cf_variable(w11, dims, "blade frequency, absorber locked ω₁₁"),
            "omega22": cf_variable(w22, dims, "absorber frequency, blade locked ω₂₂"),
            "r1": cf_variable(r1, dims, "modal ratio (x/y)₁ of the in-phase mode"),
            "r2": cf_variable(r2, dims, "modal ratio (x/y)₂ of the out-of-phase mode"),
            "r11": cf_variable(r11, dims, "modal ratio x/y of the ω₁₁ mode as μ → 0"),
            "r22": cf_variable(np.zeros_like(sig), dims, "modal ratio x/y of the ω₂₂ mode (blade locked)"),
        },
        coords={"sigma": cf_variable(sig, dims, "rotor speed σ = Ω/ω₀")},
        attrs=p.to_attrs(title="Natural frequencies and modal ratios"),
    )


def campbell(p: Parameters, sigma: Any, orders: Any = (1, 2, 3, 4)) -> xr.Dataset:
    """Campbell-diagram data: natural frequencies and order lines nσ (paper Fig. 4).

    Parameters
    ----------
    p : Parameters
        With μ = 0 the system is the bare blade and only ``omega11`` is meaningful.
    sigma : array_like
        σ ≥ 0, one-dimensional.
    orders : sequence of float
        Engine orders n > 0 for the excitation lines.

    Returns
    -------
    xarray.Dataset
        ``omega1``, ``omega2``, ``omega11`` (dim ``sigma``), ``excitation`` = nσ (dims
        ``order``, ``sigma``), and ``resonance_sigma`` / ``resonance_omega`` (dim ``order``):
        the resonance speed of each order over σ > 0 (NaN where there is none; there is at
        most one per order, see the module notes).
    """
    sig = np.atleast_1d(check_sigma(sigma))
    ords = np.array([_order(p, o) for o in np.atleast_1d(orders)], dtype=float)
    w1, w2 = natural_frequencies(p, sig)
    w11, _ = locked_frequencies(p, sig)
    res = np.full(ords.shape, np.nan)
    for i, n in enumerate(ords):  # a handful of orders, not a loop over σ
        roots = resonance_speeds(p, order=n)
        if roots.size:
            res[i] = roots[0]
    return xr.Dataset(
        {
            "omega1": cf_variable(w1, ("sigma",), "in-phase natural frequency ω₁"),
            "omega2": cf_variable(w2, ("sigma",), "out-of-phase natural frequency ω₂"),
            "omega11": cf_variable(w11, ("sigma",), "blade frequency, absorber locked ω₁₁"),
            "excitation": cf_variable(ords[:, None] * sig[None, :], ("order", "sigma"), "order line nσ"),
            "resonance_sigma": cf_variable(res, ("order",), "resonance speed σ_r"),
            "resonance_omega": cf_variable(ords * res, ("order",), "resonance frequency ω_r = nσ_r"),
        },
        coords={
            "sigma": cf_variable(sig, ("sigma",), "rotor speed σ = Ω/ω₀"),
            "order": cf_variable(ords, ("order",), "engine order n"),
        },
        attrs=p.to_attrs(title="Campbell diagram"),
    )


# -- resonance ---------------------------------------------------------------------------
def response_denominator(p: Parameters, sigma: Any, *, order: Any = None) -> np.ndarray:
    """Γ(σ) of Eq. (11): X = −f(α+δ−γn²)/Γ, Y = f(δ−(α+γ)n²)/Γ.

    Computed as Γ = −D(σ²) = −det(K − (nσ)²M)/(μγσ²) from the factored determinant (module
    notes); it equals the paper's printed polynomial (checked in the tests).

    Parameters
    ----------
    p : Parameters
    sigma : float or array_like
        σ ≥ 0.
    order : float, optional
        Excitation order n (default ``p.order``).

    Returns
    -------
    ndarray
        Γ, dimensionless; zero exactly at a resonance.
    """
    n = _order(p, order)
    s = check_sigma(sigma) ** 2
    big_a, big_b, _ = _coefficients(p, n)
    return -(big_a + big_b * s)


def _det_tilde(p: Parameters, s: float, n: float) -> float:
    """det(K̃ − (nσ)²M̃) straight from the matrix entries (independent of the factoring)."""
    k11, k12, kt21, kt22, m11, m12, mt21, mt22 = _tilde(p, s)
    lam = n * n * s
    return (k11 - lam * m11) * (kt22 - lam * mt22) - (k12 - lam * m12) * (kt21 - lam * mt21)


def resonance_speeds(
    p: Parameters,
    sigma_min: float = 0.0,
    sigma_max: float = math.inf,
    *,
    order: Any = None,
) -> np.ndarray:
    """Every rotor speed σ in (σ_min, σ_max], σ > 0, where det(K − (nσ)²M) = 0.

    The determinant is γσ²·D(σ²) with D linear in σ² (module notes), so the roots are found
    exactly as roots of that polynomial and then polished by Newton's method on the
    determinant evaluated from the matrix entries; |error| ≲ 1e-15·σ.
    The root σ = 0 of the factor σ² is not a resonance (the response stays finite there
    unless ñ = n) and is never reported.

    Parameters
    ----------
    p : Parameters
        μ ≥ 0 (μ = 0 gives the bare blade's σ = 1/√(n² − δ)).
    sigma_min, sigma_max : float
        Search interval, 0 ≤ σ_min < σ_max ≤ inf.
    order : float, optional
        Excitation order n (default ``p.order``).

    Returns
    -------
    ndarray
        Sorted resonance speeds (empty when there is none; at most one).

    Examples
    --------
    >>> s = resonance_speeds(Parameters(mass_ratio=0.0, delta=0.67), order=3)
    >>> bool(abs(s[0] - 1 / math.sqrt(9 - 0.67)) < 1e-14)
    True
    """
    lo, hi = check_speed_interval(sigma_min, sigma_max)
    n = _order(p, order)
    big_a, big_b, _ = _coefficients(p, n)
    if p.mass_ratio == 0.0 and big_a == 0.0:
        # Bare blade with ñ = n: the massless absorber's line coincides with the order line
        # at every σ; only the blade's own resonance is physical.
        big_a, big_b = 1.0, p.delta - n * n
    roots = np.roots([big_b, big_a]) if big_b != 0.0 else np.array([])
    out = []
    for s in roots:
        if abs(s.imag) > 0 or s.real <= 0.0:
            continue
        s = float(s.real)
        for _ in range(4):
            f = _det_tilde(p, s, n)
            df = p.gamma * (big_a + 2.0 * big_b * s)  # d/ds of γ s (A + B s)
            if df == 0.0:
                break
            step = f / df
            s_new = s - step
            if not (s_new > 0.0) or abs(step) > 1e-6 * s:
                break  # the algebraic root is already exact; keep it
            s = s_new
            if abs(step) <= 4e-16 * s:
                break
        sig = math.sqrt(s)
        if lo < sig <= hi:
            out.append(sig)
    return np.array(sorted(out))


def locked_resonance_speeds(
    p: Parameters,
    sigma_min: float = 0.0,
    sigma_max: float = math.inf,
    *,
    order: Any = None,
) -> np.ndarray:
    """Speeds σ in (σ_min, σ_max] where the blade with the absorber *locked* (y = 0) meets
    the order line: ω₁₁(σ) = nσ (Section 3.1).

    This is the resonance the absorber is there to remove (the blade carrying the absorber
    mass as a rigid mass); the coupled system's resonances are :func:`resonance_speeds`.
    With K₁₁ = k₀ + k₁σ² linear in σ² (Eq. 5), n²σ²M₁₁ = K₁₁ gives the one root
    σ² = k₀/(n²M₁₁ − k₁) when that is positive.

    Parameters
    ----------
    p : Parameters
    sigma_min, sigma_max : float
        Search interval, 0 ≤ σ_min < σ_max ≤ inf.
    order : float, optional
        Excitation order n (default ``p.order``).

    Returns
    -------
    ndarray
        The resonance speed (empty when there is none in the interval; at most one).

    Examples
    --------
    >>> s = locked_resonance_speeds(Parameters(mass_ratio=0.0, delta=0.67), order=3)
    >>> bool(abs(s[0] - 1 / math.sqrt(9 - 0.67)) < 1e-14)
    True
    """
    lo, hi = check_speed_interval(sigma_min, sigma_max)
    n = _order(p, order)
    k0 = float(_tilde(p, np.array([0.0]))[0][0])
    k1 = float(_tilde(p, np.array([1.0]))[0][0]) - k0
    den = n * n * float(mass_matrix(p)[0, 0]) - k1
    if not den > 0.0:
        return np.array([])
    sig = math.sqrt(k0 / den)
    return np.array([sig]) if lo < sig <= hi else np.array([])


def resonance_vs_tuning(p: Parameters, tuning: Any, *, order: Any = None) -> xr.Dataset:
    """Resonance speed and frequency as functions of the tuning ñ (paper Fig. 5).

    Parameters
    ----------
    p : Parameters
        All parameters but ``tuning`` are held fixed (γ follows ñ by Eq. 9).
    tuning : array_like
        Tuning orders ñ > 0, one-dimensional.
    order : float, optional
        Excitation order n (default ``p.order``).

    Returns
    -------
    xarray.Dataset
        On dimension ``tuning``: ``sigma_r`` (resonance speed, NaN where none), ``omega_r``
        = nσ_r, and ``branch`` (1 when the in-phase mode ω₁ is resonant, 2 for the
        out-of-phase mode ω₂, 0 when there is no resonance).
    """
    nt = np.atleast_1d(np.asarray(tuning, dtype=float))
    if nt.ndim != 1 or nt.size == 0 or not np.all(np.isfinite(nt)) or np.any(nt <= 0):
        raise ParameterError("tuning", tuning, "a non-empty 1-D array of finite values > 0")
    n = _order(p, order)
    mu, a, d = p.mass_ratio, p.alpha, p.delta
    g = (a + d) / nt**2
    big_a = (a + d) * (nt - n) * (nt + n) / nt**2
    big_p = n * n * (a + g) - d
    m11 = 1.0 + mu * (a + g) ** 2
    big_b = (d * (1.0 + mu * (a + g)) - n * n * m11) * big_a - mu * g * big_p**2
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(big_b != 0.0, -big_a / big_b, np.nan)
    ok = np.isfinite(s) & (s > 0.0)
    sig = np.where(ok, np.sqrt(np.where(ok, s, 1.0)), np.nan)
    branch = np.zeros(nt.shape, dtype=np.int64)
    for i in np.flatnonzero(ok):  # classification only; the speeds above are vectorised
        w1, w2 = natural_frequencies(p.replace(tuning=float(nt[i])), sig[i])
        wr = n * sig[i]
        branch[i] = 1 if abs(wr - w1) <= abs(wr - w2) else 2
    dims = ("tuning",)
    return xr.Dataset(
        {
            "sigma_r": cf_variable(sig, dims, "resonance speed σ_r"),
            "omega_r": cf_variable(n * sig, dims, "resonance frequency ω_r = nσ_r"),
            "branch": cf_variable(branch, dims, "resonant mode (1 in-phase, 2 out-of-phase, 0 none)"),
        },
        coords={"tuning": cf_variable(nt, dims, "absorber tuning order ñ")},
        attrs=p.to_attrs(title="Resonance versus tuning", excitation_order=n),
    )


def no_resonance_band(
    p: Parameters, *, order: Any = None, realisable: bool = False
) -> tuple[tuple[float, float], ...]:
    """Intervals of tuning ñ for which no resonance occurs at any speed σ > 0.

    The other parameters of ``p`` are held fixed. With s* = −A/B (module notes), a resonance
    exists iff s* > 0. A changes sign only at ñ = n and B is a cubic polynomial in γ, so the
    band edges are ñ = n and the roots of B (each polished by Newton to machine precision);
    between two consecutive edges the sign of s* is constant and is tested at the midpoint.
    The edges themselves have no resonance (s* = 0, or B = 0 with A ≠ 0: the resonance has
    moved to σ = ∞), so the intervals are closed.

    Besides the designer's band just below ñ = n there is, for the paper's set, a second
    interval [0, 0.0606]: at such low tunings γ = (α+δ)/ñ² > 400, i.e. an absorber path
    radius hundreds of blade lengths, the in-phase resonance has moved to σ = ∞ (a root of
    B). It is a true property of the equations but no absorber can be built there;
    ``realisable=True`` drops every interval lying wholly at γ > 1 (path radius longer than
    the blade, ñ < √(α+δ)), which is what the ``linear`` command shows.

    Parameters
    ----------
    p : Parameters
        μ > 0 (with μ = 0 the blade resonance exists for every tuning).
    order : float, optional
        Excitation order n (default ``p.order``).
    realisable : bool
        Keep only intervals reaching ñ ≥ √(α+δ) (γ ≤ 1); default False (all of them).

    Returns
    -------
    tuple of (float, float)
        Closed intervals [ñ_lo, ñ_hi] (``inf`` for an unbounded one); empty if none. For the
        paper's μ = 0.024, δ = 0.67, α = 0.84, n = 3: [0, 0.0606] and [2.9665, 3]
        (only the second with ``realisable=True``).

    Examples
    --------
    >>> lo, hi = no_resonance_band(Parameters())[-1]
    >>> round(lo, 4), hi
    (2.9665, 3.0)
    >>> len(no_resonance_band(Parameters())), len(no_resonance_band(Parameters(), realisable=True))
    (2, 1)
    """
    n = _order(p, order)
    mu, a, d = p.mass_ratio, p.alpha, p.delta
    if mu == 0.0:
        return ()
    g = np.polynomial.Polynomial([0.0, 1.0])
    big_a = (a + d) - n * n * g
    big_p = n * n * (a + g) - d
    poly_b = (
        d * (1.0 + mu * (a + g)) - n * n * (1.0 + mu * (a + g) ** 2)
    ) * big_a - mu * g * big_p**2
    dpoly = poly_b.deriv()
    edges = {float(n)}
    for r in poly_b.roots():
        if abs(r.imag) > 1e-12 * max(1.0, abs(r.real)) or r.real <= 0.0:
            continue
        gr = float(r.real)
        for _ in range(6):
            dv = dpoly(gr)
            if dv == 0.0:
                break
            step = poly_b(gr) / dv
            gr -= step
            if abs(step) <= 1e-16 * gr:
                break
        if gr > 0.0:
            edges.add(math.sqrt((a + d) / gr))
    pts = sorted(edges)

    def resonant(nt: float) -> bool:
        band = resonance_speeds(p.replace(tuning=nt), order=n)
        return band.size > 0

    bounds = [0.0, *pts, math.inf]
    pieces: list[tuple[float, float]] = [(e, e) for e in pts]  # edges are resonance-free
    for lo, hi in itertools.pairwise(bounds):
        mid = 0.5 * (lo + hi) if math.isfinite(hi) else 2.0 * lo + 1.0
        if not resonant(mid):
            pieces.append((lo, hi))
    # A lone edge point (ñ = n between two resonant ranges) is kept as a degenerate band.
    merged = _merge_intervals(pieces)
    if realisable:
        floor = math.sqrt(a + d)  # ñ at γ = 1
        merged = tuple(b for b in merged if b[1] >= floor)
    return merged


def _merge_intervals(pieces: list[tuple[float, float]]) -> tuple[tuple[float, float], ...]:
    """Union of closed intervals [lo, hi] (touching ones joined), sorted, as floats."""
    merged: list[list[float]] = []
    for lo, hi in sorted(pieces):
        if merged and lo <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], hi)
        else:
            merged.append([lo, hi])
    return tuple((float(lo), float(hi)) for lo, hi in merged)


# -- forced response ---------------------------------------------------------------------
def steady_state(p: Parameters, sigma: Any) -> tuple[np.ndarray, np.ndarray]:
    """Undamped steady-state amplitudes X, Y of x = X cos nστ, y = Y cos nστ (Eq. 11).

    Parameters
    ----------
    p : Parameters
        Damping in ``p`` is ignored here (see :func:`complex_amplitudes`).
    sigma : float or array_like
        σ ≥ 0.

    Returns
    -------
    X, Y : ndarray
        Signed amplitudes (the sign is the phase, 0 or π), in units of ψ₀:
        X = fA/D = −f(α+δ−γn²)/Γ and Y = fP/D = f(δ−(α+γ)n²)/Γ; ±inf at a resonance. At
        perfect tuning ñ = n, X = 0 for every σ > 0 (and at σ = 0 by continuity).
    """
    s = check_sigma(sigma) ** 2
    big_a, big_b, big_p = _coefficients(p, p.order)
    den = big_a + big_b * s
    with np.errstate(divide="ignore", invalid="ignore"):
        x = np.where(big_a == 0.0, 0.0, p.force * big_a / den)
        y = p.force * big_p / den
    return x, y


def complex_amplitudes(
    p: Parameters, sigma: Any, *, force: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Complex steady-state amplitudes with modal damping: Z = (K − ω²M + iωC)⁻¹ (f, 0).

    The response is x(τ) = Re(X e^{iωτ}) = |X| cos(ωτ + arg X) with ω = nσ, for the force
    f cos ωτ; likewise y.

    Parameters
    ----------
    p : Parameters
        Uses ``p.damping`` (ζ₁, ζ₂) through :func:`tunedimpact.structures.parameters.damping_matrix`; with
        zero damping the result is the real closed form of :func:`steady_state`. Damping
        needs μ > 0 (the modes are mass-normalised).
    sigma : float or array_like
        σ ≥ 0.
    force : float, optional
        Force amplitude f ≥ 0 (default ``p.force``).

    Returns
    -------
    X, Y : ndarray of complex
    """
    f = p.force if force is None else check_range("force", force, 0.0)
    sig = check_sigma(sigma)
    if p.damping == (0.0, 0.0):
        x, y = steady_state(p.replace(force=f), sig)
        return x.astype(complex), y.astype(complex)
    if p.mass_ratio == 0.0:
        raise ParameterError("mass_ratio", 0.0, "> 0 when damping is given (modal damping)")
    w = p.order * sig
    m = mass_matrix(p)
    k = np.empty(sig.shape + (2, 2))
    k11, k12, _, _, _, _, _, _ = _tilde(p, sig**2)
    k[..., 0, 0] = k11
    k[..., 0, 1] = k[..., 1, 0] = k12
    k[..., 1, 1] = p.mass_ratio * p.gamma * sig**2 * (p.alpha + p.delta)
    c = damping_matrix(p, sig)
    dyn = k - (w**2)[..., None, None] * m + 1j * w[..., None, None] * c
    # 2x2 Cramer's rule keeps this one vectorised expression over all σ.
    det = dyn[..., 0, 0] * dyn[..., 1, 1] - dyn[..., 0, 1] * dyn[..., 1, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        return f * dyn[..., 1, 1] / det, -f * dyn[..., 1, 0] / det


def perfect_tuning_amplitude(p: Parameters, sigma: Any) -> np.ndarray:
    """Ȳ = Y(ñ = n) = −f n² / (αμσ²(α+δ)(1+n²)), the absorber amplitude at perfect tuning (Eq. 14).

    Parameters
    ----------
    p : Parameters
        μ > 0; ``p.tuning`` is ignored (the formula is for ñ = n).
    sigma : float or array_like
        σ > 0.

    Returns
    -------
    ndarray
        Ȳ in units of ψ₀ (negative: the absorber moves against the force).
    """
    if p.mass_ratio == 0.0:
        raise ParameterError("mass_ratio", 0.0, "> 0 (Ȳ is proportional to 1/μ)")
    s = check_sigma(sigma, positive=True) ** 2
    n, a, d = p.order, p.alpha, p.delta
    return -p.force * n * n / (a * p.mass_ratio * s * (a + d) * (1.0 + n * n))


def critical_force(p: Parameters, sigma: Any, *, damped: bool | None = None) -> np.ndarray:
    """Critical force f_cr(σ) = f/|Y(σ)|: above it the linear response has |y| > 1 (Fig. 6).

    Impacts must occur in steady state for f > f_cr(σ) (the non-impacting solution would
    leave the rattle space); below it a non-impacting solution exists, which may coexist
    with impacting ones.

    One rule everywhere (this function, :func:`linear_response` ``f_cr`` and
    :func:`tunedimpact.analysis.orbits.response_curve` ``f_cr``): |Y| is that of the parameters'
    own damping ``p.damping``, so undamped parameters give Eq. (11) and damped ones the
    damped amplitude. ``damped`` overrides this explicitly. Near a resonance the two
    readings differ by orders of magnitude (the undamped f_cr is 0 there).

    Parameters
    ----------
    p : Parameters
        ``p.force`` does not matter (Y is proportional to f).
    sigma : float or array_like
        σ ≥ 0.
    damped : bool, optional
        None (default): follow ``p.damping``. True: the damped |Y| of
        :func:`complex_amplitudes` (equal to Eq. (11) when ``p.damping`` is zero). False:
        the undamped Eq. (11), whatever ``p.damping`` says.

    Returns
    -------
    ndarray
        f_cr ≥ 0; 0 at an undamped resonance, inf where Y ≡ 0 (δ = (α+γ)n²).
    """
    sig = check_sigma(sigma)
    if damped is None:
        damped = p.damping != (0.0, 0.0)
    if damped:
        _, y = complex_amplitudes(p, sig, force=1.0)
        with np.errstate(divide="ignore"):
            return 1.0 / np.abs(y)
    big_a, big_b, big_p = _coefficients(p, p.order)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.abs(big_a + big_b * sig**2) / abs(big_p)


def locked_response(p: Parameters, sigma: Any, *, zeta: float | None = None) -> np.ndarray:
    """Complex blade amplitude with the absorber locked at y = 0 (Section 3.1, reference).

    Solves M₁₁ẍ + c ẋ + K₁₁x = f cos(nστ) with c = 2ζ M₁₁ ω₁₁, so that ζ is the damping
    ratio of this single-degree-of-freedom system and its resonance peak is finite:
    |X_ref| = f/(2ζ K₁₁) at nσ = ω₁₁.

    Parameters
    ----------
    p : Parameters
    sigma : float or array_like
        σ ≥ 0.
    zeta : float, optional
        Damping ratio ζ in [0, 1). Default: ζ₁ of ``p.damping`` (the blade-dominated mode's
        ratio is the natural reading of "primary system damping"). ζ = 0 gives the undamped
        f/(K₁₁ − (nσ)²M₁₁), infinite at resonance.

    Returns
    -------
    ndarray of complex
        X_ref with x(τ) = Re(X_ref e^{inστ}).
    """
    z = p.damping[0] if zeta is None else check_range("zeta", zeta, 0.0, 1.0, hi_open=True)
    sig = check_sigma(sigma)
    k11, *_rest = _tilde(p, sig**2)
    m11 = mass_matrix(p)[0, 0]
    w = p.order * sig
    w11 = np.sqrt(k11 / m11)
    with np.errstate(divide="ignore", invalid="ignore"):
        return p.force / (k11 - w * w * m11 + 2j * z * m11 * w11 * w)


def linear_response(p: Parameters, sigma: Any, *, locked_zeta: float | None = None) -> xr.Dataset:
    """Steady-state linear response over σ: X, Y (undamped and damped), f_cr, reference.

    Parameters
    ----------
    p : Parameters
    sigma : array_like
        σ ≥ 0, one-dimensional.
    locked_zeta : float, optional
        ζ of the absorber-locked reference (default ζ₁ of ``p``; see :func:`locked_response`).

    Returns
    -------
    xarray.Dataset
        On dimension ``sigma``: ``X``, ``Y`` (undamped, signed, Eq. 11), ``X_abs``,
        ``X_phase``, ``Y_abs``, ``Y_phase`` (damped, ``p.damping``; phase in rad),
        ``f_cr`` (with ``p.damping``, the rule of :func:`critical_force`),
        ``f_cr_undamped`` (Eq. 11), ``X_locked_abs`` (reference, Section 3.1).
    """
    sig = np.atleast_1d(check_sigma(sigma))
    x, y = steady_state(p, sig)
    xc, yc = complex_amplitudes(p, sig)
    ref = locked_response(p, sig, zeta=locked_zeta)
    dims = ("sigma",)
    z = p.damping[0] if locked_zeta is None else float(locked_zeta)
    return xr.Dataset(
        {
            "X": cf_variable(x, dims, "blade amplitude X (undamped)", "psi0"),
            "Y": cf_variable(y, dims, "absorber amplitude Y (undamped)", "psi0"),
            "X_abs": cf_variable(np.abs(xc), dims, "blade amplitude |X|", "psi0"),
            "X_phase": cf_variable(np.angle(xc), dims, "blade phase arg X", "rad"),
            "Y_abs": cf_variable(np.abs(yc), dims, "absorber amplitude |Y|", "psi0"),
            "Y_phase": cf_variable(np.angle(yc), dims, "absorber phase arg Y", "rad"),
            "f_cr": cf_variable(
                critical_force(p, sig), dims,
                f"critical force f_cr ({'damped' if p.damping != (0.0, 0.0) else 'undamped'}, "
                "from the parameters' damping)",
            ),
            "f_cr_undamped": cf_variable(
                critical_force(p, sig, damped=False), dims, "critical force f_cr (undamped, Eq. 11)"
            ),
            "X_locked_abs": cf_variable(np.abs(ref), dims, "blade amplitude, absorber locked", "psi0"),
        },
        coords={"sigma": cf_variable(sig, dims, "rotor speed σ = Ω/ω₀")},
        attrs=p.to_attrs(title="Linear steady-state response", locked_zeta=z),
    )
