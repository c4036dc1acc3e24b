"""The paper's conjecture on a flexible blade: peak response vs force for m = 1, 2, 4, 6 modes.

Section 6 of the paper conjectures that a blade model with several modes "may increase the
predicted effectiveness of the impacts ... since more energy can be transferred away from the
resonant mode". This script answers it at the paper's reference design (μ = 0.024, α = 0.84,
δ = 0.67, ñ = 3.007, e = 0.8, n = 3, tip force, the same modal damping ζ on every mode) with
the periodic-orbit machinery, checked by simulation:

1. For each model (the paper's rigid blade; the beam with m = 1, 2, 4, 6 modes) the peak tip
   deflection over σ ∈ [0.30, 0.40] versus force from the symmetric impacting orbits
   (:func:`tunedimpact.analysis.sweeps.peak_response`, ``method="orbits"``, on the structure
   in tip coordinates, :func:`~tunedimpact.structures.flexible_blade.tip_coordinates`): the
   paper's reading (the stable symmetric orbits, penetrating ones included,
   ``x_max_periodic``), the stable and physical one (``x_max_physical``: Floquet
   multipliers inside the unit circle, no stop reached in flight), and for the beam the
   largest symmetric orbit whatever its stability (``x_max_any``); also in physical units
   at the NASA-like blade's dimensions.
2. Checks by simulation at a few points: started on the orbit, the run stays on it (state
   after k periods against the orbit's); started from rest, the settled peak at the orbit's
   speed against the orbit's peak; and the general shooting
   (:func:`~tunedimpact.analysis.orbits.periodic_orbit`, any impact sequence, Floquet
   multipliers from the saltation matrices) seeded with one simulated cycle finds the same
   orbit with the same largest multiplier.
3. Where the energy goes, on the stable orbit at its peak speed: the exact split of the
   energy over the normal modes of the whole structure at σ (E = Σ_j ½(q̇_j² + ω_j²q_j²),
   z = Φq), the energy the impacts put into (or take out of) each mode per period, and how
   much of the damping's dissipation happens in the modes above the first two (the blade's
   modes 2 … m; the two lowest are the absorber–blade-mode-1 pair).

4. With ``--convergence``: the same at m = 1, 4, 6, 8, 12 on 48 elements — is the answer
   converged in m? — with the share of the absorber's inertia that the impact law sees.

Run ``python examples/flexible_blade_conjecture.py [--points 201] [--convergence]
[--json out.json]`` (about a minute on a quiet core, two more with ``--convergence``;
``--quick`` for a coarse check).
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np

from tunedimpact import Parameters, simulate
from tunedimpact.analysis.orbits import periodic_orbit
from tunedimpact.analysis.structural_orbits import symmetric_orbits
from tunedimpact.analysis.sweeps import peak_response
from tunedimpact.structures import BeamAbsorber, FlexibleBladeDesign, flexible_blade
from tunedimpact.structures.flexible_blade import tip_coordinates

ZETA = 0.002
FORCES = (0.0025, 0.005, 0.01, 0.02)
MODES = (1, 2, 4, 6)
ABSORBER = BeamAbsorber(mass_ratio=0.024, station=0.84, tuning=3.007, restitution=0.8)
#: The NASA-like blade (examples/flexible_blade_nasa.py) gives the physical scales.
NASA = dict(length="6 in", chord="1.7 in", youngs_modulus="200 GPa", density="7850 kg/m^3",
            hub_radius="4 in", omega0="282 rad/s", trough_radius="1.031 in",
            ball_radius="0.0625 in", rattle_angle="10 deg")


def blade(m: int, force: float = 0.005):
    """The paper's reference design on the beam with m modes (modal coordinates x1 … xm, y)."""
    return flexible_blade(m, delta=0.67, absorber=ABSORBER, damping=ZETA, force=force)


def scales() -> dict:
    """Physical scales of the NASA-like blade: tip [m], root stress [Pa] and force [N] per unit."""
    d = FlexibleBladeDesign(**NASA, n_modes=1)
    a = d.structure().attrs
    k_ref = a["design_modal_mass"] * d.length**2 * a["design_omega_ref"] ** 2
    return {"tip_m": d.length * d.rattle_angle,
            "stress_pa": d.youngs_modulus * d.thickness_m / 2 * d.rattle_angle / d.length,
            "force_n": k_ref * d.rattle_angle / d.length, "design": d}


