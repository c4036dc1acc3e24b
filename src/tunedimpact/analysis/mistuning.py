"""Mistuning statistics of a bladed disk at scale: Monte Carlo, worst case, summary.

One mistuning sample
    :func:`linear_sample` gives a mistuned disk's amplification factor — its largest blade
    response over blades and speeds over the tuned disk's — with the absorbers locked (one
    coordinate per blade, Whitehead's model) and free (linear, no impacts), the blade of the
    maximum, its speed and the localisation (:func:`~tunedimpact.analysis.cyclic.localisation`:
    the participation number and the fewest blades holding 90 % of the energy at the peak
    speed). :func:`impacting_sample` does the same for the impacting disk at one speed: the
    whole disk simulated from rest with an absorber constraint per blade, a transient
    discarded and the largest |x_j| over the settled record (sampled 64 times a period plus
    every impact), over the tuned disk's simulated value; the record's two halves tell
    whether it has settled (as ``peak_response``: within 2 %).
Monte Carlo as a study
    The analysis ``disk_mistuning`` of the study engine (registered in
    :mod:`tunedimpact.analysis.registry`) runs these per grid point of a spec whose
    ``[structure] builder = "bladed_disk"`` grids ``sample`` (the sample index; the seed is
    ``mistuning_seed + sample``, recorded as ``seed``) and any mistuning level: Dask
    workers, a Zarr store, resume. :func:`mistuning_summary` gives the percentiles.
Damping of the linear model
    The disk's modal damping recomputed at every speed needs an eigen-solve of the whole
    disk per speed; held at one speed it makes each disk one pole–residue formula over all
    speeds (:func:`~tunedimpact.analysis.cyclic.disk_response`, ``damping_sigma``). The
    default ``"every_speed"`` recomputes it (the package's definition; the locked disk of
    stiffness mistuning is fast this way too, free absorbers ~400× slower than held);
    ``"tuned_peak"`` holds it at the speed of the tuned disk's largest response (found
    with the damping recomputed at every speed). Held, it is close where the mistuned peak
    stays near the tuned one (2 % stiffness mistuning: factors within 0.007) and off
    where the mistuning moves the peak (1 % alternating absorber tuning: median 2.40
    against 2.29 exact; docs/theory.md, "Fast mistuned response").
Worst case
    :func:`worst_case` maximises the amplification factor over the pattern δ with
    ‖δ‖∞ ≤ level (L-BFGS-B from several starts, batched finite-difference gradients).
"""

from __future__ import annotations

import functools
import math
import re
from typing import Any

import numpy as np
import xarray as xr

from .._labels import cf_variable
from ..structures import Structure
from ..structures.bladed_disk import bladed_disk
from ..structures.parameters import (
    ParameterError,
    Parameters,
    check_range,
    check_sigma,
    mass_normalised_modes,
    modal_damping_matrix,
)
from . import cyclic as cy

__all__ = [
    "DAMPING_MODES",
    "MODELS",
    "PERCENTILES",
    "SETTLED_TOLERANCE",
    "damping_speed",
    "dwell_periods",
    "impacting_peaks",
    "impacting_sample",
    "linear_sample",
    "mistuning_summary",
    "sample_seed",
    "tuned_disk",
    "worst_case",
]

#: How the linear model's modal damping is evaluated (see the module notes).
DAMPING_MODES = ("tuned_peak", "every_speed", "fixed")
#: The models of a sample: absorbers locked, free (linear), impacting (simulated).
MODELS = ("locked", "free", "impacting")
#: Percentiles reported by :func:`mistuning_summary`.
PERCENTILES = (50.0, 95.0, 99.0)
#: Largest relative difference of the two halves' peaks of a settled impacting record.
SETTLED_TOLERANCE = 0.02


def tuned_disk(disk: Structure) -> Structure:
    """The tuned disk of a (mistuned) disk's design, rebuilt from its attrs.

    Parameters
    ----------
    disk : Structure
        From :func:`~tunedimpact.structures.bladed_disk` with the paper's sector.

    Returns
    -------
    Structure
    """
    n, _s = cy._disk(disk)
    a = disk.attrs
    if a.get("sector") != "paper_blade":
        raise ParameterError("disk", disk.title, "a disk of the paper's sector (its tuned "
                             "design is rebuilt from the parameters in its attrs)")
    return _tuned(tuple(sorted(Parameters.from_attrs(a).to_attrs().items())), n,
                  float(a["coupling"]), str(a["wave"]), int(a["blade_coordinate"]))


