"""Benchmark: vectorised linear analysis vs a per-point Python loop with an eigensolver.

Ours: ω₁, ω₂, the modal ratios r₁, r₂ and the steady state X, Y over N σ points (default
10⁶), each a handful of NumPy array expressions (tunedimpact.analysis.linear).

Baseline: a plain Python loop that, per σ, builds K(σ), solves the generalised symmetric
eigenproblem with ``scipy.linalg.eigh(K, M)`` (ω₁, ω₂ and the eigenvectors give r₁, r₂) and
X, Y with ``numpy.linalg.solve``. The loop is timed on a subsample (default 10⁴ points) and
scaled linearly to N, which the script prints.

    python benchmarks/linear.py [--points 1000000] [--loop-points 10000] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import scipy.linalg

from tunedimpact.analysis.linear import modal_ratios, natural_frequencies, steady_state
from tunedimpact.structures.parameters import Parameters, mass_matrix, stiffness_matrix


def ours(p: Parameters, sigma: np.ndarray):
    w1, w2 = natural_frequencies(p, sigma)
    r1, r2 = modal_ratios(p, sigma)
    x, y = steady_state(p, sigma)
    return w1, w2, r1, r2, x, y


def baseline(p: Parameters, sigma: np.ndarray):
    m = mass_matrix(p)
    out = np.empty((sigma.size, 6))
    f = np.array([p.force, 0.0])
    for i, s in enumerate(sigma):
        k = stiffness_matrix(p, s)
        lam, vec = scipy.linalg.eigh(k, m)
        w = p.order * s
        xy = np.linalg.solve(k - w * w * m, f)
        out[i] = (
            np.sqrt(lam[0]),
            np.sqrt(lam[1]),
            vec[0, 0] / vec[1, 0],
            vec[0, 1] / vec[1, 1],
            xy[0],
            xy[1],
        )
    return out


def best_of(fn, repeat: int) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=1_000_000)
    ap.add_argument("--loop-points", type=int, default=10_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", type=Path, default=None, help="write ours_s, baseline_s, ratio")
    args = ap.parse_args()

    p = Parameters()  # the paper's reference set, ñ = 3.007
    # A grid that avoids the exact resonance so both methods give finite X, Y everywhere.
    sigma = np.linspace(1e-3, 1.0, args.points) + 1.234e-7
    sub = sigma[:: max(1, args.points // args.loop_points)][: args.loop_points]

    # The two methods agree on the subsample (checked before timing).
    got = np.stack(ours(p, sub), axis=1)
    ref = baseline(p, sub)
    err = np.max(np.abs(got - ref) / np.maximum(np.abs(ref), 1e-300))

    t_ours = best_of(lambda: ours(p, sigma), args.repeat)
    t_loop = best_of(lambda: baseline(p, sub), 1)
    t_base = t_loop * args.points / sub.size
    ratio = t_base / t_ours
    print(
        f"points: {args.points}  (baseline loop timed on {sub.size} points, scaled x{args.points / sub.size:g})"
    )
    print(f"max relative difference ours vs baseline on the subsample: {err:.2e}")
    print(f"ours (vectorised):             {t_ours:.4f} s")
    print(
        f"baseline (loop, eigh + solve): {t_base:.2f} s  (measured {t_loop:.3f} s for {sub.size})"
    )
    print(f"ratio baseline/ours: {ratio:.0f}x")
    if args.json is not None:
        args.json.write_text(
            json.dumps(
                {
                    "ours_s": t_ours,
                    "baseline_s": t_base,
                    "ratio": ratio,
                    "points": args.points,
                    "loop_points": int(sub.size),
                    "max_rel_diff": float(err),
                },
                indent=2,
            )
        )


if __name__ == "__main__":
    main()