def orbit_peaks(points: int) -> dict:
    """Peak tip deflection vs force from the symmetric orbits, every model (part 1)."""
    grid = np.linspace(0.30, 0.40, points)
    out = {}
    rigid = Parameters(impact_law="pivot", damping=ZETA)
    models = [("rigid", rigid)] + [(f"m={m}", tip_coordinates(blade(m))) for m in MODES]
    for name, model in models:
        ds = peak_response(model, list(FORCES), grid, "orbits", locked_damping=ZETA)
        out[name] = {k: ds[k].values.tolist() for k in (
            "x_max_periodic", "sigma_periodic", "x_max_physical", "sigma_physical",
            "x_max_locked", "sigma_locked")}
        if name != "rigid":
            # every symmetric orbit that arrives at its stops from inside, stable or not
            orb = symmetric_orbits(model, grid, forces=list(FORCES), stability=False)
            ok = (orb.exists.values & orb.sign_ok.values).astype(bool)
            out[name]["x_max_any"] = np.nanmax(np.where(
                ok, orb.peak.values[..., 0], np.nan), axis=(0, 2)).tolist()
    return out


def _orbit(structure, sigma: float, force: float):
    """The stable physical symmetric orbit at (σ, f) with the largest tip peak, or None."""
    ds = symmetric_orbits(structure, [sigma], forces=force).isel(sigma=0)
    ok = (ds.exists.values & ds.physical.values & ds.stable.values).astype(bool)
    if not ok.any():
        return None
    m = structure.attrs["n_modes"]
    best = None
    for b in np.flatnonzero(ok):
        z0 = ds.state0.values[b]
        run = _fly(structure, sigma, z0, float(ds.t0.values[b]), 1)
        tip = float(np.max(np.abs(run["z"][:, :m].sum(1))))
        if best is None or tip > best[0]:
            best = (tip, z0, float(ds.t0.values[b]), float(ds.max_multiplier.values[b]))
    return best


def _fly(structure, sigma: float, z0, t0: float, periods: int, samples: int = 4000) -> dict:
    """A run from (t0, z0) over whole forcing periods: states on a fine grid and the impacts."""
    period = 2 * math.pi / (structure.order * sigma)
    sim = simulate(structure.at(sigma), initial_state=np.asarray(z0), t0=t0,
                   t_end=t0 + periods * period, max_impacts=10**6)
    t = np.linspace(t0, t0 + periods * period, samples * periods + 1)
    st = sim.trajectory(t)
    n = structure.ndof
    return {"t": t, "z": st[:, :n], "v": st[:, n:], "sim": sim, "period": period}


def energy_split(structure, sigma: float, z0, t0: float, periods: int = 4) -> dict:
    """Where the energy is and where the impacts put it, on an orbit (part 3).

    With the mass-normalised modes Φ of (K(σ), M), q = ΦᵀMz, the energy is exactly
    Σ_j ½(q̇_j² + ω_j²q_j²) and the modal damping dissipates 2ζ_jω_j q̇_j² in mode j alone.
    Modes are counted in ascending frequency: 1, 2 the absorber–blade-mode-1 pair, ≥ 3 the
    blade's higher modes.
    """
    run = _fly(structure, sigma, z0, t0, periods + 1)
    # whole periods from a quarter period after an impact: no impact on the window's ends
    # (4000 samples per period put its ends on the grid)
    t = run["t"]
    a = t0 + run["period"] / 4
    win = (t >= a - 1e-9) & (t <= a + periods * run["period"] + 1e-9)
    t, z, v = t[win], run["z"][win], run["v"][win]
    w, phi = structure.modes(sigma)
    pm = phi.T @ structure.mass
    q, qd = z @ pm.T, v @ pm.T
    e = 0.5 * (qd**2 + (w * q) ** 2)
    sim = run["sim"]
    hit = (sim.impact_time > t[0]) & (sim.impact_time < t[-1])
    gain = 0.5 * ((sim.impact_velocity_after[hit] @ pm.T) ** 2
                  - (sim.impact_velocity_before[hit] @ pm.T) ** 2).sum(0) / periods
    zeta = np.asarray(structure.modal_damping)
    diss = np.trapezoid(2 * zeta * w * qd**2, t, axis=0) / periods
    # the forcing's work closes the balance: impacts + forcing = damping, per period
    sysm = structure.at(sigma)
    force = np.real(np.exp(1j * sysm.omega * t)[:, None] * sysm.complex_force)
    work = float(np.trapezoid(np.sum(v * force, axis=1), t) / periods)
    m = structure.attrs["n_modes"]
    kap = np.array([structure.attrs[f"root_curvature_{k + 1}"] for k in range(m)])
    return {
        "energy_share": (e.mean(0) / e.mean(0).sum()).tolist(),
        "impact_gain_per_period": gain.tolist(),
        "impact_loss_per_period": float(-gain.sum()),
        "damping_per_period": diss.tolist(),
        "higher_share_energy": float(e.mean(0)[2:].sum() / e.mean(0).sum()),
        "higher_impact_gain": float(gain[2:].sum()),
        "higher_damping_share": float(diss[2:].sum() / diss.sum()),
        "tip_peak": float(np.max(np.abs(z[:, :m].sum(1)))),
        "curvature_peak": float(np.max(np.abs(z[:, :m] @ kap))),
        "impacts_per_period": int(hit.sum()) / periods,
        "forcing_work_per_period": work,
        "balance_error": float(abs(work + gain.sum() - diss.sum()) / diss.sum()),
    }


