"""Impacting periodic orbits: symmetric ones from the matching conditions, any other by Newton.

Every function takes the paper's :class:`~tunedimpact.structures.parameters.Parameters` or a
:class:`~tunedimpact.structures.Structure`. For symmetric orbits only the σ-only step differs
(:class:`_Batch`: the closed form below for Parameters,
:func:`tunedimpact.analysis.structural_orbits.structure_batch` for a structure, whose module notes say
why the paper keeps its own); the quadratic, the flight checks and extrema, the saltation
matrices, multipliers and the stable/neutral rule are one code for both, and so are the
shooting (:func:`periodic_orbit`, :func:`follow_branch`, :func:`bifurcating_orbit`) and
:func:`locate_bifurcations`. :func:`periodic_orbit`, :func:`saltation_matrix` and
:func:`impact_lyapunov_exponent` also take a :class:`~tunedimpact.structures.LinearSystem` with
any number of constraints (an impact sequence then says which constraint each impact hits).
The pieces other analyses (continuation, operating maps) build on are public:
:func:`symmetric_batch` (the σ-only work), :func:`matching_conditions` (H, r alone, for Newton
iterations), :func:`batch_matching`, :func:`orbit_checks` (the checks and multipliers of
given orbits), :func:`classify_multiplier`, and for the shooting :func:`flight_model`,
:func:`impact_surfaces` and :func:`shooting_residual` (its ``wrap`` permutation closes the
sequence on a symmetry image of the first impact: the travelling waves' one-interval map).

Symmetric orbits (paper Section 4)
----------------------------------
Start just after an impact at y = +1 at time τ₀ with state s₀ = (x₀, 1, ẋ₀, ẏ₀), fly for
Δ = N·T/2 (T = 2π/(nσ), N odd) and impact at y = −1. With the impact law in its general form
z'⁺ = z'⁻ − (1+e) ẏ⁻ u (u = :func:`tunedimpact.structures.parameters.impact_direction`, so the pivot law works
too) the orbit is symmetric when the state just after that impact is −s₀. Calling v = ẏ⁻ the
absorber velocity just before it, the post-impact absorber velocity is −ev, hence ẏ₀ = e v,
and the conditions read

    Φ s₀ + P₁ u = (−x₀, −1, −ẋ₀ + (1+e) u_x v, v),      s₀ = (x₀, 1, ẋ₀, e v),

with Φ = e^{AΔ} and P₁ = −(I + Φ)[Re S, −Im S] the forced part per unit force
(s_p(τ) = f Re(S e^{inστ})), u = f (cos nστ₀, sin nστ₀). Written with v rather than ẏ₀ the
system stays regular at e = 0, where ẏ₀ = 0: the absorber leaves the stop with zero relative
velocity (which is physical only if its acceleration points inwards, checked below).

These are four equations H ξ = r, linear in ξ = (x₀, ẋ₀, v, f cos nστ₀, f sin nστ₀) with H and
r independent of the force level f — the paper's linearity. Eliminating: the solution set is
the line ξ = ξ_p + λk (k spanning the null space of H, from the cofactors of H; ξ_p solves
the 4×4 system left when the unknown with the largest |k_j| is set to zero), i.e. all four
linear unknowns expressed through one free parameter exactly as in the paper's elimination,
with the free unknown chosen per σ for conditioning.
The last condition cos² + sin² = 1 becomes the single quadratic

    |k_u|² λ² + 2 (ξ_p,u · k_u) λ + |ξ_p,u|² − f² = 0,

so every symmetric orbit is found: none, or two (both roots), each with its phase
nστ₀ = atan2(sin, cos) in the right quadrant. The discriminant is D₀ + |k_u|² f²: only the
last step depends on f, and σ-only work is shared by all force levels.

Non-penetration (Eq. 16) uses the guaranteed crossing search of :mod:`tunedimpact.engine.flight`,
peaks the zeros of ẋ and ẏ (:mod:`tunedimpact.analysis._orbitscan`).

Stability: monodromy with saltation
-----------------------------------
For the flow s' = F(s, τ), an impact on h(s) = y ± 1 = 0 with reset s⁺ = R s⁻ (R = I − (1+e)
U e_ẏᵀ, U = (0, 0, u_x, 1)), the linearised jump of a perturbation measured at a fixed time is

    S = R + (F⁺ − R F⁻) ∇hᵀ / (∇h · F⁻),   F⁻ = F(s⁻, τ_i),  F⁺ = F(R s⁻, τ_i),  ∇h·F⁻ = ẏ⁻.

The vector field depends on time through the forcing, but the surface and the reset do not,
so in the extended phase space (s, τ) with τ' = 1 the time row drops out and the formula is
the autonomous one with F evaluated at the impact time. For a general gap h = c·z − b of a
system with several constraints ∇h = (c, 0), ∇h·F⁻ = c·z'⁻ and R = I − (1+e)(0, U)(0, c)ᵀ
(docs/theory.md, "Orbits with several constraints"). The monodromy matrix of a cycle is
M = Π S_i Φ(Δ_i); for the symmetric orbit both impacts give the same S (the flow is odd under
s → −s, τ → τ + T/2), so M = K², K = −SΦ, and the Floquet multipliers are μ = κ² with κ the
eigenvalues of the half map K. κ = +1: fold; κ = −1 (μ = +1 without a fold): symmetry breaking
(an asymmetric orbit branches off); κ = ±i (μ = −1): period doubling; complex κ on the unit
circle otherwise: Neimark–Sacker.

Neutral orbits. With e = 1 and no damping the map is conservative: the multipliers come in
reciprocal pairs and an elliptic orbit has all of them on the unit circle, |μ| = 1 to
round-off (1e-15), so "inside" or "outside" would be decided by the last bit and differ
between the two impact laws. Such an orbit is reported as *neutral*, neither stable nor
unstable. The test is | |μ|max − 1 | ≤ tol with tol = 16 ε ‖K‖₂ cond(V) per unit |κ|² (V
the eigenvectors of K, ε the machine epsilon): by Bauer–Fike an error δK moves an eigenvalue
by at most cond(V)‖δK‖, and ‖δK‖ ≲ a few ε‖K‖ covers forming K (a product of three matrices)
and the QR iteration; the factor 2 of μ = κ² is included. Errors in the orbit itself do not
move the multipliers off the circle (the map stays conservative at a nearby point). On the
paper's set with e = 1 the measured | |μ| − 1 | of elliptic orbits stays below 4 % of
ε‖K‖cond(V), and every other orbit is ≥ 0.18 away from 1, so the test separates them with a
wide margin; with e < 1 or damping |μ| < 1 by far more than tol. The tolerance is only
computed where | |μ|max − 1 | < 1e-6 (elsewhere the verdict cannot change), so the
eigenvector solve costs nothing on ordinary grids.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import xarray as xr

from .._labels import cf_attrs, cf_variable
from ..engine.flight import EXIT_NONE, MAX_STEPS, FlightModel, first_crossing_kernel
from ..structures import LinearSystem
from ..structures.parameters import (
    ParameterError,
    Parameters,
    check_range,
    check_sigma,
    damping_matrix,
    impact_direction,
    mass_matrix,
    modes,
    stiffness_matrix,
)
from ._orbitscan import no_interior_crossing, scan_flights, stationary_points

__all__ = [
    "BIFURCATION_KINDS",
    "Orbit",
    "SymmetricBatch",
    "SymmetricOrbit",
    "batch_matching",
    "bifurcating_orbit",
    "bifurcations_dataset",
    "check_period",
    "classify_multiplier",
    "flight_model",
    "follow_branch",
    "impact_lyapunov_exponent",
    "impact_surfaces",
    "locate_bifurcations",
    "matching_conditions",
    "orbit_checks",
    "orbit_curve",
    "periodic_orbit",
    "response_curve",
    "saltation_matrix",
    "shooting_residual",
    "symmetric_batch",
    "symmetric_orbit_arrays",
    "symmetric_orbits",
]

BIFURCATION_KINDS = (
    "grazing_saddle_node",  # zero-velocity impact: the orbit meets the linear response, |Y| = 1
    "grazing_loop",  # an interior loop of y touches a stop (Fig. 9c, e)
    "fold",  # two symmetric orbits merge (κ = +1)
    "symmetry_breaking",  # κ = −1, μ = +1: an asymmetric pair branches off
    "period_doubling",  # κ = ±i, μ = −1
    "neimark_sacker",  # complex μ pair leaves the unit circle
)

_MAX_ZEROS = 64


def check_period(period: Any) -> int:
    """Validate the period N of symmetric orbits (flights of N·T/2).

    Parameters
    ----------
    period : int
        Odd N ≥ 1.

    Returns
    -------
    int
    """
    if isinstance(period, bool) or not isinstance(period, int | np.integer):
        raise ParameterError("period", period, "an odd positive integer (N half-periods)")
    n = int(period)
    if n < 1 or n % 2 == 0:
        raise ParameterError(
            "period", period,
            "an odd positive integer: for even N the forcing is not odd under the half-cycle "
            "shift, so the matching conditions give no periodic orbit (use periodic_orbit)",
        )
    return n


# ---------------------------------------------------------------------------------------
# σ-only work, stacked over σ
# ---------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True, eq=False)
class _Batch:
    """Everything that depends on σ but not on the force level, for K speeds at once.

    Two builders fill it: :func:`_batch` for the paper's :class:`Parameters` (closed-form
    modal transition and the cofactor elimination) and
    :func:`tunedimpact.analysis.structural_orbits.structure_batch` for any symmetric structure
    (eigen-decomposition of A and the SVD). Everything after it — the quadratic, the flight
    checks and extrema, the saltation matrices and multipliers, the stability flags — is
    the one code of this module. Unknowns ξ = (z₀ without z_j, z'₀ without z'_j, v,
    a cos ωτ₀, a sin ωτ₀); for the paper (x₀, ẋ₀, v, f cos, f sin).
    """

    sigma: np.ndarray  # (K,)
    period: int
    omega: np.ndarray  # (K,) forcing frequency nσ
    span: np.ndarray  # (K,) Δ = Nπ/(nσ)
    trans: np.ndarray  # (K, 2N, 2N) Φ(Δ)
    amat: np.ndarray  # (K, 2N, 2N) state matrix A
    bf: np.ndarray  # (2N,) complex: the field is A s + a Re(bf e^{iωτ})
    sh: np.ndarray  # (K, 2N) complex: forced response s_p = Re(a sh e^{iωτ})
    lam: np.ndarray  # (K, m) complex flight exponents
    coef: np.ndarray  # (K, m, 2N) complex: amplitudes c = coef (s₀ − s_p(τ₀)) of a flight
    shape: np.ndarray  # (K, N, m) complex: z_i(τ) − z_p,i = Re Σ_k shape_ik c_k e^{λ_k(τ−τ₀)}
    rmat: np.ndarray  # (2N, 2N) impact reset R
    direction: np.ndarray  # (N,) impact direction u, u_j = 1
    stop: int  # j, the constrained coordinate
    gap: float  # b, stops at ±b
    restitution: float
    a_s: np.ndarray  # (2N, 2N+1): s₀ = a_s ξ + b_s
    b_s: np.ndarray  # (2N,)
    xi_p: np.ndarray  # (K, 2N+1) a solution of H ξ = r
    null: np.ndarray  # (K, 2N+1) null vector of H
    qa: np.ndarray  # (K,) |k_u|²
    qb: np.ndarray  # (K,) ξ_p,u · k_u
    qc: np.ndarray  # (K,) |ξ_p,u|²
    regular: np.ndarray  # (K,) bool, H has full rank to working accuracy
    params: Parameters | None = None  # the paper's parameters (closed-form batch only)
    zh: np.ndarray | None = None  # (K, 2) complex, paper: z_p = Re(f zh e^{iωτ})

    @property
    def ndof(self) -> int:
        return self.direction.shape[0]

    @property
    def iv(self) -> int:
        """Index of v in ξ."""
        return 2 * self.ndof - 2


def _layout(n: int, j: int, b: float, e: float) -> tuple[np.ndarray, np.ndarray]:
    """(a_s, b_s) of s₀ = a_s ξ + b_s: z_j = b, z'_j = e v, the others free in ξ."""
    a_s = np.zeros((2 * n, 2 * n + 1))
    for c, i in enumerate(i for i in range(n) if i != j):
        a_s[i, c] = 1.0
        a_s[n + i, n - 1 + c] = 1.0
    a_s[n + j, 2 * n - 2] = e
    b_s = np.zeros(2 * n)
    b_s[j] = b
    return a_s, b_s


def _reset_matrix(restitution: float, direction: np.ndarray, stop: int) -> np.ndarray:
    """R of z'⁺ = z'⁻ − (1+e) z'_j⁻ u on the state (z, z')."""
    n = direction.shape[0]
    uvec = np.concatenate([np.zeros(n), direction])
    return np.eye(2 * n) - (1.0 + restitution) * np.outer(uvec, np.eye(2 * n)[n + stop])


def _constraint_reset(con: Any, n: int) -> np.ndarray:
    """R of z'⁺ = z'⁻ − (1+e)(c·z'⁻) U for one :class:`~tunedimpact.structures.Constraint`.

    For a coordinate stop (c = e_j) this is :func:`_reset_matrix` itself (the same numbers).
    """
    u = np.asarray(con.direction, dtype=float)
    j = con.coordinate
    if j >= 0:
        return _reset_matrix(con.restitution, u, j)
    uvec = np.concatenate([np.zeros(n), u])
    cvec = np.concatenate([np.zeros(n), np.asarray(con.normal, dtype=float)])
    return np.eye(2 * n) - (1.0 + con.restitution) * np.outer(uvec, cvec)


