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
2. Why the full finite-element model (``n_modes=None``: 48 nodal values + absorber, N = 49)
   cannot be simulated past its first impacts: the share 1/(1 + μcᵀM_b⁻¹c) of the
   absorber's inertia that the impact law sees (:func:`contact_report`), for refined
   meshes and for growing m. The absorber rides on one blade point (deflection + γ·slope);
   a fine mesh gives that point almost no inertia, so an impact reverses the point instead
   of the ball and the ball meets it again at once: an accumulating chatter (the 24-element
   model makes ~10⁵ impacts within 0.02 time units of its first one). Rayleigh damping of
   the high modes does not help (tried: C = βK₀ with β = 0.004 and 0.04, which overdamps
   them; the 24-element run still stops at τ ≈ 21.3–21.6, at 3·10⁵ impacts); the modal
   model keeps only modes that leave that point most of its inertia.
3. Simulated time per second of wall time, modal (4 modes + absorber, N = 5) against the
   full FE model, over the same simulated time from rest (``--window-time``, default 2000)
   with the same modal damping ζ on every mode of each: (a) below the impact threshold
   (f = 0.0005, no impacts), 24 elements; (b) impacting at f = 0.005 with the full model on
   4 and 6 elements (the meshes on which it runs through; on 8 it stops at τ ≈ 23.6 at a
   sticking/release degeneracy, engine status 3), each against the 4-mode reduction of the
   same mesh and against the 24-element 4-mode model; (c) the 24-element full model at
   f = 0.005, whose rate is that of the time it reached before stopping.

