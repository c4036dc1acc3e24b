"""Pseudo-arclength continuation of symmetric impacting orbits and of their bifurcations.

The family continued is the paper's symmetric orbit (Section 4): one impact per half flight
of N·T/2 (N odd), the state just after the impact at −b the negative of the state just
after the impact at +b. The same code serves the paper's
:class:`~tunedimpact.structures.parameters.Parameters`, any
:class:`~tunedimpact.structures.Structure` with the half-period symmetry, and any
registered structure builder (:func:`~tunedimpact.structures.build_structure`) whose
parameters can then be continued.

Unknowns and residual
---------------------
With the matching system H(p) ξ = r(p) of :mod:`tunedimpact.analysis.orbits` (ξ = (z₀
without z_j, z'₀ without z'_j, v, a cos ωτ₀, a sin ωτ₀)), the unknowns are
u = (ξ₁ … ξ_{2N−1}, φ) with φ = ωτ₀ the forcing phase, and the residual is

    R(u, p) = H_{:, <2N−1} ξ_free + a (H_{:, 2N−1} cos φ + H_{:, 2N} sin φ) − r,

2N equations in 2N unknowns and the parameter p. ∂R/∂u is exact; ∂R/∂a is exact; any other
∂R/∂p is a central difference of the σ-only work (which is all H and r depend on).

Pseudo-arclength
----------------
In scaled variables y = (u, p/p_s) (p_s = max(|p₀|, (p_max − p_min)/10)) the branch
is followed by tangent predictor y + Δs t and a Newton corrector on [R(y); t·(y − y_k) − Δs]
= 0, the tangent t the unit null vector of [R_u, R_p] oriented as the previous one. A step is
refused (and halved) when Newton fails or the tangent turns by more than ``max_turn``; after
an easy corrector (≤ 3 iterations) the step grows by 1.5 up to ``max_step``. Folds need no
special treatment.

Events
------
Test functions are evaluated at every point; a sign change between two points is located by
Brent's method on the arclength from the first point (each trial point corrected onto the
branch), to ~1e-13 in the arclength:

* ``fold`` — the parameter component of the tangent (the branch turns back);
* ``grazing_saddle_node`` — v = z'_j⁻ = 0 (the impact velocity vanishes; the orbit meets
  the non-impacting response);
* ``grazing_loop`` — max |z_j| at interior stationary points equals b (kept only where
  the test function is continuous there: |residual| < 1e-9, as in
  :func:`~tunedimpact.analysis.orbits.locate_bifurcations`);
* ``symmetry_breaking`` — det(I + K) = 0, K the half map (a κ through −1, μ = κ² through +1);
* ``neimark_sacker`` / ``period_doubling`` — det(K ⊙ K − I) = Π_{i<j}(κ_iκ_j − 1) = 0 with
  a complex pair κ on the unit circle (κ = ±i, μ = −1: period doubling; otherwise a complex
  μ pair leaves the circle). A real reciprocal pair (a neutral saddle) is no event.

Stability (multipliers with saltation), non-penetration (Eq. 16) and the peak amplitudes at
every point are those of :mod:`tunedimpact.analysis.orbits` for the continued state.

Two-parameter continuation
--------------------------
A codimension-one point is continued in two parameters (p₁, p₂) by adding its defining
condition g(u, p₁, p₂) = 0 to R: v = 0 (zero-velocity grazing: in (σ, f) the impact threshold
f_cr(σ) of Fig. 6), loop − b = 0 (interior-loop grazing), det R_u = 0 (fold),
det(I + K) = 0 (symmetry breaking), det(K ⊙ K − I) = 0 (period doubling / Neimark–Sacker). The same pseudo-arclength code follows the curve; the
other test functions along it give the codimension-two points where curves meet
(e.g. ``fold+grazing_saddle_node``), and the tangent components give the curve's extrema in
p₁ and p₂ (``extremum_<name>``), each located by Brent's method.

Cost
----
A Newton iteration evaluates only the matching conditions at σ and σ ± h
(:func:`~tunedimpact.analysis.orbits.matching_conditions`); the orbit checks of the points
are made after the walk, for all of them in one :func:`~tunedimpact.analysis.orbits.orbit_checks`
call when only σ and the force vary. The walk is the same, number for number, as one that
evaluates every point on its own. Finite-difference rows of the defining conditions that
need the orbit checks are kept over a corrector's iterates (a chord step in that row).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import xarray as xr

from .._labels import cf_attrs, cf_variable
from ..structures import Structure
from ..structures.parameters import ParameterError, Parameters, check_range
from .orbits import (
    SymmetricBatch,
    check_period,
    classify_multiplier,
    matching_conditions,
    orbit_checks,
    symmetric_batch,
    symmetric_orbit_arrays,
)

__all__ = [
    "CONTINUATION_EVENTS",
    "CURVE_KINDS",
    "continue_bifurcation",
    "continue_orbits",
    "continue_periodic_orbit",
    "continuation_parameters",
]

#: Events detected along a branch of symmetric orbits.
CONTINUATION_EVENTS = ("fold", "grazing_saddle_node", "grazing_loop", "symmetry_breaking",
                       "period_doubling", "neimark_sacker")
#: Codimension-one points that :func:`continue_bifurcation` continues in two parameters.
CURVE_KINDS = ("grazing_saddle_node", "grazing_loop", "fold", "symmetry_breaking",
               "period_doubling", "neimark_sacker")
#: The test function of each curve kind (period doubling and Neimark–Sacker share one).
_TEST_KEYS = ("grazing_saddle_node", "grazing_loop", "fold", "symmetry_breaking", "torus")


def _test_key(kind: str) -> str:
    return "torus" if kind in ("period_doubling", "neimark_sacker") else kind

_PAPER_FIELDS = ("mass_ratio", "alpha", "delta", "tuning", "gamma", "order", "restitution",
                 "zeta1", "zeta2")
_UNITS = {"sigma": "omega0"}
_LONG = {
    "sigma": "rotor speed σ = Ω/ω₀", "force": "force amplitude f = F₀L/(K_t ψ₀)",
    "mass_ratio": "mass ratio μ = m/M", "alpha": "absorber position α",
    "delta": "hub ratio δ = R/L", "tuning": "absorber tuning order ñ",
    "gamma": "absorber path ratio γ = d/L", "order": "engine order n",
    "restitution": "coefficient of restitution e", "zeta1": "modal damping ratio ζ₁",
    "zeta2": "modal damping ratio ζ₂",
}


# ---------------------------------------------------------------------------------------
# the system as a function of the continued parameters
# ---------------------------------------------------------------------------------------
def continuation_parameters(system: Any) -> tuple[str, ...]:
    """Names of the scalar parameters of ``system`` that can be continued.

    Parameters
    ----------
    system : Parameters, Structure or (str, mapping)
        The paper's parameters, a structure with the half-period symmetry, or a registered
        builder name with its parameter values (``("paper_blade", {"restitution": 0.5})``).

    Returns
    -------
    tuple of str
        Always ``"sigma"`` and ``"force"``; for Parameters also ``mass_ratio``, ``alpha``,
        ``delta``, ``tuning``, ``gamma``, ``order``, ``restitution``, ``zeta1``, ``zeta2``;
        for a builder its numeric parameters.
    """
    return _Family(system, ("sigma",), {"sigma": 1.0}, 1).available


class _Family:
    """The σ-only work of a system as a function of the continued parameters (cached)."""

    def __init__(self, system: Any, names: Sequence[str], values: Mapping[str, float],
                 period: int):
        self.period = check_period(period)
        self.builder = None
        if isinstance(system, Parameters):
            system.require_impacting()
            self.kind = "paper"
            self.base = system
            force = system.force
            extra = _PAPER_FIELDS
        elif isinstance(system, Structure):
            from .structural_orbits import check_symmetric

            check_symmetric(system)
            self.kind = "structure"
            self.base = system
            force = system.forcing.amplitude
            extra = ()
        elif (isinstance(system, tuple | list) and len(system) == 2
              and isinstance(system[0], str) and isinstance(system[1], Mapping)):
            from ..structures.builders import get_builder

            self.kind = "builder"
            self.builder = get_builder(system[0], "system")
            self.values = self.builder.values(dict(system[1]), "system")
            self.base = self._structure({})
            force = self.base.forcing.amplitude
            extra = tuple(q.name for q in self.builder.parameters
                          if q.gridded and q.name != "force")
        else:
            raise ParameterError("system", type(system).__name__,
                                 "Parameters, a Structure or (builder name, parameter dict)",
                                 problem="has the wrong type")
        self.available = ("sigma", "force", *extra)
        for nm in names:
            if nm not in self.available:
                raise ParameterError("parameter", nm, f"one of {', '.join(self.available)}",
                                     problem="cannot be continued")
        if len(set(names)) != len(names):
            raise ParameterError("parameters", list(names), "two different names")
        self.names = tuple(names)
        self.fixed = {"force": force, **{k: float(v) for k, v in values.items()}}
        if "sigma" not in self.fixed:
            raise ParameterError("sigma", None, "given (the fixed rotor speed)",
                                 problem="is missing")
        self._cache: dict[tuple, SymmetricBatch] = {}
        self._hcache: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}

    @property
    def ndof(self) -> int:
        return 2 if self.kind == "paper" else int(self.base.ndof)

    def _structure(self, changes: dict[str, float]) -> Structure:
        from ..structures.builders import build_structure

        vals = {**self.values, **changes}
        if "tuning" in changes:
            vals.pop("gamma", None)
        if "gamma" in changes:
            vals.pop("tuning", None)
        return build_structure(self.builder.name, vals, where="system")

    def system_at(self, point: Mapping[str, float]) -> Any:
        """Parameters or Structure with the non-(σ, force) values of ``point``."""
        changes = {k: float(v) for k, v in point.items() if k not in ("sigma", "force")}
        if not changes:
            return self.base
        if self.kind == "paper":
            kw = {k: v for k, v in changes.items() if k not in ("zeta1", "zeta2", "gamma")}
            if "zeta1" in changes or "zeta2" in changes:
                d = self.base.damping
                kw["damping"] = (changes.get("zeta1", d[0]), changes.get("zeta2", d[1]))
            p = self.base.replace(**kw) if kw else self.base
            if "gamma" in changes:
                kw2 = {f.name: getattr(p, f.name) for f in dataclasses.fields(p)
                       if f.name != "tuning"}
                p = Parameters.from_gamma(changes["gamma"], **kw2)
            return p
        return self._structure(changes)

    def batch(self, point: Mapping[str, float]) -> SymmetricBatch:
        """The σ-only work at ``point`` (flights, null space: for the orbit checks)."""
        key = tuple(sorted((k, float(v)) for k, v in point.items() if k != "force"))
        b = self._cache.get(key)
        if b is None:
            if len(self._cache) > 256:
                self._cache.clear()
            b = symmetric_batch(self.system_at(point), [float(point["sigma"])], self.period)
            self._cache[key] = b
        return b

    def matching(self, point: Mapping[str, float], offsets: Sequence[float] = ()
                 ) -> tuple[np.ndarray, np.ndarray]:
        """(H, r) stacked at ``point`` (index 0) and at σ + each offset (indices 1, …)."""
        key = (tuple(sorted((k, float(v)) for k, v in point.items() if k != "force")),
               tuple(offsets))
        hr = self._hcache.get(key)
        if hr is None:
            if len(self._hcache) > 256:
                self._hcache.clear()
            s0 = float(point["sigma"])
            hr = matching_conditions(self.system_at(point),
                                     [s0, *(s0 + h for h in offsets)], self.period)
            self._hcache[key] = hr
        return hr

    @property
    def sigma_only(self) -> bool:
        """Only σ and the force level vary: all points share one system (batched checks)."""
        return set(self.names) <= {"sigma", "force"}

    def point(self, pvals: Sequence[float]) -> dict[str, float]:
        out = dict(self.fixed)
        out.update({nm: float(v) for nm, v in zip(self.names, pvals, strict=True)})
        return out


def _residuals(hr: tuple[np.ndarray, np.ndarray], u: np.ndarray, force: float):
    """R(u) at every speed of a stack of matching conditions (K, m), and ∂R/∂u, ∂R/∂a at
    index 0."""
    hm, rhs = hr
    m = u.size
    c, s = math.cos(u[-1]), math.sin(u[-1])
    res = np.array([h[:, :m - 1] @ u[:-1] + force * (h[:, m - 1] * c + h[:, m] * s) - r
                    for h, r in zip(hm, rhs, strict=True)])
    h0 = hm[0]
    jac = np.empty((m, m))
    jac[:, :m - 1] = h0[:, :m - 1]
    jac[:, m - 1] = force * (-h0[:, m - 1] * s + h0[:, m] * c)
    dforce = h0[:, m - 1] * c + h0[:, m] * s
    return res, jac, dforce


# ---------------------------------------------------------------------------------------
# orbit quantities at continued states (orbits.orbit_checks, batched over points)
# ---------------------------------------------------------------------------------------
def _states(b: SymmetricBatch, us: np.ndarray) -> np.ndarray:
    """States just after the +b impact, s₀ = A_s ξ + b_s, of continued unknowns (P, m)."""
    n = b.ndof
    xi = np.zeros((us.shape[0], 2 * n + 1))
    xi[:, :2 * n - 1] = us[:, :-1]
    return xi @ b.a_s.T + b.b_s


def _orbit_many(b: SymmetricBatch, forces: np.ndarray, us: np.ndarray, *,
                flights: bool = True, stability: bool = True, flags: bool = True
                ) -> list[dict[str, Any]]:
    """The orbit data of P continued points whose speeds are the P speeds of ``b``."""
    n = b.ndof
    s0 = _states(b, us)
    v = us[:, 2 * n - 2]
    phase = np.mod(us[:, -1], 2.0 * math.pi)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # v = 0: grazing
        out = orbit_checks(b, forces, s0, v, phase, flights=flights, stability=stability,
                           flags=flags)
    nan_k = np.full(2 * n, np.nan + 0j)
    datas = []
    for i in range(us.shape[0]):
        ok = bool(out["sign_ok"][i])
        d = {"state0": s0[i], "v": float(v[i]), "phase": float(phase[i]),
             "t0": float(out["t0"][i]), "sign_ok": ok, "physical": bool(out["physical"][i]),
             "peak": out["peak"][i], "loop": float(out["loop"][i]),
             "loop_t": float(out["loop_t"][i])}
        if stability:
            km = out["half_map"][i]
            d.update(kappa=out["kappa"][i] if ok else nan_k, half_map=km,
                     max_multiplier=float(out["max_multiplier"][i]))
            if flags:
                d.update(stable=bool(out["stable"][i]), neutral=bool(out["neutral"][i]))
        datas.append(d)
    return datas


def _orbit_data(b: SymmetricBatch, force: float, u: np.ndarray, **kw) -> dict[str, Any]:
    return _orbit_many(b, np.array([force]), u[None, :], **kw)[0]


def _pair_test(kap: np.ndarray) -> float:
    """det(K ⊙ K − I) = Π_{i<j}(κ_iκ_j − 1): zero where a complex pair has |κ| = 1."""
    if not np.all(np.isfinite(kap)):
        return math.nan
    prod = 1.0 + 0j
    for i in range(kap.size):
        for k in range(i + 1, kap.size):
            prod *= kap[i] * kap[k] - 1.0
    return float(prod.real)


def _tests(data: dict[str, Any], gap: float) -> dict[str, float]:
    """The test functions of the events that depend on the orbit only (not the tangent)."""
    ok = data["sign_ok"]
    km = data.get("half_map")
    kap = data.get("kappa")
    sb = float(np.linalg.det(np.eye(km.shape[0]) + km)) \
        if ok and km is not None and np.isfinite(km).all() else math.nan
    loop = data["loop"]
    return {
        "grazing_saddle_node": data["v"],
        "grazing_loop": (loop / gap - 1.0) if ok and math.isfinite(loop) and loop > 0 else
        (-1.0 if ok else math.nan),
        "symmetry_breaking": sb,
        "torus": _pair_test(kap) if ok and kap is not None else math.nan,
    }


# ---------------------------------------------------------------------------------------
# the pseudo-arclength engine (any F: R^{m+1} → R^m)
# ---------------------------------------------------------------------------------------
@dataclasses.dataclass
class _Problem:
    """F(y) → (residual (m,), Jacobian (m, m+1)) in scaled variables, and its context."""

    fun: Any
    size: int  # m + 1


def _tangent(jac: np.ndarray, prev: np.ndarray | None) -> np.ndarray:
    if prev is None:
        t = np.linalg.svd(jac)[2][-1]
    else:
        try:
            t = np.linalg.solve(np.vstack([jac, prev]), np.r_[np.zeros(jac.shape[0]), 1.0])
        except np.linalg.LinAlgError:
            t = np.linalg.svd(jac)[2][-1]
    t = t / np.linalg.norm(t)
    if prev is not None and t @ prev < 0:
        t = -t
    return t


def _correct(prob: _Problem, guess: np.ndarray, row: np.ndarray, target: float,
             max_iter: int = 12, tol: float = 1e-11, accept: float = 0.0):
    """Newton on [F(y); row·y − target] = 0; (y, iterations, residual, Jacobian) or None.

    ``accept`` > 0: if Newton does not converge, the iterate of smallest residual is
    returned when that residual is ≤ accept·(1 + max|y|) (next to a branch point, where the
    bordered matrix is singular and Newton wanders at that level).
    """
    y = guess.copy()
    steps: list[float] = []
    best = None
    for it in range(1, max_iter + 1):
        res, jac = prob.fun(y)
        if not (np.all(np.isfinite(res)) and np.all(np.isfinite(jac))):
            return None
        g = row @ y - target
        size = max(np.max(np.abs(res)), abs(g))
        if accept and (best is None or size < best[0]):
            best = (size, y.copy(), it, float(np.max(np.abs(res))), jac)
        if (len(steps) >= 2 and steps[-1] > 0.1 * steps[-2]
                and max(np.max(np.abs(res)), abs(g)) <= 1e-13 * (1.0 + np.max(np.abs(y)))):
            # At round-off and the steps no longer shrink: near a branch point the bordered
            # matrix is close to singular and the Newton step is noise, not an improvement.
            return y, it, float(np.max(np.abs(res))), jac
        try:
            d = np.linalg.solve(np.vstack([jac, row]), -np.r_[res, g])
        except np.linalg.LinAlgError:
            return None
        y = y + d
        steps.append(float(np.max(np.abs(d))))
        if np.max(np.abs(d)) <= tol * (1.0 + np.max(np.abs(y))):
            res, jac = prob.fun(y)
            if not np.all(np.isfinite(res)):
                return None
            return y, it, float(np.max(np.abs(res))), jac
    if best is not None and best[0] <= accept * (1.0 + np.max(np.abs(best[1]))):
        return best[1:]
    return None


@dataclasses.dataclass
class _Options:
    step: float
    min_step: float
    max_step: float
    max_points: int
    max_turn: float


def _arclength(prob: _Problem, y0: np.ndarray, t0: np.ndarray, opts: _Options, inside,
               on_point) -> str:
    """Follow F = 0 from (y0, t0); ``inside(y)`` → True while in bounds, else the index
    of the violated bound (to end the branch there); ``on_point`` is called with every
    point (y, tangent, iterations, residual, step, Jacobian there) and ends the walk by
    returning a reason
    (a string). Returns why it stopped."""
    y, t = y0, t0
    ds = opts.step
    for count in range(opts.max_points - 1):
        while True:
            try:
                out = _correct(prob, y + ds * t, t, t @ y + ds)
            except ParameterError:
                # The step left the parameter's physical range: end on the bound if that is
                # where it went, else try a shorter step.
                bound = inside(y + ds * t)
                if bound is not True:
                    return bound(y, t, y + ds * t)
                out = None
            if out is not None:
                yn, it, resn, jac = out
                tn = _tangent(jac, t)
                turn = math.acos(max(-1.0, min(1.0, float(tn @ t))))
                if turn <= opts.max_turn:
                    break
            ds *= 0.5
            if ds < opts.min_step:
                return "step below min_step (Newton fails or the branch turns too sharply)"
        bound = inside(yn)
        if bound is not True:
            return bound(y, t, yn)
        done = on_point(yn, tn, it, resn, ds, jac)
        if done:
            return done
        if count > 3 and np.linalg.norm(yn - y0) < 0.5 * ds and tn @ t0 > 0:
            return "closed curve (back at its start)"
        y, t = yn, tn
        if it <= 3:
            ds = min(1.5 * ds, opts.max_step)
        elif it >= 6:
            ds = max(0.7 * ds, opts.min_step)
    return "max_points reached"


def _bounded(prob: _Problem, lo: float, hi: float, scale: float, row: np.ndarray, record,
             name: str):
    """The ``inside`` test of :func:`_arclength` for a branch continued in its last unknown
    (the parameter, scaled by ``scale``) within [lo, hi]: past a bound, the branch ends on
    it (the point there corrected onto the bound and recorded)."""

    def inside(y):
        p = y[-1] * scale
        if lo <= p <= hi:
            return True

        def finish(y_prev, t_prev, y_out):
            target = (hi if p > hi else lo) / scale
            guess = y_prev + (y_out - y_prev) * (target - y_prev[-1]) / (y_out[-1] - y_prev[-1])
            fin = _correct(prob, guess, row, target)
            if fin is not None:
                record(fin[0], _tangent(fin[3], t_prev), fin[1], fin[2], 0.0, fin[3])
                return f"reached {name} = {target * scale:.12g}"
            return f"left the bounds at {name} = {p:.12g}"

        return finish

    return inside


def _is_root(key: str, val: float, ga: float, gc: float) -> bool:
    """A located sign change is a zero, not a jump or a pole of the test function (the loop
    maximum jumps where a new loop appears beyond the stop; det R_u passes a pole)."""
    if key == "grazing_loop":
        return abs(val) < 1e-9
    return abs(val) <= 1e-6 * max(abs(ga), abs(gc)) + 1e-14


def _brent(fun, a: float, b: float) -> float:
    from scipy.optimize import brentq

    try:
        return float(brentq(fun, a, b, xtol=1e-15, rtol=1e-15, maxiter=200))
    except (ValueError, RuntimeError):
        return math.nan


# ---------------------------------------------------------------------------------------
# one-parameter continuation
# ---------------------------------------------------------------------------------------
def _check_bounds(name: str, bounds: Any, start: float, field: str = "bounds",
                  start_field: str = "start") -> tuple[float, float]:
    if not isinstance(bounds, Sequence) or isinstance(bounds, str) or len(bounds) != 2:
        raise ParameterError(field, bounds, f"a pair (low, high) of {name} values")
    lo = check_range(f"{field}.low", bounds[0])
    hi = check_range(f"{field}.high", bounds[1])
    if not lo < hi:
        raise ParameterError(field, list(bounds), "low < high")
    if not lo <= start <= hi:
        raise ParameterError(start_field, start, f"in the bounds [{lo:g}, {hi:g}]")
    return lo, hi


def _start_state(fam: _Family, point: dict[str, float], branch: int) -> np.ndarray:
    """u of root ``branch`` of the closed-form quadratic at ``point``."""
    out = symmetric_orbit_arrays(fam.system_at(point), [float(point["sigma"])],
                                 [point["force"]], fam.period, stability=False)
    if not np.isfinite(out["v"][0, 0, branch]):
        raise ParameterError("start", {k: point[k] for k in fam.names},
                             f"a point where symmetric branch {branch} exists (the matching "
                             "conditions have no real root here)")
    b = fam.batch(point)
    n = b.ndof
    s0 = out["state0"][0, 0, branch]
    keep = [i for i in range(2 * n) if i not in (b.stop, n + b.stop)]
    return np.r_[s0[keep], out["v"][0, 0, branch], out["phase"][0, 0, branch]]


def _point_data(fam: _Family, ys: Sequence[np.ndarray], m: int, scales: np.ndarray, **kw
                ) -> list[dict[str, Any]]:
    """Orbit data of continued points (rows y); one batch for all when only σ and f vary."""
    pvs = [fam.point(y[m:] * scales) for y in ys]
    us = np.array([y[:m] for y in ys])
    forces = np.array([p["force"] for p in pvs])
    if fam.sigma_only and len(ys) > 1:
        b = symmetric_batch(fam.system_at(pvs[0]), [p["sigma"] for p in pvs], fam.period)
        return _orbit_many(b, forces, us, **kw)
    return [_orbit_data(fam.batch(p), p["force"], u, **kw)
            for p, u in zip(pvs, us, strict=True)]


def _fd_step(value: float, scale: float) -> float:
    return 1e-6 * max(abs(value), scale)


def _family_residual(fam: _Family, scales: np.ndarray, extra=None):
    """F(y) for y = (u, p₁/s₁[, p₂/s₂]): the matching residual (plus ``extra`` rows).

    ``base(y)`` → (R, [∂R/∂u, ∂R/∂p], the stacked matching conditions at σ (and σ ± h
    when σ is continued), the point's parameter values).
    """
    k = len(fam.names)
    isg = fam.names.index("sigma") if "sigma" in fam.names else -1

    def base(y: np.ndarray):
        m = y.size - k
        u = y[:m]
        pv = y[m:] * scales
        pt = fam.point(pv)
        hs = _fd_step(pv[isg], scales[isg]) if isg >= 0 else 0.0
        # σ's difference quotient from one stack of three speeds (one lean evaluation).
        hr = fam.matching(pt, (hs, -hs)) if isg >= 0 else fam.matching(pt)
        res3, jac_u, dforce = _residuals(hr, u, pt["force"])
        res = res3[0]
        cols = []
        for i, nm in enumerate(fam.names):
            if nm == "force":
                cols.append(dforce * scales[i])
                continue
            if i == isg:
                cols.append((res3[1] - res3[2]) / (2.0 * hs) * scales[i])
                continue
            h = _fd_step(pv[i], scales[i])
            sides = []
            for sgn in (1.0, -1.0):
                pq = pv.copy()
                pq[i] += sgn * h
                try:  # one-sided next to the end of the parameter's range (e = 1, ζ = 0)
                    sides.append(_residuals(fam.matching(fam.point(pq)), u, pt["force"])[0][0])
                except ParameterError:
                    sides.append(res)
            width = h * (2.0 - sum(r is res for r in sides))
            cols.append((sides[0] - sides[1]) / width * scales[i])
        return res, np.column_stack([jac_u, *cols]), hr, pt

    if extra is None:
        return lambda y: base(y)[:2], base

    def fun(y: np.ndarray):
        res, jac, hr, pt = base(y)
        g, grow = extra(y, jac, hr, pt)
        return np.r_[res, g], np.vstack([jac, grow])

    return fun, base


def continue_orbits(
    system: Any,
    parameter: str = "sigma",
    start: float = 0.30,
    bounds: Sequence[float] = (0.30, 0.40),
    *,
    sigma: float | None = None,
    force: float | None = None,
    branch: int = 0,
    period: int = 1,
    direction: int = 1,
    step: float | None = None,
    max_step: float | None = None,
    max_points: int = 2000,
    max_turn: float = 0.2,
    events: bool | Sequence[str] = True,
) -> xr.Dataset:
    """Pseudo-arclength continuation of a branch of symmetric impacting orbits.

    Parameters
    ----------
    system : Parameters, Structure or (str, mapping)
        The paper's parameters (μ > 0), a structure with the half-period symmetry
        (:func:`tunedimpact.analysis.structural_orbits.check_symmetric`), or a registered
        structure builder and its parameter values, e.g. ``("paper_blade", {"restitution":
        0.5})``.
    parameter : str
        The continued parameter: ``"sigma"``, ``"force"`` or another name of
        :func:`continuation_parameters` (``"restitution"``, ``"tuning"``, ``"mass_ratio"``,
        ``"zeta1"`` …; for a builder its numeric parameters).
    start : float
        The parameter value where the branch starts (within ``bounds``).
    bounds : (float, float)
        The branch ends where the parameter leaves [low, high] (the last point exactly on
        the bound).
    sigma : float, optional
        The fixed rotor speed σ > 0 when ``parameter`` is not ``"sigma"`` (required then).
    force : float, optional
        The fixed force level f > 0 (default the system's) when ``parameter`` is not
        ``"force"``.
    branch : int
        0 or 1: which root of the matching conditions at ``start`` (0: the larger impact
        speed, as in :func:`~tunedimpact.analysis.orbits.response_curve`).
    period : int
        Odd N (flights of N·T/2).
    direction : int
        +1 or −1: the sign of the first step in the parameter.
    step : float, optional
        First arclength step in the scaled variables (state units and parameter/|start|;
        default 1e-3), 1e-9 ≤ step ≤ 1.
    max_step : float, optional
        Largest step (default 100 × step).
    max_points : int
        2 ≤ points ≤ 100000.
    max_turn : float
        Largest angle (rad, in (0, 1.5]) between consecutive tangents: the curvature control.
    events : bool or sequence of str
        Detect and locate the events of :data:`CONTINUATION_EVENTS` (True: all; a sequence:
        only those kinds; False: none).

    Returns
    -------
    xarray.Dataset
        On dimension ``point``: the parameter (named by it), ``arclength``, ``phase``,
        ``t0``, ``state0`` (on ``state``), ``v`` (z'_j just before the −b impact), ``peak``
        (on ``coordinate``), ``loop``, int8 flags ``sign_ok``, ``physical``, ``stable``,
        ``neutral``, ``max_multiplier``, ``multiplier_real``/``_imag``, ``residual`` (max
        |R|), ``newton_iterations``, ``tangent_parameter``; for Parameters also the paper's
        ``x0``, ``xdot0``, ``ydot0``, ``ydot_minus``, ``peak_x``, ``peak_y``, ``loop_y``.
        On dimension ``event``: ``event_kind``, ``event_<parameter>``, ``event_point``
        (index of the point before it), ``event_residual`` (test function at the root),
        ``event_multiplier_real``/``_imag`` (critical μ), ``event_stable_before``/``_after``,
        ``event_physical_before``/``_after``, ``event_x0`` … (the orbit there). Attributes:
        ``parameter``, ``stop_reason``, the fixed values and the system's parameters.

    Raises
    ------
    ParameterError
        For a bad name or value (one line naming field, value and range), or where the
        branch does not exist at ``start``.

    Examples
    --------
    >>> from tunedimpact.structures.parameters import Parameters
    >>> ds = continue_orbits(Parameters(force=0.002), "sigma", 0.336, (0.336, 0.345))
    >>> sorted(set(ds["event_kind"].values.tolist()))
    ['fold', 'grazing_loop', 'symmetry_breaking']
    """
    return _continue_orbits(system, parameter, start, bounds, sigma=sigma, force=force,
                            branch=branch, period=period, direction=direction, step=step,
                            max_step=max_step, max_points=max_points, max_turn=max_turn,
                            events=events)


def _continue_orbits(system, parameter, start, bounds, *, sigma, force, branch, period,
                     direction, step, max_step, max_points, max_turn, events,
                     until: str | None = None) -> xr.Dataset:
    """:func:`continue_orbits`; ``until`` (an event key) ends the walk at the first point
    past a sign change of that test function (the bracket the event is located in)."""
    if not isinstance(parameter, str):
        raise ParameterError("parameter", parameter, "a parameter name (str)",
                             problem="has the wrong type")
    names = continuation_parameters(system)
    if parameter not in names:
        raise ParameterError("parameter", parameter, f"one of {', '.join(names)}",
                             problem="cannot be continued")
    start = check_range("start", start)
    if parameter != "sigma":
        if sigma is None:
            raise ParameterError("sigma", None, "a fixed rotor speed > 0 when parameter is "
                                 f"{parameter!r}", problem="is missing")
        sigma = check_range("sigma", sigma, 0.0, 1e6, lo_open=True)
    else:
        if sigma is not None:
            raise ParameterError("sigma", sigma, "None when the continued parameter is sigma")
        sigma = start
    if branch not in (0, 1) or isinstance(branch, bool):
        raise ParameterError("branch", branch, "0 or 1")
    if direction not in (1, -1) or isinstance(direction, bool):
        raise ParameterError("direction", direction, "+1 or -1")
    if isinstance(max_points, bool) or not isinstance(max_points, int | np.integer) \
            or not 2 <= max_points <= 100_000:
        raise ParameterError("max_points", max_points, "an integer in [2, 100000]")
    step = 1e-3 if step is None else check_range("step", step, 1e-9, 1.0)
    max_step = 100 * step if max_step is None else check_range("max_step", max_step, step, 10.0)
    max_turn = check_range("max_turn", max_turn, 0.0, 1.5, lo_open=True)
    lo, hi = _check_bounds(parameter, bounds, start)
    keys = _event_keys(events) if events is not False else ()
    values = {"sigma": sigma}
    if force is not None:
        values["force"] = check_range("force", force, 0.0, 1e6, lo_open=True)
    if parameter == "force":
        values["force"] = start
        if not start > 0.0:
            raise ParameterError("start", start, "> 0 (the force level)")
    fam = _Family(system, (parameter,), values, period)
    if parameter != "force" and not fam.fixed["force"] > 0.0:
        raise ParameterError("force", fam.fixed["force"], "> 0 (a forced orbit)")
    fam.fixed.update({parameter: start})
    if parameter in ("sigma", "force"):
        fam.fixed.pop(parameter)
    # The parameter's scale in the arclength: its size, or a tenth of the range from 0.
    scale = max(abs(start), 0.1 * (hi - lo), 1e-12)
    scales = np.array([scale])
    pt0 = fam.point([start])
    u0 = _start_state(fam, pt0, branch)
    fun, base = _family_residual(fam, scales)
    prob = _Problem(fun, u0.size + 1)
    y0 = np.r_[u0, start / scale]
    row = np.zeros(y0.size)
    row[-1] = 1.0
    out = _correct(prob, y0, row, y0[-1])
    if out is None:
        raise ParameterError("start", start, "a point where Newton converges on the branch")
    y0, it0, res0, jac0 = out
    t0 = _tangent(jac0, None)
    if t0[-1] * direction < 0:
        t0 = -t0
    m = u0.size
    gap = fam.batch(pt0).gap
    pts: list[dict[str, Any]] = []

    def record(y, t, it, res, ds, jac=None):
        # The orbit data of the points is computed after the walk, for all of them at once.
        s = 0.0 if not pts else pts[-1]["arclength"] + float(np.linalg.norm(y - pts[-1]["y"]))
        pts.append({"y": y, "t": t, "it": it, "res": res, "ds": ds, "arclength": s,
                    "value": float(y[-1] * scale)})
        if until is not None:
            if until == "fold":
                g = float(t[-1])
            else:
                pt = fam.point(y[m:] * scales)
                g = _tests(_orbit_data(fam.batch(pt), pt["force"], y[:m]), gap)[until]
            prev = pts[-2]["until"] if len(pts) > 1 else math.nan
            pts[-1]["until"] = g
            if math.isfinite(prev) and math.isfinite(g) and prev * g < 0:
                return f"{until} bracketed"
        return None

    record(y0, t0, it0, res0, 0.0, jac0)

    inside = _bounded(prob, lo, hi, scale, row, record, parameter)

    opts = _Options(step, min(1e-10, step), max_step, max_points, max_turn)
    try:
        reason = _arclength(prob, y0, t0, opts, inside, record)
    except ParameterError as exc:  # the parameter left its physical range
        reason = f"stopped: {exc}"
    for p, data in zip(pts, _point_data(fam, [p["y"] for p in pts], m, scales), strict=True):
        p["data"] = data
        p["tests"] = _tests(data, gap)
        p["tests"]["fold"] = float(p["t"][-1])
    evs = _locate_events(prob, pts, fam, m, scale, gap, keys) if keys else []
    return _branch_dataset(fam, pts, evs, parameter, m, reason, branch)


def _point_on(prob: _Problem, p0: dict[str, Any], s: float, accept: float = 0.0):
    """The branch point at arclength offset s from p0 along its tangent (corrected)."""
    y, t = p0["y"], p0["t"]
    out = _correct(prob, y + s * t, t, t @ y + s, accept=accept)
    if out is None:
        return None
    return out[0], _tangent(out[3], t), out[2]


def _event_keys(events: Any) -> tuple[str, ...]:
    """The test functions to watch for ``events`` (True or a sequence of kinds)."""
    if events is True:
        return ("fold", "grazing_saddle_node", "grazing_loop", "symmetry_breaking", "torus")
    if isinstance(events, str) or not isinstance(events, Sequence):
        raise ParameterError("events", events, "True, False or a sequence of "
                             f"{', '.join(CONTINUATION_EVENTS)}")
    keys = []
    for kind in events:
        if kind not in CONTINUATION_EVENTS:
            raise ParameterError("events", kind, f"one of {', '.join(CONTINUATION_EVENTS)}")
        key = "torus" if kind in ("neimark_sacker", "period_doubling") else kind
        if key not in keys:
            keys.append(key)
    return tuple(keys)


def _locate_events(prob, pts, fam: _Family, m: int, scale: float, gap: float,
                   keys: tuple[str, ...]):
    recs = []
    for k in range(len(pts) - 1):
        a, c = pts[k], pts[k + 1]
        span = float(a["t"] @ (c["y"] - a["y"]))
        for key in keys:
            ga, gc = a["tests"][key], c["tests"][key]
            if not (math.isfinite(ga) and math.isfinite(gc)) or ga * gc >= 0:
                continue
            cache: dict[float, Any] = {}

            def g(s, key=key, a=a, cache=cache):
                got = _point_on(prob, a, s)
                if got is None:
                    return math.nan
                y, t, _ = got
                pt = fam.point(y[m:] * np.array([scale]))
                data = _orbit_data(fam.batch(pt), pt["force"], y[:m])
                cache[s] = (y, t, data)
                if key == "fold":
                    return float(t[-1])
                return _tests(data, gap)[key]

            s = _brent(g, 0.0, span)
            if not math.isfinite(s):
                continue
            val = g(s)
            if not _is_root(key, val, ga, gc):
                continue
            y, t, data = cache[s]
            kind = key
            mult = complex(math.nan, math.nan)
            if key == "fold":
                mult = complex(1.0, 0.0)
            if key == "symmetry_breaking":
                kap = data["kappa"][np.argmin(np.abs(data["kappa"] + 1.0))]
                mult = complex(kap) ** 2
            if key == "torus":
                kap = data["kappa"]
                close = [(abs(kap[i] * kap[j] - 1.0), i) for i in range(kap.size)
                         for j in range(i + 1, kap.size)]
                i = min(close)[1]
                if abs(kap[i].imag) < 1e-4 * max(1.0, abs(kap[i])):
                    continue  # a real reciprocal pair: a neutral saddle, no bifurcation
                kind = classify_multiplier(kap[i])
                mult = complex(kap[i]) ** 2
            recs.append({"kind": kind, "index": k, "y": y, "value": float(y[-1] * scale),
                         "arclength": a["arclength"] + s, "residual": float(val),
                         "multiplier": mult, "data": data,
                         "stable_before": a["data"]["stable"], "stable_after": c["data"]["stable"],
                         "physical_before": a["data"]["physical"],
                         "physical_after": c["data"]["physical"]})
    recs.sort(key=lambda r: r["arclength"])
    return recs


# ---------------------------------------------------------------------------------------
# datasets
# ---------------------------------------------------------------------------------------
def _system_attrs(fam: _Family) -> dict[str, Any]:
    if fam.kind == "paper":
        return dict(fam.base.to_attrs())
    attrs = {k: v for k, v in fam.base.attrs.items() if isinstance(v, str | int | float)}
    if fam.builder is not None:
        attrs["builder"] = fam.builder.name
    return attrs


def _orbit_variables(fam: _Family, datas: list[dict[str, Any]], dim: str) -> dict[str, Any]:
    n = fam.ndof
    col = lambda key: np.array([d[key] for d in datas], dtype=float).reshape(len(datas))
    state0 = np.array([d["state0"] for d in datas]).reshape(len(datas), 2 * n)
    peak = np.array([d["peak"] for d in datas]).reshape(len(datas), n)
    kap = np.array([d["kappa"] for d in datas]).reshape(len(datas), 2 * n)
    flag = lambda key: np.array([d[key] for d in datas], dtype=np.int8).reshape(len(datas))
    out: dict[str, Any] = {
        "phase": cf_variable(col("phase"), dim, "forcing phase ωτ₀ mod 2π at the +b impact",
                             "rad"),
        "t0": cf_variable(col("t0"), dim, "impact time τ₀ in [0, T)"),
        "state0": cf_variable(state0, (dim, "state"), "state just after the impact at +b"),
        "v": cf_variable(col("v"), dim, "constrained velocity just before the −b impact"),
        "peak": cf_variable(peak, (dim, "coordinate"), "peak amplitude max|z| over the cycle"),
        "loop": cf_variable(col("loop"), dim, "largest |z_j| at an interior stationary point"),
        "sign_ok": cf_variable(flag("sign_ok"), dim, "arrives at the stop from inside"),
        "physical": cf_variable(flag("physical"), dim,
                                "non-penetrating (Eq. 16) and sign conditions"),
        "stable": cf_variable(flag("stable"), dim,
                              "all Floquet multipliers inside the unit circle"),
        "neutral": cf_variable(flag("neutral"), dim, "largest Floquet multiplier on the unit "
                               "circle to its computed accuracy"),
        "max_multiplier": cf_variable(col("max_multiplier"), dim,
                                      "largest Floquet multiplier modulus"),
        "multiplier_real": cf_variable((kap**2).real, (dim, "multiplier"),
                                       "Floquet multipliers (real part), largest first"),
        "multiplier_imag": cf_variable((kap**2).imag, (dim, "multiplier"),
                                       "Floquet multipliers (imaginary part)"),
    }
    if fam.kind == "paper":
        out.update({
            "x0": cf_variable(state0[:, 0], dim, "blade angle x₀ at the impact", "psi0"),
            "xdot0": cf_variable(state0[:, 2], dim, "blade velocity ẋ₀ just after the impact",
                                 "psi0 omega0"),
            "ydot0": cf_variable(state0[:, 3], dim,
                                 "absorber velocity ẏ₀ just after the impact", "psi0 omega0"),
            "ydot_minus": cf_variable(col("v"), dim, "absorber velocity ẏ⁻ just before the "
                                      "impact at y = −1", "psi0 omega0"),
            "peak_x": cf_variable(peak[:, 0], dim, "peak blade amplitude max|x| over the cycle",
                                  "psi0"),
            "peak_y": cf_variable(peak[:, 1], dim,
                                  "peak absorber amplitude max|y| over the cycle", "psi0"),
            "loop_y": cf_variable(col("loop"), dim,
                                  "largest |y| at an interior stationary point", "psi0"),
        })
    return out


def _coords(fam: _Family) -> dict[str, Any]:
    n = fam.ndof
    if fam.kind == "paper":
        names = ["x", "y"]
    else:
        names = list(fam.base.names)
    return {
        "state": ("state", np.array([*names, *(f"{nm}_dot" for nm in names)]),
                  {"long_name": "state component"}),
        "coordinate": ("coordinate", np.array(names[:n]), {"long_name": "coordinate"}),
        "multiplier": ("multiplier", np.arange(2 * n), {"long_name": "multiplier index"}),
    }


def _param_attrs(name: str, what: str = "") -> dict[str, str]:
    return cf_attrs(f"{what}{_LONG.get(name, name)}", _UNITS.get(name, "1"))


def _branch_dataset(fam: _Family, pts, evs, parameter: str, m: int, reason: str,
                    branch: int) -> xr.Dataset:
    dim = "point"
    data = _orbit_variables(fam, [p["data"] for p in pts], dim)
    data[parameter] = (dim, np.array([p["value"] for p in pts]), _param_attrs(parameter))
    data["arclength"] = cf_variable([p["arclength"] for p in pts], dim,
                                    "arclength from the start (scaled variables)")
    data["residual"] = cf_variable([p["res"] for p in pts], dim,
                                   "max-norm of the matching residual")
    data["newton_iterations"] = cf_variable(np.array([p["it"] for p in pts], dtype=np.int16),
                                            dim, "Newton iterations of the corrector")
    data["tangent_parameter"] = cf_variable([float(p["t"][-1]) for p in pts], dim,
                                            "parameter component of the unit tangent")
    ed = "event"
    data["event_kind"] = (ed, np.array([e["kind"] for e in evs], dtype=str),
                          {"long_name": "event kind"})
    data[f"event_{parameter}"] = (ed, np.array([e["value"] for e in evs], dtype=float),
                                  _param_attrs(parameter, "event: "))
    data["event_point"] = cf_variable(np.array([e["index"] for e in evs], dtype=int), ed,
                                      "index of the branch point before the event")
    data["event_arclength"] = cf_variable(np.array([e["arclength"] for e in evs], dtype=float),
                                          ed, "arclength of the event")
    data["event_residual"] = cf_variable(np.array([e["residual"] for e in evs], dtype=float),
                                         ed, "test function at the located event")
    mult = np.array([e["multiplier"] for e in evs], dtype=complex).reshape(len(evs))
    data["event_multiplier_real"] = cf_variable(mult.real, ed, "critical multiplier (real)")
    data["event_multiplier_imag"] = cf_variable(mult.imag, ed, "critical multiplier (imag)")
    for key in ("stable_before", "stable_after", "physical_before", "physical_after"):
        data[f"event_{key}"] = cf_variable(np.array([e[key] for e in evs], dtype=np.int8)
                                           .reshape(len(evs)), ed,
                                           f"{key.replace('_', ' ')} the event (0/1)")
    if evs:
        ev = _orbit_variables(fam, [e["data"] for e in evs], ed)
        for k in ("phase", "state0", "v", "peak", "max_multiplier", *(("x0", "xdot0", "ydot0")
                                                             if fam.kind == "paper" else ())):
            dims, vals, at = ev[k]
            data[f"event_{k}"] = (dims, vals, at)
    attrs = _system_attrs(fam)
    attrs.update(title=f"Continuation of symmetric orbits in {parameter}",
                 parameter=parameter, stop_reason=reason, start_branch=int(branch),
                 period_n=int(fam.period),
                 **{f"fixed_{k}": float(v) for k, v in fam.fixed.items()})
    return xr.Dataset(data, coords=_coords(fam), attrs=attrs)


# ---------------------------------------------------------------------------------------
# two-parameter continuation of codimension-one points
# ---------------------------------------------------------------------------------------
#: Largest max-norm distance (scaled variables) over which a finite-difference row of a
#: defining condition is reused by the corrector.
_ROW_REUSE = 1e-3


def _condition(kind: str, base, gap: float, m: int, fam: _Family):
    """g(y) and its row for the defining condition of ``kind`` (FD where not exact)."""

    def value(y, jac, hr, pt) -> float:
        if kind == "grazing_saddle_node":
            return float(y[m - 2])
        if kind == "fold":
            ju = jac[:, :m]
            return float(np.linalg.det(ju / np.linalg.norm(ju, axis=1)[:, None]))
        # Only the half map for det(I + K); only the flight scan for the loop.
        data = _orbit_data(fam.batch(pt), pt["force"], y[:m],
                           flights=kind == "grazing_loop",
                           stability=kind != "grazing_loop", flags=False)
        return _tests(data, gap)[_test_key(kind)]

    kept: dict[str, Any] = {}

    def extra(y, jac, hr, pt):
        g = value(y, jac, hr, pt)
        row = np.zeros(y.size)
        if kind == "grazing_saddle_node":
            row[m - 2] = 1.0
            return g, row
        # Forward differences: the row only sets Newton's rate, not the solution (g itself
        # is exact in the residual). Where g needs the orbit checks (the multipliers, the
        # flight scan) a row is kept while the iterates stay within REUSE of where it was
        # formed (a chord step in this one row: the same solution, a few more cheap
        # iterations instead of 2N + 2 orbit evaluations per iteration). R_u does not
        # depend on the unknowns before the phase (H is independent of them), so for the
        # fold those entries are exactly zero.
        if kind != "fold" and "row" in kept and np.max(np.abs(y - kept["y"])) <= _ROW_REUSE:
            return g, kept["row"]
        for i in range(m - 1 if kind == "fold" else 0, y.size):
            h = 1e-7 * max(1.0, abs(y[i]))
            yp = y.copy()
            yp[i] += h
            rp, jp, hp, pp = base(yp)
            row[i] = (value(yp, jp, hp, pp) - g) / h
        kept.update(row=row, y=y.copy())
        return g, row

    return value, extra


def continue_bifurcation(
    system: Any,
    kind: str,
    parameters: tuple[str, str],
    start: tuple[float, float],
    bounds: tuple[Sequence[float], Sequence[float]],
    *,
    sigma: float | None = None,
    force: float | None = None,
    branch: int = 0,
    period: int = 1,
    direction: int = 1,
    step: float | None = None,
    max_step: float | None = None,
    max_points: int = 1000,
    max_turn: float = 0.2,
) -> xr.Dataset:
    """Continue a codimension-one point of the symmetric orbits in two parameters.

    The point (of ``kind``) is first located in the first parameter at the second one's
    start value, on the branch through ``start[0]`` (Brent's method on its test function,
    a bracket searched from ``start[0]`` along the branch by :func:`continue_orbits`); then
    its defining condition is added to the matching conditions and the curve is followed by
    pseudo-arclength. Codimension-two points where other test functions vanish, and the
    curve's extrema in each parameter, are located on the way.

    Parameters
    ----------
    system : Parameters, Structure or (str, mapping)
        As for :func:`continue_orbits`.
    kind : str
        One of :data:`CURVE_KINDS`: ``grazing_saddle_node`` (v = 0; in (σ, f) the impact
        threshold f_cr(σ), Fig. 6), ``grazing_loop``, ``fold``, ``symmetry_breaking``,
        ``period_doubling`` or ``neimark_sacker`` (both: a complex pair of half-map
        eigenvalues on the unit circle, det(K ⊙ K − I) = 0; period doubling where the pair
        is ±i).
    parameters : (str, str)
        The two parameters, e.g. ``("sigma", "force")``; names of
        :func:`continuation_parameters`.
    start : (float, float)
        Where to look for the point: the first parameter's value where the search along the
        branch begins, and the second parameter's (fixed) value for it.
    bounds : ((float, float), (float, float))
        The curve ends where either parameter leaves its [low, high].
    sigma, force : float, optional
        Fixed σ and f when they are not among ``parameters`` (σ then required).
    branch, period, direction, step, max_step, max_points, max_turn
        As for :func:`continue_orbits` (``direction``: sign of the first step in the second
        parameter; ``max_points`` of the curve).

    Returns
    -------
    xarray.Dataset
        On ``point``: both parameters (named by them), ``arclength``, ``residual``, the
        orbit there as in :func:`continue_orbits` and, per point, the test functions
        ``test_<kind>`` of the other conditions. On ``codim2``: ``codim2_kind``
        (``"<curve kind>+<other kind>"`` or ``"extremum_<parameter>"``), both parameters
        (``codim2_<name>``), ``codim2_point`` and ``codim2_residual``. Attributes:
        ``kind``, ``parameters``, ``stop_reason``.

    Examples
    --------
    >>> from tunedimpact.structures.parameters import Parameters
    >>> ds = continue_bifurcation(Parameters(), "grazing_saddle_node", ("sigma", "force"),
    ...                           (0.36, 0.005), ((0.3, 0.45), (0.004, 0.006)), max_points=20)
    >>> bool(abs(ds["residual"]).max() < 1e-10)
    True
    """
    if kind not in CURVE_KINDS:
        raise ParameterError("kind", kind, f"one of {', '.join(CURVE_KINDS)}")
    if (not isinstance(parameters, Sequence) or isinstance(parameters, str)
            or len(parameters) != 2 or not all(isinstance(q, str) for q in parameters)):
        raise ParameterError("parameters", parameters, "two parameter names")
    if not isinstance(start, Sequence) or len(start) != 2:
        raise ParameterError("start", start, "a pair of values (first, second parameter)")
    if not isinstance(bounds, Sequence) or len(bounds) != 2:
        raise ParameterError("bounds", bounds, "a pair of (low, high) pairs")
    p1, p2 = parameters
    names = continuation_parameters(system)
    for q in (p1, p2):
        if q not in names:
            raise ParameterError("parameters", q, f"one of {', '.join(names)}",
                                 problem="cannot be continued")
    if p1 == p2:
        raise ParameterError("parameters", list(parameters), "two different names")
    s1 = check_range("start[0]", start[0])
    s2 = check_range("start[1]", start[1])
    b1 = _check_bounds(p1, bounds[0], s1, "bounds[0]", "start[0]")
    b2 = _check_bounds(p2, bounds[1], s2, "bounds[1]", "start[1]")
    if isinstance(max_points, bool) or not isinstance(max_points, int | np.integer) \
            or not 2 <= max_points <= 100_000:
        raise ParameterError("max_points", max_points, "an integer in [2, 100000]")
    if direction not in (1, -1) or isinstance(direction, bool):
        raise ParameterError("direction", direction, "+1 or -1")
    step = 1e-3 if step is None else check_range("step", step, 1e-9, 1.0)
    max_step = 100 * step if max_step is None else check_range("max_step", max_step, step, 10.0)
    max_turn = check_range("max_turn", max_turn, 0.0, 1.5, lo_open=True)
    # 1. Locate the point in p1 at p2 = s2 along the branch.
    fixed: dict[str, Any] = {}
    if "sigma" not in parameters:
        fixed["sigma"] = sigma
    elif sigma is not None:
        raise ParameterError("sigma", sigma, "None when sigma is continued")
    if "force" not in parameters and force is not None:
        fixed["force"] = force
    sys2 = system
    other = {p2: s2}
    if p2 == "sigma":
        fixed["sigma"] = s2
    elif p2 == "force":
        fixed["force"] = s2
    else:
        sys2 = _Family(system, (p2,), {"sigma": 1.0}, period).system_at(other) \
            if not isinstance(system, tuple | list) else (system[0], {**system[1], p2: s2})
    kw = {k: v for k, v in fixed.items() if k != p1}
    opts1 = {"sigma": kw.get("sigma"), "force": kw.get("force"), "branch": branch,
             "period": period, "direction": 1, "step": step, "max_step": None,
             "max_points": 2000, "max_turn": max_turn, "events": [kind]}
    # The walk ends at the first sign change of the test function; where that is a jump,
    # not a root (the loop maximum), the whole branch is walked as before.
    one = _continue_orbits(sys2, p1, s1, b1, **opts1, until=_test_key(kind))
    found = np.nonzero(one["event_kind"].values == kind)[0]
    if found.size == 0 and one.attrs["stop_reason"] == f"{_test_key(kind)} bracketed":
        one = _continue_orbits(sys2, p1, s1, b1, **opts1)
        found = np.nonzero(one["event_kind"].values == kind)[0]
    if found.size == 0:
        raise ParameterError("start", [s1, s2],
                             f"a start from which the branch reaches a {kind} point in "
                             f"{p1} within {list(b1)} (none found)")
    e0 = int(found[0])
    v1 = float(one[f"event_{p1}"].values[e0])
    # 2. The curve.
    values = {"sigma": fixed.get("sigma", v1 if p1 == "sigma" else s2)}
    if "force" in fixed:
        values["force"] = fixed["force"]
    return _follow_curve(system, kind, (p1, p2), (v1, s2), (b1, b2), values, period,
                         state0=one["event_state0"].values[e0], v=one["event_v"].values[e0],
                         phase=one["event_phase"].values[e0], direction=direction,
                         step=step, max_step=max_step, max_points=max_points,
                         max_turn=max_turn)


def _follow_curve(system, kind: str, names: tuple[str, str], at: tuple[float, float],
                  bounds, values: dict[str, float], period: int, *, state0, v, phase,
                  direction: int, step: float, max_step: float, max_points: int,
                  max_turn: float, sign_ok_only: bool = False) -> xr.Dataset:
    """The curve of ``kind`` in ``names`` through the point ``at`` (its orbit: state0, v,
    phase), by pseudo-arclength on the matching conditions and the defining condition.

    ``sign_ok_only``: end the curve where its orbit's impact velocity v turns positive (the
    orbit would arrive at the stop from outside: no motion of the system, so no boundary
    of an operating map)."""
    p1, p2 = names
    v1, s2 = at
    b1, b2 = bounds
    fam = _Family(system, (p1, p2), values, period)
    for nm in (p1, p2):
        fam.fixed.pop(nm, None)
    if not fam.point([v1, s2])["force"] > 0:
        raise ParameterError("force", 0.0, "> 0 (a forced orbit)")
    scales = np.array([max(abs(v1), 0.1 * (b1[1] - b1[0]), 1e-12),
                       max(abs(s2), 0.1 * (b2[1] - b2[0]), 1e-12)])
    pt = fam.point([v1, s2])
    b0 = fam.batch(pt)
    n = b0.ndof
    keep = [i for i in range(2 * n) if i not in (b0.stop, n + b0.stop)]
    u0 = np.r_[np.asarray(state0)[keep], v, phase]
    m = u0.size
    gap = b0.gap
    _, base = _family_residual(fam, scales)
    _, extra = _condition(kind, base, gap, m, fam)
    fun, _ = _family_residual(fam, scales, extra)
    prob = _Problem(fun, m + 2)
    y0 = np.r_[u0, v1 / scales[0], s2 / scales[1]]
    row = np.zeros(y0.size)
    row[-1] = 1.0
    out = _correct(prob, y0, row, y0[-1])
    if out is None:
        raise ParameterError("start", [v1, s2], f"a {kind} point where Newton converges")
    y0, it0, res0, jac0 = out
    t0 = _tangent(jac0, None)
    if t0[-1] * direction < 0:
        t0 = -t0
    pts: list[dict[str, Any]] = []
    others = [k for k in _TEST_KEYS if k != _test_key(kind)]

    def tests_of(y, t, data, ju=None):
        tst = _tests(data, gap)
        out_ = {}
        for k in others:
            if k == "fold":
                # R_u at the point: the corrector's last Jacobian (evaluated there).
                ju = base(y)[1][:, :m] if ju is None else ju
                out_[k] = float(np.linalg.det(ju / np.linalg.norm(ju, axis=1)[:, None]))
            else:
                out_[k] = tst[k]
        out_[f"extremum_{p1}"] = float(t[m])
        out_[f"extremum_{p2}"] = float(t[m + 1])
        return out_

    def tests_at(y, t):
        pt_ = fam.point(y[m:] * scales)
        data = _orbit_data(fam.batch(pt_), pt_["force"], y[:m])
        return data, tests_of(y, t, data)

    def record(y, t, it, res, ds, jac=None):
        # The orbit data and test functions are computed after the walk, for all points.
        s = 0.0 if not pts else pts[-1]["arclength"] + float(np.linalg.norm(y - pts[-1]["y"]))
        pts.append({"y": y, "t": t, "it": it, "res": res, "arclength": s,
                    "values": y[m:] * scales, "ju": None if jac is None else jac[:m, :m]})
        if sign_ok_only and kind != "grazing_saddle_node" and len(pts) > 1 and y[m - 2] > 0:
            return "the orbit's impact velocity turned positive (v > 0)"
        return None

    record(y0, t0, it0, res0, 0.0, jac0)
    los = np.array([b1[0], b2[0]]) / scales
    his = np.array([b1[1], b2[1]]) / scales

    def inside(y):
        q = y[m:]
        if np.all(q >= los) and np.all(q <= his):
            return True

        def finish(y_prev, t_prev, y_out):
            # End on the first bound crossed (linear interpolation of the crossing).
            best = None
            for i in range(2):
                for bd in (los[i], his[i]):
                    dq = y_out[m + i] - y_prev[m + i]
                    if dq == 0:
                        continue
                    lam = (bd - y_prev[m + i]) / dq
                    if 0 <= lam <= 1 and (best is None or lam < best[0]):
                        best = (lam, i, bd)
            if best is None:
                return "left the bounds"
            lam, i, bd = best
            r = np.zeros(y_prev.size)
            r[m + i] = 1.0
            fin = _correct(prob, y_prev + lam * (y_out - y_prev), r, bd)
            if fin is not None:
                record(fin[0], _tangent(fin[3], t_prev), fin[1], fin[2], 0.0, fin[3])
            return f"reached the bound {(p1, p2)[i]} = {bd * scales[i]:.12g}"

        return finish

    opts = _Options(step, min(1e-10, step), max_step, max_points, max_turn)
    try:
        reason = _arclength(prob, y0, t0, opts, inside, record)
    except ParameterError as exc:
        reason = f"stopped: {exc}"
    for p, data in zip(pts, _point_data(fam, [p["y"] for p in pts], m, scales), strict=True):
        p["data"] = data
        p["tests"] = tests_of(p["y"], p["t"], data, p["ju"])
    cod = _locate_codim2(prob, pts, tests_at, kind)
    return _curve_dataset(fam, pts, cod, kind, (p1, p2), reason)


def _locate_codim2(prob, pts, tests_at, kind):
    recs = []
    for k in range(len(pts) - 1):
        a, c = pts[k], pts[k + 1]
        span = float(a["t"] @ (c["y"] - a["y"]))
        for key, ga in a["tests"].items():
            gc = c["tests"][key]
            if not (math.isfinite(ga) and math.isfinite(gc)) or ga * gc >= 0:
                continue
            cache: dict[float, Any] = {}

            def g(s, key=key, a=a, cache=cache):
                got = _point_on(prob, a, s)
                if got is None:
                    return math.nan
                y, t, _ = got
                cache[s] = (y, t)
                return tests_at(y, t)[1][key]

            s = _brent(g, 0.0, span)
            if not math.isfinite(s):
                continue
            val = g(s)
            if not _is_root(key, val, ga, gc):
                continue
            y, _t = cache[s]
            name = key if key.startswith("extremum_") else f"{kind}+{key}"
            if key == "torus":
                # Which pair is on the unit circle: a complex one (period doubling or
                # Neimark–Sacker); a real reciprocal pair (a neutral saddle) is no point.
                kap = tests_at(y, _t)[0]["kappa"]
                close = [(abs(kap[i] * kap[j] - 1.0), i) for i in range(kap.size)
                         for j in range(i + 1, kap.size)]
                i = min(close)[1]
                if abs(kap[i].imag) < 1e-4 * max(1.0, abs(kap[i])):
                    continue
                name = f"{kind}+{classify_multiplier(kap[i])}"
            recs.append({"kind": name, "index": k, "y": y, "arclength": a["arclength"] + s,
                         "residual": float(val)})
    recs.sort(key=lambda r: r["arclength"])
    return recs


def _curve_dataset(fam: _Family, pts, cod, kind: str, names: tuple[str, str], reason: str
                   ) -> xr.Dataset:
    dim = "point"
    data = _orbit_variables(fam, [p["data"] for p in pts], dim)
    for i, nm in enumerate(names):
        data[nm] = (dim, np.array([p["values"][i] for p in pts]), _param_attrs(nm))
    data["arclength"] = cf_variable([p["arclength"] for p in pts], dim,
                                    "arclength from the start (scaled variables)")
    data["residual"] = cf_variable([p["res"] for p in pts], dim,
                                   "max-norm of the extended residual (matching conditions "
                                   "and the defining condition)")
    for key in pts[0]["tests"]:
        data[f"test_{key}"] = cf_variable([p["tests"][key] for p in pts], dim,
                                          f"test function of {key} along the curve")
    cd = "codim2"
    m = pts[0]["y"].size - 2
    scales = np.array([pts[0]["values"][i] / pts[0]["y"][m + i] for i in range(2)])
    data["codim2_kind"] = (cd, np.array([r["kind"] for r in cod], dtype=str),
                           {"long_name": "codimension-two point kind"})
    for i, nm in enumerate(names):
        data[f"codim2_{nm}"] = (cd, np.array([float(r["y"][m + i] * scales[i]) for r in cod]),
                                _param_attrs(nm, "codimension-two point: "))
    data["codim2_point"] = cf_variable(np.array([r["index"] for r in cod], dtype=int), cd,
                                       "index of the curve point before it")
    data["codim2_residual"] = cf_variable(np.array([r["residual"] for r in cod], dtype=float),
                                          cd, "test function at the located point")
    attrs = _system_attrs(fam)
    attrs.update(title=f"Two-parameter continuation of {kind} in ({names[0]}, {names[1]})",
                 kind=kind, parameters=f"{names[0]},{names[1]}", stop_reason=reason,
                 period_n=int(fam.period),
                 **{f"fixed_{k}": float(v) for k, v in fam.fixed.items()})
    return xr.Dataset(data, coords=_coords(fam), attrs=attrs)


# ---------------------------------------------------------------------------------------
# general impact sequences (multi-segment shooting) in σ
# ---------------------------------------------------------------------------------------
def continue_periodic_orbit(
    system: Any,
    orbit: Any,
    bounds: Sequence[float],
    *,
    direction: int = 1,
    step: float | None = None,
    max_step: float | None = None,
    max_points: int = 2000,
    max_turn: float = 0.2,
) -> xr.Dataset:
    """Pseudo-arclength continuation in σ of any periodic impacting orbit (fixed sequence).

    The unknowns are the shooting unknowns of :func:`~tunedimpact.analysis.orbits.periodic_orbit`
    (per impact its time and state without the coordinate its surface fixes), with the times
    written as forcing phases ωτᵢ so that they stay of one size along σ; the residual and
    its Jacobian are those of the shooting (∂/∂σ by central differences). Events: ``fold``
    (σ component of the tangent), ``branch_point`` (det(I − M) = 0 off a fold, M the
    monodromy: a multiplier through +1, e.g. the symmetry breaking of a symmetric orbit),
    ``period_doubling`` (det(I + M) = 0) and ``neimark_sacker`` (a complex pair through
    |μ| = 1), each located by Brent's method on the arclength, and ``grazing`` (the orbit's
    ``physical`` flag changes: an impact velocity or an interior gap reaching zero), located
    by bisection on the arclength to 1e-13.

    Parameters
    ----------
    system : Parameters or Structure
        As for :func:`~tunedimpact.analysis.orbits.periodic_orbit` (σ is the parameter).
    orbit : Orbit
        The starting orbit (e.g. from :func:`~tunedimpact.analysis.orbits.periodic_orbit` or
        :func:`~tunedimpact.analysis.orbits.bifurcating_orbit`); its σ within ``bounds``.
    bounds : (float, float)
        σ range; the branch ends on its ends.
    direction, step, max_step, max_points, max_turn
        As for :func:`continue_orbits`.

    Returns
    -------
    xarray.Dataset
        On ``point``: ``sigma``, ``arclength``, ``times`` and ``states`` (on ``impact`` and
        ``state``: post-impact data of each impact), ``peak`` (max |z| of the first free
        coordinate), int8 ``physical``, ``stable``, ``neutral``, ``max_multiplier``,
        ``multiplier_real``/``_imag``, ``residual``, ``tangent_parameter``. On ``event``:
        ``event_kind``, ``event_sigma``, ``event_point``, ``event_residual``,
        ``event_multiplier_real``/``_imag``.
    """
    from .orbits import Orbit, flight_model, impact_surfaces, periodic_orbit, shooting_residual

    if not isinstance(orbit, Orbit):
        raise ParameterError("orbit", type(orbit).__name__, "an Orbit", problem="has the wrong type")
    if orbit.linear_system is not None:
        raise ParameterError("orbit", "<LinearSystem orbit>", "an orbit of Parameters or a "
                             "Structure (σ is the continued parameter)")
    lo, hi = _check_bounds("sigma", bounds, float(orbit.sigma))
    if direction not in (1, -1) or isinstance(direction, bool):
        raise ParameterError("direction", direction, "+1 or -1")
    if isinstance(max_points, bool) or not isinstance(max_points, int | np.integer) \
            or not 2 <= max_points <= 100_000:
        raise ParameterError("max_points", max_points, "an integer in [2, 100000]")
    step = 1e-3 if step is None else check_range("step", step, 1e-9, 1.0)
    max_step = 100 * step if max_step is None else check_range("max_step", max_step, step, 10.0)
    max_turn = check_range("max_turn", max_turn, 0.0, 1.5, lo_open=True)
    stops = np.asarray(orbit.stops, int)
    cons = (np.zeros(len(stops), np.int64) if orbit.constraints is None
            else np.asarray(orbit.constraints, np.int64))
    periods = int(orbit.periods)
    k = len(stops)
    fm0 = flight_model(system, orbit.sigma)
    surf = impact_surfaces(fm0.system)
    mm = 2 * fm0.system.ndof
    scale = max(abs(orbit.sigma), 0.1 * (hi - lo))

    def unpack(y):
        sg = float(y[-1] * scale)
        fm = flight_model(system, sg)
        z = y[:-1].reshape(k, mm).copy()
        z[:, 0] /= fm.omega
        return fm, z, sg

    def fun(y):
        fm, z, sg = unpack(y)
        tc = periods * 2.0 * math.pi / fm.omega
        res, jac = shooting_residual(fm, z, stops, tc, cons)
        jac = jac * np.tile([1.0 / fm.omega] + [1.0] * (mm - 1), k)
        h = 1e-6 * max(sg, scale)
        col = []
        for sgn in (1.0, -1.0):
            f2 = flight_model(system, sg + sgn * h)
            z2 = y[:-1].reshape(k, mm).copy()
            z2[:, 0] /= f2.omega
            col.append(shooting_residual(f2, z2, stops, periods * 2.0 * math.pi / f2.omega,
                                          cons)[0])
        dcol = (col[0] - col[1]) / (2.0 * h) * scale
        return res, np.column_stack([jac, dcol])

    w0 = np.column_stack([fm0.omega * np.asarray(orbit.times, float),
                          np.array([orbit.states[i, surf[int(c)].keep]
                                    for i, c in enumerate(cons)])]).ravel()
    prob = _Problem(fun, w0.size + 1)
    y0 = np.r_[w0, orbit.sigma / scale]
    row = np.zeros(y0.size)
    row[-1] = 1.0
    out = _correct(prob, y0, row, y0[-1])
    if out is None:
        raise ParameterError("orbit", f"sigma = {orbit.sigma:g}", "a converged periodic orbit")
    y0, it0, res0, jac0 = out
    t0 = _tangent(jac0, None)
    if t0[-1] * direction < 0:
        t0 = -t0

    def orbit_at(y):
        fm, z, sg = unpack(y)
        states = np.array([surf[int(c)].state(z[i, 1:], int(stops[i]))
                           for i, c in enumerate(cons)])
        seed = {"times": z[:, 0], "states": states, "stops": stops, "periods": periods,
                "constraints": cons}
        return periodic_orbit(system, sg, seed, max_iter=3)

    def tests(o, t):
        # Products over the multipliers, each factor scaled to O(1): det(I ∓ M) itself is
        # tiny where other multipliers sit near 1, below the rounding of a determinant.
        mu = np.asarray(o.multipliers)
        ok = np.all(np.isfinite(mu))
        norm = np.prod(1.0 + np.abs(mu))
        return {"fold": float(t[-1]),
                "branch_point": float(np.prod(1.0 - mu).real / norm) if ok else math.nan,
                "period_doubling": float(np.prod(1.0 + mu).real / norm) if ok else math.nan,
                "torus": _pair_test(mu) if ok else math.nan,
                "grazing": 1.0 if o.physical else -1.0}

    pts: list[dict[str, Any]] = []

    def record(y, t, it, res, ds, jac=None):
        o = orbit_at(y)
        s = 0.0 if not pts else pts[-1]["arclength"] + float(np.linalg.norm(y - pts[-1]["y"]))
        pts.append({"y": y, "t": t, "it": it, "res": res, "orbit": o, "tests": tests(o, t),
                    "arclength": s})

    record(y0, t0, it0, res0, 0.0, jac0)

    inside = _bounded(prob, lo, hi, scale, row, record, "sigma")

    opts = _Options(step, min(1e-10, step), max_step, max_points, max_turn)
    try:
        reason = _arclength(prob, y0, t0, opts, inside, record)
    except ParameterError as exc:
        reason = f"stopped: {exc}"
    evs = []
    for i in range(len(pts) - 1):
        a, c = pts[i], pts[i + 1]
        span = float(a["t"] @ (c["y"] - a["y"]))
        for key, ga in a["tests"].items():
            gc = c["tests"][key]
            if not (math.isfinite(ga) and math.isfinite(gc)) or ga * gc >= 0:
                continue
            cache: dict[float, Any] = {}

            def g(s, key=key, a=a, cache=cache):
                got = _point_on(prob, a, s, accept=1e-10 if key == "branch_point" else 0.0)
                if got is None:
                    return math.nan
                o = orbit_at(got[0])
                cache[s] = (got[0], o)
                return tests(o, got[1])[key]

            if key == "grazing":  # a flag: bisection on the arclength
                sa, sc = 0.0, span
                for _ in range(60):
                    mid = 0.5 * (sa + sc)
                    gm = g(mid)
                    if not math.isfinite(gm):
                        break
                    if gm * ga > 0:
                        sa = mid
                    else:
                        sc = mid
                    if sc - sa <= 1e-13 * max(1.0, abs(span)):
                        break
                s = 0.5 * (sa + sc)
                val = sc - sa
            else:
                s = _brent(g, 0.0, span)
                if not math.isfinite(s):
                    continue
                val = g(s)
                if not _is_root(key, val, ga, gc):
                    continue
            if s not in cache:
                g(s)
            y, o = cache[s]
            kind = key
            mult = complex(math.nan, math.nan)
            mus = np.asarray(o.multipliers)
            if key == "branch_point":
                if a["tests"]["fold"] * c["tests"]["fold"] < 0:
                    continue  # the fold's own multiplier +1
                mult = complex(mus[np.argmin(np.abs(mus - 1.0))])
            elif key == "period_doubling":
                mult = complex(mus[np.argmin(np.abs(mus + 1.0))])
            elif key == "torus":
                j = int(np.argmin(np.abs(np.abs(mus) - 1.0) + 10.0 * (np.abs(mus.imag) < 1e-8)))
                if abs(mus[j].imag) < 1e-4:
                    continue
                kind, mult = "neimark_sacker", complex(mus[j])
            elif key == "fold":
                mult = complex(1.0, 0.0)
            evs.append({"kind": kind, "index": i, "value": float(y[-1] * scale),
                        "arclength": a["arclength"] + s, "residual": float(val),
                        "multiplier": mult})
    evs.sort(key=lambda r: r["arclength"])
    return _general_dataset(system, pts, evs, reason, k, mm)


def _general_dataset(system, pts, evs, reason: str, k: int, mm: int) -> xr.Dataset:
    dim, ed = "point", "event"
    orbs = [p["orbit"] for p in pts]
    mult = np.array([np.asarray(o.multipliers) for o in orbs]).reshape(len(orbs), mm)
    flag = lambda key: np.array([getattr(o, key) for o in orbs], dtype=np.int8)
    data: dict[str, Any] = {
        "sigma": (dim, np.array([o.sigma for o in orbs]), _param_attrs("sigma")),
        "arclength": cf_variable([p["arclength"] for p in pts], dim,
                                 "arclength from the start (scaled variables)"),
        "times": cf_variable(np.array([o.times for o in orbs]).reshape(len(orbs), k),
                             (dim, "impact"), "impact times τᵢ"),
        "states": cf_variable(np.array([o.states for o in orbs]).reshape(len(orbs), k, mm),
                              (dim, "impact", "state"), "state just after each impact"),
        "peak": cf_variable([o.peak_x for o in orbs], dim,
                            "peak |z| of the first free coordinate over the cycle"),
        "physical": cf_variable(flag("physical"), dim, "every flight inside its stops"),
        "stable": cf_variable(flag("stable"), dim, "all multipliers inside the unit circle"),
        "neutral": cf_variable(flag("neutral"), dim, "largest multiplier on the unit circle"),
        "max_multiplier": cf_variable(np.abs(mult[:, 0]), dim, "largest multiplier modulus"),
        "multiplier_real": cf_variable(mult.real, (dim, "multiplier"),
                                       "Floquet multipliers (real part), largest first"),
        "multiplier_imag": cf_variable(mult.imag, (dim, "multiplier"),
                                       "Floquet multipliers (imaginary part)"),
        "residual": cf_variable([p["res"] for p in pts], dim,
                                "max-norm of the shooting residual"),
        "tangent_parameter": cf_variable([float(p["t"][-1]) for p in pts], dim,
                                         "σ component of the unit tangent"),
        "event_kind": (ed, np.array([e["kind"] for e in evs], dtype=str),
                       {"long_name": "event kind"}),
        "event_sigma": (ed, np.array([e["value"] for e in evs], dtype=float),
                        _param_attrs("sigma", "event: ")),
        "event_point": cf_variable(np.array([e["index"] for e in evs], dtype=int), ed,
                                   "index of the branch point before the event"),
        "event_residual": cf_variable(np.array([e["residual"] for e in evs], dtype=float), ed,
                                      "test function (bracket width for grazing) at the event"),
    }
    em = np.array([e["multiplier"] for e in evs], dtype=complex).reshape(len(evs))
    data["event_multiplier_real"] = cf_variable(em.real, ed, "critical multiplier (real)")
    data["event_multiplier_imag"] = cf_variable(em.imag, ed, "critical multiplier (imag)")
    attrs = dict(system.to_attrs()) if isinstance(system, Parameters) else {
        kk: v for kk, v in system.attrs.items() if isinstance(v, str | int | float)}
    attrs.update(title="Continuation in σ of a periodic impacting orbit", parameter="sigma",
                 stop_reason=reason, impacts=int(k), periods=int(orbs[0].periods))
    return xr.Dataset(data, attrs=attrs)
