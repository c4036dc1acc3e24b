"""Benchmark: the tracked peak curve x_max(f) against the refined grid (Fig. 11 curves).

Ours: :func:`tunedimpact.analysis.peak_tracking.track_peak` over 40 forces (the Fig. 11
force levels) on the paper's reading, for the eleven Fig. 11 cases.

Baseline: :func:`tunedimpact.analysis.peak_tracking.grid_peak`: the orbit envelope on the
Fig. 11 grid of 2,000 σ (all forces batched, as :func:`~tunedimpact.analysis.sweeps.peak_response`
does), each force's maximum refined by zooming to 1e-13 in σ. Printed per case: orbit solves
and time of both, their ratio, and the largest relative difference of the peaks.

Usage::

    python benchmarks/peak_tracking.py [--json PATH] [--forces 40]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from tunedimpact.analysis.peak_tracking import grid_peak, track_peak
from tunedimpact.figures.studies import FIG11_SIGMA, fig11_cases


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the results to this file")
    ap.add_argument("--forces", type=int, default=40)
    args = ap.parse_args()
    forces = np.linspace(0.0005, 0.02, args.forces)
    sig = np.linspace(*FIG11_SIGMA, 2000)
    track_peak(fig11_cases()[0][2], forces[:2])  # compile the kernels outside the timing
    rows = []
    for panel, label, p in fig11_cases():
        t0 = time.perf_counter()
        tr = track_peak(p, forces, "force", FIG11_SIGMA)
        t_track = time.perf_counter() - t0
        t0 = time.perf_counter()
        gr = grid_peak(p, forces, sig)
        t_grid = time.perf_counter() - t0
        rel = float(np.max(np.abs(tr.x_max.values - gr.x_max.values) / gr.x_max.values))
        n_tr, n_gr = int(tr.orbit_solves.sum()), int(gr.orbit_solves.sum())
        rows.append({"case": f"{panel}: {label}", "tracked_solves": n_tr, "grid_solves": n_gr,
                     "grid_points_solves": int(sig.size * forces.size),
                     "solve_ratio": n_gr / n_tr, "tracked_s": t_track, "grid_s": t_grid,
                     "max_relative_difference": rel})
        print(f"{panel}: {label:10s} tracked {n_tr:6d} solves {t_track:6.2f} s | grid+refine "
              f"{n_gr:6d} solves {t_grid:6.2f} s | ratio {n_gr / n_tr:5.1f}x solves, "
              f"{t_grid / t_track:4.1f}x time | max rel diff {rel:.1e}")
    tot_tr = sum(r["tracked_solves"] for r in rows)
    tot_gr = sum(r["grid_solves"] for r in rows)
    print(f"all: tracked {tot_tr} solves {sum(r['tracked_s'] for r in rows):.2f} s, grid "
          f"{tot_gr} solves {sum(r['grid_s'] for r in rows):.2f} s ({tot_gr / tot_tr:.1f}x)")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2)


if __name__ == "__main__":
    main()
