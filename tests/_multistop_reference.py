"""Slow, plain reference simulator for linear systems with k gap constraints (issue 11).

Independent of the engine: SciPy's DOP853 with terminal events, one event per finite bound
and one *apex* event per constrained gap, no closed forms, no shared code. It solves

    M z'' + C z' + K z = F ∘ cos(ω τ + φ + φ_i) + F₀,     lower_i ≤ g_i = c_i · z ≤ upper_i,

with the single-constraint impact law z'⁺ = z'⁻ − (1 + e_i)(c_i · z'⁻) U_i, U_i =
M⁻¹c_i / (c_iᵀM⁻¹c_i) unless a direction is given, restarting the integration at the impact.

What it deliberately does *not* do, and refuses (raises :class:`ReferenceUnsupported`)
instead of guessing:

* sticking / chatter: a rebound gap speed below ``min_rebound`` raises;
* simultaneous impacts: another gap at its bound, approaching, at an impact instant raises.

Reference cases must be chosen so that neither occurs in the compared window.

Apex safeguard: solve_ivp only sees an event when the event function changes sign between
two of its steps, so a shallow graze whose two crossings fall inside one step is stepped
over. The gap *velocity* c_i · z' changes sign once per excursion, at the apex, and is
watched by a non-terminal event; an apex found beyond its bound (before the first detected
impact) means a crossing was missed, and it is located by brentq on a re-integration of the
step that holds it. What this still misses: two apexes of one gap (a maximum and a minimum)
inside a single step, i.e. a gap velocity that changes sign twice per step, which needs a
gap oscillation faster than the step (its amplitude is then of the order of the step error).
A second check looks at every step end: one beyond a bound is a crossing the sign test did
not see (e.g. a short hop right after a restart) and is located the same way. After each
impact the integration restarts 1e-15 inside the bound (the logged position is on it), so
that a return within the first step is an ordinary sign change.

Event times come from solve_ivp's own event location (brentq on the step's dense output,
whose relative tolerance 4 eps |τ| is ~1e-11 at τ ~ 4e4), polished by Newton steps on the gap,
i.e. to the accuracy of the integration itself (~1e-12 at rtol 1e-12).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

__all__ = [
    "ReferenceConstraint",
    "ReferenceProblem",
    "ReferenceRun",
    "ReferenceUnsupported",
    "reference_simulate",
]


class ReferenceUnsupported(RuntimeError):
    """The reference met a situation it does not model (sticking, simultaneous impacts)."""


@dataclasses.dataclass(frozen=True)
class ReferenceConstraint:
    """One gap g = normal · z with lower ≤ g ≤ upper (one bound may be ±inf)."""

    normal: np.ndarray
    lower: float = -math.inf
    upper: float = math.inf
    restitution: float = 0.8
    direction: np.ndarray | None = None


@dataclasses.dataclass(frozen=True)
class ReferenceProblem:
    """The equations of motion and the constraints, as plain arrays."""

    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    force: np.ndarray
    omega: float
    phase: float = 0.0
    force_phase: np.ndarray | None = None
    constant_force: np.ndarray | None = None
    constraints: Sequence[ReferenceConstraint] = ()

    @property
    def ndof(self) -> int:
        return np.atleast_2d(self.mass).shape[0]

    @classmethod
    def from_system(cls, system) -> ReferenceProblem:
        """From a :class:`tunedimpact.LinearSystem`: the k-constraint one (``constraints``,
        ``force_phase``) if it has them, otherwise today's one-coordinate shorthand."""
        n = np.atleast_2d(system.mass).shape[0]
        cons = getattr(system, "constraints", None)
        if cons is None:
            normal = np.zeros(n)
            normal[system.stop] = 1.0
            cons = [ReferenceConstraint(normal, system.lower, system.upper,
                                        system.restitution, system.direction)]
        else:
            cons = [ReferenceConstraint(np.asarray(c.normal, float), c.lower, c.upper,
                                        c.restitution, c.direction) for c in cons]
        return cls(system.mass, system.damping, system.stiffness, system.force, system.omega,
                   system.phase, getattr(system, "force_phase", None),
                   system.constant_force, tuple(cons))


