"""Linear (non-impacting) analysis of any rotating structure.

This is :mod:`tunedimpact.analysis.linear` for a :class:`~tunedimpact.structures.Structure` with any
number N of coordinates; for the paper's blade (:func:`~tunedimpact.structures.paper_blade`)
every result equals the closed forms of :mod:`tunedimpact.analysis.linear` to rounding (tested to
1e-13; the forced amplitudes close to a resonance only to the conditioning of the float
matrices, ε·κ_G·s_r/|s − s_r| with κ_G the cancellation in K₁ − n²M, which the factored
closed forms avoid — docs/theory.md, "Rotating structures"). It lives at the top level of the package for now and moves to ``analysis/`` when
the package is laid out by layer (issue 10, item 5).

Everything is batched over arrays of σ (stacked eigenproblems and solves, no Python loops
over σ), with

    M z'' + C(σ) z' + (K₀ + σ²K₁) z = a Re(F e^{inστ}).

Frequencies and modes
    K(σ)φ = ω²Mφ, a generalised symmetric eigenproblem, reduced with the Cholesky factor of
    M (:func:`tunedimpact.structures.parameters.mass_normalised_modes`). Mode shapes are normalised on a
    constrained coordinate j (φ_j = 1): the paper's modal ratios rᵢ = (x/y)ᵢ are the blade
    components of those shapes.
Resonance speeds
    At the forcing frequency ω = nσ the dynamic stiffness is K₀ + σ²(K₁ − n²M), so the
    resonances of order n are the roots s = σ² of det(K₀ + s G) = 0, G = K₁ − n²M: the
    eigenvalues of the pencil (K₀, −G). One eigen-solve gives every resonance, no scanning.
    With ν = −1/s it is the pencil G v = ν K₀ v. When K₀ is positive definite this is a
    symmetric-definite problem (all eigenvalues real, and a resonance for every negative
    ν: their number is the number of negative eigenvalues of G). When K₀ is only
    semi-definite (a coordinate without stiffness at rest, like the paper's absorber) its
    null space gives the root s = 0, which is not a resonance (the static load is carried),
    and is removed exactly: with Q = [Q_r, Q_n] the eigenvectors of K₀ and G̃ = QᵀGQ, the
    other roots are those of S v = ν K_r v with the Schur complement
    S = G̃_rr − G̃_rn G̃_nn⁻¹ G̃_nr, again symmetric-definite. Only where G̃_nn is singular (the
    paper at perfect tuning ñ = n) or K₀ is indefinite is the general QZ algorithm used,
    with roots within √ε of s = 0 taken as that static root. Each root is polished by the
    Rayleigh quotient s = −vᵀK₀v / vᵀGv (stationary at an eigenvector).
No-resonance band of a tuning parameter
    Counting the negative eigenvalues above: the number of resonances of order n is
    neg(G) − neg(G̃_nn) (Haynsworth's inertia additivity), so it changes only where
    det G = 0 or det G̃_nn = 0. For a :class:`~tunedimpact.structures.TuningFamily` (M and K₁
    polynomial in a variable g, K₀ fixed) both are polynomial eigenproblems in g, solved by
    companion linearisation: every band edge from one eigen-solve; the resonance count is
    then tested between consecutive edges.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
import scipy.linalg
import xarray as xr

from .._labels import cf_variable
from ..structures import Structure, TuningFamily
from ..structures.parameters import (
    ParameterError,
    check_range,
    check_sigma,
    check_speed_interval,
    mass_normalised_modes,
)
from .linear import _merge_intervals

__all__ = [
    "campbell",
    "complex_amplitudes",
    "critical_force",
    "locked_frequencies",
    "locked_response",
    "mode_shapes",
    "natural_frequencies",
    "no_resonance_band",
    "resonance_speeds",
    "steady_state",
    "veering",
]

_EPS = np.finfo(float).eps


def _order(structure: Structure, order: Any) -> float:
    if order is None:
        return structure.forcing.order
    return check_range("order", order, 0.0, lo_open=True, fractions=True)


def _coordinate(structure: Structure, coordinate: int | None) -> int:
    if coordinate is None:
        return structure.constrained[0] if structure.stops else 0
    if isinstance(coordinate, bool) or not isinstance(coordinate, int | np.integer) or not (
            0 <= coordinate < structure.ndof):
        raise ParameterError("coordinate", coordinate, f"an index in [0, {structure.ndof})")
    return int(coordinate)


# -- frequencies and modes ---------------------------------------------------------------
def natural_frequencies(structure: Structure, sigma: Any) -> np.ndarray:
    """Natural frequencies ω₁ ≤ … ≤ ω_N of the free, undamped, non-impacting structure.

    Parameters
    ----------
    structure : Structure
    sigma : float or array_like
        Rotor speed σ ≥ 0.

    Returns
    -------
    ndarray, shape ``sigma.shape + (N,)``
        Dimensionless frequencies, ascending.

    Examples
    --------
    >>> from tunedimpact.structures import paper_blade
    >>> from tunedimpact import Parameters
    >>> natural_frequencies(paper_blade(Parameters()), 0.0).round(6).tolist()
    [0.0, 1.0]
    """
    w, _ = structure.modes(check_sigma(sigma))
    return w


def mode_shapes(structure: Structure, sigma: Any, *, coordinate: int | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies and mode shapes normalised on one coordinate (generalised modal ratios).

    Parameters
    ----------
    structure : Structure
    sigma : float or array_like
        σ ≥ 0.
    coordinate : int, optional
        The coordinate j on which every shape is 1 (default: the first constrained one, or
        0). For the paper's blade, column i of the shapes is ((x/y)ᵢ, 1), so row 0 holds the
        modal ratios r₁, r₂ of :func:`tunedimpact.analysis.linear.modal_ratios`.

    Returns
    -------
    omega : ndarray, shape ``sigma.shape + (N,)``
        Ascending frequencies.
    shapes : ndarray, shape ``sigma.shape + (N, N)``
        Column i is mode i scaled so that its component j is 1 (±inf entries where a mode
        has no motion of coordinate j).
    """
    j = _coordinate(structure, coordinate)
    w, phi = mass_normalised_modes(structure.mass, structure.stiffness(check_sigma(sigma)),
                                   sign_row=j)
    with np.errstate(divide="ignore", invalid="ignore"):
        shapes = phi / phi[..., j:j + 1, :]
    return w, shapes


