"""Benchmark: the exact event-driven simulator against a SciPy solve_ivp baseline.

Cases (paper parameters μ=0.024, α=0.84, δ=0.67, ñ=3.007, e=0.8, f=0.005, n=3):
  (a) Fig. 8 at σ = 0.33, (b) the chaotic Fig. 10 case σ = 0.343.

The baseline integrates the same equations with DOP853 (rtol 1e-10, atol 1e-12), terminal
events at y = ±1, and is restarted after each impact with the same impact law. Both start
from the same state; the impact times are compared one by one until the two runs separate
(different stop, or a time difference above 1e-6: chaos amplifies the baseline's 1e-10
errors), and the largest difference before that point is reported.

Usage::

    python benchmarks/simulate.py [--impacts 1000000] [--baseline-impacts 300] [--repeat 3]
                                   [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from scipy.integrate import solve_ivp

from tunedimpact import Parameters
from tunedimpact.engine.simulate import HybridModel, simulate
from tunedimpact.structures import LinearSystem

SEPARATION = 1e-6


def baseline(system: LinearSystem, s0, n_impacts: int, rtol=1e-10, atol=1e-12):
    """solve_ivp DOP853 with terminal events at the stops, restarted after each impact."""
    n = system.ndof
    j = system.stop
    mi = np.linalg.inv(system.mass)
    u = system.direction
    e = system.restitution

    def rhs(t, s):
        a = mi @ (system.force * np.cos(system.omega * t) - system.damping @ s[n:]
                  - system.stiffness @ s[:n])
        return np.concatenate([s[n:], a])

    def hi(t, s):
        return s[j] - system.upper

    def lo(t, s):
        return s[j] - system.lower

    hi.terminal = lo.terminal = True
    hi.direction, lo.direction = 1, -1
    period = 2 * np.pi / system.omega
    t, s = 0.0, np.array(s0, float)
    times, stops = [], []
    while len(times) < n_impacts:
        sol = solve_ivp(rhs, (t, t + 10 * period), s, method="DOP853", rtol=rtol, atol=atol,
                        events=[hi, lo])
        hits = [(te[0], k) for k, te in enumerate(sol.t_events) if len(te)]
        if not hits:
            t, s = sol.t[-1], sol.y[:, -1]
            continue
        t, k = min(hits)
        s = sol.y_events[k][0].copy()
        side = 1 if k == 0 else -1
        s[j] = system.upper if side == 1 else system.lower
        s[n:] -= (1 + e) * s[n + j] * u
        times.append(t)
        stops.append(side)
    return np.array(times), np.array(stops)


def run_case(name: str, sigma: float, n_ours: int, n_base: int, repeat: int = 3) -> dict:
    p = Parameters(mass_ratio=0.024, alpha=0.84, delta=0.67, tuning=3.007, order=3,
                   restitution=0.8, force=0.005)
    system = LinearSystem.from_parameters(p, sigma)
    model = HybridModel.build(system)
    s0 = np.array([0.0, 0.0, 0.0, 0.0])
    simulate(model, None, s0, max_impacts=100)  # compile / load the cached kernels
    # Best of ``repeat`` runs for both (timeit's rule: the slower runs measure the machine's
    # noise, which on this shared 2-core VM reaches ±20 %).
    t_ours = t_base = np.inf
    for _ in range(repeat):
        tic = time.perf_counter()
        ours = simulate(model, None, s0, max_impacts=n_ours)
        t_ours = min(t_ours, time.perf_counter() - tic)
        tic = time.perf_counter()
        bt, bs = baseline(system, s0, n_base)
        t_base = min(t_base, time.perf_counter() - tic)
    m = min(len(bt), ours.n_impacts)
    dt = np.abs(bt[:m] - ours.impact_time[:m])
    bad = np.flatnonzero((dt > SEPARATION) | (bs[:m] != ours.impact_stop[:m]))
    upto = int(bad[0]) if bad.size else m
    res = {
        "case": name,
        "sigma": sigma,
        "ours_impacts": int(ours.n_impacts),
        "ours_seconds": t_ours,
        "ours_impacts_per_s": ours.n_impacts / t_ours,
        "ours_steps_per_impact": ours.steps / max(ours.n_impacts, 1),
        "baseline_impacts": len(bt),
        "baseline_seconds": t_base,
        "baseline_impacts_per_s": len(bt) / t_base,
        "ratio": (ours.n_impacts / t_ours) / (len(bt) / t_base),
        "compared_impacts": upto,
        "separated_at": int(bad[0]) if bad.size else None,
        "max_time_diff": float(dt[:upto].max()) if upto else float("nan"),
        "max_time_diff_first50": float(dt[:min(50, upto)].max()) if upto else float("nan"),
    }
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--impacts", type=int, default=1_000_000, help="impacts for ours")
    ap.add_argument("--baseline-impacts", type=int, default=300, help="impacts for solve_ivp")
    ap.add_argument("--json", default=None, help="write the results as a JSON list")
    ap.add_argument("--repeat", type=int, default=3,
                    help="timed runs of each side; the shortest counts (default 3)")
    args = ap.parse_args()
    results = []
    for name, sigma in (("fig8_sigma0.33", 0.33), ("fig10_sigma0.343", 0.343)):
        r = run_case(name, sigma, args.impacts, args.baseline_impacts, args.repeat)
        results.append(r)
        sep = (f"the runs separate at impact {r['separated_at']} (chaos/near-grazing "
               f"amplifies the baseline's tolerance)" if r["separated_at"] is not None
               else f"no separation over the {r['compared_impacts']} compared impacts")
        print(f"{name}: ours {r['ours_impacts_per_s']:,.0f} impacts/s "
              f"({r['ours_steps_per_impact']:.1f} search steps/impact), baseline "
              f"{r['baseline_impacts_per_s']:,.1f} impacts/s, ratio {r['ratio']:,.0f}x; "
              f"max |Δt| = {r['max_time_diff']:.2e} over {r['compared_impacts']} impacts "
              f"({r['max_time_diff_first50']:.1e} over the first 50); {sep}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=2)


if __name__ == "__main__":
    main()
