"""Event-driven hybrid simulation: exact flights, impacts, chatter → sticking → release.

The state between events is known in closed form (:mod:`tunedimpact.engine.flight`), so the
simulation is a loop over *events*, each found with the guaranteed crossing search:

free flight
    Search the first time the stop coordinate z_j reaches ``lower`` or ``upper``.
impact
    Snap z_j onto the stop, z'⁺ = z'⁻ − (1 + e) z'⁻_j u (paper Eq. 3 for the paper's u).
chatter → sticking
    If the rebound speed |z'⁺_j| is at most ``stick_velocity`` and the constraint force
    F_c (Appendix, Eq. 17) pushes the absorber onto the stop, the remaining geometric
    sequence of impacts is replaced by its limit: the residual rebound velocity is removed
    along u (a plastic impact, momentum-consistent) and the absorber is *held*. A flight
    that starts at a stop with zero relative velocity and cannot leave it (decided by the
    first non-vanishing derivative of the gap, see ``first_crossing_kernel``) is held too;
    this makes e = 0 work without any threshold.
held motion
    The reduced system flies exactly; F_c is an exponential sum of the same form as z_j, so
    the *same* guaranteed search finds the first time F_c reaches 0 (to ~1e-15 in time for
    a transversal zero).
release
    At F_c = 0 the absorber leaves the stop with z'_j = 0 and free flight resumes.

Every event costs a bounded number of search steps, chatter reaches sticking after at most
log(stick_velocity/|z'_j|)/log(e) impacts, and the loop is bounded by ``max_impacts``,
``t_end`` and a step budget, so a run always ends with a :class:`Status` that says why.

The kernel runs in chunks of impacts so a caller-supplied ``progress`` callback can report
(the core holds no UI).
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import math
import numbers
from collections.abc import Callable
from typing import Any, NamedTuple

import numba as nb
import numpy as np

from ..structures.parameters import ParameterError, Parameters, check_range, check_sigma
from .flight import (
    EXIT_LOWER,
    EXIT_NONE,
    EXIT_STEPS,
    EXIT_STICK,
    EXIT_UPPER,
    MAX_STEPS,
    FlightModel,
    HeldModel,
    LinearSystem,
    first_crossing_kernel,
)

__all__ = [
    "DEFAULT_STICK_VELOCITY",
    "HybridModel",
    "Simulation",
    "Status",
    "SteadyState",
    "impact_map",
    "simulate",
    "steady_state",
]

#: Default rebound speed |z'_j| below which a chatter sequence is ended by sticking. With
#: the paper's scaling (stops at ±1, velocities O(0.1–1)) hops of this speed are still
#: resolved by the crossing search (height v²/2|a| ≫ its 1e-13 gap tolerance for |a| ≲ 1)
#: and the time skipped, ≤ 2v/(|a|(1 − e)), is below 1e-4 forcing periods.
DEFAULT_STICK_VELOCITY = 1e-6

# Kernel return reasons.
_R_TEND = 0
_R_IMPACTS = 1
_R_BUFFER = 2
_R_STEPS = 3
_R_STAGNATED = 4

# Consecutive events without progress in time (hold ⇄ release at an exact tangency of F_c)
# after which the run is ended instead of looping.
_MAX_STALL = 64

# Length of one crossing search in forcing periods (see the free-flight branch).
_WINDOW_PERIODS = 64.0


class Status(enum.IntEnum):
    """Why a simulation stopped. Every run ends with one of these; ``message`` says more."""

    T_END = 0
    MAX_IMPACTS = 1
    MAX_STEPS = 2
    STAGNATED = 3
    INTERRUPTED = 4

    @property
    def message(self) -> str:
        """A sentence for the user, including what to do when the run ended early."""
        return _MESSAGES[self]

    @property
    def successful(self) -> bool:
        """True for the two normal ends (``t_end`` or ``max_impacts`` reached)."""
        return self in (Status.T_END, Status.MAX_IMPACTS)


_MESSAGES = {
    Status.T_END: "The simulation reached t_end.",
    Status.MAX_IMPACTS: "The maximum number of impacts was reached. Increase `max_impacts` "
    "to simulate further.",
    Status.MAX_STEPS: "The budget of crossing-search steps was used up before t_end or "
    "max_impacts. The motion probably stopped impacting (or grazes repeatedly); give a "
    "finite `t_end`, or increase `max_steps`.",
    Status.STAGNATED: "The absorber neither leaves nor stays at the stop (F_c and its first "
    "derivatives vanish together, an exact tangency). Perturb the initial state or the "
    "parameters slightly.",
    Status.INTERRUPTED: "The progress callback asked the simulation to stop.",
}


# ---------------------------------------------------------------------------------------
# The model: free flight + the two held motions, as arrays for the kernel
# ---------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True, eq=False)
class HybridModel:
    """Everything the event loop needs for one :class:`LinearSystem`, built once.

    Attributes
    ----------
    system : LinearSystem
    flight : FlightModel
        Exact free flight.
    held_upper, held_lower : HeldModel or None
        Absorber held at the upper / lower stop (None for an infinite, absent stop).
    records : ModelRecord
        The same model as the kernels take it (named records of arrays, see
        :class:`ModelRecord`).
    """

    system: LinearSystem
    flight: FlightModel
    held_upper: HeldModel | None
    held_lower: HeldModel | None
    records: ModelRecord = dataclasses.field(repr=False)

    @classmethod
    def build(cls, system: LinearSystem) -> HybridModel:
        """Diagonalise the free and held motions of ``system`` (a few eigen-decompositions).

        Raises
        ------
        ParameterError
            If the system is unstable, defective, or forced at an undamped natural frequency
            of the free or the held system (see :meth:`FlightModel.build`).
        """
        if not isinstance(system, LinearSystem):
            raise ParameterError("system", type(system).__name__, "a LinearSystem")
        fm = FlightModel.build(system)
        hu = HeldModel.build(system, system.upper) if math.isfinite(system.upper) else None
        hl = HeldModel.build(system, system.lower) if math.isfinite(system.lower) else None
        return cls(system, fm, hu, hl, _kernel_records(system, fm, hu, hl))

    @functools.cached_property
    def _kernel_model(self) -> tuple:
        # :attr:`records` as the kernels are called with it (see _plain).
        return _plain(self.records)


# ---------------------------------------------------------------------------------------
# Kernel records: the compiled model as the numba kernels take it
# ---------------------------------------------------------------------------------------
# Typed NamedTuples, not structrefs: numba passes a (nested) named tuple by value as its
# fields, so ``model.flight.lam`` in a kernel costs what a positional argument did (a
# structref is a heap object behind a pointer), the kernels keep cache=True, and a
# Python-built record needs no boxing code. A field is added in its record and where the
# record is filled (:func:`_kernel_records`, or the call), nowhere else.
#
# Across the Python → kernel boundary the records travel as plain nested tuples (_plain)
# and the kernel's first lines view them as the named records again (_model_view, Limits(*…)),
# which compiles to nothing: numba's dispatcher fingerprints a named tuple field by field by
# name (≈ 10 µs a call for the model, ≈ 1 µs as plain tuples), which single-impact
# ``impact_map`` calls would feel.
class FlightRecord(NamedTuple):
    """Closed-form flight s(τ) = Re(V e^{Λ(τ−τ₀)} w) + Re(S e^{iωτ}) + s_c (a kernel record).

    The free flight of the whole system, or the reduced flight of a held motion.

    Attributes
    ----------
    lam : ndarray, complex, shape (K,)
        Eigenvalues Λ of the state matrix (K = 2N, or 2N − 2 when held).
    vec, vec_inv : ndarray, complex, shape (K, K)
        Eigenvectors V and V⁻¹.
    harmonic : ndarray, complex, shape (K,)
        S of the particular solution.
    constant : ndarray, shape (K,)
        s_c of the particular solution (for a held motion: that stop's).
    omega : float
        Forcing frequency ω.
    half : ndarray of int64
        One eigenvalue index per conjugate pair (see :func:`_conjugate_halves`).
    half_weight : ndarray
        Its weight (2 for a pair, 1 for a real eigenvalue).
    """

    lam: np.ndarray
    vec: np.ndarray
    vec_inv: np.ndarray
    harmonic: np.ndarray
    constant: np.ndarray
    omega: float
    half: np.ndarray
    half_weight: np.ndarray


class StopRecord(NamedTuple):
    """The stops and the impact law z'⁺ = z'⁻ − (1 + e) z'⁻_j u (a kernel record).

    Attributes
    ----------
    index : int
        j, the coordinate limited by the stops.
    lower, upper : float
        Stop positions (±inf where absent).
    restitution : float
        e in [0, 1].
    direction : ndarray, shape (N,)
        Impact direction u (u[j] = 1).
    """

    index: int
    lower: float
    upper: float
    restitution: float
    direction: np.ndarray


class HeldRecord(NamedTuple):
    """The absorber held at one stop: reduced flight and constraint force (a kernel record).

    F_c = force_row · s_r + Re(force_harmonic e^{iωτ}) + force_constant (Appendix, Eq. 17)
    in the reduced state s_r, and along a reduced flight with modal coefficients w the
    exponential sum with d_k = modal_row[k] w_k, p = modal_harmonic, c = modal_constant.
    For an absent (infinite) stop the record is a never-used placeholder of the same types.

    Attributes
    ----------
    flight : FlightRecord
        The reduced motion (empty for N = 1).
    keep : ndarray of int64, shape (N − 1,)
        The coordinates that stay free.
    force_row : ndarray, shape (2N − 2,)
    force_harmonic : complex
    force_constant : float
        F_c in the reduced state.
    modal_row : ndarray, complex, shape (2N − 2,)
        force_row · V_r.
    modal_harmonic : complex
        force_harmonic + force_row · S_r.
    modal_constant : float
        force_constant + force_row · s_c.
    """

    flight: FlightRecord
    keep: np.ndarray
    force_row: np.ndarray
    force_harmonic: complex
    force_constant: float
    modal_row: np.ndarray
    modal_harmonic: complex
    modal_constant: float


class ModelRecord(NamedTuple):
    """The compiled model for the event loop and the dense-output kernel (a kernel record).

    Attributes
    ----------
    flight : FlightRecord
        Free flight of the whole system.
    stops : StopRecord
        Stops and impact law.
    held_upper, held_lower : HeldRecord
        Held at the upper / lower stop (same types, so a kernel picks one by ``side``).
    """

    flight: FlightRecord
    stops: StopRecord
    held_upper: HeldRecord
    held_lower: HeldRecord


class Limits(NamedTuple):
    """Thresholds and caps of one event-loop call (a kernel record).

    Attributes
    ----------
    stick_velocity : float
        Rebound speed at or below which a chatter sequence may end in sticking.
    t_end : float
        End time τ (absolute).
    max_impacts : int
        Impacts to record in this call.
    max_steps : int
        Crossing-search steps allowed in this call.
    """

    stick_velocity: float
    t_end: float
    max_impacts: int
    max_steps: int


class ImpactLog(NamedTuple):
    """Output buffers of the impacts (a kernel record; capacity = ``time.shape[0]``).

    Attributes
    ----------
    time : ndarray, shape (C,)
    stop : ndarray of int8, shape (C,)
    position, velocity_before, velocity_after : ndarray, shape (C, N)
    """

    time: np.ndarray
    stop: np.ndarray
    position: np.ndarray
    velocity_before: np.ndarray
    velocity_after: np.ndarray


class SegmentLog(NamedTuple):
    """Start time, mode (0 free, ±1 held) and state of each piece of motion (a kernel record).

    Attributes
    ----------
    time : ndarray, shape (C,)
    mode : ndarray of int8, shape (C,)
    state : ndarray, shape (C, 2N)
    """

    time: np.ndarray
    mode: np.ndarray
    state: np.ndarray


def _plain(record) -> tuple:
    """``record`` with every nested named tuple turned into a plain tuple (same order)."""
    return tuple(_plain(v) if isinstance(v, tuple) else v for v in record)


@nb.njit(cache=True, inline="always")
def _held_view(p):
    return HeldRecord(FlightRecord(*p[0]), *p[1:])


@nb.njit(cache=True, inline="always")
def _model_view(p):
    """The :class:`ModelRecord` that ``p`` = _plain(record) came from (costs nothing)."""
    return ModelRecord(FlightRecord(*p[0]), StopRecord(*p[1]), _held_view(p[2]), _held_view(p[3]))


def _kernel_records(system, fm, hu, hl) -> ModelRecord:
    n = system.ndof
    ref = hu if hu is not None else hl
    m2 = 2 * (n - 1)
    if ref is None or ref.flight is None:
        lam_r = np.zeros(0, complex)
        v_r = np.zeros((0, 0), complex)
        vi_r = np.zeros((0, 0), complex)
        s_r = np.zeros(0, complex)
        sc_up = np.zeros(0)
        sc_lo = np.zeros(0)
        row = np.zeros(0)
    else:
        lam_r = ref.flight.lam.astype(complex)
        v_r = ref.flight.vec.astype(complex)
        vi_r = ref.flight.vec_inv.astype(complex)
        s_r = ref.flight.harmonic.astype(complex)
        sc_up = hu.flight.constant.copy() if hu is not None else np.zeros(m2)
        sc_lo = hl.flight.constant.copy() if hl is not None else np.zeros(m2)
        row = ref.force_row.astype(float)
    fh = complex(ref.force_harmonic) if ref is not None else 0j
    fc_up = float(hu.force_constant) if hu is not None else 0.0
    fc_lo = float(hl.force_constant) if hl is not None else 0.0
    # F_c along the held motion as an exponential sum: d = (row·V_r) w_r, p = fh + row·S_r,
    # c = fc + row·s_c (the constant part depends on which stop holds).
    row_v = (row @ v_r) if m2 else np.zeros(0, complex)
    p_f = fh + (complex(row @ s_r) if m2 else 0j)
    c_up = fc_up + (float(row @ sc_up) if m2 else 0.0)
    c_lo = fc_lo + (float(row @ sc_lo) if m2 else 0.0)
    keep = np.array([i for i in range(n) if i != system.stop], dtype=np.int64)
    half, half_w = _conjugate_halves(fm.lam)
    half_r, half_rw = _conjugate_halves(lam_r)
    omega = float(fm.omega)
    row_v = np.ascontiguousarray(row_v, dtype=complex)

    def held(sc, fc, c):
        # Both stops share the reduced dynamics; only the constant parts differ.
        return HeldRecord(FlightRecord(lam_r, v_r, vi_r, s_r, sc, omega, half_r, half_rw),
                          keep, row, fh, fc, row_v, complex(p_f), c)

    return ModelRecord(
        flight=FlightRecord(fm.lam.astype(complex), fm.vec.astype(complex),
                            fm.vec_inv.astype(complex), fm.harmonic.astype(complex),
                            fm.constant.astype(float), omega, half, half_w),
        stops=StopRecord(int(system.stop), float(system.lower), float(system.upper),
                         float(system.restitution), system.direction.astype(float)),
        held_upper=held(sc_up, fc_up, c_up),
        held_lower=held(sc_lo, fc_lo, c_lo),
    )


def _conjugate_halves(lam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Indices and weights that sum a real exponential sum over one eigenvalue per pair.

    A real system's eigenvalues come in conjugate pairs with conjugate coefficients, so
    Re Σ_k d_k e^{λ_k τ} = Σ_pairs 2 Re(d_k e^{λ_k τ}) + Σ_real Re(...): half the
    exponentials in the crossing search, and the derivative bounds are unchanged
    (2|d_k||λ_k|^m is exactly the pair's contribution). Falls back to all terms if the
    pairing is not clean.
    """
    lam = np.asarray(lam, dtype=complex)
    k = lam.shape[0]
    idx, wts = [], []
    used = np.zeros(k, dtype=bool)
    scale = max(1.0, float(np.max(np.abs(lam)))) if k else 1.0
    for i in range(k):
        if used[i]:
            continue
        if abs(lam[i].imag) <= 1e-14 * scale:
            idx.append(i)
            wts.append(1.0)
            used[i] = True
            continue
        cand = [m for m in range(k) if not used[m] and m != i
                and abs(lam[m] - np.conj(lam[i])) <= 1e-12 * scale]
        if not cand:
            return np.arange(k, dtype=np.int64), np.ones(k)
        used[i] = used[cand[0]] = True
        idx.append(i if lam[i].imag > 0 else cand[0])
        wts.append(2.0)
    return np.array(idx, dtype=np.int64), np.array(wts)


# ---------------------------------------------------------------------------------------
# numba kernels
# ---------------------------------------------------------------------------------------
@nb.njit(cache=True)
def _coeffs(vinv, harm, const, omega, t, s, half, w):
    """w = V⁻¹ (s − s_p(t)): modal coefficients of the flight through (t, s).

    Only the entries ``half`` are computed: the others are their complex conjugates and
    are never read (see :func:`_conjugate_halves`).
    """
    ph = np.exp(1j * omega * t)
    n2 = s.shape[0]
    for kh in range(half.shape[0]):
        k = half[kh]
        acc = 0j
        for i in range(n2):
            acc += vinv[k, i] * (s[i] - ((harm[i] * ph).real + const[i]))
        w[k] = acc


@nb.njit(cache=True)
def _state_at(lam, vec, harm, const, omega, t0, w, t, half, half_w, out):
    """out = s(t) of the flight with coefficients w referred to t0 (one term per pair)."""
    n2 = out.shape[0]
    dt = t - t0
    ph = np.exp(1j * omega * t)
    for i in range(n2):
        out[i] = (harm[i] * ph).real + const[i]
    for kh in range(half.shape[0]):
        k = half[kh]
        ek = half_w[kh] * w[k] * np.exp(lam[k] * dt)
        for i in range(n2):
            out[i] += (vec[i, k] * ek).real


@nb.njit(cache=True)
def _reduce(s, keep, n, r):
    m = keep.shape[0]
    for i in range(m):
        r[i] = s[keep[i]]
        r[m + i] = s[n + keep[i]]


@nb.njit(cache=True, inline="always")
def _onto_stop(src, dst, n, j, u, stop_val):
    """dst = src placed on the stop at rest relative to it: the residual stop-coordinate
    velocity is removed along the impact direction u (a plastic, momentum-consistent impact)."""
    vj = src[n + j]
    for i in range(2 * n):
        dst[i] = src[i]
    for i in range(n):
        dst[n + i] -= vj * u[i]
    dst[j] = stop_val
    dst[n + j] = 0.0


@nb.njit(cache=True, inline="always")
def _log_segment(seg_t, seg_mode, seg_s, n_seg, t, mode, s):
    """Record the start of a new piece of motion; returns the new segment count."""
    seg_t[n_seg] = t
    seg_mode[n_seg] = mode
    seg_s[n_seg, :] = s
    return n_seg + 1


@nb.njit(cache=True)
def _expand(r, keep, n, j, value, s):
    m = keep.shape[0]
    for i in range(m):
        s[keep[i]] = r[i]
        s[n + keep[i]] = r[m + i]
    s[j] = value
    s[n + j] = 0.0


@nb.njit(cache=True)
def _held_force(row, fh, fc, omega, t, r):
    """F_c at time t for the reduced state r (Appendix, Eq. 17)."""
    acc = (fh * np.exp(1j * omega * t)).real + fc
    for i in range(r.shape[0]):
        acc += row[i] * r[i]
    return acc


@nb.njit(cache=True)
def _run_kernel(model, limits, s, clock, impacts, segments):
    """Advance the hybrid motion; returns (n_impacts, n_segments, steps, reason).

    ``model`` is a :class:`ModelRecord`, ``limits`` a :class:`Limits`; the impacts and the
    segment starts are written into ``impacts`` (:class:`ImpactLog`) and ``segments``
    (:class:`SegmentLog`) — each passed as ``_plain(record)``. ``s`` (full state) and
    ``clock`` = [t_local, mode, depart, t_offset] are updated in place so a later call
    continues exactly where this one stopped. mode: 0 free, ±1 held at upper/lower; depart:
    ±1 when a free flight starts exactly at that stop.

    The dynamics run on a local time t_local = τ − t_offset, with t_offset a multiple of
    64 forcing periods (the forcing is periodic, so nothing changes but the precision):
    near τ ~ 10⁶ an absolute time carries only ~1e-10 of resolution, and snapping the
    stop coordinate at such a time would leak energy systematically.
    """
    # The records, read once into the names of the formulas: the loop below runs on local
    # arrays and the helpers take arrays (a record field read inside a loop, or a record
    # unpacked by a helper per event, costs numba a reference-count round trip per array).
    model = _model_view(model)
    limits = Limits(*limits)
    impacts = ImpactLog(*impacts)
    segments = SegmentLog(*segments)
    fl, stops, hu, hl = model.flight, model.stops, model.held_upper, model.held_lower
    lam, vec, vinv, harm, const = fl.lam, fl.vec, fl.vec_inv, fl.harmonic, fl.constant
    omega, half, half_w = fl.omega, fl.half, fl.half_weight
    j, lo, hi, e, u = stops.index, stops.lower, stops.upper, stops.restitution, stops.direction
    # Both stops share the reduced dynamics and F_c's row; the constant parts are their own.
    flr = hu.flight
    lam_r, v_r, vi_r, s_r = flr.lam, flr.vec, flr.vec_inv, flr.harmonic
    half_r, half_rw = flr.half, flr.half_weight
    sc_up, sc_lo = hu.flight.constant, hl.flight.constant
    keep, row, fh, row_v, p_f = hu.keep, hu.force_row, hu.force_harmonic, hu.modal_row, \
        hu.modal_harmonic
    fc_up, fc_lo, c_up, c_lo = hu.force_constant, hl.force_constant, hu.modal_constant, \
        hl.modal_constant
    stick_velocity, t_end = limits.stick_velocity, limits.t_end
    max_impacts, max_steps = limits.max_impacts, limits.max_steps
    imp_t, imp_stop, imp_z = impacts.time, impacts.stop, impacts.position
    imp_vb, imp_va = impacts.velocity_before, impacts.velocity_after
    seg_t, seg_mode, seg_s = segments.time, segments.mode, segments.state
    n = u.shape[0]
    n2 = 2 * n
    m2 = lam_r.shape[0]
    window = _WINDOW_PERIODS * 2.0 * np.pi / omega
    t_shift = _WINDOW_PERIODS * 2.0 * np.pi / omega
    t = clock[0]
    mode = int(clock[1])
    depart = int(clock[2])
    toff = clock[3]
    t_end = t_end - toff
    w = np.empty(n2, np.complex128)
    nh = half.shape[0]
    nhr = half_r.shape[0]
    d = np.empty(nh, np.complex128)
    lam_h = np.empty(nh, np.complex128)
    for k in range(nh):
        lam_h[k] = lam[half[k]]
    wr = np.empty(m2, np.complex128)
    dr = np.empty(nhr, np.complex128)
    lam_rh = np.empty(nhr, np.complex128)
    for k in range(nhr):
        lam_rh[k] = lam_r[half_r[k]]
    r = np.empty(m2)
    r2 = np.empty(m2)
    s2 = np.empty(n2)
    n_imp = 0
    n_seg = 0
    steps = 0
    stall = 0
    t_last = -np.inf
    cap_imp = imp_t.shape[0]
    cap_seg = seg_t.shape[0]
    reason = _R_TEND
    while True:
        if n_imp >= max_impacts:
            reason = _R_IMPACTS
            break
        if n_imp >= cap_imp or n_seg + 2 > cap_seg:
            reason = _R_BUFFER
            break
        if steps >= max_steps:
            reason = _R_STEPS
            break
        if stall > _MAX_STALL:
            reason = _R_STAGNATED
            break
        if t >= t_end:
            reason = _R_TEND
            break
        while t > 2.0 * t_shift:
            t -= t_shift
            toff += t_shift
            t_end -= t_shift
            t_last -= t_shift
        if mode == 0:
            # ---- free flight ----------------------------------------------------------
            _coeffs(vinv, harm, const, omega, t, s, half, w)
            for k in range(nh):
                d[k] = half_w[k] * vec[j, half[k]] * w[half[k]]
            # A finite search window keeps the growth allowance of the derivative bound
            # (for round-off-positive Re λ) finite; reaching it just restarts the flight.
            t_win = min(t_end, t + window)
            tc, code, st = first_crossing_kernel(
                d, lam_h, harm[j], omega, const[j], t, t_win, lo, hi, depart, MAX_STEPS
            )
            steps += st + 1
            if code == EXIT_STICK:
                # At a stop, at rest relative to it, and pushed onto it: hold.
                _onto_stop(s, s, n, j, u, hi if depart == 1 else lo)
                mode = depart
                depart = 0
                stall = stall + 1 if t == t_last else 0
                t_last = t
                n_seg = _log_segment(seg_t, seg_mode, seg_s, n_seg, t + toff, mode, s)
                continue
            tc = max(tc, t)
            _state_at(lam, vec, harm, const, omega, t, w, tc, half, half_w, s2)
            if code == EXIT_NONE and tc >= t_end:
                s[:] = s2
                t = tc
                reason = _R_TEND
                break
            if code == EXIT_STEPS or code == EXIT_NONE:
                s[:] = s2
                t = tc
                depart = 0
                continue
            side = 1 if code == EXIT_UPPER else -1
            stop_val = hi if side == 1 else lo
            vj = s2[n + j]
            if side == depart and side * vj < 0.0:
                # Back at the stop it left while still moving away from it: the hop (height
                # v²/2|a|) is below the round-off floor of the gap, so the search cannot
                # resolve it (with large modal amplitudes this happens at rebound speeds
                # above ``stick_velocity``). The rest of the chatter sequence is
                # unresolvable too: end it by holding, as for small rebounds. (Recording a
                # zero-impulse "impact" here and departing again repeats forever.)
                _onto_stop(s2, s, n, j, u, stop_val)
                t = tc
                mode = side
                depart = 0
                stall = stall + 1 if t == t_last else 0
                t_last = t
                n_seg = _log_segment(seg_t, seg_mode, seg_s, n_seg, t + toff, mode, s)
                continue
            imp_t[n_imp] = tc + toff
            imp_stop[n_imp] = side
            s2[j] = stop_val
            for i in range(n):
                imp_z[n_imp, i] = s2[i]
                imp_vb[n_imp, i] = s2[n + i]
            # Only an approaching velocity gives an impulse (a graze found with the
            # velocity already reversed by round-off is a zero-velocity contact).
            vin = max(vj, 0.0) if side == 1 else min(vj, 0.0)
            for i in range(n):
                s2[n + i] -= (1.0 + e) * vin * u[i]
            for i in range(n):
                imp_va[n_imp, i] = s2[n + i]
            n_imp += 1
            stall = stall + 1 if tc == t_last else 0
            t_last = tc
            t = tc
            s[:] = s2
            depart = side
            vj_after = s[n + j]
            if abs(vj_after) <= stick_velocity:
                # End of a chatter sequence? Hold if F_c pushes the absorber onto the stop.
                _onto_stop(s, s2, n, j, u, s[j])
                _reduce(s2, keep, n, r)
                fc = _held_force(row, fh, fc_up if side == 1 else fc_lo, omega, t, r)
                if side * fc <= 0.0:
                    s[:] = s2
                    mode = side
                    depart = 0
            n_seg = _log_segment(seg_t, seg_mode, seg_s, n_seg, t + toff, mode, s)
        else:
            # ---- held at a stop: follow F_c until it reaches 0 ------------------------
            side = mode
            stop_val = hi if side == 1 else lo
            sc = sc_up if side == 1 else sc_lo
            cf = c_up if side == 1 else c_lo
            _reduce(s, keep, n, r)
            if m2 > 0:
                _coeffs(vi_r, s_r, sc, omega, t, r, half_r, wr)
            for k in range(nhr):
                dr[k] = half_rw[k] * row_v[half_r[k]] * wr[half_r[k]]
            fnow = (p_f * np.exp(1j * omega * t)).real + cf
            mag = abs(p_f) + abs(cf)
            for k in range(nhr):
                fnow += dr[k].real
                mag += abs(dr[k])
            tol_f = 1e-12 * (1.0 + mag)
            release = False
            tc = t
            if side * fnow > tol_f:
                release = True
            else:
                dep = side if abs(fnow) <= tol_f else 0
                # F_c's zero level; moved just past the round-off band when hold ⇄ release
                # has already cycled at this instant (an exact tangency of F_c: it touches
                # zero and turns back into the holding region, and the free flight then
                # sticks again at once). The hold is then advanced through the tangency to
                # the next genuine sign change instead of cycling.
                lev = 0.0
                if stall >= 2 and t == t_last:
                    lev = 2.0 * tol_f * side
                    dep = 0
                t_win = min(t_end, t + window)
                if side == 1:
                    tc, code, st = first_crossing_kernel(
                        dr, lam_rh, p_f, omega, cf, t, t_win, -np.inf, lev, dep, MAX_STEPS
                    )
                else:
                    tc, code, st = first_crossing_kernel(
                        dr, lam_rh, p_f, omega, cf, t, t_win, lev, np.inf, dep, MAX_STEPS
                    )
                steps += st + 1
                tc = max(tc, t)
                if code == EXIT_STICK:
                    # Cannot move into the holding region: F_c is about to change sign.
                    release = True
                    tc = t
                elif code == EXIT_UPPER or code == EXIT_LOWER:
                    release = True
            if m2 > 0:
                _state_at(lam_r, v_r, s_r, sc, omega, t, wr, tc, half_r, half_rw, r2)
            _expand(r2, keep, n, j, stop_val, s)
            t = tc
            if release:
                mode = 0
                depart = side
                stall = stall + 1 if t == t_last else 0
                t_last = t
                n_seg = _log_segment(seg_t, seg_mode, seg_s, n_seg, t + toff, 0, s)
            elif t >= t_end:
                reason = _R_TEND
                break
    clock[0] = t
    clock[1] = mode
    clock[2] = depart
    clock[3] = toff
    return n_imp, n_seg, steps, reason


@nb.njit(cache=True)
def _dense_kernel(model, times, segments, out):
    """Exact states at sorted ``times`` from the segment log (free or held segments).

    ``model`` is a :class:`ModelRecord`, ``segments`` a :class:`SegmentLog` (each passed as
    ``_plain(record)``); ``out`` has shape (len(times), 2N).
    """
    # Read once, as in _run_kernel.
    model = _model_view(model)
    segments = SegmentLog(*segments)
    seg_t, seg_mode, seg_s = segments.time, segments.mode, segments.state
    fl, hu, hl = model.flight, model.held_upper, model.held_lower
    lam, vec, vinv, harm, const = fl.lam, fl.vec, fl.vec_inv, fl.harmonic, fl.constant
    omega, half, half_w = fl.omega, fl.half, fl.half_weight
    j, lo, hi = model.stops.index, model.stops.lower, model.stops.upper
    flr = hu.flight
    lam_r, v_r, vi_r, s_r = flr.lam, flr.vec, flr.vec_inv, flr.harmonic
    half_r, half_rw = flr.half, flr.half_weight
    sc_up, sc_lo, keep = hu.flight.constant, hl.flight.constant, hu.keep
    n2 = seg_s.shape[1]
    n = n2 // 2
    m2 = lam_r.shape[0]
    w = np.empty(n2, np.complex128)
    wr = np.empty(m2, np.complex128)
    r = np.empty(m2)
    r2 = np.empty(m2)
    row_s = np.empty(n2)
    cur = -1
    nseg = seg_t.shape[0]
    k = 0
    for i in range(times.shape[0]):
        t = times[i]
        while k + 1 < nseg and seg_t[k + 1] <= t:
            k += 1
        if k != cur:
            cur = k
            row_s[:] = seg_s[k, :]
            if seg_mode[k] == 0:
                _coeffs(vinv, harm, const, omega, seg_t[k], row_s, half, w)
            elif m2 > 0:
                _reduce(row_s, keep, n, r)
                _coeffs(vi_r, s_r, sc_up if seg_mode[k] == 1 else sc_lo, omega, seg_t[k], r, half_r,
                        wr)
        if seg_mode[k] == 0:
            _state_at(lam, vec, harm, const, omega, seg_t[k], w, t, half, half_w, out[i])
        else:
            sc = sc_up if seg_mode[k] == 1 else sc_lo
            if m2 > 0:
                _state_at(lam_r, v_r, s_r, sc, omega, seg_t[k], wr, t, half_r, half_rw, r2)
            _expand(r2, keep, n, j, hi if seg_mode[k] == 1 else lo, out[i])


# ---------------------------------------------------------------------------------------
# Result objects
# ---------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True, eq=False)
class Simulation:
    """Result of :func:`simulate`.

    Attributes
    ----------
    model : HybridModel
        The system and its exact flight/held models.
    parameters : Parameters or None
        The paper's parameters when the run was built from them.
    sigma : float or None
        Rotor speed σ for the paper's model.
    t0, t_final : float
        Start and end (dimensionless time τ).
    final_state : ndarray, shape (2N,)
        State (z, z') at ``t_final``; ``final_mode`` is 0 (free) or ±1 (held at a stop).
    status : Status
        Why the run stopped; ``message`` says it in words.
    impact_time : ndarray, shape (K,)
        τ of each impact.
    impact_stop : ndarray of int8, shape (K,)
        +1 upper stop, −1 lower stop.
    impact_position : ndarray, shape (K, N)
        z at impact (z_j exactly on the stop).
    impact_velocity_before, impact_velocity_after : ndarray, shape (K, N)
        z' just before and just after each impact.
    segment_time, segment_mode, segment_state : ndarray
        Start time, mode (0 free, ±1 held) and state of every piece of motion; together with
        the closed forms they give the exact trajectory (:meth:`trajectory`).
    steps : int
        Crossing-search steps used (work measure).
    dense_time, dense_state : ndarray or None
        Trajectory sampled at ``dense_dt`` if requested.
    """

    model: HybridModel
    parameters: Parameters | None
    sigma: float | None
    t0: float
    t_final: float
    final_state: np.ndarray
    final_mode: int
    status: Status
    impact_time: np.ndarray
    impact_stop: np.ndarray
    impact_position: np.ndarray
    impact_velocity_before: np.ndarray
    impact_velocity_after: np.ndarray
    segment_time: np.ndarray
    segment_mode: np.ndarray
    segment_state: np.ndarray
    steps: int
    dense_time: np.ndarray | None = None
    dense_state: np.ndarray | None = None

    # -- convenience views -------------------------------------------------------------
    def __repr__(self) -> str:
        # The arrays can hold 10⁵ impacts: show what the run was, not its contents.
        return (f"Simulation(status={self.status.name}, impacts={self.n_impacts}, "
                f"sticking_intervals={len(self.sticking_intervals)}, "
                f"t_final={self.t_final:.6g})")

    @property
    def system(self) -> LinearSystem:
        """The simulated :class:`LinearSystem`."""
        return self.model.system

    @property
    def message(self) -> str:
        """Why the run stopped, in words."""
        return self.status.message

    @property
    def n_impacts(self) -> int:
        """Number of impacts recorded."""
        return int(self.impact_time.shape[0])

    @property
    def impact_phase(self) -> np.ndarray:
        """Forcing phase (ωτ + φ) mod 2π at each impact, in [0, 2π) (nστ mod 2π for the paper)."""
        sysm = self.model.system
        return np.mod(sysm.omega * self.impact_time + sysm.phase, 2.0 * np.pi)

    def _other(self) -> int:
        return 0 if self.system.ndof == 1 or self.system.stop != 0 else 1

    @property
    def x(self) -> np.ndarray:
        """Primary coordinate at impact (z₀; for the 1-DOF oscillator the stop coordinate)."""
        return self.impact_position[:, self._other()]

    @property
    def xdot_before(self) -> np.ndarray:
        """Primary velocity just before each impact."""
        return self.impact_velocity_before[:, self._other()]

    @property
    def xdot_after(self) -> np.ndarray:
        """Primary velocity just after each impact."""
        return self.impact_velocity_after[:, self._other()]

    @property
    def ydot_before(self) -> np.ndarray:
        """Stop-coordinate (absorber) velocity just before each impact."""
        return self.impact_velocity_before[:, self.system.stop]

    @property
    def ydot_after(self) -> np.ndarray:
        """Stop-coordinate (absorber) velocity just after each impact."""
        return self.impact_velocity_after[:, self.system.stop]

    @property
    def sticking_intervals(self) -> np.ndarray:
        """Held intervals as rows (start, end, stop ±1), shape (S, 3)."""
        held = np.flatnonzero(self.segment_mode != 0)
        if held.size == 0:
            return np.zeros((0, 3))
        ends = np.append(self.segment_time[1:], self.t_final)[held]
        return np.column_stack([self.segment_time[held], ends, self.segment_mode[held]])

    def trajectory(self, times: Any) -> np.ndarray:
        """Exact state (z, z') at the given times from the closed forms, shape (T, 2N).

        Parameters
        ----------
        times : array_like
            Times τ in [t0, t_final] (any order).
        """
        t = np.asarray(times, dtype=float)
        flat = t.ravel()
        if flat.size and (not np.all(np.isfinite(flat)) or flat.min() < self.t0
                          or flat.max() > self.t_final):
            raise ParameterError("times", f"[{flat.min()}, {flat.max()}]",
                                 f"finite and within [{self.t0}, {self.t_final}]")
        order = np.argsort(flat, kind="stable")
        out = np.empty((flat.size, 2 * self.system.ndof))
        segments = SegmentLog(self.segment_time, self.segment_mode, self.segment_state)
        _dense_kernel(self.model._kernel_model, np.ascontiguousarray(flat[order]),
                      tuple(segments), out)
        res = np.empty_like(out)
        res[order] = out
        return res.reshape(t.shape + (2 * self.system.ndof,))

    def poincare(self):
        """Poincaré section of Fig. 10: the impacts at the upper stop (y = +1).

        Returns
        -------
        xarray.Dataset
            The impact log of :meth:`to_dataset` restricted to ``impact_stop == +1``
            (dimension ``impact``): time, phase, x, ẋ, ẏ before and after.
        """
        ds = self.to_dataset(dense=False)
        return ds.isel(impact=np.flatnonzero(self.impact_stop == 1))

    def to_dataset(self, dense: bool = True):
        """The run as an :class:`xarray.Dataset` with CF ``long_name``/``units`` attributes.

        Dimensions ``impact``, ``dof``, ``sticking`` and, with a dense trajectory, ``time``.
        Attributes are netCDF-safe (str/number only): the parameters
        (:meth:`Parameters.to_attrs`), σ, status and message.
        """
        import xarray as xr

        sysm = self.system
        n = sysm.ndof
        other = self._other()
        dl = "1"
        vars_: dict[str, Any] = {
            "impact_time": ("impact", self.impact_time,
                            {"long_name": "impact time τ", "units": dl}),
            "impact_phase": ("impact", self.impact_phase,
                             {"long_name": "forcing phase at impact (ωτ+φ) mod 2π",
                              "units": "rad"}),
            "impact_stop": ("impact", self.impact_stop.astype(np.int8),
                            {"long_name": "stop hit (+1 upper, -1 lower)", "units": dl}),
            "position": (("impact", "dof"), self.impact_position,
                         {"long_name": "coordinates z at impact", "units": dl}),
            "velocity_before": (("impact", "dof"), self.impact_velocity_before,
                                {"long_name": "velocities z' just before impact", "units": dl}),
            "velocity_after": (("impact", "dof"), self.impact_velocity_after,
                               {"long_name": "velocities z' just after impact", "units": dl}),
            "sticking_start": ("sticking", self.sticking_intervals[:, 0],
                               {"long_name": "start of sticking τ", "units": dl}),
            "sticking_end": ("sticking", self.sticking_intervals[:, 1],
                             {"long_name": "release time τ", "units": dl}),
            "sticking_stop": ("sticking", self.sticking_intervals[:, 2].astype(np.int8),
                              {"long_name": "stop holding the absorber", "units": dl}),
        }
        if n == 2:
            named = {
                "x": (self.impact_position[:, other], "primary displacement x at impact"),
                "xdot_before": (self.xdot_before, "primary velocity ẋ before impact"),
                "xdot_after": (self.xdot_after, "primary velocity ẋ after impact"),
                "ydot_before": (self.ydot_before, "absorber velocity ẏ before impact"),
                "ydot_after": (self.ydot_after, "absorber velocity ẏ after impact"),
            }
            for k, (v, ln) in named.items():
                vars_[k] = ("impact", v, {"long_name": ln, "units": dl})
        coords: dict[str, Any] = {
            "dof": ("dof", np.arange(n), {"long_name": "degree of freedom (0: x, 1: y)",
                                          "units": "1"})}
        if dense and self.dense_time is not None:
            coords["time"] = ("time", self.dense_time, {"long_name": "time τ", "units": dl})
            vars_["z"] = (("time", "dof"), self.dense_state[:, :n],
                          {"long_name": "coordinates z(τ)", "units": dl})
            vars_["zdot"] = (("time", "dof"), self.dense_state[:, n:],
                             {"long_name": "velocities z'(τ)", "units": dl})
        # CF units must be UDUNITS strings, so the scale of the dimensionless state goes in
        # a comment (for the blade-absorber model: z = (θ/ψ₀, ψ/ψ₀), τ = ω₀t).
        for name, (_dims, _v, a) in {**vars_, **coords}.items():
            if a.get("units") == dl and name not in ("impact_stop", "sticking_stop", "dof"):
                a["comment"] = ("dimensionless: the model's scaled coordinates and time (blade-"
                                "absorber model: x = θ/ψ₀, y = ψ/ψ₀, τ = ω₀t)")
        attrs: dict[str, Any] = {
            "title": "tunedimpact event-driven simulation",
            "status": self.status.name,
            "message": self.message,
            "t0": float(self.t0),
            "t_final": float(self.t_final),
            "omega": float(sysm.omega),
            "forcing_phase": float(sysm.phase),
            "stop_index": int(sysm.stop),
            "stop_lower": float(sysm.lower),
            "stop_upper": float(sysm.upper),
            "system_restitution": float(sysm.restitution),
            "search_steps": int(self.steps),
        }
        if self.sigma is not None:
            attrs["sigma"] = float(self.sigma)
        if self.parameters is not None:
            attrs.update(self.parameters.to_attrs())
        ds = xr.Dataset(
            {k: xr.Variable(v[0], v[1], v[2]) for k, v in vars_.items()},
            coords={k: xr.Variable(*v) for k, v in coords.items()},
            attrs=attrs,
        )
        return ds


# ---------------------------------------------------------------------------------------
# Validation helpers
# ---------------------------------------------------------------------------------------
def _as_model(params_or_system, sigma) -> tuple[HybridModel, Parameters | None, float | None]:
    if isinstance(params_or_system, HybridModel):
        if sigma is not None:
            raise ParameterError("sigma", sigma, "None when a system is given")
        return params_or_system, None, None
    if isinstance(params_or_system, LinearSystem):
        if sigma is not None:
            raise ParameterError("sigma", sigma, "None when a LinearSystem is given")
        return _cached_model(params_or_system), None, None
    if isinstance(params_or_system, Parameters):
        if sigma is None:
            raise ParameterError("sigma", sigma, "a rotor speed > 0 for Parameters")
        arr = check_sigma(sigma, positive=True)
        if arr.ndim != 0 and arr.size != 1:
            raise ParameterError("sigma", sigma, "a single rotor speed (a scalar)")
        s = float(arr.reshape(()))
        return HybridModel.build(LinearSystem.from_parameters(params_or_system, s)), \
            params_or_system, s
    raise ParameterError("params_or_system", type(params_or_system).__name__,
                         "a Parameters, LinearSystem or HybridModel")


_CACHE: list = []


def _cached_model(system: LinearSystem) -> HybridModel:
    """One-entry cache: repeated calls with the same system (impact-map iteration, finite
    differences) skip the eigen-decompositions."""
    if _CACHE and _CACHE[0][0] is system:
        return _CACHE[0][1]
    model = HybridModel.build(system)
    _CACHE[:] = [(system, model)]
    return model


def _check_state(model: HybridModel, state: Any, name: str = "initial_state") -> np.ndarray:
    sysm = model.system
    n2 = 2 * sysm.ndof
    try:
        s = np.array(state, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ParameterError(name, state, f"{n2} real numbers (z, z')") from None
    if s.shape != (n2,):
        raise ParameterError(name, np.asarray(state).tolist(), f"{n2} values (z, z')")
    if not np.all(np.isfinite(s)):
        raise ParameterError(name, s.tolist(), "finite")
    zj = s[sysm.stop]
    tol = 1e-12 * max(1.0, abs(zj))
    if zj > sysm.upper + tol or zj < sysm.lower - tol:
        raise ParameterError(f"{name}[{sysm.stop}]", zj,
                             f"within the stops [{sysm.lower:g}, {sysm.upper:g}]")
    s[sysm.stop] = min(max(zj, sysm.lower), sysm.upper)
    return s


def _check_int(name: str, value: Any, lo: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral | np.integer):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            raise ParameterError(name, value, f"an integer >= {lo}")
    if value < lo:
        raise ParameterError(name, value, f"an integer >= {lo}")
    return int(value)


def _check_time(name: str, value: Any, allow_inf: bool) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real | np.floating | np.integer):
        raise ParameterError(name, value, "a real number")
    v = float(value)
    if math.isnan(v) or (math.isinf(v) and not (allow_inf and v > 0)):
        raise ParameterError(name, value, "finite" if not allow_inf else "finite or +inf")
    return v


def _initial_mode(model: HybridModel, s: np.ndarray) -> int:
    sysm = model.system
    zj = s[sysm.stop]
    if zj == sysm.upper:
        return 1
    if zj == sysm.lower:
        return -1
    return 0


# ---------------------------------------------------------------------------------------
# Public verbs
# ---------------------------------------------------------------------------------------
def simulate(
    params_or_system: Parameters | LinearSystem | HybridModel,
    sigma: float | None = None,
    initial_state: Any = None,
    *,
    t0: float = 0.0,
    t_end: float = np.inf,
    max_impacts: int = 100_000,
    dense_dt: float | None = None,
    stick_velocity: float = DEFAULT_STICK_VELOCITY,
    max_steps: int | None = None,
    chunk: int = 50_000,
    progress: Callable[[int, float], Any] | None = None,
) -> Simulation:
    """Simulate the impacting motion exactly from an initial state.

    Parameters
    ----------
    params_or_system : Parameters, LinearSystem or HybridModel
        The paper's model (with ``sigma``) or any linear system with stops.
    sigma : float, optional
        Rotor speed σ = Ω/ω₀ > 0; required with :class:`Parameters`, must be None otherwise.
    initial_state : array_like, shape (2N,)
        (z, z') at τ = t0; for the paper (x, y, ẋ, ẏ) with |y| ≤ 1. Default: at rest at 0.
    t0 : float
        Start time τ₀ (the forcing phase is ωτ, so t0 matters).
    t_end : float
        End time (> t0; +inf lets ``max_impacts`` or ``max_steps`` end the run).
    max_impacts : int
        Stop after this many impacts (≥ 0).
    dense_dt : float, optional
        Also sample the exact trajectory every ``dense_dt`` from t0 to the end (at most
        5·10⁷ samples); held segments are included.
    stick_velocity : float
        Rebound speed |ż_j| ≥ 0 at or below which a chatter sequence ends in sticking (if
        F_c holds the absorber). 0 disables the threshold (sticking then only happens when the
        absorber is at rest at a stop, e.g. e = 0).
    max_steps : int, optional
        Budget of crossing-search steps (work bound); default 1000·max_impacts + 10⁷.
    chunk : int
        Impacts per kernel call between ``progress`` reports (≥ 1).
    progress : callable, optional
        ``progress(n_impacts, t)`` after each chunk; a truthy return value stops the run
        (status ``INTERRUPTED``).

    Returns
    -------
    Simulation

    Raises
    ------
    ParameterError
        For any invalid input, naming it.

    Examples
    --------
    >>> from tunedimpact import Parameters, simulate
    >>> p = Parameters(restitution=0.8, force=0.005)
    >>> run = simulate(p, 0.33, [0, 0.5, 0, 0], max_impacts=200)
    >>> run.status.name, run.n_impacts
    ('MAX_IMPACTS', 200)
    """
    model, params, sig = _as_model(params_or_system, sigma)
    sysm = model.system
    if initial_state is None:
        initial_state = np.zeros(2 * sysm.ndof)
    s = _check_state(model, initial_state)
    t0 = _check_time("t0", t0, allow_inf=False)
    t_end = _check_time("t_end", t_end, allow_inf=True)
    if not t_end > t0:
        raise ParameterError("t_end", t_end, f"> t0 = {t0}")
    max_impacts = _check_int("max_impacts", max_impacts, 0)
    stick_velocity = check_range("stick_velocity", stick_velocity, 0.0)
    chunk = _check_int("chunk", chunk, 1)
    if max_steps is None:
        max_steps = 1000 * max_impacts + 10_000_000
    max_steps = _check_int("max_steps", max_steps, 1)
    if dense_dt is not None:
        dense_dt = check_range("dense_dt", dense_dt, 0.0, lo_open=True)
        if math.isfinite(t_end) and (t_end - t0) / dense_dt > 5e7:
            raise ParameterError("dense_dt", dense_dt, "large enough for ≤ 5e7 samples")
    if progress is not None and not callable(progress):
        raise ParameterError("progress", progress, "a callable progress(n_impacts, t)")

    kernel_model = model._kernel_model
    n = sysm.ndof
    clock = np.array([t0, 0.0, float(_initial_mode(model, s)), 0.0])
    seg_t = [np.array([t0])]
    seg_m = [np.array([0], dtype=np.int8)]
    seg_s = [s.copy()[None, :]]
    logs: dict[str, list] = {k: [] for k in ("t", "stop", "z", "vb", "va")}
    total_imp = 0
    total_steps = 0
    status = Status.T_END
    while True:
        want = min(chunk, max_impacts - total_imp)
        cap = max(want, 1)
        imp_t = np.empty(cap)
        imp_stop = np.empty(cap, np.int8)
        imp_z = np.empty((cap, n))
        imp_vb = np.empty((cap, n))
        imp_va = np.empty((cap, n))
        cap_seg = 2 * cap + 64
        st_t = np.empty(cap_seg)
        st_m = np.empty(cap_seg, np.int8)
        st_s = np.empty((cap_seg, 2 * n))
        limits = Limits(stick_velocity=stick_velocity, t_end=t_end, max_impacts=want,
                        max_steps=max_steps - total_steps)
        ni, ns, steps, reason = _run_kernel(
            kernel_model, tuple(limits), s, clock,
            tuple(ImpactLog(imp_t, imp_stop, imp_z, imp_vb, imp_va)),
            tuple(SegmentLog(st_t, st_m, st_s)),
        )
        total_imp += ni
        total_steps += steps
        arrays_out = (imp_t, imp_stop, imp_z, imp_vb, imp_va)
        for k, arr in zip(("t", "stop", "z", "vb", "va"), arrays_out, strict=True):
            logs[k].append(arr[:ni].copy())
        seg_t.append(st_t[:ns].copy())
        seg_m.append(st_m[:ns].copy())
        seg_s.append(st_s[:ns].copy())
        if reason == _R_TEND:
            status = Status.T_END
            break
        if reason == _R_STEPS:
            status = Status.MAX_STEPS
            break
        if reason == _R_STAGNATED:
            status = Status.STAGNATED
            break
        if reason == _R_IMPACTS and total_imp >= max_impacts:
            status = Status.MAX_IMPACTS
            break
        if progress is not None and progress(total_imp, float(clock[0] + clock[3])):
            status = Status.INTERRUPTED
            break
    if progress is not None and status != Status.INTERRUPTED:
        progress(total_imp, float(clock[0] + clock[3]))
    seg_time = np.concatenate(seg_t)
    seg_mode = np.concatenate(seg_m)
    seg_state = np.concatenate(seg_s)
    # The initial segment's mode: a start held at the stop is resolved by the first event
    # at t0 (which then follows it), so mode 0 is right for the zero-length first piece.
    # Local time + offset can round a hair below t0 for a run that ends where it started.
    t_final = max(t0, float(clock[0] + clock[3])) if status != Status.T_END else float(t_end)
    sim = Simulation(
        model=model, parameters=params, sigma=sig, t0=t0, t_final=t_final,
        final_state=s.copy(), final_mode=int(clock[1]), status=status,
        impact_time=np.concatenate(logs["t"]), impact_stop=np.concatenate(logs["stop"]),
        impact_position=np.concatenate(logs["z"]).reshape(-1, n),
        impact_velocity_before=np.concatenate(logs["vb"]).reshape(-1, n),
        impact_velocity_after=np.concatenate(logs["va"]).reshape(-1, n),
        segment_time=seg_time, segment_mode=seg_mode, segment_state=seg_state,
        steps=int(total_steps),
    )
    if dense_dt is not None:
        nsamp = math.floor((t_final - t0) / dense_dt + 1e-9) + 1
        if nsamp > 50_000_000:
            raise ParameterError("dense_dt", dense_dt, "large enough for ≤ 5e7 samples")
        tt = t0 + dense_dt * np.arange(nsamp)
        tt = tt[tt <= t_final]
        sim = dataclasses.replace(sim, dense_time=tt, dense_state=sim.trajectory(tt))
    return sim


def impact_map(
    system: LinearSystem | HybridModel,
    t: float,
    state: Any,
    *,
    t_max: float = np.inf,
    stick_velocity: float = DEFAULT_STICK_VELOCITY,
) -> tuple[float, np.ndarray, int]:
    """One step of the impact map: state just after an impact → just after the next one.

    Parameters
    ----------
    system : LinearSystem or HybridModel
        The system (a HybridModel avoids rebuilding it; repeated calls with the *same*
        LinearSystem object are cached too).
    t : float
        Time τ of the starting state.
    state : array_like, shape (2N,)
        (z, z') just after an impact (or any admissible state).
    t_max : float
        Give up at this time (> t).
    stick_velocity : float
        As in :func:`simulate` (sticking and release in between are followed exactly).

    Returns
    -------
    t_next : float
        Time of the next impact (``t_max`` if none).
    state_next : ndarray, shape (2N,)
        State just after it (the state at ``t_max`` if none).
    stop : int
        +1 or −1, the stop hit; 0 if no impact before ``t_max`` (or the step budget ran out).
    """
    model, _, _ = _as_model(system, None)
    run = simulate(model, None, state, t0=t, t_end=t_max, max_impacts=1,
                   stick_velocity=stick_velocity, max_steps=10_000_000)
    if run.n_impacts == 0:
        return run.t_final, run.final_state, 0
    return float(run.impact_time[0]), run.final_state.copy(), int(run.impact_stop[0])


@dataclasses.dataclass(frozen=True, eq=False)
class SteadyState:
    """Classification of the motion after the transients (:func:`steady_state`).

    Attributes
    ----------
    kind : {"periodic", "chattering", "not periodic", "non-impacting"}
        ``periodic``: the impact sequence repeats (``sticks`` says whether the cycle
        contains sticking); ``chattering``: not periodic, with chatter/sticking episodes;
        ``not periodic``: impacts without a detected period (chaotic or quasi-periodic, or
        not yet settled); ``non-impacting``: no impact in the recorded window.
    period_impacts : int
        Impacts per period (0 unless periodic).
    period_forcing : int
        Forcing periods 2π/ω per period (0 unless periodic).
    sticks : bool
        Sticking occurred in the recorded window.
    mismatch : float
        Largest difference found between impacts one period apart (scaled; ≤ tol if
        periodic).
    simulation : Simulation
        The recorded window.
    """

    kind: str
    period_impacts: int
    period_forcing: int
    sticks: bool
    mismatch: float
    simulation: Simulation = dataclasses.field(repr=False)


def steady_state(
    params_or_system: Parameters | LinearSystem | HybridModel,
    sigma: float | None = None,
    initial_state: Any = None,
    *,
    transient_impacts: int = 5000,
    record_impacts: int = 400,
    max_period: int = 64,
    tol: float = 1e-6,
    dense_dt: float | None = None,
    stick_velocity: float = DEFAULT_STICK_VELOCITY,
    t0: float = 0.0,
) -> SteadyState:
    """Run past the transients and classify the steady state.

    Parameters
    ----------
    params_or_system, sigma, initial_state
        As for :func:`simulate` (default initial state: at rest at z = 0).
    transient_impacts : int
        Impacts discarded first (≥ 0). A run that stops impacting ends the transient at
        t0 + 200 forcing periods per 100 impacts requested, whichever comes first.
    record_impacts : int
        Impacts recorded and examined (≥ 2·max_period is advisable).
    max_period : int
        Largest period (in impacts) looked for.
    tol : float
        Periodicity tolerance on the impact phase (rad) and on the impact states (relative
        to the largest magnitude of each).
    dense_dt : float, optional
        Dense sampling of the recorded window.
    stick_velocity : float
        As in :func:`simulate`.
    t0 : float
        Start time.

    Returns
    -------
    SteadyState
    """
    model, params, sig = _as_model(params_or_system, sigma)
    transient_impacts = _check_int("transient_impacts", transient_impacts, 0)
    record_impacts = _check_int("record_impacts", record_impacts, 2)
    max_period = _check_int("max_period", max_period, 1)
    tol = check_range("tol", tol, 0.0, lo_open=True)
    period = 2.0 * np.pi / model.system.omega
    horizon_tr = t0 + period * (2.0 * transient_impacts + 200.0)
    warm = simulate(model, None, initial_state, t0=t0, t_end=horizon_tr,
                    max_impacts=transient_impacts, stick_velocity=stick_velocity)
    start = warm.t_final
    rec = simulate(model, None, warm.final_state, t0=start,
                   t_end=start + period * (2.0 * record_impacts + 200.0),
                   max_impacts=record_impacts, dense_dt=dense_dt, stick_velocity=stick_velocity)
    if params is not None:
        rec = dataclasses.replace(rec, parameters=params, sigma=sig)
    sticks = rec.sticking_intervals.shape[0] > 0
    k = rec.n_impacts
    if k == 0:
        return SteadyState("non-impacting", 0, 0, sticks, 0.0, rec)
    phase = rec.impact_phase
    feats = np.column_stack([rec.impact_position, rec.impact_velocity_after,
                             rec.impact_stop.astype(float)])
    # Relative to each quantity's magnitude (a range would be zero for period one).
    scale = np.max(np.abs(feats), axis=0)
    scale = np.where(scale > 0, scale, 1.0)
    best = np.inf
    for p in range(1, min(max_period, k // 2) + 1):
        dphi = np.angle(np.exp(1j * (phase[p:] - phase[:-p])))
        dfeat = np.abs(feats[p:] - feats[:-p]) / scale
        mis = max(float(np.max(np.abs(dphi))), float(np.max(dfeat)))
        best = min(best, mis)
        if mis <= tol:
            nforce = round((rec.impact_time[p] - rec.impact_time[0]) / period)
            return SteadyState("periodic", p, nforce, sticks, mis, rec)
    return SteadyState("chattering" if sticks else "not periodic", 0, 0, sticks, best, rec)