def _paper_flight(p: Parameters, sig: np.ndarray, period: int):
    """The closed-form flight of the paper's model at speeds ``sig``: modes, exponents,
    Φ(Δ) and the forced response (the part of :func:`_batch` the matching conditions need)."""
    w, phi = modes(p, sig)  # (K,2), (K,2,2)
    zeta = np.asarray(p.damping)
    lam = -zeta * w + 1j * w * np.sqrt(1.0 - zeta**2)
    m = mass_matrix(p)
    phitm = np.swapaxes(phi, -1, -2) @ m
    omega = p.order * sig
    span = period * np.pi / omega
    # Harmonic response per unit force, mode by mode (modal damping: diagonal).
    g = phi[:, 0, :]  # Φᵀ(1, 0)
    h = g / (w**2 - omega[:, None] ** 2 + 2j * zeta * w * omega[:, None])
    zh = np.einsum("kij,kj->ki", phi, h)
    # Φ(Δ) in closed form: each mode's 2x2 real transition from G = e^{λΔ}/(λ − λ̄).
    gg = np.exp(lam * span[:, None]) / (lam - lam.conj())
    a11 = -2.0 * (gg * lam.conj()).real
    a12 = 2.0 * gg.real
    a21 = -2.0 * np.abs(lam) ** 2 * gg.real
    a22 = 2.0 * (gg * lam).real
    trans = np.empty((sig.size, 4, 4))
    for (r, c), blk in {(0, 0): a11, (0, 1): a12, (1, 0): a21, (1, 1): a22}.items():
        trans[:, 2 * r:2 * r + 2, 2 * c:2 * c + 2] = np.einsum("kij,kj,kjl->kil", phi, blk, phitm)
    sh = np.concatenate([zh, 1j * omega[:, None] * zh], axis=1)  # S, (K, 4)
    return w, phi, zeta, lam, m, phitm, omega, span, zh, trans, sh


def _batch(p: Parameters, sigma: np.ndarray, period: int) -> _Batch:
    sig = np.atleast_1d(check_sigma(sigma, positive=True)).astype(float).ravel()
    e = p.restitution
    _, phi, _, lam, m, phitm, omega, span, zh, trans, sh = _paper_flight(p, sig, period)
    # N odd: s_p(τ₀ + Δ) = −s_p(τ₀), so s(τ₀+Δ) = Φ s₀ − (I + Φ) s_p(τ₀).
    ipf = np.eye(4) + trans
    p1 = np.stack([-np.einsum("kij,kj->ki", ipf, sh.real),
                   np.einsum("kij,kj->ki", ipf, sh.imag)], axis=-1)  # (K, 4, 2)
    ux = impact_direction(p)[0]
    hm = np.zeros((sig.size, 4, 5))
    hm[:, :, 0] = trans[:, :, 0]
    hm[:, 0, 0] += 1.0
    hm[:, :, 1] = trans[:, :, 2]
    hm[:, 2, 1] += 1.0
    hm[:, :, 2] = e * trans[:, :, 3]
    hm[:, 2, 2] -= (1.0 + e) * ux
    hm[:, 3, 2] -= 1.0
    hm[:, :, 3:5] = p1
    rhs = -trans[:, :, 1]
    rhs[:, 1] -= 1.0
    # Null vector by cofactors (generalised cross product of the four rows of H), then the
    # paper's elimination with the best-conditioned choice of the free unknown: drop the
    # column j with the largest |k_j| and solve the remaining 4x4 system (ξ_j = 0).
    cols = np.array([[c for c in range(5) if c != j] for j in range(5)])
    minors = np.linalg.det(np.moveaxis(hm[:, :, cols], 2, 1))  # (K, 5)
    null = minors * np.array([1.0, -1.0, 1.0, -1.0, 1.0])
    bound = np.prod(np.linalg.norm(hm, axis=2), axis=1)  # Hadamard bound on each minor
    knorm = np.linalg.norm(null, axis=1)
    regular = knorm > 1e-13 * bound
    null = null / np.where(knorm > 0, knorm, 1.0)[:, None]
    jfree = np.argmax(np.abs(null), axis=1)
    sub = np.take_along_axis(hm, cols[jfree][:, None, :], axis=2)  # (K, 4, 4)
    sub = np.where(regular[:, None, None], sub, np.eye(4))
    sol = np.linalg.solve(sub, rhs[..., None])[..., 0]
    xi_p = np.zeros((sig.size, 5))
    np.put_along_axis(xi_p, cols[jfree], sol, axis=1)
    ku, pu = null[:, 3:5], xi_p[:, 3:5]
    mi = np.linalg.inv(m)
    amat = np.zeros((sig.size, 4, 4))
    amat[:, :2, 2:] = np.eye(2)
    amat[:, 2:, :2] = -(mi @ stiffness_matrix(p, sig))
    amat[:, 2:, 2:] = -(mi @ damping_matrix(p, sig))
    bf = np.zeros(4, dtype=complex)
    bf[2:] = mi[:, 0]
    # Modal amplitudes of a flight: c = ((η̇ − λ̄η)/(λ − λ̄)), η = ΦᵀM z, and z = 2 Re Σ φ c e^{λτ}.
    inv = 1.0 / (lam - lam.conj())
    coef = np.concatenate([(-lam.conj() * inv)[..., None] * phitm, inv[..., None] * phitm],
                          axis=-1)
    u = impact_direction(p)
    a_s, b_s = _layout(2, 1, 1.0, e)
    return _Batch(
        sigma=sig, period=period, omega=omega, span=span, trans=trans, amat=amat, bf=bf,
        sh=sh, lam=lam, coef=coef, shape=2.0 * phi + 0j, rmat=_reset_matrix(e, u, 1),
        direction=u, stop=1, gap=1.0, restitution=e, a_s=a_s, b_s=b_s, xi_p=xi_p, null=null,
        qa=np.einsum("ki,ki->k", ku, ku), qb=np.einsum("ki,ki->k", pu, ku),
        qc=np.einsum("ki,ki->k", pu, pu), regular=regular, params=p, zh=zh,
    )


# ---------------------------------------------------------------------------------------
# force-level work: the quadratic, then checks and multipliers for every root
# ---------------------------------------------------------------------------------------
def _roots(b: _Batch, forces: np.ndarray) -> dict[str, np.ndarray]:
    """Both roots of the quadratic for every (σ, f); arrays of shape (K, F, 2), NaN if none."""
    f2 = forces[None, :] ** 2
    qa, qb = b.qa[:, None], b.qb[:, None]
    qc = b.qc[:, None] - f2
    disc = qb**2 - qa * qc
    ok = (disc >= 0.0) & b.regular[:, None] & (qa > 0.0)
    sq = np.sqrt(np.where(ok, disc, np.nan))
    # Cancellation-free pair: q = −(b + sign(b)√D), roots q/a and c/q.
    qq = -(qb + np.copysign(sq, qb))
    with np.errstate(divide="ignore", invalid="ignore"):
        r1 = qq / qa
        r2 = np.where(qq != 0.0, qc / qq, r1)
    lamr = np.stack([r1, r2], axis=-1)  # (K, F, 2)
    xi = b.xi_p[:, None, None, :] + lamr[..., None] * b.null[:, None, None, :]
    # Branch 0: the larger impact speed (more negative v); continuous through σ.
    iv = b.iv
    order = np.argsort(np.where(np.isnan(xi[..., iv]), np.inf, xi[..., iv]), axis=-1)
    xi = np.take_along_axis(xi, order[..., None], axis=-2)
    phase = np.mod(np.arctan2(xi[..., -1], xi[..., -2]), 2.0 * np.pi)
    return {
        "state0": np.einsum("ij,kfbj->kfbi", b.a_s, xi) + b.b_s, "v": xi[..., iv],
        "phase": phase, "disc": disc / np.maximum(qa, 1e-300),
    }


def _flight_coefficients(b: _Batch, forces: np.ndarray, r: dict[str, np.ndarray]):
    """Exponential-sum coefficients of every coordinate on each first half flight.

    Returns d (K, F, 2, N, m), referenced to τ₀, and the harmonic coefficients p
    (K, F, 2, N): z_i(τ) = Re Σ_k d_ik e^{λ_k(τ−τ₀)} + Re(p_i e^{iωτ}).
    """
    return _flight_terms(b, np.broadcast_to(forces[None, :, None], r["v"].shape), r)


def _flight_terms(b: _Batch, fk: np.ndarray, r: dict[str, np.ndarray]):
    """:func:`_flight_coefficients` with the force level ``fk`` given per orbit (shape of v)."""
    f = fk[..., None]
    eph = np.exp(1j * r["phase"])[..., None]  # (K,F,2,1)
    sh = b.sh[:, None, None, :]
    sp = (f * sh * eph).real
    c = np.einsum("kmi,kfbi->kfbm", b.coef, r["state0"] - sp)
    d = b.shape[:, None, None] * c[..., None, :]
    n = b.ndof
    p = np.broadcast_to(f * sh[..., :n], d.shape[:-1])
    return d, p


def _saltation(amat: np.ndarray, rmat: np.ndarray, stop: int, force: np.ndarray,
               s_minus: np.ndarray, normal: np.ndarray | None = None) -> np.ndarray:
    """S = R + (F⁺ − R F⁻) e_jᵀ / z'_j⁻, batched over the leading axes.

    F∓ = A s∓ + ``force`` (the forcing term of the field at the impact time), s⁺ = R s⁻.
    With ``normal`` = c (N,) the surface is the gap c·z = b instead of z_j = b:
    S = R + (F⁺ − R F⁻)(c, 0)ᵀ / (c·z'⁻) (``stop`` is then unused).
    """
    n = s_minus.shape[-1] // 2
    f_minus = np.einsum("...ij,...j->...i", amat, s_minus) + force
    s_plus = s_minus @ rmat.T
    f_plus = np.einsum("...ij,...j->...i", amat, s_plus) + force
    if normal is None:
        rate = s_minus[..., n + stop:n + stop + 1]
    else:
        rate = (s_minus[..., n:] @ normal)[..., None]
    with np.errstate(divide="ignore", invalid="ignore"):
        col = (f_plus - f_minus @ rmat.T) / rate
    salt = np.broadcast_to(rmat, (*s_minus.shape[:-1], 2 * n, 2 * n)).copy()
    if normal is None:
        salt[..., :, stop] += col
    else:
        salt[..., :, :n] += col[..., :, None] * normal
    return salt


def _multipliers(b: _Batch, forces: np.ndarray, r: dict[str, np.ndarray], which: np.ndarray):
    """Eigenvalues κ of the half map K = −SΦ(Δ), shape (K, F, 2, 2N), where ``which``."""
    return _half_maps(b, np.broadcast_to(forces[None, :, None], r["v"].shape), r, which)


def _half_maps(b: _Batch, f: np.ndarray, r: dict[str, np.ndarray], which: np.ndarray):
    """:func:`_multipliers` with the force level ``f`` given per orbit (shape of v)."""
    n, j, e = b.ndof, b.stop, b.restitution
    v = r["v"]
    # The state just before the impact at −b: (−z₀, −z'₀ + (1+e) v u), z'_j⁻ = v.
    s_minus = -r["state0"]
    s_minus[..., n:] += ((1.0 + e) * v)[..., None] * b.direction
    s_minus[..., n + j] = v
    # Forcing at the impact τ₀ + Δ: ω(τ₀ + Δ) = phase + Nπ, N odd.
    force = -(f[..., None] * (b.bf * np.exp(1j * r["phase"])[..., None])).real
    salt = _saltation(b.amat[:, None, None], b.rmat, j, force, s_minus)
    kmat = -(salt @ b.trans[:, None, None])
    good = which & np.isfinite(kmat).all(axis=(-1, -2))
    kap = np.full(v.shape + (2 * n,), np.nan + 0j)
    if good.any():
        kap[good] = np.linalg.eigvals(kmat[good])
    return kap, kmat


#: Constant C of the neutral test | |μ| − 1 | ≤ C ε ‖K‖₂ cond(V) (module notes).
NEUTRAL_FACTOR = 16.0
#: Only orbits with | |μ|max − 1 | below this get the (eigenvector) tolerance computed.
_NEAR_UNIT = 1e-6


def multiplier_tolerance(mats: np.ndarray, power: int = 1) -> np.ndarray:
    """Accuracy of the computed multiplier moduli of (a stack of) matrices, for the neutral test.

    Parameters
    ----------
    mats : ndarray (..., m, m)
        Finite matrices whose eigenvalues (raised to ``power``) are the multipliers.
    power : int
        1 for the monodromy matrix itself, 2 for the half map K (μ = κ²).

    Returns
    -------
    ndarray (...)
        C·power·ε‖A‖₂ cond(V)/2 (C = ``NEUTRAL_FACTOR`` for power 2; dimensionless, ≥ 0;
        ``inf`` for a numerically defective matrix, whose eigenvalues have no such bound).
    """
    mats = np.asarray(mats, dtype=float)
    if mats.size == 0:
        return np.zeros(mats.shape[:-2])
    _, vecs = np.linalg.eig(mats)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        cond = np.linalg.cond(vecs)
    norm = np.linalg.norm(mats, ord=2, axis=(-2, -1))
    tol = 0.5 * power * NEUTRAL_FACTOR * np.finfo(float).eps * norm * cond
    return np.where(np.isfinite(tol), tol, np.inf)


def _stability_flags(max_mult: np.ndarray, mats: np.ndarray, power: int):
    """(stable, neutral, tol) from the largest multiplier modulus and its matrices."""
    tol = np.zeros(max_mult.shape)
    near = np.abs(max_mult - 1.0) < _NEAR_UNIT  # False where NaN
    if near.any():
        tol[near] = multiplier_tolerance(mats[near], power)
    neutral = near & (np.abs(max_mult - 1.0) <= tol)
    stable = (max_mult < 1.0) & ~neutral
    return stable, neutral, tol


