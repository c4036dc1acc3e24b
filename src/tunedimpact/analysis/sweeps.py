"""Sweeps through resonance: peak response versus force (Fig. 11) and bifurcation diagrams.

Peak response (paper Section 5.2, Fig. 11)
------------------------------------------
For each force level f the rotor speed σ is swept over a grid through resonance and the peak
blade amplitude x_max(f) = max over σ of the blade's steady response is recorded.
:func:`peak_response` gives it in two ways.

``method="orbits"`` (analysis, fast). At each σ of the grid the *candidate steady responses*
are the non-impacting linear response, which counts where it stays inside the rattle space
(f|Y(σ)| ≤ 1, i.e. f ≤ f_cr(σ)), with amplitude f|X(σ)|, and the symmetric period-one
impacting orbits of :mod:`tunedimpact.analysis.orbits` (both roots), with their peak max|x| over the
cycle. Two readings differ only in which orbits count:

``x_max_periodic`` — the paper's reading
    orbits that arrive at the stop from inside (ẏ⁻ < 0) and are linearly stable (all Floquet
    multipliers inside the unit circle), *whether or not they penetrate the stops* (Eq. 16):
    Section 5.2 argues the chaotic motion near resonance stays near this "underlying periodic
    response, which is penetrating, and thus non-physical".
``x_max_physical`` — stable and physical
    orbits that are stable *and* non-penetrating (physical), i.e. real attractors.

The envelope at σ is the largest candidate (all coexisting responses count, since a sweep up
or down can end on any of them through hysteresis); x_max is the largest envelope value over
the σ grid, with ``sigma_*`` the speed where it is reached. Where no candidate exists at some
σ (e.g. the chaotic window, for the physical reading) that σ contributes nothing. All σ-only
work (modes, e^{AΔ}, the matching matrix and its null space) is done once per σ and shared
by every force level, which is what makes large force × σ grids cheap.

``method="simulation"`` (the model's actual motion, slow). For each f two event-driven simulations sweep
σ up and down the grid, carrying the state from one σ to the next (the forcing phase nστ is
kept continuous), so hysteresis, chaos and chatter show. At each σ the first
``transient_periods`` forcing periods are discarded and the peak |x| of the next
``record_periods`` is recorded (sampled ``samples_per_period`` times per period plus the
exact impact states; the sampling error of a peak is below (π/samples)²/2, 0.12 % at 64).
``x_max_simulated`` is the larger of the up- and down-sweep maxima. This is the exact motion
of the model, but in the undamped model it is not a converged number near the locked-blade
resonance: there the absorber spends most of the time stuck at a stop, the blade behaves
like the locked one (whose undamped resonance is unbounded) and the peak grows with the time
spent near that speed. Give the system modal damping (``Parameters.damping``) for a peak
that converges; the docs' theory page has the measurements.

Both methods also give ``x_max_locked``: the peak of the blade with the absorber locked
(Section 3.1) with damping ratio ``locked_damping`` (default :data:`LOCKED_DAMPING` = 0.1 %,
the upper end of the paper's "0.1 % or less"), f/(2ζK₁₁) at its resonance when that lies in
the σ range. Undamped, the locked peak is infinite, so a reference damping is needed to say
what the absorber buys.

The recommended reading
-----------------------
Both methods also say which number is the design answer (``x_max_recommended``,
``reading_status``, ``recommended_reason``): the simulated peak, with the design's damping,
when it is converged in dwell time (the peaks over the two halves of every record agree to
:data:`PEAK_TOLERANCE` and the transient outlasts the decay of the blade mode's free motion,
4/(2πζ₁) periods: never undamped), no record was cut short by the impact cap, and the σ grid
resolves the peak (even and odd points agree to :data:`PEAK_GRID_TOLERANCE` and the step at
the peak resolves a resonance ζ₁σ wide); otherwise nothing is recommended and the reason
says what to do. The orbit method never recommends a number. :func:`peak_grid`
builds a grid refined at the resonances.

Any symmetric structure
-----------------------
:func:`peak_response` also takes any :class:`~tunedimpact.structures.Structure` with one
constrained coordinate j between symmetric stops ±b (the 1-DOF impact oscillator with
two-sided stops, a multi-mode blade …). It reads the peak of one coordinate k (the first
one without stops, else j): the orbit candidates are the symmetric orbits of
:mod:`tunedimpact.analysis.structural_orbits` with their peak |z_k|, the linear response
counts where a|Z_j| ≤ b with amplitude a|Z_k|, the locked reference holds z_j at 0 (every
mode of the rest given ``locked_damping``), and the simulated sweeps fly ``structure.at(σ)``.
The dwell rule uses the smallest modal damping ratio. The paper's blade read at x keeps the
closed-form route above (the same numbers as before structures; the structure route agrees
with it to 3e-14 on the Fig. 11 grid).

The simulated sweeps also take a structure with stops on several coordinates (the blade with
several absorbers of :func:`~tunedimpact.structures.multi_absorber_blade`: one engine
constraint per absorber): each sweep starts on the linear steady state if every constrained
coordinate fits inside its stops, else at rest, and the locked reference holds all of them
at 0. The orbit method, whose candidates are the symmetric orbits of one constrained
coordinate, refuses such a structure.

Bifurcation diagrams
--------------------
:func:`bifurcation_diagram` sweeps σ up and/or down (state carried), discards
``transient_impacts`` impacts at each σ and records the Poincaré points (the impacts at
y = +1, Fig. 10) among the next ``record_impacts`` impacts, with flags for chatter and sticking
and the largest Lyapunov exponent of the impact map (see :func:`lyapunov_exponent`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import xarray as xr

from .._labels import cf_attrs, cf_variable
from ..structures.parameters import ParameterError, Parameters, check_range, check_sigma

__all__ = [
    "LOCKED_DAMPING",
    "PEAK_METHODS",
    "PEAK_GRID_TOLERANCE",
    "PEAK_TOLERANCE",
    "READING_STATUS",
    "bifurcation_diagram",
    "lyapunov_exponent",
    "peak_grid",
    "peak_response",
]

#: Reference damping ratio of the absorber-locked blade (0.1 %, the paper's Section 2 bound).
LOCKED_DAMPING = 1e-3
PEAK_METHODS = ("orbits", "simulation")
#: Dwell-convergence tolerance of the simulated peak: the largest relative difference between
#: the peaks over the first and the second half of the records (docs/theory.md, "Which number
#: is the design answer").
PEAK_TOLERANCE = 0.02
#: Grid-convergence tolerance: the largest relative difference between the peaks over the
#: even- and the odd-numbered σ points of the grid.
PEAK_GRID_TOLERANCE = 0.05
#: ``reading_status`` codes of :func:`peak_response` and their meanings.
(READING_CONVERGED, READING_NOT_CONVERGED, READING_CUT_SHORT, READING_NO_SIMULATION,
 READING_GRID_COARSE) = 0, 1, 2, 3, 4
READING_STATUS = {READING_CONVERGED: "converged", READING_NOT_CONVERGED: "not_converged",
                  READING_CUT_SHORT: "record_cut_short", READING_NO_SIMULATION: "no_simulation",
                  READING_GRID_COARSE: "grid_too_coarse"}
DIRECTIONS = ("up", "down", "both")

# σ points per orbit task: large enough that the per-task cost of a distributed executor is
# small against the task (Dask's scheduler and client spend ≈ 8 ms of CPU per task here,
# taken from the same cores the workers run on: 500 σ gives 44 tasks for the Fig. 11 set
# and a 2-worker time of 3.9–4.0 s against 4.1–4.3 s with 250 σ; serially the two are
# equal), small enough that a Fig. 11 curve (≥ 2000 σ) still splits into several tasks.
_ORBIT_CHUNK = 500


# ---------------------------------------------------------------------------------------
# validation
# ---------------------------------------------------------------------------------------
def _check_forces(forces: Any) -> np.ndarray:
    try:
        fs = np.atleast_1d(np.asarray(forces, dtype=float))
    except (TypeError, ValueError):
        raise ParameterError("forces", forces, "real numbers >= 0") from None
    if fs.ndim != 1 or fs.size == 0:
        raise ParameterError("forces", forces, "a non-empty one-dimensional list of f >= 0")
    for f in fs:
        check_range("forces", f, 0.0)
    return fs


def _check_grid(sigma: Any) -> np.ndarray:
    sig = np.atleast_1d(check_sigma(sigma, positive=True)).astype(float)
    if sig.ndim != 1:
        raise ParameterError("sigma", sigma, "a one-dimensional grid of speeds")
    if sig.size > 1 and not np.all(np.diff(sig) > 0):
        raise ParameterError("sigma", "not increasing", "a strictly increasing grid of speeds")
    return sig


def _check_int(name: str, value: Any, lo: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < lo:
        raise ParameterError(name, value, f"an integer >= {lo}")
    return int(value)


def _check_impacting(p: Any) -> Parameters:
    if not isinstance(p, Parameters):
        raise ParameterError("params", type(p).__name__, "a Parameters")
    return p.require_impacting()


# ---------------------------------------------------------------------------------------
# absorber-locked reference
# ---------------------------------------------------------------------------------------
def _locked_peak(p: Parameters, sig: np.ndarray, zeta: float) -> tuple[float, float]:
    """Max over [σ₀, σ₁] of |X_ref|/f (Section 3.1 with damping ζ) and where it is reached."""
    from scipy.optimize import minimize_scalar

    from .linear import locked_response

    unit = p.replace(force=1.0)
    amp = np.abs(locked_response(unit, sig, zeta=zeta))
    k = int(np.argmax(amp))
    if zeta == 0.0 and not np.isfinite(amp[k]):
        return math.inf, float(sig[k])
    # The damped resonance peak is ~ζσ wide: refine between the neighbouring grid points.
    lo, hi = sig[max(k - 1, 0)], sig[min(k + 1, sig.size - 1)]
    if hi > lo:
        res = minimize_scalar(lambda s: -abs(complex(locked_response(unit, s, zeta=zeta))),
                              bounds=(lo, hi), method="bounded",
                              options={"xatol": 1e-12 * max(1.0, hi)})
        if -res.fun > amp[k]:
            return float(-res.fun), float(res.x)
    return float(amp[k]), float(sig[k])


def _structure_locked_peak(st: Any, k: int, sig: np.ndarray, zeta: float
                           ) -> tuple[float, float]:
    """:func:`_locked_peak` for any structure: max over the σ grid of |Z_k|/a with the
    constrained coordinate held at 0 (every mode of the locked part given ratio ζ); NaN
    when coordinate k is the constrained one (held, it does not move)."""
    from scipy.optimize import minimize_scalar

    from .structural_linear import locked_response

    free = list(st.free)
    if k not in free:
        return math.nan, math.nan
    i = free.index(k)

    def amp_at(x):
        return np.abs(locked_response(st, x, zeta=zeta, amplitude=1.0)[..., i])

    amp = amp_at(sig)
    m = int(np.argmax(amp))
    if zeta == 0.0 and not np.isfinite(amp[m]):
        return math.inf, float(sig[m])
    lo, hi = sig[max(m - 1, 0)], sig[min(m + 1, sig.size - 1)]
    if hi > lo:
        res = minimize_scalar(lambda x: -float(amp_at(x)), bounds=(lo, hi), method="bounded",
                              options={"xatol": 1e-12 * max(1.0, hi)})
        if -res.fun > amp[m]:
            return float(-res.fun), float(res.x)
    return float(amp[m]), float(sig[m])


# ---------------------------------------------------------------------------------------
# orbit-based peak response
# ---------------------------------------------------------------------------------------
def _orbit_task(p: Parameters, sig: np.ndarray, forces: np.ndarray, period: int) -> dict:
    """One σ chunk of one case: per-force maxima of both readings and of the linear response.

    Runs on a worker; everything that depends on σ only is computed once for all forces.
    """
    from .linear import complex_amplitudes
    from .orbits import symmetric_orbit_arrays

    out = symmetric_orbit_arrays(p, sig, forces, period, stability=True)
    xc, yc = complex_amplitudes(p, sig, force=1.0)
    fy = np.abs(yc)[:, None] * forces[None, :]
    return _envelopes(sig, forces, out["peak_x"], out, fy,
                      np.abs(xc)[:, None] * forces[None, :])


def _structure_orbit_task(st: Any, k: int, sig: np.ndarray, forces: np.ndarray,
                          period: int) -> dict:
    """:func:`_orbit_task` for any symmetric structure, reading coordinate ``k``.

    The linear response counts where the constrained coordinate stays inside its stops,
    a|Z_j| ≤ b; its amplitude is a|Z_k|.
    """
    from .orbits import symmetric_orbit_arrays
    from .structural_linear import complex_amplitudes

    stop = st.stops[0]
    out = symmetric_orbit_arrays(st, sig, forces, period, stability=True)
    z = np.abs(complex_amplitudes(st, sig, amplitude=1.0))  # (K, N)
    fy = z[:, stop.coordinate][:, None] * forces[None, :] / stop.upper
    return _envelopes(sig, forces, out["peak"][..., k], out, fy,
                      z[:, k][:, None] * forces[None, :])


def _envelopes(sig: np.ndarray, forces: np.ndarray, pk: np.ndarray, out: dict,
               fy: np.ndarray, amp: np.ndarray) -> dict:
    """Per-force maxima over a σ chunk of the two orbit readings and the linear response.

    ``pk`` (K, F, 2): the read coordinate's orbit peaks; ``fy`` (K, F): the linear
    response's reach of the stops (≤ 1: it fits); ``amp`` (K, F): its amplitude.
    """
    base = out["sign_ok"] & out["stable"]
    periodic = np.where(base, pk, -np.inf).max(axis=-1)
    physical = np.where(base & out["physical"], pk, -np.inf).max(axis=-1)
    linear = np.where(fy <= 1.0, amp, -np.inf)
    res = {}
    for key, env in (("periodic", np.maximum(periodic, linear)),
                     ("physical", np.maximum(physical, linear)),
                     ("linear", linear)):
        k = np.argmax(env, axis=0)
        res[key] = env[k, np.arange(forces.size)]
        res[f"sigma_{key}"] = sig[k]
    # Fraction of the σ chunk where impacts are unavoidable (f > f_cr), per force.
    res["n_required"] = (fy > 1.0).sum(axis=0)
    return res


def _reduce_orbit_tasks(parts: list[dict], nf: int) -> dict:
    """Combine chunk results in chunk order (ties go to the lowest σ, as in one pass)."""
    out = {}
    for key in ("periodic", "physical", "linear"):
        vals = np.stack([pt[key] for pt in parts])  # (chunks, F)
        sg = np.stack([pt[f"sigma_{key}"] for pt in parts])
        k = np.argmax(vals, axis=0)
        best = vals[k, np.arange(nf)]
        out[key] = np.where(np.isfinite(best), best, np.nan)
        out[f"sigma_{key}"] = np.where(np.isfinite(best), sg[k, np.arange(nf)], np.nan)
    out["n_required"] = np.sum([pt["n_required"] for pt in parts], axis=0)
    return out


# ---------------------------------------------------------------------------------------
# simulated sweeps
# ---------------------------------------------------------------------------------------
def _order_of(p: Any) -> float:
    """Engine order n of the paper's parameters or of a structure's forcing."""
    return p.order if isinstance(p, Parameters) else p.forcing.order


def _initial_state(p: Any, sigma: float) -> np.ndarray:
    """Start of a sweep at τ = 0: on the linear steady state if it fits in the rattle space,
    else at rest in the middle (the impacts then drive it to an attractor)."""
    from .linear import complex_amplitudes

    if not isinstance(p, Parameters):  # a structure: z = Re(Z e^{iωτ}) inside all its stops
        from .structural_linear import complex_amplitudes as structure_amplitudes

        z = np.asarray(structure_amplitudes(p, sigma)).reshape(-1)
        if all(abs(z[stop.coordinate]) < stop.gap for stop in p.stops):
            return np.concatenate([z.real, -p.forcing.order * sigma * z.imag])
        return np.zeros(2 * p.ndof)

    xc, yc = complex_amplitudes(p, sigma)
    xc, yc = complex(np.asarray(xc).reshape(())), complex(np.asarray(yc).reshape(()))
    if abs(yc) < 1.0:
        w = p.order * sigma
        # x = Re(X e^{iωτ}) at τ = 0 and its derivative.
        return np.array([xc.real, yc.real, -w * xc.imag, -w * yc.imag])
    return np.zeros(4)


def _settle(p, sigma, state, t0, transient, record, *, by_impacts, samples, stick_velocity,
            split=False, impacts_per_period=100, read=0):
    """Discard a transient and record a window at one σ; returns the record and the peak.

    ``p``: the paper's Parameters or a structure; the peak is of |z_read| (the paper: x).
    With ``split`` the peak is the triple (whole record, its first half, its second half):
    the dwell-convergence test of :func:`peak_response` compares the two halves.
    """
    from ..engine.simulate import simulate

    if isinstance(p, Parameters):
        def simulate_from(start, **kw):
            return simulate(p, sigma, start, **kw)
    else:
        system = p.at(sigma)  # one system for both windows (the engine caches its model)

        def simulate_from(start, **kw):
            return simulate(system, None, start, **kw)
    period = 2.0 * math.pi / (_order_of(p) * sigma)
    if by_impacts:
        # Windows counted in impacts, bounded in time so a non-impacting motion ends too.
        w = simulate_from(state, t0=t0, t_end=t0 + period * (2.0 * transient + 200.0),
                     max_impacts=transient, stick_velocity=stick_velocity)
        r = simulate_from(w.final_state, t0=w.t_final,
                     t_end=w.t_final + period * (2.0 * record + 200.0), max_impacts=record,
                     stick_velocity=stick_velocity)
    else:
        # Windows counted in forcing periods; the impact cap only guards runaway chatter.
        w = simulate_from(state, t0=t0, t_end=t0 + period * transient,
                     max_impacts=impacts_per_period * transient + 10_000,
                     stick_velocity=stick_velocity)
        r = simulate_from(w.final_state, t0=w.t_final,
                     t_end=w.t_final + period * record,
                     max_impacts=impacts_per_period * record + 10_000,
                     stick_velocity=stick_velocity)
    if r.t_final > r.t0:
        n = max(2, math.ceil((r.t_final - r.t0) / period * samples) + 1)
        ts = np.linspace(r.t0, r.t_final, n)
        xs = np.abs(r.trajectory(ts)[:, read])
    else:
        # A record that ended at its start (a run STAGNATED at once; its t_final can even
        # round to just below t0): only the state itself is known.
        ts = np.array([r.t0])
        xs = np.array([abs(float(r.final_state[read]))])
    if r.n_impacts:
        ts = np.concatenate([ts, r.impact_time])
        xs = np.concatenate([xs, np.abs(r.impact_position[:, read])])
    peak = float(np.max(xs))
    if not split:
        return w, r, peak
    # Halves of the record as planned (t0 + record/2), so a record cut short by the
    # impact cap shows as an empty or short second half rather than a shifted midpoint.
    mid = r.t0 + 0.5 * (period * record if not by_impacts else r.t_final - r.t0)
    first = xs[ts <= mid]
    second = xs[ts >= mid]
    return w, r, (peak, float(first.max()) if first.size else 0.0,
                  float(second.max()) if second.size else 0.0)


def _carry(p: Any, sigma_old: float, sigma_new: float, t: float) -> float:
    """Start time at the new speed that keeps the forcing phase nστ continuous."""
    n = _order_of(p)
    phase = math.fmod(n * sigma_old * t, 2.0 * math.pi)
    return phase / (n * sigma_new)


def _sim_sweep_task(p: Any, sig: np.ndarray, transient: int, record: int,
                    samples: int, stick_velocity: float, impacts_per_period: int = 100,
                    read: int = 0) -> dict:
    """One simulated sweep over ``sig`` in the given order (a worker task); ``p`` the
    paper's Parameters or a structure, the peak of coordinate ``read``."""
    state = _initial_state(p, float(sig[0]))
    t = 0.0
    peaks = np.empty(sig.size)
    first = np.empty(sig.size)
    second = np.empty(sig.size)
    impacts = np.zeros(sig.size, dtype=np.int64)
    sticks = np.zeros(sig.size, dtype=np.int8)
    ok = np.zeros(sig.size, dtype=np.int8)
    cut = np.zeros(sig.size, dtype=bool)
    for i, s in enumerate(sig):
        s = float(s)
        if i:
            t = _carry(p, float(sig[i - 1]), s, t)
        w, r, (peaks[i], first[i], second[i]) = _settle(
            p, s, state, t, transient, record, by_impacts=False, samples=samples,
            stick_velocity=stick_velocity, split=True, impacts_per_period=impacts_per_period,
            read=read)
        impacts[i] = w.n_impacts + r.n_impacts
        sticks[i] = r.sticking_intervals.shape[0] > 0
        # The worse of the two runs' Status codes (0 T_END, 1 MAX_IMPACTS, 2 MAX_STEPS, ...).
        ok[i] = max(int(w.status), int(r.status))
        cut[i] = int(r.status) > 0
        state, t = r.final_state, r.t_final
    return {"peak": peaks, "first": first, "second": second, "impacts": impacts,
            "sticks": sticks, "ok": ok, "cut": cut}


