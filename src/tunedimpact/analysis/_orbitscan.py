"""Numba loops over many orbits: non-penetration, stationary points, peaks (private).

Every quantity of a free flight is an exponential-trigonometric sum

    q(τ) = Re Σ_k d_k e^{λ_k(τ−τ₀)} + Re(p e^{iωτ}),

(see :mod:`tunedimpact.engine.flight`). These kernels run the guaranteed crossing search of
:func:`tunedimpact.engine.flight.first_crossing_kernel` over a batch of flights:

* on y itself with both stops, departing from y = +1 — Eq. (16), no stop reached strictly
  inside the flight;
* on ẋ and ẏ with the single bound 0 — their zeros are the stationary points of x and y,
  so the peak |x| and the interior loop extrema of y are maxima of the closed form located
  to round-off, not samples.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..engine.flight import (
    EXIT_NONE,
    EXIT_STEPS,
    EXIT_STICK,
    MAX_STEPS,
    first_crossing_kernel,
)

__all__ = ["no_interior_crossing", "scan_flights", "stationary_points"]


@nb.njit(cache=True, inline="always")
def _value(d, lam, p, omega, t0, t):
    acc = (p * np.exp(1j * omega * t)).real
    for k in range(d.shape[0]):
        acc += (d[k] * np.exp(lam[k] * (t - t0))).real
    return acc


@nb.njit(cache=True, inline="always")
def _slope(d, lam, p, omega, t0, t):
    acc = (1j * omega * p * np.exp(1j * omega * t)).real
    for k in range(d.shape[0]):
        acc += (lam[k] * d[k] * np.exp(lam[k] * (t - t0))).real
    return acc


@nb.njit(cache=True)
def stationary_points(dq, lam, pq, omega, t0, t1, max_zeros, times):
    """Zeros of q in the open interval (t0, t1), in order; returns how many were stored.

    A zero where q only touches 0 (a double root) is stored too; the search then carries
    on from the same side. The count is capped at ``max_zeros`` (len of ``times``).
    """
    d = dq.copy()
    t = t0
    q = _value(d, lam, pq, omega, t0, t0)
    q1 = _slope(d, lam, pq, omega, t0, t0)
    scale = abs(pq)
    for k in range(d.shape[0]):
        scale += abs(d[k])
    depart = 0
    if abs(q) <= 1e-14 * (1.0 + scale):
        # Starting on a zero (e.g. ẏ₀ = 0 for e = 0): the side is the sign of q'.
        sign = 1.0 if q1 >= 0.0 else -1.0
        depart = -1 if sign > 0 else 1
    else:
        sign = 1.0 if q > 0.0 else -1.0
    count = 0
    guard = 0
    span = t1 - t0
    while guard < 4 * max_zeros + 4 and count < max_zeros:
        guard += 1
        lo = 0.0 if sign > 0 else -np.inf
        hi = np.inf if sign > 0 else 0.0
        tc, code, _steps = first_crossing_kernel(d, lam, pq, omega, 0.0, t, t1, lo, hi, depart,
                                                 MAX_STEPS)
        if code == EXIT_NONE or code == EXIT_STEPS:
            break
        if code == EXIT_STICK or (tc <= t and depart != 0):
            # q touches zero here and returns to the side it came from.
            sign = -sign
            depart = -depart
            continue
        if tc >= t1 - 1e-13 * span:
            break
        if tc > t0 + 1e-13 * span:
            times[count] = tc
            count += 1
        for k in range(d.shape[0]):
            d[k] = d[k] * np.exp(lam[k] * (tc - t))
        t = tc
        sign = -sign
        depart = 1 if sign < 0 else -1
    return count


@nb.njit(cache=True)
def _no_interior_crossing(d, lam, p, omega, a, b, depart, arrive):
    """True if q leaves stop ``depart`` at a and reaches no stop in (a, b) (it ends at ``arrive``)."""
    v = _slope(d, lam, p, omega, a, b)
    if v * arrive <= 0.0:
        return False
    b2 = abs(p) * omega * omega
    for k in range(d.shape[0]):
        b2 += abs(d[k]) * abs(lam[k]) ** 2
    h = abs(v) / b2 if b2 > 0.0 else 0.0
    tmax = b - min(h, 0.5 * (b - a))
    _tc, code, _steps = first_crossing_kernel(d, lam, p, omega, 0.0, a, tmax, -1.0, 1.0,
                                              depart, MAX_STEPS)
    return code == EXIT_NONE


def no_interior_crossing(d, lam, p: complex, omega: float, a: float, b: float, depart: int,
                         arrive: int) -> bool:
    """Python entry of the Eq. (16) check for one flight (see :func:`scan_flights`)."""
    return bool(_no_interior_crossing(np.ascontiguousarray(d, dtype=np.complex128),
                                      np.ascontiguousarray(lam, dtype=np.complex128),
                                      complex(p), float(omega), float(a), float(b), int(depart),
                                      int(arrive)))


@nb.njit(cache=True)
def scan_flights(dx, dy, lam, px, py, omega, t0, t1, max_zeros):
    """Non-penetration and extrema for a batch of half-period flights leaving y = +1.

    Parameters
    ----------
    dx, dy : complex (n, K)
        Exponential coefficients of x(τ) and y(τ), referenced to ``t0``.
    lam : complex (n, K)
        Exponents.
    px, py : complex (n,)
        Harmonic coefficients (x contains Re(px e^{iωτ})).
    omega : float (n,)
    t0, t1 : float (n,)
        Start (just after the impact at y = +1) and end (impact at y = −1) of each flight.
    max_zeros : int
        Cap on the stationary points followed per flight.

    Returns
    -------
    interior : int8 (n,)
        1 if no stop is reached strictly inside (t0, t1) (Eq. 16), else 0.
    peak_x : float (n,)
        max |x| over the closed flight [t0, t1] (stationary points and end points).
    loop_y : float (n,)
        max |y| over the interior stationary points of y (0 if y is monotone).
    loop_t : float (n,)
        The time of that stationary point (NaN if none).
    """
    n = dx.shape[0]
    interior = np.zeros(n, dtype=np.int8)
    peak_x = np.empty(n)
    loop_y = np.zeros(n)
    loop_t = np.full(n, np.nan)
    times = np.empty(max_zeros)
    for i in range(n):
        om = omega[i]
        a, b = t0[i], t1[i]
        if not (math.isfinite(a) and math.isfinite(b)):
            peak_x[i] = np.nan
            loop_y[i] = np.nan
            continue
        lam_i = lam[i]
        # Eq. (16): the search leaves y = +1 and must reach nothing before t1. The last
        # stretch (t1 − h, t1) is free of crossings by Taylor's bound, y + 1 ≥ |v|h − B₂h²/2
        # > 0 for h < 2|v|/B₂, so the search stops at t1 − |v|/B₂ and must find nothing:
        # this separates the final impact from an interior one however slow the impact.
        interior[i] = 1 if _no_interior_crossing(dy[i], lam_i, py[i], om, a, b, 1, -1) else 0
        # Peak |x|: stationary points of x are the zeros of ẋ.
        dxd = dx[i] * lam_i
        m = stationary_points(dxd, lam_i, 1j * om * px[i], om, a, b, max_zeros, times)
        best = max(abs(_value(dx[i], lam_i, px[i], om, a, a)),
                   abs(_value(dx[i], lam_i, px[i], om, a, b)))
        for j in range(m):
            v = abs(_value(dx[i], lam_i, px[i], om, a, times[j]))
            best = max(best, v)
        peak_x[i] = best
        # Interior loops of y: zeros of ẏ strictly inside the flight.
        dyd = dy[i] * lam_i
        m = stationary_points(dyd, lam_i, 1j * om * py[i], om, a, b, max_zeros, times)
        for j in range(m):
            v = abs(_value(dy[i], lam_i, py[i], om, a, times[j]))
            if v > loop_y[i]:
                loop_y[i] = v
                loop_t[i] = times[j]
    return interior, peak_x, loop_y, loop_t
