"""A flexible blade close to the NASA rig (paper Section 5.1): modes, Campbell data, absorber station.

The plate is 6 in long, steel, clamped at R = 4 in; its thickness is derived from the first
bending frequency at rest, ω₀ = 282 rad/s. A steel ball of radius 0.0625 in rolls in a
trough of radius 1.031 in (d = 0.968 in) with the ball at the tip (α = 1 − γ). The chord,
1.7 in, is chosen so that the ball is 0.2 % of the plate's mass, the rig's absolute mass
ratio; the modal mass ratio is then μ = 0.008 (the tip-normalised modal mass of a uniform
cantilever is ¼ of its mass). The script prints

1. the design (thickness, μ, tuning ñ, ω_ref);
2. natural frequencies versus σ with and without the absorber (4 blade modes);
3. resonance speeds of every order-n line crossing (n = 1 … 6);
4. a scan of the absorber station α (tuning held at ñ): the coupling of the absorber to
   modes 1 and 2, their veering gaps with the absorber branch, the order-3 resonance speed
   and the critical force at the locked blade's resonance;
5. with ``--simulate``: the simulated peak tip deflection near resonance versus station and
   versus the number of modes, where the impacts put the energy, tip deflection and root
   stress in physical units;
6. with ``--force-sweep``: peak response versus force for m = 1, 2, 4, 6 blade modes at the
   paper's reference design, against the paper's rigid blade.

Run ``python examples/flexible_blade_nasa.py [--simulate] [--force-sweep] [--modes 4]``
(about 30 s with both).
"""

from __future__ import annotations

import argparse

import numpy as np

from tunedimpact import simulate
from tunedimpact.analysis.structural_linear import (
    complex_amplitudes,
    critical_force,
    natural_frequencies,
    resonance_speeds,
    veering,
)
from tunedimpact.structures import BeamAbsorber, FlexibleBladeDesign, Structure, flexible_blade

NASA = dict(length="6 in", chord="1.7 in", youngs_modulus="200 GPa", density="7850 kg/m^3",
            hub_radius="4 in", omega0="282 rad/s", trough_radius="1.031 in",
            ball_radius="0.0625 in", rattle_angle="10 deg", restitution=0.8, order=3,
            force_amplitude="0.05 N", damping=0.001)


def locked(s: Structure) -> Structure:
    """The blade with the absorber locked at y = 0 (the reference without absorber motion)."""
    n = s.ndof - 1
    return Structure(mass=s.mass[:n, :n], stiffness0=s.stiffness0[:n, :n],
                     stiffness1=s.stiffness1[:n, :n],
                     forcing=type(s.forcing)(s.forcing.shape[:n], order=s.forcing.order,
                                             amplitude=s.forcing.amplitude),
                     modal_damping=None if s.modal_damping is None else s.modal_damping[:n],
                     title="blade, absorber locked")


def peak_tip(s: Structure, sigmas: np.ndarray, t_end: float, modes: int) -> tuple[float, int]:
    """Largest |Σ x_k| (tip deflection over Lψ₀) over the second half of runs from rest,
    and the number of impacts in all runs."""
    peak, impacts = 0.0, 0
    for sg in sigmas:
        sim = simulate(s.at(float(sg)), initial_state=np.zeros(2 * s.ndof), t_end=t_end)
        t = np.linspace(t_end / 2, t_end, 4000)
        z = sim.trajectory(t)[:, :modes]
        peak = max(peak, float(np.max(np.abs(z.sum(axis=1)))))
        impacts += int(sim.impact_time.size)
    return peak, impacts