# ---------------------------------------------------------------------------------------
# executor plumbing
# ---------------------------------------------------------------------------------------
def _run_tasks(tasks: list[tuple[Callable, tuple]], executor, progress) -> list:
    """Run ``fn(*args)`` for each task, serially or on ``executor``; results in task order."""
    n = len(tasks)
    if executor is None:
        out = []
        for i, (fn, args) in enumerate(tasks):
            out.append(fn(*args))
            if progress:
                progress(i + 1, n)
        return out
    import concurrent.futures as cf

    futures = {executor.submit(fn, *args): i for i, (fn, args) in enumerate(tasks)}
    out = [None] * n
    for done, fut in enumerate(cf.as_completed(futures), start=1):
        out[futures[fut]] = fut.result()
        if progress:
            progress(done, n)
    return out


def _structure_case_coords(cases: list[Any]) -> dict:
    """Case coordinates of structures: the numeric build attributes all cases share."""
    keys = [k for k, v in cases[0].attrs.items()
            if isinstance(v, int | float) and not isinstance(v, bool)
            and all(isinstance(c.attrs.get(k), int | float) for c in cases)]
    return {k: ("case", np.array([float(c.attrs[k]) for c in cases]), cf_attrs(k))
            for k in keys}


def _peak_cases(raw: list[Any], coordinate: Any, method: str = "orbits"
                ) -> tuple[list[Any], int | None]:
    """The cases of :func:`peak_response` and the read coordinate (None: the paper's x).

    The paper's route (its closed-form orbits, numbers as before structures) takes
    Parameters and paper_blade structures read at x; anything else is a structure read at
    ``coordinate``: with symmetric stops on one coordinate for the orbits, with stops on
    any number of coordinates for the simulated sweeps (:func:`_check_peak_structure`).
    """
    from ..structures import Structure, paper_blade, paper_parameters

    for c in raw:
        if not isinstance(c, Parameters | Structure):
            raise ParameterError("params", type(c).__name__,
                                 "a Parameters or a Structure (or a sequence of them)",
                                 problem="has the wrong type")
    paper_x = coordinate is None or (not isinstance(coordinate, bool)
                                     and coordinate in (0, "x"))
    if paper_x:
        try:
            return [_check_impacting(c if isinstance(c, Parameters) else paper_parameters(c))
                    for c in raw], None
        except ParameterError:
            if all(isinstance(c, Parameters) for c in raw):
                raise
            if any(isinstance(c, Parameters) for c in raw):
                raise ParameterError("params", "<Parameters and other structures>",
                                     "all the paper's blade or all other structures, not a "
                                     "mix") from None
    cases = [paper_blade(c) if isinstance(c, Parameters) else _fresh_attrs(c) for c in raw]
    for c in cases:
        _check_peak_structure(c, method)
        if c.names != cases[0].names or c.units != cases[0].units:
            raise ParameterError("params", c.title or "<untitled>",
                                 f"structures with the same coordinates {cases[0].names}")
    first = cases[0]
    if coordinate is None:
        free = first.free
        return cases, (free[0] if free else first.constrained[0])
    if isinstance(coordinate, str):
        if coordinate not in first.names:
            raise ParameterError("coordinate", coordinate,
                                 f"one of the coordinates {', '.join(first.names)}",
                                 problem="is not known")
        return cases, first.names.index(coordinate)
    if isinstance(coordinate, bool) or not isinstance(coordinate, int | np.integer) or not (
            0 <= coordinate < first.ndof):
        raise ParameterError("coordinate", coordinate,
                             f"a coordinate name or an index in [0, {first.ndof})")
    return cases, int(coordinate)


