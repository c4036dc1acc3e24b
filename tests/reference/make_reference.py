"""Write the reference files that pin today's numbers before the structure refactor (issue 10).

The files in this folder were made from the commit recorded in each file (``commit``) with a
pristine checkout of that commit, so that the code under test could not influence them::

    git worktree add /work/refmain <commit>
    cd /work/refmain && PYTHONPATH=/work/refmain/src \\
        python /work/main/tests/reference/make_reference.py --out /work/main/tests/reference

The script refuses to run unless ``tunedimpact`` is imported from the tree it is told to
describe (``--expect-root``, default: the current directory), and records the commit, the
library versions and the exact inputs in every file. ``tests/test_reference.py`` recomputes
everything with the current code and compares (1e-12; 1e-10 for long impact sequences).

What is stored (raw quantities, each with its inputs; nothing derived from a stability or
damping convention without the flag that selects it):

``linear.npz``
    The paper's parameter set (ñ = 3.007, undamped) on σ ∈ [0, 0.6] (601 points): ω₁, ω₂,
    ω₁₁, ω₂₂, r₁, r₂, undamped X and Y (Eq. 11), f_cr (undamped), the absorber-locked
    response; the same set with modal damping ζ = (0.01, 0.02): damped complex X and Y at
    f = 1 (``damped_*``, from which f_cr with damping is 1/|Y|, the quantity another change
    redefines — stored raw so that the comparison stays meaningful) and
    ``critical_force(damped=True)`` as it is today (``fcr_damped_today``); the resonance
    speeds for several tunings and engine orders; the no-resonance band for n = 3.
``fig8.npz``
    The Fig. 8 response curve (e = 0.8, undamped; 400 σ in [0.30, 0.40], the figure's quick
    grid) and its bifurcations located on that grid.
``impacts.npz``
    The impact sequences (times, stops, positions, velocities before and after) of 1,000
    impacts from rest for the Fig. 8/9 parameters at σ = 0.34 and the Fig. 10 case
    (σ = 0.343, chaotic).
``fig11a.npz``
    Panel (a) of Fig. 11 (four restitutions) by the orbit method at reduced resolution
    (10 forces, 300 σ).

Run time is about a minute on one core.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

#: σ grid of the linear references (includes σ = 0, where the modal ratios are special).
LINEAR_SIGMA = np.linspace(0.0, 0.6, 601)
#: Tunings and orders at which the resonance speeds are stored.
RESONANCE_TUNINGS = (2.5, 2.8, 2.95, 2.96, 2.97, 2.99, 3.0, 3.007, 3.05, 3.2, 3.5, 4.0)
RESONANCE_ORDERS = (1.0, 1.5, 2.0, 3.0, 4.0)
#: Damping of the damped linear references (distinct ratios so that a swap is caught).
DAMPING = (0.01, 0.02)
FIG8_SIGMA = np.linspace(0.30, 0.40, 400)
IMPACT_CASES = (("fig8", 0.34), ("fig10", 0.343))
N_IMPACTS = 1000
FIG11_FORCES = np.linspace(0.0005, 0.02, 10)
FIG11_SIGMA = np.linspace(0.30, 0.40, 300)


def _provenance(root: Path) -> dict[str, str]:
    import numba
    import scipy

    import tunedimpact

    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True,
                              check=True).stdout.strip()

    return {
        "commit": git("rev-parse", "HEAD"),
        "dirty": str(bool(git("status", "--porcelain", "--untracked-files=no"))),
        "tunedimpact_file": str(Path(tunedimpact.__file__).resolve()),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "numba": numba.__version__,
        "python": sys.version.split()[0],
        "made": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


def linear_reference() -> dict[str, np.ndarray]:
    """Linear results of the paper's parameter set (see the module docstring)."""
    from tunedimpact.analysis import linear
    from tunedimpact.reproduce import PAPER

    sig = LINEAR_SIGMA
    out: dict[str, np.ndarray] = {"sigma": sig}
    w1, w2 = linear.natural_frequencies(PAPER, sig)
    w11, w22 = linear.locked_frequencies(PAPER, sig)
    r1, r2 = linear.modal_ratios(PAPER, sig)
    x, y = linear.steady_state(PAPER, sig)
    out |= {"omega1": w1, "omega2": w2, "omega11": w11, "omega22": w22, "r1": r1, "r2": r2,
            "X": x, "Y": y, "f_cr": linear.critical_force(PAPER, sig),
            "X_locked": linear.locked_response(PAPER, sig, zeta=0.001)}
    pd = PAPER.replace(damping=DAMPING)
    xd, yd = linear.complex_amplitudes(pd, sig, force=1.0)
    out |= {"damping": np.array(DAMPING), "damped_X": xd, "damped_Y": yd,
            "fcr_damped_today": linear.critical_force(pd, sig, damped=True),
            "damped_X_locked": linear.locked_response(pd, sig)}
    tun = np.array(RESONANCE_TUNINGS)
    ords = np.array(RESONANCE_ORDERS)
    res = np.full((tun.size, ords.size), np.nan)
    for i, t in enumerate(tun):
        for j, n in enumerate(ords):
            r = linear.resonance_speeds(PAPER.replace(tuning=float(t)), order=float(n))
            if r.size:
                res[i, j] = r[0]
    band = np.array(linear.no_resonance_band(PAPER.replace(tuning=3.0)), dtype=float)
    out |= {"resonance_tunings": tun, "resonance_orders": ords, "resonance_sigma": res,
            "no_resonance_band": band.reshape(-1, 2)}
    return out