def modal_energies(s: Structure, sigma: float, t_end: float, modes: int) -> dict:
    """Where the impacts put the energy, in one run from rest (second half).

    Blade mode k's energy is taken as ½(M_kk x_k'² + K_kk x_k²) (the modes are orthogonal on
    the bare blade; the absorber's small mass couples them). Returns the mean share of modes
    ≥ 2 in the blade's energy, and over all impacts the energy the blade modes ≥ 2 gain,
    over the energy mode 1 loses, at the impacts.
    """
    sim = simulate(s.at(sigma), initial_state=np.zeros(2 * s.ndof), t_end=t_end)
    n = s.ndof
    t = np.linspace(t_end / 2, t_end, 20000)
    st = sim.trajectory(t)
    mk = np.diag(s.mass)[:modes]
    kk = np.diag(s.stiffness(sigma))[:modes]
    e = 0.5 * (mk * st[:, n:n + modes] ** 2 + kk * st[:, :modes] ** 2)
    share = float(np.mean(e[:, 1:].sum(1)) / np.mean(e.sum(1))) if modes > 1 else 0.0
    late = sim.impact_time > t_end / 2
    vb, va = sim.impact_velocity_before[late], sim.impact_velocity_after[late]
    de = 0.5 * mk * (va[:, :modes] ** 2 - vb[:, :modes] ** 2)
    lost1 = float(-np.sum(de[:, 0]))
    gain = float(np.sum(de[:, 1:])) if modes > 1 else 0.0
    return {"share_higher": share, "impacts": int(late.sum()), "mode1_loss": lost1,
            "higher_gain": gain, "states": st[:, :n]}


