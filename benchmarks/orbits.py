"""Benchmark: symmetric impacting orbits over a σ grid, ours vs a per-point fsolve baseline.

Ours: :func:`tunedimpact.analysis.orbits.response_curve` on 10,000 speeds — all roots of the matching
conditions (batched elimination + quadratic), non-penetration by the guaranteed crossing
search, peaks and Floquet multipliers (stacked eigen-decompositions).

Baseline: for each σ, build the exact flight (:class:`tunedimpact.engine.flight.FlightModel`) and
solve the four matching equations in (x₀, ẋ₀, ẏ₀, nστ₀) with ``scipy.optimize.fsolve``
from several phase guesses, then the monodromy (saltation) of each distinct root found. It is
timed on a subsample and scaled to 10,000 points (said so in the output).

Also timed: a full Fig. 8 curve (2,000 σ points, stability and non-penetration included).

Usage::

    python benchmarks/orbits.py [--json PATH] [--baseline-points 200]
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np
from scipy.optimize import fsolve

from tunedimpact.analysis.orbits import response_curve
from tunedimpact.engine.flight import FlightModel
from tunedimpact.structures import LinearSystem
from tunedimpact.structures.parameters import Parameters, impact_direction

PARAMS = Parameters(mass_ratio=0.024, alpha=0.84, delta=0.67, tuning=3.007, order=3,
                    restitution=0.8, force=0.005)
GUESSES = (0.0, 0.5 * math.pi, math.pi, 1.5 * math.pi)


def baseline_point(p: Parameters, sigma: float) -> list[np.ndarray]:
    """Roots and multipliers at one σ the straightforward way (fsolve from several guesses)."""
    fm = FlightModel.build(LinearSystem.from_parameters(p, sigma))
    e = p.restitution
    u = np.array([0.0, 0.0, impact_direction(p)[0], 1.0])
    span = math.pi / fm.omega
    phi = fm.transition(span)

    def equations(z):
        x0, xd0, yd0, th = z
        t0 = th / fm.omega
        s0 = np.array([x0, 1.0, xd0, yd0])
        sm = fm.state(t0, s0, np.array([t0 + span]))[0]
        sp = sm - (1.0 + e) * sm[3] * u
        return sp + s0

    roots = []
    for th in GUESSES:
        z, _info, ier, _msg = fsolve(equations, [0.01, 0.0, -0.1, th], full_output=True)
        if ier == 1 and not any(np.allclose(z[:3], r[:3], atol=1e-8) for r in roots):
            roots.append(z)
    out = []
    for z in roots:
        x0, xd0, yd0, th = z
        t0 = th / fm.omega
        sm = fm.state(t0, np.array([x0, 1.0, xd0, yd0]), np.array([t0 + span]))[0]
        acc = lambda s, t: fm.a @ s + np.r_[0.0, 0.0, np.linalg.solve(
            fm.system.mass, fm.system.force)] * math.cos(fm.omega * t)
        rmat = np.eye(4) - (1.0 + e) * np.outer(u, np.eye(4)[3])
        salt = rmat + np.outer(acc(rmat @ sm, t0 + span) - rmat @ acc(sm, t0 + span),
                               np.eye(4)[1]) / sm[3]
        half = -salt @ phi
        out.append(np.linalg.eigvals(half @ half))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write ours_s, baseline_s, ratio, fig8_curve_s here")
    ap.add_argument("--points", type=int, default=10_000)
    ap.add_argument("--baseline-points", type=int, default=200,
                    help="subsample actually solved by the baseline (time scaled up)")
    args = ap.parse_args()

    sig = np.linspace(0.30, 0.40, args.points)
    response_curve(PARAMS, sig[:8])  # compile / load the numba kernels outside the timing

    t = time.perf_counter()
    ds = response_curve(PARAMS, sig)
    ours = time.perf_counter() - t

    sub = sig[:: max(1, args.points // args.baseline_points)]
    t = time.perf_counter()
    nroots = 0
    for s in sub:
        nroots += len(baseline_point(PARAMS, float(s)))
    base_sub = time.perf_counter() - t
    baseline = base_sub * args.points / sub.size

    sig8 = np.linspace(0.30, 0.40, 2000)
    best = math.inf
    for _ in range(3):
        t = time.perf_counter()
        response_curve(PARAMS, sig8)
        best = min(best, time.perf_counter() - t)

    found = int(ds["exists"].sum())
    print(f"ours:     {ours:.3f} s for {args.points} sigma points ({found} roots, stability, "
          "non-penetration, peaks)")
    print(f"baseline: {baseline:.2f} s (fsolve x{len(GUESSES)} guesses per point; timed on "
          f"{sub.size} points = {base_sub:.2f} s and scaled to {args.points}; {nroots} roots)")
    print(f"ratio:    {baseline / ours:.0f}x")
    print(f"Fig. 8 curve (2000 points, stability + non-penetration): {best:.3f} s (best of 3)")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"ours_s": ours, "baseline_s": baseline, "ratio": baseline / ours,
                       "fig8_curve_s": best, "baseline_points_timed": int(sub.size),
                       "points": args.points}, fh, indent=2)


if __name__ == "__main__":
    main()