def checks(peaks: dict, periods: int) -> list[dict]:
    """Orbits against simulation at a few (m, f) (part 2) and their energy split (part 3)."""
    rows = []
    for m in MODES:
        for j, f in enumerate(FORCES[:3]):
            sig = peaks[f"m={m}"]["sigma_physical"][j]
            s = blade(m, f)
            orb = _orbit(s, sig, f)
            if orb is None:
                rows.append({"m": m, "f": f, "sigma": sig, "orbit": None})
                continue
            tip, z0, t0, lam = orb
            on = _fly(s, sig, z0, t0, periods, samples=8)
            # a quarter period after the impact (at the impact instant the trajectory gives
            # the state before it)
            q = t0 + on["period"] / 4
            first, last = on["sim"].trajectory([q, q + (periods - 1) * on["period"]])
            back = float(np.max(np.abs(last - first)))
            # from rest: 4/(2πζ) periods for the free motion to decay, then 50 recorded
            settle = math.ceil(4 / (2 * math.pi * ZETA))
            rest = _fly(s, sig, np.zeros(2 * s.ndof), 0.0, settle + 50, samples=64)
            late = rest["t"] >= settle * rest["period"]
            tip_rest = float(np.max(np.abs(rest["z"][late, :m].sum(1))))
            # the general shooting (any impact sequence, Floquet multipliers from the
            # saltation matrices) seeded with one simulated cycle of the orbit's impacts
            sim = on["sim"]
            cyc = slice(0, 2)
            gen = periodic_orbit(s, sig, {
                "times": sim.impact_time[cyc], "states": np.hstack(
                    [sim.impact_position[cyc], sim.impact_velocity_after[cyc]]),
                "stops": sim.impact_stop[cyc], "periods": 1})
            row = {"m": m, "f": f, "sigma": sig, "orbit_tip": tip, "max_multiplier": lam,
                   "on_orbit_drift": back, "on_orbit_periods": periods,
                   "from_rest_tip": tip_rest,
                   "shooting_max_multiplier": float(np.max(np.abs(gen.multipliers))),
                   "shooting_stable": bool(gen.stable),
                   "shooting_state_difference": float(np.max(np.abs(
                       gen.states[0] - np.hstack([sim.impact_position[0],
                                                  sim.impact_velocity_after[0]]))))}
            row.update(energy_split(s, sig, z0, t0))
            rows.append(row)
    return rows


def convergence(forces=(0.005, 0.01), modes=(1, 4, 6, 8, 12), n_elements: int = 48) -> list:
    """Is the answer converged in m? (part 4, ``--convergence``)

    For each m: the share 1/(1 + μcᵀM_b⁻¹c) of the absorber's inertia that the impact law
    sees (c: the blade point the absorber rides on; it falls as modes with steep slopes at
    the station are added), the orbit peak (stable symmetric orbits, 201 speeds) and the
    simulated peak over 18 speeds σ ∈ [0.345, 0.362] from rest (4000 time units, the second
    half), with the impacts of all those runs.
    """
    rows = []
    grid = np.linspace(0.30, 0.40, 201)
    sweep = np.linspace(0.345, 0.362, 18)
    gamma = ABSORBER.gamma(0.67, "in_plane")
    for m in modes:
        s = flexible_blade(m, n_elements=n_elements, delta=0.67, absorber=ABSORBER,
                           damping=ZETA)
        share = 1.0 / (np.linalg.inv(s.mass)[-1, -1] * ABSORBER.mass_ratio * gamma**2)
        orb = peak_response(tip_coordinates(s), list(forces), grid, "orbits",
                            locked_damping=ZETA)
        for j, f in enumerate(forces):
            sf = s.with_force(f)
            peak, impacts = 0.0, 0
            for sg in sweep:
                sim = simulate(sf.at(float(sg)), initial_state=np.zeros(2 * s.ndof),
                               t_end=4000.0, max_impacts=5 * 10**6)
                z = sim.trajectory(np.linspace(2000.0, 4000.0, 8000))[:, :m].sum(1)
                peak, impacts = max(peak, float(np.abs(z).max())), impacts + sim.n_impacts
            rows.append({"m": m, "f": f, "contact_share": float(share),
                         "orbit_peak": float(orb.x_max_periodic.values[j]),
                         "simulated_peak": peak, "impacts": impacts})
    return rows