@functools.lru_cache(maxsize=16)
def _tuned(pkey: tuple, n: int, kappa: float, wave: str, blade: int) -> Structure:
    return bladed_disk(Parameters.from_attrs(dict(pkey)), n, kappa, blade=blade, wave=wave)


def sample_seed(disk: Structure) -> int:
    """The seed of a disk's random mistuning (from :meth:`Mistuning.random`), or −1.

    Parameters
    ----------
    disk : Structure
        From :func:`~tunedimpact.structures.bladed_disk`.

    Returns
    -------
    int
    """
    m = re.search(r"\bseed=(\d+)\b", str(disk.attrs.get("mistuning", "")))
    return int(m.group(1)) if m else -1


def _blade_rows(disk: Structure, locked: bool) -> slice:
    _n, s = cy._disk(disk)
    return slice(None) if locked else slice(int(disk.attrs["blade_coordinate"]), None, s)


def damping_speed(tuned: Structure, sigma: Any, *, locked: bool, zeta: float | None = None,
                  damping: str = "tuned_peak", damping_sigma: float | None = None
                  ) -> float | None:
    """The speed σ_d the linear model holds the modal damping at (None: every speed).

    Parameters
    ----------
    tuned : Structure
        The tuned disk.
    sigma : array_like
        σ > 0, the speed grid.
    locked : bool
        Absorbers held.
    zeta : float, optional
        Locked modal damping ratio (as :func:`~tunedimpact.analysis.cyclic.disk_response`).
    damping : {"tuned_peak", "every_speed", "fixed"}
        The speed of the tuned disk's largest blade response on the grid (its damping
        recomputed at every speed), None, or ``damping_sigma``.
    damping_sigma : float, optional
        σ_d ≥ 0 for ``"fixed"``.

    Returns
    -------
    float or None
    """
    if damping not in DAMPING_MODES:
        raise ParameterError("damping", damping, f"one of {', '.join(DAMPING_MODES)}")
    if damping == "every_speed":
        return None
    if damping == "fixed":
        if damping_sigma is None:
            raise ParameterError("damping_sigma", None, "a speed σ ≥ 0 with damping = fixed")
        return float(check_range("damping_sigma", damping_sigma, 0.0, 1e6))
    sig = np.atleast_1d(check_sigma(sigma, positive=True))
    return _tuned_peak_speed(tuned, tuple(sig.tolist()), locked, zeta)


@functools.lru_cache(maxsize=32)
def _tuned_peak_speed(tuned: Structure, sig: tuple, locked: bool, zeta: float | None) -> float:
    s = np.array(sig)
    x = np.abs(cy.disk_response(tuned, s, locked=locked, zeta=zeta)[0][:, _blade_rows(tuned,
                                                                                     locked)])
    return float(s[int(np.argmax(np.max(x, axis=1)))])


@functools.lru_cache(maxsize=32)
def _tuned_linear_peak(tuned: Structure, sig: tuple, locked: bool, zeta: float | None,
                       damping_sigma: float | None) -> float:
    x = cy.disk_response(tuned, np.array(sig), locked=locked, zeta=zeta,
                         damping_sigma=damping_sigma)[0][:, _blade_rows(tuned, locked)]
    return float(np.max(np.abs(x)))