def _check_peak_structure(structure: Any, method: str) -> None:
    """Refuse a structure the peak response of ``method`` cannot read, naming the field.

    The orbit candidates are the symmetric orbits, which need exactly one constrained
    coordinate between symmetric stops; the simulated sweeps fly any structure with at
    least one stop (several absorbers: one engine constraint per :class:`Stops`).
    """
    from .structural_orbits import check_symmetric

    if method != "simulation":
        if len(structure.stops) > 1:
            raise ParameterError(
                "method", method, "'simulation' for a structure with "
                f"{len(structure.stops)} constrained coordinates (the symmetric orbits of "
                "method 'orbits' need exactly one)")
        check_symmetric(structure)
        return
    if not structure.stops:
        raise ParameterError("stops", "<no constrained coordinate>",
                             "at least one Stops for a simulated peak response")


def _held_names(structure: Any) -> str:
    """The constrained coordinates' names, comma-separated (one name for one stop)."""
    return ", ".join(structure.names[j] for j in structure.constrained)


def _fresh_attrs(structure: Any) -> Any:
    """The structure, without its build attributes where they are known to be stale: a
    structure that says it is the paper's blade but is not (any more, after ``replace``)."""
    from ..structures import paper_parameters

    if structure.attrs.get("structure") != "paper_blade":
        return structure
    try:
        paper_parameters(structure)
    except ParameterError:
        return structure.replace(attrs={})
    return structure