@dataclasses.dataclass(frozen=True)
class ReferenceRun:
    """Impact log of :func:`reference_simulate` (one row per impact).

    ``side`` is +1 for the upper bound, −1 for the lower; ``n_rhs`` counts right-hand-side
    evaluations (the work measure for benchmarks); ``stopped`` says why a run with
    ``stop_unsupported`` ended early (None otherwise).
    """

    time: np.ndarray
    constraint: np.ndarray
    side: np.ndarray
    position: np.ndarray
    velocity_before: np.ndarray
    velocity_after: np.ndarray
    t_final: float
    final_state: np.ndarray
    n_rhs: int
    stopped: str | None = None

    @property
    def n_impacts(self) -> int:
        return len(self.time)


def reference_simulate(
    problem: ReferenceProblem,
    t0: float,
    s0,
    max_impacts: int,
    *,
    t_end: float = math.inf,
    rtol: float = 1e-12,
    atol: float = 1e-12,
    min_rebound: float = 1e-6,
    simultaneous_tol: float = 1e-9,
    window: float | None = None,
    apex: bool = True,
    stop_unsupported: bool = False,
) -> ReferenceRun:
    """Integrate from (t0, s0) until ``max_impacts`` impacts or ``t_end``.

    Parameters
    ----------
    problem : ReferenceProblem
    t0 : float
        Start time.
    s0 : array_like, shape (2N,)
        (z, z') at t0, inside all bounds.
    max_impacts : int
        Number of impacts to record.
    t_end : float
        Stop time (inf: only ``max_impacts`` ends the run).
    rtol, atol : float
        DOP853 tolerances.
    min_rebound : float
        A rebound gap speed below this raises :class:`ReferenceUnsupported` (chatter).
    simultaneous_tol : float
        Another gap within this distance of a bound, approaching it, at an impact raises.
    window : float, optional
        Length of one solve_ivp call (default 8 forcing periods).
    apex : bool
        Watch gap apexes so that shallow grazes are not stepped over (see module docstring).
    stop_unsupported : bool
        End the run just before an unsupported event (``stopped`` says which) instead of
        raising :class:`ReferenceUnsupported`.
    """
    m = np.atleast_2d(np.asarray(problem.mass, float))
    n = m.shape[0]
    c = np.atleast_2d(np.asarray(problem.damping, float))
    kk = np.atleast_2d(np.asarray(problem.stiffness, float))
    f = np.asarray(problem.force, float).reshape(n)
    f0 = (np.zeros(n) if problem.constant_force is None
          else np.asarray(problem.constant_force, float).reshape(n))
    phi = (np.zeros(n) if problem.force_phase is None
           else np.asarray(problem.force_phase, float).reshape(n))
    w = float(problem.omega)
    # F_i cos(ωτ + φ + φ_i) = (F_i cos(φ + φ_i)) cos ωτ − (F_i sin(φ + φ_i)) sin ωτ
    fc = f * np.cos(problem.phase + phi)
    fs = f * np.sin(problem.phase + phi)
    mi = np.linalg.inv(m)
    a_c, a_s, a_0 = mi @ fc, mi @ fs, mi @ f0
    a_k, a_d = mi @ kk, mi @ c

    cons = list(problem.constraints)
    normals = np.array([np.asarray(q.normal, float).reshape(n) for q in cons]).reshape(-1, n)
    dirs = []
    for q, cn in zip(cons, normals, strict=True):
        if q.direction is None:
            u = mi @ cn
            dirs.append(u / (cn @ u))
        else:
            dirs.append(np.asarray(q.direction, float).reshape(n))
    lows = np.array([float(q.lower) for q in cons])
    ups = np.array([float(q.upper) for q in cons])
    rest = np.array([float(q.restitution) for q in cons])

    counter = [0]

    def rhs(t, s):
        counter[0] += 1
        acc = a_c * math.cos(w * t) - a_s * math.sin(w * t) + a_0 - a_k @ s[:n] - a_d @ s[n:]
        return np.concatenate([s[n:], acc])

    # Events: (kind, constraint, side). Impacts are terminal and directional; apexes are
    # watched without stopping the integration.
    events, tags = [], []
    for i, cn in enumerate(normals):
        for side, bound in ((1, ups[i]), (-1, lows[i])):
            if not math.isfinite(bound):
                continue

            def ev(t, s, cn=cn, bound=bound):
                return cn @ s[:n] - bound

            ev.terminal, ev.direction = True, side
            events.append(ev)
            tags.append(("impact", i, side))
        if apex and (math.isfinite(ups[i]) or math.isfinite(lows[i])):
            def ev_apex(t, s, cn=cn):
                return cn @ s[n:]

            ev_apex.terminal = False
            # A maximum (velocity + → −) matters for the upper bound, a minimum for the lower.
            ev_apex.direction = (0 if math.isfinite(ups[i]) and math.isfinite(lows[i])
                                 else (-1 if math.isfinite(ups[i]) else 1))
            events.append(ev_apex)
            tags.append(("apex", i, 0))

    if window is None:
        window = 8 * 2 * math.pi / w
    t = float(t0)
    s = np.array(s0, float).reshape(2 * n)
    g = normals @ s[:n]
    slack = 1e-12 * np.maximum(1.0, np.abs(g))  # a state put onto a bound by round-off
    if np.any(g > ups + slack) or np.any(g < lows - slack):
        raise ValueError("initial state outside the bounds")
    log = {k: [] for k in ("t", "i", "side", "z", "vb", "va")}
    stopped = None
    while len(log["t"]) < max_impacts and t < t_end:
        t_stop = min(t + window, t_end)
        sol = solve_ivp(rhs, (t, t_stop), s, method="DOP853", rtol=rtol, atol=atol,
                        events=events)
        if sol.status < 0:
            raise RuntimeError(sol.message)
        # Candidates: the detected impact (terminal) and crossings hidden before an apex.
        best = None  # (time, constraint, side, state)
        for ev_k, (kind, i, side) in enumerate(tags):
            if kind != "impact" or not len(sol.t_events[ev_k]):
                continue
            te = sol.t_events[ev_k][0]
            if best is None or te < best[0]:
                best = (te, i, side, sol.y_events[ev_k][0].copy())
        for ev_k, (kind, i, _) in enumerate(tags):
            if kind != "apex":
                continue
            for ta, ya in zip(sol.t_events[ev_k], sol.y_events[ev_k], strict=True):
                if best is not None and ta >= best[0]:
                    break
                ga = normals[i] @ ya[:n]
                side = 1 if ga > ups[i] else (-1 if ga < lows[i] else 0)
                if side == 0:
                    continue
                k = max(int(np.searchsorted(sol.t, ta, side="right")) - 1, 0)
                hit = _missed_crossing(rhs, sol.t[k], sol.y[:, k], ta, normals[i],
                                       ups[i] if side == 1 else lows[i], rtol, atol)
                if best is None or hit[0] < best[0]:
                    best = (hit[0], i, side, hit[1])
                break
        # Second safeguard: a step end beyond a bound (a crossing whose sign change the event
        # test did not see) also means a missed crossing inside that step.
        # (The end of a run stopped by an event is that event's point, on its bound.)
        gs = normals @ sol.y[:n, 1:] if sol.status != 1 else normals @ sol.y[:n, 1:-1]
        for i in range(len(cons)):
            for side, bound in ((1, ups[i]), (-1, lows[i])):
                if not math.isfinite(bound):
                    continue
                out = np.flatnonzero(side * (gs[i] - bound) > 1e-13 * max(1.0, abs(bound)))
                if not out.size:
                    continue
                k = int(out[0])  # the step from sol.t[k] to sol.t[k + 1]
                if best is not None and sol.t[k] >= best[0]:
                    continue
                hit = _missed_crossing(rhs, sol.t[k], sol.y[:, k], sol.t[k + 1], normals[i],
                                       bound, rtol, atol)
                if best is None or hit[0] < best[0]:
                    best = (hit[0], i, side, hit[1])
        if best is None:
            t, s = sol.t[-1], sol.y[:, -1].copy()
            continue
        t, i, side, s = best
        bound = ups[i] if side == 1 else lows[i]
        cn = normals[i]
        t, s = _polish(rhs, t, s, cn, bound)
        # Put the gap exactly on its bound (the event is located to ~1e-15 in the gap).
        s[:n] += (bound - cn @ s[:n]) * cn / (cn @ cn)
        vb = s[n:].copy()
        s[n:] = vb - (1.0 + rest[i]) * (cn @ vb) * dirs[i]
        rebound = -side * (cn @ s[n:])
        why = None
        if rebound < min_rebound:
            why = (f"rebound gap speed {rebound:.3g} < {min_rebound:g} at t = {t!r} "
                   f"(constraint {i}): chatter/sticking is not modelled by the reference")
        for j in range(len(cons)):
            if j == i or why is not None:
                continue
            gj, vj = normals[j] @ s[:n], normals[j] @ s[n:]
            for sd, bj in ((1, ups[j]), (-1, lows[j])):
                if math.isfinite(bj) and abs(gj - bj) <= simultaneous_tol and sd * vj >= 0:
                    why = (f"constraints {i} and {j} at their bounds together at t = {t!r}: "
                           "simultaneous impacts are not modelled by the reference")
        if why is not None:
            if not stop_unsupported:
                raise ReferenceUnsupported(why)
            stopped = why
            s[n:] = vb  # the state just before the unsupported impact
            break
        log["t"].append(t)
        log["i"].append(i)
        log["side"].append(side)
        log["z"].append(s[:n].copy())
        log["vb"].append(vb)
        log["va"].append(s[n:].copy())
        # Continue from a hair (1e-15) inside: a gap exactly on its bound, or outside by
        # round-off, at the start of a step hides the sign change of a return within it.
        s[:n] -= side * 1e-15 * max(1.0, abs(bound)) * cn / (cn @ cn)
    return ReferenceRun(
        time=np.array(log["t"]),
        constraint=np.array(log["i"], dtype=int),
        side=np.array(log["side"], dtype=int),
        position=np.array(log["z"]).reshape(-1, n),
        velocity_before=np.array(log["vb"]).reshape(-1, n),
        velocity_after=np.array(log["va"]).reshape(-1, n),
        t_final=t,
        final_state=s,
        n_rhs=counter[0],
        stopped=stopped,
    )