def linear_sample(disk: Structure, sigma: Any, *, locked: bool, zeta: float | None = None,
                  damping: str = "every_speed", damping_sigma: float | None = None,
                  tuned: Structure | None = None) -> dict[str, float]:
    """Amplification factor and localisation of one mistuned disk, linear model.

    Parameters
    ----------
    disk : Structure
        A (mistuned) disk from :func:`~tunedimpact.structures.bladed_disk`.
    sigma : array_like
        σ > 0, one-dimensional (resolving the resonance peaks).
    locked : bool
        Absorbers held (one coordinate per blade) or free (linear).
    zeta : float, optional
        Locked modal damping ratio in [0, 1) (default the disk's ζ₁).
    damping : {"every_speed", "tuned_peak", "fixed"}
        Where the modal damping is evaluated (:func:`damping_speed`; default every speed).
    damping_sigma : float, optional
        σ_d for ``damping = "fixed"``.
    tuned : Structure, optional
        The tuned disk (default :func:`tuned_disk` of ``disk``).

    Returns
    -------
    dict
        ``amplification``, ``blade``, ``sigma_peak``, ``participation``,
        ``localised_blades``, ``tuned_peak`` (the tuned disk's largest |x_j|, ψ₀) and
        ``damping_sigma`` (NaN: every speed).
    """
    tuned = tuned_disk(disk) if tuned is None else tuned
    sig = np.atleast_1d(check_sigma(sigma, positive=True))
    if sig.ndim != 1:
        raise ParameterError("sigma", sigma, "a one-dimensional grid of speeds")
    key = tuple(sig.tolist())
    ds_ = damping_speed(tuned, sig, locked=locked, zeta=zeta, damping=damping,
                        damping_sigma=damping_sigma)
    ref = _tuned_linear_peak(tuned, key, locked, zeta, ds_)
    x = np.abs(cy.disk_response(disk, sig, locked=locked, zeta=zeta,
                                damping_sigma=ds_)[0][:, _blade_rows(disk, locked)])
    k, j = np.unravel_index(int(np.argmax(x)), x.shape)
    part, count = cy.localisation(x[k])
    return {"amplification": float(x[k, j] / ref), "blade": int(j),
            "sigma_peak": float(sig[k]), "participation": float(part),
            "localised_blades": int(count), "tuned_peak": ref,
            "damping_sigma": math.nan if ds_ is None else ds_}