def _case_coords(cases: list[Parameters]) -> dict:
    fields = ("mass_ratio", "restitution", "tuning", "alpha", "delta", "order")
    coords = {f: ("case", np.array([getattr(c, f) for c in cases]),
                  cf_attrs(f"{f} (dimensionless)")) for f in fields}
    coords["zeta1"] = ("case", np.array([c.damping[0] for c in cases]), cf_attrs("modal damping ratio ζ₁"))
    coords["zeta2"] = ("case", np.array([c.damping[1] for c in cases]), cf_attrs("modal damping ratio ζ₂"))
    return coords


# ---------------------------------------------------------------------------------------
# the recommended reading of a peak response
# ---------------------------------------------------------------------------------------
def _pct(v: float) -> str:
    # Three digits, so a change just over the tolerance does not print as equal to it.
    return f"{100.0 * v:.3g} %"


def _reason(status: int, change: float, grid_change: float, p: Parameters, tol: float,
            grid_tol: float, record: int, step: float, sigma_peak: float,
            transient: int = 0) -> str:
    """The sentence saying why a peak is (not) the design answer, and what to do."""
    z1, damp = _damping_info(p)
    damped = z1 > 0.0
    if status == READING_NO_SIMULATION:
        return ("orbit readings only, not checked by a simulation (undamped, near the "
                "locked-blade resonance they were 0.01-2.75x the simulated peak): run "
                "method='simulation' with the design's damping for the design answer")
    if status == READING_CONVERGED:
        return (f"simulated ({damp}), converged: {transient} transient periods at each speed "
                f"(at least {_settling_periods(z1):.0f} needed), the peaks over the two halves "
                f"of each {record}-period record differ by {_pct(abs(change))} (tolerance "
                f"{_pct(tol)}), over the even and odd σ points by {_pct(abs(grid_change))} "
                f"(tolerance {_pct(grid_tol)})")
    if status == READING_CUT_SHORT:
        return (f"not converged ({damp}): a record hit the impact cap (chatter), so it is "
                "incomplete and the peak a lower bound; raise impacts_per_period"
                + ("" if damped else " and give the design its modal damping"))
    if status == READING_GRID_COARSE:
        need = _resolving_step(z1, sigma_peak, grid_tol)
        width = (f", at most {need:.2g} resolves a resonance of half-width ζ₁σ = "
                 f"{z1 * sigma_peak:.2g} to {_pct(grid_tol)}") if z1 else ""
        return (f"not converged on the σ grid ({damp}): the peaks over the even and odd σ "
                f"points differ by {_pct(abs(grid_change))} (tolerance {_pct(grid_tol)}), the "
                f"step at the peak is {step:.2g}{width}; refine the grid near σ = "
                f"{sigma_peak:.5g} (peak_grid; tunedimpact peak --cluster-points)"
                + ("" if damped else "; undamped, the locked-blade resonance has no width to "
                   "resolve: give the design its modal damping"))
    what = "grew" if change > 0 else "fell"
    halves = (f"the peak {what} by {_pct(abs(change))} from the first to the second half of "
              f"each {record}-period record (tolerance {_pct(tol)})")
    if not damped:
        return (f"not converged in dwell time ({damp}; {halves}): with ζ₁ = 0 the blade's free "
                "motion never decays, and near the locked-blade resonance the absorber sticks "
                "and the peak grows or beats with dwell time, so no record length makes it "
                "converge: give the design its modal damping (zeta1 > 0)")
    need = _settling_periods(z1)
    if transient < need:
        return (f"not converged in dwell time ({damp}): {transient} transient periods at each "
                f"speed are fewer than the {need:.0f} in which the blade mode's free motion "
                f"decays to e⁻⁴ (4/(2πζ₁)); lengthen transient_periods to at least {need:.0f}")
    return (f"not converged in dwell time ({damp}): {halves}; lengthen the dwell "
            "(transient_periods and record_periods) or add damping")


def _damping_info(case: Any) -> tuple[float, str]:
    """(ζ that sets the decay of free motion, a text for the reasons) of a case.

    The paper's blade: its ζ₁ (the blade mode's). Any other structure: its smallest modal
    damping ratio (the slowest-decaying mode; for a given matrix C, φᵢᵀCφᵢ/(2ωᵢ) over the
    mass-normalised modes at σ = 1), which is the safe choice when it is not known which
    mode carries the peak.
    """
    if isinstance(case, Parameters):
        z1, z2 = case.damping
        return z1, (f"ζ₁ = {z1:g}, ζ₂ = {z2:g}" if z1 > 0.0 or z2 > 0.0 else "undamped")
    ratios = _modal_ratios(case)
    if not any(ratios):
        return 0.0, "undamped"
    return min(ratios), "ζ = " + ", ".join(f"{z:g}" for z in ratios)


def _modal_ratios(structure: Any) -> tuple[float, ...]:
    """Modal damping ratios of a structure (for a given C: at σ = 1, modes with ω > 0)."""
    if structure.modal_damping is not None:
        return tuple(structure.modal_damping)
    if not structure.is_damped:
        return (0.0,) * structure.ndof
    w, phi = structure.modes(1.0)
    c = structure.damping_at(1.0)
    return tuple(float(phi[:, i] @ c @ phi[:, i] / (2.0 * w[i]))
                 for i in range(w.size) if w[i] > 0.0)


def _settling_periods(zeta):
    """Forcing periods in which free motion of damping ratio ζ decays to e⁻⁴ (1.8 %):
    the amplitude falls by e^(−2πζ) per period of the (near-resonant) response."""
    return 4.0 / (2.0 * np.pi * zeta) if zeta > 0 else np.inf


def _resolving_step(zeta, sigma, grid_tol):
    """Largest σ step that samples a resonance of half-width w = ζσ within ``grid_tol``:
    the peak of |H| ∝ (1 + (Δσ/w)²)^(-1/2) is missed by at most h/2, i.e. by a share
    ≈ (h/2w)²/2, so h ≤ 2w√(2·grid_tol)."""
    return 2.0 * zeta * sigma * np.sqrt(2.0 * grid_tol)


