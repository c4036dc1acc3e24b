"""Benchmark: the full Fig. 11 set (11 curves × 40 forces × 2000 σ) serial vs a 2-worker
dask.distributed LocalCluster, and simulated bifurcation-diagram throughput (impacts/s).

    python benchmarks/studies.py [--repeat 3] [--json PATH]

Targets (issue 6): Fig. 11 set under 20 s, 2-worker speed-up ≥ 1.7×. Cluster start-up and
the workers' first (JIT-loading) call are excluded from the timed run: they are paid once
per session, not per study.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from tunedimpact import Parameters
from tunedimpact.analysis.sweeps import bifurcation_diagram, peak_response
from tunedimpact.figures.studies import FIG11_SIGMA, fig11_cases


def _fig11(executor=None):
    params = [c[2] for c in fig11_cases()]
    forces = np.linspace(0.0005, 0.02, 40)
    sigma = np.linspace(*FIG11_SIGMA, 2000)
    return peak_response(params, forces, sigma, "orbits", executor=executor)


def _best_of(repeat: int, fn):
    """Shortest wall time of ``repeat`` calls (timeit's rule: the others measure the
    machine's noise, not the code) and the last result."""
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the timings to this JSON file")
    ap.add_argument("--repeat", type=int, default=3,
                    help="timed runs of each measurement; the shortest counts (default 3)")
    args = ap.parse_args()

    _fig11()  # JIT and import warm-up in this process
    t_serial, serial = _best_of(args.repeat, _fig11)
    print(f"Fig. 11 set (11 curves x 40 forces x 2000 sigma), serial: {t_serial:.2f} s "
          f"(best of {args.repeat})")

    from tunedimpact.studies.study import make_executor

    with make_executor(workers=2) as ex:  # the embedded cluster a study gets
        _fig11(ex)  # warm the workers
        t_par, par = _best_of(args.repeat, lambda: _fig11(ex))
    same = serial.identical(par)
    print(f"Fig. 11 set, 2 workers (embedded LocalCluster): {t_par:.2f} s; speed-up "
          f"{t_serial / t_par:.2f}x; identical to serial: {same}")

    p = Parameters(restitution=0.8, force=0.005)
    bifurcation_diagram(p, [0.34], "up", 100, 20)  # warm-up
    t_bif, ds = _best_of(args.repeat, lambda: bifurcation_diagram(
        p, np.linspace(0.33, 0.35, 21), "both", 2000, 200))
    impacts = int(ds["impacts"].sum())
    rate = impacts / t_bif
    print(f"bifurcation diagram (2 x 21 sigma, 2000 + 200 impacts each, Lyapunov on): "
          f"{impacts} impacts in {t_bif:.2f} s = {rate:,.0f} impacts/s (serial)")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"fig11_serial_s": t_serial, "fig11_2workers_s": t_par,
                       "speedup": t_serial / t_par, "bifurcation_impacts_per_s": rate,
                       "identical": bool(same)}, fh, indent=2)


if __name__ == "__main__":
    main()
