"""Benchmark: a travelling-wave orbit of a tuned bladed disk, symmetry-reduced vs full period.

The disk: N = 24 paper sectors (μ = 0.024, α = 0.84, δ = 0.67, ñ = 3.007, n = 3, e = 0.8,
f = 0.005, undamped), κ = 0.05; engine order 3 excites nodal diameter 3, g = gcd(21, 24) = 3,
so one shift interval is T/8 and holds 6 of the 48 impacts of a period. One continuation
step: the orbit at σ₀ seeds the orbit at σ₁ = σ₀ + Δσ, solved

* symmetry-reduced: ``travelling_wave_orbit`` (Newton on one shift interval, 6 impacts,
  576 unknowns), then the Floquet multipliers of the full disk from the one-step map;
* full period: ``periodic_orbit`` on the whole disk over T (48 impacts, 4608 unknowns), seeded
  with the same orbit's full-period reconstruction (times rescaled σ₀/σ₁ like the reduced
  seed), with its own monodromy.

Both solve to the same tolerance (1e-12) with the same linear solver (least squares); the
script prints both times, their ratio and how far the two solutions are apart.

    python benchmarks/disk_orbits.py [--blades 24] [--step 0.0005]

Both solves run on one BLAS thread (OPENBLAS_NUM_THREADS=1 unless set): the comparison is
serial against serial, and threaded BLAS on a busy machine slows the small reduced solve
most (measured on the loaded 2-core machine: 204× threaded, 1243× on one thread).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from tunedimpact import (  # noqa: E402
    Parameters,
    bladed_disk,
    periodic_orbit,
    travelling_wave_orbit,
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--blades", type=int, default=24)
    ap.add_argument("--coupling", type=float, default=0.05)
    ap.add_argument("--sigma", type=float, default=0.34)
    ap.add_argument("--step", type=float, default=5e-4)
    args = ap.parse_args()
    disk = bladed_disk(Parameters(), args.blades, args.coupling)
    s0, s1 = args.sigma, args.sigma + args.step
    seed = travelling_wave_orbit(disk, s0)  # also compiles the kernels
    full_seed = seed.full_orbit()
    scale = s0 / s1
    full_guess = {"times": full_seed.times * scale, "states": full_seed.states,
                  "stops": full_seed.stops, "periods": 1, "constraints": full_seed.constraints}

    t = time.perf_counter()
    red = travelling_wave_orbit(disk, s1, seed)
    t_red = time.perf_counter() - t
    t = time.perf_counter()
    full = periodic_orbit(disk, s1, full_guess)
    t_full = time.perf_counter() - t

    rec = red.full_orbit()
    d_state = float(np.max(np.abs(rec.states - full.states)))
    d_time = float(np.max(np.abs(rec.times - full.times)))
    mu_r = np.sort(np.abs(red.multipliers))[::-1]
    mu_f = np.sort(np.abs(full.multipliers))[::-1]
    print(f"N = {args.blades}, κ = {args.coupling}, σ {s0} → {s1}: "
          f"{len(red.times)} impacts per interval, {len(full.times)} per period")
    print(f"symmetry-reduced: {t_red:.3f} s ({red.iterations} Newton steps, residual "
          f"{red.residual:.1e}), |μ|max = {red.max_multiplier:.6f}, {red.stability}")
    print(f"full period:      {t_full:.3f} s (residual {full.residual:.1e}), "
          f"|μ|max = {abs(full.multipliers[0]):.6f}")
    print(f"ratio full/reduced: {t_full / t_red:.1f}x")
    print(f"agreement: times {d_time:.1e}, states {d_state:.1e}, "
          f"sorted |μ| {float(np.max(np.abs(mu_r - mu_f))):.1e}")


if __name__ == "__main__":
    main()
