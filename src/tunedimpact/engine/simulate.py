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
# The model: free flight + the held motions, as arrays for the kernel
# ---------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True, eq=False)
class HybridModel:
    """Everything the event loop needs for one :class:`LinearSystem`, built once.

    The free flight is diagonalised at once; the held motions of a set of constraints
    (which constraints are on which stop) are built the first time the motion needs them
    and kept (for k constraints there are up to 3^k of them, and a run meets a handful).

    Attributes
    ----------
    system : LinearSystem
    flight : FlightModel
        Exact free flight.
    records : ModelRecord
        The free flight and the constraints as the kernels take them (:class:`ModelRecord`).
    """

    system: LinearSystem
    flight: FlightModel
    records: ModelRecord = dataclasses.field(repr=False)
    # The held motions built so far: HeldModel per key, and the same as kernel records in a
    # numba typed List with a typed Dict key → position (the kernel looks them up itself).
    _held: dict = dataclasses.field(repr=False, default_factory=dict)
    _held_list: Any = dataclasses.field(repr=False, default=None)
    _held_index: Any = dataclasses.field(repr=False, default=None)

    @classmethod
    def build(cls, system: LinearSystem) -> HybridModel:
        """Diagonalise the free motion of ``system``; held motions follow on demand.

        For a single-stop system the motions held at either stop are built too, so that
        errors in them (an unstable or resonant held motion) are reported here.

        Raises
        ------
        ParameterError
            If the system is unstable, defective, or forced at an undamped natural frequency
            of the free or a held system (see :meth:`FlightModel.build`).
        """
        if not isinstance(system, LinearSystem):
            raise ParameterError("system", type(system).__name__, "a LinearSystem")
        fm = FlightModel.build(system)
        model = cls(system, fm, _kernel_records(system, fm))
        lst = nb.typed.List.empty_list(_HELD_TYPE)
        idx = nb.typed.Dict.empty(nb.types.UniTuple(nb.types.int64, 2), nb.types.int64)
        object.__setattr__(model, "_held_list", lst)
        object.__setattr__(model, "_held_index", idx)
        if system.n_constraints == 1:
            for side in (1, -1):
                if math.isfinite(system.upper if side == 1 else system.lower):
                    model.held_set({0: side})
        return model

    @functools.cached_property
    def _kernel_model(self) -> tuple:
        # :attr:`records` as the kernels are called with it (see _plain).
        return _plain(self.records)

    def held_set(self, sides: dict[int, int]) -> HeldModel:
        """The motion with constraints ``sides`` = {index: ±1} held at their upper (+1) or
        lower (−1) stop (built once, then cached)."""
        key = _held_key(sides)
        got = self._held.get(key)
        if got is not None:
            return got
        active = sorted(sides)
        cons = self.system.constraints
        values = [cons[i].upper if sides[i] == 1 else cons[i].lower for i in active]
        held = HeldModel.build_set(self.system, active, values)
        self._held[key] = held
        self._held_index[key] = len(self._held_list)
        self._held_list.append(_held_record(self.system, held, [sides[i] for i in active]))
        return held

    def _held_from_key(self, mask: int, upper: int) -> None:
        self.held_set({i: (1 if upper >> i & 1 else -1)
                       for i in range(self.system.n_constraints) if mask >> i & 1})

    @property
    def held_upper(self) -> HeldModel | None:
        """Single-stop systems: the motion held at the upper stop (None if it is absent)."""
        return self._single(1)

    @property
    def held_lower(self) -> HeldModel | None:
        """Single-stop systems: the motion held at the lower stop (None if it is absent)."""
        return self._single(-1)

    def _single(self, side: int) -> HeldModel | None:
        if self.system.n_constraints != 1:
            raise ParameterError("system", f"<{self.system.n_constraints} constraints>",
                                 "a single-stop system (use held_set)")
        if not math.isfinite(self.system.upper if side == 1 else self.system.lower):
            return None
        return self.held_set({0: side})

    def _record_sides(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        rec = self._held_list[index]
        return np.asarray(rec.active), np.asarray(rec.sides)


def _held_key(sides: dict[int, int]) -> tuple[int, int]:
    mask = upper = 0
    for i, sd in sides.items():
        mask |= 1 << int(i)
        if sd == 1:
            upper |= 1 << int(i)
    return mask, upper


# ---------------------------------------------------------------------------------------
# Kernel records: the compiled model as the numba kernels take it
# ---------------------------------------------------------------------------------------
# Typed NamedTuples, not structrefs: numba passes a (nested) named tuple by value as its
# fields, so ``model.flight.lam`` in a kernel costs what a positional argument did (a
# structref is a heap object behind a pointer), the kernels keep cache=True, and a
# Python-built record needs no boxing code. A field is added in its record and where the
# record is filled (:func:`_kernel_records`, :func:`_held_record`), nowhere else.
#
# Across the Python → kernel boundary the model travels as a plain nested tuple (_plain)
# and the kernel's first lines view it as the named records again (_model_view), which
# compiles to nothing: numba's dispatcher fingerprints a named tuple field by field by name
# (≈ 10 µs a call for the model, ≈ 1 µs as plain tuples), which single-impact
# ``impact_map`` calls would feel. The held motions, built on demand, live in a numba typed
# List (one type for all of them) found through a typed Dict by their key.
class FlightRecord(NamedTuple):
    """Closed-form flight s(τ) = Re(V e^{Λ(τ−τ₀)} w) + Re(S e^{iωτ}) + s_c (a kernel record).

    The free flight of the whole system, or the reduced flight of a held motion.

    Attributes
    ----------
    lam : ndarray, complex, shape (K,)
        Eigenvalues Λ of the state matrix (K = 2N, or 2m for a held motion).
    vec, vec_inv : ndarray, complex, shape (K, K)
        Eigenvectors V and V⁻¹.
    harmonic : ndarray, complex, shape (K,)
        S of the particular solution.
    constant : ndarray, shape (K,)
        s_c of the particular solution.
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


class ConstraintRecord(NamedTuple):
    """The k gap functions g_i = c_i·z, their stops and impact laws (a kernel record).

    Attributes
    ----------
    normal : ndarray, shape (k, N)
        c_i.
    lower, upper : ndarray, shape (k,)
        Stops (±inf where absent).
    restitution : ndarray, shape (k,)
        e_i in [0, 1].
    direction : ndarray, shape (k, N)
        Impact directions U_i (c_i·U_i = 1).
    coordinate : ndarray of int64, shape (k,)
        j when c_i = e_j (exact fast paths), else −1.
    gap_modal : ndarray, complex, shape (k, 2N)
        c_i · V[:N] — g_i along the free flight is Σ_k gap_modal[i, k] w_k e^{λ_k(τ−τ₀)}
        + Re(gap_harmonic[i] e^{iωτ}) + gap_constant[i].
    gap_harmonic : ndarray, complex, shape (k,)
    gap_constant : ndarray, shape (k,)
    """

    normal: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    restitution: np.ndarray
    direction: np.ndarray
    coordinate: np.ndarray
    gap_modal: np.ndarray
    gap_harmonic: np.ndarray
    gap_constant: np.ndarray


class HeldRecord(NamedTuple):
    """A set of constraints held at their stops (a kernel record; see :class:`HeldModel`).

    λ = force_row · s_r + Re(force_harmonic e^{iωτ}) + force_constant per held constraint
    (Appendix, Eq. 17 for the paper's one stop); along a reduced flight with modal
    coefficients w the exponential sum with d_k = modal_row[a, k] w_k, p = modal_harmonic[a],
    c = modal_constant[a]. The free constraints' gaps along it: gap_modal, gap_harmonic,
    gap_constant as in :class:`ConstraintRecord`.

    Attributes
    ----------
    flight : FlightRecord
        The reduced motion (empty when nothing is left to move).
    active : ndarray of int64, shape (a,)
        Held constraints.
    sides : ndarray of int64, shape (a,)
        +1 held at the upper stop, −1 at the lower.
    keep : ndarray of int64, shape (m,)
        The free coordinates (coordinate stops only, ``by_coordinate`` = 1).
    by_coordinate : int
        1 when every held constraint is a coordinate stop (reduce/expand by index).
    basis : ndarray, shape (N, m)
        T, z = offset + T q.
    offset : ndarray, shape (N,)
        z_p.
    force_row : ndarray, shape (a, 2m)
    force_harmonic : ndarray, complex, shape (a,)
    force_constant : ndarray, shape (a,)
    modal_row : ndarray, complex, shape (a, 2m)
        force_row · V_r.
    modal_harmonic : ndarray, complex, shape (a,)
        force_harmonic + force_row · S_r.
    modal_constant : ndarray, shape (a,)
        force_constant + force_row · s_c.
    gap_modal : ndarray, complex, shape (k, 2m)
    gap_harmonic : ndarray, complex, shape (k,)
    gap_constant : ndarray, shape (k,)
    """

    flight: FlightRecord
    active: np.ndarray
    sides: np.ndarray
    keep: np.ndarray
    by_coordinate: int
    basis: np.ndarray
    offset: np.ndarray
    force_row: np.ndarray
    force_harmonic: np.ndarray
    force_constant: np.ndarray
    modal_row: np.ndarray
    modal_harmonic: np.ndarray
    modal_constant: np.ndarray
    gap_modal: np.ndarray
    gap_harmonic: np.ndarray
    gap_constant: np.ndarray


class ModelRecord(NamedTuple):
    """The compiled model for the event loop and the dense-output kernel (a kernel record).

    Attributes
    ----------
    flight : FlightRecord
        Free flight of the whole system.
    constraints : ConstraintRecord
        Gap functions, stops and impact laws.
    """

    flight: FlightRecord
    constraints: ConstraintRecord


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
        +1 upper, −1 lower.
    constraint : ndarray of int64, shape (C,)
        Which constraint.
    position, velocity_before, velocity_after : ndarray, shape (C, N)
    """

    time: np.ndarray
    stop: np.ndarray
    constraint: np.ndarray
    position: np.ndarray
    velocity_before: np.ndarray
    velocity_after: np.ndarray


class SegmentLog(NamedTuple):
    """Start time, motion (−1 free, else the held record's position) and state of each
    piece of motion (a kernel record).

    Attributes
    ----------
    time : ndarray, shape (C,)
    held : ndarray of int64, shape (C,)
    state : ndarray, shape (C, 2N)
    """

    time: np.ndarray
    held: np.ndarray
    state: np.ndarray


def _plain(record) -> tuple:
    """``record`` with every nested named tuple turned into a plain tuple (same order)."""
    return tuple(_plain(v) if isinstance(v, tuple) else v for v in record)


@nb.njit(cache=True, inline="always")
def _model_view(p):
    """The :class:`ModelRecord` that ``p`` = _plain(record) came from (costs nothing)."""
    return ModelRecord(FlightRecord(*p[0]), ConstraintRecord(*p[1]))


def _c(a, dtype) -> np.ndarray:
    # Writable and C-contiguous: every held record must have the same numba type.
    return np.array(a, dtype=dtype, order="C", copy=True)


def _flight_record(fm: FlightModel | None, omega: float) -> FlightRecord:
    if fm is None:
        z = np.zeros(0, complex)
        return FlightRecord(z, np.zeros((0, 0), complex), np.zeros((0, 0), complex), z.copy(),
                            np.zeros(0), float(omega), np.zeros(0, np.int64), np.zeros(0))
    half, half_w = _conjugate_halves(fm.lam)
    return FlightRecord(_c(fm.lam, complex), _c(fm.vec, complex), _c(fm.vec_inv, complex),
                        _c(fm.harmonic, complex), _c(fm.constant, float), float(omega),
                        _c(half, np.int64), _c(half_w, float))


def _gap_rows(system: LinearSystem, basis: np.ndarray, offset: np.ndarray, fm):
    """g_i along a flight of q with z = offset + basis q: (modal rows, harmonic, constant).

    A coordinate stop's row is the flight's own row (so the free flight's gap is z_j's
    closed form exactly as for a single stop)."""
    k = system.n_constraints
    mm = basis.shape[1]
    if fm is None:
        return np.zeros((k, 0), complex), np.zeros(k, complex), np.array(
            [float(c.normal @ offset) for c in system.constraints])
    rows = np.zeros((k, 2 * mm), complex)
    harm = np.zeros(k, complex)
    const = np.zeros(k)
    for i, c in enumerate(system.constraints):
        ct = c.normal @ basis
        nz = np.flatnonzero(ct)
        if nz.size == 1 and ct[nz[0]] == 1.0 and not np.any(c.normal * offset):
            q = int(nz[0])
            rows[i] = fm.vec[q]
            harm[i] = fm.harmonic[q]
            const[i] = fm.constant[q]
        else:
            rows[i] = ct @ fm.vec[:mm]
            harm[i] = ct @ fm.harmonic[:mm]
            const[i] = ct @ fm.constant[:mm] + c.normal @ offset
    return rows, harm, const


def _kernel_records(system: LinearSystem, fm: FlightModel) -> ModelRecord:
    n, k = system.ndof, system.n_constraints
    cons = system.constraints
    gm, gh, gc = _gap_rows(system, np.eye(n), np.zeros(n), fm)
    return ModelRecord(
        flight=_flight_record(fm, fm.omega),
        constraints=ConstraintRecord(
            normal=_c(np.array([c.normal for c in cons]).reshape(k, n), float),
            lower=_c([c.lower for c in cons], float),
            upper=_c([c.upper for c in cons], float),
            restitution=_c([c.restitution for c in cons], float),
            direction=_c(np.array([c.direction for c in cons]).reshape(k, n), float),
            coordinate=_c([c.coordinate for c in cons], np.int64),
            gap_modal=_c(gm, complex), gap_harmonic=_c(gh, complex),
            gap_constant=_c(gc, float),
        ),
    )


def _held_record(system: LinearSystem, held: HeldModel, sides) -> HeldRecord:
    fm = held.flight
    a = len(held.active)
    row = held.force_row
    if fm is None:
        row_v = np.zeros((a, 0), complex)
        p_f = held.force_harmonic.astype(complex)
        c_f = held.force_constant.astype(float)
    else:
        # λ along the held motion as an exponential sum: d = (row·V_r) w_r,
        # p = fh + row·S_r, c = fc + row·s_c.
        row_v = np.array([row[i] @ fm.vec for i in range(a)])
        p_f = np.array([held.force_harmonic[i] + complex(row[i] @ fm.harmonic)
                        for i in range(a)])
        c_f = np.array([held.force_constant[i] + float(row[i] @ fm.constant)
                        for i in range(a)])
    gm, gh, gc = _gap_rows(system, held.basis, held.offset, fm)
    keep = held.keep if held.keep is not None else np.zeros(0, np.int64)
    return HeldRecord(
        flight=_flight_record(fm, system.omega),
        active=_c(held.active, np.int64), sides=_c(sides, np.int64), keep=_c(keep, np.int64),
        by_coordinate=int(held.keep is not None), basis=_c(held.basis, float),
        offset=_c(held.offset, float), force_row=_c(row, float),
        force_harmonic=_c(held.force_harmonic, complex),
        force_constant=_c(held.force_constant, float), modal_row=_c(row_v, complex),
        modal_harmonic=_c(p_f, complex), modal_constant=_c(c_f, float),
        gap_modal=_c(gm, complex), gap_harmonic=_c(gh, complex), gap_constant=_c(gc, float),
    )


def _placeholder_held() -> HeldRecord:
    z1c, z2c = np.zeros(0, complex), np.zeros((0, 0), complex)
    z1, z2, zi = np.zeros(0), np.zeros((0, 0)), np.zeros(0, np.int64)
    return HeldRecord(FlightRecord(z1c, z2c, z2c.copy(), z1c.copy(), z1, 0.0, zi, z1.copy()),
                      zi.copy(), zi.copy(), zi.copy(), 0, z2, z1.copy(), z2.copy(),
                      z1c.copy(), z1.copy(), z2c.copy(), z1c.copy(), z1.copy(), z2c.copy(),
                      z1c.copy(), z1.copy())


_HELD_TYPE = nb.typeof(_placeholder_held())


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
def _coeffs(vinv, harm, const, omega, t, s, half, w, rel):
    """w = V⁻¹ (s − s_p(t)): modal coefficients of the flight through (t, s).

    Only the entries ``half`` are computed: the others are their complex conjugates and
    are never read (see :func:`_conjugate_halves`). ``rel`` (length ≥ len(s)) is scratch.
    """
    ph = np.exp(1j * omega * t)
    n2 = s.shape[0]
    # s − s_p(t) once, not once per mode (the same values: the result is unchanged), in the
    # caller's scratch (an allocation per event costs as much as this loop for small N).
    for i in range(n2):
        rel[i] = s[i] - ((harm[i] * ph).real + const[i])
    for kh in range(half.shape[0]):
        k = half[kh]
        acc = 0j
        for i in range(n2):
            acc += vinv[k, i] * rel[i]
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


@nb.njit(cache=True, inline="always")
def _modal_sum(row, half, half_w, w, d):
    """d = the exponential-sum coefficients of row · (flight with coefficients w)."""
    for k in range(half.shape[0]):
        d[k] = half_w[k] * row[half[k]] * w[half[k]]


# Rebound speeds above this are never below the round-off floor of the gap (the floor is at
# most ~1e-10 and the gap acceleration ~1e3 in the package's dimensionless units), so the
# modal test below is skipped for them.
_UNRESOLVED_SPEED = 1e-3


@nb.njit(cache=True)
def _apex_unresolved(lam, vinv, harm, const, omega, t, s, half, half_w, row, gh, gc, side, v,
                     w, rel):
    """True when a rebound at gap speed ``v`` off stop ``side`` rises less than the round-off
    floor of the gap before the flight (through (t, s)) turns it back onto the stop.

    The apex height is v²/2a with a = side·g'' the gap's acceleration into the stop; the
    floor is the crossing search's (1e-13 + 8e-16·Σ|terms| + 4.5e-16·|t|·Σ|λ·terms|). Such a
    flight cannot be resolved: its next impact is decided by round-off, and the chatter it
    starts goes on at speeds √(2a·floor) without decaying (seen at 2–9e-6, above the default
    ``stick_velocity``, for 10⁴–10⁵ impacts per period). It is treated as a rebound too
    slow to fly: held if the stop forces hold it.
    """
    if v > _UNRESOLVED_SPEED:
        return False
    _coeffs(vinv, harm, const, omega, t, s, half, w, rel)
    zp = gh * np.exp(1j * omega * t)
    g2 = -omega * omega * zp.real
    m1 = abs(gh) * omega
    mag = abs(gh) + abs(gc)
    for kh in range(half.shape[0]):
        k = half[kh]
        d = half_w[kh] * row[k] * w[k]
        lk = lam[k]
        g2 += (lk * lk * d).real
        m1 += abs(lk) * abs(d)
        mag += abs(d)
    push = side * g2
    floor = 1e-13 + 8e-16 * mag + 4.5e-16 * abs(t) * m1
    return push > 0.0 and v * v <= 2.0 * push * floor


@nb.njit(cache=True)
def _reduce(by_coordinate, keep, basis, s, n, r):
    """Reduced state r = (q, q') of the full state s on the held stops (a held record's
    ``by_coordinate``, ``keep``, ``basis``)."""
    m = r.shape[0] // 2
    if by_coordinate == 1:
        for i in range(m):
            r[i] = s[keep[i]]
            r[m + i] = s[n + keep[i]]
    else:
        t = basis
        for i in range(m):
            a = 0.0
            b = 0.0
            for q in range(n):
                a += t[q, i] * s[q]
                b += t[q, i] * s[n + q]
            r[i] = a
            r[m + i] = b


@nb.njit(cache=True)
def _expand(by_coordinate, keep, basis, offset, r, n, s):
    """Full state s of the reduced state r (held gaps exactly on their stops)."""
    m = r.shape[0] // 2
    off = offset
    if by_coordinate == 1:
        for q in range(n):
            s[q] = off[q]
            s[n + q] = 0.0
        for i in range(m):
            s[keep[i]] = r[i]
            s[n + keep[i]] = r[m + i]
    else:
        t = basis
        for q in range(n):
            a = off[q]
            b = 0.0
            for i in range(m):
                a += t[q, i] * r[i]
                b += t[q, i] * r[m + i]
            s[q] = a
            s[n + q] = b


@nb.njit(cache=True, inline="always")
def _gap(coord, c, i, z, n, off):
    """c_i · z (z = s[off:off+n]); exact for a coordinate stop (``coord`` = the
    constraints' coordinates, ``c`` their normals)."""
    j = coord[i]
    if j >= 0:
        return z[off + j]
    acc = 0.0
    for q in range(n):
        acc += c[i, q] * z[off + q]
    return acc


@nb.njit(cache=True, inline="always")
def _snap(coord, c, u, i, s, n, value):
    """Put gap i exactly on ``value`` (along U_i; a coordinate stop is set directly)."""
    j = coord[i]
    if j >= 0:
        s[j] = value
        return
    dz = value - _gap(coord, c, i, s, n, 0)
    for q in range(n):
        s[q] += dz * u[i, q]


@nb.njit(cache=True)
def _onto_stops(coord, c, u, idx, nidx, values, src, dst, n):
    """dst = src placed on the stops ``idx[:nidx]`` at rest relative to them: the residual
    gap velocities are removed along the impact directions U (a plastic impact, momentum-
    consistent for the default U)."""
    for q in range(2 * n):
        dst[q] = src[q]
    if nidx == 1:
        i = idx[0]
        vj = _gap(coord, c, i, src, n, n)
        for q in range(n):
            dst[n + q] -= vj * u[i, q]
        j = coord[i]
        if j >= 0:
            dst[j] = values[0]
            dst[n + j] = 0.0
        else:
            _snap(coord, c, u, i, dst, n, values[0])
        return
    # Several at once: (C U) α = C z' removes every gap velocity together.
    w = np.empty((nidx, nidx))
    rv = np.empty(nidx)
    rz = np.empty(nidx)
    for a in range(nidx):
        ia = idx[a]
        rv[a] = _gap(coord, c, ia, src, n, n)
        rz[a] = _gap(coord, c, ia, src, n, 0) - values[a]
        for b in range(nidx):
            acc = 0.0
            for q in range(n):
                acc += c[ia, q] * u[idx[b], q]
            w[a, b] = acc
    av = np.linalg.solve(w, rv)
    az = np.linalg.solve(w, rz)
    for b in range(nidx):
        for q in range(n):
            dst[n + q] -= av[b] * u[idx[b], q]
            dst[q] -= az[b] * u[idx[b], q]
    for a in range(nidx):
        j = coord[idx[a]]
        if j >= 0:
            dst[j] = values[a]
            dst[n + j] = 0.0


@nb.njit(cache=True)
def _lcp(w, q, p, tol):
    """p ≥ 0 with y = q + W p ≥ 0 and p·y = 0 (Murty's least-index principal pivoting).

    W is a P-matrix (C U with U the impact directions: a positive diagonal times an SPD
    matrix for the momentum-consistent law), so the solution is unique and the pivoting
    ends; ``tol`` absorbs round-off in the sign tests. Returns False if it did not end in
    2^k pivots (never expected)."""
    k = q.shape[0]
    inb = np.zeros(k, np.bool_)
    for _it in range(1 << min(k, 20)):
        nb_ = 0
        for i in range(k):
            if inb[i]:
                nb_ += 1
        for i in range(k):
            p[i] = 0.0
        if nb_ > 0:
            idx = np.empty(nb_, np.int64)
            c = 0
            for i in range(k):
                if inb[i]:
                    idx[c] = i
                    c += 1
            wb = np.empty((nb_, nb_))
            qb = np.empty(nb_)
            for a in range(nb_):
                qb[a] = -q[idx[a]]
                for b in range(nb_):
                    wb[a, b] = w[idx[a], idx[b]]
            pb = np.linalg.solve(wb, qb)
            for a in range(nb_):
                p[idx[a]] = pb[a]
        flip = -1
        for i in range(k):
            if inb[i]:
                if p[i] < -tol:
                    flip = i
                    break
            else:
                y = q[i]
                for b in range(k):
                    y += w[i, b] * p[b]
                if y < -tol:
                    flip = i
                    break
        if flip < 0:
            for i in range(k):
                if p[i] < 0.0:
                    p[i] = 0.0
            return True
        inb[flip] = not inb[flip]
    return False


@nb.njit(cache=True)
def _impact_set(coord, c, u, idx, sides, rest, nidx, s, n, p):
    """Resolve a simultaneous impact on the constraints ``idx[:nidx]`` (held ones take part
    with e = 0) by the Newton-type LCP; s's velocities are updated in place, p gets the
    impulses (≥ 0, along the admissible direction of each).

    With v = −side·(c·z') (positive = separating), z'⁺ = z'⁻ + Σ_b (−side_b U_b) p_b, so
    v⁺ = v⁻ + W p with W_ab = side_a side_b c_a·U_b; the law is
    v⁺ + E v⁻ ≥ 0 ⊥ p ≥ 0 (Moreau's impact law with Newton restitution)."""
    w = np.empty((nidx, nidx))
    q = np.empty(nidx)
    for a in range(nidx):
        ia = idx[a]
        v = -sides[a] * _gap(coord, c, ia, s, n, n)
        q[a] = (1.0 + rest[a]) * v
        for b in range(nidx):
            acc = 0.0
            for qq in range(n):
                acc += c[ia, qq] * u[idx[b], qq]
            w[a, b] = sides[a] * sides[b] * acc
    scale = 1e-14
    for a in range(nidx):
        scale = max(scale, abs(q[a]) * 1e-13)
    ok = _lcp(w, q, p, scale)
    for b in range(nidx):
        for qq in range(n):
            s[n + qq] -= sides[b] * p[b] * u[idx[b], qq]
    return ok


@nb.njit(cache=True, inline="always")
def _log_segment(seg_t, seg_h, seg_s, n_seg, t, held, s):
    """Record the start of a new piece of motion; returns the new segment count."""
    seg_t[n_seg] = t
    seg_h[n_seg] = held
    seg_s[n_seg, :] = s
    return n_seg + 1


@nb.njit(cache=True)
def _force_now(fh, fc, row, a, omega, t, r):
    """λ_a at time t for the reduced state r (Appendix, Eq. 17; a held record's
    ``force_harmonic``, ``force_constant``, ``force_row``)."""
    acc = (fh[a] * np.exp(1j * omega * t)).real + fc[a]
    for i in range(r.shape[0]):
        acc += row[a, i] * r[i]
    return acc


@nb.njit(cache=True)
def _far_from_stops(d, lam, p, omega, c, t, h, lo, hi):
    """True when the gap g (coefficients as for ``first_crossing_kernel``, referred to t)
    provably stays strictly between ``lo`` and ``hi`` on [t, t + h]:
    |g(t+s) − g(t)| ≤ |g'(t)| s + B₂ s²/2, B₂ = Σ|d||λ|² (× e^{Re λ h} for a round-off
    positive Re λ) + |p|ω². It spares the search of a constraint far from its stops over a
    short window (with many constraints most are, up to the first event)."""
    zp = p * np.exp(1j * omega * t)
    g = zp.real + c
    g1 = (1j * omega * zp).real
    b2 = (abs(p.real) + abs(p.imag)) * omega * omega
    for k in range(d.shape[0]):
        dk = d[k]
        lk = lam[k]
        g += dk.real
        g1 += (lk * dk).real
        za = abs(dk.real) + abs(dk.imag)
        if lk.real > 0.0:
            za *= np.exp(lk.real * h)
        b2 += (lk.real * lk.real + lk.imag * lk.imag) * za
    reach = abs(g1) * h + 0.5 * b2 * h * h
    margin = 1e-9 * (1.0 + abs(g) + reach)
    return hi - g > reach + margin and g - lo > reach + margin


@nb.njit(cache=True)
def _search_order(coord, c, lo, hi, s, n, est, order):
    """Constraints in the order of a straight-line estimate of when each reaches a stop.

    The search of each constraint ends at the earliest crossing found so far, so searching
    the likely first one first makes the others' searches short (the result does not depend
    on the order: every constraint is searched up to the first event)."""
    k = lo.shape[0]
    for i in range(k):
        g = _gap(coord, c, i, s, n, 0)
        v = _gap(coord, c, i, s, n, n)
        if v > 0.0:
            est[i] = (hi[i] - g) / v
        elif v < 0.0:
            est[i] = (lo[i] - g) / v
        else:
            est[i] = np.inf
        if est[i] <= 0.0:
            est[i] = np.inf  # on the stop and leaving it: the other side is far
    for i in range(k):
        order[i] = i
    for i in range(1, k):
        x = order[i]
        j = i - 1
        while j >= 0 and est[order[j]] > est[x]:
            order[j + 1] = order[j]
            j -= 1
        order[j + 1] = x


@nb.njit(cache=True)
def _join_at_stops(coord, c, lo, hi, modes, s, n, imp, side, n_hit):
    """Add to the impact set every other free constraint that is, at this instant, on a
    stop (to 1e-12) and moving into it: a slow approach is placed in time only to
    round-off/|speed|, so two gaps of a symmetric state can cross 1e-11 apart and must
    still impact together. Returns the new count."""
    k = lo.shape[0]
    for i in range(k):
        if modes[i] != 0:
            continue
        seen = False
        for a in range(n_hit):
            if imp[a] == i:
                seen = True
        if seen:
            continue
        g = _gap(coord, c, i, s, n, 0)
        v = _gap(coord, c, i, s, n, n)
        if v > 0.0 and hi[i] < np.inf and hi[i] - g <= 1e-12 * (1.0 + abs(hi[i])):
            imp[n_hit] = i
            side[n_hit] = 1
            n_hit += 1
        elif v < 0.0 and lo[i] > -np.inf and g - lo[i] <= 1e-12 * (1.0 + abs(lo[i])):
            imp[n_hit] = i
            side[n_hit] = -1
            n_hit += 1
    return n_hit


@nb.njit(cache=True)
def _key(modes, k):
    mask = 0
    up = 0
    for i in range(k):
        if modes[i] != 0:
            mask |= 1 << i
            if modes[i] == 1:
                up |= 1 << i
    return (np.int64(mask), np.int64(up))


@nb.njit(cache=True)
def _lookup(index, modes, k, need):
    """Position of the held record for ``modes`` (−1: free), or −2 with ``need`` set to its
    key when it has not been built yet (the kernel then returns to have it built)."""
    key = _key(modes, k)
    if key[0] == 0:
        return -1
    if key in index:
        return index[key]
    need[0] = key[0]
    need[1] = key[1]
    return -2


# Constraints whose crossings fall within this time of the first one (local τ) impact
# together (a simultaneous impact); the crossing search polishes each to ≤ 1e-12.
SIMULTANEOUS_TOL = 1e-11

_R_NEED = 5


@nb.njit(cache=True)
def _run_kernel(model, held, index, limits, s, clock, modes, departs, need, impacts, segments):
    """Advance the hybrid motion; returns (n_impacts, n_segments, steps, reason).

    ``model`` is a :class:`ModelRecord` (as ``_plain(record)``), ``held`` the typed List of
    :class:`HeldRecord` with ``index`` (key → position), ``limits`` a :class:`Limits`; the
    impacts and segment starts are written into ``impacts`` (:class:`ImpactLog`) and
    ``segments`` (:class:`SegmentLog`). ``s`` (full state), ``clock`` = [t_local, t_offset],
    ``modes`` (per constraint 0 free, ±1 held at upper/lower) and ``departs`` (±1 when a
    free flight starts exactly at that stop) are updated in place so a later call continues
    exactly where this one stopped. A held motion that has not been built yet ends the call
    with reason ``_R_NEED`` and its key in ``need``, before anything of the event that needs
    it is changed: the caller builds it and calls again, and the event is found anew.

    The dynamics run on a local time t_local = τ − t_offset, with t_offset a multiple of
    64 forcing periods (the forcing is periodic, so nothing changes but the precision):
    near τ ~ 10⁶ an absolute time carries only ~1e-10 of resolution, and snapping the
    stop coordinate at such a time would leak energy systematically.
    """
    # The records, read once into the names of the formulas (a record field read inside a
    # loop, or a record unpacked by a helper per event, costs numba a reference-count round
    # trip per array).
    model = _model_view(model)
    limits = Limits(*limits)
    impacts = ImpactLog(*impacts)
    segments = SegmentLog(*segments)
    fl, cons = model.flight, model.constraints
    lam, vec, vinv, harm, const = fl.lam, fl.vec, fl.vec_inv, fl.harmonic, fl.constant
    omega, half, half_w = fl.omega, fl.half, fl.half_weight
    lo_, hi_, e_, u_ = cons.lower, cons.upper, cons.restitution, cons.direction
    coord, nrm = cons.coordinate, cons.normal
    g_mod, g_harm, g_const = cons.gap_modal, cons.gap_harmonic, cons.gap_constant
    stick_velocity, t_end = limits.stick_velocity, limits.t_end
    max_impacts, max_steps = limits.max_impacts, limits.max_steps
    imp_t, imp_stop, imp_con, imp_z = impacts.time, impacts.stop, impacts.constraint, \
        impacts.position
    imp_vb, imp_va = impacts.velocity_before, impacts.velocity_after
    seg_t, seg_h, seg_s = segments.time, segments.held, segments.state
    n = s.shape[0] // 2
    n2 = 2 * n
    k = lo_.shape[0]
    window = _WINDOW_PERIODS * 2.0 * np.pi / omega
    t_shift = _WINDOW_PERIODS * 2.0 * np.pi / omega
    t = clock[0]
    toff = clock[1]
    t_end = t_end - toff
    w = np.empty(n2, np.complex128)
    nh = half.shape[0]
    d = np.empty(max(nh, n2), np.complex128)
    d_free = np.empty(nh, np.complex128)
    lam_h = np.empty(nh, np.complex128)
    for q in range(nh):
        lam_h[q] = lam[half[q]]
    wr = np.empty(n2, np.complex128)
    w3 = np.empty(n2, np.complex128)
    rel = np.empty(n2)
    lam_rh = np.empty(n2, np.complex128)
    r = np.empty(n2)
    r2 = np.empty(n2)
    s2 = np.empty(n2)
    s3 = np.empty(n2)
    s4 = np.empty(n2)
    # per-event scratch (at most k constraints take part in one event)
    ev_i = np.empty(k + 1, np.int64)
    ev_code = np.empty(k + 1, np.int64)
    ev_t = np.empty(k + 1)
    part = np.empty(k + 1, np.int64)
    part_side = np.empty(k + 1, np.int64)
    part_e = np.empty(k + 1)
    part_sd = np.empty(k + 1, np.int64)
    imp = np.empty(k + 1, np.int64)
    vals = np.empty(k + 1)
    pimp = np.empty(k + 1)
    new_modes = np.empty(k, np.int8)
    est = np.empty(k)
    order = np.arange(k)
    n_imp = 0
    n_seg = 0
    steps = 0
    stall = 0
    t_last = -np.inf
    cap_imp = imp_t.shape[0]
    cap_seg = seg_t.shape[0]
    reason = _R_TEND
    cur = _lookup(index, modes, k, need)
    if cur == -2:
        return 0, 0, 0, _R_NEED
    while True:
        if n_imp >= max_impacts:
            reason = _R_IMPACTS
            break
        if n_imp + k > cap_imp or n_seg + 2 > cap_seg:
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
        t_win = min(t_end, t + window)
        if cur == -1:
            # ---- free flight: the first gap to reach a stop ----------------------------
            _coeffs(vinv, harm, const, omega, t, s, half, w, rel)
            # A finite search window keeps the growth allowance of the derivative bound
            # (for round-off-positive Re λ) finite; reaching it just restarts the flight.
            n_ev = 0
            best = t_win
            lim = t_win
            if k > 1:
                _search_order(coord, nrm, lo_, hi_, s, n, est, order)
            for oi in range(k):
                i = order[oi]
                for q in range(nh):
                    d_free[q] = half_w[q] * g_mod[i, half[q]] * w[half[q]]
                if k > 1 and departs[i] == 0 and _far_from_stops(
                        d_free, lam_h, g_harm[i], omega, g_const[i], t, lim - t, lo_[i],
                        hi_[i]):
                    continue
                tc, code, st = first_crossing_kernel(
                    d_free, lam_h, g_harm[i], omega, g_const[i], t, lim, lo_[i], hi_[i],
                    departs[i], MAX_STEPS
                )
                steps += st + 1
                if code == EXIT_NONE:
                    continue
                tc = t if code == EXIT_STICK else max(tc, t)
                if code == EXIT_STEPS:
                    # the step budget of a search ran out (never expected): restart there
                    if tc < best:
                        best = tc
                        lim = min(t_win, best)
                    continue
                ev_i[n_ev] = i
                ev_code[n_ev] = code
                ev_t[n_ev] = tc
                n_ev += 1
                if tc < best:
                    best = tc
                    lim = min(t_win, best + SIMULTANEOUS_TOL)
            n_now = 0
            for a in range(n_ev):
                if ev_t[a] <= best + SIMULTANEOUS_TOL:
                    n_now += 1
            if n_now == 0:
                _state_at(lam, vec, harm, const, omega, t, w, best, half, half_w, s)
                t = best
                for i in range(k):
                    departs[i] = 0
                if t >= t_end:
                    reason = _R_TEND
                    break
                continue
            # the events at the first instant
            n_stick = 0
            n_hit = 0
            for a in range(n_ev):
                if ev_t[a] > best + SIMULTANEOUS_TOL:
                    continue
                c_ = ev_code[a]
                if c_ == EXIT_STICK:
                    part[n_stick] = ev_i[a]
                    n_stick += 1
                else:
                    imp[n_hit] = ev_i[a]
                    part_side[n_hit] = 1 if c_ == EXIT_UPPER else -1
                    n_hit += 1
            if n_stick > 0:
                # At a stop, at rest relative to it, and pushed onto it: hold.
                for i in range(k):
                    new_modes[i] = modes[i]
                for a in range(n_stick):
                    new_modes[part[a]] = departs[part[a]]
                nxt = _lookup(index, new_modes, k, need)
                if nxt == -2:
                    reason = _R_NEED
                    break
                for a in range(n_stick):
                    i = part[a]
                    vals[a] = hi_[i] if departs[i] == 1 else lo_[i]
                _onto_stops(coord, nrm, u_, part, n_stick, vals, s, s2, n)
                s[:] = s2
                for a in range(n_stick):
                    departs[part[a]] = 0
                for i in range(k):
                    modes[i] = new_modes[i]
                cur = nxt
                stall = stall + 1 if t == t_last else 0
                t_last = t
                n_seg = _log_segment(seg_t, seg_h, seg_s, n_seg, t + toff, cur, s)
                continue
            tc = best
            _state_at(lam, vec, harm, const, omega, t, w, tc, half, half_w, s2)
            if k > 1:
                n_hit = _join_at_stops(coord, nrm, lo_, hi_, modes, s2, n, imp, part_side,
                                       n_hit)
            # A hop: back at the stop it left while still moving away from it (height
            # v²/2|a| below the round-off floor of the gap, so the search cannot resolve it;
            # with large modal amplitudes this happens at rebound speeds above
            # ``stick_velocity``). The rest of the chatter sequence is unresolvable too:
            # end it by holding, as for small rebounds. (Recording a zero-impulse "impact"
            # here and departing again repeats forever.)
            n_hop = 0
            for a in range(n_hit):
                i = imp[a]
                sd = part_side[a]
                if sd == departs[i] and sd * _gap(coord, nrm, i, s2, n, n) < 0.0:
                    part[n_hop] = i
                    part_sd[n_hop] = sd
                    vals[n_hop] = hi_[i] if sd == 1 else lo_[i]
                    n_hop += 1
            if n_hop > 0:
                for i in range(k):
                    new_modes[i] = modes[i]
                for a in range(n_hop):
                    new_modes[part[a]] = part_sd[a]
                nxt = _lookup(index, new_modes, k, need)
                if nxt == -2:
                    reason = _R_NEED
                    break
                _onto_stops(coord, nrm, u_, part, n_hop, vals, s2, s, n)
                if tc > t:
                    for i in range(k):
                        departs[i] = 0
                t = tc
                for a in range(n_hop):
                    departs[part[a]] = 0
                for i in range(k):
                    modes[i] = new_modes[i]
                cur = nxt
                stall = stall + 1 if t == t_last else 0
                t_last = t
                n_seg = _log_segment(seg_t, seg_h, seg_s, n_seg, t + toff, cur, s)
                continue
            for a in range(n_hit):
                i = imp[a]
                _snap(coord, nrm, u_, i, s2, n, hi_[i] if part_side[a] == 1 else lo_[i])
            for q in range(n2):
                s3[q] = s2[q]
            if n_hit == 1:
                i = imp[0]
                side = part_side[0]
                vj = _gap(coord, nrm, i, s2, n, n)
                # Only an approaching velocity gives an impulse (a graze found with the
                # velocity already reversed by round-off is a zero-velocity contact).
                vin = max(vj, 0.0) if side == 1 else min(vj, 0.0)
                ei = e_[i]
                for q in range(n):
                    s2[n + q] -= (1.0 + ei) * vin * u_[i, q]
            else:
                for a in range(n_hit):
                    part_e[a] = e_[imp[a]]
                _impact_set(coord, nrm, u_, imp, part_side, part_e, n_hit, s2, n, pimp)
            # End of a chatter sequence? Hold the constraints whose rebound is tiny if their
            # stop force (with the others held) pushes them onto the stop.
            n_slow = 0
            for a in range(n_hit):
                i = imp[a]
                vr = abs(_gap(coord, nrm, i, s2, n, n))
                if vr <= stick_velocity or (vr <= _UNRESOLVED_SPEED and _apex_unresolved(
                        lam, vinv, harm, const, omega, tc, s2, half, half_w, g_mod[i],
                        g_harm[i], g_const[i], part_side[a], vr, w3, rel)):
                    part[n_slow] = i
                    part_sd[n_slow] = part_side[a]
                    vals[n_slow] = hi_[i] if part_side[a] == 1 else lo_[i]
                    n_slow += 1
            hold = -1
            if n_slow > 0:
                for i in range(k):
                    new_modes[i] = modes[i]
                for a in range(n_slow):
                    new_modes[part[a]] = part_sd[a]
                nxt = _lookup(index, new_modes, k, need)
                if nxt == -2:
                    reason = _R_NEED
                    break
                h = held[nxt]
                _onto_stops(coord, nrm, u_, part, n_slow, vals, s2, s4, n)
                mr = h.flight.lam.shape[0]
                _reduce(h.by_coordinate, h.keep, h.basis, s4, n, r[:mr])
                ok = True
                for a in range(h.active.shape[0]):
                    if h.sides[a] * _force_now(h.force_harmonic, h.force_constant, h.force_row,
                                               a, omega, tc, r[:mr]) > 0.0:
                        ok = False
                if ok:
                    hold = nxt
            for a in range(n_hit):
                imp_t[n_imp] = tc + toff
                imp_stop[n_imp] = part_side[a]
                imp_con[n_imp] = imp[a]
                for q in range(n):
                    imp_z[n_imp, q] = s3[q]
                    imp_vb[n_imp, q] = s3[n + q]
                    imp_va[n_imp, q] = s2[n + q]
                n_imp += 1
            stall = stall + 1 if tc == t_last else 0
            t_last = tc
            if tc > t:
                for i in range(k):
                    departs[i] = 0
            t = tc
            for a in range(n_hit):
                departs[imp[a]] = part_side[a]
            if hold >= 0:
                s[:] = s4
                for i in range(k):
                    modes[i] = new_modes[i]
                for a in range(n_slow):
                    departs[part[a]] = 0
                cur = hold
            else:
                s[:] = s2
            n_seg = _log_segment(seg_t, seg_h, seg_s, n_seg, t + toff, cur, s)
        else:
            # ---- some constraints held: follow their stop forces until one reaches 0, and
            # the free gaps until one reaches a stop ------------------------------------
            h = held[cur]
            flr = h.flight
            lam_r, v_r, vi_r, s_r, sc = flr.lam, flr.vec, flr.vec_inv, flr.harmonic, \
                flr.constant
            half_r, half_rw = flr.half, flr.half_weight
            h_active, h_sides, h_keep, h_bycoord = h.active, h.sides, h.keep, h.by_coordinate
            h_basis, h_offset = h.basis, h.offset
            h_mrow, h_mharm, h_mconst = h.modal_row, h.modal_harmonic, h.modal_constant
            h_gmod, h_gharm, h_gconst = h.gap_modal, h.gap_harmonic, h.gap_constant
            m2 = lam_r.shape[0]
            nhr = half_r.shape[0]
            for q in range(nhr):
                lam_rh[q] = lam_r[half_r[q]]
            na = h_active.shape[0]
            _reduce(h_bycoord, h_keep, h_basis, s, n, r[:m2])
            if m2 > 0:
                _coeffs(vi_r, s_r, sc, omega, t, r[:m2], half_r, wr, rel)
            n_ev = 0
            best = t_win
            lim = t_win
            for a in range(na):
                side = h_sides[a]
                _modal_sum(h_mrow[a], half_r, half_rw, wr, d)
                pf = h_mharm[a]
                cf = h_mconst[a]
                fnow = (pf * np.exp(1j * omega * t)).real + cf
                mag = abs(pf) + abs(cf)
                for q in range(nhr):
                    fnow += d[q].real
                    mag += abs(d[q])
                tol_f = 1e-12 * (1.0 + mag)
                if side * fnow > tol_f:
                    tc = t
                    code = EXIT_STICK
                else:
                    dep = side if abs(fnow) <= tol_f else 0
                    # λ's zero level; moved just past the round-off band when hold ⇄
                    # release has already cycled at this instant (an exact tangency of λ:
                    # it touches zero and turns back into the holding region, and the free
                    # flight then sticks again at once). The hold is then advanced through
                    # the tangency to the next genuine sign change instead of cycling.
                    lev = 0.0
                    if stall >= 2 and t == t_last:
                        lev = 2.0 * tol_f * side
                        dep = 0
                    if side == 1:
                        tc, code, st = first_crossing_kernel(
                            d[:nhr], lam_rh[:nhr], pf, omega, cf, t, lim, -np.inf, lev, dep,
                            MAX_STEPS
                        )
                    else:
                        tc, code, st = first_crossing_kernel(
                            d[:nhr], lam_rh[:nhr], pf, omega, cf, t, lim, lev, np.inf, dep,
                            MAX_STEPS
                        )
                    steps += st + 1
                    if code == EXIT_NONE:
                        continue
                    if code == EXIT_STEPS:
                        if tc < best:
                            best = max(tc, t)
                            lim = min(t_win, best)
                        continue
                    # Cannot move into the holding region (EXIT_STICK): λ is about to
                    # change sign — a release now.
                    tc = t if code == EXIT_STICK else max(tc, t)
                ev_i[n_ev] = -1 - a  # a release of held slot a
                ev_code[n_ev] = 0
                ev_t[n_ev] = tc
                n_ev += 1
                if tc < best:
                    best = tc
                    lim = min(t_win, best + SIMULTANEOUS_TOL)
            if k > 1:
                _search_order(coord, nrm, lo_, hi_, s, n, est, order)
            for oi in range(k):
                i = order[oi]
                if modes[i] != 0:
                    continue
                _modal_sum(h_gmod[i], half_r, half_rw, wr, d)
                if departs[i] == 0 and _far_from_stops(
                        d[:nhr], lam_rh[:nhr], h_gharm[i], omega, h_gconst[i], t, lim - t,
                        lo_[i], hi_[i]):
                    continue
                tc, code, st = first_crossing_kernel(
                    d[:nhr], lam_rh[:nhr], h_gharm[i], omega, h_gconst[i], t,
                    lim, lo_[i], hi_[i], departs[i], MAX_STEPS
                )
                steps += st + 1
                if code == EXIT_NONE:
                    continue
                if code == EXIT_STEPS:
                    if tc < best:
                        best = max(tc, t)
                        lim = min(t_win, best)
                    continue
                tc = t if code == EXIT_STICK else max(tc, t)
                ev_i[n_ev] = i
                ev_code[n_ev] = code
                ev_t[n_ev] = tc
                n_ev += 1
                if tc < best:
                    best = tc
                    lim = min(t_win, best + SIMULTANEOUS_TOL)
            tc = best
            if m2 > 0:
                _state_at(lam_r, v_r, s_r, sc, omega, t, wr, tc, half_r, half_rw, r2[:m2])
            _expand(h_bycoord, h_keep, h_basis, h_offset, r2[:m2], n, s2)
            n_now = 0
            for a in range(n_ev):
                if ev_t[a] <= best + SIMULTANEOUS_TOL:
                    n_now += 1
            if n_now == 0:
                s[:] = s2
                t = tc
                for i in range(k):
                    departs[i] = 0
                if t >= t_end:
                    reason = _R_TEND
                    break
                continue
            # Releases first (the stop lets go), then sticks, then impacts, at this instant.
            for i in range(k):
                new_modes[i] = modes[i]
            n_rel = 0
            n_stick = 0
            n_hit = 0
            for a in range(n_ev):
                if ev_t[a] > best + SIMULTANEOUS_TOL:
                    continue
                if ev_i[a] < 0:
                    slot = -1 - ev_i[a]
                    new_modes[h_active[slot]] = 0
                    part[n_rel] = slot
                    n_rel += 1
            if n_rel == 0:
                for a in range(n_ev):
                    if ev_t[a] > best + SIMULTANEOUS_TOL or ev_i[a] < 0:
                        continue
                    i = ev_i[a]
                    if ev_code[a] == EXIT_STICK:
                        new_modes[i] = departs[i]
                        n_stick += 1
                    else:
                        imp[n_hit] = i
                        part_side[n_hit] = 1 if ev_code[a] == EXIT_UPPER else -1
                        n_hit += 1
            if n_rel > 0 or n_stick > 0:
                nxt = _lookup(index, new_modes, k, need)
                if nxt == -2:
                    reason = _R_NEED
                    break
                if tc > t:
                    for i in range(k):
                        departs[i] = 0
                t = tc
                s[:] = s2
                if n_rel > 0:
                    for a in range(n_rel):
                        departs[h_active[part[a]]] = h_sides[part[a]]
                else:
                    c_ = 0
                    for i in range(k):
                        if new_modes[i] != 0 and modes[i] == 0:
                            part[c_] = i
                            vals[c_] = hi_[i] if new_modes[i] == 1 else lo_[i]
                            departs[i] = 0
                            c_ += 1
                    _onto_stops(coord, nrm, u_, part, c_, vals, s2, s, n)
                for i in range(k):
                    modes[i] = new_modes[i]
                cur = nxt
                stall = stall + 1 if t == t_last else 0
                t_last = t
                n_seg = _log_segment(seg_t, seg_h, seg_s, n_seg, t + toff, cur, s)
                continue
            # Impacts of free constraints while the others are held: the held ones take
            # part in the impact with e = 0 and lift off if their impulse vanishes and
            # their gap then separates.
            n_hit = _join_at_stops(coord, nrm, lo_, hi_, modes, s2, n, imp, part_side, n_hit)
            for a in range(n_hit):
                i = imp[a]
                _snap(coord, nrm, u_, i, s2, n, hi_[i] if part_side[a] == 1 else lo_[i])
            for q in range(n2):
                s3[q] = s2[q]
            npart = n_hit
            for a in range(n_hit):
                part_e[a] = e_[imp[a]]
            for a in range(na):
                imp[npart] = h_active[a]
                part_side[npart] = h_sides[a]
                part_e[npart] = 0.0
                npart += 1
            _impact_set(coord, nrm, u_, imp, part_side, part_e, npart, s2, n, pimp)
            # A held constraint lifted off by the impulse leaves; one lifted off no faster
            # than ``stick_velocity`` is treated like a tiny rebound: it stays held if the
            # stop forces then hold it (else its tiny separation would be the start of a
            # chatter that trades places with the other constraints forever).
            n_slow = 0
            for a in range(n_hit, npart):
                i = imp[a]
                vsep = -part_side[a] * _gap(coord, nrm, i, s2, n, n)
                if pimp[a] <= 0.0 and vsep > 0.0:
                    if vsep <= stick_velocity:
                        n_slow += 1
                        pimp[a] = -1.0  # mark: held only if the forces hold
                    else:
                        new_modes[i] = 0
            for a in range(n_hit):
                i = imp[a]
                vr = abs(_gap(coord, nrm, i, s2, n, n))
                slow = vr <= stick_velocity
                if not slow and vr <= _UNRESOLVED_SPEED and m2 > 0:
                    _reduce(h_bycoord, h_keep, h_basis, s2, n, r2[:m2])
                    slow = _apex_unresolved(lam_r, vi_r, s_r, sc, omega, tc, r2[:m2], half_r,
                                            half_rw, h_gmod[i], h_gharm[i], h_gconst[i],
                                            part_side[a], vr, w3, rel)
                if slow:
                    new_modes[i] = np.int8(part_side[a])
                    n_slow += 1
            nxt = _lookup(index, new_modes, k, need)
            if nxt == -2:
                reason = _R_NEED
                break
            if n_slow > 0 and nxt >= 0:
                hh = held[nxt]
                c_ = 0
                for i in range(k):
                    if new_modes[i] != 0:
                        part[c_] = i
                        vals[c_] = hi_[i] if new_modes[i] == 1 else lo_[i]
                        c_ += 1
                _onto_stops(coord, nrm, u_, part, c_, vals, s2, r2, n)
                mr = hh.flight.lam.shape[0]
                _reduce(hh.by_coordinate, hh.keep, hh.basis, r2, n, r[:mr])
                ok = True
                for a in range(hh.active.shape[0]):
                    if hh.sides[a] * _force_now(hh.force_harmonic, hh.force_constant,
                                                hh.force_row, a, omega, tc, r[:mr]) > 0.0:
                        ok = False
                if not ok:
                    # not pushed on: those rebounds fly (and chatter on), and the slowly
                    # lifted constraints leave
                    for a in range(n_hit):
                        new_modes[imp[a]] = 0
                    for a in range(n_hit, npart):
                        if pimp[a] == -1.0:
                            new_modes[imp[a]] = 0
                    nxt = _lookup(index, new_modes, k, need)
                    if nxt == -2:
                        reason = _R_NEED
                        break
                else:
                    s2[:] = r2
            for a in range(n_hit):
                i = imp[a]
                imp_t[n_imp] = tc + toff
                imp_stop[n_imp] = part_side[a]
                imp_con[n_imp] = i
                for q in range(n):
                    imp_z[n_imp, q] = s3[q]
                    imp_vb[n_imp, q] = s3[n + q]
                    imp_va[n_imp, q] = s2[n + q]
                n_imp += 1
            stall = stall + 1 if tc == t_last else 0
            t_last = tc
            if tc > t:
                for i in range(k):
                    departs[i] = 0
            t = tc
            s[:] = s2
            for a in range(npart):
                i = imp[a]
                departs[i] = part_side[a] if new_modes[i] == 0 else 0
            for i in range(k):
                modes[i] = new_modes[i]
            cur = nxt
            n_seg = _log_segment(seg_t, seg_h, seg_s, n_seg, t + toff, cur, s)
    clock[0] = t
    clock[1] = toff
    return n_imp, n_seg, steps, reason


@nb.njit(cache=True)
def _dense_kernel(model, held, times, segments, out):
    """Exact states at sorted ``times`` from the segment log (free or held segments).

    ``model`` is a :class:`ModelRecord`, ``segments`` a :class:`SegmentLog` (each passed as
    ``_plain(record)``), ``held`` the typed List of :class:`HeldRecord`; ``out`` has shape
    (len(times), 2N).
    """
    model = _model_view(model)
    segments = SegmentLog(*segments)
    seg_t, seg_h, seg_s = segments.time, segments.held, segments.state
    fl = model.flight
    lam, vec, vinv, harm, const = fl.lam, fl.vec, fl.vec_inv, fl.harmonic, fl.constant
    omega, half, half_w = fl.omega, fl.half, fl.half_weight
    n2 = seg_s.shape[1]
    n = n2 // 2
    w = np.empty(n2, np.complex128)
    wr = np.empty(n2, np.complex128)
    r = np.empty(n2)
    r2 = np.empty(n2)
    row_s = np.empty(n2)
    rel = np.empty(n2)
    cur = -1
    nseg = seg_t.shape[0]
    k = 0
    for i in range(times.shape[0]):
        t = times[i]
        while k + 1 < nseg and seg_t[k + 1] <= t:
            k += 1
        hk = seg_h[k]
        if k != cur:
            cur = k
            row_s[:] = seg_s[k, :]
            if hk < 0:
                _coeffs(vinv, harm, const, omega, seg_t[k], row_s, half, w, rel)
            else:
                h = held[hk]
                m2 = h.flight.lam.shape[0]
                if m2 > 0:
                    _reduce(h.by_coordinate, h.keep, h.basis, row_s, n, r[:m2])
                    _coeffs(h.flight.vec_inv, h.flight.harmonic, h.flight.constant, omega,
                            seg_t[k], r[:m2], h.flight.half, wr, rel)
        if hk < 0:
            _state_at(lam, vec, harm, const, omega, seg_t[k], w, t, half, half_w, out[i])
        else:
            h = held[hk]
            fr = h.flight
            m2 = fr.lam.shape[0]
            if m2 > 0:
                _state_at(fr.lam, fr.vec, fr.harmonic, fr.constant, omega, seg_t[k], wr, t,
                          fr.half, fr.half_weight, r2[:m2])
            _expand(h.by_coordinate, h.keep, h.basis, h.offset, r2[:m2], n, out[i])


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
    impact_constraint : ndarray of int64, shape (K,)
        Which constraint (0 for a single-stop system). A simultaneous impact on several
        constraints is one row per constraint at the same time, all with the velocities
        before and after the whole impact.
    impact_position : ndarray, shape (K, N)
        z at impact (z_j exactly on the stop).
    impact_velocity_before, impact_velocity_after : ndarray, shape (K, N)
        z' just before and just after each impact.
    segment_time, segment_mode, segment_state : ndarray
        Start time, mode and state of every piece of motion; together with the closed forms
        they give the exact trajectory (:meth:`trajectory`). The mode is 0 free, ±1 held at
        the upper/lower stop — for several constraints ±1 when exactly one is held (its
        stop) and 2 when several are (:attr:`segment_modes` says which).
    segment_held : ndarray of int64
        The held motion of each segment (−1 free, else its position in the model's cache).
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
    impact_constraint: np.ndarray
    impact_position: np.ndarray
    impact_velocity_before: np.ndarray
    impact_velocity_after: np.ndarray
    segment_time: np.ndarray
    segment_mode: np.ndarray
    segment_state: np.ndarray
    segment_held: np.ndarray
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
        self._single_stop()
        return 0 if self.system.ndof == 1 or self.system.stop != 0 else 1

    def _single_stop(self) -> int:
        # The paper's named views (x, ẋ, ẏ) mean something only with one coordinate stop;
        # otherwise they would silently read the last coordinate.
        j = self.system.stop
        if j < 0:
            raise ParameterError(
                "system", f"<{self.system.n_constraints} constraints>",
                "a single coordinate stop for x/xdot/ydot (use impact_position, "
                "impact_velocity_before/after and impact_constraint)")
        return j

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
        return self.impact_velocity_before[:, self._single_stop()]

    @property
    def ydot_after(self) -> np.ndarray:
        """Stop-coordinate (absorber) velocity just after each impact."""
        return self.impact_velocity_after[:, self._single_stop()]

    @property
    def segment_modes(self) -> np.ndarray:
        """Per segment and constraint: 0 free, +1 held at the upper stop, −1 at the lower;
        shape (segments, k)."""
        return _segment_modes(self.model, self.segment_held)

    @property
    def sticking_intervals(self) -> np.ndarray:
        """Held intervals as rows (start, end, stop ±1 — 2 when several constraints are
        held), shape (S, 3)."""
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
        segments = SegmentLog(self.segment_time, self.segment_held, self.segment_state)
        _dense_kernel(self.model._kernel_model, self.model._held_list,
                      np.ascontiguousarray(flat[order]), tuple(segments), out)
        res = np.empty_like(out)
        res[order] = out
        return res.reshape(t.shape + (2 * self.system.ndof,))

    def poincare(self, constraint: int = 0):
        """Poincaré section of Fig. 10: the impacts at the upper stop (y = +1).

        Parameters
        ----------
        constraint : int
            Which constraint's upper-bound impacts form the section (0 ≤ i < k; the only
            one of a single-stop system).

        Returns
        -------
        xarray.Dataset
            The impact log of :meth:`to_dataset` restricted to ``impact_stop == +1`` on
            ``constraint`` (dimension ``impact``): time, phase, x, ẋ, ẏ before and after.
        """
        k = self.system.n_constraints
        if isinstance(constraint, bool) or not isinstance(constraint, numbers.Integral) \
                or not 0 <= constraint < max(k, 1):
            raise ParameterError("constraint", constraint, f"an index in [0, {max(k, 1) - 1}]")
        ds = self.to_dataset(dense=False)
        return ds.isel(impact=np.flatnonzero((self.impact_stop == 1)
                                             & (self.impact_constraint == constraint)))

    def to_dataset(self, dense: bool = True):
        """The run as an :class:`xarray.Dataset` with CF ``long_name``/``units`` attributes.

        Dimensions ``impact``, ``dof``, ``constraint``, ``sticking`` and, with a dense
        trajectory, ``time``. The constraints are variables on ``constraint``
        (``constraint_normal`` c_i and ``constraint_direction`` U_i on (constraint, dof),
        ``constraint_lower``, ``constraint_upper``, ``constraint_restitution``);
        ``impact_constraint`` says which one each impact hit. Attributes are netCDF-safe
        (str/number only): the parameters (:meth:`Parameters.to_attrs`), σ, status,
        message, ``n_constraints``; the single-stop description ``stop_index``,
        ``stop_lower``, ``stop_upper``, ``system_restitution`` (and the paper's named
        variables ``x``, ``ydot_before`` … for N = 2) only for a system with one stop on one
        coordinate, where it is unambiguous.
        """
        import xarray as xr

        sysm = self.system
        n = sysm.ndof
        single = sysm.n_constraints == 1 and sysm.stop >= 0
        other = self._other() if single else -1
        dl = "1"
        vars_: dict[str, Any] = {
            "impact_time": ("impact", self.impact_time,
                            {"long_name": "impact time τ", "units": dl}),
            "impact_phase": ("impact", self.impact_phase,
                             {"long_name": "forcing phase at impact (ωτ+φ) mod 2π",
                              "units": "rad"}),
            "impact_stop": ("impact", self.impact_stop.astype(np.int8),
                            {"long_name": "stop hit (+1 upper, -1 lower)", "units": dl}),
            "impact_constraint": ("impact", self.impact_constraint.astype(np.int16),
                                  {"long_name": "constraint hit", "units": dl}),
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
        cons = sysm.constraints
        vars_.update({
            "constraint_normal": (("constraint", "dof"),
                                  np.array([c.normal for c in cons]).reshape(len(cons), n),
                                  {"long_name": "gap normal c_i (gap c_i·z)", "units": dl}),
            "constraint_direction": (("constraint", "dof"),
                                     np.array([c.direction for c in cons]).reshape(len(cons), n),
                                     {"long_name": "impact direction U_i (c_i·U_i = 1)",
                                      "units": dl}),
            "constraint_lower": ("constraint", np.array([c.lower for c in cons], dtype=float),
                                 {"long_name": "lower bound of the gap (-inf: none)",
                                  "units": dl}),
            "constraint_upper": ("constraint", np.array([c.upper for c in cons], dtype=float),
                                 {"long_name": "upper bound of the gap (inf: none)",
                                  "units": dl}),
            "constraint_restitution": ("constraint",
                                       np.array([c.restitution for c in cons], dtype=float),
                                       {"long_name": "coefficient of restitution e_i",
                                        "units": dl}),
        })
        if n == 2 and single:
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
            "dof": ("dof", np.arange(n), {"long_name": "degree of freedom (0: x, 1: y)"
                                          if n == 2 and single else "degree of freedom",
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
            if a.get("units") == dl and name not in ("impact_stop", "sticking_stop", "dof",
                                                     "impact_constraint",
                                                     "constraint_restitution"):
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
            "n_constraints": int(sysm.n_constraints),
            "search_steps": int(self.steps),
        }
        if single:
            attrs.update(stop_index=int(sysm.stop), stop_lower=float(sysm.lower),
                         stop_upper=float(sysm.upper),
                         system_restitution=float(sysm.restitution))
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
    for i, c in enumerate(sysm.constraints):
        j = c.coordinate
        g = float(s[j]) if j >= 0 else float(c.normal @ s[:sysm.ndof])
        tol = 1e-12 * max(1.0, abs(g))
        if g > c.upper + tol or g < c.lower - tol:
            field = f"{name}[{j}]" if j >= 0 else f"{name} (constraint {i})"
            raise ParameterError(field, g, f"within the stops [{c.lower:g}, {c.upper:g}]")
        inside = min(max(g, c.lower), c.upper)
        if j >= 0:
            s[j] = inside
        elif inside != g:
            s[:sysm.ndof] += (inside - g) * c.direction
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


def _segment_modes(model: HybridModel, held: np.ndarray) -> np.ndarray:
    """Per segment (held-motion position, −1 free) and constraint: 0 free, ±1 held at the
    upper / lower stop; shape (segments, k)."""
    out = np.zeros((held.shape[0], model.system.n_constraints), dtype=np.int8)
    for pos in np.unique(held[held >= 0]):
        active, sides = model._record_sides(int(pos))
        rows = np.flatnonzero(held == pos)
        out[np.ix_(rows, active)] = sides
    return out


def _segment_mode(model: HybridModel, held: np.ndarray) -> np.ndarray:
    """0 free, the side (±1) when one constraint is held, 2 when several are."""
    if held.max(initial=-1) < 0:
        return np.zeros(held.shape[0], dtype=np.int8)
    modes = _segment_modes(model, held)
    count = np.count_nonzero(modes, axis=1)
    return np.where(count > 1, 2, modes.sum(axis=1, dtype=np.int64)).astype(np.int8)


def _initial_departs(model: HybridModel, s: np.ndarray) -> np.ndarray:
    """+1 / −1 for each constraint whose gap starts on its upper / lower stop.

    A coordinate stop is on its bound exactly. A general gap c·z is on it to round-off: a
    state just after an impact on it (the engine's own final state, an orbit's post-impact
    state) has c·z within a few ulps of the bound, and taken as "not on the stop" it
    would be impacted again at once (a zero-time step of the impact map)."""
    sysm = model.system
    out = np.zeros(sysm.n_constraints, dtype=np.int8)
    z = s[:sysm.ndof]
    for i, c in enumerate(sysm.constraints):
        if c.coordinate >= 0:
            g = s[c.coordinate]
            out[i] = 1 if g == c.upper else (-1 if g == c.lower else 0)
            continue
        g = float(c.normal @ z)
        tol = 1e-13 * max(1.0, float(np.abs(c.normal) @ np.abs(z)))
        out[i] = 1 if abs(g - c.upper) <= tol else (-1 if abs(g - c.lower) <= tol else 0)
    return out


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
    k = sysm.n_constraints
    clock = np.array([t0, 0.0])
    modes = np.zeros(k, dtype=np.int8)
    departs = _initial_departs(model, s)
    need = np.zeros(2, dtype=np.int64)
    seg_t = [np.array([t0])]
    seg_h = [np.array([-1], dtype=np.int64)]
    seg_s = [s.copy()[None, :]]
    logs: dict[str, list] = {key: [] for key in ("t", "stop", "con", "z", "vb", "va")}
    total_imp = 0
    total_steps = 0
    status = Status.T_END
    while True:
        want = min(chunk, max_impacts - total_imp)
        # room for one simultaneous impact on every constraint beyond the chunk
        cap = max(want, 1) + k
        imp_t = np.empty(cap)
        imp_stop = np.empty(cap, np.int8)
        imp_con = np.empty(cap, np.int64)
        imp_z = np.empty((cap, n))
        imp_vb = np.empty((cap, n))
        imp_va = np.empty((cap, n))
        cap_seg = 2 * cap + 64
        st_t = np.empty(cap_seg)
        st_h = np.empty(cap_seg, np.int64)
        st_s = np.empty((cap_seg, 2 * n))
        limits = Limits(stick_velocity=stick_velocity, t_end=t_end, max_impacts=want,
                        max_steps=max_steps - total_steps)
        ni, ns, steps, reason = _run_kernel(
            kernel_model, model._held_list, model._held_index, tuple(limits), s, clock,
            modes, departs, need,
            tuple(ImpactLog(imp_t, imp_stop, imp_con, imp_z, imp_vb, imp_va)),
            tuple(SegmentLog(st_t, st_h, st_s)),
        )
        total_imp += ni
        total_steps += steps
        arrays_out = (imp_t, imp_stop, imp_con, imp_z, imp_vb, imp_va)
        for key, arr in zip(("t", "stop", "con", "z", "vb", "va"), arrays_out, strict=True):
            logs[key].append(arr[:ni].copy())
        seg_t.append(st_t[:ns].copy())
        seg_h.append(st_h[:ns].copy())
        seg_s.append(st_s[:ns].copy())
        if reason == _R_NEED:
            # a held motion met for the first time: build it, then go on from the same event
            model._held_from_key(int(need[0]), int(need[1]))
            continue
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
        if progress is not None and progress(total_imp, float(clock[0] + clock[1])):
            status = Status.INTERRUPTED
            break
    if progress is not None and status != Status.INTERRUPTED:
        progress(total_imp, float(clock[0] + clock[1]))
    seg_time = np.concatenate(seg_t)
    seg_held = np.concatenate(seg_h)
    seg_state = np.concatenate(seg_s)
    # The initial segment's mode: a start held at the stop is resolved by the first event
    # at t0 (which then follows it), so "free" is right for the zero-length first piece.
    # Local time + offset can round a hair below t0 for a run that ends where it started.
    t_final = max(t0, float(clock[0] + clock[1])) if status != Status.T_END else float(t_end)
    seg_mode = _segment_mode(model, seg_held)
    final_mode = int(modes[0]) if k == 1 else (0 if not modes.any() else
                                               (int(modes[modes != 0][0])
                                                if np.count_nonzero(modes) == 1 else 2))
    sim = Simulation(
        model=model, parameters=params, sigma=sig, t0=t0, t_final=t_final,
        final_state=s.copy(), final_mode=final_mode, status=status,
        impact_time=np.concatenate(logs["t"]), impact_stop=np.concatenate(logs["stop"]),
        impact_constraint=np.concatenate(logs["con"]),
        impact_position=np.concatenate(logs["z"]).reshape(-1, n),
        impact_velocity_before=np.concatenate(logs["vb"]).reshape(-1, n),
        impact_velocity_after=np.concatenate(logs["va"]).reshape(-1, n),
        segment_time=seg_time, segment_mode=seg_mode, segment_state=seg_state,
        segment_held=seg_held, steps=int(total_steps),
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
    return_constraint: bool = False,
) -> tuple[float, np.ndarray, int] | tuple[float, np.ndarray, int, int]:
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
    return_constraint : bool
        Also return which constraint was hit (for systems with several constraints; the
        default keeps the three-value return of single-stop systems).

    Returns
    -------
    t_next : float
        Time of the next impact (``t_max`` if none).
    state_next : ndarray, shape (2N,)
        State just after it (the state at ``t_max`` if none).
    stop : int
        +1 or −1, the side (upper/lower bound) hit; 0 if no impact before ``t_max`` (or the
        step budget ran out).
    constraint : int
        Only with ``return_constraint``: index of the constraint hit (0 for a single-stop
        system), −1 if none. A simultaneous impact on several constraints (one instant,
        ``SIMULTANEOUS_TOL``) is one step of the map; ``stop`` and ``constraint`` are
        then those of its first row in the impact log (the lowest constraint index) and
        ``state_next`` is the state after the whole impact.
    """
    model, _, _ = _as_model(system, None)
    run = simulate(model, None, state, t0=t, t_end=t_max, max_impacts=1,
                   stick_velocity=stick_velocity, max_steps=10_000_000)
    if run.n_impacts == 0:
        if return_constraint:
            return run.t_final, run.final_state, 0, -1
        return run.t_final, run.final_state, 0
    out = (float(run.impact_time[0]), run.final_state.copy(), int(run.impact_stop[0]))
    if return_constraint:
        return (*out, int(run.impact_constraint[0]))
    return out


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
        to the largest magnitude of each). The side hit and, for a system with several
        constraints, the constraint hit must repeat too (a period is a repeating sequence
        of (constraint, side, phase, state); a simultaneous impact counts one row per
        constraint, as in the impact log).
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
    if model.system.n_constraints > 1:
        # Which constraint is hit is part of the sequence (scaled by the largest index, so
        # a different constraint is a mismatch ≥ 1/(k − 1) ≫ tol).
        feats = np.column_stack([feats, rec.impact_constraint.astype(float)])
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
