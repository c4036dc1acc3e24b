"""A chattering absorber: impacts accumulate at a stop, the absorber sticks, and is released
where the constraint force changes sign (paper Appendix).

    python examples/chattering_simulation.py [--out DIR]

Writes the time history, the absorber phase plane and the constraint-force check as PNG, and
the run (impact log + dense trajectory) as netCDF.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import tunedimpact as ti


def main(argv: list[str] | None = None) -> dict[str, float]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("."))
    ap.add_argument("--t-end", type=float, default=300.0)
    args = ap.parse_args(argv)

    # A large force with soft impacts (e = 0.5) and 1 % modal damping drives the absorber
    # into the stops hard enough to chatter there every cycle.
    p = ti.Parameters(restitution=0.5, force=0.2, damping=0.01)
    sigma = 0.3
    run = ti.simulate(p, sigma, [0.0, 0.5, 0.0, 0.0], t_end=args.t_end, dense_dt=0.02)
    print(run.message)
    iv = run.sticking_intervals
    print(f"{run.n_impacts} impacts, {len(iv)} sticking intervals, "
          f"stuck {np.sum(iv[:, 1] - iv[:, 0]) / args.t_end:.1%} of the time")

    # At every release the constraint force of the held motion is zero (to round-off).
    model = run.model
    worst = 0.0
    for _start, end, side in iv[:-1]:
        held = model.held_upper if side == 1 else model.held_lower
        s_end = run.trajectory([end])[0]
        worst = max(worst, abs(float(held.constraint_force(end, s_end[[0, 2]], end))))
    print(f"largest |F_c| at a release: {worst:.2e}")

    args.out.mkdir(parents=True, exist_ok=True)
    ds = run.to_dataset()
    ds.to_netcdf(args.out / "chattering.nc")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.arange(0.0, args.t_end, 0.02)
    s = run.trajectory(t)
    fig, (a1, a3, a2) = plt.subplots(1, 3, figsize=(13, 3.6), layout="constrained")
    a1.plot(t, s[:, 1], lw=0.6, label="y (absorber)")
    a1.plot(t, s[:, 0] / np.abs(s[:, 0]).max(), lw=0.6, label="x / max|x| (blade)")
    for start, end, _side in iv:
        a1.axvspan(start, end, color="0.85", lw=0)
    a1.set_xlabel("τ")
    a1.set_ylabel("y, x (scaled)")
    a1.set_title("time history (grey: absorber stuck at a stop)", fontsize=9)
    a1.legend(fontsize=7)
    if len(iv):
        # Zoom on the first chatter sequence: impacts of shrinking speed, then sticking.
        start, end, side = iv[0]
        before = run.impact_time[(run.impact_time < start) & (run.impact_time > start - 3.0)]
        tz = np.linspace(min(before.min(), start - 0.5) if before.size else start - 1.0,
                         end + 0.5, 4000)
        a3.plot(tz, run.trajectory(tz)[:, 1], lw=0.8)
        a3.axvspan(start, end, color="0.85", lw=0)
        a3.set_xlabel("τ")
        a3.set_ylabel("y")
        a3.set_title("chatter → sticking → release (zoom)", fontsize=9)
    a2.plot(s[:, 1], s[:, 3], lw=0.5)
    a2.set_xlabel("y")
    a2.set_ylabel("ẏ")
    a2.set_title("absorber phase plane", fontsize=9)
    fig.savefig(args.out / "chattering.png", dpi=120)
    print(f"wrote {args.out / 'chattering.png'} and {args.out / 'chattering.nc'}")
    return {"impacts": run.n_impacts, "sticking_intervals": len(iv), "max_fc_release": worst}


if __name__ == "__main__":
    main()
