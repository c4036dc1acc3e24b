"""Benchmark: the exact engine with many constraints against a SciPy solve_ivp baseline.

The system is a ring of N blade–absorber sectors (the paper's blade with its absorber,
μ=0.024, α=0.84, δ=0.67, ñ=3.007, e=0.8), the blades coupled to their neighbours by springs
κ (x_j's equation gets κ(2x_j − x_{j−1} − x_{j+1})), and blade j forced by
f cos(nστ − 2πnj/N) (engine order n = 3: a travelling wave). That is 2N degrees of freedom
and k = N constraints |y_j| ≤ 1. The baseline integrates the same equations with DOP853
(rtol = atol = 1e-12), one terminal event per stop (2N events) plus an event on every
gap velocity ẏ_j = 0 (the apex safeguard, so that a near-graze is not stepped over),
restarted after each impact with the same impact law.

Also: the cost per impact of our engine as k grows (k = 1, 2, 4, 12, 24 sectors).

Usage::

    python benchmarks/multistop.py [--impacts 20000] [--baseline-impacts 300] [--repeat 2]
                                    [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from tunedimpact import Parameters
from tunedimpact.engine.simulate import HybridModel, simulate
from tunedimpact.structures import Constraint, LinearSystem
from tunedimpact.structures.parameters import damping_matrix, mass_matrix, stiffness_matrix

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from _multistop_reference import ReferenceProblem, reference_simulate  # noqa: E402

SIGMA = 0.33
FORCE = 0.005
COUPLING = 0.05
ORDER = 3


def ring(n_sectors: int, sigma: float = SIGMA, coupling: float = COUPLING) -> LinearSystem:
    """The ring of ``n_sectors`` blade–absorber sectors as one LinearSystem."""
    p = Parameters(mass_ratio=0.024, alpha=0.84, delta=0.67, tuning=3.007, order=ORDER,
                   restitution=0.8, force=FORCE)
    m1, c1, k1 = mass_matrix(p), damping_matrix(p, sigma), stiffness_matrix(p, sigma)
    n = 2 * n_sectors
    m, c, k = (np.zeros((n, n)) for _ in range(3))
    force = np.zeros(n)
    phase = np.zeros(n)
    for j in range(n_sectors):
        sl = slice(2 * j, 2 * j + 2)
        m[sl, sl], c[sl, sl], k[sl, sl] = m1, c1, k1
        force[2 * j] = FORCE
        phase[2 * j] = -2.0 * np.pi * ORDER * j / n_sectors
        if n_sectors > 1:
            for nb in ((j - 1) % n_sectors, (j + 1) % n_sectors):
                k[2 * j, 2 * j] += coupling
                k[2 * j, 2 * nb] -= coupling
    cons = [Constraint(np.eye(n)[2 * j + 1], -1.0, 1.0, restitution=0.8)
            for j in range(n_sectors)]
    return LinearSystem(mass=m, damping=c, stiffness=k, force=force, omega=ORDER * sigma,
                        constraints=cons, force_phase=phase if n_sectors > 1 else None)


def baseline(system: LinearSystem, s0, n_impacts: int, rtol=1e-12, atol=1e-12):
    """solve_ivp DOP853 with one terminal event per stop and the apex safeguard.

    This is the slow reference of the tests (``tests/_multistop_reference.py``: one terminal
    event per finite bound, a non-terminal event on every gap velocity so that a graze
    inside one solver step is not stepped over, events polished by Newton steps), run at
    the tolerances of ``benchmarks/simulate.py``'s baseline.
    """
    prob = ReferenceProblem.from_system(system)
    run = reference_simulate(prob, 0.0, s0, n_impacts, rtol=rtol, atol=atol,
                             stop_unsupported=True)
    return run.time, run.constraint


def timed(fn, repeat):
    best, out = np.inf, None
    for _ in range(repeat):
        tic = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - tic)
    return best, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--impacts", type=int, default=20_000, help="impacts for ours")
    ap.add_argument("--baseline-impacts", type=int, default=300, help="impacts for solve_ivp")
    ap.add_argument("--repeat", type=int, default=2, help="timed runs; the shortest counts")
    ap.add_argument("--json", default=None, help="write the results as JSON")
    args = ap.parse_args()
    rng = np.random.default_rng(1)
    results = {"scaling": []}
    for ns in (1, 2, 4, 12, 24):
        system = ring(ns)
        model = HybridModel.build(system)
        s0 = np.zeros(2 * system.ndof)
        s0[1:system.ndof:2] = rng.uniform(-0.5, 0.5, ns)
        simulate(model, None, s0, max_impacts=50)  # compile / load the cached kernels
        t_ours, ours = timed(lambda m=model, s=s0: simulate(m, None, s, max_impacts=args.impacts),
                             args.repeat)
        row = {"sectors": ns, "dof": system.ndof, "constraints": ns,
               "impacts": int(ours.n_impacts), "seconds": t_ours,
               "impacts_per_s": ours.n_impacts / t_ours,
               "us_per_impact": 1e6 * t_ours / max(ours.n_impacts, 1),
               "held_motions_built": len(model._held)}
        results["scaling"].append(row)
        print(f"k = {ns:2d} ({system.ndof:2d} DOF): {row['impacts_per_s']:,.0f} impacts/s, "
              f"{row['us_per_impact']:.2f} µs/impact, {row['held_motions_built']} held motions")
        if ns == 12:
            t_base, (bt, bw) = timed(
                lambda y=system, s=s0: baseline(y, s, args.baseline_impacts), args.repeat)
            m = min(len(bt), ours.n_impacts)
            dt = np.abs(bt[:m] - ours.impact_time[:m])
            same = np.flatnonzero((dt > 1e-6) | (bw[:m] != ours.impact_constraint[:m]))
            upto = int(same[0]) if same.size else m
            results["ring12"] = {
                "ours_impacts_per_s": row["impacts_per_s"],
                "baseline_impacts_per_s": len(bt) / t_base,
                "ratio": row["impacts_per_s"] / (len(bt) / t_base),
                "agree_impacts": upto,
                "max_time_diff": float(dt[:upto].max()) if upto else float("nan"),
            }
            r = results["ring12"]
            print(f"ring of 12 (24 DOF, 12 constraints): ours {r['ours_impacts_per_s']:,.0f} "
                  f"impacts/s, solve_ivp {r['baseline_impacts_per_s']:,.1f} impacts/s, ratio "
                  f"{r['ratio']:,.0f}x; the impact sequences agree over the first "
                  f"{r['agree_impacts']} impacts (max |Δt| {r['max_time_diff']:.1e})")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=2)


if __name__ == "__main__":
    main()