def _recommend(peak, first, second, cut, cases, tol, grid_tol, record, sig,
               shape=None, transient=0, *, read=("x", "psi0")) -> dict:
    """``x_max_recommended``, ``reading_status``, ``peak_change``, ``grid_change`` and
    ``recommended_reason`` on (case, force).

    ``peak``: (case, force, sweep, sigma) simulated peaks; ``first``/``second``: (case,
    force) maxima over the halves of the records; ``cut``: a record of that sweep ended
    early. ``peak=None`` (orbit method): no simulated reading, so nothing is recommended.
    ``read``: (name, unit) of the coordinate whose peak it is (the paper: x in ψ₀).
    """
    fdim = ("case", "force")
    if peak is None:
        status = np.full(shape, READING_NO_SIMULATION, dtype=np.int8)
        change = np.full(shape, np.nan)
        gchange = np.full(shape, np.nan)
        value = np.full(shape, np.nan)
        steps = sigma_peak = np.full(shape, np.nan)
    else:
        best = peak.max(axis=(2, 3))
        # Each of the two interleaved sub-grids is a grid twice as coarse: if their peaks
        # agree, the resonance is resolved by the full grid.
        even = peak[..., ::2].max(axis=(2, 3))
        odd = peak[..., 1::2].max(axis=(2, 3)) if sig.size > 1 else even
        with np.errstate(invalid="ignore", divide="ignore"):
            change = np.where(best > 0, (second - first) / best, 0.0)
            gchange = np.where(best > 0, (even - odd) / best, 0.0)
        k = np.argmax(peak.reshape(*best.shape, -1), axis=-1) % sig.size
        sigma_peak = sig[k]
        gaps = np.diff(sig) if sig.size > 1 else np.array([np.nan])
        steps = np.maximum(gaps[np.minimum(k, gaps.size - 1)], gaps[np.maximum(k - 1, 0)])
        # Both sub-grids can sit on the same flank of a resonance narrower than the step
        # and agree: with damping, the step at the peak must also resolve a resonance of
        # half-width ζ₁σ (measured: 41 σ at ζ₁ = 0.001 agree to 1 % but miss the peak by 22 %).
        z1 = np.array([_damping_info(c)[0] for c in cases])[:, None]
        wide = (z1 > 0) & (steps > _resolving_step(z1, sigma_peak, grid_tol))
        # Dwell: the halves agree *and* the transient outlasts the free motion's decay; an
        # undamped blade mode never decays (measured: e = 0.3, f = 0.02 undamped, halves
        # agree to 0.4 % at 600 + 200 periods, yet 1200 + 400 give 87.8 against 48.6).
        short = np.array([[transient < _settling_periods(_damping_info(c)[0])] for c in cases])
        status = np.select(
            [cut, (np.abs(change) > tol) | short, (np.abs(gchange) > grid_tol) | wide],
            [READING_CUT_SHORT, READING_NOT_CONVERGED, READING_GRID_COARSE],
            READING_CONVERGED).astype(np.int8)
        value = np.where(status == READING_CONVERGED, best, np.nan)
    reasons = np.array([[_reason(int(status[c, j]), float(change[c, j]), float(gchange[c, j]),
                                 cases[c], tol, grid_tol, record, float(steps[c, j]),
                                 float(sigma_peak[c, j]), transient)
                         for j in range(status.shape[1])] for c in range(status.shape[0])],
                       dtype=object)
    if peak is not None and sig.size > 1:
        # A peak on the first or last speed may be the flank of a larger one outside.
        edge = (sigma_peak == sig[0]) | (sigma_peak == sig[-1])
        for c, j in zip(*np.nonzero(edge), strict=True):
            reasons[c, j] += (f"; note: the peak is at the end of the speed range (σ = "
                              f"{sigma_peak[c, j]:.5g}), the response may be larger outside it")
    flags = {"flag_values": np.array(sorted(READING_STATUS), dtype=np.int8),
             "flag_meanings": " ".join(READING_STATUS[k] for k in sorted(READING_STATUS))}
    return {
        "x_max_recommended": cf_variable(
            value, fdim, f"recommended peak |{read[0]}|: the simulated peak where converged in "
            "dwell time and on the σ grid, NaN otherwise (see reading_status)", read[1]),
        "reading_status": (fdim, status, {"long_name": "status of the recommended reading",
                                          "units": "1", **flags}),
        "peak_change": cf_variable(change, fdim, "relative change of the simulated peak from "
                                   "the first to the second half of the records"),
        "grid_change": cf_variable(gchange, fdim, "relative difference of the simulated peaks "
                                   "over the even and the odd σ points"),
        "recommended_reason": (fdim, reasons, {"long_name": "why the recommended reading is "
                                               "(not) the design answer"}),
    }


# ---------------------------------------------------------------------------------------
# public verbs
# ---------------------------------------------------------------------------------------
def peak_grid(params: Parameters, sigma_min: float, sigma_max: float, points: int = 41, *,
              cluster_points: int = 65) -> np.ndarray:
    """A σ grid for a simulated peak response: uniform, refined at the resonances.

    The damped resonance of the absorber-locked blade, where the undamped peak of the
    impacting system sits (the absorber sticks), is only ≈ ζ₁σ wide, far narrower than a
    uniform grid of a few dozen points over a speed range. The grid is ``points`` uniform
    speeds on [σ_min, σ_max] plus, around each resonance in the range (the locked-blade one
    of :func:`~tunedimpact.analysis.linear.locked_resonance_speeds` and the coupled system's of
    :func:`~tunedimpact.analysis.linear.resonance_speeds`), ``cluster_points`` speeds spaced w/4
    over ±cluster_points/8·w (offset by w/8 so that no point sits exactly on σ_res; a
    uniform point closer than w/8 to σ_res moves to σ_res + w/8), with
    w = max(ζ₁, 0.001)·σ_res (clipped to the range).
    :func:`peak_response` then tests whether the grid resolves the peak.

    Parameters
    ----------
    params : Parameters or Structure
        The system (its damping ζ₁ sets the cluster width). A structure (e.g. the blade
        with several absorbers of :func:`~tunedimpact.structures.multi_absorber_blade`):
        the resonances are those of its free coordinates with every constrained one held at
        0 and of the whole structure (:func:`~tunedimpact.analysis.structural_linear.resonance_speeds`),
        the width from its smallest modal damping ratio.
    sigma_min, sigma_max : float
        Speed range, 0 < σ_min < σ_max.
    points : int
        Uniform points, ≥ 2.
    cluster_points : int
        Points per resonance cluster, ≥ 0 (0: uniform grid only).

    Returns
    -------
    ndarray
        Strictly increasing σ grid.

    Examples
    --------
    >>> from tunedimpact import Parameters
    >>> g = peak_grid(Parameters(damping=1e-3), 0.30, 0.40)
    >>> g.size, bool(np.diff(g).min() < 1e-4)
    (106, True)
    """
    from ..structures import Structure
    from .linear import locked_resonance_speeds, resonance_speeds

    if not isinstance(params, Parameters | Structure):
        raise ParameterError("params", type(params).__name__, "a Parameters or a Structure",
                             problem="has the wrong type")
    lo = check_range("sigma_min", sigma_min, 0.0, lo_open=True)
    hi = check_range("sigma_max", sigma_max, 0.0, lo_open=True)
    if not hi > lo:
        raise ParameterError("sigma_max", sigma_max, f"> sigma_min = {lo:g}")
    n = _check_int("points", points, 2)
    m = _check_int("cluster_points", cluster_points, 0)
    uniform = np.linspace(lo, hi, n)
    parts = [uniform]
    if isinstance(params, Structure):
        res, zeta1 = _structure_resonances(params, lo, hi), _damping_info(params)[0]
    else:
        res = np.concatenate([locked_resonance_speeds(params, lo, hi),
                              resonance_speeds(params, lo, hi)])
        zeta1 = params.damping[0]
    for sr in res:
        w = max(zeta1, LOCKED_DAMPING) * sr
        # No point exactly on a resonance: undamped, the held absorber's flight would be
        # resonant there (refused by the simulator). A uniform point that close (e.g. the
        # middle of a range centred on it) moves w/8 up, onto the cluster's first point.
        close = np.abs(uniform - sr) < w / 8
        uniform[close] = sr + w / 8
        if m:
            parts.append(np.clip(sr + (np.arange(m) - (m - 1) / 2 + 0.5) * w / 4, lo, hi))
    grid = np.unique(np.concatenate(parts))
    # Drop near-duplicates (a cluster point on a uniform one) that would make a zero step.
    keep = np.concatenate([[True], np.diff(grid) > 1e-9 * hi])
    return grid[keep]


def _structure_resonances(st: Any, lo: float, hi: float) -> np.ndarray:
    """Resonance speeds in (lo, hi] of a structure with its constrained coordinates held
    at 0 (the locked reference) and of the whole structure."""
    from .structural_linear import _speeds_squared
    from .structural_linear import resonance_speeds as structure_resonances

    fr = np.ix_(st.free, st.free)
    n = st.forcing.order
    locked = np.sqrt(_speeds_squared(st.stiffness0[fr], (st.stiffness1 - n * n * st.mass)[fr]))
    locked = locked[(locked > lo) & (locked <= hi)]
    return np.concatenate([locked, structure_resonances(st, lo, hi)])


