"""Benchmark: the flexible blade (4 blade modes + 1 absorber) against solve_ivp and the full FE model.

The structure is :func:`tunedimpact.structures.flexible_blade` at the paper's reference design
(the one ``examples/flexible_blade_nasa.py --force-sweep`` uses): μ = 0.024, α = 0.84,
δ = 0.67, ñ = 3.007, e = 0.8, f = 0.005, n = 3, modal damping ζ = 0.002 on every mode,
24 Hermite elements, at σ = 0.33, started from rest.

1. Impacts per second of our engine against the solve_ivp reference of the tests
   (``tests/_multistop_reference.py``: DOP853, rtol = atol = 1e-12, one terminal event per
   stop plus the apex safeguard, restarted after each impact with the same impact law) on
   the same :class:`~tunedimpact.LinearSystem` (``structure.at(sigma)``), in the same run;
   the impact sequences are compared one by one until they separate (|Δt| > 1e-6 or another
   stop).
2. Simulated time per second of wall time of the modal model (4 modes + absorber, N = 5)
   against the full finite-element model (``n_modes=None``: 48 nodal values + absorber,
   N = 49) over the same windows from rest: τ ∈ [0, 20] (before the first impact, at
   τ ≈ 21.29: linear flight only) and τ ∈ [0, 30] (through the first impacts). The full
   model keeps the stiff high modes, which the first impact excites: its absorber chatters
   (rebound speeds overtaken at once, impact intervals shrinking geometrically, ~10⁵
   impacts within 0.02 time units) and the run ends at τ ≈ 21.31 at an exact tangency at
   the stop (engine status 3); the full model's rate counts the time it reached.

Best of ``--repeat`` timed runs for every side (the slower ones measure the machine's noise).

Usage::

    python benchmarks/flexible_blade.py [--impacts 200000] [--baseline-impacts 100]
                                         [--window 20 30] [--repeat 3] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from tunedimpact.engine.simulate import HybridModel, simulate
from tunedimpact.structures import BeamAbsorber, flexible_blade

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from _multistop_reference import ReferenceProblem, reference_simulate  # noqa: E402

SIGMA = 0.33
ZETA = 0.002
FORCE = 0.005
MODES = 4
SEPARATION = 1e-6
ABSORBER = BeamAbsorber(mass_ratio=0.024, station=0.84, tuning=3.007, restitution=0.8)


def blade(n_modes: int | None):
    """The paper's reference design with ``n_modes`` blade modes (None: the full FE model)."""
    return flexible_blade(n_modes, delta=0.67, absorber=ABSORBER, damping=ZETA, force=FORCE)


def timed(fn, repeat: int):
    best, out = np.inf, None
    for _ in range(repeat):
        tic = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - tic)
    return best, out


def tip(structure, sim, t_end: float) -> float:
    """Peak |tip deflection|/(Lψ₀) over the second half of a run from rest."""
    z = sim.trajectory(np.linspace(t_end / 2, t_end, 4000))[:, :structure.ndof]
    if structure.attrs["n_modes"]:
        return float(np.max(np.abs(z[:, :structure.attrs["n_modes"]].sum(axis=1))))
    # full model: the coordinates are nodal (ŵ, ŵ'), the tip node's deflection comes last
    # before its slope and the absorber
    return float(np.max(np.abs(z[:, structure.ndof - 3])))


