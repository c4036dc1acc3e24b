"""One absorber of mass μ against two of μ/2 on the paper's blade: simulated peak response.

The paper's parameters (δ = 0.67, α = 0.84, n = 3, e = 0.8, μ = 0.024 in all, the paper's
impact law, 0.1 % modal damping on every mode: the paper's "0.1 % or less"). Cases: one
absorber of μ at ñ = 3.007; two of μ/2 at the same ñ; two of μ/2 tuned apart (ñ₁ < n < ñ₂).
For each case and force f, :func:`tunedimpact.analysis.sweeps.peak_response` with
``method="simulation"`` sweeps σ up and down over σ_locked ± 5 % = [0.3252, 0.3595] on a
:func:`~tunedimpact.analysis.sweeps.peak_grid` (uniform points plus clusters at the locked
blade's resonance and any coupled resonance in the range), 800 transient + 200 recorded
forcing periods per speed (impact cap ``--cap`` = 400 per period per absorber; ``--stick`` sets the
sticking threshold, default the engine's 1e-6), and reads the
peak |x| (units of ψ₀). The convergence check repeats every case on the grid with twice the
points (uniform and clusters).

Also: the identical pair started from unequal absorber states (one long run at fixed σ).

Results are in docs/theory.md ("Several absorbers on one blade: peak response").

Usage::

    python benchmarks/multi_absorber_peak.py [--forces 0.001 0.002 0.005 0.01 0.02]
                                             [--cases NAME ...] [--cap 400] [--stick 1e-6]
                                             [--no-refine] [--unequal] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from tunedimpact.analysis.sweeps import peak_grid, peak_response
from tunedimpact.engine.simulate import simulate
from tunedimpact.structures import Absorber, multi_absorber_blade

MU = 0.024
ZETA = 1e-3
SIGMA_RANGE = (0.3252, 0.3595)
CASES = {
    "one, ñ = 3.007": [(MU, 3.007)],
    "two, ñ = 3.007, 3.007": [(MU / 2, 3.007), (MU / 2, 3.007)],
    "two, ñ = 2.98, 3.03": [(MU / 2, 2.98), (MU / 2, 3.03)],
    "two, ñ = 2.95, 3.06": [(MU / 2, 2.95), (MU / 2, 3.06)],
    "two, ñ = 2.90, 3.10": [(MU / 2, 2.90), (MU / 2, 3.10)],
}


def blade(absorbers, law="paper"):
    """The paper's blade with the given (μ_i, ñ_i) absorbers (α = 0.84, e = 0.8)."""
    return multi_absorber_blade([Absorber(m, n, alpha=0.84, restitution=0.8)
                                 for m, n in absorbers],
                                delta=0.67, order=3, damping=ZETA, impact_law=law)


def peaks(st, forces, points, cluster, cap=400, stick=None):
    sig = peak_grid(st, *SIGMA_RANGE, points, cluster_points=cluster)
    # The impact log has one row per constraint, so a simultaneous impact of a pair counts
    # twice: the cap (a guard against runaway chatter) is given per period per absorber.
    ds = peak_response(st, forces, sig, "simulation", transient_periods=800,
                       record_periods=200, impacts_per_period=cap * len(st.stops),
                       stick_velocity=stick)
    return sig, ds


def unequal_start(sigma=0.3423, force=0.01, periods=3000, block=250):
    """The identical pair from y₁ = 0.5, y₂ = −0.5 against a symmetric start (rest)."""
    st = blade(CASES["two, ñ = 3.007, 3.007"]).with_force(force)
    system = st.at(sigma)
    period = 2 * math.pi / (3 * sigma)
    out = {}
    for name, s0 in (("symmetric", np.zeros(6)), ("unequal", [0, 0.5, -0.5, 0, 0, 0])):
        r = simulate(system, None, s0, t_end=periods * period, max_impacts=10**8)
        ts = np.linspace(0.0, r.t_final, periods * 64 + 1)
        z = r.trajectory(ts)
        nb = periods // block
        rows = []
        for b in range(nb):
            sl = slice(b * block * 64, (b + 1) * block * 64 + 1)
            rows.append((float(np.abs(z[sl, 0]).max()), float(np.abs(z[sl, 1] - z[sl, 2]).max())))
        out[name] = rows
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--forces", type=float, nargs="+", default=[0.001, 0.002, 0.005, 0.01,
                                                                0.02])
    ap.add_argument("--no-refine", action="store_true", help="skip the doubled grid")
    ap.add_argument("--cases", nargs="+", default=list(CASES), help="case names")
    ap.add_argument("--unequal", action="store_true", help="also the unequal-start runs")
    ap.add_argument("--cap", type=int, default=400,
                    help="impact cap per forcing period per absorber (default 400)")
    ap.add_argument("--stick", type=float, default=None,
                    help="chatter-to-sticking threshold (default the engine's, 1e-6)")
    ap.add_argument("--json", help="write the numbers here")
    args = ap.parse_args(argv)
    res = {}
    for name in args.cases:
        st = blade(CASES[name])
        t = time.perf_counter()
        sig, ds = peaks(st, args.forces, 41, 65, args.cap, args.stick)
        row = {"sigma_points": int(sig.size),
               "x_max": ds.x_max_simulated.values.tolist(),
               "sigma_peak": ds.sigma_simulated.values.tolist(),
               "status": ds.reading_status.values.tolist(),
               "dwell_change": ds.peak_change.values.tolist(),
               "grid_change": ds.grid_change.values.tolist(),
               "x_locked": ds.x_max_locked.values.tolist(),
               "seconds": time.perf_counter() - t}
        if not args.no_refine:
            t = time.perf_counter()
            sig2, ds2 = peaks(st, args.forces, 81, 129, args.cap, args.stick)
            row.update(sigma_points_refined=int(sig2.size),
                       x_max_refined=ds2.x_max_simulated.values.tolist(),
                       status_refined=ds2.reading_status.values.tolist(),
                       seconds_refined=time.perf_counter() - t)
        res[name] = row
        print(name, json.dumps(row), flush=True)
    if args.unequal:
        res["unequal_start"] = unequal_start()
        print("unequal", json.dumps(res["unequal_start"]), flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"forces": args.forces, "results": res}, fh, indent=1)
    return res


if __name__ == "__main__":
    main()