def _evaluate(b: _Batch, forces: np.ndarray, *, stability: bool = True) -> dict[str, np.ndarray]:
    """All orbit quantities for K speeds × F forces × 2 roots."""
    r = _roots(b, forces)
    return _checks(b, np.broadcast_to(forces[None, :, None], r["v"].shape), r, stability)


def _checks(b: _Batch, fk: np.ndarray, r: dict[str, np.ndarray], stability: bool,
            flights: bool = True, flags: bool = True) -> dict[str, np.ndarray]:
    """Flight checks, extrema and multipliers of the orbits ``r`` (arrays of shape (K, …)),
    the force level ``fk`` per orbit; ``flights=False`` skips the flight scan,
    ``flags=False`` the stable/neutral flags (the multipliers are still computed)."""
    d, pc = _flight_terms(b, fk, r)
    shape = r["v"].shape
    n, j, gap = b.ndof, b.stop, b.gap
    t0 = r["phase"] / b.omega[:, None, None]
    t1 = t0 + b.span[:, None, None]
    om = np.broadcast_to(b.omega[:, None, None], shape)
    exists = np.isfinite(r["v"])
    # A root with v ≥ 0 arrives at the stop from outside: it is not a motion of the system,
    # so its flight is not scanned and its multipliers are not computed (left NaN).
    sign_ok = exists & (r["v"] < 0.0)
    size = sign_ok.size
    sel = np.nonzero(sign_ok.ravel())[0]
    interior = np.zeros(size, dtype=np.int8)
    peak = np.full((size, n), np.nan)
    loop = np.full(size, np.nan)
    loop_t = np.full(size, np.nan)
    if sel.size and flights:
        m = b.lam.shape[-1]
        lam = np.broadcast_to(b.lam[:, None, None, :], shape + (m,))
        flat = lambda a, *tail: np.ascontiguousarray(a.reshape((size, *tail))[sel])
        # The scan works on the constrained coordinate scaled to stops at ±1.
        dy, py = flat(d[..., j, :], m) / gap, flat(pc[..., j]) / gap
        free = [i for i in range(n) if i != j]
        for c, i in enumerate(free or [j]):
            res = scan_flights(flat(d[..., i, :], m), dy, flat(lam, m), flat(pc[..., i]), py,
                               flat(om), flat(t0), flat(t1), _MAX_ZEROS)
            if i != j:
                peak[sel, i] = res[1]
            if c == 0:
                interior[sel], loop[sel], loop_t[sel] = res[0], gap * res[2], res[3]
        peak[sel, j] = gap * np.maximum(1.0, loop[sel] / gap)
    out = dict(r)
    out.update(
        t0=t0, exists=exists, sign_ok=sign_ok,
        physical=sign_ok & (interior.reshape(shape) == 1),
        peak=peak.reshape(shape + (n,)), loop=loop.reshape(shape),
        loop_t=loop_t.reshape(shape),
    )
    if b.params is not None:  # the paper's names
        s0 = r["state0"]
        out.update(x0=s0[..., 0], xdot0=s0[..., 2], ydot0=s0[..., 3], peak_x=out["peak"][..., 0],
                   peak_y=out["peak"][..., 1], loop_y=out["loop"])
    if stability:
        kap, kmat = _half_maps(b, fk, r, sign_ok)
        # Sort by modulus, largest first, so multipliers[..., 0] decides stability.
        idx = np.argsort(-np.nan_to_num(np.abs(kap), nan=-1.0), axis=-1)
        kap = np.take_along_axis(kap, idx, axis=-1)
        out["kappa"] = kap
        out["half_map"] = kmat
        out["multipliers"] = kap**2
        out["max_multiplier"] = np.abs(kap[..., 0]) ** 2
        if flags:
            stable, neutral, tol = _stability_flags(out["max_multiplier"], kmat, 2)
            out["stable"] = exists & stable
            out["neutral"] = exists & neutral
            out["multiplier_tol"] = tol
    return out


# ---------------------------------------------------------------------------------------
# public hooks: the pieces the continuation and operating maps build on
# ---------------------------------------------------------------------------------------
#: The σ-only work of the symmetric orbits for K speeds (see :func:`symmetric_batch`).
SymmetricBatch = _Batch


def symmetric_batch(system: Parameters | Any, sigma: Any, period: int = 1) -> _Batch:
    """The σ-only work of the symmetric orbits of a system, for every speed at once.

    Parameters
    ----------
    system : Parameters or Structure
        The paper's parameters (μ > 0) or a structure with the half-period symmetry.
    sigma : array_like
        Rotor speeds σ > 0, shape (K,).
    period : int
        Odd N (flights of N·T/2).

    Returns
    -------
    SymmetricBatch
        Φ(Δ), the forced response, the flight eigen-decomposition and the null space of
        the matching conditions at every σ: the input of :func:`orbit_checks` and
        :func:`batch_matching`. The same numbers as :func:`symmetric_orbit_arrays` uses.
    """
    make_batch, _, _ = _system_batch(system)
    sig = np.atleast_1d(check_sigma(sigma, positive=True)).astype(float).ravel()
    return make_batch(sig, check_period(period))


def _stacked_matching(trans, sh, a_s, b_s, direction, e):
    n = direction.shape[0]
    a_t = -a_s.copy()
    a_t[n:, 2 * n - 2] += (1.0 + e) * direction
    hm = trans @ a_s - a_t
    ipf = np.eye(2 * n) + trans
    hm[:, :, 2 * n - 1] += -(ipf @ sh.real[..., None])[..., 0]
    hm[:, :, 2 * n] += (ipf @ sh.imag[..., None])[..., 0]
    rhs = -(trans @ b_s) - b_s
    return hm, rhs


def batch_matching(batch: _Batch) -> tuple[np.ndarray, np.ndarray]:
    """The matching conditions H ξ = r at every speed of a batch.

    Parameters
    ----------
    batch : SymmetricBatch
        From :func:`symmetric_batch`.

    Returns
    -------
    H : ndarray (K, 2N, 2N+1)
        Coefficients of ξ = (z₀ without z_j, z'₀ without z'_j, v, a cos ωτ₀, a sin ωτ₀).
    r : ndarray (K, 2N)
        Right-hand sides; H and r do not depend on the force level.
    """
    return _stacked_matching(batch.trans, batch.sh, batch.a_s, batch.b_s, batch.direction,
                             batch.restitution)


def matching_conditions(system: Parameters | Any, sigma: Any, period: int = 1
                        ) -> tuple[np.ndarray, np.ndarray]:
    """The matching conditions H ξ = r of the symmetric orbits at speeds σ, without the rest
    of the σ-only work (the lean evaluation a Newton iteration needs).

    Parameters
    ----------
    system : Parameters or Structure
        As for :func:`symmetric_batch`.
    sigma : array_like
        σ > 0, shape (K,).
    period : int
        Odd N.

    Returns
    -------
    H : ndarray (K, 2N, 2N+1)
    r : ndarray (K, 2N)
        As :func:`batch_matching` of :func:`symmetric_batch` (for the paper's parameters the
        same Φ(Δ) and forced response, the null space and flight data left out).
    """
    if _is_structure(system):
        return batch_matching(symmetric_batch(system, sigma, period))
    system.require_impacting()
    sig = np.atleast_1d(check_sigma(sigma, positive=True)).astype(float).ravel()
    out = _paper_flight(system, sig, check_period(period))
    a_s, b_s = _layout(2, 1, 1.0, system.restitution)
    return _stacked_matching(out[9], out[10], a_s, b_s, impact_direction(system),
                             system.restitution)


def orbit_checks(batch: _Batch, force: Any, state0: Any, v: Any, phase: Any, *,
                 stability: bool = True, flights: bool = True, flags: bool = True
                 ) -> dict[str, np.ndarray]:
    """Flight checks, peaks and multipliers of given symmetric orbits, one per speed of a batch.

    The quantities :func:`symmetric_orbit_arrays` reports for the roots of the matching
    conditions, for orbits given by their state instead (continued ones, say), with the same
    code: non-penetration (Eq. 16) by the guaranteed crossing search, peaks and the interior
    loop from the zeros of the velocities, the half map with saltation, its eigenvalues and
    the stable/neutral rule.

    Parameters
    ----------
    batch : SymmetricBatch
        The σ-only work at K speeds (:func:`symmetric_batch`).
    force : array_like
        Force level (forcing amplitude) of each orbit, shape (K,) or scalar, ≥ 0.
    state0 : array_like (K, 2N)
        State just after the impact at +b.
    v : array_like (K,)
        Constrained velocity just before the impact at −b.
    phase : array_like (K,)
        Forcing phase ωτ₀ at the +b impact (rad).
    stability : bool
        Compute the half map, multipliers and flags.
    flights : bool
        Scan the flights (``physical``, ``peak``, ``loop``); False leaves them unscanned
        (``physical`` False, ``peak``/``loop`` NaN).
    flags : bool
        With ``stability``: also the stable/neutral flags (False: the half map and its
        eigenvalues only, e.g. for a test function on the multipliers).

    Returns
    -------
    dict of ndarray
        Shape (K, …): ``t0``, ``sign_ok``, ``physical``, ``peak`` (K, N), ``loop``,
        ``loop_t``; with ``stability`` also ``kappa`` (K, 2N, largest modulus first),
        ``half_map`` (K, 2N, 2N), ``multipliers``, ``max_multiplier``, ``stable``,
        ``neutral``, ``multiplier_tol``.
    """
    k = batch.sigma.size
    nn = 2 * batch.ndof
    r = {"state0": np.asarray(state0, dtype=float).reshape(k, 1, 1, nn),
         "v": np.asarray(v, dtype=float).reshape(k, 1, 1),
         "phase": np.asarray(phase, dtype=float).reshape(k, 1, 1)}
    fk = np.broadcast_to(np.asarray(force, dtype=float).reshape(-1, 1, 1), (k, 1, 1))
    out = _checks(batch, fk, r, stability, flights, flags)
    return {key: val.reshape((k, *val.shape[3:])) for key, val in out.items()
            if isinstance(val, np.ndarray) and val.ndim >= 3}


def classify_multiplier(kappa: complex) -> str:
    """The bifurcation of the symmetric orbits where the half-map eigenvalue κ is critical.

    Parameters
    ----------
    kappa : complex
        Eigenvalue of the half map K on (or at) the unit circle (μ = κ²).

    Returns
    -------
    str
        ``"fold"`` (κ = +1), ``"symmetry_breaking"`` (κ = −1), ``"period_doubling"``
        (κ = ±i) or ``"neimark_sacker"`` (any other complex κ).
    """
    return _classify(complex(kappa))


# ---------------------------------------------------------------------------------------
# public data types
# ---------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True, eq=False)
class Orbit:
    """A periodic impacting motion described by its impacts.

    Attributes
    ----------
    params : Parameters or None
        The paper's parameters (None for an orbit of a
        :class:`~tunedimpact.structures.Structure`, see ``structure``).
    sigma : float
        Rotor speed σ.
    times : ndarray (k,)
        Impact times τ_i (dimensionless), increasing, within one cycle.
    states : ndarray (k, 2N)
        States (z, z') just *after* each impact ((x, y, ẋ, ẏ) for the paper, y = ±1); the
        constrained coordinate on its stop.
    stops : ndarray (k,) of int
        +1 or −1, the stop hit at each impact.
    periods : int
        Forcing periods per cycle k' (the cycle lasts k'·T, T = 2π/(nσ)).
    multipliers : ndarray (2N,) complex
        Floquet multipliers (eigenvalues of the monodromy matrix over k'·T), largest first.
    physical : bool
        Every flight stays strictly inside the stops (Eq. 16), every impact arrives towards
        its stop and leaves it.
    stable : bool
        All multipliers inside the unit circle by more than their computed accuracy.
    peak_x : float
        max |x| over the cycle (for a structure: of its first free coordinate).
    residual : float
        Max-norm of the periodicity conditions at the solution.
    neutral : bool
        The largest multiplier is on the unit circle to its computed accuracy (e = 1
        undamped elliptic orbits; module notes): neither ``stable`` nor unstable.
    structure : Structure or None
        The structure of an orbit of :func:`periodic_orbit` on a structure (else None).
    constraints : ndarray (k,) of int or None
        Index of the constraint hit at each impact (:func:`periodic_orbit` always sets it;
        None, the symmetric orbits, means constraint 0 throughout).
    linear_system : LinearSystem or None
        The system of an orbit of :func:`periodic_orbit` on a
        :class:`~tunedimpact.structures.LinearSystem` (then ``sigma`` is NaN).
    """

    params: Parameters | None
    sigma: float
    times: np.ndarray
    states: np.ndarray
    stops: np.ndarray
    periods: int
    multipliers: np.ndarray
    physical: bool
    stable: bool
    peak_x: float
    residual: float
    neutral: bool = False
    structure: Any = None
    constraints: np.ndarray | None = None
    linear_system: Any = None

    @property
    def system(self) -> Any:
        """What the orbit belongs to: ``structure`` or ``linear_system`` if set, else
        ``params``."""
        if self.structure is not None:
            return self.structure
        return self.linear_system if self.linear_system is not None else self.params

    @property
    def stability(self) -> str:
        """``"stable"``, ``"neutral"`` or ``"unstable"`` (see ``stable`` and ``neutral``)."""
        return "stable" if self.stable else "neutral" if self.neutral else "unstable"

    @property
    def period_time(self) -> float:
        """Duration of the cycle, k'·2π/(nσ) (k'·2π/ω for a LinearSystem)."""
        if self.linear_system is not None:
            return self.periods * 2.0 * math.pi / self.linear_system.omega
        return self.periods * 2.0 * math.pi / (self.system.order * self.sigma)

    def monodromy(self) -> np.ndarray:
        """Monodromy matrix Π S_i Φ(Δ_i) based just after the first impact (2N×2N)."""
        return _monodromy(_flight_model(self.system, self.sigma), self.times, self.states,
                          self.periods, _orbit_constraints(self))

    def trajectory(self, points: int = 400) -> xr.Dataset:
        """The closed-form motion over one cycle, sampled at ``points`` times per flight."""
        fm = _flight_model(self.system, self.sigma)
        k = len(self.times)
        ts, ss = [], []
        for i in range(k):
            ta = self.times[i]
            tb = self.times[i + 1] if i + 1 < k else self.times[0] + self.period_time
            t = np.linspace(ta, tb, points)
            ts.append(t)
            ss.append(fm.state(ta, self.states[i], t))
        t = np.concatenate(ts)
        s = np.concatenate(ss)
        return _trajectory_dataset(t, s, self)


