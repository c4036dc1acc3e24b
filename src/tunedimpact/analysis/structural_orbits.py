"""Symmetric impacting orbits of any structure with the half-period symmetry.

The generalisation of the paper's matching conditions (:mod:`tunedimpact.analysis.orbits`, Section 4)
from the blade–absorber pair to a :class:`~tunedimpact.structures.Structure` with N
coordinates. Only the σ-only work is built here (:func:`structure_batch`); the quadratic,
the flight checks and extrema, the saltation matrices, multipliers and the stability and
neutral flags are those of :mod:`tunedimpact.analysis.orbits`, and
:func:`~tunedimpact.analysis.orbits.response_curve`, :func:`~tunedimpact.analysis.orbits.locate_bifurcations`
and :func:`~tunedimpact.analysis.orbits.periodic_orbit` take a structure directly.

Symmetry
    A linear structure with symmetric two-sided stops −b ≤ z_j ≤ b on its constrained
    coordinate, no constant force and harmonic forcing is invariant under
    (z, τ) → (−z, τ + T/2), T = 2π/ω, ω = nσ. A symmetric orbit of period N·T (N odd) leaves
    z_j = +b at τ₀ with state s₀, flies Δ = N·T/2 and hits z_j = −b, and the state just after
    that impact is −s₀.
Matching conditions
    With the impact law z'⁺ = z'⁻ − (1+e) v u (v = z'_j⁻, u_j = 1), the post-impact velocity
    of z_j is −ev, so s₀ = (z₀, z'₀) with z₀_j = b and z'₀_j = e v. The flight is exact,
    s(τ₀ + Δ) = Φ s₀ − (I + Φ) s_p(τ₀), Φ = e^{AΔ}, and s_p(τ₀) = a[Re S, −Im S](cos ωτ₀,
    sin ωτ₀) with S = (iωI − A)⁻¹(0, M⁻¹F) (complex force shape, per-coordinate phases
    included). The conditions s(τ₀ + Δ) = (−z₀, −z'₀ + (1+e) v u) are 2N equations H ξ = r,
    linear in the 2N + 1 unknowns ξ = (z₀ without z_j, z'₀ without z'_j, v, a cos ωτ₀,
    a sin ωτ₀) with H, r independent of the force level. The solutions are the line
    ξ_p + λk (k spanning the null space of H, from its SVD; ξ_p the minimum-norm solution),
    and cos² + sin² = 1 is the quadratic |k_c|²λ² + 2(ξ_p,c·k_c)λ + |ξ_p,c|² − a² = 0: none or
    two orbits per (σ, N), every one of them, exactly as for the paper. All σ-only work
    (Φ, S, H, its SVD) is batched over σ and shared by every force level.
Why the paper keeps its own σ-only work
    For :func:`~tunedimpact.structures.paper_blade` this construction gives the paper's
    orbits with the same flags, but not the same last digits as the closed form of
    :mod:`tunedimpact.analysis.orbits` (modal 2×2 transitions, cofactor null vector and the
    elimination of the best-conditioned unknown). Measured by routing ``Parameters``
    through :func:`structure_batch` and recomputing tests/reference/fig8.npz: flags and
    bifurcation records identical (event σ to 9e-16), but orbit values off by up to 1.4e-12
    (``peak_y``, ``loop_y``; ``x0``, ``ydot_minus`` 1.1e-12) and multipliers by 1.5e-11
    (relative), above the 1e-12 to which the pre-structure reference files must be
    reproduced; on 200 σ for three parameter sets (tests/test_structural_orbits.py) values
    differ by ≤ 8e-13, multipliers by ≤ 6e-11 (the pivot law, near grazing). So the paper's
    :class:`~tunedimpact.structures.parameters.Parameters` keep that closed-form σ-only step; everything
    after it is one code for both.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import xarray as xr

from .._labels import cf_variable
from ..structures import Structure
from ..structures.parameters import ParameterError
from .orbits import _Batch, _flag_variables, _layout, _orbit_grid, _reset_matrix

__all__ = ["check_symmetric", "structure_batch", "symmetric_orbits"]


def check_symmetric(structure: Structure) -> tuple[int, float]:
    """The constrained coordinate j and stop distance b of a structure with the symmetry.

    Parameters
    ----------
    structure : Structure
        Exactly one constrained coordinate with stops −b ≤ z_j ≤ b, b finite and > 0.

    Returns
    -------
    (int, float)
        j and b.

    Raises
    ------
    ParameterError
        Naming the field that breaks the half-period symmetry.
    """
    if not isinstance(structure, Structure):
        raise ParameterError("structure", type(structure).__name__, "a Structure",
                             problem="has the wrong type")
    if len(structure.stops) != 1:
        raise ParameterError("stops", f"<{len(structure.stops)} constrained coordinates>",
                             "exactly one for the symmetric orbits")
    st = structure.stops[0]
    if not (np.isfinite(st.upper) and st.upper > 0 and st.lower == -st.upper):
        raise ParameterError("stops.lower", st.lower,
                             f"−upper = {-st.upper:g} (symmetric two-sided stops)")
    return st.coordinate, st.upper


def structure_batch(structure: Structure, sigma: Any, period: int) -> _Batch:
    """The σ-only work of the symmetric orbits of a structure, for every σ at once.

    Parameters
    ----------
    structure : Structure
        With the half-period symmetry (:func:`check_symmetric`).
    sigma : array_like
        σ > 0, shape (K,).
    period : int
        Odd N.

    Returns
    -------
    tunedimpact.analysis.orbits._Batch
        Φ(Δ), the forced response S, the flight eigen-decomposition, and the null space and
        particular solution of H ξ = r (module notes), for :mod:`tunedimpact.analysis.orbits`.
    """
    j, b = check_symmetric(structure)
    sig = np.atleast_1d(np.asarray(sigma, dtype=float)).ravel()
    n = structure.ndof
    e = structure.stops[0].restitution
    u = np.asarray(structure.at(float(sig[0])).direction)  # σ-independent
    k_s = sig.size
    mi = np.linalg.inv(structure.mass)
    a = np.zeros((k_s, 2 * n, 2 * n))
    a[:, :n, n:] = np.eye(n)
    a[:, n:, :n] = -(mi @ structure.stiffness(sig))
    a[:, n:, n:] = -(mi @ structure.damping_at(sig))
    lam, vec = np.linalg.eig(a)
    if not structure.is_damped:
        lam = 1j * lam.imag  # as flight.FlightModel: undamped exponents exactly imaginary
    vinv = np.linalg.inv(vec)
    omega = structure.forcing.order * sig
    span = period * np.pi / omega
    trans = ((vec * np.exp(lam * span[:, None])[:, None, :]) @ vinv).real
    bf = np.zeros(2 * n, dtype=complex)
    bf[n:] = mi @ structure.forcing.complex_shape
    sh = np.linalg.solve(1j * omega[:, None, None] * np.eye(2 * n) - a,
                         np.broadcast_to(bf, (k_s, 2 * n))[..., None])[..., 0]
    ipf = np.eye(2 * n) + trans
    p1 = np.stack([-np.einsum("kij,kj->ki", ipf, sh.real),
                   np.einsum("kij,kj->ki", ipf, sh.imag)], axis=-1)  # (K, 2N, 2)
    # s₀ = A_s ξ + b_s and the target (−z₀, −z'₀ + (1+e)v u) = A_t ξ − b_s.
    a_s, b_s = _layout(n, j, b, e)
    a_t = -a_s.copy()
    a_t[n:, 2 * n - 2] += (1.0 + e) * u
    hm = trans @ a_s - a_t
    hm[:, :, 2 * n - 1:] += p1
    rhs = -(trans @ b_s) - b_s
    uu, sv, vt = np.linalg.svd(hm)  # (K, 2N, 2N), (K, 2N), (K, 2N+1, 2N+1)
    null = vt[:, -1, :]
    regular = sv[:, -1] > 1e-13 * sv[:, 0]
    # Minimum-norm particular solution through the same SVD.
    coef = np.einsum("kij,ki->kj", uu, rhs) / np.where(regular[:, None], sv, np.inf)
    xi_p = np.einsum("kji,kj->ki", vt[:, :2 * n, :], coef)
    kc, pc = null[:, -2:], xi_p[:, -2:]
    return _Batch(
        sigma=sig, period=period, omega=omega, span=span, trans=trans, amat=a, bf=bf, sh=sh,
        lam=lam, coef=vinv, shape=vec[:, :n, :], rmat=_reset_matrix(e, u, j), direction=u,
        stop=j, gap=float(b), restitution=e, a_s=a_s, b_s=b_s, xi_p=xi_p, null=null,
        qa=np.einsum("ki,ki->k", kc, kc), qb=np.einsum("ki,ki->k", pc, kc),
        qc=np.einsum("ki,ki->k", pc, pc), regular=regular,
    )


def symmetric_orbits(structure: Structure, sigma: Any, forces: Any = None, *,
                     period: int | Sequence[int] = 1, stability: bool = True,
                     references: bool = False) -> xr.Dataset:
    """Every symmetric impacting orbit of a symmetric structure over a grid of speeds.

    :func:`tunedimpact.analysis.orbits.response_curve` of a structure is this with
    ``references=True``.

    Parameters
    ----------
    structure : Structure
        One constrained coordinate with symmetric stops ±b (:func:`check_symmetric`).
    sigma : array_like
        σ > 0, one-dimensional.
    forces : float or array_like, optional
        Forcing amplitudes a ≥ 0 (default the structure's). With several, a ``force``
        dimension is added; the σ-only work is shared.
    period : int or sequence of int
        Odd N (flights of N·T/2); two roots (``branch``) per N.
    stability : bool
        Compute the Floquet multipliers.
    references : bool
        Add the linear references (non-impacting and locked amplitudes, critical force).

    Returns
    -------
    xarray.Dataset
        Dimensions ``sigma``, (``force``), ``branch``, ``state`` (2N: the coordinates, then
        their velocities, by the structure's names), ``coordinate`` (N), ``multiplier``.
        ``phase`` (ωτ₀ mod 2π at the impact at +b), ``t0``, ``state0`` (state just after
        it), ``v`` (z'_j just before the impact at −b), ``peak`` (max |z_i| over the cycle
        per coordinate; for z_j max(b, its interior loops)), ``loop`` (largest |z_j| at an
        interior stationary point, 0 if none), int8 flags ``exists``, ``sign_ok`` (v < 0),
        ``physical`` (and no stop reached inside the flight), ``stable``, ``neutral``
        (|μ|max = 1 to ``multiplier_tol``, the rule of :mod:`tunedimpact.analysis.orbits`);
        ``max_multiplier``, ``multiplier_tol``, ``multiplier_real`` / ``multiplier_imag``.
        With ``references``: ``Z_linear`` (|Z_i| of the non-impacting damped response, on
        ``coordinate``), ``Z_locked`` (|Z_i| with z_j held at 0, NaN on z_j),
        ``a_cr`` (critical amplitude b/|Z_j| per unit a) and ``impacts_required``
        (|Z_j| > b). For the paper's blade these are the ``phase``, ``x0``, ``xdot0``,
        ``ydot_minus``, ``peak_x`` … of :func:`tunedimpact.analysis.orbits.response_curve`.
    """
    j, b = check_symmetric(structure)
    sig, fs, periods, several, cat = _orbit_grid(
        lambda sg, n: structure_batch(structure, sg, n), sigma,
        structure.forcing.amplitude if forces is None else forces,
        forces is not None and np.ndim(forces) > 0, period, stability)
    dims = ("sigma", "force", "branch")
    unit = structure.units[j]
    data: dict[str, Any] = {
        "phase": cf_variable(cat["phase"], dims, "forcing phase ωτ₀ mod 2π at the +b impact",
                             "rad"),
        "t0": cf_variable(cat["t0"], dims, "impact time τ₀ in [0, T)"),
        "state0": cf_variable(cat["state0"], dims + ("state",), "state just after the impact"),
        "v": cf_variable(cat["v"], dims, "constrained velocity just before the −b impact"),
        "peak": cf_variable(cat["peak"], dims + ("coordinate",),
                            "peak amplitude max|z| over the cycle"),
        "loop": cf_variable(cat["loop"], dims, "largest |z_j| at an interior stationary point",
                            unit),
    }
    data.update(_flag_variables(cat, dims, "arrives at the stop from inside"))
    if references:
        data.update(_references(structure, sig, fs, j, b))
    names = [*structure.names, *(f"{nm}_dot" for nm in structure.names)]
    coords = {
        "sigma": ("sigma", sig, {"long_name": "rotor speed σ = Ω/ω₀"}),
        "force": ("force", fs, {"long_name": "forcing amplitude a"}),
        "branch": ("branch", np.arange(2 * len(periods)),
                   {"long_name": "root index (2 per period N)"}),
        "period_n": ("branch", np.repeat(periods, 2), {"long_name": "N, half-periods per flight"}),
        "root": ("branch", np.tile([0, 1], len(periods)),
                 {"long_name": "0: larger impact speed, 1: smaller"}),
        "state": ("state", np.array(names), {"long_name": "state component"}),
        "coordinate": ("coordinate", np.array(structure.names), {"long_name": "coordinate"}),
    }
    ds = xr.Dataset(data, coords=coords,
                    attrs={"title": f"Symmetric impacting orbits: {structure.title}",
                           "constrained_coordinate": structure.names[j],
                           **{k: v for k, v in structure.attrs.items()
                              if isinstance(v, str | int | float)}})
    if not several:
        ds = ds.isel(force=0)
    return ds


def _references(structure: Structure, sig: np.ndarray, fs: np.ndarray, j: int, b: float
                ) -> dict[str, Any]:
    """Linear references of a response curve; proportional to a, computed at a = 1."""
    from . import structural_linear as sl

    za = np.abs(sl.complex_amplitudes(structure, sig, amplitude=1.0))  # (K, N)
    free = list(structure.free)
    locked = np.full(za.shape, np.nan)
    if free:
        locked[:, free] = np.abs(sl.locked_response(structure, sig, amplitude=1.0))
    scale = lambda z: z[:, None, :] * fs[None, :, None]
    return {
        "Z_linear": cf_variable(scale(za), ("sigma", "force", "coordinate"),
                                "non-impacting amplitude |Z| (the structure's damping)"),
        "Z_locked": cf_variable(scale(locked), ("sigma", "force", "coordinate"),
                                "amplitude with the constrained coordinate held at 0"),
        "impacts_required": cf_variable((np.outer(za[:, j], fs) > b).astype(np.int8),
                                        ("sigma", "force"),
                                        "|Z_j| > b: the linear response would hit the stops"),
        "a_cr": cf_variable(sl.critical_force(structure, sig)[:, 0], ("sigma",),
                            "critical forcing amplitude b/|Z_j| (the structure's damping)"),
    }