def peak_response(
    params: Parameters | Sequence[Parameters],
    forces: Any,
    sigma: Any,
    method: str = "orbits",
    *,
    executor: Any = None,
    locked_damping: float = LOCKED_DAMPING,
    period: int = 1,
    transient_periods: int = 800,
    record_periods: int = 200,
    samples_per_period: int = 64,
    stick_velocity: float | None = None,
    tolerance: float = PEAK_TOLERANCE,
    grid_tolerance: float = PEAK_GRID_TOLERANCE,
    impacts_per_period: int = 100,
    progress: Callable[[int, int], Any] | None = None,
    coordinate: int | str | None = None,
) -> xr.Dataset:
    """Peak blade amplitude x_max versus force amplitude f over a σ sweep (Fig. 11).

    Parameters
    ----------
    params : Parameters, Structure, or a sequence of them
        The system (μ > 0; ``params.force`` is ignored). A paper blade structure
        (:func:`tunedimpact.structures.paper_blade`) read at x gives the numbers of its
        parameters (:func:`tunedimpact.structures.paper_parameters`). Any other structure
        needs one constrained coordinate j with symmetric two-sided stops ±b
        (:func:`tunedimpact.analysis.structural_orbits.check_symmetric`), or, for
        ``method="simulation"`` only, stops on any number of coordinates (several
        absorbers); its forcing amplitude is ignored, the forces are its amplitudes a, and
        the linear response counts where a|Z_j| ≤ b. A sequence (e.g. the eleven Fig. 11
        curves) adds a ``case`` dimension and runs all cases' tasks on one executor (all of
        the paper's blade, or all structures with the same coordinates).
    forces : array_like
        Force levels f ≥ 0 (dimensionless, f = FL/(K_t ψ₀)), one-dimensional.
    sigma : array_like
        Strictly increasing grid of rotor speeds σ = Ω/ω₀ > 0 swept through resonance
        (e.g. 2000 points over [0.30, 0.40] for the n = 3 resonance at σ ≈ 0.345).
    method : {"orbits", "simulation"}
        ``"orbits"``: envelopes of the symmetric-orbit branches and the linear response
        (module docstring: ``x_max_periodic`` is the paper's reading, ``x_max_physical``
        the stable-and-physical one). ``"simulation"``: simulated up and down sweeps with the
        state carried from σ to σ (``x_max_simulated``: the model's actual motion; much slower).
    executor : concurrent.futures.Executor, optional
        Runs the tasks (σ chunks of 500 speeds per case for ``"orbits"``; one sweep per
        case, force and direction for ``"simulation"``), e.g. ``Client.get_executor()`` of
        dask.distributed. ``None``: serially. Results do not depend on the executor.
    locked_damping : float
        Damping ratio ζ in [0, 1) of the absorber-locked reference blade (default 0.001);
        ζ = 0 gives an infinite locked peak at resonance.
    period : int
        Odd N of the symmetric orbits (``"orbits"`` only; N = 1 is the paper's motion).
    transient_periods : int
        Forcing periods discarded at each σ (``"simulation"``), ≥ 1.
    record_periods : int
        Forcing periods recorded at each σ (``"simulation"``), ≥ 1.
    samples_per_period : int
        Samples of x(τ) per forcing period for the simulated peak (≥ 8).
    stick_velocity : float, optional
        Chatter-to-sticking threshold of :func:`tunedimpact.engine.simulate.simulate` (default
        its ``DEFAULT_STICK_VELOCITY``).
    tolerance : float
        Dwell-convergence tolerance of the recommended reading, in (0, 1) (default
        :data:`PEAK_TOLERANCE` = 0.02): the simulated peak counts as converged when the
        peaks over the first and the second half of the records differ by at most this
        share of it.
    grid_tolerance : float
        Grid-convergence tolerance, in (0, 1) (default :data:`PEAK_GRID_TOLERANCE` = 0.05):
        the peaks over the even- and the odd-numbered σ points (each a grid twice as
        coarse) may differ by at most this share of the peak.
    impacts_per_period : int
        Impact cap of each simulated window per forcing period (≥ 1; plus 10⁴), a guard
        against runaway chatter (``"simulation"``). A chattering absorber at e = 0.8 makes
        ≈ 120 impacts per period; a window that reaches the cap ends early
        (``run_status`` 1) and its record is then reported as cut short.
    progress : callable, optional
        ``progress(done_tasks, total_tasks)`` after each task.
    coordinate : int or str, optional
        The coordinate whose peak is read, by index or name (default: the first coordinate
        without stops, else the constrained one; for the paper's blade x). The variables
        keep their names (``x_max_*``); their labels name the coordinate and its unit, and
        the attributes ``coordinate`` and ``coordinate_label`` say which it is (not set for
        the paper's route, whose dataset is as before structures).

    Returns
    -------
    xarray.Dataset
        On ``force`` (and ``case``): ``x_max_locked`` and ``sigma_locked`` (reference, ζ =
        ``locked_damping``); for ``"orbits"`` ``x_max_periodic``, ``x_max_physical``,
        ``x_max_linear`` (non-impacting response only, where it fits) with their
        ``sigma_*``, and ``impact_fraction`` (share of the σ grid with f > f_cr); for
        ``"simulation"`` ``x_max_simulated``, ``sigma_simulated`` and, on ``sweep`` ×
        ``sigma``, ``x_settled`` (peak |x| of the settled motion at each σ), ``impacts``,
        ``sticking`` and ``run_status`` (a :class:`~tunedimpact.engine.simulate.Status` code; > 0 means
        a window ended early and its peak covers a shorter record), with
        ``x_max_first_half`` and ``x_max_second_half`` (the same maxima over each half of
        the records). NaN where no candidate response exists. Amplitudes in units of ψ₀
        (x = θ/ψ₀).

        Both methods carry the *recommended reading* on ``force`` (and ``case``):
        ``x_max_recommended`` (the simulated peak where it is converged: in dwell time,
        abs(second − first half) ≤ ``tolerance`` × x_max_simulated and ``transient_periods``
        ≥ 4/(2πζ₁), so never undamped; no record cut short;
        and on the grid, abs(even − odd points) ≤ ``grid_tolerance`` × x_max_simulated;
        NaN otherwise), ``reading_status`` (0 converged, 1 not_converged, 2
        record_cut_short, 3 no_simulation: the orbit method recommends no number, 4
        grid_too_coarse), ``peak_change`` ((second − first half)/x_max_simulated),
        ``grid_change`` ((even − odd)/x_max_simulated) and ``recommended_reason`` (a
        sentence: why, and what to do — add damping, lengthen the dwell, refine the grid).

    Examples
    --------
    >>> import numpy as np
    >>> from tunedimpact import Parameters
    >>> ds = peak_response(Parameters(restitution=0.5), [0.002, 0.01],
    ...                    np.linspace(0.30, 0.40, 201))
    >>> bool((ds.x_max_physical <= ds.x_max_periodic).all())
    True
    """
    from ..engine.simulate import DEFAULT_STICK_VELOCITY
    from ..structures import Structure

    # A paper_blade structure read at x is analysed as the parameters it was built from.
    several = not isinstance(params, Parameters | Structure)
    try:
        raw = list(params) if several and not isinstance(params, str) else [params]
    except TypeError:
        raw = [params]  # not a sequence: refused below as the wrong type
    if not raw:
        raise ParameterError("params", params, "a Parameters or a non-empty sequence of them")
    if method not in PEAK_METHODS:
        raise ParameterError("method", method, f"one of {PEAK_METHODS}")
    cases, read = _peak_cases(raw, coordinate, method)
    general = read is not None
    fs = _check_forces(forces)
    sig = _check_grid(sigma)
    zeta = check_range("locked_damping", locked_damping, 0.0, 1.0, hi_open=True)
    tr = _check_int("transient_periods", transient_periods, 1)
    rec = _check_int("record_periods", record_periods, 1)
    samples = _check_int("samples_per_period", samples_per_period, 8)
    sv = DEFAULT_STICK_VELOCITY if stick_velocity is None else check_range(
        "stick_velocity", stick_velocity, 0.0)
    tol = check_range("tolerance", tolerance, 0.0, 1.0, lo_open=True, hi_open=True)
    ipp = _check_int("impacts_per_period", impacts_per_period, 1)
    grid_tol = check_range("grid_tolerance", grid_tolerance, 0.0, 1.0, lo_open=True,
                           hi_open=True)
    if method == "orbits":
        from .orbits import check_period

        n_per = check_period(period)
    if progress is not None and not callable(progress):
        raise ParameterError("progress", progress, "a callable progress(done, total)")

    data: dict[str, list] = {}
    tasks: list[tuple[Callable, tuple]] = []
    if method == "orbits":
        chunks = [sig[i:i + _ORBIT_CHUNK] for i in range(0, sig.size, _ORBIT_CHUNK)]
        for c in cases:
            tasks += [(_structure_orbit_task, (c, read, ch, fs, n_per)) if general
                      else (_orbit_task, (c, ch, fs, n_per)) for ch in chunks]
        results = _run_tasks(tasks, executor, progress)
        per = len(chunks)
        for ci in range(len(cases)):
            red = _reduce_orbit_tasks(results[ci * per:(ci + 1) * per], fs.size)
            for key, val in red.items():
                data.setdefault(key, []).append(val)
    else:
        for c in cases:
            for f in fs:
                pf = c.with_force(float(f)) if general else c.replace(force=float(f))
                extra = (read,) if general else ()
                tasks.append((_sim_sweep_task, (pf, sig, tr, rec, samples, sv, ipp, *extra)))
                tasks.append((_sim_sweep_task, (pf, sig[::-1].copy(), tr, rec, samples, sv,
                                                ipp, *extra)))
        results = _run_tasks(tasks, executor, progress)
        for ci in range(len(cases)):
            rows = {k: [] for k in ("peak", "first", "second", "impacts", "sticks", "ok",
                                    "cut")}
            for fi in range(fs.size):
                up = results[2 * (ci * fs.size + fi)]
                dn = results[2 * (ci * fs.size + fi) + 1]
                for k, row in rows.items():
                    row.append(np.stack([up[k], dn[k][::-1]]))
            for k, v in rows.items():
                data.setdefault(k, []).append(np.stack(v))  # (F, 2, S)
    locked = [_structure_locked_peak(c, read, sig, zeta) if general
              else _locked_peak(c, sig, zeta) for c in cases]
    lk = np.array([lp[0] for lp in locked])[:, None] * fs[None, :]
    lks = np.broadcast_to(np.array([lp[1] for lp in locked])[:, None], lk.shape)

    # Labels by the read coordinate's own name and unit (the paper: x in ψ₀).
    if general:
        st0 = cases[0]
        x, unit = st0.names[read], st0.units[read]
        held = f"{_held_names(st0)} held at 0"
        f_text, f_cr = "forcing amplitude a", "a <= a_cr"
    else:
        x, unit, held = "x", "psi0", "the absorber locked"
        f_text, f_cr = "force amplitude f", "f <= f_cr"
    fdim = ("case", "force")
    ds_vars: dict[str, Any] = {
        "x_max_locked": cf_variable(lk, fdim, f"peak |{x}| with {held} (ζ = {zeta:g})", unit),
        "sigma_locked": cf_variable(lks, fdim, "σ of the locked peak"),
    }
    coords: dict[str, Any] = {
        "force": ("force", fs, cf_attrs(f_text, "1")),
        **(_structure_case_coords(cases) if general else _case_coords(cases)),
    }
    if method == "orbits":
        names = {
            "periodic": f"peak |{x}|, paper's reading (stable symmetric orbits, penetrating "
                        "allowed)",
            "physical": f"peak |{x}|, stable and physical symmetric orbits only",
            "linear": f"peak |{x}| of the non-impacting response where {f_cr}",
        }
        for key, ln in names.items():
            ds_vars[f"x_max_{key}"] = cf_variable(np.stack(data[key]), fdim, ln, unit)
            ds_vars[f"sigma_{key}"] = cf_variable(np.stack(data[f"sigma_{key}"]), fdim,
                                          f"σ where x_max_{key} is reached")
        ds_vars["impact_fraction"] = cf_variable(
            np.stack(data["n_required"]) / sig.size, fdim,
            f"share of the σ grid with {f_cr.replace('<=', '>')} (impacts required)")
        ds_vars.update(_recommend(None, None, None, None, cases, tol, grid_tol, 0, sig,
                                  shape=(len(cases), fs.size), read=(x, unit)))
    else:
        peak = np.stack(data["peak"])  # (C, F, 2, S)
        best = peak.max(axis=(2, 3))
        flat = peak.reshape(peak.shape[0], peak.shape[1], -1)
        k = np.argmax(flat, axis=-1) % sig.size
        sdims = ("case", "force", "sweep", "sigma")
        ds_vars["x_max_simulated"] = cf_variable(
            best, fdim, f"simulated peak |{x}| (max of up and down sweeps)", unit)
        ds_vars["sigma_simulated"] = cf_variable(sig[k], fdim, "σ of the simulated peak")
        ds_vars["x_settled"] = cf_variable(peak, sdims, f"peak |{x}| of the settled motion", unit)
        ds_vars["impacts"] = cf_variable(np.stack(data["impacts"]), sdims,
                                 "impacts simulated at this σ (transient + record)")
        ds_vars["sticking"] = cf_variable(np.stack(data["sticks"]), sdims,
                                  "sticking in the recorded window (0/1)")
        ds_vars["run_status"] = cf_variable(np.stack(data["ok"]), sdims,
                                    "worst tunedimpact.engine.simulate.Status code of the two runs "
                                    "(0 t_end, 1 max_impacts, 2 max_steps, 3 stagnated)")
        halves = [np.stack(data[h]).max(axis=(2, 3)) for h in ("first", "second")]
        ds_vars["x_max_first_half"] = cf_variable(
            halves[0], fdim, f"simulated peak |{x}| over the first half of each record", unit)
        ds_vars["x_max_second_half"] = cf_variable(
            halves[1], fdim, f"simulated peak |{x}| over the second half of each record", unit)
        cut = np.stack(data["cut"]).any(axis=(2, 3))
        ds_vars.update(_recommend(peak, halves[0], halves[1], cut, cases, tol, grid_tol, rec,
                                  sig, transient=tr, read=(x, unit)))
    if method != "orbits":
        coords["sigma"] = ("sigma", sig, cf_attrs("rotor speed σ = Ω/ω₀", "omega0"))
        coords["sweep"] = ("sweep", np.array(["up", "down"]), {"long_name": "sweep direction"})
    if general:
        attrs = {k: v for k, v in cases[0].attrs.items()
                 if isinstance(v, str | int | float) and not isinstance(v, bool)}
        attrs.update(coordinate=x, coordinate_label=cases[0].label(read),
                     constrained_coordinate=_held_names(cases[0]))
        title = f"Peak response of {x} vs forcing amplitude: {cases[0].title or 'structure'}"
    else:
        attrs = {k: v for k, v in cases[0].to_attrs().items() if k != "force"}
        title = "Peak blade response vs force amplitude"
    attrs.update(
        title=title, method=method,
        sigma_min=float(sig[0]), sigma_max=float(sig[-1]), sigma_points=int(sig.size),
        locked_damping=zeta, peak_tolerance=tol, peak_grid_tolerance=grid_tol,
    )
    if method == "orbits":
        attrs["period_n"] = int(n_per)
    else:
        attrs.update(transient_periods=tr, record_periods=rec,
                     samples_per_period=samples, stick_velocity=sv, impacts_per_period=ipp)
    ds = xr.Dataset(ds_vars, coords=coords, attrs=attrs)
    return ds if several else ds.isel(case=0)