def main(argv: list[str] | None = None) -> dict:
    """Print the tables; return the headline numbers.

    Parameters
    ----------
    argv : list of str, optional
        ``--modes M`` (blade modes, default 4), ``--simulate`` (part 5),
        ``--t-end T`` (simulated time per speed, default 4000), ``--force-sweep``.

    Returns
    -------
    dict
    """
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--modes", type=int, default=4)
    ap.add_argument("--simulate", action="store_true")
    ap.add_argument("--t-end", type=float, default=4000.0)
    ap.add_argument("--force-sweep", action="store_true",
                    help="peak response vs force for m = 1, 2, 4, 6 at the paper's design")
    args = ap.parse_args(argv)
    m = args.modes
    d = FlexibleBladeDesign(**NASA, n_modes=m)
    s = d.structure()
    a = s.attrs
    print(f"thickness t = {d.thickness_m * 1e3:.4f} mm, blade mass {d.blade_mass * 1e3:.2f} g, "
          f"ball {d.absorber_mass * 1e3:.4f} g")
    print(f"ω_ref = {a['design_omega_ref']:.4f} rad/s, μ = {a['mass_ratio']:.5f}, "
          f"α = {a['station']:.4f}, γ = {a['gamma']:.4f}, ñ = {a['tuning']:.4f}, "
          f"f = {a['force']:.5f}")
    bare = flexible_blade(m, delta=a["delta"], absorber=None)
    sig = np.array([0.0, 0.2, 0.345, 0.5, 1.0, 2.0, 3.0])
    w_b = natural_frequencies(bare, sig)
    w_a = natural_frequencies(s, sig)
    print("\nσ      bare blade ω_k/ω_ref                     with absorber (all N modes)")
    for i, sg in enumerate(sig):
        print(f"{sg:5.3f}  " + " ".join(f"{v:8.4f}" for v in w_b[i]) + "   |  "
              + " ".join(f"{v:8.4f}" for v in w_a[i]))
    print("\norder  resonance σ (bare)           resonance σ (with absorber)   rpm (absorber)")
    res = {}
    for n in range(1, 7):
        rb = resonance_speeds(bare, 0.0, 10.0, order=n)
        ra = resonance_speeds(s, 0.0, 10.0, order=n)
        res[n] = (rb, ra)
        rpm = ra * a["design_omega_ref"] * 60 / (2 * np.pi)
        print(f"{n:5d}  {np.array2string(rb, precision=5):28s} "
              f"{np.array2string(ra, precision=5):28s} {np.array2string(rpm, precision=0)}")
    lock = locked(s)
    sig_lock = float(resonance_speeds(lock, order=3)[0])
    print(f"\nlocked-absorber blade, order-3 resonance σ = {sig_lock:.5f}")

    south = np.diag(bare.stiffness1) / np.diag(bare.mass)
    print("Southwell coefficients dω_k²/dσ² at rest (bare blade): "
          + ", ".join(f"{v:.4f}" for v in south))
    print("\nstation α   c₁       c₂      veer(abs,1)  Δω₂/ω₂(σ_lock)  σ_r(n=3)   f_cr(σ_lock)")
    rows = []
    grid = np.linspace(0.02, 2.0, 400)
    for st in (0.3, 0.5, 0.7, 0.78, 0.84, 0.9, 0.95, 1.0):
        ab = BeamAbsorber(mass_ratio=a["mass_ratio"], station=st, tuning=a["tuning"])
        sa = flexible_blade(m, delta=a["delta"], absorber=ab, force=a["force"], damping=0.001)
        g = sa.attrs["gamma"]
        # the absorber mass's deflection per unit x_k: c_k = M_ky/(μγ)
        c = sa.mass[:m, m] / (a["mass_ratio"] * g)
        v = veering(sa, grid)
        lk = locked(sa)
        s_lock = float(resonance_speeds(lk, order=3)[0])
        fcr = float(critical_force(sa, s_lock)[0])
        # blade mode 2 with the absorber (structure mode 3 above the absorber branch)
        shift = natural_frequencies(sa, s_lock)[2] / natural_frequencies(bare, s_lock)[1] - 1
        rows.append((st, c[0], c[1], float(v.gap[0]), float(shift),
                     float(resonance_speeds(sa, order=3)[0]), fcr))
        print(f"{st:9.2f}  {c[0]:7.4f}  {c[1]:7.4f}  {v.gap.values[0]:10.5f}  {shift:12.3e}  "
              f"{rows[-1][5]:10.5f}  {fcr:10.5f}")
    out = {"thickness_mm": d.thickness_m * 1e3, "mass_ratio": a["mass_ratio"],
           "tuning": a["tuning"], "omega_ref": a["design_omega_ref"],
           "resonance_order3": res[3][1].tolist(), "sigma_locked": sig_lock, "stations": rows}
    if args.simulate:
        zeta = 0.005  # settles in ~1/(ζω) ≈ 190 time units: the second half is steady
        sweep = np.linspace(0.84 * sig_lock, 1.08 * sig_lock, 25)
        fine = np.linspace(0.8 * sig_lock, 1.2 * sig_lock, 4001)
        sims = []
        for scale in (1.0, 4.0):
            f = scale * a["force"]

            def blade(st, mm, f=f):
                ab = BeamAbsorber(mass_ratio=a["mass_ratio"], station=st, tuning=a["tuning"])
                return flexible_blade(mm, delta=a["delta"], absorber=ab, force=f, damping=zeta)

            lock_peak = float(np.max(np.abs(
                complex_amplitudes(locked(blade(a["station"], m)), fine)[:, :m].sum(-1))))
            print(f"\nsimulated peak |tip|/(Lψ₀), σ ∈ [{sweep[0]:.3f}, {sweep[-1]:.3f}] "
                  f"(ζ = {zeta}, e = 0.8, f = {f:.5f}); locked linear peak {lock_peak:.4f}")
            cases = [(st, m) for st in (0.5, 0.7, 0.84, 1.0)] + [
                (a["station"], mm) for mm in (1, 2, 6)]
            for st, mm in cases:
                p, n_imp = peak_tip(blade(st, mm), sweep, args.t_end, mm)
                sims.append((f, st, mm, p, n_imp))
                print(f"  α = {st:4.2f}, m = {mm}: {p:.4f} "
                      f"({p * d.length * d.rattle_angle * 1e3:.3f} mm, {p / lock_peak:.3f} of "
                      f"locked, {n_imp} impacts in all runs)")
            tip = blade(a["station"], m)
            k = int(np.argmax([peak_tip(tip, [sg], args.t_end, m)[0] for sg in sweep]))
            en = modal_energies(tip, float(sweep[k]), args.t_end, m)
            print(f"  energy at the peak (σ = {sweep[k]:.4f}, tip station, m = {m}): modes ≥ 2 "
                  f"hold {en['share_higher']:.2e} of the blade's energy; at the "
                  f"{en['impacts']} impacts of the second half they gain "
                  f"{en['higher_gain']:.3e} while mode 1 loses {en['mode1_loss']:.3e} "
                  f"(ratio {en['higher_gain'] / en['mode1_loss']:.3f})")
            z = en.pop("states")
            tip_mm = float(np.max(np.abs(d.tip_deflection(z, tip)))) * 1e3
            stress = float(np.max(np.abs(d.root_stress(z, tip)))) / 1e6
            print(f"  there: peak tip deflection {tip_mm:.3f} mm, root bending stress "
                  f"{stress:.2f} MPa")
            en.update(tip_mm=tip_mm, root_stress_mpa=stress)
            out[f"energy_f{scale:g}"] = en
        out["simulated_peaks"] = sims
    if args.force_sweep:
        out["force_sweep"] = force_sweep(args.t_end)
    return out


