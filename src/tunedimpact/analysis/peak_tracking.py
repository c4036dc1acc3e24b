"""Peak tracking: the peak blade response through resonance as the solution of an augmented
system, continued in a parameter (Fig. 11 as continuation curves).

What is tracked
---------------
The peak is the one :func:`tunedimpact.analysis.sweeps.peak_response` (``method="orbits"``)
reads off a σ grid: at each speed the *candidates* are the symmetric period-N impacting
orbits that count (``reading="periodic"``, the paper's: they arrive from inside, ẏ⁻ < 0,
and are Floquet-stable, penetrating allowed; ``reading="physical"``: also non-penetrating,
Eq. 16; ``reading="linear"``: none, the non-impacting response alone, as its
``x_max_linear``) with their exact peak max|x| over the cycle, and the non-impacting linear response
where it fits the rattle space (f|Y(σ)| ≤ 1) with amplitude f|X(σ)|. The envelope is the
largest candidate and x_max the largest envelope value over [σ_min, σ_max]. Here x_max is not
read off a grid: it is the largest of the *features* of the envelope, each the solution of a
small system:

``orbit_max``
    an interior maximum of one root's peak P_b(σ): the orbit's matching conditions (solved
    in closed form at every σ, :mod:`tunedimpact.analysis.orbits`) together with
    g(σ) = dP_b/dσ = 0. Newton on g with g and g' = d²P_b/dσ² by central differences of
    step h = 1e-7 σ (three orbit solves per iteration, one batched call), safeguarded by
    bisection inside a bracket where g changes sign; a kink of P_b (two stationary points
    of x(τ) exchanging) is a root of the bracket too and is located by the bisection.
``orbit_edge``
    the end of the range where an orbit counts: a fold (the quadratic's discriminant
    vanishes), a grazing saddle-node (ẏ⁻ = 0), a loss of stability (largest |μ| = 1), or,
    for the physical reading, an interior-loop grazing (max|y| = 1). The test quantity of
    that condition, signed so that it is negative where the orbit counts, is located by
    the Illinois variant of regula falsi inside a bracket kept on both sides of the edge
    (bisection where the quantity is undefined), to 1e-14 in σ; the value is P_b at the
    counting end of the bracket (the envelope's supremum there).
``linear_max`` / ``linear_edge``
    the non-impacting response in closed form (:func:`tunedimpact.analysis.linear.complex_amplitudes`,
    no orbit solve): an interior maximum of f|X(σ)| where f|Y| ≤ 1 (with damping), or the
    speed where f|Y(σ)| = 1 (the linear response reaches the stops), by bounded Brent and
    Brent's root finder on a dense closed-form grid's brackets.
``range_end``
    σ_min or σ_max when the envelope is largest there.

Continuation
------------
:func:`track_peak` follows the features over a list of values of one parameter (``force``,
``mass_ratio``, ``tuning``, ``restitution``, ``alpha``, ``delta``, ``zeta1``, ``zeta2``):
each orbit feature's σ is predicted by secant extrapolation from the two previous values and
corrected by its own condition in a bracket around the prediction. The features are found
by a coarse scan (:func:`~tunedimpact.analysis.sweeps.peak_grid`: uniform speeds plus a
cluster at each resonance) at the first value, every ``rescan_every`` values, and whenever a
feature is lost (its corrector ends on its bracket's end, or the orbit stops counting);
a feature born between two scans is found at the next one. The linear features are
recomputed at every value (closed form). Every orbit solve (one (σ, f) point of
:func:`~tunedimpact.analysis.orbits.symmetric_orbit_arrays`) is counted.

Accuracy: on the paper's set (tests/test_peak_tracking.py) the tracked x_max agrees with the
maximum of a 2000-point grid refined by bounded Brent between the grid neighbours to 1e-6
relative or better, with far fewer orbit solves (numbers in docs/theory.md, "Peak tracking").
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import xarray as xr

from .._labels import cf_attrs, cf_variable
from ..structures.parameters import ParameterError, Parameters, check_range

__all__ = [
    "PEAK_FEATURES",
    "READINGS",
    "TRACK_PARAMETERS",
    "PeakPoint",
    "find_peak",
    "fitting_peak",
    "grid_peak",
    "track_peak",
]

#: Which orbits count (as :func:`~tunedimpact.analysis.sweeps.peak_response`'s readings).
READINGS = ("periodic", "physical", "linear")
#: Parameters :func:`track_peak` continues in.
TRACK_PARAMETERS = ("force", "mass_ratio", "tuning", "restitution", "alpha", "delta",
                    "zeta1", "zeta2")
#: Kinds of envelope feature a tracked peak can sit on.
PEAK_FEATURES = ("orbit_max", "orbit_edge", "linear_max", "linear_edge", "range_end")

# Central-difference step of dP/dσ relative to σ: P is exact to ~1e-14 relative (closed-form
# flights, stationary points to round-off), so the derivative's round-off error ~1e-7 is far
# below what moves the maximiser (the peaks are ~1e-4 wide in σ).
_FD_REL = 1e-7
# σ tolerance of the edge location (absolute; σ ~ 0.3).
_EDGE_XTOL = 1e-14
_NEWTON_XTOL = 1e-12
_MAX_ITER = 60
# Dense closed-form grid for the linear response's brackets.
_LINEAR_POINTS = 4001


@dataclasses.dataclass
class _Counter:
    solves: int = 0


@dataclasses.dataclass
class _Feature:
    kind: str  # "orbit_max", "orbit_edge", "range_end"
    branch: int
    sigma: float
    value: float
    side: int = 0  # orbit_edge: +1 if the orbit stops counting above sigma, -1 below
    cause: str = ""  # orbit_edge: fold, grazing_saddle_node, stability, grazing_loop
    history: list = dataclasses.field(default_factory=list)  # (parameter value, sigma)


@dataclasses.dataclass(frozen=True)
class PeakPoint:
    """The tracked peak at one parameter value.

    Attributes
    ----------
    x_max : float
        Peak blade amplitude (units of ψ₀), NaN if no candidate response exists.
    sigma : float
        σ = Ω/ω₀ where it is reached.
    kind : str
        One of :data:`PEAK_FEATURES`.
    branch : int
        Root (0: larger impact speed, 1) of an orbit feature; −1 for the linear response.
    cause : str
        For ``orbit_edge``: ``fold``, ``grazing_saddle_node``, ``stability`` or
        ``grazing_loop``; else empty.
    impact_velocity : float
        |ẏ⁻| of the orbit at the peak (units of ψ₀ω₀; 0 for the linear response).
    orbit_solves : int
        Orbit solves ((σ, f) points) spent on this value.
    """

    x_max: float
    sigma: float
    kind: str
    branch: int
    cause: str
    impact_velocity: float
    orbit_solves: int


# ---------------------------------------------------------------------------------------
# the orbit side: one force, a few speeds
# ---------------------------------------------------------------------------------------
class _Orbits:
    """Orbit quantities at (p, f) for arrays of σ, with the reading's rule and a counter."""

    def __init__(self, p: Parameters, force: float, reading: str, period: int,
                 counter: _Counter):
        self.p, self.f, self.reading, self.period, self.counter = p, force, reading, period, counter

    def __call__(self, sig: Any) -> dict[str, np.ndarray]:
        from .orbits import symmetric_orbit_arrays

        s = np.atleast_1d(np.asarray(sig, dtype=float))
        self.counter.solves += s.size
        out = symmetric_orbit_arrays(self.p, s, [self.f], self.period, stability=True)
        res = {k: out[k][:, 0] for k in ("peak_x", "v", "max_multiplier", "loop",
                                         "exists", "sign_ok", "stable", "physical")}
        # The discriminant is one per (σ, f), shared by both roots.
        res["disc"] = np.repeat(out["disc"][:, 0, None], 2, axis=1)
        valid = res["sign_ok"] & res["stable"]
        if self.reading == "physical":
            valid = valid & res["physical"]
        elif self.reading == "linear":
            valid = np.zeros_like(valid)
        res["valid"] = valid
        return res

    def test(self, sig: float, branch: int, cause: str) -> tuple[float, bool, float, float]:
        """(signed test quantity: < 0 where the orbit counts, counts, P, |v|) at one σ."""
        o = self(sig)
        ok = bool(o["valid"][0, branch])
        q = {"fold": -o["disc"][0, branch], "grazing_saddle_node": o["v"][0, branch],
             "stability": o["max_multiplier"][0, branch] - 1.0,
             "grazing_loop": o["loop"][0, branch] - 1.0}.get(cause, np.nan)
        mag = abs(q) if np.isfinite(q) and q != 0.0 else 1.0
        return (-mag if ok else mag), ok, float(o["peak_x"][0, branch]), float(
            abs(o["v"][0, branch]))


