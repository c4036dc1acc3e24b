"""Linear analysis of a bladed disk: cyclic coordinates of the tuned disk, mistuned response.

Cyclic coordinates
    A tuned disk (:func:`~tunedimpact.structures.bladed_disk` without mistuning) has
    block-circulant matrices: block (j, k) depends on k − j (mod N) only. With the sector
    motion z_j = Z e^{iθ_h j}, θ_h = 2πh/N, every block row reduces to the s×s sector problem
    of harmonic h,

        A_h = Σ_k A_{0k} e^{iθ_h k}      (A = M, K₀, K₁, C),

    Hermitian in general; for the disk's coupling (a symmetric spring between neighbouring
    blade coordinates, A_{01} = A_{0,N−1} = A_{01}ᵀ) it is real,
    K₀,h = K₀,s + 2κ(1 − cos θ_h) e_b e_bᵀ, and harmonics h and N − h share it: the
    frequencies of 0 < h < N/2 are double (a forward and a backward travelling wave
    e^{±iθ_h j}, complex mode shapes), those of h = 0 and h = N/2 single (standing). So
    h = 0 … ⌊N/2⌋ gives all N·s frequencies; each is found by the generic analysis of
    :mod:`~tunedimpact.analysis.structural_linear` on the sector structure
    :func:`sector_structure` (frequencies, the σ² eigenproblem of the resonance speeds, the
    no-resonance band in the absorber tuning, f_cr).
Engine order
    Blade j forced by f cos(nστ − 2πnj/N) is the single harmonic q ≡ −n (mod N) of the
    basis e^{iθ_q j} (q ≡ n for a forward wave): in a tuned disk only nodal diameter
    h ≡ ±n (mod N) responds, every blade with the same amplitude, blade j lagging by
    2πnj/N. The other harmonics' resonance speeds are crossings of the order line that the
    tuned disk does not feel (mistuning couples them in).
Mistuned response
    (K(σ) − ω²M + iωC(σ)) Z = fF, ω = nσ, solved directly for all N·s coordinates, batched
    over σ and over mistuning samples (stacked NumPy solves, samples in chunks that bound
    the memory), with the modal damping of each disk recomputed at each σ as
    :meth:`Structure.damping_at` does, or held at one speed (``damping_sigma``); where
    K₁ = cM, or with the damping held, every speed of a disk comes from one eigen-solve
    (:func:`disk_response`). With ``locked=True`` the absorbers are held (y_j = 0): one
    coordinate per blade, the model of Whitehead's bound.
Localisation
    The amplification factor of a mistuned disk is max_{j,σ}|x_j| / max_{j,σ}|x_tuned,j| over
    the same speeds; :func:`localisation` counts the blades that carry the peak. For one
    degree of freedom per blade and light damping Whitehead (1966, "Effect of mistuning on
    the vibration of turbo-machine blades induced by wakes", J. Mech. Eng. Sci. 8, 15–21)
    showed it never exceeds (1 + √N)/2 (:func:`whitehead_bound`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
import xarray as xr

from .._labels import cf_variable
from ..structures import Stops, Structure
from ..structures.bladed_disk import Mistuning, bladed_disk, excited_harmonic
from ..structures.parameters import (
    ParameterError,
    Parameters,
    check_range,
    check_sigma,
    mass_normalised_modes,
    modal_damping_matrix,
)
from . import structural_linear as sl

__all__ = [
    "amplification",
    "cyclic_campbell",
    "cyclic_critical_force",
    "cyclic_frequencies",
    "cyclic_no_resonance_band",
    "cyclic_resonance_speeds",
    "cyclic_response",
    "disk_response",
    "excited_harmonic",
    "forced_harmonic",
    "harmonic_content",
    "localisation",
    "mistuning_study",
    "sector_structure",
    "whitehead_bound",
    "zzenf",
]

# Relative tolerance of the circulant (tuned) check and of a real sector problem.
_TUNED_RTOL = 1e-12
# Bytes of one batch of dynamic matrices in disk_response.
_CHUNK_BYTES = 64 * 2**20


def _disk(disk: Any) -> tuple[int, int]:
    if not isinstance(disk, Structure) or disk.attrs.get("structure") != "bladed_disk":
        raise ParameterError("disk", getattr(disk, "title", type(disk).__name__),
                             "a Structure built by bladed_disk", problem="has the wrong type")
    n, s = int(disk.attrs["n_blades"]), int(disk.attrs["sector_dof"])
    if n * s != disk.ndof:
        raise ParameterError("disk", disk.title, f"{n} sectors of {s} coordinates "
                             "(changed after bladed_disk?)")
    return n, s


def _blocks(a: np.ndarray, n: int, s: int) -> np.ndarray:
    """(…, N·s, N·s) → (…, N, s, N, s)."""
    return a.reshape(a.shape[:-2] + (n, s, n, s))


def _check_circulant(name: str, a: np.ndarray, n: int, s: int) -> None:
    b = _blocks(a, n, s)
    row = b[0, :, :, :]  # (s, N, s)
    scale = max(float(np.max(np.abs(a))), 1e-300)
    for j in range(1, n):
        if np.max(np.abs(b[j] - np.roll(row, j, axis=1))) > _TUNED_RTOL * scale:
            raise ParameterError("disk", "<mistuned>", f"a tuned disk (block-circulant {name}) "
                                 "for the cyclic analysis: use disk_response for a mistuned one")


def _harmonic(a: np.ndarray, n: int, s: int, h: int) -> np.ndarray:
    """A_h = Σ_k A_{0k} e^{iθ_h k}, real (checked), shape (…, s, s)."""
    row = a[..., :s, :].reshape(a.shape[:-2] + (s, n, s))
    k = np.arange(n)
    if h == 0:
        return row.sum(axis=-2)
    c = np.cos(2.0 * math.pi * h * k / n)
    sn = np.sin(2.0 * math.pi * h * k / n)
    re = np.einsum("...akb,k->...ab", row, c)
    im = np.einsum("...akb,k->...ab", row, sn)
    scale = max(float(np.max(np.abs(row))), 1e-300)
    if np.max(np.abs(im)) > 1e-12 * scale:
        raise ParameterError("disk", "<non-reciprocal coupling>",
                             "a disk whose sector problems are real (a symmetric coupling)")
    return re


def forced_harmonic(disk: Structure) -> tuple[int, int]:
    """The harmonic the disk's engine-order forcing is made of.

    Parameters
    ----------
    disk : Structure
        From :func:`~tunedimpact.structures.bladed_disk`.

    Returns
    -------
    q : int
        Blade j's force is F_s e^{2πiqj/N}, q in [0, N).
    h : int
        The nodal diameter min(q, N − q) it excites.
    """
    n, s = _disk(disk)
    ph = np.asarray(disk.forcing.phase).reshape(n, s)
    sh = np.asarray(disk.forcing.shape).reshape(n, s)
    if np.any(sh != sh[0]):
        raise ParameterError("disk.forcing", "<shape differs between sectors>",
                             "the same force on every sector")
    if n == 1:
        return 0, 0
    k = int(np.flatnonzero(sh[0])[0])
    q = int(round((ph[1, k] - ph[0, k]) * n / (2.0 * math.pi))) % n
    want = ph[0] + 2.0 * math.pi * q * np.arange(n)[:, None] / n
    if np.max(np.abs(np.angle(np.exp(1j * (ph - want)))[:, sh[0] != 0])) > 1e-9:
        raise ParameterError("disk.forcing", "<phases>", "an engine-order travelling wave")
    return q, min(q, n - q)


def sector_structure(disk: Structure, h: int) -> Structure:
    """The s-coordinate sector problem of harmonic (nodal diameter) h of a tuned disk.

    Parameters
    ----------
    disk : Structure
        A tuned disk from :func:`~tunedimpact.structures.bladed_disk`.
    h : int
        0 ≤ h ≤ N/2.

    Returns
    -------
    Structure
        M_h, K₀,h, K₁,h (module notes), the sector's stops, damping and forcing shape (unit
        phase: the amplitude of blade 0 in the cyclic solution), exact stiffness from the
        disk's. Its analyses (structural_linear) are those of harmonic h.
    """
    n, s = _disk(disk)
    if isinstance(h, bool) or not isinstance(h, int | np.integer) or not 0 <= h <= n // 2:
        raise ParameterError("h", h, f"a nodal diameter in [0, {n // 2}]")
    h = int(h)
    for name, a in (("mass", disk.mass), ("stiffness0", disk.stiffness0),
                    ("stiffness1", disk.stiffness1)):
        _check_circulant(name, a, n, s)
    modal = damping = None
    if disk.modal_damping is not None:
        z = np.asarray(disk.modal_damping).reshape(s, n)
        if np.any(z != z[:, :1]):
            raise ParameterError("disk.modal_damping", disk.modal_damping,
                                 "each sector ratio repeated N times (as bladed_disk builds)")
        modal = tuple(z[:, 0])
    elif disk.damping is not None:
        _check_circulant("damping", disk.damping, n, s)
        damping = _harmonic(disk.damping, n, s, h)
    stops = []
    for st in disk.stops:
        if st.coordinate < s:
            u = None if st.direction is None else np.asarray(st.direction)
            if u is not None and np.any(u[s:]):
                raise ParameterError("disk.stops", st, "impact directions within the sector")
            stops.append(Stops(st.coordinate, st.lower, st.upper, st.restitution,
                               direction=None if u is None else tuple(u[:s]), law=st.law))
    f = disk.forcing
    return Structure(
        mass=_harmonic(disk.mass, n, s, h),
        stiffness0=_harmonic(disk.stiffness0, n, s, h),
        stiffness1=_harmonic(disk.stiffness1, n, s, h),
        forcing=dataclasses.replace(f, shape=f.shape[:s], phase=f.phase[:s]),
        stops=tuple(stops), modal_damping=modal, damping=damping,
        names=tuple(nm.rsplit("_", 1)[0] for nm in disk.names[:s]), units=disk.units[:s],
        title=f"harmonic h = {h} of {disk.title}",
        exact_stiffness=lambda sigma: _harmonic(disk.stiffness(sigma), n, s, h),
        attrs={**{k: v for k, v in disk.attrs.items() if k != "structure"},
               "structure": "disk_harmonic", "harmonic": h},
    )


def _harmonics(disk: Structure) -> list[int]:
    n, _ = _disk(disk)
    return list(range(n // 2 + 1))


def cyclic_frequencies(disk: Structure, sigma: Any) -> np.ndarray:
    """Natural frequencies of a tuned disk per nodal diameter h = 0 … ⌊N/2⌋.

    Parameters
    ----------
    disk : Structure
        A tuned disk.
    sigma : float or array_like
        σ ≥ 0.

    Returns
    -------
    ndarray, shape ``sigma.shape + (⌊N/2⌋ + 1, s)``
        ω of family 1 … s (ascending) at each h; those of 0 < h < N/2 are double
        frequencies of the disk.
    """
    sig = check_sigma(sigma)
    return np.stack([sl.natural_frequencies(sector_structure(disk, h), sig)
                     for h in _harmonics(disk)], axis=-2)


def cyclic_resonance_speeds(disk: Structure, sigma_min: float = 0.0,
                            sigma_max: float = math.inf, *, order: Any = None) -> xr.Dataset:
    """Resonance speeds of engine order n per nodal diameter (σ² eigenproblem of each h).

    Parameters
    ----------
    disk : Structure
        A tuned disk.
    sigma_min, sigma_max : float
        Interval, 0 ≤ σ_min < σ_max ≤ inf.
    order : int, optional
        Engine order n (default the disk's).

    Returns
    -------
    xarray.Dataset
        ``resonance_sigma`` (``harmonic``, ``resonance``; NaN-padded) and ``excited``
        (``harmonic``): 1 for the h ≡ ±n (mod N) the order excites in the tuned disk.
    """
    n, _ = _disk(disk)
    o = disk.forcing.order if order is None else order
    he = excited_harmonic(o, n)
    roots = [sl.resonance_speeds(sector_structure(disk, h), sigma_min, sigma_max, order=o)
             for h in _harmonics(disk)]
    width = max([1] + [r.size for r in roots])
    res = np.full((len(roots), width), np.nan)
    for i, r in enumerate(roots):
        res[i, :r.size] = r
    hs = np.arange(len(roots))
    return xr.Dataset(
        {"resonance_sigma": cf_variable(res, ("harmonic", "resonance"), "resonance speed σ_r"),
         "excited": cf_variable((hs == he).astype(np.int8), ("harmonic",),
                                "excited by the engine order")},
        coords={"harmonic": cf_variable(hs, ("harmonic",), "nodal diameter h")},
        attrs={"order": float(o), "n_blades": n, "excited_harmonic": he},
    )


def cyclic_no_resonance_band(disk: Structure, *, order: Any = None
                             ) -> dict[int, tuple[tuple[float, float], ...]]:
    """The absorber tunings ñ free of resonances of order n, per nodal diameter h.

    The tuned disk of the paper's sector is rebuilt at each tuning (every blade's ñ) and the
    band of each harmonic's sector problem found by
    :func:`~tunedimpact.analysis.structural_linear.no_resonance_band`; in the tuned disk only
    the excited harmonic (:func:`~tunedimpact.structures.bladed_disk.excited_harmonic`)
    matters, h = 0 is the single blade's band.

    Parameters
    ----------
    disk : Structure
        A tuned disk of the paper's sector (built from Parameters).
    order : int, optional
        Engine order n (default the disk's).

    Returns
    -------
    dict
        h → closed intervals [ñ_lo, ñ_hi] (as :func:`no_resonance_band`).
    """
    from ..structures import TuningFamily

    n, _ = _disk(disk)
    a = disk.attrs
    if a.get("sector") != "paper_blade" or a.get("mistuned"):
        raise ParameterError("disk", disk.title, "a tuned disk of the paper's sector")
    p = Parameters.from_attrs(a)
    kappa, blade, wave = float(a["coupling"]), int(a["blade_coordinate"]), str(a["wave"])
    ad = p.alpha + p.delta
    out = {}
    for h in _harmonics(disk):
        fam = TuningFamily(
            build=lambda nt, h=h: sector_structure(
                bladed_disk(p.replace(tuning=float(nt)), n, kappa, blade=blade, wave=wave), h),
            name="tuning", to_variable=lambda nt: ad / nt**2,
            from_variable=lambda gm: math.sqrt(ad / gm), degree=2, reference=p.tuning)
        out[h] = sl.no_resonance_band(fam, order=order)
    return out


def cyclic_critical_force(disk: Structure, sigma: Any, *, damped: bool | None = None
                          ) -> np.ndarray:
    """f_cr per blade of a tuned disk: the force at which the linear absorber motion reaches
    its stops, the same on every blade (only the excited harmonic responds).

    Parameters
    ----------
    disk : Structure
        A tuned disk.
    sigma : float or array_like
        σ ≥ 0.
    damped : bool, optional
        As :func:`~tunedimpact.analysis.structural_linear.critical_force`.

    Returns
    -------
    ndarray, shape ``sigma.shape + (stops per sector,)``
    """
    _, h = forced_harmonic(disk)
    return sl.critical_force(sector_structure(disk, h), sigma, damped=damped)


def cyclic_response(disk: Structure, sigma: Any, *, amplitude: float | None = None
                    ) -> np.ndarray:
    """Complex amplitudes of every coordinate of a tuned disk, from its excited harmonic.

    z_j = Z_h e^{iθ_q j} with Z_h the response of :func:`sector_structure` of the excited h
    (module notes).

    Parameters
    ----------
    disk : Structure
        A tuned disk.
    sigma : float or array_like
        σ ≥ 0.
    amplitude : float, optional
        Force level f ≥ 0 (default the disk's).

    Returns
    -------
    ndarray of complex, shape ``sigma.shape + (N·s,)``
        As :func:`~tunedimpact.analysis.structural_linear.complex_amplitudes` of the disk.
    """
    n, s = _disk(disk)
    q, h = forced_harmonic(disk)
    z = sl.complex_amplitudes(sector_structure(disk, h), sigma, amplitude=amplitude)
    wave = np.exp(2j * math.pi * q * np.arange(n) / n) if n > 1 else np.ones(1)
    return (z[..., None, :] * wave[:, None]).reshape(z.shape[:-1] + (n * s,))


def harmonic_content(disk: Structure, z: Any) -> np.ndarray:
    """How much of a disk response lies in each cyclic harmonic q = 0 … N−1.

    Parameters
    ----------
    disk : Structure
        From :func:`~tunedimpact.structures.bladed_disk`.
    z : array_like, shape (…, N·s)
        Complex amplitudes.

    Returns
    -------
    ndarray, shape (…, N)
        ‖Z_q‖² / Σ‖Z_q‖², Z_q = (1/N)Σ_j z_j e^{−2πiqj/N} (NaN for z = 0).
    """
    n, s = _disk(disk)
    a = np.asarray(z)
    zq = np.fft.fft(a.reshape(a.shape[:-1] + (n, s)), axis=-2) / n
    e = np.sum(np.abs(zq) ** 2, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return e / e.sum(axis=-1, keepdims=True)


# -- Campbell and ZZENF data ---------------------------------------------------------------
def cyclic_campbell(disk: Structure, sigma: Any, orders: Any = (1, 2, 3, 4)) -> xr.Dataset:
    """Campbell-diagram data of a tuned disk: frequencies per h, order lines, resonances.

    Parameters
    ----------
    disk : Structure
        A tuned disk.
    sigma : array_like
        σ ≥ 0, one-dimensional.
    orders : sequence of int
        Engine orders n ≥ 1.

    Returns
    -------
    xarray.Dataset
        ``omega`` (``sigma``, ``harmonic``, ``family``), ``excitation`` nσ (``order``,
        ``sigma``), ``excited_harmonic`` (``order``), ``resonance_sigma`` (``order``,
        ``resonance``): the speeds where order n meets its excited harmonic.
    """
    n, _ = _disk(disk)
    sig = np.atleast_1d(check_sigma(sigma))
    if sig.ndim != 1:
        raise ParameterError("sigma", sigma, "a one-dimensional grid of speeds")
    ords = np.array([check_range("orders", o, 0.0, lo_open=True, fractions=True)
                     for o in np.atleast_1d(orders)])
    w = cyclic_frequencies(disk, sig)
    hx = np.array([excited_harmonic(o, n) for o in ords])
    roots = [sl.resonance_speeds(sector_structure(disk, int(h)), order=o)
             for o, h in zip(ords, hx, strict=True)]
    width = max([1] + [r.size for r in roots])
    res = np.full((ords.size, width), np.nan)
    for i, r in enumerate(roots):
        res[i, :r.size] = r
    return xr.Dataset(
        {"omega": cf_variable(w, ("sigma", "harmonic", "family"), "natural frequency ω"),
         "excitation": cf_variable(ords[:, None] * sig[None, :], ("order", "sigma"),
                                   "order line nσ"),
         "excited_harmonic": cf_variable(hx, ("order",), "nodal diameter excited"),
         "resonance_sigma": cf_variable(res, ("order", "resonance"), "resonance speed σ_r")},
        coords={"sigma": cf_variable(sig, ("sigma",), "rotor speed σ = Ω/ω₀"),
                "order": cf_variable(ords, ("order",), "engine order n"),
                "harmonic": cf_variable(np.arange(w.shape[-2]), ("harmonic",),
                                        "nodal diameter h"),
                "family": cf_variable(np.arange(1, w.shape[-1] + 1), ("family",),
                                      "mode family")},
        attrs={"title": f"Campbell diagram: {disk.title}", "n_blades": n},
    )


def zzenf(disk: Structure, sigma: float, orders: Any = None) -> xr.Dataset:
    """Zig-zag (ZZENF) diagram data: frequency vs nodal diameter at one speed, with the
    engine orders folded onto the nodal diameters they excite.

    Parameters
    ----------
    disk : Structure
        A tuned disk.
    sigma : float
        σ ≥ 0.
    orders : sequence of int, optional
        Engine orders n ≥ 1 (default 1 … 2N).

    Returns
    -------
    xarray.Dataset
        ``omega`` (``harmonic``, ``family``), and on ``order``: ``excited_harmonic``
        h(n) and ``excitation`` nσ, the zig-zag line through (h(n), nσ).
    """
    n, _ = _disk(disk)
    sg = float(check_sigma(sigma))
    ords = np.arange(1, 2 * n + 1) if orders is None else np.array(
        [check_range("orders", o, 0.0, lo_open=True) for o in np.atleast_1d(orders)])
    w = cyclic_frequencies(disk, sg)
    hx = np.array([excited_harmonic(o, n) for o in ords])
    return xr.Dataset(
        {"omega": cf_variable(w, ("harmonic", "family"), "natural frequency ω"),
         "excited_harmonic": cf_variable(hx, ("order",), "nodal diameter excited"),
         "excitation": cf_variable(ords * sg, ("order",), "engine-order frequency nσ")},
        coords={"harmonic": cf_variable(np.arange(w.shape[0]), ("harmonic",), "nodal diameter h"),
                "family": cf_variable(np.arange(1, w.shape[1] + 1), ("family",), "mode family"),
                "order": cf_variable(ords.astype(float), ("order",), "engine order n")},
        attrs={"title": f"ZZENF at σ = {sg:g}: {disk.title}", "sigma": sg, "n_blades": n},
    )


# -- mistuned forced response --------------------------------------------------------------
def _batched_modes(mass: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """mass_normalised_modes with a mass per disk: mass (D, n, n), k (D, S, n, n)."""
    lc = np.linalg.cholesky(mass)
    li = np.linalg.inv(lc)[:, None]
    w2, u = np.linalg.eigh(li @ k @ np.swapaxes(li, -1, -2))
    return np.sqrt(np.clip(w2, 0.0, None)), np.swapaxes(li, -1, -2) @ u


#: ``method`` of :func:`disk_response`: "auto" (the fast exact forms where they apply, else
#: the stacked solve) or "direct" (the stacked solve at every speed, the reference).
RESPONSE_METHODS = ("auto", "direct")
# A fast-form response is checked against the direct solve at two speeds; off by more than
# this (relative to its largest amplitude) the disk is solved directly instead.
_FAST_CHECK_RTOL = 1e-9
# K₁ = cM to this relative tolerance: the modes of (K(σ), M) do not depend on σ.
_PROPORTIONAL_RTOL = 1e-13


class _DiskMatrices(NamedTuple):
    """One disk on the solved coordinates: M, K₀, K₁, the force, the order and either a
    constant damping matrix ``c`` or the modal ratios ``ratios`` (recomputed at each σ)."""

    m: np.ndarray
    k0: np.ndarray
    k1: np.ndarray
    c: np.ndarray | None
    ratios: np.ndarray | None
    f: np.ndarray
    order: float


def _disk_matrices(d: Structure, idx: np.ndarray, locked: bool, zeta: float | None,
                   amplitude: float | None, damping_sigma: float | None) -> _DiskMatrices:
    ix = np.ix_(idx, idx)
    m, k0, k1 = d.mass[ix], d.stiffness0[ix], d.stiffness1[ix]
    amp = d.forcing.amplitude if amplitude is None else amplitude
    f = amp * d.forcing.complex_shape[idx]
    order = float(d.forcing.order)
    if locked:
        r = (d.modal_damping[0] if d.modal_damping else 0.0) if zeta is None else zeta
        ratios = np.full(idx.size, float(r))
    elif d.damping is not None:
        return _DiskMatrices(m, k0, k1, np.asarray(d.damping)[ix], None, f, order)
    elif d.is_damped:
        ratios = np.asarray(d.modal_damping, dtype=float)
    else:
        ratios = np.zeros(idx.size)
    if damping_sigma is not None:
        c = np.zeros_like(m)
        if np.any(ratios):
            w, phi = mass_normalised_modes(m, k0 + damping_sigma**2 * k1)
            c = modal_damping_matrix(m, w, phi, ratios)
        return _DiskMatrices(m, k0, k1, c, None, f, order)
    return _DiskMatrices(m, k0, k1, None, ratios, f, order)


def _modal_response(x: _DiskMatrices, sig: np.ndarray) -> np.ndarray | None:
    """Exact response with the modal damping recomputed at every σ when K₁ = cM: the modes
    of (K₀ + σ²K₁, M) are then those of (K₀, M) at every σ, with ω_r² = λ_r + cσ² (the
    locked disk of stiffness mistuning). One eigen-solve per disk, every speed in one
    formula. None when K₁ is not proportional to M."""
    scale = float(np.max(np.abs(x.m)))
    c1 = float(np.sum(x.k1 * x.m) / np.sum(x.m * x.m))
    if np.max(np.abs(x.k1 - c1 * x.m)) > _PROPORTIONAL_RTOL * max(
            float(np.max(np.abs(x.k1))), 1e-300 * scale):
        return None
    li = np.linalg.inv(np.linalg.cholesky(x.m))
    lam, u = np.linalg.eigh(li @ x.k0 @ li.T)
    phi = li.T @ u
    w2 = np.clip(lam[None, :] + c1 * (sig * sig)[:, None], 0.0, None)
    w = x.order * sig[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        q = (phi.T @ x.f)[None, :] / (w2 - w * w + 2j * x.ratios[None, :] * np.sqrt(w2) * w)
    return q @ phi.T


def _pole_residue_response(x: _DiskMatrices, sig: np.ndarray) -> np.ndarray | None:
    """Exact response with a constant damping matrix C, all speeds in one formula.

    With λ = iσ the dynamic matrix is a real quadratic Q(λ) = K₀ + λnC + λ²(n²M − K₁)
    (D(σ) = Q(iσ)); shifted to a real λ₀ where Q is positive definite and linearised in
    μ = 1/(λ − λ₀), one real eigen-solve of size 2s per disk gives
    Z(σ) = Σ_r v_r μ_r w_r / (1 − μ_r(iσ − λ₀)) (docs/theory.md, "Fast mistuned response").
    Coordinates are scaled by √M_ii first. None when no shift is positive definite or the
    check at two speeds against the direct solve fails."""
    s = 1.0 / np.sqrt(np.diag(x.m))
    sc = s[:, None] * s[None, :]
    n = x.m.shape[0]
    q2 = sc * (x.order**2 * x.m - x.k1)
    q1b = sc * (x.order * x.c)
    k0 = sc * x.k0
    top = float(np.max(sig))
    for frac in (0.5, 0.2, 0.05, 0.01):
        lam0 = frac * top
        q0 = k0 + lam0 * q1b + lam0 * lam0 * q2
        try:
            lc = np.linalg.cholesky(q0)
        except np.linalg.LinAlgError:
            continue
        break
    else:
        return None

    def q0_solve(b):
        return np.linalg.solve(lc.T, np.linalg.solve(lc, b))

    g = np.zeros((2 * n, 2 * n))
    g[:n, :n] = -q0_solve(q1b + 2.0 * lam0 * q2)
    g[:n, n:] = -q0_solve(q2)
    g[n:, :n] = np.eye(n)
    mu, v = np.linalg.eig(g)
    fs = s * x.f
    rhs = np.zeros(2 * n, dtype=complex)
    rhs[:n] = q0_solve(fs.real) + 1j * q0_solve(fs.imag)
    try:
        w = np.linalg.solve(v, rhs)
    except np.linalg.LinAlgError:
        return None
    t = 1j * sig - lam0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        z = ((mu * w)[None, :] / (1.0 - mu[None, :] * t[:, None])) @ v[n:, :].T
    z *= s[None, :]
    top_z = float(np.max(np.abs(z))) if np.all(np.isfinite(z)) else math.inf
    if not math.isfinite(top_z):
        return None
    for k in {int(np.argmax(np.max(np.abs(z), axis=1))), sig.size // 2}:
        om = x.order * sig[k]
        dyn = x.k0 + sig[k] ** 2 * x.k1 - om * om * x.m + 1j * om * x.c
        ref = np.linalg.solve(dyn, x.f)
        if np.max(np.abs(ref - z[k])) > _FAST_CHECK_RTOL * max(top_z, 1e-300):
            return None
    return z


def disk_response(disks: Structure | Sequence[Structure], sigma: Any, *, locked: bool = False,
                  zeta: float | None = None, amplitude: float | None = None,
                  damping_sigma: float | None = None, method: str = "auto") -> np.ndarray:
    """Complex amplitudes of every blade and absorber of (mistuned) disks over speeds.

    (K(σ) − ω²M + iωC)Z = fF for each disk and σ (module notes). With the modal damping
    recomputed at every σ (the default) the response is the stacked solve, except where
    K₁ = cM (the locked disk of blade-stiffness mistuning), whose modes do not depend on σ:
    one eigen-solve per disk then gives every speed. With ``damping_sigma`` the damping
    matrix of each disk is the modal one at that speed, held over the speeds, and every disk
    is one pole–residue formula over all speeds (docs/theory.md, "Fast mistuned response").
    Both fast forms equal the stacked solve to 1e-10 (tests/test_disk_mistuning.py); the
    pole–residue form is also checked against a direct solve at two speeds on every call
    and replaced by the stacked solve if it is off by more than 1e-9.

    Parameters
    ----------
    disks : Structure or sequence of Structure
        Disks of the same size (e.g. mistuning samples of one design).
    sigma : array_like
        σ > 0, one-dimensional.
    locked : bool
        Hold every absorber (y_j = 0): the blade coordinates only.
    zeta : float, optional
        With ``locked``: modal damping ratio in [0, 1) of every locked mode (default the
        disk's first modal ratio ζ₁, as
        :func:`~tunedimpact.analysis.structural_linear.locked_response`).
    amplitude : float, optional
        Force level f ≥ 0 (default each disk's).
    damping_sigma : float, optional
        σ_d ≥ 0: compute each disk's modal damping matrix at σ_d and hold it at every speed
        (default None: recomputed at every σ). A disk with a given damping matrix keeps it.
    method : {"auto", "direct"}
        "auto": the fast forms where they apply; "direct": the stacked solve at every speed.

    Returns
    -------
    ndarray of complex, shape (D, len(sigma), N·s) or (D, len(sigma), N) when locked
        D the number of disks (1 for a single Structure). Undamped: ±inf/NaN at an exact
        resonance.
    """
    ds = [disks] if isinstance(disks, Structure) else list(disks)
    if not ds or not all(isinstance(d, Structure) for d in ds):
        raise ParameterError("disks", disks, "a Structure or a non-empty sequence of them",
                             problem="has the wrong type")
    if len({d.ndof for d in ds}) != 1:
        raise ParameterError("disks", [d.ndof for d in ds], "disks of the same size")
    sig = np.atleast_1d(check_sigma(sigma, positive=True))
    if sig.ndim != 1:
        raise ParameterError("sigma", sigma, "a one-dimensional grid of speeds")
    if zeta is not None:
        zeta = check_range("zeta", zeta, 0.0, 1.0, hi_open=True)
    if amplitude is not None:
        amplitude = check_range("amplitude", amplitude, 0.0)
    if damping_sigma is not None:
        d_sig = check_sigma(damping_sigma, name="damping_sigma")
        if d_sig.ndim:
            raise ParameterError("damping_sigma", damping_sigma, "one speed σ ≥ 0")
        damping_sigma = float(d_sig)
    if method not in RESPONSE_METHODS:
        raise ParameterError("method", method, f"one of {', '.join(RESPONSE_METHODS)}")
    idx = np.array(ds[0].free if locked else range(ds[0].ndof))
    if locked and not ds[0].stops:
        raise ParameterError("locked", locked, "False for a disk without absorbers")
    n = idx.size
    out = np.empty((len(ds), sig.size, n), dtype=complex)
    mats = [_disk_matrices(d, idx, locked, zeta, amplitude, damping_sigma) for d in ds]
    rest = []
    for i, x in enumerate(mats):
        z = None
        if method == "auto":
            z = _modal_response(x, sig) if x.c is None else _pole_residue_response(x, sig)
        if z is None:
            rest.append(i)
        else:
            out[i] = z
    chunk = max(1, int(_CHUNK_BYTES // (16 * sig.size * n * n * 3)))
    for c0 in range(0, len(rest), chunk):
        sel = rest[c0:c0 + chunk]
        part = [mats[i] for i in sel]
        mass = np.stack([x.m for x in part])
        k = np.stack([ds[i].stiffness(sig)[:, idx][:, :, idx] for i in sel])
        w = np.array([x.order for x in part])[:, None] * sig[None, :]
        dyn = (k - (w * w)[..., None, None] * mass[:, None]).astype(complex)
        for j, x in enumerate(part):
            if x.c is not None:
                dyn[j] += 1j * w[j, :, None, None] * x.c
        modal = [j for j, x in enumerate(part) if x.c is None and np.any(x.ratios)]
        if modal:  # the modal damping of all these disks in one batched eigen-solve
            om, phi = _batched_modes(mass[modal], k[modal])
            z = np.stack([part[j].ratios for j in modal])[:, None, :]
            mphi = mass[modal][:, None] @ phi
            c = (mphi * (2.0 * z * om)[..., None, :]) @ np.swapaxes(mphi, -1, -2)
            dyn[modal] += 1j * w[modal][..., None, None] * c
        f = np.stack([x.f for x in part])
        with np.errstate(divide="ignore", invalid="ignore"):
            out[sel] = sl._solve(dyn, np.broadcast_to(f[:, None, :], dyn.shape[:-1]))
    return out


def whitehead_bound(n_blades: int) -> float:
    """Whitehead's bound (1 + √N)/2 on the amplification factor of one-DOF-per-blade disks.

    Whitehead (1966, "Effect of mistuning on the vibration of turbo-machine blades induced
    by wakes", J. Mech. Eng. Sci. 8, 15–21) derived it for blades with one degree of freedom
    each and light damping, the same on every blade; Whitehead (1998, "The maximum factor
    by which forced vibration of blades can increase due to mistuning", J. Eng. Gas
    Turbines Power 120, 115–119) gave the conditions under which it is reached, for
    aerodynamic and for mechanical coupling. It bounds the largest response over the
    speeds (the amplification factor of :func:`amplification`), not the ratio at one
    speed, and not disks with more than one coordinate per blade (free or impacting
    absorbers).

    Parameters
    ----------
    n_blades : int
        N ≥ 1.

    Returns
    -------
    float
        (1 + √N)/2 ≥ 1, dimensionless.
    """
    n = check_range("n_blades", n_blades, 1.0)
    return 0.5 * (1.0 + math.sqrt(n))


#: Share of the blade energy Σ|x_j|² at the peak speed that ``localised_blades`` counts.
ENERGY_SHARE = 0.9
# Disks per batch in amplification (bounds the memory of the complex amplitudes).
_AMPLIFICATION_CHUNK = 32


def localisation(x: Any, share: float = ENERGY_SHARE) -> tuple[np.ndarray, np.ndarray]:
    """How many blades carry a response: participation number and energy count.

    Parameters
    ----------
    x : array_like, shape (..., N)
        Blade amplitudes |x_j| (at the peak speed, say).
    share : float
        In (0, 1]: the share of Σ|x_j|² the energy count must reach (default 0.9).

    Returns
    -------
    participation : ndarray, shape (...)
        (Σ|x_j|²)²/Σ|x_j|⁴: N for equal amplitudes, 1 for one blade alone.
    blades : ndarray of int, shape (...)
        The fewest blades whose |x_j|² add up to ``share`` of Σ|x_j|².

    Examples
    --------
    >>> p, b = localisation([[1.0, 1.0, 1.0, 1.0], [1.0, 0.0, 0.0, 0.0]])
    >>> p.tolist(), b.tolist()
    ([4.0, 1.0], [4, 1])
    """
    share = check_range("share", share, 0.0, 1.0, lo_open=True)
    e = np.abs(np.asarray(x, dtype=float)) ** 2
    total = e.sum(axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        part = total**2 / np.sum(e * e, axis=-1)
        cum = np.cumsum(np.sort(e, axis=-1)[..., ::-1], axis=-1) / total[..., None]
    blades = np.argmax(cum >= share * (1.0 - 1e-12), axis=-1) + 1
    return part, blades


def amplification(disks: Sequence[Structure], tuned: Structure, sigma: Any, *,
                  locked: bool = False, zeta: float | None = None,
                  damping_sigma: float | None = None, method: str = "auto") -> xr.Dataset:
    """Amplification factors of mistuned disks: largest blade response over blades and speeds,
    over the tuned disk's largest blade response on the same speeds.

    Parameters
    ----------
    disks : sequence of Structure
        Mistuned disks (the samples).
    tuned : Structure
        The tuned disk of the same design.
    sigma : array_like
        σ > 0, one-dimensional (should resolve the resonance peaks).
    locked : bool
        Absorbers held (one DOF per blade), as :func:`disk_response`.
    zeta : float, optional
        Locked modal damping, as :func:`disk_response`.
    damping_sigma : float, optional
        Hold each disk's modal damping at this σ, as :func:`disk_response` (the tuned disk
        too).
    method : {"auto", "direct"}
        As :func:`disk_response`.

    Returns
    -------
    xarray.Dataset
        On ``sample``: ``amplification`` A, ``blade`` (the blade of the maximum),
        ``sigma_peak`` (its speed), ``participation`` (the number of blades carrying the
        peak's blade energy, (Σ|x_j|²)²/Σ|x_j|⁴, N for a travelling wave, 1 for one
        blade) and ``localised_blades`` (the fewest blades holding 90 % of Σ|x_j|² at the
        peak speed, :func:`localisation`); attrs ``tuned_peak`` and ``whitehead_bound``.
    """
    n, s = _disk(tuned)
    sig = np.atleast_1d(check_sigma(sigma, positive=True))
    blades = slice(None) if locked else slice(int(tuned.attrs["blade_coordinate"]), None, s)
    kw = {"locked": locked, "zeta": zeta, "damping_sigma": damping_sigma, "method": method}
    xt = np.abs(disk_response(tuned, sig, **kw)[0][:, blades])
    ref = float(np.max(xt))
    ds_ = list(disks)
    amp, js, ks, part, count = [], [], [], [], []
    for c0 in range(0, len(ds_), _AMPLIFICATION_CHUNK):
        x = np.abs(disk_response(ds_[c0:c0 + _AMPLIFICATION_CHUNK], sig, **kw)[:, :, blades])
        flat = x.reshape(x.shape[0], -1)
        at = np.argmax(flat, axis=1)
        k, j = np.unravel_index(at, x.shape[1:])
        pp, cc = localisation(x[np.arange(x.shape[0]), k])  # (D, N) at the peak speed
        amp.append(flat[np.arange(flat.shape[0]), at] / ref)
        js.append(j)
        ks.append(k)
        part.append(pp)
        count.append(cc)
    dims = ("sample",)
    return xr.Dataset(
        {"amplification": cf_variable(np.concatenate(amp), dims, "amplification factor"),
         "blade": cf_variable(np.concatenate(js), dims, "blade of the largest response"),
         "sigma_peak": cf_variable(sig[np.concatenate(ks)], dims,
                                   "speed of the largest response"),
         "participation": cf_variable(np.concatenate(part), dims,
                                      "blades carrying the peak response"),
         "localised_blades": cf_variable(np.concatenate(count), dims,
                                         "fewest blades holding 90 % of the peak energy")},
        coords={"sample": cf_variable(np.arange(len(ds_)), dims, "mistuning sample")},
        attrs={"tuned_peak": ref, "whitehead_bound": whitehead_bound(n), "n_blades": n,
               "locked": int(locked),
               "damping_sigma": math.nan if damping_sigma is None else float(damping_sigma)},
    )


def mistuning_study(params: Any, n_blades: int, coupling: float, levels: Any, sigma: Any, *,
                    samples: int = 100, field: str = "stiffness", distribution: str = "normal",
                    seed: int = 0, locked: bool = False, zeta: float | None = None,
                    damping_sigma: float | None = None, method: str = "auto"
                    ) -> xr.Dataset:
    """Amplification factor vs mistuning level: Monte Carlo over random mistuning samples.

    Sample i of level l is :meth:`Mistuning.random` with seed ``seed + i`` (the same
    patterns scaled at every level).

    Parameters
    ----------
    params : Parameters or Structure
        The sector (as :func:`~tunedimpact.structures.bladed_disk`).
    n_blades : int
        N in [1, 512].
    coupling : float
        κ ≥ 0.
    levels : array_like
        Mistuning levels in [0, 1] (standard deviation or half-width of the deviations).
    sigma : array_like
        σ > 0, one-dimensional.
    samples : int
        Samples per level, ≥ 1.
    field : str
        The mistuned field (stiffness, tuning, mass_ratio, restitution, gap).
    distribution : {"normal", "uniform"}
        As :meth:`Mistuning.random`.
    seed : int
        First seed, ≥ 0.
    locked : bool
        Absorbers held.
    zeta : float, optional
        Locked modal damping, as :func:`disk_response`.
    damping_sigma : float, optional
        Hold each disk's modal damping at this σ (as :func:`disk_response`).
    method : {"auto", "direct"}
        As :func:`disk_response`.

    Returns
    -------
    xarray.Dataset
        ``amplification``, ``blade``, ``participation``, ``localised_blades`` on
        (``level``, ``sample``), the
        seeds on ``sample``; attrs as :func:`amplification`.
    """
    lv = np.atleast_1d(np.asarray(levels, dtype=float))
    if lv.ndim != 1 or lv.size == 0 or not np.all((lv >= 0) & (lv <= 1)):
        raise ParameterError("levels", levels, "mistuning levels in [0, 1] (a 1-D list)")
    if isinstance(samples, bool) or not isinstance(samples, int | np.integer) or samples < 1:
        raise ParameterError("samples", samples, "an integer ≥ 1")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ParameterError("seed", seed, "an integer ≥ 0")
    fields = ("stiffness", "tuning", "mass_ratio", "restitution", "gap")
    if field not in fields:
        raise ParameterError("field", field, f"one of {', '.join(fields)}")
    tuned = bladed_disk(params, n_blades, coupling)
    out = []
    for level in lv:
        disks = [bladed_disk(params, n_blades, coupling, Mistuning.random(
            n_blades, **{field: float(level)}, distribution=distribution, seed=int(seed) + i))
            for i in range(samples)]
        out.append(amplification(disks, tuned, sigma, locked=locked, zeta=zeta,
                                 damping_sigma=damping_sigma, method=method))
    ds = xr.concat(out, dim="level")
    ds = ds.assign_coords(
        level=cf_variable(lv, ("level",), f"mistuning level of {field} ({distribution})"),
        seed=cf_variable(int(seed) + np.arange(samples), ("sample",), "seed of the sample"))
    return ds.assign_attrs(field=field, distribution=distribution)

