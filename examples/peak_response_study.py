"""Peak blade response versus force for three absorber masses (paper Fig. 11b), from the
orbit branches (fast) with a few simulated points (the model's actual motion) overlaid.

    python examples/peak_response_study.py [--out DIR] [--workers N]

With ``--workers 2`` the orbit sweeps run on an embedded dask.distributed cluster.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import tunedimpact as ti
from tunedimpact.studies.study import make_executor


def main(argv: list[str] | None = None) -> dict[str, float]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("."))
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--sim-forces", type=int, default=3, help="simulated force levels")
    args = ap.parse_args(argv)

    base = ti.Parameters(alpha=0.84, delta=0.67, tuning=3.007, order=3, restitution=0.8)
    cases = [base.replace(mass_ratio=mu) for mu in (0.024, 0.012, 0.006)]
    sigma = np.linspace(0.30, 0.40, 2000)
    forces = np.linspace(0.001, 0.02, 40)
    with make_executor(args.workers) as ex:
        orb = ti.peak_response(cases, forces, sigma, method="orbits", executor=ex)
    sim_f = np.linspace(0.005, 0.02, args.sim_forces)
    sim = ti.peak_response(cases[:1], sim_f, np.linspace(0.32, 0.37, 26), method="simulation",
                           transient_periods=200, record_periods=50)

    args.out.mkdir(parents=True, exist_ok=True)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.2), layout="constrained")
    for i, p in enumerate(cases):
        c = f"C{i}"
        ax.semilogy(forces, orb["x_max_periodic"].isel(case=i), color=c,
                    label=f"μ = {p.mass_ratio}: predicted periodic (paper's reading)")
        ax.semilogy(forces, orb["x_max_physical"].isel(case=i), color=c, ls="--",
                    label=f"μ = {p.mass_ratio}: stable and physical orbits")
    ax.semilogy(forces, orb["x_max_locked"].isel(case=0), "k:", label="absorber locked, ζ = 0.1 %")
    ax.semilogy(sim_f, sim["x_max_simulated"].isel(case=0), "o", color="C0", mfc="none",
                label="μ = 0.024: simulated (up and down sweeps)")
    ax.set_xlabel("force amplitude f")
    ax.set_ylabel("peak blade response x_max")
    ax.legend(fontsize=7)
    fig.savefig(args.out / "peak_response.png", dpi=120)
    orb.to_netcdf(args.out / "peak_response_orbits.nc")
    for i, p in enumerate(cases):
        print(f"μ = {p.mass_ratio}: x_max at f = 0.01 — paper's reading "
              f"{float(orb['x_max_periodic'].isel(case=i).interp(force=0.01)):.3f}, "
              f"stable-physical {float(orb['x_max_physical'].isel(case=i).interp(force=0.01)):.3f}")
    print("simulated (μ = 0.024):", np.round(sim["x_max_simulated"].isel(case=0).values, 3))
    print(f"wrote {args.out / 'peak_response.png'}")
    return {"x_max_sim_first": float(sim["x_max_simulated"].isel(case=0).values[0])}


if __name__ == "__main__":
    main()
