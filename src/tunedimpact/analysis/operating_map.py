"""Operating maps: what the system does over a plane of two parameters, from continuation
and by brute force.

From continuation (:func:`operating_map`)
    The boundaries are the codimension-one curves of the symmetric orbits continued in the
    plane (:mod:`tunedimpact.analysis.continuation`): the grazing saddle-node curve (the
    zero-velocity impact where the impacting orbit meets the non-impacting response; in
    (σ, f) it is the impact threshold f_cr(σ) of the paper's Fig. 6), fold curves (pairs
    of symmetric orbits born or annihilated), symmetry-breaking curves (κ = −1: an
    asymmetric pair branches off) and the interior-loop grazing curves (the stable
    symmetric orbit becomes penetrating and the motion chaotic, Fig. 9); period-doubling
    and Neimark–Sacker points are located and listed (``seed_kind``) but not continued.
    The curves are seeded where :func:`~tunedimpact.analysis.orbits.locate_bifurcations` finds
    the points at a few levels of the second parameter, then each is followed both ways
    through the plane. Between the curves the region of a grid point is decided by the
    same matching conditions the curves are continued on (closed form, all roots):

    * 0 ``non_impacting`` — the non-impacting response fits in the rattle space (below the
      threshold) and no stable symmetric impacting orbit exists;
    * 1 ``coexistence`` — below the threshold and a stable, physical symmetric impacting
      orbit exists too (hysteresis, Fig. 6's discussion);
    * 2 ``stable_impacting`` — impacting required (above the threshold) and a stable,
      physical symmetric impacting orbit exists;
    * 3 ``no_stable_symmetric`` — impacting required and no stable physical symmetric
      orbit: chaos, chatter and sticking, one-sided or other periodic motions.

By brute force (study analyses ``operating_point`` and ``basins``)
    Long simulations of the exact engine classified by
    :func:`tunedimpact.engine.simulate.steady_state` (attractor codes
    :data:`ATTRACTORS`), run per grid point of a study (Dask, Zarr, resume), from the
    starts of :data:`STARTS`: on the non-impacting response, on the stable symmetric orbit
    where one exists (else the rest state), and at rest. Where the non-impacting start stays
    non-impacting and another reaches the symmetric orbit the point is a coexistence point,
    and so on (:func:`simulated_regions`). :func:`compare_maps` sets the two maps side by
    side and names, for every cell where they differ, the reason: next to a curve (within
    one grid cell), a coexisting attractor the continued map does not show, or a long
    transient (a run not settled within its impacts). ``basins`` runs a slice of initial
    states (absorber position and velocity) at each grid point; :func:`basin_fractions`
    gives the fraction that ends on each attractor.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import xarray as xr

from .._labels import cf_attrs, cf_variable
from ..structures import Structure
from ..structures.parameters import ParameterError, Parameters, check_range
from .continuation import (
    CURVE_KINDS,
    _Family,
    _follow_curve,
    _param_attrs,
    continuation_parameters,
)
from .orbits import check_period, locate_bifurcations, symmetric_orbit_arrays

__all__ = [
    "ATTRACTORS",
    "REGIONS",
    "STARTS",
    "basin_fractions",
    "classify_attractor",
    "compare_maps",
    "continued_curves",
    "operating_map",
    "simulate_point",
    "simulated_regions",
]

#: Region codes of an operating map (module notes).
REGIONS = ("non_impacting", "coexistence", "stable_impacting", "no_stable_symmetric")
#: Attractor codes of a simulated steady state (:func:`classify_attractor`).
ATTRACTORS = ("non_impacting", "symmetric", "periodic_other", "one_sided", "not_periodic",
              "chattering", "failed")
#: Starts of the brute-force map: the non-impacting response, the stable symmetric orbit
#: (else rest), rest.
STARTS = ("linear", "symmetric", "rest")
#: Agreement codes of :func:`compare_maps`.
AGREEMENT = ("agree", "near_curve", "coexisting_attractor", "long_transient", "unexplained")


# ---------------------------------------------------------------------------------------
# the system at a level of the second parameter
# ---------------------------------------------------------------------------------------
def _check_pair(system: Any, parameters: Any) -> tuple[str, str]:
    if (not isinstance(parameters, Sequence) or isinstance(parameters, str)
            or len(parameters) != 2 or not all(isinstance(q, str) for q in parameters)):
        raise ParameterError("parameters", parameters, "two parameter names, e.g. "
                             "('sigma', 'force')")
    p1, p2 = parameters
    if p1 != "sigma":
        raise ParameterError("parameters[0]", p1, "'sigma' (the maps are drawn over the "
                             "rotor speed and one other parameter)")
    names = continuation_parameters(system)
    if p2 not in names or p2 == "sigma":
        raise ParameterError("parameters[1]", p2,
                             f"one of {', '.join(n for n in names if n != 'sigma')}")
    return p1, p2


def _check_box(bounds: Any) -> tuple[tuple[float, float], tuple[float, float]]:
    if not isinstance(bounds, Sequence) or len(bounds) != 2:
        raise ParameterError("bounds", bounds, "a pair of (low, high) pairs")
    out = []
    for i, bd in enumerate(bounds):
        if not isinstance(bd, Sequence) or isinstance(bd, str) or len(bd) != 2:
            raise ParameterError(f"bounds[{i}]", bd, "a pair (low, high)")
        lo = check_range(f"bounds[{i}].low", bd[0])
        hi = check_range(f"bounds[{i}].high", bd[1])
        if not lo < hi:
            raise ParameterError(f"bounds[{i}]", list(bd), "low < high")
        out.append((lo, hi))
    if not out[0][0] > 0:
        raise ParameterError("bounds[0].low", out[0][0], "> 0 (rotor speeds σ > 0)")
    return out[0], out[1]


def _force_of(system: Any) -> float:
    if isinstance(system, Parameters):
        return float(system.force)
    if isinstance(system, Structure):
        return float(system.forcing.amplitude)
    return float(_Family(system, ("sigma",), {"sigma": 1.0}, 1).fixed["force"])


def _system_at(system: Any, p2: str, value: float, period: int) -> Any:
    """Parameters or Structure with the second parameter at ``value`` (force included)."""
    if p2 == "force":
        if isinstance(system, Parameters):
            return system.replace(force=float(value))
        if not isinstance(system, Structure):
            system = _Family(system, ("sigma",), {"sigma": 1.0}, period).base
        import dataclasses

        return dataclasses.replace(system, forcing=dataclasses.replace(
            system.forcing, amplitude=float(value)))
    fam = _Family(system, ("sigma", p2), {"sigma": 1.0}, period)
    return fam.system_at({p2: float(value)})


# ---------------------------------------------------------------------------------------
# the continued curves
# ---------------------------------------------------------------------------------------
def _crossings(curve: xr.Dataset, p1: str, p2: str, level: float) -> np.ndarray:
    """p1 where a continued curve crosses p2 = level (linear interpolation)."""
    a, b = curve[p1].values, curve[p2].values
    out = []
    for i in range(a.size - 1):
        if (b[i] - level) * (b[i + 1] - level) <= 0 and b[i] != b[i + 1]:
            lam = (level - b[i]) / (b[i + 1] - b[i])
            out.append(a[i] + lam * (a[i + 1] - a[i]))
    return np.array(out)


def continued_curves(
    system: Any,
    parameters: tuple[str, str] = ("sigma", "force"),
    bounds: tuple[Sequence[float], Sequence[float]] = ((0.30, 0.40), (0.001, 0.012)),
    *,
    levels: int = 5,
    scan_points: int = 401,
    period: int = 1,
    kinds: Sequence[str] = CURVE_KINDS,
    max_points: int = 600,
    max_step: float = 0.05,
) -> xr.Dataset:
    """The codimension-one curves of the symmetric orbits in a parameter plane.

    Seeds: :func:`~tunedimpact.analysis.orbits.locate_bifurcations` on ``scan_points`` σ
    in the plane's σ range at ``levels`` values of the second parameter (evenly spaced
    inside its range). Each seed of a continuable kind that no curve found so far passes
    through (within 2·10⁻³ of the σ range at its level) is followed both ways by
    pseudo-arclength (:func:`~tunedimpact.analysis.continuation.continue_bifurcation`'s
    machinery) until it leaves the plane.

    Parameters
    ----------
    system : Parameters, Structure or (str, mapping)
        As for :func:`~tunedimpact.analysis.continuation.continue_orbits`.
    parameters : (str, str)
        ``("sigma", q)`` with q any other name of
        :func:`~tunedimpact.analysis.continuation.continuation_parameters` (``"force"``,
        ``"tuning"``, ``"restitution"``, ``"mass_ratio"`` …).
    bounds : ((float, float), (float, float))
        The plane: σ range (σ > 0) and the second parameter's range.
    levels : int
        Levels of the second parameter where seeds are looked for, 1 to 50.
    scan_points : int
        σ points of each seed scan, 21 to 20001 (fine enough to separate neighbouring
        events).
    period : int
        Odd N of the symmetric orbits.
    kinds : sequence of str
        Curve kinds to follow (of :data:`~tunedimpact.analysis.continuation.CURVE_KINDS`).
    max_points : int
        Most points per direction of each curve, 2 to 100000.
    max_step : float
        Largest arclength step (scaled variables), in (0, 1].

    Returns
    -------
    xarray.Dataset
        On (``curve``, ``curve_point``), NaN-padded: ``curve_<p1>``, ``curve_<p2>``; on
        ``curve``: ``curve_kind``, ``curve_points``, ``curve_stop_reason``; on ``codim2``:
        ``codim2_kind``, ``codim2_<p1>``, ``codim2_<p2>``, ``codim2_curve``; on ``seed``
        (every located point, continuable or not, e.g. period doubling): ``seed_kind``,
        ``seed_<p1>``, ``seed_<p2>``, ``seed_branch``, ``seed_curve`` (the curve it lies on,
        −1 if none).
    """
    p1, p2 = _check_pair(system, parameters)
    b1, b2 = _check_box(bounds)
    period = check_period(period)
    for name, val, lo, hi in (("levels", levels, 1, 50), ("scan_points", scan_points, 21, 20001),
                              ("max_points", max_points, 2, 100_000)):
        if isinstance(val, bool) or not isinstance(val, int | np.integer) or not lo <= val <= hi:
            raise ParameterError(name, val, f"an integer in [{lo}, {hi}]")
    max_step = check_range("max_step", max_step, 0.0, 1.0, lo_open=True)
    if isinstance(kinds, str) or not all(k in CURVE_KINDS for k in kinds):
        raise ParameterError("kinds", kinds, f"a sequence of {', '.join(CURVE_KINDS)}")
    sig = np.linspace(b1[0], b1[1], scan_points)
    lv = b2[0] + (b2[1] - b2[0]) * (np.arange(levels) + 0.5) / levels
    force = _force_of(system)
    curves: list[dict[str, Any]] = []
    seeds: list[dict[str, Any]] = []
    for level in lv:
        sys_l = _system_at(system, p2, level, period)
        f_l = float(level) if p2 == "force" else force
        recs = locate_bifurcations(sys_l, sig, period=period)
        for r in recs:
            seed = {"kind": r["kind"], "sigma": float(r["sigma"]), "level": float(level),
                    "branch": int(r["branch"]), "curve": -1}
            seeds.append(seed)
            if r["kind"] not in kinds:
                continue
            tol = 2e-3 * (b1[1] - b1[0])
            for ci, cv in enumerate(curves):
                if cv["kind"] == r["kind"] and np.any(
                        np.abs(_crossings(cv["ds"], p1, p2, level) - r["sigma"]) < tol):
                    seed["curve"] = ci
                    break
            if seed["curve"] >= 0:
                continue
            br = max(int(r["branch"]), 0)
            # At a located fold the discriminant is zero to round-off, so either side of it
            # may have no real root: the orbit is taken just inside the side that has one.
            for nudge in (0.0, 1e-9, -1e-9, 1e-7, -1e-7):
                orb = symmetric_orbit_arrays(sys_l, [r["sigma"] * (1.0 + nudge)], [f_l],
                                             period, stability=False)
                if np.isfinite(orb["v"][0, 0, br]):
                    break
            else:
                continue
            if r["kind"] != "grazing_saddle_node" and not orb["v"][0, 0, br] < 0:
                continue  # arrives at the stop from outside: no motion, no boundary
            values = {"sigma": float(r["sigma"])}
            if p2 != "force":
                values["force"] = force
            parts = []
            for direction in (1, -1):
                try:
                    parts.append(_follow_curve(
                        system, r["kind"], (p1, p2), (float(r["sigma"]), float(level)),
                        (b1, b2), values, period, state0=orb["state0"][0, 0, br],
                        v=float(orb["v"][0, 0, br]), phase=float(orb["phase"][0, 0, br]),
                        direction=direction, step=1e-3, max_step=max_step,
                        max_points=max_points, max_turn=0.2, sign_ok_only=True))
                except ParameterError:
                    continue
            if not parts:
                continue
            seed["curve"] = len(curves)
            curves.append({"kind": r["kind"], "ds": _join(parts, p1, p2),
                           "reason": "; ".join(p.attrs["stop_reason"] for p in parts),
                           "codim2": parts})
    return _curves_dataset(curves, seeds, p1, p2, system)


def _join(parts: list[xr.Dataset], p1: str, p2: str) -> xr.Dataset:
    """One curve from the two directions out of its seed (the second reversed first)."""
    if len(parts) == 1:
        return parts[0][[p1, p2]]
    fwd, back = parts[0][[p1, p2]], parts[1][[p1, p2]]
    back = back.isel(point=slice(None, 0, -1))  # reversed, without the shared seed point
    return xr.concat([back, fwd], dim="point")


def _curves_dataset(curves, seeds, p1: str, p2: str, system: Any) -> xr.Dataset:
    npt = max([c["ds"].sizes["point"] for c in curves], default=0)
    a = np.full((len(curves), npt), np.nan)
    b = np.full((len(curves), npt), np.nan)
    for i, c in enumerate(curves):
        k = c["ds"].sizes["point"]
        a[i, :k] = c["ds"][p1].values
        b[i, :k] = c["ds"][p2].values
    cod = [(ci, str(k), float(x), float(y)) for ci, c in enumerate(curves) for part in c["codim2"]
           for k, x, y in zip(part["codim2_kind"].values, part[f"codim2_{p1}"].values,
                              part[f"codim2_{p2}"].values, strict=True)]
    data: dict[str, Any] = {
        f"curve_{p1}": (("curve", "curve_point"), a, _param_attrs(p1, "curve: ")),
        f"curve_{p2}": (("curve", "curve_point"), b, _param_attrs(p2, "curve: ")),
        "curve_kind": ("curve", np.array([c["kind"] for c in curves], dtype=str),
                       {"long_name": "kind of the codimension-one curve"}),
        "curve_points": cf_variable(np.array([c["ds"].sizes["point"] for c in curves],
                                             dtype=int), "curve", "points on the curve"),
        "curve_stop_reason": ("curve", np.array([c["reason"] for c in curves], dtype=str),
                              {"long_name": "why each direction of the curve ended"}),
        "codim2_kind": ("codim2", np.array([c[1] for c in cod], dtype=str),
                        {"long_name": "codimension-two point kind"}),
        f"codim2_{p1}": ("codim2", np.array([c[2] for c in cod], dtype=float),
                         _param_attrs(p1, "codimension-two point: ")),
        f"codim2_{p2}": ("codim2", np.array([c[3] for c in cod], dtype=float),
                         _param_attrs(p2, "codimension-two point: ")),
        "codim2_curve": cf_variable(np.array([c[0] for c in cod], dtype=int), "codim2",
                                    "index of the curve it lies on"),
        "seed_kind": ("seed", np.array([s["kind"] for s in seeds], dtype=str),
                      {"long_name": "kind of the located point"}),
        f"seed_{p1}": ("seed", np.array([s["sigma"] for s in seeds], dtype=float),
                       _param_attrs(p1, "located point: ")),
        f"seed_{p2}": ("seed", np.array([s["level"] for s in seeds], dtype=float),
                       _param_attrs(p2, "located point: ")),
        "seed_branch": cf_variable(np.array([s["branch"] for s in seeds], dtype=int), "seed",
                                   "branch of the located point (−1: fold)"),
        "seed_curve": cf_variable(np.array([s["curve"] for s in seeds], dtype=int), "seed",
                                  "index of the curve through the point (−1: not continued)"),
    }
    attrs = {"parameters": f"{p1},{p2}"}
    if isinstance(system, Parameters):
        attrs.update(system.to_attrs())
    return xr.Dataset(data, attrs=attrs)


# ---------------------------------------------------------------------------------------
# the map from continuation
# ---------------------------------------------------------------------------------------
def _threshold(sys_l: Any, sig: np.ndarray) -> np.ndarray:
    """The force level above which the non-impacting response leaves the rattle space."""
    if isinstance(sys_l, Parameters):
        from .linear import critical_force

        return np.asarray(critical_force(sys_l, sig), dtype=float)
    from .structural_linear import critical_force

    return np.asarray(critical_force(sys_l, sig), dtype=float)[:, 0]


def _grid_regions(system: Any, p2: str, sig: np.ndarray, second: np.ndarray, period: int):
    """(region, impacts_required, stable count, threshold) on the grid (σ, second)."""
    force = _force_of(system)
    if p2 == "force":
        sys0 = _system_at(system, "force", float(second[0]), period)
        out = symmetric_orbit_arrays(sys0, sig, second, period)
        good = (out["physical"] & out["stable"]).sum(axis=-1)  # (K, F)
        fcr = _threshold(sys0, sig)
        req = second[None, :] > fcr[:, None]
        thr = np.broadcast_to(fcr[:, None], req.shape)
    else:
        good = np.zeros((sig.size, second.size), dtype=int)
        req = np.zeros((sig.size, second.size), dtype=bool)
        thr = np.zeros((sig.size, second.size))
        for j, val in enumerate(second):
            sys_l = _system_at(system, p2, float(val), period)
            out = symmetric_orbit_arrays(sys_l, sig, [force], period)
            good[:, j] = (out["physical"] & out["stable"])[:, 0].sum(axis=-1)
            fcr = _threshold(sys_l, sig)
            thr[:, j] = fcr
            req[:, j] = force > fcr
    region = np.where(req, np.where(good > 0, 2, 3), np.where(good > 0, 1, 0)).astype(np.int8)
    return region, req, good, thr


def _region_attrs(long_name: str) -> dict[str, Any]:
    return {"long_name": long_name, "units": "1", "flag_values": list(range(len(REGIONS))),
            "flag_meanings": " ".join(REGIONS)}


def operating_map(
    system: Any,
    parameters: tuple[str, str] = ("sigma", "force"),
    bounds: tuple[Sequence[float], Sequence[float]] = ((0.30, 0.40), (0.001, 0.012)),
    *,
    grid: tuple[int, int] = (200, 200),
    period: int = 1,
    curves: bool = True,
    levels: int = 5,
    scan_points: int = 401,
    kinds: Sequence[str] = CURVE_KINDS,
    max_step: float = 0.05,
) -> xr.Dataset:
    """The operating map of a system in the plane (σ, q): continued curves and regions.

    Parameters
    ----------
    system : Parameters, Structure or (str, mapping)
        As for :func:`~tunedimpact.analysis.continuation.continue_orbits`.
    parameters : (str, str)
        ``("sigma", q)``, q e.g. ``"force"``, ``"tuning"``, ``"restitution"``.
    bounds : ((float, float), (float, float))
        σ range (σ > 0) and q's range.
    grid : (int, int)
        Grid points along σ and q for the regions, each 2 to 2000.
    period : int
        Odd N of the symmetric orbits.
    curves : bool
        Also continue the boundary curves (:func:`continued_curves`); False gives the
        regions only.
    levels, scan_points, kinds, max_step
        As for :func:`continued_curves`.

    Returns
    -------
    xarray.Dataset
        Coordinates ``<p1>``, ``<p2>`` (the grid); ``region`` (int8, codes of
        :data:`REGIONS`), ``impacts_required`` (int8: the non-impacting response exceeds the
        stops), ``stable_symmetric`` (number of stable physical symmetric orbits, 0 to 2),
        ``threshold`` (the force level f_cr at which the non-impacting response reaches
        the stops, at each grid point); with ``curves`` the variables of
        :func:`continued_curves`.

    Examples
    --------
    >>> from tunedimpact.structures.parameters import Parameters
    >>> m = operating_map(Parameters(), grid=(20, 10), curves=False)
    >>> sorted(set(m["region"].values.ravel().tolist())) <= [0, 1, 2, 3]
    True
    """
    p1, p2 = _check_pair(system, parameters)
    b1, b2 = _check_box(bounds)
    period = check_period(period)
    if (not isinstance(grid, Sequence) or len(grid) != 2
            or not all(isinstance(g, int | np.integer) and not isinstance(g, bool)
                       and 2 <= g <= 2000 for g in grid)):
        raise ParameterError("grid", grid, "two integers in [2, 2000]")
    sig = np.linspace(b1[0], b1[1], int(grid[0]))
    second = np.linspace(b2[0], b2[1], int(grid[1]))
    region, req, good, thr = _grid_regions(system, p2, sig, second, period)
    dims = (p1, p2)
    ds = xr.Dataset(
        {
            "region": (dims, region, _region_attrs("operating region (from the continued "
                                                   "symmetric orbits)")),
            "impacts_required": (dims, req.astype(np.int8), cf_attrs(
                "the non-impacting response would exceed the stops (0/1)")),
            "stable_symmetric": (dims, good.astype(np.int8), cf_attrs(
                "stable physical symmetric impacting orbits (count)")),
            "threshold": (dims, np.asarray(thr, dtype=float), cf_attrs(
                "force level f_cr at which the non-impacting response reaches the stops")),
        },
        coords={p1: (p1, sig, _param_attrs(p1)), p2: (p2, second, _param_attrs(p2))},
        attrs={"title": f"Operating map in ({p1}, {p2})", "parameters": f"{p1},{p2}",
               "period_n": int(period), "region_codes": ", ".join(
                   f"{i} {r}" for i, r in enumerate(REGIONS))},
    )
    if isinstance(system, Parameters):
        ds.attrs.update(system.to_attrs())
    if curves:
        cv = continued_curves(system, (p1, p2), (b1, b2), levels=levels,
                              scan_points=scan_points, period=period, kinds=kinds,
                              max_step=max_step)
        ds = ds.merge(cv, combine_attrs="override")
    return ds


# ---------------------------------------------------------------------------------------
# brute force: simulated steady states
# ---------------------------------------------------------------------------------------
def classify_attractor(steady: Any, *, period: int = 1, tol: float = 1e-4) -> int:
    """The attractor code (:data:`ATTRACTORS`) of a simulated steady state.

    Parameters
    ----------
    steady : SteadyState
        From :func:`tunedimpact.engine.simulate.steady_state`.
    period : int
        N of the symmetric orbits looked for (2 impacts per N forcing periods).
    tol : float
        Relative tolerance of the symmetry test (impact states opposite), > 0.

    Returns
    -------
    int
        0 non-impacting, 1 symmetric (periodic, one impact on each stop per N forcing
        periods, the two impact states opposite), 2 another periodic motion, 3 one-sided
        (all recorded impacts on one stop), 4 not periodic (chaotic, quasi-periodic or not
        settled), 5 chattering (sticking in the window).
    """
    if steady.kind == "non-impacting":
        return 0
    sim = steady.simulation
    if steady.sticks or steady.kind == "chattering":
        return 5
    stops = np.asarray(sim.impact_stop)
    if stops.size and np.all(stops == stops[0]):
        return 3
    if steady.kind != "periodic":
        return 4
    if steady.period_impacts == 2 and steady.period_forcing == period and stops[0] != stops[1]:
        a = np.r_[sim.impact_position[0], sim.impact_velocity_after[0]]
        b = np.r_[sim.impact_position[1], sim.impact_velocity_after[1]]
        if np.max(np.abs(a + b)) <= tol * max(1.0, float(np.max(np.abs(a)))):
            return 1
    return 2


def _start_state(p: Parameters | Structure, sigma: float, start: str, period: int):
    """(initial state, t0) of a start of :data:`STARTS` at one grid point."""
    n = 2 if isinstance(p, Parameters) else int(p.ndof)
    if start == "symmetric":
        out = symmetric_orbit_arrays(p, [sigma], [_force_of(p)], period)
        ok = np.nonzero((out["physical"] & out["stable"])[0, 0])[0]
        if ok.size:
            br = int(ok[0])
            return out["state0"][0, 0, br], float(out["t0"][0, 0, br])
        return np.zeros(2 * n), 0.0
    if start == "linear" and isinstance(p, Parameters):
        from .linear import complex_amplitudes

        x, y = complex_amplitudes(p, sigma)
        w = p.order * sigma
        z = np.array([complex(x), complex(y)])
        s = np.r_[z.real, (1j * w * z).real]
        # Beyond the threshold the response would leave the stops: start it just inside.
        if abs(s[1]) >= 1.0:
            s[1] = math.copysign(1.0 - 1e-9, s[1])
        return s, 0.0
    if start == "linear":
        from .structural_linear import complex_amplitudes

        z = np.asarray(complex_amplitudes(p, sigma)).ravel()
        w = p.forcing.order * sigma
        s = np.r_[z.real, (1j * w * z).real]
        j = p.stops[0].coordinate
        bnd = p.stops[0].upper
        if abs(s[j]) >= bnd:
            s[j] = math.copysign(bnd * (1.0 - 1e-9), s[j])
        return s, 0.0
    return np.zeros(2 * n), 0.0


def simulate_point(p: Parameters | Structure, sigma: float, *, starts: Sequence[str] = STARTS,
                   transient_impacts: int = 1000, record_impacts: int = 200,
                   period: int = 1) -> dict[str, np.ndarray]:
    """Long simulations at one point from each start, classified.

    Parameters
    ----------
    p : Parameters or Structure
        The system at the point (its force level included).
    sigma : float
        σ > 0.
    starts : sequence of str
        Names of :data:`STARTS`.
    transient_impacts, record_impacts : int
        As for :func:`tunedimpact.engine.simulate.steady_state`.
    period : int
        N of the symmetric orbits (for the symmetric start and the classification).

    Returns
    -------
    dict of ndarray
        Per start: ``attractor`` (code), ``period_impacts``, ``mismatch``, ``peak`` (largest
        |z₀| of the first coordinate over the recorded impacts), ``impacts`` (simulated in
        all, transient included), ``t_end`` (forcing periods simulated).
    """
    from ..engine.simulate import simulate, steady_state

    att = np.zeros(len(starts))
    per = np.zeros(len(starts))
    mis = np.zeros(len(starts))
    peak = np.full(len(starts), np.nan)
    imp = np.zeros(len(starts))
    tend = np.zeros(len(starts))
    for i, st in enumerate(starts):
        s0, t0 = _start_state(p, sigma, st, period)
        omega = (p.order if isinstance(p, Parameters) else p.forcing.order) * sigma
        try:
            # The transient as steady_state runs it (same horizon and impact cap), here so
            # that its impacts are counted; then the recorded window and its classification.
            horizon = t0 + 2.0 * math.pi / omega * (2.0 * transient_impacts + 200.0)
            warm = simulate(p, sigma, s0, t0=t0, t_end=horizon, max_impacts=transient_impacts)
            ss = steady_state(p, sigma, warm.final_state, t0=warm.t_final, transient_impacts=0,
                              record_impacts=record_impacts)
        except (ParameterError, ValueError, ArithmeticError):
            att[i] = ATTRACTORS.index("failed")
            continue
        att[i] = classify_attractor(ss, period=period)
        per[i] = ss.period_impacts
        mis[i] = ss.mismatch
        sim = ss.simulation
        if sim.n_impacts:
            peak[i] = float(np.max(np.abs(sim.impact_position[:, 0])))
        imp[i] = warm.n_impacts + sim.n_impacts
        tend[i] = (sim.t_final - t0) * omega / (2.0 * math.pi)
    return {"attractor": att, "period_impacts": per, "mismatch": mis, "peak": peak,
            "impacts": imp, "t_end": tend}


def simulated_regions(attractor: Any, starts: Sequence[str] = STARTS) -> np.ndarray:
    """The region (:data:`REGIONS`) a set of simulated attractors shows, per point.

    Parameters
    ----------
    attractor : array_like (..., S)
        Attractor codes per start (last axis: ``starts``).
    starts : sequence of str
        The starts of the last axis.

    Returns
    -------
    ndarray of int8 (...)
        0 where a run stays non-impacting and none ends symmetric, 1 where one stays
        non-impacting and another ends on the symmetric orbit, 2 where none stays
        non-impacting and one ends symmetric, 3 otherwise.
    """
    a = np.asarray(attractor)
    if a.shape[-1] != len(starts):
        raise ParameterError("attractor", a.shape, f"last axis of length {len(starts)}")
    non = np.any(a == 0, axis=-1)
    sym = np.any(a == 1, axis=-1)
    return np.where(non, np.where(sym, 1, 0), np.where(sym, 2, 3)).astype(np.int8)


def compare_maps(continued: xr.Dataset, simulated: xr.Dataset,
                 starts: Sequence[str] = STARTS) -> xr.Dataset:
    """The continued and the simulated region side by side, with the reason for each
    difference.

    Parameters
    ----------
    continued : xarray.Dataset
        :func:`operating_map` on the same grid as ``simulated``.
    simulated : xarray.Dataset
        The ``operating_point`` study's results (variables ``attractor`` on (σ, q, start)
        and ``mismatch``), e.g. from :func:`tunedimpact.studies.study.open_study`.
    starts : sequence of str
        The study's starts.

    Returns
    -------
    xarray.Dataset
        ``region_continued``, ``region_simulated`` and ``agreement`` (codes ``agree``,
        ``near_curve`` — within one grid cell of a boundary of the continued map,
        ``coexisting_attractor`` — a run ends on an impacting attractor the continued
        region does not hold, ``long_transient`` — a run not settled (not periodic, its
        impacts one period apart still differing by less than 10⁻²), ``unexplained``);
        attribute ``agreement_fraction`` (cells agreeing or next to a curve).
    """
    p1, p2 = continued.attrs["parameters"].split(",")
    rc = continued["region"].transpose(p1, p2).values
    att = simulated["attractor"].transpose(p1, p2, "start").values
    mis = simulated["mismatch"].transpose(p1, p2, "start").values
    if att.shape[:2] != rc.shape:
        raise ParameterError("simulated", att.shape[:2], f"the continued grid {rc.shape}")
    rs = simulated_regions(att, starts)
    # A cell next to a boundary of the continued map: its 8 neighbours do not all agree.
    pad = np.pad(rc, 1, mode="edge")
    near = np.zeros(rc.shape, dtype=bool)
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            near |= pad[1 + di:1 + di + rc.shape[0], 1 + dj:1 + dj + rc.shape[1]] != rc
    transient = np.any((att == 4) & (mis < 1e-2), axis=-1)
    expected_sym = (rc == 1) | (rc == 2)
    other = np.any(np.isin(att, (2, 3, 4, 5)), axis=-1)
    code = np.full(rc.shape, 4, dtype=np.int8)
    code[rs == rc] = 0
    diff = rs != rc
    code[diff & near] = 1
    code[diff & ~near & transient] = 3
    code[diff & ~near & ~transient & other & ~expected_sym] = 2
    code[diff & ~near & ~transient & other & expected_sym & (rs == 3)] = 2
    dims = (p1, p2)
    out = xr.Dataset(
        {"region_continued": (dims, rc, _region_attrs("region from continuation")),
         "region_simulated": (dims, rs, _region_attrs("region from the simulations")),
         "agreement": (dims, code, {"long_name": "agreement of the two maps", "units": "1",
                                    "flag_values": list(range(len(AGREEMENT))),
                                    "flag_meanings": " ".join(AGREEMENT)})},
        coords={p1: continued[p1], p2: continued[p2]},
    )
    ok = np.isin(code, (0, 1))
    out.attrs["agreement_fraction"] = float(ok.mean())
    out.attrs["cells_differing_away_from_curves"] = int(np.sum(~ok))
    return out


def basin_fractions(basins: xr.Dataset) -> xr.DataArray:
    """The fraction of the initial states that ends on each attractor.

    Parameters
    ----------
    basins : xarray.Dataset
        The ``basins`` study's results (``attractor`` on the grid and (``y0``, ``ydot0``)).

    Returns
    -------
    xarray.DataArray
        On the grid and ``attractor`` (names of :data:`ATTRACTORS`): fractions in [0, 1]
        summing to 1 over ``attractor`` at each grid point.
    """
    att = basins["attractor"]
    fr = [(att == k).mean(dim=("y0", "ydot0")) for k in range(len(ATTRACTORS))]
    out = xr.concat(fr, dim="attractor").assign_coords(attractor=list(ATTRACTORS))
    out.attrs = cf_attrs("fraction of the initial states ending on each attractor")
    return out


# ---------------------------------------------------------------------------------------
# study analyses (registered with the study engine by tunedimpact.analysis.registry)
# ---------------------------------------------------------------------------------------
def _op_outputs(sweep: dict, options: dict, structure=None) -> dict:
    ns = len(STARTS)
    per = (("start",), (ns,))
    return {
        "attractor": (*per, {"long_name": "attractor reached from each start", "units": "1",
                             "flag_values": list(range(len(ATTRACTORS))),
                             "flag_meanings": " ".join(ATTRACTORS)}),
        "period_impacts": (*per, cf_attrs("impacts per period (0: not periodic)")),
        "mismatch": (*per, cf_attrs("periodicity mismatch of the recorded impacts")),
        "peak": (*per, cf_attrs("largest |z₀| at the recorded impacts")),
        "impacts": (*per, cf_attrs("impacts simulated (transient included)")),
        "region": ((), (), _region_attrs("region shown by the simulations")),
    }


def _op_compute(p, sigma, sweep: dict, options: dict) -> dict:
    if not sigma or sigma <= 0:
        raise ParameterError("sigma", sigma, "> 0")
    out = simulate_point(p, float(sigma), transient_impacts=options["transient_impacts"],
                         record_impacts=options["record_impacts"], period=options["period"])
    out["region"] = float(simulated_regions(out["attractor"][None, :])[0])
    return out


def _op_coords(sweep: dict, options: dict) -> dict:
    return {"start": np.arange(len(STARTS), dtype=float)}


def _basin_outputs(sweep: dict, options: dict, structure=None) -> dict:
    shape = (len(sweep["y0"]), len(sweep["ydot0"]))
    return {"attractor": (("y0", "ydot0"), shape, {
        "long_name": "attractor reached from each initial state", "units": "1",
        "flag_values": list(range(len(ATTRACTORS))), "flag_meanings": " ".join(ATTRACTORS)})}


def _basin_compute(p, sigma, sweep: dict, options: dict) -> dict:
    from ..engine.simulate import steady_state

    if not sigma or sigma <= 0:
        raise ParameterError("sigma", sigma, "> 0")
    y0s = np.asarray(sweep["y0"], dtype=float)
    v0s = np.asarray(sweep["ydot0"], dtype=float)
    n = 2 if isinstance(p, Parameters) else int(p.ndof)
    j = 1 if isinstance(p, Parameters) else p.stops[0].coordinate
    bnd = 1.0 if isinstance(p, Parameters) else float(p.stops[0].upper)
    att = np.zeros((y0s.size, v0s.size))
    for a, y0 in enumerate(y0s):
        if not abs(y0) < bnd:
            raise ParameterError("sweep.y0", float(y0), f"inside the stops (|y0| < {bnd:g})")
        for b, v0 in enumerate(v0s):
            s0 = np.zeros(2 * n)
            s0[j], s0[n + j] = y0, v0
            try:
                ss = steady_state(p, float(sigma), s0,
                                  transient_impacts=options["transient_impacts"],
                                  record_impacts=options["record_impacts"])
                att[a, b] = classify_attractor(ss, period=options["period"])
            except (ParameterError, ValueError, ArithmeticError):
                att[a, b] = ATTRACTORS.index("failed")
    return {"attractor": att}


def _basin_coords(sweep: dict, options: dict) -> dict:
    return {"y0": np.asarray(sweep["y0"], dtype=float),
            "ydot0": np.asarray(sweep["ydot0"], dtype=float)}