def force_sweep(t_end: float) -> dict:
    """Peak tip response vs force at the paper's design (μ = 0.024, α = 0.84, δ = 0.67,
    ñ = 3.007, e = 0.8) for m = 1, 2, 4, 6 blade modes, and the paper's rigid blade."""
    from tunedimpact import Parameters
    from tunedimpact.structures import paper_blade

    zeta = 0.002
    forces = (0.0025, 0.005, 0.01, 0.02)
    ab = BeamAbsorber(mass_ratio=0.024, station=0.84, tuning=3.007, restitution=0.8)
    res: dict = {}
    print(f"\npeak |tip|/(Lψ₀) vs f, paper's design, ζ = {zeta}, runs of {t_end:g} from rest")
    print("model          " + "  ".join(f"f={f:<8g}" for f in forces))
    rigid = paper_blade(Parameters(impact_law="pivot", damping=zeta))
    models = [("paper (rigid)", rigid, 1)] + [
        (f"beam m = {mm}", flexible_blade(mm, delta=0.67, absorber=ab, damping=zeta), mm)
        for mm in (1, 2, 4, 6)]
    for name, s, mm in models:
        s_lock = float(resonance_speeds(locked(s), order=3)[0])
        sweep = np.linspace(0.88 * s_lock, 1.06 * s_lock, 19)
        peaks = [peak_tip(s.with_force(f), sweep, t_end, mm)[0] for f in forces]
        res[name] = peaks
        print(f"{name:14s} " + "  ".join(f"{p:<10.4f}" for p in peaks))
    # The symmetric impacting orbits (shooting, with Floquet multipliers) at f = 0.005: the
    # largest blade-mode-1 amplitude on a stable, physical branch.
    from tunedimpact import response_curve

    grid = np.linspace(0.30, 0.40, 201)
    print("\nsymmetric orbits at f = 0.005: largest stable physical peak of x1")
    for mm in (1, 2, 4, 6):
        s = flexible_blade(mm, delta=0.67, absorber=ab, damping=zeta, force=0.005)
        rc = response_curve(s, grid)
        pk = rc.peak.isel(coordinate=0).values
        ok = rc.physical.values.astype(bool) & rc.stable.values.astype(bool)
        i, b = np.unravel_index(int(np.argmax(np.where(ok, pk, -np.inf))), pk.shape)
        lam = float(rc.max_multiplier.values[i, b])
        res[f"orbit m = {mm}"] = (float(pk[i, b]), float(grid[i]), lam)
        print(f"  m = {mm}: x1 = {pk[i, b]:.4f} at σ = {grid[i]:.4f}, max |multiplier| {lam:.4f}")
    return res


if __name__ == "__main__":
    main()