def lyapunov_exponent(run: Any, warmup: float = 0.5) -> float:
    """Largest Lyapunov exponent of the impact map along a simulated run, per forcing period.

    The impact map P: (state just after impact i) → (state just after impact i+1) has the
    Jacobian J_i = S_{i+1} Φ(τ_{i+1} − τ_i): the exact flight transition e^{AΔτ} followed by
    the saltation matrix of the impact (the same Φ and S as the Floquet multipliers of
    :mod:`tunedimpact.analysis.orbits`, so a periodic orbit gives λ = ln|μ_max| / N_T exactly, with N_T
    its forcing periods). A tangent vector is pushed through the product and renormalised at
    every impact (Benettin); λ = Σ ln‖J_i v_i‖ divided by the elapsed forcing periods,
    summed only after the first ``warmup`` share of the impacts, which serve to align v with
    the most expanding direction (without that, the non-normal transient growth of ‖v‖
    outweighs the slow contraction of the undamped system's stable orbits, ~ −0.006/T).
    λ > 0 indicates chaos, λ < 0 a stable periodic attractor, λ ≈ 0 quasi-periodic motion
    (or a neutral direction of the undamped flow).

    Parameters
    ----------
    run : tunedimpact.engine.simulate.Simulation
        A run of the paper's model (built from :class:`Parameters`) with at least 3 impacts.
    warmup : float
        Share of the impact steps, in [0, 1), used only to align the tangent vector.

    Returns
    -------
    float
        λ in 1/(forcing period T = 2π/(nσ)); NaN if the run has fewer than 3 impacts or
        contains sticking (the map then is not a smooth flight-and-impact product).
    """
    from .orbits import impact_lyapunov_exponent

    check_range("warmup", warmup, 0.0, 1.0, hi_open=True)
    p, sigma = getattr(run, "parameters", None), getattr(run, "sigma", None)
    if p is None or sigma is None:
        raise ParameterError("run", type(run).__name__, "a Simulation of the paper's model")
    # The paper's model is one system among all: the same product, the same number.
    return impact_lyapunov_exponent(run, warmup)


def _chatter(stops: np.ndarray) -> bool:
    """Three or more consecutive impacts on the same stop: a chatter sequence."""
    if stops.size < 3:
        return False
    same = stops[1:] == stops[:-1]
    return bool(np.any(same[1:] & same[:-1]))