def locked_frequencies(structure: Structure, sigma: Any) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies of the two locked subsystems (the paper's ω₁₁ and ω₂₂, Sections 3.1–3.2).

    Parameters
    ----------
    structure : Structure
        With at least one constrained and one free coordinate.
    sigma : float or array_like
        σ ≥ 0.

    Returns
    -------
    free : ndarray, shape ``sigma.shape + (N_free,)``
        Frequencies of the free coordinates with every constrained coordinate held at 0
        (the locked reference; ω₁₁ for the paper).
    constrained : ndarray, shape ``sigma.shape + (N_constrained,)``
        Frequencies of the constrained coordinates with the free ones held at 0 (ω₂₂ = ñσ).
    """
    sig = check_sigma(sigma)
    fr, co = _split(structure)
    k = structure.stiffness(sig)
    m = structure.mass
    w_free, _ = mass_normalised_modes(m[np.ix_(fr, fr)], k[..., fr, :][..., :, fr])
    w_con, _ = mass_normalised_modes(m[np.ix_(co, co)], k[..., co, :][..., :, co])
    return w_free, w_con


def _split(structure: Structure) -> tuple[list[int], list[int]]:
    fr, co = list(structure.free), list(structure.constrained)
    if not fr or not co:
        raise ParameterError("stops", structure.constrained,
                             "at least one constrained and one free coordinate")
    return fr, co


def campbell(structure: Structure, sigma: Any, orders: Any = (1, 2, 3, 4)) -> xr.Dataset:
    """Campbell-diagram data: natural frequencies, order lines nσ and resonance speeds.

    Parameters
    ----------
    structure : Structure
    sigma : array_like
        σ ≥ 0, one-dimensional.
    orders : sequence of float
        Engine orders n > 0.

    Returns
    -------
    xarray.Dataset
        ``omega`` (dims ``sigma``, ``mode``), ``excitation`` = nσ (``order``, ``sigma``),
        ``resonance_sigma`` and ``resonance_omega`` (``order``, ``resonance``; NaN-padded):
        every resonance speed of each order over σ > 0, from one eigen-solve per order.
    """
    sig = np.atleast_1d(check_sigma(sigma))
    if sig.ndim != 1:
        raise ParameterError("sigma", sigma, "a one-dimensional grid of speeds")
    ords = np.array([_order(structure, o) for o in np.atleast_1d(orders)], dtype=float)
    w = natural_frequencies(structure, sig)
    roots = [resonance_speeds(structure, order=n) for n in ords]
    width = max([1] + [r.size for r in roots])
    res = np.full((ords.size, width), np.nan)
    for i, r in enumerate(roots):
        res[i, :r.size] = r
    return xr.Dataset(
        {
            "omega": cf_variable(w, ("sigma", "mode"), "natural frequency ω"),
            "excitation": cf_variable(ords[:, None] * sig[None, :], ("order", "sigma"),
                                      "order line nσ"),
            "resonance_sigma": cf_variable(res, ("order", "resonance"), "resonance speed σ_r"),
            "resonance_omega": cf_variable(ords[:, None] * res, ("order", "resonance"),
                                           "resonance frequency ω_r = nσ_r"),
        },
        coords={
            "sigma": cf_variable(sig, ("sigma",), "rotor speed σ = Ω/ω₀"),
            "order": cf_variable(ords, ("order",), "engine order n"),
            "mode": cf_variable(np.arange(1, structure.ndof + 1), ("mode",), "mode number"),
        },
        attrs={"title": f"Campbell diagram: {structure.title}", **_flat(structure.attrs)},
    )


def _flat(attrs: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in attrs.items() if isinstance(v, str | int | float)}


def veering(structure: Structure, sigma: Any) -> xr.Dataset:
    """Closest approach of each pair of neighbouring modes over a σ interval.

    The grid locates the minimum of ω_{i+1} − ω_i; it is then refined by a bounded scalar
    minimisation between the neighbouring grid points (to ~1e-10 in σ).

    Parameters
    ----------
    structure : Structure
        N ≥ 2.
    sigma : array_like
        σ ≥ 0, one-dimensional, increasing, at least 3 points.

    Returns
    -------
    xarray.Dataset
        On dimension ``pair`` (i, i+1 for i = 1 … N−1): ``sigma_veering`` (speed of the
        closest approach), ``gap`` (ω_{i+1} − ω_i there), ``omega_lower``, ``omega_upper``
        and ``interior`` (1 if the minimum is inside the interval, 0 at an end, where it is
        no veering).
    """
    from scipy.optimize import minimize_scalar

    sig = np.atleast_1d(check_sigma(sigma))
    if sig.ndim != 1 or sig.size < 3 or np.any(np.diff(sig) <= 0):
        raise ParameterError("sigma", sigma, "an increasing 1-D grid of at least 3 speeds")
    if structure.ndof < 2:
        raise ParameterError("structure", structure.ndof, "at least 2 degrees of freedom")
    w = natural_frequencies(structure, sig)
    npair = structure.ndof - 1
    out = {k: np.empty(npair) for k in ("sigma_veering", "gap", "omega_lower", "omega_upper")}
    interior = np.zeros(npair, dtype=np.int8)
    for i in range(npair):  # a handful of mode pairs, not a loop over σ
        gap = w[:, i + 1] - w[:, i]
        k = int(np.argmin(gap))
        if 0 < k < sig.size - 1:
            interior[i] = 1
            r = minimize_scalar(
                lambda s, i=i: float(np.diff(natural_frequencies(structure, s)[i:i + 2])[0]),
                bounds=(sig[k - 1], sig[k + 1]), method="bounded",
                options={"xatol": 1e-12 * max(1.0, sig[k])})
            s_best = float(r.x)
        else:
            s_best = float(sig[k])
        wb = natural_frequencies(structure, s_best)
        out["sigma_veering"][i] = s_best
        out["omega_lower"][i], out["omega_upper"][i] = wb[i], wb[i + 1]
        out["gap"][i] = wb[i + 1] - wb[i]
    dims = ("pair",)
    return xr.Dataset(
        {
            "sigma_veering": cf_variable(out["sigma_veering"], dims, "speed of closest approach"),
            "gap": cf_variable(out["gap"], dims, "frequency gap ω_{i+1} − ω_i"),
            "omega_lower": cf_variable(out["omega_lower"], dims, "lower frequency there"),
            "omega_upper": cf_variable(out["omega_upper"], dims, "upper frequency there"),
            "interior": cf_variable(interior, dims, "minimum inside the σ interval"),
        },
        coords={"pair": cf_variable(np.arange(1, npair + 1), dims, "lower mode number i")},
        attrs={"title": f"Veering of neighbouring modes: {structure.title}"},
    )


# -- resonance speeds --------------------------------------------------------------------
def _rayleigh(k0: np.ndarray, g: np.ndarray, v: np.ndarray) -> float:
    v = np.real_if_close(v, tol=1e6)
    if np.iscomplexobj(v):
        v = v.real
    den = float(v @ g @ v)
    return -float(v @ k0 @ v) / den if den != 0.0 else math.inf


def _speeds_squared(k0: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Positive finite roots s of det(K₀ + sG) = 0 (module notes), polished."""
    kap, q = np.linalg.eigh(k0)
    scale = max(float(np.max(np.abs(kap))), 1e-300)
    null = kap <= 1e-14 * scale
    out: list[float] = []
    if np.all(kap[~null] > 0):
        gt = q.T @ g @ q
        r, nn = np.flatnonzero(~null), np.flatnonzero(null)
        k_r = np.diag(kap[r])
        ok = True
        if nn.size:
            g_nn = gt[np.ix_(nn, nn)]
            sv = np.linalg.svd(g_nn, compute_uv=False)
            ok = sv.min() > 1e-12 * max(sv.max(), float(np.max(np.abs(gt))))
            if ok:
                g_rn = gt[np.ix_(r, nn)]
                schur = gt[np.ix_(r, r)] - g_rn @ np.linalg.solve(g_nn, g_rn.T)
            else:
                schur = None
        else:
            schur = gt
        if ok and r.size:
            schur = 0.5 * (schur + schur.T)
            nu, vr = scipy.linalg.eigh(schur, k_r)
            for i in np.flatnonzero(nu < 0):
                v_r = vr[:, i]
                v_n = (-np.linalg.solve(gt[np.ix_(nn, nn)], gt[np.ix_(nn, r)] @ v_r)
                       if nn.size else np.zeros(0))
                v = q[:, r] @ v_r + (q[:, nn] @ v_n if nn.size else 0.0)
                s = _rayleigh(k0, g, v)
                out.append(s if np.isfinite(s) and s > 0 else -1.0 / nu[i])
            return np.array(sorted(out))
        if ok:
            return np.array([])
    # General pencil (K₀ indefinite, or G̃_nn singular): QZ, real finite roots only.
    ab, vecs = scipy.linalg.eig(k0, -g, homogeneous_eigvals=True)
    alpha, beta = ab
    tiny = math.sqrt(_EPS) * scale / max(float(np.max(np.abs(g))), 1e-300)
    for i in range(alpha.size):
        if abs(beta[i]) <= 1e3 * _EPS * abs(alpha[i]):
            continue  # s = ∞
        s = alpha[i] / beta[i]
        if abs(s.imag) > 1e-8 * max(abs(s.real), tiny):
            continue
        if s.real <= tiny:
            continue  # the static root s = 0 (within its √ε perturbation) or negative
        sp = _rayleigh(k0, g, vecs[:, i])
        out.append(sp if np.isfinite(sp) and sp > 0 and abs(sp - s.real) <= 1e-6 * s.real
                   else float(s.real))
    return np.array(sorted(out))


def resonance_speeds(structure: Structure, sigma_min: float = 0.0, sigma_max: float = math.inf,
                     *, order: Any = None) -> np.ndarray:
    """Every rotor speed σ in (σ_min, σ_max], σ > 0, where det(K₀ + σ²(K₁ − n²M)) = 0.

    One generalised eigen-solve in s = σ² (module notes); no scanning. The static root σ = 0
    of a structure with a coordinate unstiffened at rest is not a resonance and is never
    reported.

    Parameters
    ----------
    structure : Structure
    sigma_min, sigma_max : float
        Interval, 0 ≤ σ_min < σ_max ≤ inf.
    order : float, optional
        Engine order n > 0 (default the structure's forcing order).

    Returns
    -------
    ndarray
        Sorted resonance speeds (empty when none); for an N-DOF structure at most N.

    Examples
    --------
    >>> from tunedimpact.structures import paper_blade
    >>> from tunedimpact import Parameters
    >>> resonance_speeds(paper_blade(Parameters())).round(6).tolist()
    [0.14324]
    """
    lo, hi = check_speed_interval(sigma_min, sigma_max)
    n = _order(structure, order)
    g = structure.stiffness1 - n * n * structure.mass
    s = np.sqrt(_speeds_squared(structure.stiffness0, g))
    return s[(s > lo) & (s <= hi)]


# -- no-resonance band -------------------------------------------------------------------
def _poly_coefficients(family: TuningFamily, which) -> list[np.ndarray]:
    """Matrix coefficients C_k of Σ g^k C_k through exact interpolation at degree+1 nodes."""
    d = family.degree
    g0 = family.to_variable(family.reference)
    nodes = g0 * np.linspace(0.5, 1.5, d + 1)
    vals = np.array([which(family.build(family.from_variable(float(x)))) for x in nodes])
    vander = np.vander(nodes, d + 1, increasing=True)
    coef = np.linalg.solve(vander, vals.reshape(d + 1, -1)).reshape(vals.shape)
    check = g0 * 1.2345
    want = which(family.build(family.from_variable(check)))
    got = sum(check**k * coef[k] for k in range(d + 1))
    if np.max(np.abs(got - want)) > 1e-9 * max(float(np.max(np.abs(want))), 1e-300):
        raise ParameterError("family.degree", d,
                             f"the degree of M and K₁ as polynomials in {family.name}'s variable")
    return list(coef)


def _poly_roots(coef: list[np.ndarray], exact=None) -> np.ndarray:
    """Real positive roots g of det(Σ g^k C_k) = 0 by companion linearisation, polished.

    ``exact(g)``, if given, evaluates the matrix from the structure itself; Newton's method
    on its eigenvalue nearest zero (symmetric, so vᵀG'v is the derivative) then removes the
    interpolation error of the coefficients.
    """
    d = len(coef) - 1
    n = coef[0].shape[0]
    a = np.zeros((d * n, d * n))
    b = np.eye(d * n)
    a[: (d - 1) * n, n:] = np.eye((d - 1) * n)
    for k in range(d):
        a[(d - 1) * n:, k * n:(k + 1) * n] = -coef[k]
    b[(d - 1) * n:, (d - 1) * n:] = coef[d]
    alpha, beta = scipy.linalg.eigvals(a, b, homogeneous_eigvals=True)
    out = []
    for i in range(alpha.size):
        if abs(beta[i]) <= 1e3 * _EPS * abs(alpha[i]):
            continue
        g = alpha[i] / beta[i]
        if abs(g.imag) > 1e-8 * max(abs(g.real), 1e-300) or g.real <= 0:
            continue
        gr = float(g.real)
        for _ in range(8):
            try:
                mat = exact(gr) if exact is not None else sum(gr**k * coef[k]
                                                              for k in range(d + 1))
            except ParameterError:
                break  # outside the family's valid range: keep the eigen-solve's root
            dmat = sum(k * gr ** (k - 1) * coef[k] for k in range(1, d + 1))
            lam, v = np.linalg.eigh(0.5 * (mat + mat.T))
            j = int(np.argmin(np.abs(lam)))
            slope = float(v[:, j] @ dmat @ v[:, j])
            if slope == 0.0:
                break
            step = lam[j] / slope
            if not abs(step) < 1e-6 * gr:
                break  # the eigen-solve's root is as good as it gets
            gr -= step
            if abs(step) <= 1e-16 * gr:
                break
        out.append(gr)
    return np.array(out)


def _negative(mat: np.ndarray) -> int:
    return int(np.sum(np.linalg.eigvalsh(0.5 * (mat + mat.T)) < 0))


def no_resonance_band(family: TuningFamily, *, order: Any = None
                      ) -> tuple[tuple[float, float], ...]:
    """Intervals of a tuning parameter t with no resonance of order n at any speed σ > 0.

    Band edges are where det(K₁ − n²M) = 0 or det(Q_nᵀ(K₁ − n²M)Q_n) = 0 (Q_n: the null
    space of K₀), both polynomial eigenproblems in the family's variable (module notes);
    between consecutive edges the number of resonances is constant and is counted at the
    midpoint by the inertia neg(G) − neg(Q_nᵀGQ_n). At an edge the root passing through
    σ = 0 or ∞ is absent, so an edge next to a resonance-free interval belongs to it (the
    intervals are closed); an edge between two resonant intervals is kept as a single point
    where :func:`resonance_speeds` finds no root left there. For the paper's blade
    (:func:`~tunedimpact.structures.paper_blade_tuning`) this is
    :func:`tunedimpact.analysis.linear.no_resonance_band`.

    Parameters
    ----------
    family : TuningFamily
    order : float, optional
        Engine order n (default the order of the family's reference structure).

    Returns
    -------
    tuple of (float, float)
        Closed intervals [t_lo, t_hi] of t (``inf`` for an unbounded one); empty if none.

    Examples
    --------
    >>> from tunedimpact.structures import paper_blade_tuning
    >>> from tunedimpact import Parameters
    >>> lo, hi = no_resonance_band(paper_blade_tuning(Parameters()))[-1]
    >>> round(lo, 4), hi
    (2.9665, 3.0)
    """
    ref = family.build(family.reference)
    n = _order(ref, order)
    k0 = ref.stiffness0
    kap, q = np.linalg.eigh(k0)
    qn = q[:, kap <= 1e-14 * max(float(np.max(np.abs(kap))), 1e-300)]

    def g_of(st: Structure) -> np.ndarray:
        if np.max(np.abs(st.stiffness0 - k0)) > 1e-14 * max(float(np.max(np.abs(k0))), 1e-300):
            raise ParameterError("family", family.name, "a family in which K₀ does not change")
        return st.stiffness1 - n * n * st.mass

    if np.any(kap < -1e-14 * max(float(np.max(np.abs(kap))), 1e-300)):
        raise ParameterError("stiffness0", "<indefinite K₀>",
                             "positive semi-definite for the no-resonance band")
    coef = _poly_coefficients(family, g_of)

    def exact(g: float) -> np.ndarray:
        return g_of(family.build(family.from_variable(g)))

    edges_g = list(_poly_roots(coef, exact))
    if qn.shape[1]:
        edges_g += list(_poly_roots([qn.T @ c @ qn for c in coef],
                                    lambda g: qn.T @ exact(g) @ qn))
    # Roots beyond 8 decades of the reference are the interpolation's rounding (the exact
    # root g = 0 of a factor g, or an infinite one of a singular leading coefficient).
    g0 = family.to_variable(family.reference)
    pts = sorted({family.from_variable(float(g)) for g in edges_g
                  if 1e-8 * g0 < g < 1e8 * g0
                  and family.t_min < family.from_variable(float(g)) < family.t_max})

    def count(t: float) -> int:
        # Resonance count neg(G) − neg(Q_nᵀGQ_n) (module notes). From the structure itself,
        # or from the polynomial G(g) where the family gives no valid structure (e.g. M
        # singular to working precision at an extreme tuning).
        g = family.to_variable(t)
        try:
            mat = exact(g)
        except ParameterError:
            mat = sum(g**k * coef[k] for k in range(len(coef)))
        return _negative(mat) - (_negative(qn.T @ mat @ qn) if qn.shape[1] else 0)

    def free_at(t: float) -> bool:
        try:
            return resonance_speeds(family.build(t), order=n).size == 0
        except ParameterError:
            return False

    bounds = [family.t_min, *pts, family.t_max]
    counts = [count(0.5 * (lo + hi) if math.isfinite(hi) else 2.0 * lo + 1.0)
              for lo, hi in itertools.pairwise(bounds)]
    pieces: list[tuple[float, float]] = [
        (lo, hi) for (lo, hi), c in zip(itertools.pairwise(bounds), counts, strict=True) if c == 0]
    # At an edge only the root passing through σ = 0 or ∞ is absent: the edge is free when a
    # neighbouring interval is (simple crossing), or when no root is left there at all (both
    # neighbours resonant, e.g. the paper at ñ = n between two resonant ranges).
    for i, e in enumerate(pts):
        if min(counts[i], counts[i + 1]) == 0 or free_at(e):
            pieces.append((e, e))
    return _merge_intervals(pieces)


# -- forced response ---------------------------------------------------------------------
def _solve(dyn: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Batched solve; an exactly singular system (exact resonance) gives ±inf/NaN there."""
    try:
        return np.linalg.solve(dyn, rhs[..., None])[..., 0]
    except np.linalg.LinAlgError:
        flat = dyn.reshape(-1, *dyn.shape[-2:])
        rr = np.broadcast_to(rhs, dyn.shape[:-1]).reshape(flat.shape[0], -1)
        out = np.empty(rr.shape, dtype=np.result_type(dyn, rhs))
        for i in range(flat.shape[0]):  # only after a singular stack: find which σ
            try:
                out[i] = np.linalg.solve(flat[i], rr[i])
            except np.linalg.LinAlgError:
                out[i] = np.inf
        return out.reshape(dyn.shape[:-1])


def steady_state(structure: Structure, sigma: Any, *, amplitude: float | None = None
                 ) -> np.ndarray:
    """Undamped steady-state amplitudes Z of z = Re(Z e^{inστ}): (K(σ) − (nσ)²M) Z = aF.

    Parameters
    ----------
    structure : Structure
        Its damping is ignored here (see :func:`complex_amplitudes`).
    sigma : float or array_like
        σ ≥ 0.
    amplitude : float, optional
        Force level a ≥ 0 (default the structure's).

    Returns
    -------
    ndarray, shape ``sigma.shape + (N,)``
        Real and signed (the sign is the phase, 0 or π) when all forcing phases are 0;
        complex otherwise. ±inf at an exact resonance. For the paper's blade, (X, Y) of
        Eq. (11).
    """
    return _response(structure, sigma, amplitude, damped=False)


def complex_amplitudes(structure: Structure, sigma: Any, *, amplitude: float | None = None
                       ) -> np.ndarray:
    """Damped complex amplitudes Z = (K(σ) − ω²M + iωC(σ))⁻¹ aF, ω = nσ.

    Parameters
    ----------
    structure : Structure
        Modal or given damping (undamped: the real result of :func:`steady_state`).
    sigma : float or array_like
        σ ≥ 0.
    amplitude : float, optional
        Force level a ≥ 0 (default the structure's).

    Returns
    -------
    ndarray of complex, shape ``sigma.shape + (N,)``
        z_k(τ) = |Z_k| cos(ωτ + arg Z_k). NaN at σ = 0 for a damped structure with a
        coordinate unstiffened at rest (the limit depends on how its damping vanishes).
    """
    return _response(structure, sigma, amplitude, damped=True).astype(complex)


def _response(structure: Structure, sigma: Any, amplitude: float | None, *, damped: bool):
    a = structure.forcing.amplitude if amplitude is None else check_range(
        "amplitude", amplitude, 0.0)
    sig = check_sigma(sigma)
    w = structure.forcing.order * sig
    dyn = structure.stiffness(sig) - (w * w)[..., None, None] * structure.mass
    f = structure.forcing.complex_shape
    if damped and structure.is_damped:
        dyn = dyn + 1j * w[..., None, None] * structure.damping_at(sig)
    if not np.iscomplexobj(dyn) and not np.any(f.imag):
        f = f.real
    if not (damped and structure.is_damped):
        z = _undamped_spectral(structure, sig, f)
        if z is not None:
            return a * z
    rest = sig == 0.0
    if np.any(rest):
        # At σ = 0 a coordinate unstiffened at rest makes K₀ singular; the response is the
        # (finite) limit σ → 0, which is what the closed forms give there.
        dyn = dyn.copy()
        dyn[rest] = np.eye(structure.ndof)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = _solve(dyn, np.broadcast_to(f, dyn.shape[:-1]))
    if np.any(rest):
        z[rest] = _rest_limit(structure, f, damped and structure.is_damped)
    return a * z


def _undamped_spectral(structure: Structure, sig: np.ndarray, f: np.ndarray):
    """(K₀ + sG)⁻¹F through the eigenpairs of the σ² pencil (None where it does not apply).

    With the null space of K₀ split off (module notes), (K_r + sS) z_r = f_r − G̃_rn G̃_nn⁻¹ f_n
    and z_n = G̃_nn⁻¹(f_n/s − G̃_nr z_r). With S V = K_r V diag(ν), VᵀK_rV = I, the first is
    z_r = V diag(1/(1 + sν)) Vᵀ(…): the denominators 1 + sν = 1 − s/s_res vanish exactly at
    the resonances, so near one the relative error is ε·s/|s − s_res| (as for the paper's
    factored closed form) instead of the condition number of K(σ) − ω²M.
    """
    k0 = structure.stiffness0
    n = structure.forcing.order
    g = structure.stiffness1 - n * n * structure.mass
    kap, q = np.linalg.eigh(k0)
    null = kap <= 1e-14 * max(float(np.max(np.abs(kap))), 1e-300)
    if np.any(kap[~null] <= 0) or not np.any(~null):
        return None
    gt = q.T @ g @ q
    r, nn = np.flatnonzero(~null), np.flatnonzero(null)
    ft = q.T @ f
    s = sig * sig
    if nn.size:
        g_nn = gt[np.ix_(nn, nn)]
        if np.linalg.cond(g_nn) > 1e12:
            return None
        h = np.linalg.solve(g_nn, gt[np.ix_(nn, r)])  # G̃_nn⁻¹ G̃_nr
        schur = gt[np.ix_(r, r)] - gt[np.ix_(r, nn)] @ h
        fn_part = np.linalg.solve(g_nn, ft[nn])
        rhs = ft[r] - h.T @ ft[nn]
    else:
        schur, rhs = gt, ft
    nu, v = scipy.linalg.eigh(0.5 * (schur + schur.T), np.diag(kap[r]))
    # Near a resonance the error is that of its root s_res: use the Rayleigh-polished one.
    s_res = np.full(nu.shape, np.nan)
    for i in np.flatnonzero(nu < 0):
        v_n = -h @ v[:, i] if nn.size else np.zeros(0)
        vi = q[:, r] @ v[:, i] + (q[:, nn] @ v_n if nn.size else 0.0)
        sp = _rayleigh(k0, g, vi)
        if np.isfinite(sp) and abs(sp * nu[i] + 1.0) < 1e-8:
            s_res[i] = sp
    with np.errstate(divide="ignore", invalid="ignore"):
        den = np.where(np.isfinite(s_res), 1.0 - s[..., None] / s_res, 1.0 + s[..., None] * nu)
        z_r = (v.T @ rhs) / den @ v.T
        zt = np.empty(sig.shape + (structure.ndof,), dtype=z_r.dtype)
        zt[..., r] = z_r
        if nn.size:
            static = np.where(s[..., None] == 0.0, 0.0, fn_part / s[..., None]) if np.any(
                fn_part) else 0.0
            if np.any(fn_part) and np.any(s == 0.0):
                static = np.where(s[..., None] == 0.0, np.inf, static)
            zt[..., nn] = static - z_r @ h.T
    return zt @ q.T


def _rest_limit(structure: Structure, f: np.ndarray, damped: bool) -> np.ndarray:
    """lim_{σ→0} (K₀ + σ²G)⁻¹F, G = K₁ − n²M, for a singular K₀ (undamped).

    Z₀ = K₀⁺F + Q_n c (Q_n spans the null space of K₀), with c fixed by the solvability of
    the O(σ²) term projected on Q_n: Q_nᵀ G Z₀ = 0. Infinite if F has a component along Q_n
    (no static equilibrium) or Q_nᵀGQ_n is singular. With damping the limit depends on how
    the damping of the modes that become rigid at σ = 0 vanishes with σ (for modal damping
    2ζω C-terms of order σ, competing with σ²G): NaN, as the closed forms of
    :mod:`tunedimpact.analysis.linear` give there.
    """
    if damped:
        return np.full(f.shape, np.nan + 0j)
    k0 = structure.stiffness0
    n = structure.forcing.order
    g = structure.stiffness1 - n * n * structure.mass
    kap, q = np.linalg.eigh(k0)
    null = kap <= 1e-14 * max(float(np.max(np.abs(kap))), 1e-300)
    qr, qn = q[:, ~null], q[:, null]
    z0 = qr @ ((qr.T @ f) / kap[~null])
    if not qn.shape[1]:
        return z0
    g_nn = qn.T @ g @ qn
    if np.any(np.abs(qn.T @ f) > 1e-14 * np.max(np.abs(f))) or np.linalg.cond(g_nn) > 1e12:
        return np.full(f.shape, np.inf)
    return z0 - qn @ np.linalg.solve(g_nn, qn.T @ g @ z0)


def critical_force(structure: Structure, sigma: Any, *, damped: bool | None = None
                   ) -> np.ndarray:
    """Critical force level a_cr(σ) per constrained coordinate: the linear response reaches
    the nearer stop of coordinate j when a = a_cr,j = gap_j / |Z_j(a = 1)|.

    For the paper's blade (gap 1, a = f) this is f_cr = f/|Y| of
    :func:`tunedimpact.analysis.linear.critical_force`.

    Parameters
    ----------
    structure : Structure
        With at least one constrained coordinate.
    sigma : float or array_like
        σ ≥ 0.
    damped : bool, optional
        None (default): the amplitudes with the structure's own damping (undamped ones when
        it has none), the rule of :func:`tunedimpact.analysis.linear.critical_force`. True: damped
        (:func:`complex_amplitudes`). False: undamped (:func:`steady_state`), whatever the
        damping.

    Returns
    -------
    ndarray, shape ``sigma.shape + (N_constrained,)``
        a_cr ≥ 0 (in the forcing amplitude's unit), in the order of ``structure.stops``;
        0 at an undamped resonance or where 0 is not between the stops, inf where Z_j ≡ 0.
    """
    if not structure.stops:
        raise ParameterError("stops", (), "at least one constrained coordinate")
    if damped is None:
        damped = structure.is_damped
    z = (complex_amplitudes if damped else steady_state)(structure, sigma, amplitude=1.0)
    co = list(structure.constrained)
    gaps = np.array([max(st.gap, 0.0) for st in structure.stops])
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(gaps > 0, gaps / np.abs(z[..., co]), 0.0)


def locked_response(structure: Structure, sigma: Any, *, zeta: float | None = None,
                    amplitude: float | None = None) -> np.ndarray:
    """Complex amplitudes of the free coordinates with every constrained one held at 0.

    The locked reference (the paper's blade with the absorber locked, Section 3.1):
    (K_ff − ω²M_ff + iωC_ff) Z_f = aF_f on the free coordinates f.

    Parameters
    ----------
    structure : Structure
        With at least one constrained and one free coordinate.
    sigma : float or array_like
        σ ≥ 0.
    zeta : float, optional
        Modal damping ratio ζ in [0, 1) given to every mode of the locked subsystem.
        Default: the structure's first modal ratio ζ₁ (as the paper's reference), or the
        restriction C_ff of a given damping matrix.
    amplitude : float, optional
        Force level a ≥ 0 (default the structure's).

    Returns
    -------
    ndarray of complex, shape ``sigma.shape + (N_free,)``
        For the paper, X_ref of :func:`tunedimpact.analysis.linear.locked_response`.
    """
    from ..structures.parameters import modal_damping_matrix

    fr, _ = _split(structure)
    a = structure.forcing.amplitude if amplitude is None else check_range(
        "amplitude", amplitude, 0.0)
    sig = check_sigma(sigma)
    w = structure.forcing.order * sig
    m = structure.mass[np.ix_(fr, fr)]
    k = structure.stiffness(sig)[..., fr, :][..., :, fr]
    dyn = (k - (w * w)[..., None, None] * m).astype(complex)
    if zeta is not None or structure.damping is None:
        z = (structure.modal_damping[0] if structure.modal_damping else 0.0) if zeta is None \
            else check_range("zeta", zeta, 0.0, 1.0, hi_open=True)
        if z:
            wl, phi = mass_normalised_modes(m, k)
            dyn += 1j * w[..., None, None] * modal_damping_matrix(m, wl, phi, [z] * len(fr))
    else:
        dyn += 1j * w[..., None, None] * structure.damping[np.ix_(fr, fr)]
    f = structure.forcing.complex_shape[fr]
    with np.errstate(divide="ignore", invalid="ignore"):
        return a * _solve(dyn, np.broadcast_to(f, dyn.shape[:-1]))