def _cause(o: dict, k: int, b: int, reading: str) -> str:
    """Why root b does not count at index k (the first failing condition)."""
    if not o["exists"][k, b]:
        return "fold"
    if not o["sign_ok"][k, b]:
        return "grazing_saddle_node"
    if not o["stable"][k, b]:
        return "stability"
    return "grazing_loop" if reading == "physical" else "stability"


def _scan_features(orb: _Orbits, grid: np.ndarray, keep: float = 0.25) -> list[_Feature]:
    """Local maxima of every root's counted peak on a coarse grid, as features to refine.

    Only features whose grid value is at least ``keep`` × the largest are kept (the refined
    value of a feature differs from its grid value by far less than that on any grid that
    resolves the peaks' shapes).
    """
    o = orb(grid)
    pk, val = o["peak_x"], o["valid"]
    feats: list[_Feature] = []
    n = grid.size
    for b in range(2):
        for k in range(n):
            if not val[k, b]:
                continue
            left = bool(val[k - 1, b]) if k > 0 else None
            right = bool(val[k + 1, b]) if k < n - 1 else None
            if (left and pk[k - 1, b] > pk[k, b]) or (right and pk[k + 1, b] > pk[k, b]):
                continue
            if left is None or right is None:
                side = -1 if left is None else 1
                nb_ok = right if left is None else left
                # At a range end that is also a local maximum on the counted side.
                feats.append(_Feature("range_end", b, float(grid[k]), float(pk[k, b]),
                                      side=side))
                if nb_ok is False:  # the other neighbour does not count: an edge too
                    j = k + (1 if left is None else -1)
                    feats.append(_Feature("orbit_edge", b, float(grid[k]), float(pk[k, b]),
                                          side=1 if j > k else -1,
                                          cause=_cause(o, j, b, orb.reading)))
                continue
            if left and right:
                feats.append(_Feature("orbit_max", b, float(grid[k]), float(pk[k, b])))
            else:
                # Next to where the root stops counting: the supremum may be at the edge (or
                # at an interior maximum between; both are tried on refinement).
                for j, ok in ((k - 1, left), (k + 1, right)):
                    if not ok:
                        feats.append(_Feature("orbit_edge", b, float(grid[k]),
                                              float(pk[k, b]), side=1 if j > k else -1,
                                              cause=_cause(o, j, b, orb.reading)))
    if not feats:
        return feats
    best = max(f.value for f in feats)
    return [f for f in feats if f.value >= keep * best]