def fig8_reference() -> dict[str, np.ndarray]:
    """Fig. 8 response curve and its located bifurcations."""
    from tunedimpact.analysis.orbits import (
        bifurcations_dataset,
        locate_bifurcations,
        response_curve,
    )
    from tunedimpact.figures.orbits import FIG8

    ds = response_curve(FIG8, FIG8_SIGMA)
    out = {"sigma": FIG8_SIGMA}
    for name in ("phase", "t0", "x0", "xdot0", "ydot0", "ydot_minus", "peak_x", "peak_y",
                 "loop_y", "exists", "sign_ok", "physical", "stable", "max_multiplier",
                 "multiplier_real", "multiplier_imag", "X_linear", "Y_linear", "f_cr",
                 "X_locked"):
        out[name] = ds[name].values
    ev = bifurcations_dataset(locate_bifurcations(FIG8, FIG8_SIGMA, curve=ds))
    out["event_kind"] = ev["kind"].values.astype("U32")
    out["event_sigma"] = ev["sigma"].values
    out["event_branch"] = ev["branch"].values
    return out


def impacts_reference() -> dict[str, np.ndarray]:
    """1,000 impacts from rest for the Fig. 8/9 and Fig. 10 cases."""
    from tunedimpact.engine.simulate import simulate
    from tunedimpact.figures.orbits import FIG8

    out: dict[str, np.ndarray] = {"n_impacts": np.array(N_IMPACTS)}
    for name, sg in IMPACT_CASES:
        run = simulate(FIG8, sg, np.zeros(4), max_impacts=N_IMPACTS)
        out[f"{name}_sigma"] = np.array(sg)
        out[f"{name}_time"] = run.impact_time
        out[f"{name}_stop"] = run.impact_stop.astype(np.int8)
        out[f"{name}_position"] = run.impact_position
        out[f"{name}_velocity_before"] = run.impact_velocity_before
        out[f"{name}_velocity_after"] = run.impact_velocity_after
    return out


def fig11_reference() -> dict[str, np.ndarray]:
    """Fig. 11 panel (a) by the orbit method on reduced grids."""
    from tunedimpact.analysis.sweeps import LOCKED_DAMPING, peak_response
    from tunedimpact.figures.studies import fig11_cases

    cases = [c for c in fig11_cases() if c[0] == "a"]
    ds = peak_response([c[2] for c in cases], FIG11_FORCES, FIG11_SIGMA, "orbits",
                       locked_damping=LOCKED_DAMPING)
    out = {"forces": FIG11_FORCES, "sigma": FIG11_SIGMA,
           "restitution": np.array([c[2].restitution for c in cases]),
           "locked_damping": np.array(LOCKED_DAMPING)}
    for name in ("x_max_periodic", "x_max_physical", "x_max_linear", "x_max_locked",
                 "sigma_periodic", "sigma_physical"):
        out[name] = ds[name].values
    return out


MAKERS = {"linear": linear_reference, "fig8": fig8_reference, "impacts": impacts_reference,
          "fig11a": fig11_reference}


def main(argv: list[str] | None = None) -> int:
    """Write the reference files; refuse if tunedimpact is not the tree described."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, type=Path, help="folder for the .npz files")
    ap.add_argument("--expect-root", type=Path, default=Path.cwd(),
                    help="git tree whose src/tunedimpact must be the one imported")
    ap.add_argument("--only", nargs="*", choices=sorted(MAKERS), help="a subset of files")
    args = ap.parse_args(argv)
    import tunedimpact

    root = args.expect_root.resolve()
    where = Path(tunedimpact.__file__).resolve()
    if root not in where.parents:
        print(f"error: tunedimpact imported from {where}, not from {root}; "
              f"set PYTHONPATH={root / 'src'}", file=sys.stderr)
        return 2
    prov = _provenance(root)
    args.out.mkdir(parents=True, exist_ok=True)
    for name in args.only or MAKERS:
        t = time.perf_counter()
        data = MAKERS[name]()
        data["provenance"] = np.array(json.dumps(prov))
        tmp = args.out / f".{name}.tmp.npz"
        np.savez_compressed(tmp, **data)
        os.replace(tmp, args.out / f"{name}.npz")
        print(f"{name}.npz: {time.perf_counter() - t:.1f} s "
              f"({(args.out / f'{name}.npz').stat().st_size / 1024:.0f} KiB)")
    print(json.dumps(prov, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
