"""Benchmark: mistuning Monte Carlo of a bladed disk, ours against the loops a user would write.

1. Linear Monte Carlo: 1,000 mistuned 24-blade disks (2 % normal blade-stiffness mistuning,
   seeds 0–999; the paper's sector, κ = 0.05, ζ₁ = ζ₂ = 1 %) × 1,000 speeds, serial: the
   amplification factor of every disk with the absorbers locked (modal damping recomputed at
   every speed: exact, one eigen-solve per disk) and free (modal damping held at the tuned
   disk's peak speed: one pole–residue formula per disk). The time includes building the
   1,000 disks. Baseline: a plain loop of ``numpy.linalg.solve`` per disk per speed on the
   same matrices (for the locked disk with its modal damping rebuilt from an eigen-solve at
   each speed, as the definition says), timed on a subset and scaled; its answers are
   compared with ours.
2. Impacting Monte Carlo: 100 mistuned 12-blade disks (2 % stiffness, f = 0.005, σ = 0.36,
   where the absorbers rattle) simulated from rest for 1,000 forcing periods each (800
   transient + 200 recorded), as a ``disk_mistuning`` study on an embedded 2-worker Dask
   cluster. Baseline: SciPy ``solve_ivp`` (DOP853 with one terminal event per stop, the
   reference of ``tests/_multistop_reference.py``) on the same disks, timed over a few
   forcing periods of up to four disks in the impacting regime (from the state our simulator
   reaches after 200 periods) and scaled to 100 disks × 1,000 periods on 2 cores.

Usage::

    OPENBLAS_NUM_THREADS=1 python benchmarks/disk.py [--disks 1000] [--speeds 1000]
        [--baseline-disks 10] [--impacting-disks 100] [--periods 1000] [--workers 2]
        [--skip-impacting] [--json out.json]

Set OPENBLAS_NUM_THREADS=1 (done here before NumPy loads): threaded BLAS makes the many
small eigen-solves far slower on a busy machine.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import shutil  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from tunedimpact import Parameters  # noqa: E402
from tunedimpact.analysis import cyclic as cy  # noqa: E402
from tunedimpact.analysis import mistuning as mt  # noqa: E402
from tunedimpact.structures.bladed_disk import Mistuning, bladed_disk  # noqa: E402
from tunedimpact.structures.parameters import mass_normalised_modes  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from _multistop_reference import ReferenceProblem, reference_simulate  # noqa: E402

P = Parameters(damping=(0.01, 0.01))
COUPLING = 0.05
LEVEL = 0.02


def _disks(n_blades: int, count: int, seed0: int = 0, p: Parameters = P):
    return [bladed_disk(p, n_blades, COUPLING,
                        Mistuning.random(n_blades, stiffness=LEVEL, seed=seed0 + i))
            for i in range(count)]


def linear_ours(n_disks: int, sig: np.ndarray, locked: bool):
    """Build the disks and compute every amplification factor (our path)."""
    tic = time.perf_counter()
    disks = _disks(24, n_disks)
    tuned = bladed_disk(P, 24, COUPLING)
    damping = "every_speed" if locked else "tuned_peak"
    d_sig = mt.damping_speed(tuned, sig, locked=locked, damping=damping)
    ds = cy.amplification(disks, tuned, sig, locked=locked, damping_sigma=d_sig)
    return time.perf_counter() - tic, ds, d_sig


def linear_baseline(disks, sig: np.ndarray, locked: bool, d_sig):
    """numpy.linalg.solve per disk per speed; returns max_{j,σ}|x_j| per disk."""
    out = []
    for d in disks:
        idx = np.array(d.free if locked else range(d.ndof))
        ix = np.ix_(idx, idx)
        m, k0, k1 = d.mass[ix], d.stiffness0[ix], d.stiffness1[ix]
        f = d.forcing.amplitude * d.forcing.complex_shape[idx]
        ratios = np.full(idx.size, d.modal_damping[0]) if locked else np.array(d.modal_damping)
        c_fixed = None
        if d_sig is not None:
            w, phi = mass_normalised_modes(m, k0 + d_sig**2 * k1)
            c_fixed = (m @ phi) * (2.0 * ratios * w) @ (m @ phi).T
        rows = slice(None) if locked else slice(0, None, 2)
        best = 0.0
        for s in sig:
            om = d.order * s
            k = k0 + s * s * k1
            if c_fixed is None:
                w, phi = mass_normalised_modes(m, k)
                c = (m @ phi) * (2.0 * ratios * w) @ (m @ phi).T
            else:
                c = c_fixed
            z = np.linalg.solve(k - om * om * m + 1j * om * c, f)
            best = max(best, float(np.max(np.abs(z[rows]))))
        out.append(best)
    return np.array(out)


def impacting_ours(n_disks: int, periods: int, sigma: float, workers: int, store: Path):
    from tunedimpact.studies.study import make_executor, parse_spec, run_study

    spec = parse_spec({
        "analysis": "disk_mistuning",
        "structure": {"builder": "bladed_disk", "n_blades": 12, "coupling": COUPLING,
                      "zeta1": 0.01, "zeta2": 0.01, "force": 0.005,
                      "mistuning_distribution": "normal", "mistuning_stiffness": LEVEL},
        "grid": {"sample": {"start": 0, "stop": n_disks - 1, "num": n_disks}},
        "sweep": {"sigma": [sigma]},
        "options": {"models": "impacting", "impact_sigma": sigma,
                    "transient_periods": periods - periods // 5,
                    "record_periods": periods // 5},
        "execution": {"block": max(1, math.ceil(n_disks / (4 * workers)))},
    })
    tic = time.perf_counter()
    with make_executor(workers) as ex:
        ds = run_study(spec, store, executor=ex)
    return time.perf_counter() - tic, ds


def impacting_baseline(n_disks: int, periods: int, sigma: float, settle: int = 200):
    """solve_ivp seconds per forcing period per disk in the impacting regime: each disk is
    first taken to period ``settle`` by our simulator, then ``periods`` periods are timed."""
    from tunedimpact.engine.simulate import simulate

    per = []
    impacts = 0
    for d in _disks(12, n_disks, seed0=0, p=P.replace(force=0.005)):
        system = d.at(sigma)
        period = 2.0 * math.pi / (d.order * sigma)
        start = simulate(system, None, np.zeros(2 * d.ndof), t_end=settle * period,
                         max_impacts=10**7)
        prob = ReferenceProblem.from_system(system)
        tic = time.perf_counter()
        try:
            run = reference_simulate(prob, start.t_final, start.final_state, 10**6,
                                     t_end=start.t_final + periods * period, rtol=1e-10,
                                     atol=1e-12, stop_unsupported=True)
        except RuntimeError as exc:  # the reference gives up on this disk (a lost graze)
            print(f"  solve_ivp baseline: one disk skipped ({exc})")
            continue
        el = time.perf_counter() - tic
        per.append(el / max((run.t_final - start.t_final) / period, 1e-9))
        impacts += run.n_impacts
    if not per:
        raise RuntimeError("the solve_ivp baseline failed on every disk")
    return float(np.median(per)), impacts


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--disks", type=int, default=1000)
    ap.add_argument("--speeds", type=int, default=1000)
    ap.add_argument("--baseline-disks", type=int, default=10)
    ap.add_argument("--impacting-disks", type=int, default=100)
    ap.add_argument("--periods", type=int, default=1000)
    ap.add_argument("--baseline-periods", type=int, default=10)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--skip-impacting", action="store_true")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    results: dict = {}
    grids = {"locked": np.linspace(0.30, 0.42, args.speeds),
             "free": np.linspace(0.10, 0.45, args.speeds)}
    for name, sig in grids.items():
        locked = name == "locked"
        t_ours, ds, d_sig = linear_ours(args.disks, sig, locked)
        sub = _disks(24, args.baseline_disks)
        tic = time.perf_counter()
        peaks = linear_baseline(sub, sig, locked, d_sig)
        t_base = (time.perf_counter() - tic) * args.disks / args.baseline_disks
        a_base = peaks / ds.attrs["tuned_peak"]
        err = float(np.max(np.abs(a_base - ds["amplification"].values[:args.baseline_disks])))
        a = ds["amplification"].values
        row = {"disks": args.disks, "speeds": args.speeds, "seconds": t_ours,
               "baseline_seconds_estimated": t_base, "ratio": t_base / t_ours,
               "max_difference_vs_baseline": err,
               "damping_sigma": None if d_sig is None else d_sig,
               "p50": float(np.percentile(a, 50)), "p95": float(np.percentile(a, 95)),
               "p99": float(np.percentile(a, 99)), "max": float(a.max())}
        results[f"linear_{name}"] = row
        print(f"linear, absorbers {name}: {args.disks} disks × {args.speeds} speeds in "
              f"{t_ours:.2f} s (target < 30 s); numpy.linalg.solve loop ≈ {t_base:.0f} s "
              f"(from {args.baseline_disks} disks) → {t_base / t_ours:.0f}× ; amplification "
              f"50/95/99 % = {row['p50']:.4f}/{row['p95']:.4f}/{row['p99']:.4f}, max "
              f"{row['max']:.4f}; |ours − loop| ≤ {err:.1e}")
    if not args.skip_impacting:
        sigma = 0.36
        store = Path(tempfile.mkdtemp()) / "impacting.zarr"
        try:
            t_ours, ds = impacting_ours(args.impacting_disks, args.periods, sigma,
                                        args.workers, store)
        finally:
            shutil.rmtree(store.parent, ignore_errors=True)
        a = ds["amplification_impacting"].values
        print(f"impacting (ours): {args.impacting_disks} disks × {args.periods} periods on "
              f"{args.workers} workers in {t_ours:.1f} s")
        s_per, n_imp = impacting_baseline(4, args.baseline_periods, sigma)
        t_base = s_per * args.periods * args.impacting_disks / args.workers
        row = {"disks": args.impacting_disks, "periods": args.periods, "workers": args.workers,
               "seconds": t_ours, "baseline_seconds_estimated": t_base,
               "ratio": t_base / t_ours, "baseline_s_per_period": s_per,
               "settled": float(np.mean(ds["settled_impacting"].values)),
               "p50": float(np.percentile(a, 50)), "p95": float(np.percentile(a, 95)),
               "p99": float(np.percentile(a, 99)), "max": float(a.max())}
        results["impacting"] = row
        print(f"impacting: {args.impacting_disks} disks × {args.periods} periods on "
              f"{args.workers} workers in {t_ours:.1f} s (target < 300 s); solve_ivp ≈ "
              f"{t_base:.0f} s (from ≤ 4 disks × {args.baseline_periods} periods, {n_imp} "
              f"impacts) → {t_base / t_ours:.0f}× ; amplification 50/95/99 % = "
              f"{row['p50']:.3f}/{row['p95']:.3f}/{row['p99']:.3f}, max {row['max']:.3f}, "
              f"settled {100 * row['settled']:.0f} %")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