def _polish(rhs, t, s, normal, bound):
    """Newton steps on the event time from a located event (t, s).

    brentq's relative tolerance (4 eps |t|) limits event times to ~1e-11 at τ ~ 4e4; one
    step Δt = −(c·z − bound)/(c·z'), with the state moved by Δt·f(t, s) (error O(Δt²)),
    brings the gap to round-off.
    """
    n = len(normal)
    for _ in range(2):
        v = normal @ s[n:]
        if v == 0.0:
            break
        dt = -(normal @ s[:n] - bound) / v
        s = s + dt * rhs(t, s)
        t = t + dt
    return t, s


def _missed_crossing(rhs, t_a, y_a, t_b, normal, bound, rtol, atol):
    """First crossing of normal · z = bound in (t_a, t_b], from a state inside at t_a to a
    state beyond the bound at t_b (an apex or a step end), by brentq on a re-integration of
    that interval with dense output."""
    n = len(normal)
    loc = solve_ivp(rhs, (t_a, t_b), y_a, method="DOP853", rtol=rtol, atol=atol,
                    dense_output=True)
    sgn = 1.0 if normal @ loc.y[:n, -1] > bound else -1.0

    def gap(t):
        return sgn * (normal @ loc.sol(t)[:n] - bound)

    # Sample for the first outside point (the gap may turn inside the bounds first); a
    # geometric part resolves a short hop right after t_a.
    frac = np.unique(np.r_[0.0, np.geomspace(1e-9, 1.0, 40), np.linspace(0.0, 1.0, 65)])
    grid = t_a + (t_b - t_a) * frac
    vals = np.array([gap(x) for x in grid])
    j = int(np.argmax(vals > 0))
    if j == 0 or vals[j - 1] > 0:  # pragma: no cover - t_a is inside by construction
        raise RuntimeError("missed-crossing bracket lost")
    tc = brentq(gap, grid[j - 1], grid[j], xtol=1e-15, rtol=4 * np.finfo(float).eps)
    return tc, loc.sol(tc).copy()