@dataclasses.dataclass(frozen=True, eq=False)
class SymmetricOrbit(Orbit):
    """A symmetric two-impact orbit of the matching conditions (one root of the quadratic).

    Besides the :class:`Orbit` fields:

    Attributes
    ----------
    period_n : int
        N: each flight lasts N·T/2 (the cycle N·T).
    branch : int
        0 for the root with the larger impact speed |ẏ⁻|, 1 for the other.
    phase : float
        Forcing phase nστ₀ mod 2π (rad) just after the impact at y = +1.
    x0, xdot0, ydot0 : float
        x, ẋ, ẏ just after the impact at y = +1 (ẏ₀ = e ẏ⁻).
    ydot_minus : float
        ẏ⁻, the absorber velocity just before the impact at y = −1 (< 0 when physical).
    sign_ok : bool
        ẏ⁻ < 0 (the orbit arrives at the stop from inside).
    peak_y : float
        max |y| over the cycle (1 for a physical orbit; > 1 shows how far it penetrates).
    loop_y : float
        Largest |y| at an interior stationary point (interior loop), 0 if none.
    kappa : ndarray (4,) complex
        Eigenvalues of the half map (multipliers = kappa²).
    """

    period_n: int = 1
    branch: int = 0
    phase: float = math.nan
    x0: float = math.nan
    xdot0: float = math.nan
    ydot0: float = math.nan
    ydot_minus: float = math.nan
    sign_ok: bool = False
    peak_y: float = math.nan
    loop_y: float = math.nan
    kappa: np.ndarray = dataclasses.field(default_factory=lambda: np.full(4, np.nan + 0j))


def _trajectory_dataset(t: np.ndarray, s: np.ndarray, orbit: Orbit) -> xr.Dataset:
    st = orbit.structure
    if orbit.linear_system is not None:
        n = orbit.linear_system.ndof
        names = [(f"z{i}", f"coordinate z_{i}", "1") for i in range(n)]
        names += [(f"z{i}_dot", f"rate dz_{i}/dτ", "1") for i in range(n)]
        attrs = {"n_constraints": int(orbit.linear_system.n_constraints)}
        tau = cf_attrs("time τ", "1")
    elif st is None:
        names = [("x", "blade angle x = θ/ψ₀", "psi0"), ("y", "absorber angle y = ψ/ψ₀", "psi0"),
                 ("xdot", "blade velocity ẋ", "psi0 omega0"),
                 ("ydot", "absorber velocity ẏ", "psi0 omega0")]
        attrs = dict(orbit.params.to_attrs())
        tau = cf_attrs("time τ = ω₀t", "1/omega0")
    else:
        names = [(nm, nm, un) for nm, un in zip(st.names, st.units, strict=True)]
        names += [(f"{nm}_dot", f"rate d{nm}/dτ", un)
                  for nm, un in zip(st.names, st.units, strict=True)]
        attrs = {k: v for k, v in st.attrs.items() if isinstance(v, str | int | float)}
        tau = cf_attrs("time τ", "1")
    data = {nm: ("tau", s[:, i], cf_attrs(ln, un)) for i, (nm, ln, un) in enumerate(names)}
    attrs.update(sigma=float(orbit.sigma), periods=int(orbit.periods))
    return xr.Dataset(data, coords={"tau": ("tau", t, tau)}, attrs=attrs)


def symmetric_orbit_arrays(
    params: Parameters | Any, sigma: Any, forces: Any, period: int = 1, *, stability: bool = True
) -> dict[str, np.ndarray]:
    """Every symmetric orbit on a σ × force grid as plain arrays (the fast path).

    The σ-only work (modes, e^{AΔ}, the matching system and its null space) is done once for
    all force levels; this is what :func:`response_curve` and the peak-response sweeps use.

    Parameters
    ----------
    params : Parameters or Structure
        μ > 0 (``params.force`` is ignored), or a structure with the half-period symmetry
        (its forcing amplitude is ignored).
    sigma : array_like
        Rotor speeds σ > 0, shape (K,).
    forces : array_like
        Force levels f ≥ 0, shape (F,).
    period : int
        Odd N.
    stability : bool
        Also compute the Floquet multipliers and ``stable``.

    Returns
    -------
    dict of ndarray
        Arrays of shape (K, F, 2) (two roots per point; NaN where a root does not exist):
        ``phase``, ``x0``, ``xdot0``, ``ydot0``, ``v`` (ẏ⁻), ``peak_x``, ``peak_y``,
        ``sign_ok``, ``physical``, ``stable``, ``max_multiplier``, … as in
        :func:`response_curve`; for every system also ``state0`` (…, 2N), ``peak``
        (…, N, max |z_i| per coordinate) and ``loop`` (the constrained coordinate's largest
        interior |z_j|), the paper's names only for Parameters.
    """
    make_batch, _, _ = _system_batch(params)
    fs = np.atleast_1d(np.asarray(forces, dtype=float))
    if fs.ndim != 1 or not np.all(np.isfinite(fs)) or np.any(fs < 0):
        raise ParameterError("forces", fs.tolist()[:4], "a 1-D array of finite f >= 0")
    sig = np.atleast_1d(check_sigma(sigma, positive=True)).astype(float).ravel()
    return _evaluate(make_batch(sig, check_period(period)), fs, stability=stability)


def symmetric_orbits(
    params: Parameters, sigma: Any, period: int = 1, *, force: float | None = None
) -> list[SymmetricOrbit] | list[list[SymmetricOrbit]]:
    """All symmetric two-impact periodic orbits at rotor speed(s) σ (paper Section 4).

    Parameters
    ----------
    params : Parameters
        μ > 0; any impact law, restitution 0 ≤ e ≤ 1 and modal damping.
    sigma : float or array_like
        σ > 0. A scalar gives a list of orbits, an array a list of such lists.
    period : int
        N, odd: each flight lasts N·T/2 (N = 1 is the paper's period-one motion).
    force : float, optional
        Force level f (default ``params.force``).

    Returns
    -------
    list of SymmetricOrbit
        The 0 or 2 roots of the matching conditions, branch 0 first; non-physical ones
        included (see ``physical``).

    Examples
    --------
    >>> p = Parameters(restitution=0.8, force=0.005)
    >>> orbits = symmetric_orbits(p, 0.34)
    >>> [o.branch for o in orbits]
    [0, 1]
    >>> bool(orbits[0].physical and orbits[0].stable)
    True
    """
    params.require_impacting()
    n = check_period(period)
    f = params.force if force is None else check_range("force", force, 0.0)
    scalar = np.ndim(sigma) == 0
    sig = np.atleast_1d(check_sigma(sigma, positive=True)).ravel()
    b = _batch(params, sig, n)
    out = _evaluate(b, np.array([f]))
    result = []
    for k in range(sig.size):
        row = []
        for br in range(2):
            if out["exists"][k, 0, br]:
                row.append(_make_symmetric(params, b, out, k, 0, br, f))
        result.append(row)
    return result[0] if scalar else result


def _make_symmetric(p, b, out, k, j, br, f) -> SymmetricOrbit:
    idx = (k, j, br)
    x0, xd0, v = float(out["x0"][idx]), float(out["xdot0"][idx]), float(out["v"][idx])
    e = p.restitution
    s0 = np.array([x0, 1.0, xd0, e * v])
    t0 = float(out["t0"][idx])
    span = float(b.span[k])
    pf = p if f == p.force else p.replace(force=f)
    kap = out["kappa"][idx]
    return SymmetricOrbit(
        params=pf, sigma=float(b.sigma[k]), times=np.array([t0, t0 + span]),
        states=np.stack([s0, -s0]), stops=np.array([1, -1]), periods=b.period,
        multipliers=kap**2, physical=bool(out["physical"][idx]), stable=bool(out["stable"][idx]),
        neutral=bool(out["neutral"][idx]),
        peak_x=float(out["peak_x"][idx]), residual=_symmetric_residual(b, k, f, x0, xd0, v,
                                                                       float(out["phase"][idx])),
        period_n=b.period, branch=br, phase=float(out["phase"][idx]), x0=x0, xdot0=xd0,
        ydot0=e * v, ydot_minus=v, sign_ok=bool(out["sign_ok"][idx]),
        peak_y=float(out["peak_y"][idx]), loop_y=float(out["loop_y"][idx]), kappa=kap,
    )


def _symmetric_residual(b: _Batch, k, f, x0, xd0, v, phase) -> float:
    xi = np.array([x0, xd0, v, f * math.cos(phase), f * math.sin(phase)])
    hm_rhs = _matching_system(b, k)
    return float(np.max(np.abs(hm_rhs[0] @ xi - hm_rhs[1])))


