"""Benchmark: two-parameter continuation and operating maps (issue 14).

1. A two-parameter curve of 1,000 points: the grazing saddle-node curve of the paper's design
   in (σ, f) (:func:`tunedimpact.analysis.continuation.continue_bifurcation`), against the
   baseline a user would write with the one-parameter tool: at each force level of the curve,
   :func:`~tunedimpact.analysis.orbits.locate_bifurcations` on a σ grid. The baseline is timed
   on ``--baseline-levels`` of the curve's force levels and scaled to the curve's points (said
   so in the output); its grazing points are checked against the curve.
2. A fold curve (the cusp at f ≈ 0.004) and the paper's (σ, f) operating map from continuation
   (200 × 200 grid, all curves).
3. The brute-force operating map as a study (``operating_point``: three long simulations per
   point) on a 2-worker dask.distributed LocalCluster: a ``--grid`` × ``--grid`` map is timed
   (cluster start-up and the workers' first, JIT-loading call excluded, as in
   benchmarks/studies.py) and its impacts/s extrapolated to 200 × 200.

Usage::

    python benchmarks/continuation.py [--json PATH] [--repeat 3] [--baseline-levels 20]
                                      [--grid 20] [--no-study]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from tunedimpact.analysis.continuation import continue_bifurcation
from tunedimpact.analysis.linear import critical_force
from tunedimpact.analysis.operating_map import compare_maps, operating_map
from tunedimpact.analysis.orbits import locate_bifurcations
from tunedimpact.structures.parameters import Parameters

PAPER = Parameters()
BOX = ((0.05, 0.8), (1e-4, 0.1))
SCAN = np.linspace(0.05, 0.8, 1501)


def _best_of(repeat: int, fn):
    best, out = np.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def _curve():
    return continue_bifurcation(PAPER, "grazing_saddle_node", ("sigma", "force"), (0.36, 0.005),
                                BOX, max_points=1000, max_step=0.002)


def _baseline(forces: np.ndarray) -> list[list[float]]:
    """The grazing speeds at each force level, the one-parameter way."""
    out = []
    for f in forces:
        recs = locate_bifurcations(PAPER.replace(force=float(f)), SCAN)
        out.append([r["sigma"] for r in recs if r["kind"] == "grazing_saddle_node"])
    return out


def _study(grid: int, workers: int = 2):
    from tunedimpact.studies.study import make_executor, parse_spec, run_study

    def spec(n, s=(0.30, 0.40), f=(0.001, 0.012)):
        return parse_spec({
            "analysis": "operating_point",
            "parameters": {"mass_ratio": 0.024, "alpha": 0.84, "delta": 0.67,
                           "tuning": 3.007, "order": 3, "restitution": 0.8},
            "grid": {"sigma": {"start": s[0], "stop": s[1], "num": n},
                     "force": {"start": f[0], "stop": f[1], "num": n}},
        })

    with tempfile.TemporaryDirectory() as tmp, make_executor(workers=workers) as ex:
        run_study(spec(4), Path(tmp) / "warm.zarr", executor=ex)  # warm the workers
        t = time.perf_counter()
        ds = run_study(spec(grid), Path(tmp) / "map.zarr", executor=ex)
        dt = time.perf_counter() - t
    return dt, ds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the timings to this JSON file")
    ap.add_argument("--repeat", type=int, default=3, help="timed runs; the shortest counts")
    ap.add_argument("--baseline-levels", type=int, default=20,
                    help="force levels the baseline is timed on (scaled to the curve)")
    ap.add_argument("--grid", type=int, default=20, help="side of the timed study grid")
    ap.add_argument("--no-study", action="store_true", help="skip the brute-force study")
    args = ap.parse_args()
    res: dict[str, float] = {}

    _curve()  # imports and JIT
    t_ours, cv = _best_of(args.repeat, _curve)
    npts = cv.sizes["point"]
    fcr_err = float(np.max(np.abs(cv["force"].values
                                  / critical_force(PAPER, cv["sigma"].values) - 1.0)))
    print(f"grazing saddle-node curve in (sigma, f): {npts} points in {t_ours:.2f} s "
          f"({1e3 * t_ours / npts:.2f} ms/point; target: 1,000 points < 2 s); "
          f"max |f/f_cr - 1| = {fcr_err:.1e}")
    idx = np.linspace(0, npts - 1, args.baseline_levels).round().astype(int)
    t = time.perf_counter()
    base = _baseline(cv["force"].values[idx])
    t_base = (time.perf_counter() - t) * npts / idx.size
    dev = max(min(abs(x - cv["sigma"].values[i]) for x in b) for i, b in zip(idx, base,
                                                                             strict=True) if b)
    print(f"baseline (locate_bifurcations on {SCAN.size} sigma at each force level): "
          f"{t_base:.1f} s for {npts} levels (timed on {idx.size}, scaled); "
          f"ratio {t_base / t_ours:.0f}x; largest |sigma difference| {dev:.1e}")
    res.update(curve_points=npts, curve_s=t_ours, baseline_s=t_base,
               curve_speedup=t_base / t_ours, curve_vs_fcr=fcr_err, baseline_difference=dev)

    p2 = Parameters(force=0.002)
    t_fold, fold = _best_of(args.repeat, lambda: continue_bifurcation(
        p2, "fold", ("sigma", "force"), (0.30, 0.002), ((0.30, 0.40), (0.001, 0.0045)),
        max_points=400))
    print(f"fold curve (cusp at f = 0.00397): {fold.sizes['point']} points in {t_fold:.2f} s")
    res.update(fold_points=int(fold.sizes["point"]), fold_s=t_fold)

    t_map, m = _best_of(args.repeat, lambda: operating_map(PAPER, grid=(200, 200)))
    kinds = ", ".join(f"{k} ({n})" for k, n in zip(m["curve_kind"].values,
                                                   m["curve_points"].values, strict=True))
    print(f"operating map of the paper's design from continuation (200 x 200, curves: "
          f"{kinds}): {t_map:.2f} s (target < 10 s)")
    res["map_s"] = t_map

    if not args.no_study:
        n = args.grid
        dt, ds = _study(n)
        impacts = float(ds["impacts"].sum())
        rate = impacts / dt
        scale = (200 * 200) / (n * n)
        cmp = compare_maps(operating_map(PAPER, grid=(n, n), curves=False), ds)
        print(f"brute-force map as a study on 2 workers: {n} x {n} grid (3 starts, 1000 + 200 "
              f"impacts each) in {dt:.1f} s, {impacts:.3g} impacts ({rate:,.0f} impacts/s; "
              f"transients included); 200 x 200 "
              f"extrapolated: {dt * scale / 60:.1f} min; agreement with the continued map "
              f"{100 * cmp.attrs['agreement_fraction']:.1f} % of cells (the rest named)")
        res.update(study_grid=n, study_s=dt, study_impacts_per_s=rate,
                   study_200x200_s=dt * scale,
                   study_agreement=cmp.attrs["agreement_fraction"])
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(res, fh, indent=2)


if __name__ == "__main__":
    main()