Best of ``--repeat`` timed runs for every side (the slower ones measure the machine's noise).

Usage::

    python benchmarks/flexible_blade.py [--impacts 200000] [--baseline-impacts 100]
                                         [--window-time 2000] [--repeat 3] [--json out.json]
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


def blade(n_modes: int | None, n_elements: int = 24, force: float = FORCE):
    """The paper's reference design with ``n_modes`` blade modes (None: the full FE model)."""
    return flexible_blade(n_modes, n_elements=n_elements, delta=0.67, absorber=ABSORBER,
                          damping=ZETA, force=force)


def contact_report() -> list[dict]:
    """1/(M⁻¹)_yy over μγ² for the full FE model on refined meshes and the modal models.

    By the Sherman–Morrison formula (M⁻¹)_yy = (1 + μ cᵀM_b⁻¹c)/(μγ²), c the blade point
    the absorber mass rides on (deflection + γ·slope at its station): the ratio is
    1/(1 + μ cᵀM_b⁻¹c), the share of the absorber's inertia that the impact law sees. A
    Hermite mesh resolves that point ever better, and its inertia (the slope's above all)
    vanishes like h³: the impact then reverses the light blade point instead of the ball,
    which comes back at once — an accumulating (Zeno) chatter.
    """
    rows = []
    g = ABSORBER.gamma(0.67, "in_plane")
    for n_modes, ne in [(None, n) for n in (2, 4, 8, 16, 24, 48)] + [
            (m, 48) for m in (1, 2, 4, 6, 8, 12, 24)]:
        s = blade(n_modes, n_elements=ne)
        yy = np.linalg.inv(s.mass)[-1, -1]
        rows.append({"model": (f"full FE, {ne} elements" if n_modes is None
                               else f"{n_modes} modes, {ne} elements"),
                     "n_modes": n_modes or 0, "n_elements": ne,
                     "ratio": float(1.0 / (yy * ABSORBER.mass_ratio * g * g))})
    return rows


def timed_run(s, window: float, repeat: int) -> dict:
    """Simulated time per second of a run from rest over τ ∈ [0, window] (best of repeat)."""
    sys_ = s.at(SIGMA)
    mdl = HybridModel.build(sys_)
    z0 = np.zeros(2 * sys_.ndof)
    simulate(mdl, None, z0, t_end=1.0)  # compile / load the cached kernels

    def run(loops=1):
        for _ in range(loops):
            sim = simulate(mdl, None, z0, t_end=window, max_impacts=2 * 10**6)
        return sim

    # A run of milliseconds is repeated inside one timing (clock resolution, call overhead).
    tic = time.perf_counter()
    run()
    loops = max(1, int(0.05 / max(time.perf_counter() - tic, 1e-9)))
    sec, sim = timed(lambda: run(loops), repeat)
    sec /= loops
    reached = float(sim.t_final)
    return {"dof": s.ndof, "seconds": sec, "t_reached": reached, "status": int(sim.status),
            "time_per_s": reached / sec, "impacts": int(sim.n_impacts), "steps": int(sim.steps),
            "peak_tip": tip(s, sim, reached)}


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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--impacts", type=int, default=200_000, help="impacts for ours (4 modes)")
    ap.add_argument("--baseline-impacts", type=int, default=100, help="impacts for solve_ivp")
    ap.add_argument("--window-time", type=float, default=2000.0,
                    help="simulated time from rest for the modal vs full-model comparison")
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

    results["contact"] = contact_report()
    print("why the full FE model chatters: the absorber's contact sees the inertia "
          "1/(M⁻¹)_yy of the blade point it is pivoted on (deflection + γ·slope), over the "
          "absorber's own μγ²:")
    for row in results["contact"]:
        print(f"  {row['model']:>22s}: {row['ratio']:.4f}")

    results["modal_vs_full"] = []
    # What is compared: the same simulated time from rest, τ ∈ [0, window], with the same
    # modal damping ζ on every mode of each model; (a) below the impact threshold (linear
    # flight only), (b) impacting at the reference force, the full model on the meshes it
    # can be simulated on, each against the 4-mode reduction of its own mesh and of the
    # 24-element mesh; (c) the 24-element full model, which stops at its first impacts.
    cases = [("free flight, f = 0.0005 (no impacts)", 24, 0.0005),
             ("impacting, f = 0.005", 4, FORCE), ("impacting, f = 0.005", 6, FORCE),
             ("impacting, f = 0.005", 24, FORCE)]
    for what, ne, force in cases:
        rows = {}
        for name, n_modes, mesh in (("modal", MODES, ne), ("modal24", MODES, 24),
                                    ("full", None, ne)):
            if name == "modal24" and ne == 24:
                continue
            s = blade(n_modes, n_elements=mesh, force=force)
            rows[name] = timed_run(s, args.window_time, args.repeat)
        fm, ff = rows["modal"], rows["full"]
        ratio = fm["time_per_s"] / ff["time_per_s"]
        entry = {"case": what, "n_elements": ne, "force": force, **rows, "ratio": ratio}
        if "modal24" in rows:
            entry["ratio_vs_modal24"] = rows["modal24"]["time_per_s"] / ff["time_per_s"]
        results["modal_vs_full"].append(entry)
        reached = ("" if ff["t_reached"] >= args.window_time else
                   f"; the full model's run ended at τ = {ff['t_reached']:.3f} after "
                   f"{ff['impacts']} impacts (engine status {ff['status']}): its rate is "
                   "that of the time it reached")
        print(f"{what}, {ne} elements, τ ∈ [0, {args.window_time:g}]: simulated time per "
              f"second, modal (N = {fm['dof']}) {fm['time_per_s']:,.0f}, full FE (N = "
              f"{ff['dof']}) {ff['time_per_s']:,.1f}: ratio {ratio:,.1f}x"
              + (f" ({entry['ratio_vs_modal24']:,.0f}x against the 24-element 4-mode model)"
                 if "modal24" in rows else "")
              + f"; impacts {fm['impacts']} vs {ff['impacts']}, peak |tip|/(Lψ₀) over the "
              f"second half {fm['peak_tip']:.4f} vs {ff['peak_tip']:.4f}" + reached)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=2)


if __name__ == "__main__":
    main()