def impacting_peaks(disk: Structure, sigma: float, *, transient_periods: int = 800,
                    record_periods: int = 200, samples_per_period: int = 64,
                    impacts_per_period: int = 100) -> dict[str, Any]:
    """Simulate a whole disk with impacts from rest and read its settled blade peaks.

    Parameters
    ----------
    disk : Structure
        From :func:`~tunedimpact.structures.bladed_disk` (one stop pair per absorber).
    sigma : float
        σ > 0.
    transient_periods, record_periods : int
        Forcing periods T = 2π/(nσ) discarded (≥ 0) and recorded (≥ 2).
    samples_per_period : int
        Dense samples of the record per period (≥ 8), plus every impact.
    impacts_per_period : int
        Impact cap per period and absorber (guards runaway chatter; ≥ 1).

    Returns
    -------
    dict
        ``peaks`` (N,) the largest |x_j| over the record, ``absorber_peaks`` the largest
        |z| of each constrained coordinate (the absorbers y_j), ``first`` / ``second`` the
        largest blade |x_j| over each half, ``impacts`` (N,) impacts per absorber in the
        record, ``status`` the record's end (a :class:`~tunedimpact.engine.simulate.Status`
        name), ``peak_change`` |second − first| / max, ``transient_impacts``.
    """
    from ..engine.simulate import simulate

    n, s = cy._disk(disk)
    sg = float(check_sigma(sigma, positive=True))
    for name, v, lo in (("transient_periods", transient_periods, 0),
                        ("record_periods", record_periods, 2),
                        ("samples_per_period", samples_per_period, 8),
                        ("impacts_per_period", impacts_per_period, 1)):
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < lo:
            raise ParameterError(name, v, f"an integer ≥ {lo}")
    system = disk.at(sg)
    period = 2.0 * math.pi / (disk.order * sg)
    cap = impacts_per_period * max(len(disk.stops), 1)
    rows = np.arange(n) * s + int(disk.attrs["blade_coordinate"])
    state = np.zeros(2 * disk.ndof)
    t0 = 0.0
    if transient_periods:
        w = simulate(system, None, state, t_end=period * transient_periods,
                     max_impacts=cap * transient_periods + 10_000)
        state, t0 = w.final_state, w.t_final
    r = simulate(system, None, state, t0=t0, t_end=t0 + period * record_periods,
                 max_impacts=cap * record_periods + 10_000)
    ts = np.linspace(r.t0, r.t_final, max(2, math.ceil((r.t_final - r.t0) / period
                                                       * samples_per_period) + 1))
    stops = np.array(disk.constrained, dtype=int)
    states = r.trajectory(ts)
    xs, ys = np.abs(states[:, rows]), np.abs(states[:, stops])
    if r.n_impacts:  # the positions at the impacts: the exact extremes of a rattling absorber
        ts = np.concatenate([ts, r.impact_time])
        xs = np.concatenate([xs, np.abs(r.impact_position[:, rows])])
        ys = np.concatenate([ys, np.abs(r.impact_position[:, stops])])
    mid = r.t0 + 0.5 * period * record_periods
    first = float(np.max(xs[ts <= mid])) if np.any(ts <= mid) else 0.0
    second = float(np.max(xs[ts >= mid])) if np.any(ts >= mid) else 0.0
    peaks = np.max(xs, axis=0)
    top = max(float(peaks.max()), 1e-300)
    hits = np.zeros(n, dtype=int)
    if r.n_impacts:
        sector = np.asarray([disk.stops[i].coordinate // s for i in r.impact_constraint])
        hits = np.bincount(sector, minlength=n)
    return {"peaks": peaks, "absorber_peaks": np.max(ys, axis=0, initial=0.0), "first": first,
            "second": second, "impacts": hits, "status": r.status.name,
            "peak_change": abs(second - first) / top,
            "transient_impacts": int(w.n_impacts) if transient_periods else 0}


def dwell_periods(disk: Structure) -> float:
    """The transient a settled record needs: 4/(2πζ) forcing periods of the least damped mode.

    As the dwell test of ``peak_response`` (docs, "Which number is the design answer").

    Parameters
    ----------
    disk : Structure
        Any structure with modal damping.

    Returns
    -------
    float
        Periods; inf for a structure with an undamped mode or a damping matrix.
    """
    ratios = tuple(disk.modal_damping or ())
    if not ratios or min(ratios) <= 0.0:
        return math.inf
    return 4.0 / (2.0 * math.pi * min(ratios))


@functools.lru_cache(maxsize=16)
def _tuned_impacting(tuned: Structure, sigma: float, transient: int, record: int,
                     impacts: int) -> dict[str, Any]:
    return impacting_peaks(tuned, sigma, transient_periods=transient, record_periods=record,
                           impacts_per_period=impacts)


def impacting_sample(disk: Structure, sigma: float, *, transient_periods: int = 800,
                     record_periods: int = 200, impacts_per_period: int = 100,
                     tuned: Structure | None = None) -> dict[str, float]:
    """Amplification factor of one mistuned disk with impacts at one speed (simulated).

    The largest settled |x_j| (:func:`impacting_peaks`) over the tuned disk's, simulated the
    same way (cached per process). The disk must be damped for the record to settle
    (docs, "Which number is the design answer"): ``settled`` says whether both records'
    halves agree within :data:`SETTLED_TOLERANCE`, neither was cut short and the transient
    lasted at least 4/(2πζ) periods of the least damped mode (never for an undamped disk).

    Parameters
    ----------
    disk : Structure
        A (mistuned) disk.
    sigma : float
        σ > 0.
    transient_periods, record_periods, impacts_per_period : int
        As :func:`impacting_peaks`.
    tuned : Structure, optional
        The tuned disk (default :func:`tuned_disk` of ``disk``).

    Returns
    -------
    dict
        ``amplification``, ``blade``, ``participation``, ``localised_blades`` (of the
        per-blade peaks), ``tuned_peak`` (ψ₀), ``impacts`` (in the record, all absorbers),
        ``impacting_blades`` (absorbers that impacted in the record), ``peak_change``
        (the larger of the sample's and the tuned disk's) and ``settled`` (0/1).
    """
    tuned = tuned_disk(disk) if tuned is None else tuned
    sg = float(check_sigma(sigma, positive=True))
    ref = _tuned_impacting(tuned, sg, int(transient_periods), int(record_periods),
                           int(impacts_per_period))
    got = impacting_peaks(disk, sg, transient_periods=transient_periods,
                          record_periods=record_periods,
                          impacts_per_period=impacts_per_period)
    peaks = got["peaks"]
    j = int(np.argmax(peaks))
    part, count = cy.localisation(peaks)
    change = max(got["peak_change"], ref["peak_change"])
    ok = (got["status"] == "T_END" and ref["status"] == "T_END"
          and transient_periods >= dwell_periods(disk))
    tuned_peak = float(ref["peaks"].max())
    return {"amplification": float(peaks[j] / tuned_peak), "blade": j,
            "participation": float(part), "localised_blades": int(count),
            "tuned_peak": tuned_peak, "impacts": int(got["impacts"].sum()),
            "impacting_blades": int(np.count_nonzero(got["impacts"])),
            "peak_change": float(change),
            "settled": int(ok and change <= SETTLED_TOLERANCE)}


# -- summary -----------------------------------------------------------------------------
def mistuning_summary(ds: xr.Dataset, percentiles: Any = PERCENTILES) -> xr.Dataset:
    """Percentiles, mean and standard error of the amplification factors over ``sample``.

    Parameters
    ----------
    ds : xarray.Dataset
        A ``disk_mistuning`` study (:func:`~tunedimpact.studies.study.open_study`) or any
        Dataset with ``amplification_<model>`` variables on a ``sample`` dimension (failed
        points, ``status`` ≠ 0, are left out).
    percentiles : sequence of float
        In [0, 100] (default 50, 95, 99).

    Returns
    -------
    xarray.Dataset
        Per model: ``<model>_percentile`` (``percentile``, other grid dims), ``<model>_max``,
        ``<model>_mean``, ``<model>_stderr`` (standard deviation / √samples) and
        ``<model>_samples``; for the impacting model also ``impacting_settled`` (the share
        of settled samples).
    """
    if not isinstance(ds, xr.Dataset) or "sample" not in ds.dims:
        raise ParameterError("ds", type(ds).__name__, "a Dataset with a sample dimension")
    q = np.atleast_1d(np.asarray(percentiles, dtype=float))
    if q.ndim != 1 or q.size == 0 or not np.all((q >= 0) & (q <= 100)):
        raise ParameterError("percentiles", percentiles, "values in [0, 100]")
    ok = ds["status"] == 0 if "status" in ds else xr.ones_like(ds[next(iter(ds.data_vars))],
                                                             dtype=bool)
    out = {}
    for m in MODELS:
        name = f"amplification_{m}"
        if name not in ds:
            continue
        a = ds[name].where(ok)
        cnt = a.count("sample")
        out[f"{m}_percentile"] = a.quantile(q / 100.0, dim="sample").rename(
            quantile="percentile").assign_coords(percentile=q)
        out[f"{m}_max"] = a.max("sample")
        out[f"{m}_mean"] = a.mean("sample")
        out[f"{m}_stderr"] = a.std("sample", ddof=1) / np.sqrt(cnt)
        out[f"{m}_samples"] = cnt
        if m == "impacting" and "settled_impacting" in ds:
            out["impacting_settled"] = ds["settled_impacting"].where(ok).mean("sample")
    if not out:
        raise ParameterError("ds", list(ds.data_vars)[:6], "amplification_locked, "
                             "amplification_free or amplification_impacting variables")
    res = xr.Dataset(out)
    res["percentile"].attrs.update({"long_name": "percentile", "units": "%"})
    return res.assign_attrs(title="amplification factor over the mistuning samples")


# -- worst case --------------------------------------------------------------------------
def _pattern_matrices(params: Parameters, tuned: Structure, idx: np.ndarray, locked: bool,
                      zeta: float | None):
    """The tuned disk's matrices on ``idx`` (modal ratios, no damping matrix yet) and
    ∂K₀/∂δ_j: sector j's own K₀ (bladed_disk makes it (1 + δ_j)K₀,s), one block per blade."""
    from ..structures import paper_blade

    x = cy._disk_matrices(tuned, idx, locked, zeta, None, None)
    n, s = cy._disk(tuned)
    k0s = paper_blade(params).stiffness0
    blocks = np.zeros((n, tuned.ndof, tuned.ndof))
    for j in range(n):
        blocks[j, j * s:(j + 1) * s, j * s:(j + 1) * s] = k0s
    return x, blocks[:, idx][:, :, idx]


def worst_case(params: Any, n_blades: int, coupling: float, level: float, sigma: Any, *,
               locked: bool = True, zeta: float | None = None, damping: str = "every_speed",
               damping_sigma: float | None = None, starts: int = 6, seed: int = 0,
               initial: Any = None, maxiter: int = 200) -> xr.Dataset:
    """The blade-stiffness mistuning pattern within a bound that maximises the amplification.

    Maximises A(δ) = max_{j,σ}|x_j(δ)| / max_{j,σ}|x_tuned| over the stiffness deviations
    δ_j with |δ_j| ≤ level (K₀,j = (1 + δ_j)K₀), by L-BFGS-B (scipy.optimize) from the
    ``initial`` patterns (clipped to the bound) and ``starts`` random ones, with central
    finite-difference gradients (2N + 1 responses, each one fast-form disk solve,
    :func:`~tunedimpact.analysis.cyclic.disk_response`). The factor is read on the grid
    ``sigma``.

    Parameters
    ----------
    params : Parameters
        The paper's sector.
    n_blades : int
        N in [2, 512].
    coupling : float
        κ ≥ 0.
    level : float
        The bound on ‖δ‖∞, in (0, 0.5].
    sigma : array_like
        σ > 0, one-dimensional.
    locked : bool
        Absorbers held (Whitehead's one-coordinate-per-blade model) or free (linear).
    zeta : float, optional
        Locked modal damping ratio (default ζ₁).
    damping : {"tuned_peak", "every_speed", "fixed"}
        As :func:`linear_sample` (default every speed: exact and fast for the locked disk;
        held at σ_d, each pattern gets the modal damping of its own disk at σ_d).
    damping_sigma : float, optional
        σ_d for ``"fixed"``.
    starts : int
        Random starts (uniform in the bound, from ``seed``), ≥ 0.
    seed : int
        Seed of the random starts, ≥ 0.
    initial : array_like, optional
        Starting patterns, shape (k, N) (e.g. the worst Monte Carlo samples).
    maxiter : int
        L-BFGS-B iterations per start, ≥ 1.

    Returns
    -------
    xarray.Dataset
        ``pattern`` (``blade_index``) of the best start, ``amplification``, ``blade``,
        ``sigma_peak``, ``participation``, ``localised_blades``; ``start_amplification`` and
        ``start_initial`` (``start``: the factor reached and the one it started from); attrs
        ``level``, ``whitehead_bound``, ``tuned_peak``.
    """
    from scipy.optimize import minimize

    if not isinstance(params, Parameters):
        raise ParameterError("params", type(params).__name__, "Parameters (the paper's sector)",
                             problem="has the wrong type")
    lv = check_range("level", level, 0.0, 0.5, lo_open=True)
    for name, v, lo in (("starts", starts, 0), ("seed", seed, 0), ("maxiter", maxiter, 1)):
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < lo:
            raise ParameterError(name, v, f"an integer ≥ {lo}")
    tuned = bladed_disk(params, n_blades, coupling)
    n, _s = cy._disk(tuned)
    if n < 2:
        raise ParameterError("n_blades", n_blades, "≥ 2 (one blade cannot be mistuned "
                             "against others)")
    sig = np.atleast_1d(check_sigma(sigma, positive=True))
    if sig.ndim != 1:
        raise ParameterError("sigma", sigma, "a one-dimensional grid of speeds")
    d_sig = damping_speed(tuned, sig, locked=locked, zeta=zeta, damping=damping,
                          damping_sigma=damping_sigma)
    idx = np.array(tuned.free if locked else range(tuned.ndof))
    base, blocks = _pattern_matrices(params, tuned, idx, locked, zeta)
    rows = np.arange(idx.size) if locked else np.arange(n) * _s + int(
        tuned.attrs["blade_coordinate"])
    ref = float(np.max(np.abs(cy.disk_response(tuned, sig, locked=locked, zeta=zeta,
                                                damping_sigma=d_sig)[0][:, rows])))

    def response(delta: np.ndarray) -> np.ndarray:
        k0 = base.k0 + np.tensordot(delta, blocks, axes=1)
        x = base._replace(k0=k0)
        if d_sig is not None and base.c is None:
            # Held damping is the modal damping of *this* mistuned disk at σ_d (as
            # disk_response gives it), not the tuned disk's.
            c = np.zeros_like(base.m)
            if np.any(base.ratios):
                w, phi = mass_normalised_modes(base.m, k0 + d_sig**2 * base.k1)
                c = modal_damping_matrix(base.m, w, phi, base.ratios)
            x = x._replace(c=c, ratios=None)
        z = cy._modal_response(x, sig) if x.c is None else cy._pole_residue_response(x, sig)
        if z is None:  # no fast form: the stacked solve of this one disk
            z = _direct(x, sig)
        return np.abs(z[:, rows])

    def objective(delta: np.ndarray) -> float:
        return float(np.max(response(delta))) / ref

    h = 1e-7

    def fun(delta: np.ndarray) -> tuple[float, np.ndarray]:
        f0 = objective(delta)
        g = np.empty(n)
        for j in range(n):
            e = np.zeros(n)
            e[j] = h
            g[j] = (objective(delta + e) - objective(delta - e)) / (2.0 * h)
        return -f0, -g

    rng = np.random.default_rng(int(seed))
    x0s = []
    if initial is not None:
        init = np.atleast_2d(np.asarray(initial, dtype=float))
        if init.ndim != 2 or init.shape[1] != n or not np.all(np.isfinite(init)):
            raise ParameterError("initial", f"<array of shape {init.shape}>",
                                 f"finite patterns of shape (k, {n})")
        x0s.extend(np.clip(init, -lv, lv))
    x0s.extend(rng.uniform(-lv, lv, (int(starts), n)))
    if not x0s:
        raise ParameterError("starts", starts, "≥ 1 when no initial pattern is given")
    results = []
    for x0 in x0s:
        res = minimize(fun, x0, jac=True, method="L-BFGS-B", bounds=[(-lv, lv)] * n,
                       options={"maxiter": int(maxiter)})
        best = res.x if -res.fun >= objective(x0) else x0
        results.append((objective(best), objective(x0), best))
    i = int(np.argmax([r[0] for r in results]))
    pattern = results[i][2]
    x = response(pattern)
    k, j = np.unravel_index(int(np.argmax(x)), x.shape)
    part, count = cy.localisation(x[k])
    bd = ("blade_index",)
    st = ("start",)
    return xr.Dataset(
        {"pattern": cf_variable(pattern, bd, "worst stiffness deviation δ_j"),
         "amplification": cf_variable(float(x[k, j] / ref), (), "amplification factor"),
         "blade": cf_variable(int(j), (), "blade of the largest response"),
         "sigma_peak": cf_variable(float(sig[k]), (), "speed of the largest response"),
         "participation": cf_variable(float(part), (), "blades carrying the peak response"),
         "localised_blades": cf_variable(int(count), (),
                                         "fewest blades holding 90 % of the peak energy"),
         "start_amplification": cf_variable(np.array([r[0] for r in results]), st,
                                            "amplification factor reached from the start"),
         "start_initial": cf_variable(np.array([r[1] for r in results]), st,
                                      "amplification factor of the start")},
        coords={"blade_index": cf_variable(np.arange(n), bd, "blade j"),
                "start": cf_variable(np.arange(len(results)), st, "optimiser start")},
        attrs={"level": lv, "n_blades": n, "coupling": float(coupling),
               "locked": int(locked), "tuned_peak": ref,
               "whitehead_bound": cy.whitehead_bound(n),
               "damping_sigma": math.nan if d_sig is None else d_sig,
               "title": f"worst blade-stiffness mistuning within ±{lv:g}, N = {n}"},
    )


def _direct(x, sig: np.ndarray) -> np.ndarray:
    """The stacked solve of one disk's matrices (modal damping recomputed at each σ)."""
    k = x.k0 + (sig * sig)[:, None, None] * x.k1
    w = x.order * sig
    dyn = (k - (w * w)[:, None, None] * x.m).astype(complex)
    if x.c is not None:
        dyn += 1j * w[:, None, None] * x.c
    elif np.any(x.ratios):
        om, phi = cy._batched_modes(x.m[None], k[None])
        mphi = x.m @ phi[0]
        dyn += 1j * w[:, None, None] * ((mphi * (2.0 * x.ratios * om[0])[..., None, :])
                                        @ np.swapaxes(mphi, -1, -2))
    return np.linalg.solve(dyn, np.broadcast_to(x.f, dyn.shape[:-1])[..., None])[..., 0]