def ff_message(model, window: float) -> str:
    """The engine's message for the full model's run over ``window`` (why it ended early)."""
    s, mdl, z0 = model
    return simulate(mdl, None, z0, t_end=window, max_impacts=10**8).message.split(".")[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--impacts", type=int, default=200_000, help="impacts for ours (4 modes)")
    ap.add_argument("--baseline-impacts", type=int, default=100, help="impacts for solve_ivp")
    ap.add_argument("--window", type=float, nargs="+", default=[20.0, 30.0],
                    help="simulated times from rest for the modal vs full-model comparison")
    ap.add_argument("--repeat", type=int, default=3, help="timed runs; the shortest counts")
    ap.add_argument("--json", default=None, help="write the results as JSON")
    args = ap.parse_args()
    results: dict = {"sigma": SIGMA, "modes": MODES, "damping": ZETA, "force": FORCE}

    modal = blade(MODES)
    system = modal.at(SIGMA)
    model = HybridModel.build(system)
    s0 = np.zeros(2 * system.ndof)
    simulate(model, None, s0, max_impacts=100)  # compile / load the cached kernels
    t_ours, ours = timed(lambda: simulate(model, None, s0, max_impacts=args.impacts),
                         args.repeat)
    prob = ReferenceProblem.from_system(system)
    t_base, base = timed(lambda: reference_simulate(prob, 0.0, s0, args.baseline_impacts,
                                                    stop_unsupported=True), args.repeat)
    m = min(base.n_impacts, ours.n_impacts)
    dt = np.abs(base.time[:m] - ours.impact_time[:m])
    bad = np.flatnonzero((dt > SEPARATION) | (base.constraint[:m] != ours.impact_constraint[:m])
                         | (base.side[:m] != ours.impact_stop[:m]))
    upto = int(bad[0]) if bad.size else m
    r = results["engine_vs_solve_ivp"] = {
        "dof": system.ndof,
        "ours_impacts": int(ours.n_impacts),
        "ours_seconds": t_ours,
        "ours_impacts_per_s": ours.n_impacts / t_ours,
        "ours_steps_per_impact": ours.steps / max(ours.n_impacts, 1),
        "baseline_impacts": base.n_impacts,
        "baseline_seconds": t_base,
        "baseline_impacts_per_s": base.n_impacts / t_base,
        "baseline_stopped": base.stopped,
        "ratio": (ours.n_impacts / t_ours) / (base.n_impacts / t_base),
        "agree_impacts": upto,
        "max_time_diff": float(dt[:upto].max()) if upto else float("nan"),
    }
    print(f"{MODES} blade modes + 1 absorber (N = {system.ndof}), σ = {SIGMA}: ours "
          f"{r['ours_impacts_per_s']:,.0f} impacts/s ({r['ours_steps_per_impact']:.1f} search "
          f"steps/impact), solve_ivp {r['baseline_impacts_per_s']:,.1f} impacts/s, ratio "
          f"{r['ratio']:,.0f}x; the impact sequences agree over the first {r['agree_impacts']} "
          f"of {m} impacts (max |Δt| {r['max_time_diff']:.1e})")

    models = {}
    for name, s in (("modal", modal), ("full", blade(None))):
        sys_ = s.at(SIGMA)
        mdl = HybridModel.build(sys_)
        z0 = np.zeros(2 * sys_.ndof)
        simulate(mdl, None, z0, t_end=1.0)  # compile / load the cached kernels
        models[name] = (s, mdl, z0)
    results["modal_vs_full"] = []
    for window in args.window:
        rows = {}
        for name, (s, mdl, z0) in models.items():
            def run(mdl=mdl, z0=z0, window=window, loops=1):
                for _ in range(loops):
                    sim = simulate(mdl, None, z0, t_end=window, max_impacts=10**8)
                return sim

            # A run that takes milliseconds is repeated inside one timing, so that the
            # clock's resolution and the call overhead do not count.
            tic = time.perf_counter()
            run()
            loops = max(1, int(0.05 / max(time.perf_counter() - tic, 1e-9)))
            sec, sim = timed(lambda run=run, loops=loops: run(loops=loops), args.repeat)
            sec /= loops
            # A run that ends early (the full model's tangency at the stop, see the module
            # notes) counts the simulated time it reached.
            reached = float(sim.t_final)
            rows[name] = {"dof": s.ndof,
                          "seconds": sec, "t_reached": reached, "status": int(sim.status),
                          "time_per_s": reached / sec, "impacts": int(sim.n_impacts),
                          "steps": int(sim.steps), "peak_tip": tip(s, sim, reached)}
        fm, ff = rows["modal"], rows["full"]
        ratio = fm["time_per_s"] / ff["time_per_s"]
        results["modal_vs_full"].append({"window": window, "modal": fm, "full": ff,
                                         "ratio": ratio})
        print(f"simulated time per second of wall time, τ ∈ [0, {window:g}] from rest: modal "
              f"(N = {fm['dof']}) {fm['time_per_s']:,.0f}, full FE model (N = {ff['dof']}) "
              f"{ff['time_per_s']:,.1f}, ratio {ratio:,.0f}x; impacts {fm['impacts']} vs "
              f"{ff['impacts']}, peak |tip|/(Lψ₀) over the second half {fm['peak_tip']:.4f} vs "
              f"{ff['peak_tip']:.4f}"
              + ("" if ff["t_reached"] >= window else
                 f"; the full model's run ended at τ = {ff['t_reached']:.3f} (engine status "
                 f"{ff['status']}: {ff_message(models['full'], window)})"))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=2)


if __name__ == "__main__":
    main()