def _refine_max(orb: _Orbits, b: int, sigma: float, lo: float, hi: float,
                bounds: tuple[float, float]) -> tuple[float, float, float] | None:
    """Newton on dP_b/dσ = 0 in [lo, hi], bisection-safeguarded.

    Returns (σ*, P(σ*), |v|) or None when the root stops counting under the stencil or the
    iteration ends on the bracket's end (the maximum is not inside it).
    """
    a, c = max(lo, bounds[0]), min(hi, bounds[1])
    s = min(max(sigma, a), c)
    best = None
    for _ in range(_MAX_ITER):
        h = _FD_REL * s
        o = orb(np.array([s - h, s, s + h]))
        if not o["valid"][:, b].all():
            return None
        p_m, p_0, p_p = o["peak_x"][:, b]
        best = (s, float(p_0), float(abs(o["v"][1, b])))
        g = (p_p - p_m) / (2.0 * h)
        curv = (p_p - 2.0 * p_0 + p_m) / (h * h)
        if g > 0.0:
            a = s
        else:
            c = s
        new = s - g / curv if curv < 0.0 else 0.5 * (a + c)
        if not a < new < c:
            new = 0.5 * (a + c)
        if abs(new - s) < _NEWTON_XTOL * max(1.0, s) or c - a < _NEWTON_XTOL:
            break
        s = new
    if best is None:
        return None
    tol = 1e-9 * max(1.0, best[0])
    interior_lo = best[0] - max(lo, bounds[0]) > tol or lo <= bounds[0]
    interior_hi = min(hi, bounds[1]) - best[0] > tol or hi >= bounds[1]
    if not (interior_lo and interior_hi):
        return None
    return best


def _refine_edge(orb: _Orbits, b: int, cause: str, good: float, bad: float
                 ) -> tuple[float, float, float] | None:
    """Illinois regula falsi on the signed test quantity between a counting speed ``good``
    and a non-counting speed ``bad``; returns (σ at the counting end, P there, |v|)."""
    ta, ok_a, pa, va = orb.test(good, b, cause)
    tb, ok_b, _, _ = orb.test(bad, b, cause)
    if not ok_a or ok_b:
        return None
    a, b_ = good, bad
    side_a = 0
    for _ in range(200):
        if abs(b_ - a) <= _EDGE_XTOL:
            break
        s = b_ - tb * (b_ - a) / (tb - ta) if tb != ta else 0.5 * (a + b_)
        # Keep the trial inside the middle of the bracket (bisection where the quantity is
        # undefined, i.e. its magnitude is the placeholder 1, or the step stalls).
        w = b_ - a
        if not (min(a, b_) < s < max(a, b_)) or abs(ta) == 1.0 or abs(tb) == 1.0:
            s = 0.5 * (a + b_)
        ts, ok_s, ps, vs = orb.test(s, b, cause)
        if ok_s:
            a, ta, pa, va = s, ts, ps, vs
            if side_a == -1:
                tb *= 0.5
            side_a = -1
        else:
            b_, tb = s, ts
            if side_a == 1:
                ta *= 0.5
            side_a = 1
        if abs(b_ - a) > 0.75 * abs(w) and abs(b_ - a) > _EDGE_XTOL:
            # Slow progress (the quantity is far from linear): bisect once.
            s = 0.5 * (a + b_)
            ts, ok_s, ps, vs = orb.test(s, b, cause)
            if ok_s:
                a, ta, pa, va = s, ts, ps, vs
            else:
                b_, tb = s, ts
    return a, pa, va