def _matching_system(b: _Batch, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(H, r) at speed index k, rebuilt from Φ and the null-space data (for residuals)."""
    e = b.restitution
    ux = b.direction[0]
    trans = b.trans[k]
    sh = np.concatenate([b.zh[k], 1j * b.omega[k] * b.zh[k]])
    ipf = np.eye(4) + trans
    p1 = -np.stack([ipf @ sh.real, -(ipf @ sh.imag)], axis=-1)
    hm = np.zeros((4, 5))
    hm[:, 0] = trans[:, 0] + np.eye(4)[0]
    hm[:, 1] = trans[:, 2] + np.eye(4)[2]
    hm[:, 2] = e * trans[:, 3] - (1.0 + e) * ux * np.eye(4)[2] - np.eye(4)[3]
    hm[:, 3:5] = p1
    rhs = -trans[:, 1] - np.eye(4)[1]
    return hm, rhs


# ---------------------------------------------------------------------------------------
# response curves
# ---------------------------------------------------------------------------------------
def _is_structure(system: Any) -> bool:
    from ..structures import Structure

    return isinstance(system, Structure)


def _orbit_grid(make_batch, sigma: Any, forces: Any, several: bool, period: Any,
                stability: bool):
    """Validated grid, forces and periods, and every period's orbits joined on ``branch``.

    ``make_batch(sigma, N)`` is the σ-only work of the system (:class:`_Batch`); the rest is
    the same for the paper's parameters and for any structure.
    """
    sig = np.atleast_1d(check_sigma(sigma, positive=True)).astype(float)
    if sig.ndim != 1:
        raise ParameterError("sigma", sigma, "a one-dimensional grid of speeds")
    fs = np.atleast_1d(np.asarray(forces, dtype=float))
    for fi in fs:
        check_range("force", fi, 0.0)
    periods = [check_period(period)] if np.ndim(period) == 0 else [check_period(q) for q in period]
    parts: dict[str, list[np.ndarray]] = {}
    for n in periods:
        out = _evaluate(make_batch(sig, n), fs, stability=stability)
        for key, val in out.items():
            if key not in ("half_map", "kappa", "disc"):
                parts.setdefault(key, []).append(val)
    cat = {k: np.concatenate(v, axis=2) for k, v in parts.items()}
    return sig, fs, periods, several, cat


def _flag_variables(cat: dict[str, np.ndarray], dims: tuple[str, ...], sign_text: str
                    ) -> dict[str, Any]:
    """The flags and multipliers of a response curve (the same for every system)."""
    data: dict[str, Any] = {}
    for key, ln in (("exists", "root of the matching conditions exists"),
                    ("sign_ok", sign_text),
                    ("physical", "non-penetrating (Eq. 16) and sign conditions"),
                    ("stable", "all Floquet multipliers inside the unit circle"),
                    ("neutral", "largest Floquet multiplier on the unit circle to its "
                                "computed accuracy (neither stable nor unstable)")):
        if key in cat:
            data[key] = cf_variable(cat[key].astype(np.int8), dims, ln)
    if "multipliers" in cat:
        data["max_multiplier"] = cf_variable(cat["max_multiplier"], dims,
                                             "largest Floquet multiplier modulus", "1")
        data["multiplier_tol"] = cf_variable(
            cat["multiplier_tol"], dims, "computed accuracy of max_multiplier for the neutral "
            "test (0 where |max_multiplier - 1| >= 1e-6)", "1")
        data["multiplier_real"] = cf_variable(cat["multipliers"].real, dims + ("multiplier",),
                                              "Floquet multipliers (real part), largest first")
        data["multiplier_imag"] = cf_variable(cat["multipliers"].imag, dims + ("multiplier",),
                                              "Floquet multipliers (imaginary part)")
    return data


def response_curve(
    params: Parameters | Any,
    sigma: Any,
    forces: Any = None,
    *,
    period: int | Sequence[int] = 1,
    stability: bool = True,
) -> xr.Dataset:
    """Symmetric impacting orbits and the linear references over a grid of rotor speeds.

    Parameters
    ----------
    params : Parameters or Structure
        The paper's parameters, or any structure with the half-period symmetry (one
        constrained coordinate with stops ±b,
        :func:`tunedimpact.analysis.structural_orbits.check_symmetric`): its curve is
        :func:`tunedimpact.analysis.structural_orbits.symmetric_orbits` with the linear references (``state0``, ``v``, ``peak`` and
        ``loop`` by the structure's coordinates, ``Z_linear``, ``Z_locked``, ``a_cr``), with
        the same flags and multipliers; a paper_blade structure gives the paper's orbits
        (the σ-only work differs by rounding, module :mod:`tunedimpact.analysis.structural_orbits`).
    sigma : array_like
        σ > 0, one-dimensional.
    forces : float or array_like, optional
        Force levels f ≥ 0 (default ``params.force``). With several, a ``force`` dimension
        is added; the σ-only work (modes, Φ(Δ), the matching matrix and its null space) is
        done once and only the quadratic and the per-orbit checks are repeated.
    period : int or sequence of int
        Odd N values; the ``branch`` dimension holds both roots for each N.
    stability : bool
        Compute Floquet multipliers (default True).

    Returns
    -------
    xarray.Dataset
        Dimensions ``sigma``, ``branch`` (+ ``force`` if several, + ``multiplier``).
        Orbit variables (NaN where the root does not exist): ``phase`` (nστ₀ mod 2π), ``t0``,
        ``x0``, ``xdot0``, ``ydot0``, ``ydot_minus``, ``peak_x``, ``peak_y``, ``loop_y``,
        ``exists``, ``sign_ok``, ``physical``, ``stable``, ``neutral`` (int8 flags; an orbit
        is stable, neutral — |μ|max = 1 to ``multiplier_tol``, the e = 1 undamped case —
        or unstable), ``max_multiplier``, ``multiplier_tol``,
        ``multiplier_real`` / ``multiplier_imag``. Linear references on ``sigma`` (and
        ``force``): ``X_linear``, ``Y_linear`` (non-impacting amplitudes |X|, |Y|),
        ``f_cr`` (impact threshold f/|Y| with the parameters' damping, the rule of
        :func:`tunedimpact.analysis.linear.critical_force`), ``impacts_required`` (|Y| > 1),
        ``X_locked`` (absorber-locked |x|, Section 3.1).
    """
    from . import linear

    if _is_structure(params):
        from .structural_orbits import symmetric_orbits as structure_orbits

        return structure_orbits(params, sigma, forces, period=period, stability=stability,
                                references=True)
    params.require_impacting()
    sig, fs, periods, several, cat = _orbit_grid(
        lambda sg, n: _batch(params, sg, n), sigma, params.force if forces is None else forces,
        forces is not None and np.ndim(forces) > 0, period, stability)
    dims = ("sigma", "force", "branch")
    names = {
        "phase": ("forcing phase nστ₀ mod 2π at the +1 impact", "rad"),
        "t0": ("impact time τ₀ in [0, T)", "1/omega0"),
        "x0": ("blade angle x₀ at the impact", "psi0"),
        "xdot0": ("blade velocity ẋ₀ just after the impact", "psi0 omega0"),
        "ydot0": ("absorber velocity ẏ₀ just after the impact", "psi0 omega0"),
        "v": ("absorber velocity ẏ⁻ just before the impact at y = −1", "psi0 omega0"),
        "peak_x": ("peak blade amplitude max|x| over the cycle", "psi0"),
        "peak_y": ("peak absorber amplitude max|y| over the cycle", "psi0"),
        "loop_y": ("largest |y| at an interior stationary point", "psi0"),
    }
    data: dict[str, Any] = {}
    for key, (ln, un) in names.items():
        data["ydot_minus" if key == "v" else key] = cf_variable(cat[key], dims, ln, un)
    data.update(_flag_variables(cat, dims, "ẏ⁻ < 0 (arrives at the stop from inside)"))
    # Linear references: proportional to f, computed once at f = 1.
    xc, yc = linear.complex_amplitudes(params, sig, force=1.0)
    xa, ya = np.abs(xc), np.abs(yc)
    ref = np.abs(linear.locked_response(params.replace(force=1.0), sig))
    data["X_linear"] = cf_variable(np.outer(xa, fs), ("sigma", "force"),
                           "non-impacting blade amplitude |X|", "psi0")
    data["Y_linear"] = cf_variable(np.outer(ya, fs), ("sigma", "force"),
                           "non-impacting absorber amplitude |Y|", "psi0")
    data["impacts_required"] = cf_variable((np.outer(ya, fs) > 1.0).astype(np.int8), ("sigma", "force"),
                                   "|Y| > 1: the linear response would hit the stops")
    # The rule of linear.critical_force: |Y| with the parameters' own damping.
    data["f_cr"] = cf_variable(
        linear.critical_force(params, sig), ("sigma",),
        f"impact threshold f_cr = f/|Y| "
        f"({'damped' if params.damping != (0.0, 0.0) else 'undamped'}, the parameters' damping)",
    )
    data["X_locked"] = cf_variable(np.outer(ref, fs), ("sigma", "force"),
                           "blade amplitude with the absorber locked |X_ref|", "psi0")
    br_period = np.repeat(periods, 2)
    br_root = np.tile([0, 1], len(periods))
    coords = {
        "sigma": ("sigma", sig, cf_attrs("rotor speed σ = Ω/ω₀", "omega0")),
        "force": ("force", fs, cf_attrs("force amplitude f = F₀L/(K_t ψ₀)")),
        "branch": ("branch", np.arange(2 * len(periods)), cf_attrs("root index (2 per period N)")),
        "period_n": ("branch", br_period, cf_attrs("N, half-periods per flight")),
        "root": ("branch", br_root, cf_attrs("0: larger impact speed, 1: smaller")),
    }
    attrs = dict(params.to_attrs())
    attrs["title"] = "Symmetric impacting orbits vs rotor speed"
    ds = xr.Dataset(data, coords=coords, attrs=attrs)
    if not several:
        ds = ds.isel(force=0)
    return ds


# ---------------------------------------------------------------------------------------
# bifurcations
# ---------------------------------------------------------------------------------------
def _system_batch(system: Any):
    """(σ, N) ↦ the σ-only work of ``system``, its force level and the normalised
    linear-response gap |Z_j(σ)|/b − 1 (the grazing check), for Parameters or a Structure."""
    if _is_structure(system):
        from . import structural_linear as sl
        from .structural_orbits import check_symmetric, structure_batch

        j, b = check_symmetric(system)
        return (lambda sg, n: structure_batch(system, sg, n), system.forcing.amplitude,
                lambda x: float(np.abs(sl.complex_amplitudes(system, x)[j])) / b - 1.0)
    from . import linear

    system.require_impacting()
    return (lambda sg, n: _batch(system, sg, n), system.force,
            lambda x: float(np.abs(linear.complex_amplitudes(system, x)[1])) - 1.0)


def _point(make_batch, force: float, sigma: float, period: int, stability: bool = True):
    b = make_batch(np.array([sigma]), period)
    return b, _evaluate(b, np.array([force]), stability=stability)


def _brent(fun, a: float, b: float) -> float:
    """The root of ``fun`` in [a, b]; NaN where ``fun`` is NaN inside the bracket.

    A sign change between two grid points whose function is undefined somewhere between
    them (the branch ends there, as happens on a coarse grid for long periods N) is no
    crossing: the caller skips it.
    """
    from scipy.optimize import brentq

    try:
        return float(brentq(fun, a, b, xtol=1e-15, rtol=1e-15, maxiter=200))
    except ValueError as exc:
        if "NaN" in str(exc):
            return math.nan
        raise


def _classify(kappa: complex) -> str:
    if abs(kappa.imag) < 1e-4 * max(1.0, abs(kappa)):
        return "fold" if kappa.real > 0 else "symmetry_breaking"
    if abs(kappa.real) < 1e-4:
        return "period_doubling"
    return "neimark_sacker"


def locate_bifurcations(
    params: Parameters | Any, sigma: Any, *, period: int = 1, curve: xr.Dataset | None = None
) -> list[dict[str, Any]]:
    """Locate the bifurcations of the symmetric orbits on a σ interval to ~1e-12.

    The grid brackets sign changes; each is then solved by Brent's method on a smooth
    function evaluated in closed form:

    * ``grazing_saddle_node`` — ẏ⁻ = 0 on a branch: a zero-velocity impact, where the
      impacting orbit meets the non-impacting response (|Y| = 1; the record gives
      ``sigma_Y1``, the root of |Y(σ)| = 1 nearby, as an independent check);
    * ``grazing_loop`` — max |y| over the interior stationary points of the open flight
      equals 1 (a tangency: y = ±1 with ẏ = 0, both conditions solved);
    * ``fold`` — the discriminant of the quadratic vanishes (two roots merge);
    * a multiplier leaving the unit circle, classified from the half-map eigenvalue κ
      (``fold``, ``symmetry_breaking``, ``period_doubling``, ``neimark_sacker``).

    Parameters
    ----------
    params : Parameters or Structure
        The paper's parameters, or any structure with the half-period symmetry
        (:func:`tunedimpact.analysis.structural_orbits.check_symmetric`); for a structure the
        velocity is z'_j⁻, the loop |z_j| and the linear check |Z_j(σ)| = b.
    sigma : array_like
        Increasing grid, fine enough to separate neighbouring events.
    period : int
        Odd N.
    curve : Dataset, optional
        A :func:`response_curve` on the same grid (for reuse).

    Returns
    -------
    list of dict
        Records with ``kind``, ``sigma``, ``branch`` (−1 for a fold), ``residual`` (value
        of the solved function at the root), ``multiplier`` (the critical μ, complex or
        NaN), ``physical_below`` / ``physical_above`` and ``stable_below`` /
        ``stable_above`` (the orbit at σ(1 ∓ 10⁻⁶)) and ``note``; sorted by σ.
    """
    make_batch, force, ygap = _system_batch(params)
    n = check_period(period)
    sig = np.atleast_1d(check_sigma(sigma, positive=True)).astype(float)
    if np.any(np.diff(sig) <= 0):
        raise ParameterError("sigma", "grid", "strictly increasing")
    ds = curve if curve is not None else response_curve(params, sig, period=n)
    paper = not _is_structure(params)
    v_key, loop_key = ("ydot_minus", "loop_y") if paper else ("v", "loop")
    recs: list[dict[str, Any]] = []

    def at(s: float, key: str, br: int) -> float:
        _, out = _point(make_batch, force, s, n, stability=key in ("max_multiplier",))
        return float(out[key][0, 0, br])

    def add(kind, s, br, resid, note="", mult=complex(np.nan, np.nan)):
        rec = {"kind": kind, "sigma": s, "branch": br, "residual": resid, "multiplier": mult, "note": note}
        j = max(br, 0)
        # The orbit's flags just below and just above the event (at the root they are
        # borderline by definition).
        for side, ds_ in (("below", -1e-6), ("above", 1e-6)):
            _, out = _point(make_batch, force, s * (1.0 + ds_), n)
            rec[f"physical_{side}"] = bool(out["physical"][0, 0, j])
            rec[f"stable_{side}"] = bool(out["stable"][0, 0, j])
        recs.append(rec)

    def brackets(values: np.ndarray):
        ok = np.isfinite(values[:-1]) & np.isfinite(values[1:])
        return np.nonzero(ok & (np.sign(values[:-1]) * np.sign(values[1:]) < 0))[0]

    # Folds: discriminant of the quadratic (branch independent).
    b = make_batch(sig, n)
    gap = b.gap
    r = _roots(b, np.array([force]))
    disc = np.where(b.regular, r["disc"][:, 0], np.nan)
    for i in brackets(disc):
        s = _brent(lambda x: float(_roots(make_batch(np.array([x]), n),
                                          np.array([force]))["disc"][0, 0]),
                   sig[i], sig[i + 1])
        if math.isnan(s):
            continue
        add("fold", s, -1, float(_roots(make_batch(np.array([s]), n),
                                        np.array([force]))["disc"][0, 0]),
            note="two symmetric orbits merge (discriminant = 0)", mult=complex(1.0, 0.0))
    for br in range(2):
        v = ds[v_key].values[:, br]
        for i in brackets(v):
            s = _brent(lambda x, br=br: at(x, "v", br), sig[i], sig[i + 1])
            if math.isnan(s):
                continue
            s_y = math.nan
            if np.sign(ygap(sig[i])) != np.sign(ygap(sig[i + 1])):
                s_y = _brent(ygap, sig[i], sig[i + 1])
            add("grazing_saddle_node", s, br, at(s, "v", br),
                note=f"zero-velocity impact; |Y(sigma)| = 1 at {s_y:.13f}")
            recs[-1]["sigma_Y1"] = s_y
        h = ds[loop_key].values[:, br] / gap - 1.0
        h = np.where(ds[loop_key].values[:, br] > 0, h, np.nan)
        for i in brackets(h):
            s = _brent(lambda x, br=br: at(x, "loop", br) / gap - 1.0, sig[i], sig[i + 1])
            if math.isnan(s):
                continue
            res = at(s, "loop", br) / gap - 1.0
            if abs(res) < 1e-9:
                add("grazing_loop", s, br, res,
                    note="interior loop of y touches a stop (y = ±1, ẏ = 0)")
        mm = ds["max_multiplier"].values[:, br] - 1.0
        for i in brackets(mm):
            s = _brent(lambda x, br=br: at(x, "max_multiplier", br) - 1.0, sig[i], sig[i + 1])
            if math.isnan(s):
                continue
            _, out = _point(make_batch, force, s, n)
            kap = complex(out["kappa"][0, 0, br, 0])
            kind = _classify(kap)
            add(kind, s, br, float(out["max_multiplier"][0, 0, br]) - 1.0,
                note=f"half-map eigenvalue kappa = {kap.real:.6f}{kap.imag:+.6f}i",
                mult=kap**2)
    recs.sort(key=lambda d: d["sigma"])
    return recs


def bifurcations_dataset(records: list[dict[str, Any]]) -> xr.Dataset:
    """The records of :func:`locate_bifurcations` as a Dataset on dimension ``event``.

    Parameters
    ----------
    records : list of dict
        As returned by :func:`locate_bifurcations`.

    Returns
    -------
    xarray.Dataset
        ``kind``, ``sigma``, ``branch``, ``residual``, ``multiplier_real`` / ``_imag``, the
        below/above flags (int8) and ``note``; netCDF-safe.
    """
    n = len(records)
    get = lambda k, dflt=np.nan: [r.get(k, dflt) for r in records]
    mult = np.asarray(get("multiplier", complex(np.nan, np.nan)), dtype=complex).reshape(n)
    return xr.Dataset(
        {
            "kind": ("event", np.asarray(get("kind", ""), dtype=str),
                     {"long_name": "bifurcation kind"}),
            "sigma": ("event", np.asarray(get("sigma"), dtype=float),
                      cf_attrs("rotor speed σ of the bifurcation", "omega0")),
            "branch": ("event", np.asarray(get("branch", -1), dtype=int),
                       cf_attrs("root index of the bifurcating branch (-1: none)")),
            "residual": ("event", np.asarray(get("residual"), dtype=float),
                         cf_attrs("residual of the bifurcation condition at sigma")),
            "multiplier_real": ("event", mult.real, cf_attrs("critical Floquet multiplier (real part)")),
            "multiplier_imag": ("event", mult.imag,
                                cf_attrs("critical Floquet multiplier (imaginary part)")),
            "physical_below": ("event", np.asarray(get("physical_below", False), dtype=np.int8),
                               cf_attrs("branch physical just below sigma (0/1)")),
            "physical_above": ("event", np.asarray(get("physical_above", False), dtype=np.int8),
                               cf_attrs("branch physical just above sigma (0/1)")),
            "stable_below": ("event", np.asarray(get("stable_below", False), dtype=np.int8),
                             cf_attrs("branch stable just below sigma (0/1)")),
            "stable_above": ("event", np.asarray(get("stable_above", False), dtype=np.int8),
                             cf_attrs("branch stable just above sigma (0/1)")),
            "note": ("event", np.asarray(get("note", ""), dtype=str), {"long_name": "note"}),
        },
        attrs={"title": "Bifurcations of the symmetric orbits"},
    )


# ---------------------------------------------------------------------------------------
# orbit curves (for overlays on simulated phase planes)
# ---------------------------------------------------------------------------------------
def orbit_curve(
    params: Parameters, sigma: float, *, branch: int = 0, period: int = 1, points: int = 400
) -> xr.Dataset:
    """The predicted symmetric orbit over one cycle: x, y, ẋ, ẏ against τ.

    Parameters
    ----------
    params : Parameters
    sigma : float
        σ > 0.
    branch : int
        0 (larger impact speed) or 1.
    period : int
        Odd N.
    points : int
        Samples per flight (two flights per cycle).

    Returns
    -------
    xarray.Dataset
        Variables ``x``, ``y``, ``xdot``, ``ydot`` on ``tau``; attrs include ``physical``,
        ``stable``, ``neutral`` (0/1) and ``branch``. Raises ParameterError if the root does not exist.
    """
    orbits = symmetric_orbits(params, float(sigma), period)
    match = [o for o in orbits if o.branch == branch]
    if not match:
        raise ParameterError("sigma", sigma, f"a speed where symmetric branch {branch} exists")
    o = match[0]
    ds = o.trajectory(points)
    ds.attrs.update(branch=branch, physical=int(o.physical), stable=int(o.stable),
                    neutral=int(o.neutral))
    return ds


# ---------------------------------------------------------------------------------------
# general periodic orbits: multi-segment shooting with a fixed impact sequence
# ---------------------------------------------------------------------------------------
_FLIGHT_CACHE: dict[tuple, FlightModel] = {}


def _flight_model(system: Any, sigma: float | None) -> FlightModel:
    """The exact flight of the paper's parameters or of a structure at σ, or of a
    :class:`LinearSystem` itself (σ unused), cached."""
    if isinstance(system, LinearSystem):
        # A LinearSystem holds arrays (not hashable): cached by identity.
        key: tuple = ("linear", id(system))
        fm = _FLIGHT_CACHE.get(key)
        if fm is None or fm.system is not system:
            if len(_FLIGHT_CACHE) > 64:
                _FLIGHT_CACHE.clear()
            fm = FlightModel.build(system)
            _FLIGHT_CACHE[key] = fm
        return fm
    key = (system, float(sigma))
    fm = _FLIGHT_CACHE.get(key)
    if fm is None:
        if len(_FLIGHT_CACHE) > 64:
            _FLIGHT_CACHE.clear()
        sysm = (system.at(float(sigma)) if _is_structure(system)
                else LinearSystem.from_parameters(system, float(sigma)))
        fm = FlightModel.build(sysm)
        _FLIGHT_CACHE[key] = fm
    return fm


def _forcing(sysm: LinearSystem, t: Any) -> np.ndarray:
    """The forcing part b(τ) of the field F = A s + b(τ), shape ``t.shape + (2N,)``:
    b = (0, M⁻¹(Re(F̂ e^{iωτ}) + F₀)), per-coordinate phases and constant force included."""
    n = sysm.ndof
    t = np.asarray(t, dtype=float)
    if sysm.force_phase is None:
        b = np.zeros(2 * n)
        b[n:] = np.linalg.solve(sysm.mass, sysm.force)
        out = np.cos(sysm.omega * t + sysm.phase)[..., None] * b
    else:
        bc = np.zeros(2 * n, dtype=complex)
        bc[n:] = np.linalg.solve(sysm.mass, sysm.complex_force)
        out = (bc * np.exp(1j * sysm.omega * t)[..., None]).real
    if np.any(sysm.constant_force):
        b0 = np.zeros(2 * n)
        b0[n:] = np.linalg.solve(sysm.mass, sysm.constant_force)
        out = out + b0
    return out


def _field(fm: FlightModel, t: float, s: np.ndarray) -> np.ndarray:
    """Vector field F(s, τ) = A s + b(τ)."""
    sysm = fm.system
    if sysm.force_phase is None and not np.any(sysm.constant_force):
        n = sysm.ndof
        b = np.zeros(2 * n)
        b[n:] = np.linalg.solve(sysm.mass, sysm.force)
        return fm.a @ s + b * math.cos(fm.omega * t + sysm.phase)
    return fm.a @ s + _forcing(sysm, t)


def _fly(fm: FlightModel, t0: float, s0: np.ndarray, t1: float) -> np.ndarray:
    return fm.state(t0, s0, np.array([t1]))[0]


def _system_reset(sysm: LinearSystem) -> np.ndarray:
    return _reset_matrix(sysm.restitution, np.asarray(sysm.direction, dtype=float), sysm.stop)


def _check_constraint_index(sysm: LinearSystem, constraint: Any, name: str) -> np.ndarray:
    """Validated constraint indices (any shape) of a system with k ≥ 1 constraints."""
    k = sysm.n_constraints
    if k == 0:
        raise ParameterError("system", "<no constraints>", "a system with at least one constraint")
    ci = np.asarray(constraint)
    if ci.dtype == bool or not np.issubdtype(ci.dtype, np.integer) \
            or np.any(ci < 0) or np.any(ci >= k):
        shown = ci.tolist() if ci.size <= 8 else f"<{ci.size} values>"
        raise ParameterError(name, shown, f"constraint indices in [0, {k - 1}]")
    return ci.astype(np.int64)


def saltation_matrix(flight_model: FlightModel, params: Any, t: Any,
                     s_minus: Any, constraint: Any = 0) -> np.ndarray:
    """Saltation matrix S of an impact on a constraint c·z = b.

    S = R + (F⁺ − R F⁻) ∇hᵀ / (∇h·F⁻), with R the linear impact reset of the constraint
    (z'⁺ = z'⁻ − (1+e)(c·z'⁻) U: the restitution law on the gap velocity with the coupled
    jump of all velocities along the impact direction U), F∓ = A s∓ + b(τ) the vector field
    just before and just after the impact, s⁺ = R s⁻, and the impact surface
    h = c·z − b, so ∇h = (c, 0) and ∇h·F⁻ = c·z'⁻ (z'_j⁻ for a stop on coordinate j,
    c = e_j). It maps a perturbation of the state just before the impact to the
    perturbation just after it, accounting for the shift of the impact time; the Floquet
    multipliers of :mod:`tunedimpact.analysis.orbits` (symmetric orbits and shooting) and the
    Lyapunov exponents (:func:`impact_lyapunov_exponent`,
    :func:`tunedimpact.analysis.sweeps.lyapunov_exponent`) are products of S and flight
    transitions.

    Parameters
    ----------
    flight_model : tunedimpact.engine.flight.FlightModel
        The flight of the system at the rotor speed (A, b, ω, phase, and the constraints of
        its :class:`~tunedimpact.structures.LinearSystem`, which define R).
    params : Parameters, Structure, LinearSystem or None
        What the flight model was built from (the paper's parameters, a structure, or the
        structure at σ, ``structure.at(σ)``); the restitution of each constraint used must
        be the flight model's. None: the flight model's system alone.
    t : float or array_like
        Impact time(s) τ, shape () or (k,).
    s_minus : array_like
        State(s) (z, z') just before the impact, shape (2N,) or (k, 2N); c·z'⁻ ≠ 0.
    constraint : int or array_like of int
        Index of the constraint hit (0 ≤ i < number of constraints), one for all impacts
        or one per impact, shape () or (k,). Default 0 (the only one of a single-stop
        system).

    Returns
    -------
    numpy.ndarray
        S, shape (2N, 2N), or (k, 2N, 2N) for k impacts.
    """
    sysm = flight_model.system
    sm = np.asarray(s_minus, dtype=float)
    ci = np.broadcast_to(_check_constraint_index(sysm, constraint, "constraint"),
                         sm.shape[:-1])
    if params is not None:
        for q in np.unique(ci):
            mine = sysm.constraints[int(q)].restitution
            if isinstance(params, LinearSystem):
                e = params.constraints[int(q)].restitution
            elif _is_structure(params):
                e = params.stops[int(q)].restitution if len(params.stops) > q else mine
            else:
                e = params.restitution
            if e != mine:
                raise ParameterError("params.restitution", e,
                                     f"that of the flight model's constraint {int(q)} ({mine:g})")
    n = sysm.ndof
    force = _forcing(sysm, t)
    if sysm.n_constraints == 1 and sysm.stop >= 0:
        # The single coordinate stop: the same arithmetic as always.
        return _saltation(flight_model.a, _system_reset(sysm), sysm.stop, force, sm)
    force = np.broadcast_to(force, sm.shape)
    out = np.empty(sm.shape[:-1] + (2 * n, 2 * n))
    for q in np.unique(ci):
        con = sysm.constraints[int(q)]
        rmat = _constraint_reset(con, n)
        sel = ci == q
        j = con.coordinate
        out[sel] = _saltation(flight_model.a, rmat, j, force[sel], sm[sel],
                              None if j >= 0 else np.asarray(con.normal, dtype=float))
    return out


def _orbit_constraints(orbit: Orbit) -> np.ndarray:
    c = orbit.constraints
    return np.zeros(len(orbit.times), dtype=np.int64) if c is None else np.asarray(c, np.int64)


def _monodromy(fm: FlightModel, times, states, periods, constraints=None) -> np.ndarray:
    """Π S_i Φ(Δ_i) over one cycle, based just after the first impact."""
    tc = periods * 2.0 * math.pi / fm.omega
    k = len(times)
    cons = np.zeros(k, dtype=np.int64) if constraints is None else np.asarray(constraints)
    mono = np.eye(fm.a.shape[0])
    for i in range(k):
        ta = times[i]
        nxt = (i + 1) % k
        tb = times[i + 1] if i + 1 < k else times[0] + tc
        sm = _fly(fm, ta, states[i], tb)
        mono = saltation_matrix(fm, None, tb, sm, int(cons[nxt])) @ fm.transition(tb - ta) @ mono
    return mono


def impact_lyapunov_exponent(run: Any, warmup: float = 0.5) -> float:
    """Largest Lyapunov exponent of the impact map along a run of any system, per forcing period.

    The same Benettin product as :func:`tunedimpact.analysis.sweeps.lyapunov_exponent`
    (which needs a run of the paper's model): J_i = S_{i+1} Φ(τ_{i+1} − τ_i) with the
    saltation matrix of the constraint each impact hits (:func:`saltation_matrix`), a
    tangent vector renormalised at every impact, the logarithms summed after the first
    ``warmup`` share of the impacts. For the paper's model the two give the same number; a
    periodic orbit gives ln|μ_max| / N_T. For a system of uncoupled parts (block-diagonal
    M, C, K, each constraint acting on one part) every J_i is block-diagonal, so the
    exponent is the largest of the parts'.

    Parameters
    ----------
    run : tunedimpact.engine.simulate.Simulation
        A run of any :class:`~tunedimpact.structures.LinearSystem` (k ≥ 1 constraints) with
        at least 3 impacts.
    warmup : float
        Share of the impact steps, in [0, 1), used only to align the tangent vector.

    Returns
    -------
    float
        λ in 1/(forcing period T = 2π/ω); NaN if the run has fewer than 3 impacts, contains
        sticking or simultaneous impacts (the map is then not a smooth flight-and-impact
        product).
    """
    w = check_range("warmup", warmup, 0.0, 1.0, hi_open=True)
    if not all(hasattr(run, a) for a in ("model", "impact_time", "impact_constraint")):
        raise ParameterError("run", type(run).__name__, "a Simulation")
    k = run.n_impacts
    if k < 3 or run.sticking_intervals.shape[0] > 0:
        return math.nan
    t = run.impact_time
    if np.any(np.diff(t) <= 0.0):
        return math.nan
    fm = run.model.flight  # the exact flight the run used
    s_before = np.concatenate([run.impact_position, run.impact_velocity_before], axis=1)
    phi = fm.transition(np.diff(t))
    salt = saltation_matrix(fm, None, t[1:], s_before[1:],
                            np.asarray(run.impact_constraint[1:], dtype=np.int64))
    jac = salt @ phi
    m = s_before.shape[1]
    v = np.ones(m) / math.sqrt(m)
    acc = 0.0
    start = min(int(w * (k - 1)), k - 2)
    for i, j in enumerate(jac):
        v = j @ v
        nv = float(np.linalg.norm(v))
        if not (nv > 0.0 and math.isfinite(nv)):
            return math.nan
        if i >= start:
            acc += math.log(nv)
        v /= nv
    periods = (t[-1] - t[start]) * fm.omega / (2.0 * math.pi)
    return acc / periods


def _bounds(sysm: LinearSystem) -> dict[int, float]:
    return {1: sysm.upper, -1: sysm.lower}


@dataclasses.dataclass(frozen=True, eq=False)
class _Surface:
    """An impact surface c·z = b of the shooting unknowns: post-impact states on it are
    (τ, s without z_j), with z_j eliminated (j the coordinate of a stop, else the largest |c_j|)."""

    j: int
    keep: list[int]
    normal: np.ndarray | None  # None for a coordinate stop (c = e_j)
    pmat: np.ndarray | None  # (2N, 2N−1): ∂s/∂(kept unknowns) on the surface
    rmat: np.ndarray
    lower: float
    upper: float

    def bound(self, side: int) -> float:
        return self.upper if side == 1 else self.lower

    def gap(self, s: np.ndarray) -> float:
        n = s.shape[0] // 2
        return float(s[self.j]) if self.normal is None else float(self.normal @ s[:n])

    def gap_rate(self, s: np.ndarray) -> float:
        n = s.shape[0] // 2
        return float(s[n + self.j]) if self.normal is None else float(self.normal @ s[n:])

    def grad(self, cols: np.ndarray) -> np.ndarray:
        """∇h · cols for the rows of a (2N, …) array."""
        n = cols.shape[0] // 2
        return cols[self.j] if self.normal is None else self.normal @ cols[:n]

    def state(self, kept: np.ndarray, side: int) -> np.ndarray:
        m = kept.shape[0] + 1
        s = np.empty(m)
        s[self.keep] = kept
        b = self.bound(side)
        if self.normal is None:
            s[self.j] = b
        else:
            n = m // 2
            c = self.normal
            others = [i for i in range(n) if i != self.j]
            s[self.j] = (b - c[others] @ s[others]) / c[self.j]
        return s


def _surfaces(sysm: LinearSystem) -> list[_Surface]:
    n = sysm.ndof
    m = 2 * n
    out = []
    for con in sysm.constraints:
        j = con.coordinate
        normal = pmat = None
        if j < 0:
            normal = np.asarray(con.normal, dtype=float)
            j = int(np.argmax(np.abs(normal)))
        keep = [i for i in range(m) if i != j]
        if normal is not None:
            pmat = np.zeros((m, m - 1))
            pmat[keep, np.arange(m - 1)] = 1.0
            for col, i in enumerate(keep):
                if i < n:
                    pmat[j, col] = -normal[i] / normal[j]
        out.append(_Surface(j, keep, normal, pmat, _constraint_reset(con, n), con.lower,
                            con.upper))
    return out


def _shooting_residual(fm: FlightModel, z: np.ndarray, stops, tc: float, cons=None,
                       wrap=None):
    """Residuals and Jacobian of the impact-sequence periodicity conditions.

    ``z`` has one row (τ, state without z_j) per impact; z_j is fixed by the impact's
    surface (on its stop for a coordinate stop; from c·z = b for a general gap). ``wrap``
    (index array, (W s)[i] = s[wrap[i]]; None: W = I) maps the state at the end of the last
    flight, τ₀ + tc, back before impact 0: the return map of a spatio-temporal symmetry.
    """
    sysm = fm.system
    n = sysm.ndof
    k = len(stops)
    m = 2 * n
    surf = _surfaces(sysm)
    cons = np.zeros(k, dtype=np.int64) if cons is None else cons
    res = np.zeros(m * k)
    jac = np.zeros((m * k, m * k))
    for i in range(k):
        nxt = (i + 1) % k
        si, sn = surf[int(cons[i])], surf[int(cons[nxt])]
        ta = z[i, 0]
        tb = z[nxt, 0] + (tc if nxt == 0 else 0.0)
        s_i = si.state(z[i, 1:], int(stops[i]))
        phi = fm.transition(tb - ta)
        sm = _fly(fm, ta, s_i, tb)
        d_ta = -phi @ _field(fm, ta, s_i)
        d_tb = _field(fm, tb, sm)
        if wrap is not None and nxt == 0:
            phi, sm, d_ta, d_tb = phi[wrap], sm[wrap], d_ta[wrap], d_tb[wrap]
        rows = slice(m * i, m * i + m)
        res[m * i] = sn.gap(sm) - sn.bound(int(stops[nxt]))
        res[m * i + 1:m * i + m] = (sn.rmat @ sm)[sn.keep] - z[nxt, 1:]
        dphi = phi[:, si.keep] if si.pmat is None else phi @ si.pmat
        dcols = np.column_stack([d_ta, dphi])
        blk_a = np.vstack([sn.grad(dcols), (sn.rmat @ dcols)[sn.keep]])
        blk_b = np.zeros((m, m))
        blk_b[0, 0] = sn.grad(d_tb)
        blk_b[1:, 0] = (sn.rmat @ d_tb)[sn.keep]
        blk_b[1:, 1:] -= np.eye(m - 1)
        jac[rows, m * i:m * i + m] += blk_a
        jac[rows, m * nxt:m * nxt + m] += blk_b
    return res, jac


def flight_model(system: Any, sigma: float | None = None) -> FlightModel:
    """The exact flight of a system at σ (cached): the shooting's building block.

    Parameters
    ----------
    system : Parameters, Structure or LinearSystem
        A LinearSystem is used as it is (σ unused).
    sigma : float, optional
        σ > 0 for Parameters or a Structure.

    Returns
    -------
    tunedimpact.engine.flight.FlightModel
    """
    return _flight_model(system, sigma)


def impact_surfaces(system: LinearSystem) -> list:
    """The impact surfaces c·z = b of a system's constraints, as the shooting uses them.

    Parameters
    ----------
    system : LinearSystem
        E.g. ``flight_model(...).system``.

    Returns
    -------
    list
        One surface per constraint: ``keep`` (the state components that are unknowns, the
        surface fixing the other), ``state(kept, side)`` (the full state on the surface at
        side ±1), ``gap``, ``gap_rate``, ``bound(side)``.
    """
    return _surfaces(system)


def shooting_residual(flight: FlightModel, unknowns: np.ndarray, stops: Any,
                      period_time: float, constraints: Any = None, *, wrap: Any = None
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Residual and exact Jacobian of the periodicity conditions of an impact sequence.

    Parameters
    ----------
    flight : FlightModel
        From :func:`flight_model`.
    unknowns : ndarray (k, 2N)
        Per impact its time τᵢ and the post-impact state without the component its
        surface fixes (:func:`impact_surfaces` ``keep``).
    stops : sequence of int
        Side (±1) of each impact.
    period_time : float
        The orbit's period (the last impact is followed by the first one period later);
        with ``wrap``, the time from the first impact to its symmetry image (dimensionless τ).
    constraints : sequence of int, optional
        The constraint each impact hits (default: all the first).
    wrap : array_like (2N,) of int, optional
        A permutation W of the state, (W s)[i] = s[wrap[i]], applied to the state at the
        end of the last flight before it is compared with the first impact: the orbit
        satisfies s(τ₀ + period_time) = W⁻¹ s(τ₀), e.g. a travelling wave over one shift
        interval (:mod:`~tunedimpact.analysis.travelling_wave`). Default: W = I.

    Returns
    -------
    residual : ndarray (2N·k,)
    jacobian : ndarray (2N·k, 2N·k)

    Raises
    ------
    ParameterError
        If ``wrap`` is not a permutation of 0 … 2N − 1.
    """
    cons = None if constraints is None else np.asarray(constraints, dtype=np.int64)
    if wrap is not None:
        m = 2 * flight.system.ndof
        w = np.asarray(wrap)
        if w.shape != (m,) or not np.issubdtype(w.dtype, np.integer) \
                or not np.array_equal(np.sort(w), np.arange(m)):
            shown = w.tolist() if w.size <= 8 else f"<{w.dtype} array of shape {w.shape}>"
            raise ParameterError("wrap", shown, f"a permutation of the {m} state indices "
                                 f"0 … {m - 1}")
        wrap = w
    return _shooting_residual(flight, unknowns, stops, period_time, cons, wrap)


def _free_coordinate(sysm: LinearSystem) -> int:
    """The first coordinate no stop acts on (the blade angle x for the paper), else 0."""
    stopped = {c.coordinate for c in sysm.constraints}
    return next((i for i in range(sysm.ndof) if i not in stopped), 0)


def _stays_inside(fm: FlightModel, con: Any, ta: float, s_i: np.ndarray, tb: float,
                  depart: int, arrive: int) -> bool:
    """The gap of ``con`` reaches neither bound strictly inside (ta, tb) (it leaves side
    ``depart`` at ta / arrives at side ``arrive`` at tb where these are non-zero)."""
    n = fm.system.ndof
    row = np.concatenate([np.asarray(con.normal, dtype=float), np.zeros(n)])
    d, pc, c = fm.gap_coefficients(row, ta, s_i)
    tend = tb
    if arrive != 0:
        # The last stretch provably holds only the final impact (as in the k = 1 check).
        vrow = np.concatenate([np.zeros(n), np.asarray(con.normal, dtype=float)])
        v = float(vrow @ _fly(fm, ta, s_i, tb))
        if v * arrive <= 0.0:
            return False
        b2 = abs(pc) * fm.omega ** 2 + float(np.sum(np.abs(d) * np.abs(fm.lam) ** 2))
        tend = tb - min(abs(v) / b2 if b2 > 0 else 0.0, 0.5 * (tb - ta))
    _t, code, _steps = first_crossing_kernel(
        np.ascontiguousarray(d, dtype=np.complex128),
        np.ascontiguousarray(fm.lam, dtype=np.complex128), complex(pc), float(fm.omega),
        float(c), float(ta), float(tend), float(con.lower), float(con.upper), int(depart),
        MAX_STEPS)
    return code == EXIT_NONE


def _segments_physical(fm: FlightModel, times, states, stops, tc, cons=None
                       ) -> tuple[bool, float]:
    """Eq. (16) on every flight of an impact sequence, and the peak |z| of the first free
    coordinate (the blade angle x for the paper)."""
    sysm = fm.system
    n = sysm.ndof
    single = sysm.n_constraints == 1 and sysm.stop >= 0
    j = sysm.stop
    free = _free_coordinate(sysm)
    half = 0.5 * (sysm.upper - sysm.lower)
    mid = 0.5 * (sysm.upper + sysm.lower)
    k = len(times)
    cons = np.zeros(k, dtype=np.int64) if cons is None else np.asarray(cons)
    surf = _surfaces(sysm)
    ok = True
    peak = 0.0
    for i in range(k):
        ta = times[i]
        tb = times[i + 1] if i + 1 < k else times[0] + tc
        nxt = (i + 1) % k
        s_i = states[i]
        sm = _fly(fm, ta, s_i, tb)
        if single:
            # Arrive towards the stop, leave away from it.
            if sm[n + j] * stops[nxt] <= 0.0 or s_i[n + j] * stops[i] > 0.0 or tb <= ta:
                ok = False
            if np.isfinite(half):  # one-sided stop: no crossing of the other side to check
                d, pc, c = fm.gap_coefficients(np.eye(2 * n)[j] / half, ta, s_i,
                                               offset=-mid / half)
                if abs(c) > 1e-12 or not no_interior_crossing(d, fm.lam, pc, fm.omega, ta, tb,
                                                              int(stops[i]), int(stops[nxt])):
                    ok = False
        else:
            ci, cn = int(cons[i]), int(cons[nxt])
            if (surf[cn].gap_rate(sm) * stops[nxt] <= 0.0
                    or surf[ci].gap_rate(s_i) * stops[i] > 0.0 or tb <= ta):
                ok = False
            else:
                for q, con in enumerate(sysm.constraints):
                    if not _stays_inside(fm, con, ta, s_i, tb,
                                         int(stops[i]) if q == ci else 0,
                                         int(stops[nxt]) if q == cn else 0):
                        ok = False
                        break
        dxd, pxd, _cxd = fm.gap_coefficients(np.eye(2 * n)[n + free], ta, s_i)
        times_buf = np.empty(_MAX_ZEROS)
        m = stationary_points(np.ascontiguousarray(dxd), np.ascontiguousarray(fm.lam),
                              complex(pxd), fm.omega, ta, tb, _MAX_ZEROS, times_buf)
        tt = np.concatenate([[ta, tb], times_buf[:m]])
        xs = fm.state(ta, s_i, tt)[:, free]
        peak = max(peak, float(np.max(np.abs(xs))))
    return ok, peak


def _impact_data(guess: Any):
    """(times, states, stops, periods, constraints or None) of a seed."""
    if isinstance(guess, Orbit):
        cons = None if guess.constraints is None else np.asarray(guess.constraints).copy()
        return guess.times.copy(), guess.states.copy(), guess.stops.copy(), guess.periods, cons
    if isinstance(guess, dict):
        cons = guess.get("constraints")
        return (np.asarray(guess["times"], float), np.asarray(guess["states"], float),
                np.asarray(guess["stops"], int), int(guess["periods"]),
                None if cons is None else np.asarray(cons))
    if isinstance(guess, tuple | list) and len(guess) in (4, 5):
        t, s, st, k = guess[:4]
        cons = np.asarray(guess[4]) if len(guess) == 5 else None
        return np.asarray(t, float), np.asarray(s, float), np.asarray(st, int), int(k), cons
    sim = getattr(guess, "simulation", None)
    if sim is not None and hasattr(guess, "period_impacts"):
        # A SteadyState of the simulator: one period of its impact log.
        k, kf = int(guess.period_impacts), int(guess.period_forcing)
        if k < 1 or kf < 1:
            raise ParameterError("guess", guess.kind, "a periodic simulated steady state")
        t = np.asarray(sim.impact_time[-k:], float)
        pos = np.asarray(sim.impact_position[-k:], float)
        vel = np.asarray(sim.impact_velocity_after[-k:], float)
        return (t, np.column_stack([pos, vel]), np.asarray(sim.impact_stop[-k:], int), kf,
                np.asarray(sim.impact_constraint[-k:], np.int64))
    raise ParameterError(
        "guess", type(guess).__name__,
        "an Orbit, a dict or a tuple (times, states, stops, periods[, constraints]) of "
        "post-impact data",
    )


def periodic_orbit(
    params: Parameters | Any,
    sigma: float | None,
    guess: Any,
    *,
    tol: float = 1e-12,
    max_iter: int = 40,
) -> Orbit:
    """Any periodic impacting motion, by Newton's method on a fixed impact sequence.

    The unknowns are the impact times and the post-impact states of the k impacts of one
    cycle, each without one coordinate z_j that its impact surface fixes (the stop
    coordinate on its stop; for a general gap c·z = b the coordinate with the largest
    |c_j|, from the gap); the conditions are that the exact flight from impact i reaches
    the surface of impact i+1 at its time and that constraint's impact law there gives its
    post-impact state, the last impact mapping to the first k'·T later (multi-segment
    shooting). The Jacobian is analytic (Φ, and the vector field for the time derivatives).
    The multipliers are those of the monodromy matrix Π S_iΦ(Δ_i) with the saltation matrix
    of every impact's own constraint (:func:`saltation_matrix`). Impacts on several
    constraints at one instant (simultaneous impacts) and sticking phases are not part of
    such a sequence: orbits containing them are not found by this function.

    Parameters
    ----------
    params : Parameters, Structure or LinearSystem
        The paper's parameters, any structure (its stops finite on the side(s) hit), or a
        :class:`~tunedimpact.structures.LinearSystem` with any number k ≥ 1 of constraints
        (then ``sigma`` is None: the system's ω is used).
    sigma : float or None
        σ > 0 for Parameters and structures; None for a LinearSystem.
    guess : Orbit, SteadyState, dict or tuple
        Seed: a neighbouring :class:`Orbit` (e.g. at a nearby σ), a periodic
        :class:`tunedimpact.engine.simulate.SteadyState` (its last period of impacts), or
        post-impact data ``(times, states, stops, periods[, constraints])`` (a dict with
        those keys, ``constraints`` optional) — e.g. the impacts of one cycle of a simulated
        steady state. ``states`` rows are (z, z') just after each impact ((x, y, ẋ, ẏ) for
        the paper), shape (k, 2N); ``stops`` ±1 the side hit; ``constraints`` the index of
        the constraint hit by each impact (required when the system has several, default
        all 0).
    tol : float
        Max-norm of the residual at convergence.
    max_iter : int
        Newton iterations (with step halving when the residual grows).

    Returns
    -------
    Orbit
        With multipliers, ``constraints``, ``physical`` (every gap strictly inside its
        stops on every flight, by the guaranteed crossing search — Eq. 16 for the paper —,
        arrival and departure directions), ``stable`` and ``neutral`` (the rule of
        :func:`multiplier_tolerance`); ``structure`` or ``linear_system`` is set for those.

    Raises
    ------
    ParameterError
        If Newton does not converge (the message gives the residual reached), or for an
        invalid seed.
    """
    linear = isinstance(params, LinearSystem)
    if linear:
        if sigma is not None:
            raise ParameterError("sigma", sigma, "None when a LinearSystem is given")
        s = math.nan
    else:
        if not _is_structure(params):
            params.require_impacting()
        s = float(check_sigma(sigma, positive=True))
    fm = _flight_model(params, s)
    sysm = fm.system
    n = sysm.ndof
    m = 2 * n
    times, states, stops, periods, cons = _impact_data(guess)
    if states.shape != (len(times), m) or len(stops) != len(times) or len(times) < 1:
        raise ParameterError("guess", states.shape, f"k impacts with states of shape (k, {m})")
    if not np.all(np.isin(stops, (-1, 1))):
        raise ParameterError("guess.stops", stops.tolist(), "each +1 or -1")
    if cons is None:
        if sysm.n_constraints > 1:
            raise ParameterError("guess.constraints", None,
                                 f"the constraint hit by each impact (the system has "
                                 f"{sysm.n_constraints})")
        cons = np.zeros(len(times), dtype=np.int64)
    if cons.shape != (len(times),):
        raise ParameterError("guess.constraints", np.asarray(cons).tolist(),
                             f"one constraint index per impact ({len(times)})")
    cons = _check_constraint_index(sysm, cons, "guess.constraints")
    surf = _surfaces(sysm)
    if not all(np.isfinite(surf[int(c)].bound(int(st))) for c, st in zip(cons, stops,
                                                                            strict=True)):
        raise ParameterError("guess.stops", stops.tolist(), "only stops that exist (finite)")
    tc = periods * 2.0 * math.pi / fm.omega
    z = np.column_stack([times, np.array([states[i, surf[int(c)].keep]
                                          for i, c in enumerate(cons)])])
    res, jac = _shooting_residual(fm, z, stops, tc, cons)
    norm = np.max(np.abs(res))
    for _ in range(max_iter):
        if norm < tol:
            break
        step = np.linalg.lstsq(jac, -res, rcond=None)[0].reshape(z.shape)
        lam = 1.0
        while lam > 1e-4:
            trial = z + lam * step
            r_t, j_t = _shooting_residual(fm, trial, stops, tc, cons)
            n_t = np.max(np.abs(r_t))
            if n_t < norm or n_t < tol:
                break
            lam *= 0.5
        z, res, jac, norm = trial, r_t, j_t, n_t
    if not norm < max(tol, 1e-9):
        raise ParameterError("guess", f"residual {norm:.3g} after {max_iter} iterations",
                             "a seed close enough to a periodic orbit with this impact sequence")
    times = z[:, 0].copy()
    states = np.array([surf[int(c)].state(z[i, 1:], int(stops[i])) for i, c in enumerate(cons)])
    # Normalise: first impact time in [0, T).
    period_t = 2.0 * math.pi / fm.omega
    times = times - math.floor(times[0] / period_t) * period_t
    phys, peak = _segments_physical(fm, times, states, stops, tc, cons)
    mono = _monodromy(fm, times, states, periods, cons)
    mult = np.linalg.eigvals(mono)
    mult = mult[np.argsort(-np.abs(mult))]
    stable, neutral, _ = _stability_flags(np.array([abs(mult[0])]), mono[None], 1)
    structure = params if _is_structure(params) else None
    return Orbit(params=None if structure is not None or linear else params, sigma=s,
                 times=times, states=states, stops=np.asarray(stops, int).copy(),
                 periods=periods, multipliers=mult, physical=phys, stable=bool(stable[0]),
                 peak_x=peak, residual=float(norm), neutral=bool(neutral[0]),
                 structure=structure, constraints=cons.copy(),
                 linear_system=params if linear else None)


def follow_branch(params: Parameters | Any, orbit: Orbit, sigmas: Any) -> list[Orbit]:
    """Natural-parameter continuation of an orbit along σ (each solution seeds the next).

    Parameters
    ----------
    params : Parameters or Structure
    orbit : Orbit
        Starting orbit (any impact sequence).
    sigmas : array_like
        Speeds to visit in order, each close to the previous one.

    Returns
    -------
    list of Orbit
        One per speed reached; shorter than ``sigmas`` where Newton fails (e.g. at a fold).
    """
    out: list[Orbit] = []
    seed: Orbit = orbit
    for s in np.atleast_1d(check_sigma(sigmas, positive=True)):
        try:
            seed = periodic_orbit(params, float(s), _rescale_seed(seed, float(s)))
        except ParameterError:
            break
        out.append(seed)
    return out


def _rescale_seed(orbit: Orbit, sigma: float) -> dict[str, Any]:
    """Move an orbit's impact times to another σ keeping their forcing phases."""
    ratio = orbit.sigma / sigma
    return {"times": orbit.times * ratio, "states": orbit.states, "stops": orbit.stops,
            "periods": orbit.periods, "constraints": orbit.constraints}


def bifurcating_orbit(
    params: Parameters | Any, orbit: Orbit, *, amplitude: float = 1e-2, max_iter: int = 40
) -> Orbit:
    """An orbit on the branch bifurcating where a multiplier of a symmetric orbit passes ±1.

    Near a half-map eigenvalue κ = −1 (μ = +1: symmetry breaking) the new branch is a
    two-impact asymmetric orbit; near κ = ±i (μ = −1: period doubling) a four-impact orbit
    over two cycles. Both the symmetric orbit and the new one solve the shooting equations, so
    Newton at fixed σ falls back onto the symmetric one; instead σ is made an unknown and the
    new orbit is fixed by its distance from the symmetric one along the critical
    eigenvector, c·(z − z_sym) = ``amplitude`` (a bordered Newton system, the σ column by
    central differences). The result can be continued with :func:`follow_branch`.

    Parameters
    ----------
    params : Parameters or Structure
    orbit : SymmetricOrbit or Orbit
        The symmetric orbit at (or near) the bifurcation (two impacts, +stop then −stop, half
        a cycle apart), e.g. at a ``sigma`` returned by :func:`locate_bifurcations`.
    amplitude : float
        Offset along the eigenvector (state units, > 0); its sign picks one of the pair.
    max_iter : int
        Newton iterations.

    Returns
    -------
    Orbit
        The bifurcated orbit at the σ where its offset equals ``amplitude``.
    """
    fm = _flight_model(params, orbit.sigma)
    sysm = fm.system
    n, jc = sysm.ndof, sysm.stop
    mm = 2 * n
    keep = [c for c in range(mm) if c != jc]
    span = orbit.times[1] - orbit.times[0]
    s0 = orbit.states[0]
    sm = _fly(fm, orbit.times[0], s0, orbit.times[1])
    step = saltation_matrix(fm, None, orbit.times[1], sm) @ fm.transition(span)  # SΦ
    kap, vecs = np.linalg.eig(-step)
    # The critical eigenvalue is the one nearest to −1 (μ = +1) or ±i (μ = −1).
    dist = np.minimum(np.abs(kap + 1.0), np.minimum(np.abs(kap - 1j), np.abs(kap + 1j)))
    i = int(np.argmin(dist))
    kind = _classify(complex(kap[i]))
    if kind == "symmetry_breaking":
        nimp, periods = 2, orbit.periods
    elif kind == "period_doubling":
        nimp, periods = 4, 2 * orbit.periods
    else:
        raise ParameterError("orbit", kind, "near a symmetry-breaking or period-doubling point")
    w = vecs[:, i]
    w = (w / w[np.argmax(np.abs(w))]).real  # real for real μ = κ²
    base_z, dirs, stops = [], [], []
    delta = w.copy()
    for k in range(nimp):
        t = orbit.times[0] + k * span
        base = s0 if k % 2 == 0 else -s0
        # State perturbation at fixed time → perturbation of the impact time and state.
        fpost = _field(fm, t, base)
        dt = -delta[jc] / base[n + jc] if base[n + jc] != 0 else 0.0
        dz = delta + fpost * dt
        base_z.append([t, *base[keep]])
        dirs.append([dt, *dz[keep]])
        stops.append(1 if k % 2 == 0 else -1)
        delta = step @ delta
    z_ref = np.array(base_z).ravel()
    c = np.array(dirs).ravel()
    c = c / np.linalg.norm(c)
    stops = np.array(stops)
    sig = orbit.sigma
    zz = z_ref + amplitude * c

    def system(zv, sg):
        f_ = _flight_model(params, sg)
        tcs = periods * 2.0 * math.pi / f_.omega
        # Impact times scale with 1/σ at fixed forcing phase: unknowns are phases·(σ₀/σ).
        scale = np.tile([orbit.sigma / sg] + [1.0] * (mm - 1), nimp)
        r, jac = _shooting_residual(f_, (zv * scale).reshape(nimp, mm), stops, tcs)
        return r, jac * scale

    norm = np.inf
    for _ in range(max_iter):
        r, jac = system(zz, sig)
        h = 1e-7 * sig
        dr = (system(zz, sig + h)[0] - system(zz, sig - h)[0]) / (2.0 * h)
        g = c @ (zz - z_ref) - amplitude
        norm = max(np.max(np.abs(r)), abs(g))
        if norm < 1e-12:
            break
        big = np.zeros((mm * nimp + 1, mm * nimp + 1))
        big[:-1, :-1] = jac
        big[:-1, -1] = dr
        big[-1, :-1] = c
        d = np.linalg.solve(big, -np.concatenate([r, [g]]))
        zz = zz + d[:-1]
        sig = sig + d[-1]
    if not norm < 1e-9:
        raise ParameterError("amplitude", amplitude,
                             f"small enough for Newton to converge (residual {norm:.3g})")
    zv = zz.reshape(nimp, mm)
    states = np.empty((nimp, mm))
    states[:, keep] = zv[:, 1:]
    states[:, jc] = [_bounds(sysm)[int(st)] for st in stops]
    seed = {"times": zv[:, 0] * orbit.sigma / sig, "states": states, "stops": stops,
            "periods": periods}
    return periodic_orbit(params, sig, seed)