def _bifurcation_task(p: Parameters, sig: np.ndarray, transient: int, record: int,
                      max_points: int, lyapunov: bool, stick_velocity: float,
                      initial_state: np.ndarray | None) -> dict:
    """One bifurcation sweep over ``sig`` in the given order (a worker task)."""
    n = sig.size
    out = {
        "x": np.full((n, max_points), np.nan), "xdot": np.full((n, max_points), np.nan),
        "ydot": np.full((n, max_points), np.nan), "phase": np.full((n, max_points), np.nan),
        "n_points": np.zeros(n, dtype=np.int64), "chatter": np.zeros(n, dtype=np.int8),
        "sticking": np.zeros(n, dtype=np.int8), "lyapunov": np.full(n, np.nan),
        "peak_x": np.full(n, np.nan), "impacts": np.zeros(n, dtype=np.int64),
    }
    state = _initial_state(p, float(sig[0])) if initial_state is None else initial_state
    t = 0.0
    for i, s in enumerate(sig):
        s = float(s)
        if i:
            t = _carry(p, float(sig[i - 1]), s, t)
        w, r, out["peak_x"][i] = _settle(p, s, state, t, transient, record, by_impacts=True,
                                         samples=32, stick_velocity=stick_velocity)
        up = np.flatnonzero(r.impact_stop == 1)[:max_points]
        m = up.size
        out["n_points"][i] = m
        out["x"][i, :m] = r.impact_position[up, 0]
        out["xdot"][i, :m] = r.impact_velocity_after[up, 0]
        out["ydot"][i, :m] = r.impact_velocity_after[up, 1]
        out["phase"][i, :m] = r.impact_phase[up]
        out["sticking"][i] = r.sticking_intervals.shape[0] > 0
        out["chatter"][i] = _chatter(r.impact_stop)
        out["impacts"][i] = w.n_impacts + r.n_impacts
        if lyapunov:
            out["lyapunov"][i] = lyapunov_exponent(r)
        state, t = r.final_state, r.t_final
    return out


def bifurcation_diagram(
    params: Parameters,
    sigma: Any,
    direction: str = "both",
    transient_impacts: int = 2000,
    record_impacts: int = 200,
    executor: Any = None,
    *,
    lyapunov: bool = True,
    initial_state: Any = None,
    stick_velocity: float | None = None,
    progress: Callable[[int, int], Any] | None = None,
) -> xr.Dataset:
    """Brute-force bifurcation diagram: simulated Poincaré points versus σ, swept up/down.

    At each σ (in sweep order, the final state of one σ starting the next with the forcing
    phase kept continuous) ``transient_impacts`` impacts are discarded, then
    ``record_impacts`` impacts are recorded; the Poincaré points are the impacts at y = +1
    among them (the section of Fig. 10).

    Parameters
    ----------
    params : Parameters
        The system (μ > 0), including the force f.
    sigma : array_like
        Strictly increasing grid of rotor speeds σ > 0.
    direction : {"up", "down", "both"}
        Sweep direction(s); ``"both"`` runs the two sweeps (in parallel on an executor), so
        hysteresis shows as a difference between them.
    transient_impacts : int
        Impacts discarded at each σ (≥ 0); the window also ends after 2·transient_impacts +
        200 forcing periods so non-impacting motion does not stall it.
    record_impacts : int
        Impacts recorded at each σ (≥ 3).
    executor : concurrent.futures.Executor, optional
        Runs the sweeps (one task per direction). ``None``: serially.
    lyapunov : bool
        Compute the largest Lyapunov exponent of the impact map at each σ
        (:func:`lyapunov_exponent`).
    initial_state : array_like, optional
        (x, y, ẋ, ẏ) at τ = 0 at the first σ of each sweep, |y| ≤ 1. Default: the linear
        steady state where it fits in the rattle space, else rest.
    stick_velocity : float, optional
        Chatter-to-sticking threshold (default that of :func:`tunedimpact.engine.simulate.simulate`).
    progress : callable, optional
        ``progress(done_sweeps, total_sweeps)``.

    Returns
    -------
    xarray.Dataset
        Dimensions ``sweep`` (``"up"``/``"down"``), ``sigma``, ``point``. ``x``, ``xdot``,
        ``ydot`` (just after the impact) and ``phase`` (nστ mod 2π) of each Poincaré point,
        NaN-padded; ``n_points``; ``chatter`` (three or more consecutive impacts on one stop
        in the window), ``sticking`` (the absorber was held at a stop), ``lyapunov`` (per
        forcing period, NaN with sticking), ``x_spread`` (max − min of the Poincaré x: 0 for
        a period-one motion), ``peak_x`` (peak |x| of the recorded motion) and ``impacts``.

    Examples
    --------
    >>> from tunedimpact import Parameters
    >>> ds = bifurcation_diagram(Parameters(restitution=0.8, force=0.005), [0.336],
    ...                          "up", 12000, 40)
    >>> float(ds.x_spread.max()) < 1e-6
    True
    """
    from ..engine.simulate import DEFAULT_STICK_VELOCITY, _as_model, _check_state

    p = _check_impacting(params)
    sig = _check_grid(sigma)
    if direction not in DIRECTIONS:
        raise ParameterError("direction", direction, f"one of {DIRECTIONS}")
    tr = _check_int("transient_impacts", transient_impacts, 0)
    rec = _check_int("record_impacts", record_impacts, 3)
    sv = DEFAULT_STICK_VELOCITY if stick_velocity is None else check_range(
        "stick_velocity", stick_velocity, 0.0)
    s0 = None
    if initial_state is not None:
        model, _, _ = _as_model(p, float(sig[0]))
        s0 = _check_state(model, initial_state)
    if progress is not None and not callable(progress):
        raise ParameterError("progress", progress, "a callable progress(done, total)")
    dirs = ["up", "down"] if direction == "both" else [direction]
    tasks = []
    for d in dirs:
        order = sig if d == "up" else sig[::-1].copy()
        tasks.append((_bifurcation_task, (p, order, tr, rec, rec, lyapunov, sv, s0)))
    results = _run_tasks(tasks, executor, progress)
    # Results are stored on the increasing σ grid whatever the sweep order.
    for d, res in zip(dirs, results, strict=True):
        if d == "down":
            for key in res:
                res[key] = res[key][::-1]
    st = {k: np.stack([r[k] for r in results]) for k in results[0]}
    pts = ("sweep", "sigma", "point")
    per = ("sweep", "sigma")
    with np.errstate(invalid="ignore"):
        spread = np.where(st["n_points"] > 0,
                          np.nanmax(np.where(np.isnan(st["x"]), -np.inf, st["x"]), axis=-1)
                          - np.nanmin(np.where(np.isnan(st["x"]), np.inf, st["x"]), axis=-1),
                          np.nan)
    data = {
        "x": cf_variable(st["x"], pts, "blade angle x at impacts at y = +1", "psi0"),
        "xdot": cf_variable(st["xdot"], pts, "blade velocity ẋ just after the impact", "psi0 omega0"),
        "ydot": cf_variable(st["ydot"], pts, "absorber velocity ẏ just after the impact",
                    "psi0 omega0"),
        "phase": cf_variable(st["phase"], pts, "forcing phase nστ mod 2π at the impact", "rad"),
        "n_points": cf_variable(st["n_points"], per, "Poincaré points recorded"),
        "chatter": cf_variable(st["chatter"], per, "chatter: >= 3 consecutive impacts on one stop"),
        "sticking": cf_variable(st["sticking"], per, "absorber held at a stop in the window"),
        "lyapunov": cf_variable(st["lyapunov"], per, "largest Lyapunov exponent of the impact map",
                        "1/T"),
        "x_spread": cf_variable(spread, per, "max - min of the Poincaré x", "psi0"),
        "peak_x": cf_variable(st["peak_x"], per, "peak |x| of the recorded motion", "psi0"),
        "impacts": cf_variable(st["impacts"], per, "impacts simulated at this σ"),
    }
    coords = {
        "sweep": ("sweep", np.array(dirs), {"long_name": "sweep direction"}),
        "sigma": ("sigma", sig, cf_attrs("rotor speed σ = Ω/ω₀", "omega0")),
        "point": ("point", np.arange(rec), cf_attrs("Poincaré point index")),
    }
    attrs = dict(p.to_attrs())
    attrs.update(title="Simulated bifurcation diagram (impacts at y = +1)",
                 transient_impacts=tr, record_impacts=rec, stick_velocity=sv)
    return xr.Dataset(data, coords=coords, attrs=attrs)