def _bracket_edge(orb: _Orbits, b: int, cause: str, pred: float, side: int, width: float,
                  bounds: tuple[float, float]) -> tuple[float, float] | None:
    """A (counting, not counting) pair of speeds around a predicted edge (``side``: where the
    orbit stops counting), widening the search by doubling."""
    _, ok, _, _ = orb.test(pred, b, cause)
    w = width
    for _ in range(12):
        other = pred + (side if ok else -side) * w
        other = min(max(other, bounds[0]), bounds[1])
        _, ok2, _, _ = orb.test(other, b, cause)
        if ok2 != ok:
            return (pred, other) if ok else (other, pred)
        if other in bounds:
            return None
        w *= 2.0
    return None


def _refine(orb: _Orbits, feat: _Feature, grid_step: float, bounds: tuple[float, float]
            ) -> list[tuple[float, float, float, _Feature]]:
    """Refined (σ, P, |v|, feature) candidates of one feature (empty when it is lost)."""
    out = []
    if feat.kind == "range_end":
        s = bounds[0] if feat.side == -1 else bounds[1]
        o = orb(np.array([s]))
        if o["valid"][0, feat.branch]:
            out.append((s, float(o["peak_x"][0, feat.branch]), float(abs(o["v"][0, feat.branch])),
                        dataclasses.replace(feat, sigma=s)))
        return out
    if feat.kind == "orbit_max":
        r = _refine_max(orb, feat.branch, feat.sigma, feat.sigma - grid_step,
                        feat.sigma + grid_step, bounds)
        if r is not None:
            out.append((*r, dataclasses.replace(feat, sigma=r[0], value=r[1])))
        return out
    # An edge: bracket it, locate it; also try an interior maximum just inside it.
    br = _bracket_edge(orb, feat.branch, feat.cause, feat.sigma, feat.side, grid_step, bounds)
    if br is None:
        return out
    r = _refine_edge(orb, feat.branch, feat.cause, *br)
    if r is None:
        return out
    out.append((*r, dataclasses.replace(feat, sigma=r[0], value=r[1])))
    lo, hi = sorted((r[0], r[0] - feat.side * grid_step))
    m = _refine_max(orb, feat.branch, 0.5 * (lo + hi), lo, hi, bounds)
    if m is not None and m[1] > r[1]:
        out.append((*m, _Feature("orbit_max", feat.branch, m[0], m[1])))
    return out


# ---------------------------------------------------------------------------------------
# the linear side: closed form
# ---------------------------------------------------------------------------------------
def _linear_peak(p: Parameters, f: float, bounds: tuple[float, float]
                 ) -> tuple[float, float, str]:
    """(x_max, σ, kind) of the non-impacting response where it fits (NaN if nowhere)."""
    from .linear import complex_amplitudes

    if f == 0.0:
        return 0.0, bounds[0], "linear_max"

    def xy(s):
        x, y = complex_amplitudes(p, s, force=f)
        return np.abs(x), np.abs(y)

    return fitting_peak(xy, bounds)


def fitting_peak(xy: Callable[[Any], tuple[np.ndarray, np.ndarray]],
                 bounds: tuple[float, float], points: int = _LINEAR_POINTS
                 ) -> tuple[float, float, str]:
    """Largest amplitude of a closed-form response over the speeds where it fits.

    Parameters
    ----------
    xy : callable
        ``xy(sigma) -> (amplitude, reach)`` for an array of σ: the amplitude read (e.g.
        f|X(σ)|) and the reach of the stops (e.g. f|Y(σ)|; the response fits where ≤ 1).
    bounds : (float, float)
        Speed range σ_min < σ_max.
    points : int
        Dense grid for the brackets.

    Returns
    -------
    (float, float, str)
        (peak, σ, kind) with kind ``"linear_max"`` (interior maximum, bounded Brent),
        ``"linear_edge"`` (where the reach is 1, Brent's root finder, on the fitting side)
        or ``"range_end"``; (NaN, NaN, "") where the response fits nowhere.
    """
    from scipy.optimize import brentq, minimize_scalar

    def one(s):
        a, r = xy(np.array([s]))
        return float(np.asarray(a).reshape(-1)[0]), float(np.asarray(r).reshape(-1)[0])

    sig = np.linspace(bounds[0], bounds[1], points)
    ax, ay = xy(sig)
    ok = ay <= 1.0
    if not ok.any():
        return math.nan, math.nan, ""
    amp = np.where(ok, ax, -np.inf)
    cands: list[tuple[float, float, str]] = []
    n = sig.size
    # Local maxima of the fitting amplitude (a neighbour that does not fit is -inf), found
    # with array operations; only these few are refined.
    lower = np.concatenate([[-np.inf], amp[:-1]])
    upper = np.concatenate([amp[1:], [-np.inf]])
    local = ok & (amp >= lower) & (amp >= upper) & (amp >= 0.5 * amp.max())
    for k in np.nonzero(local)[0]:
        left = bool(ok[k - 1]) if k > 0 else None
        right = bool(ok[k + 1]) if k < n - 1 else None
        if left is None or right is None:
            cands.append((float(ax[k]), float(sig[k]), "range_end"))
        for j, nb in ((k - 1, left), (k + 1, right)):
            if nb is False:
                r = brentq(lambda s: one(s)[1] - 1.0, *sorted((sig[k], sig[j])),
                           xtol=_EDGE_XTOL, rtol=4 * np.finfo(float).eps)
                # The fitting side of the root, within the tolerance.
                r = r if one(r)[1] <= 1.0 else r - np.sign(sig[j] - sig[k]) * _EDGE_XTOL
                cands.append((one(r)[0], float(r), "linear_edge"))
        if left and right:
            res = minimize_scalar(lambda s: -one(s)[0], bounds=(sig[k - 1], sig[k + 1]),
                                  method="bounded", options={"xatol": 1e-13})
            if one(res.x)[1] <= 1.0 and -res.fun >= ax[k]:
                cands.append((float(-res.fun), float(res.x), "linear_max"))
            else:
                cands.append((float(ax[k]), float(sig[k]), "linear_max"))
    return max(cands) if cands else (math.nan, math.nan, "")