def main(argv: list[str] | None = None) -> dict:
    """Print the tables; return the numbers.

    Parameters
    ----------
    argv : list of str, optional
        ``--points N`` (σ grid on [0.30, 0.40], default 201), ``--periods P`` (periods
        flown on each orbit for the check, default 200), ``--quick``, ``--json PATH``.

    Returns
    -------
    dict
        ``peaks`` (per model: orbit peaks and their σ per force), ``checks`` (per m and f:
        orbit vs simulation and the energy split), ``scales`` (physical units).
    """
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=201)
    ap.add_argument("--periods", type=int, default=200)
    ap.add_argument("--quick", action="store_true", help="41 speeds, 20 periods")
    ap.add_argument("--convergence", action="store_true",
                    help="part 4: m = 1 … 12 on 48 elements, orbits and simulation")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    if args.quick:
        args.points, args.periods = 41, 20
    sc = scales()
    d = sc.pop("design")
    peaks = orbit_peaks(args.points)
    print(f"peak tip deflection / (Lψ₀) over σ ∈ [0.30, 0.40] ({args.points} speeds), "
          f"ζ = {ZETA} on every mode; symmetric orbits: stable (the paper's reading) | "
          "stable and physical; [any, whatever its stability]")
    print("model    " + "".join(f"  f = {f:<17g}" for f in FORCES))
    for name, r in peaks.items():
        anyo = r.get("x_max_any", [math.nan] * len(FORCES))
        print(f"{name:8s} " + "".join(f"  {a:7.4f} | {b:7.4f} [{c:6.4f}]" for a, b, c in zip(
            r["x_max_periodic"], r["x_max_physical"], anyo, strict=True)))
    one = peaks["m=1"]
    print("\nm = 6 against m = 1 (relative change of the peak): any orbit "
          + ", ".join(f"{b / a - 1:+.1%}" for a, b in zip(
              one["x_max_any"], peaks["m=6"]["x_max_any"], strict=True))
          + "; stable orbits "
          + ", ".join(f"{b / a - 1:+.1%}" for a, b in zip(
              one["x_max_periodic"], peaks["m=6"]["x_max_periodic"], strict=True))
          + "; stable physical " + ", ".join(f"{b / a - 1:+.1%}" for a, b in zip(
              one["x_max_physical"], peaks["m=6"]["x_max_physical"], strict=True)))
    print(f"\nat the NASA-like blade's dimensions (L = {d.length * 1e3:.1f} mm, ψ₀ = 10°, "
          f"t = {d.thickness_m * 1e3:.4f} mm, E = 200 GPa): f = 1 is {sc['force_n']:.3f} N at "
          f"the tip, tip/(Lψ₀) = 1 is {sc['tip_m'] * 1e3:.2f} mm")
    rows = checks(peaks, args.periods)
    print("\nchecks by simulation and the energy split on the stable orbit at its peak speed")
    print("  m  f       σ        tip orbit  from rest  drift      |λ|max   tip [mm] "
          "stress [MPa] E(≥3)    impacts→(≥3)/loss  damping(≥3)")
    for r in rows:
        if r.get("orbit_tip") is None:
            print(f"  {r['m']}  {r['f']:<7g} {r['sigma']:.4f}  no stable physical orbit")
            continue
        stress = r["curvature_peak"] * sc["stress_pa"] / 1e6
        print(f"  {r['m']}  {r['f']:<7g} {r['sigma']:.4f}  {r['orbit_tip']:.4f}     "
              f"{r['from_rest_tip']:.4f}     {r['on_orbit_drift']:.1e}  {r['max_multiplier']:.4f}"
              f"   {r['orbit_tip'] * sc['tip_m'] * 1e3:6.2f}   {stress:7.1f}      "
              f"{r['higher_share_energy']:.1e}  "
              f"{r['higher_impact_gain'] / r['impact_loss_per_period']:+.3f}"
              f"             {r['higher_damping_share']:.3f}")
    out = {"peaks": peaks, "checks": rows, "scales": sc, "zeta": ZETA, "forces": FORCES,
           "points": args.points}
    if args.convergence:
        out["convergence"] = conv = convergence()
        print("\nconvergence in m (48 elements): inertia share the impact law sees, peak "
              "tip/(Lψ₀) from the stable symmetric orbits and simulated from rest (18 speeds)")
        for r in conv:
            print(f"  m = {r['m']:2d}, f = {r['f']:<6g} share {r['contact_share']:.4f}  "
                  f"orbits {r['orbit_peak']:.4f}  simulated {r['simulated_peak']:.4f}  "
                  f"({r['impacts']} impacts)")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return out


if __name__ == "__main__":
    main()