# ---------------------------------------------------------------------------------------
# public verbs
# ---------------------------------------------------------------------------------------
def _check_reading(reading: Any) -> str:
    if reading not in READINGS:
        raise ParameterError("reading", reading, f"one of {READINGS}")
    return reading


def _check_bounds(sigma_range: Any) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in sigma_range)
    except (TypeError, ValueError):
        raise ParameterError("sigma_range", sigma_range, "two speeds (σ_min, σ_max)") from None
    check_range("sigma_range[0]", lo, 0.0, lo_open=True)
    if not (math.isfinite(hi) and hi > lo):
        raise ParameterError("sigma_range[1]", hi, f"finite and > sigma_range[0] = {lo:g}")
    return lo, hi


def _scan_grid(p: Parameters, bounds: tuple[float, float], points: int) -> np.ndarray:
    from .sweeps import peak_grid

    return peak_grid(p, bounds[0], bounds[1], points, cluster_points=max(points // 3, 8))


def _as_parameters(params: Any) -> Parameters:
    from ..structures import Structure, paper_parameters

    if isinstance(params, Structure):
        params = paper_parameters(params)
    if not isinstance(params, Parameters):
        raise ParameterError("params", type(params).__name__,
                             "a Parameters (or a paper_blade structure)",
                             problem="has the wrong type")
    return params.require_impacting()


class _Tracker:
    """The features of one curve, carried from value to value."""

    def __init__(self, bounds, reading, period, scan_points, rescan_every):
        self.bounds, self.reading, self.period = bounds, reading, period
        self.scan_points, self.rescan_every = scan_points, rescan_every
        self.features: list[_Feature] = []
        self.steps_since_scan = 0

    def step(self, p: Parameters, f: float, value: float) -> PeakPoint:
        counter = _Counter()
        orb = _Orbits(p, f, self.reading, self.period, counter)
        grid = _scan_grid(p, self.bounds, self.scan_points)
        step = float(np.max(np.diff(grid)))
        refined: list[tuple[float, float, float, _Feature]] = []
        rescan = (not self.features or (self.rescan_every > 0 and
                                        self.steps_since_scan >= self.rescan_every))
        if self.reading == "linear":  # the non-impacting response only: no orbit counts
            rescan = False
        elif not rescan:
            for feat in self.features:
                pred = _predict(feat, value)
                moved = dataclasses.replace(feat, sigma=min(max(pred, self.bounds[0]),
                                                             self.bounds[1]))
                width = max(2.0 * abs(pred - feat.sigma), 1e-3 * step)
                got = _refine(orb, moved, width if feat.kind == "orbit_edge"
                              else max(width, 0.25 * step), self.bounds)
                if not got:
                    rescan = True
                    break
                refined += got
        if rescan:
            refined = []
            for feat in _scan_features(orb, grid):
                refined += _refine(orb, feat, step, self.bounds)
            self.steps_since_scan = 0
        else:
            self.steps_since_scan += 1
        # One tracked feature per (kind, branch, σ) neighbourhood; keep the history.
        new: list[_Feature] = []
        for s, _, _, feat in sorted(refined, key=lambda r: -r[1]):
            if any(g.branch == feat.branch and abs(g.sigma - s) < 1e-9 for g in new):
                continue
            old = next((g for g in self.features if g.kind == feat.kind and
                        g.branch == feat.branch and g.cause == feat.cause and
                        abs(g.sigma - s) < 4.0 * step), None)
            hist = (old.history if old is not None else [])[-1:] + [(value, s)]
            new.append(dataclasses.replace(feat, sigma=s, history=hist))
        self.features = new
        lin = _linear_peak(p, f, self.bounds)
        best_orbit = max(refined, key=lambda r: r[1]) if refined else None
        if best_orbit is not None and not (np.isfinite(lin[0]) and lin[0] > best_orbit[1]):
            s, x, v, feat = best_orbit
            kind = "range_end" if feat.kind == "range_end" else feat.kind
            return PeakPoint(float(x), float(s), kind, feat.branch, feat.cause, float(v),
                             counter.solves)
        if np.isfinite(lin[0]):
            return PeakPoint(float(lin[0]), float(lin[1]), lin[2], -1, "", 0.0,
                             counter.solves)
        return PeakPoint(math.nan, math.nan, "", -1, "", math.nan, counter.solves)


def _predict(feat: _Feature, value: float) -> float:
    """Secant prediction of a feature's σ at a new parameter value."""
    h = feat.history
    if len(h) >= 2 and h[-1][0] != h[-2][0]:
        (v0, s0), (v1, s1) = h[-2], h[-1]
        return s1 + (s1 - s0) * (value - v1) / (v1 - v0)
    return feat.sigma


def find_peak(
    params: Parameters,
    sigma_range: Sequence[float] = (0.30, 0.40),
    *,
    force: float | None = None,
    reading: str = "periodic",
    period: int = 1,
    scan_points: int = 101,
) -> PeakPoint:
    """The peak blade response over a speed range at one force, located exactly.

    A coarse scan finds the envelope's features (module notes), each is solved for exactly
    (Newton on dP/dσ = 0, or the edge's condition), and the largest is returned.

    Parameters
    ----------
    params : Parameters
        The system (μ > 0), with its damping (ζ₁, ζ₂).
    sigma_range : (float, float)
        Speeds 0 < σ_min < σ_max swept through resonance.
    force : float, optional
        Force level f ≥ 0 (default ``params.force``).
    reading : {"periodic", "physical", "linear"}
        Which orbits count (as :func:`~tunedimpact.analysis.sweeps.peak_response`;
        ``"linear"``: none, the non-impacting response alone).
    period : int
        Odd N of the symmetric orbits.
    scan_points : int
        Uniform points of the coarse scan, 8 to 100000 (plus a cluster of a third as many
        at each resonance).

    Returns
    -------
    PeakPoint

    Examples
    --------
    >>> from tunedimpact import Parameters
    >>> pk = find_peak(Parameters(), (0.30, 0.40), force=0.005)
    >>> pk.kind, round(pk.x_max, 4), round(pk.sigma, 5)
    ('orbit_max', 2.5111, 0.34305)
    """
    p = _as_parameters(params)
    f = p.force if force is None else check_range("force", force, 0.0)
    tr = _Tracker(_check_bounds(sigma_range), _check_reading(reading), _check_period(period),
                  _check_points(scan_points), 0)
    return tr.step(p, f, 0.0)


def _check_period(period: Any) -> int:
    from .orbits import check_period

    return check_period(period)


def _check_points(n: Any) -> int:
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or not 8 <= n <= 100_000:
        raise ParameterError("scan_points", n, "an integer in [8, 100000]")
    return int(n)


def _with_value(p: Parameters, parameter: str, value: float) -> Parameters:
    if parameter == "force":
        return p
    if parameter in ("zeta1", "zeta2"):
        z = list(p.damping)
        z[0 if parameter == "zeta1" else 1] = value
        return p.replace(damping=tuple(z))
    return p.replace(**{parameter: value})


def track_peak(
    params: Parameters,
    values: Any,
    parameter: str = "force",
    sigma_range: Sequence[float] = (0.30, 0.40),
    *,
    force: float | None = None,
    reading: str = "periodic",
    period: int = 1,
    scan_points: int = 101,
    rescan_every: int = 2,
    progress: Callable[[int, int], None] | None = None,
) -> xr.Dataset:
    """Track the peak blade response through resonance over values of one parameter.

    The Fig. 11 curve x_max(f) (or x_max(μ), x_max(ñ), x_max(e) …) as a continuation curve:
    at each value the peak is the solution of the augmented system of its feature (module
    notes), predicted from the previous values.

    Parameters
    ----------
    params : Parameters
        The system (μ > 0) with its damping; the tracked parameter's own value is replaced.
    values : array_like
        The values of ``parameter``, one-dimensional, in the order they are followed
        (monotonic for the prediction to help; any order works, lost features are
        re-scanned). Each must be valid for :class:`Parameters` (f ≥ 0, μ > 0, ñ > 0,
        e in [0, 1], ζ in [0, 1) …).
    parameter : str
        One of :data:`TRACK_PARAMETERS`.
    sigma_range : (float, float)
        Speeds 0 < σ_min < σ_max swept through resonance.
    force : float, optional
        Force level f ≥ 0 when ``parameter`` is not ``"force"`` (default ``params.force``).
    reading : {"periodic", "physical", "linear"}
        Which orbits count (as :func:`~tunedimpact.analysis.sweeps.peak_response`;
        ``"linear"``: none, the non-impacting response alone).
    period : int
        Odd N of the symmetric orbits.
    scan_points : int
        Uniform points of each coarse scan, 8 to 100000.
    rescan_every : int
        Re-scan for features every this many values (≥ 0; 0: only when a feature is lost).
    progress : callable, optional
        ``progress(done, total)`` after each value.

    Returns
    -------
    xarray.Dataset
        On the dimension ``parameter`` (coordinate: the values): ``x_max`` (units of ψ₀),
        ``sigma_max``, ``feature`` (one of :data:`PEAK_FEATURES`), ``branch`` (−1 for the
        linear response), ``cause`` (of an edge), ``impact_velocity`` (|ẏ⁻|, units of ψ₀ω₀)
        and ``orbit_solves``; ``reading_status`` and ``recommended_reason`` as
        :func:`~tunedimpact.analysis.sweeps.peak_response`'s orbit method (an orbit reading,
        ``no_simulation``: never the design answer); attributes ``orbit_solves_total``, ``reading``,
        ``sigma_min``, ``sigma_max`` and the fixed parameters.

    Examples
    --------
    >>> from tunedimpact import Parameters
    >>> ds = track_peak(Parameters(), [0.004, 0.005, 0.006])
    >>> [round(float(x), 3) for x in ds.x_max]
    [2.01, 2.511, 3.012]
    """
    from .sweeps import READING_NO_SIMULATION, READING_STATUS, _reason

    p = _as_parameters(params)
    if parameter not in TRACK_PARAMETERS:
        raise ParameterError("parameter", parameter, f"one of {TRACK_PARAMETERS}")
    try:
        vals = np.atleast_1d(np.asarray(values, dtype=float))
    except (TypeError, ValueError):
        raise ParameterError("values", values, "real numbers") from None
    if vals.ndim != 1 or vals.size == 0 or not np.all(np.isfinite(vals)):
        raise ParameterError("values", values, "a non-empty one-dimensional list of numbers")
    f0 = p.force if force is None else check_range("force", force, 0.0)
    bounds = _check_bounds(sigma_range)
    rd = _check_reading(reading)
    per = _check_period(period)
    pts = _check_points(scan_points)
    if isinstance(rescan_every, bool) or not isinstance(rescan_every, int | np.integer) or (
            rescan_every < 0):
        raise ParameterError("rescan_every", rescan_every, "an integer >= 0")
    if progress is not None and not callable(progress):
        raise ParameterError("progress", progress, "a callable progress(done, total)")
    cases = []
    for v in vals:
        if parameter == "force":
            check_range("values", v, 0.0)
        cases.append(_with_value(p, parameter, float(v)).require_impacting())
    tr = _Tracker(bounds, rd, per, pts, int(rescan_every))
    rows: list[PeakPoint] = []
    for i, (pv, v) in enumerate(zip(cases, vals, strict=True)):
        rows.append(tr.step(pv, float(v) if parameter == "force" else f0, float(v)))
        if progress is not None:
            progress(i + 1, vals.size)
    dim = parameter
    total = int(sum(r.orbit_solves for r in rows))
    attrs = {k: v for k, v in p.to_attrs().items() if k != parameter}
    attrs.update(title=f"Tracked peak blade response vs {parameter}", reading=rd,
                 sigma_min=bounds[0], sigma_max=bounds[1], period_n=per,
                 orbit_solves_total=total, scan_points=pts, rescan_every=int(rescan_every))
    if parameter != "force":
        attrs["force"] = f0
    return xr.Dataset(
        {
            "x_max": cf_variable(np.array([r.x_max for r in rows]), (dim,),
                                 f"peak |x| through resonance ({rd} reading), tracked", "psi0"),
            "sigma_max": cf_variable(np.array([r.sigma for r in rows]), (dim,),
                                     "σ where the peak is reached"),
            "feature": ((dim,), np.array([r.kind for r in rows], dtype=object),
                        {"long_name": "envelope feature the peak sits on"}),
            "branch": ((dim,), np.array([r.branch for r in rows], dtype=np.int8),
                       {"long_name": "orbit root (0: larger impact speed; -1: linear)"}),
            "cause": ((dim,), np.array([r.cause for r in rows], dtype=object),
                      {"long_name": "condition at an orbit edge"}),
            "impact_velocity": cf_variable(np.array([r.impact_velocity for r in rows]),
                                           (dim,), "|ydot-| of the orbit at the peak"),
            "orbit_solves": cf_variable(np.array([r.orbit_solves for r in rows]), (dim,),
                                        "orbit solves ((σ, f) points) at this value"),
            # As peak_response's orbit method: an orbit reading is never the design answer.
            "reading_status": ((dim,), np.full(vals.size, READING_NO_SIMULATION, np.int8),
                               {"long_name": "status of the recommended reading",
                                "flag_values": np.array(sorted(READING_STATUS), np.int8),
                                "flag_meanings": " ".join(READING_STATUS[k]
                                                          for k in sorted(READING_STATUS))}),
            "recommended_reason": ((dim,), np.array([_reason(
                READING_NO_SIMULATION, math.nan, math.nan, c, 0.0, 0.0, 0, math.nan, r.sigma)
                for c, r in zip(cases, rows, strict=True)], dtype=object),
                {"long_name": "why the recommended reading is (not) the design answer"}),
        },
        coords={dim: ((dim,), vals, cf_attrs(parameter))},
        attrs=attrs,
    )


def grid_peak(
    params: Parameters,
    forces: Any,
    sigma: Any,
    *,
    reading: str = "periodic",
    period: int = 1,
    refine: bool = True,
) -> xr.Dataset:
    """The grid reference for :func:`track_peak`: the envelope's maximum on a σ grid, refined.

    The envelope at each grid speed is that of :func:`~tunedimpact.analysis.sweeps.peak_response`
    (the largest counted orbit peak, or the linear amplitude where it fits), so the unrefined
    maxima are its ``x_max_periodic`` / ``x_max_physical``. Each of the (up to four) largest
    local maxima of the grid envelope is refined by bounded Brent on the envelope between
    its grid neighbours by repeated zooming (21 speeds per step, to 1e-13 in σ), and the
    largest result kept; every envelope evaluation is one orbit solve.

    Parameters
    ----------
    params : Parameters
        The system (μ > 0) with its damping.
    forces : array_like
        Force levels f ≥ 0, one-dimensional.
    sigma : array_like
        Strictly increasing σ grid (e.g. 2000 points over [0.30, 0.40]).
    reading : {"periodic", "physical", "linear"}
        Which orbits count (``"linear"``: none).
    period : int
        Odd N of the symmetric orbits.
    refine : bool
        Refine the grid maxima (False: the grid values themselves).

    Returns
    -------
    xarray.Dataset
        On ``force``: ``x_max`` (units of ψ₀), ``sigma_max``, ``x_max_grid`` (unrefined)
        and ``orbit_solves`` (grid σ points plus the refinement's evaluations).
    """
    from .linear import complex_amplitudes
    from .orbits import symmetric_orbit_arrays
    from .sweeps import _check_forces, _check_grid

    p = _as_parameters(params)
    rd = _check_reading(reading)
    per = _check_period(period)
    fs = _check_forces(forces)
    sig = _check_grid(sigma)
    out = symmetric_orbit_arrays(p, sig, fs, per, stability=True)
    valid = out["sign_ok"] & out["stable"] & (out["physical"] if rd == "physical" else True)
    if rd == "linear":
        valid = np.zeros_like(valid)
    orb_env = np.where(valid, out["peak_x"], -np.inf).max(axis=-1)  # (K, F)
    xc, yc = complex_amplitudes(p, sig, force=1.0)
    lin = np.where(np.abs(yc)[:, None] * fs <= 1.0, np.abs(xc)[:, None] * fs, -np.inf)
    env = np.maximum(orb_env, lin)
    xs, ss, solves, grid_max = [], [], [], []
    for j, f in enumerate(fs):
        counter = _Counter(solves=sig.size)
        orb = _Orbits(p, float(f), rd, per, counter)

        def envelope(zs, orb=orb, f=f):
            o = orb(zs)
            x, y = complex_amplitudes(p, zs, force=float(f))
            orbit = np.where(o["valid"], o["peak_x"], -np.inf).max(axis=-1)
            return np.maximum(orbit, np.where(np.abs(y) <= 1.0, np.abs(x), -np.inf))

        e = env[:, j]
        k0 = int(np.argmax(e))
        best, where = float(e[k0]), float(sig[k0])
        grid_max.append(best if np.isfinite(best) else math.nan)
        if refine and np.isfinite(best):
            inner = (e[1:-1] >= e[:-2]) & (e[1:-1] >= e[2:])
            peaks = [k + 1 for k in np.nonzero(inner)[0]] + [
                k for k in (0, e.size - 1) if e.size > 1 and e[k] >= e[1 if k == 0 else k - 1]]
            peaks = sorted(set(peaks), key=lambda k: -e[k])[:4]
            for k in peaks:
                lo, hi = sig[max(k - 1, 0)], sig[min(k + 1, sig.size - 1)]
                # Zoom: 21 speeds over the bracket, then the bracket of their largest,
                # until it is 1e-13 wide. Unlike a bounded Brent (whose tolerance has a
                # floor of √ε·σ ≈ 5e-9) this also pins a maximum at an edge where the
                # envelope jumps, from the side where the orbit counts.
                while hi - lo > 1e-13:
                    zs = np.linspace(lo, hi, 21)
                    ev = envelope(zs)
                    m = int(np.argmax(ev))
                    if ev[m] > best:
                        best, where = float(ev[m]), float(zs[m])
                    lo, hi = zs[max(m - 1, 0)], zs[min(m + 1, 20)]
        xs.append(best if np.isfinite(best) else math.nan)
        ss.append(where if np.isfinite(best) else math.nan)
        solves.append(counter.solves)
    return xr.Dataset(
        {"x_max": cf_variable(np.array(xs), ("force",), f"peak |x| ({rd} reading), grid "
                              "maximum refined", "psi0"),
         "sigma_max": cf_variable(np.array(ss), ("force",), "σ of the refined maximum"),
         "x_max_grid": cf_variable(np.array(grid_max), ("force",), "grid maximum", "psi0"),
         "orbit_solves": cf_variable(np.array(solves), ("force",),
                                     "orbit solves (grid and refinement)")},
        coords={"force": ("force", fs, cf_attrs("force amplitude f"))},
        attrs={"reading": rd, "sigma_points": int(sig.size)},
    )
