"""``linear``, ``simulate`` and ``peak`` for a flexible blade's design file (issue 12).

A design file with ``structure = "flexible_blade"`` describes a
:class:`~tunedimpact.structures.flexible_blade.FlexibleBladeDesign`; the commands hand such a
file here. Speeds are σ = Ω/ω_ref (ω_ref the blade's first bending frequency at rest) or
values with a unit; outputs are given in physical units: rpm, Hz, N, the tip deflection in
mm and the root bending stress in MPa (E·t/2·w''(0), from the modal root curvatures).
"""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np

from ..structures.parameters import ParameterError
from ._app import UserError
from ._common import json_number as _num

_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")


def root_curvatures(structure) -> np.ndarray:
    """L·φ_k''(0)/φ_k(L) of every blade mode of a modal flexible blade (its ``attrs`` keep the
    first 8; more are recomputed on the same mesh, the design's blade being uniform)."""
    from ..structures.flexible_blade import _modes, beam_model

    a = structure.attrs
    m = int(a["n_modes"])
    if m <= 8:
        return np.array([a[f"root_curvature_{k + 1}"] for k in range(m)])
    beam = beam_model(int(a["n_elements"]), delta=a["delta"], plane=a["plane"],
                      station=a["station"])
    return beam.shape_at(0.0, 2) @ _modes(beam, m)[1]


class _Blade:
    """A loaded flexible-blade design with its structure and physical scales."""

    def __init__(self, loaded: Any):
        self.loaded = loaded
        self.design = loaded.blade
        self.structure = loaded.to_structure()
        a = self.structure.attrs
        d = self.design
        self.m = int(a["n_modes"])
        self.omega_ref = float(a["design_omega_ref"])
        self.kappa = root_curvatures(self.structure)
        self.tip_m = d.length * d.rattle_angle
        self.stress_pa = d.youngs_modulus * d.thickness_m / 2 * d.rattle_angle / d.length
        k_ref = a["design_modal_mass"] * d.length**2 * self.omega_ref**2
        self.force_n = k_ref * d.rattle_angle / d.length
        self.label = loaded.path.stem if loaded.path is not None else "design"

    def rpm(self, sigma: float) -> float:
        return float(sigma) * self.omega_ref * 60.0 / (2.0 * math.pi)

    def sigma(self, text: str, option: str) -> float:
        """σ from a plain number or a speed with a unit ('900 rpm')."""
        from ..structures.units import parse_quantity

        text = str(text).strip()
        if _NUMBER.match(text):
            s = float(text)
        else:
            try:
                s = parse_quantity(text, "angular_speed", option) / self.omega_ref
            except ParameterError as exc:
                raise UserError(str(exc)) from None
        if not (math.isfinite(s) and s > 0):
            raise UserError(f"{option} = {text!r} is out of range: must be a speed > 0")
        return s

    def tip(self, z: np.ndarray) -> np.ndarray:
        """Tip deflection [m] of coordinates z (..., N)."""
        return self.tip_m * np.sum(np.asarray(z)[..., :self.m], axis=-1)

    def stress(self, z: np.ndarray) -> np.ndarray:
        """Root bending stress [Pa] of coordinates z (..., N)."""
        return self.stress_pa * (np.asarray(z)[..., :self.m] @ self.kappa)

    def summary(self) -> dict[str, Any]:
        d, a = self.design, self.structure.attrs
        return {
            "file": str(self.loaded.path) if self.loaded.path is not None else None,
            "structure": "flexible_blade", "n_modes": self.m, "plane": d.plane,
            "thickness_mm": d.thickness_m * 1e3, "blade_mass_g": d.blade_mass * 1e3,
            "absorber_mass_g": d.absorber_mass * 1e3, "omega_ref_rad_s": self.omega_ref,
            "mass_ratio": a["mass_ratio"], "station": a["station"], "gamma": a["gamma"],
            "tuning": a["tuning"], "order": a["order"], "restitution": a["restitution"],
            "force": a["force"], "force_N": d.force_amplitude,
            "damping": list(self.structure.modal_damping or ()),
            "rest_frequencies_hz": [a[f"omega_{k + 1}"] * self.omega_ref / (2 * math.pi)
                                    for k in range(min(self.m, 8))],
            "tip_mm_per_unit": self.tip_m * 1e3, "force_N_per_unit": self.force_n,
        }


def _locked(structure):
    """The blade with its absorber held at y = 0 (the reference without absorber motion)."""
    from ..structures import Structure

    fr = list(structure.free)
    ix = np.ix_(fr, fr)
    f = structure.forcing
    return Structure(mass=structure.mass[ix], stiffness0=structure.stiffness0[ix],
                     stiffness1=structure.stiffness1[ix],
                     forcing=type(f)(tuple(np.asarray(f.shape)[fr]), order=f.order,
                                     amplitude=f.amplitude),
                     modal_damping=None if structure.modal_damping is None
                     else structure.modal_damping[:len(fr)],
                     names=tuple(structure.names[i] for i in fr), title="absorber locked",
                     attrs=dict(structure.attrs))


# -- linear -------------------------------------------------------------------------------
def linear(loaded, sigma_min: float | None, sigma_max: float | None, speed: list[str] | None,
           as_json: bool) -> None:
    """``tunedimpact linear`` of a flexible blade: resonances, frequencies, f_cr, stress."""
    from ..analysis import structural_linear as sl
    from ._common import make_console, print_json, print_table
    from .linear import search_range

    b = _Blade(loaded)
    s = b.structure
    lo, hi = search_range(loaded, sigma_min, sigma_max)
    res = sl.resonance_speeds(s, lo, hi)
    locked = sl.resonance_speeds(_locked(s), lo, hi)
    sig = [b.sigma(v, "--speed") for v in speed] if speed else list(loaded.sigmas)
    rows = []
    if sig:
        w = sl.natural_frequencies(s, np.array(sig))
        fcr = sl.critical_force(s, np.array(sig))[:, 0]
        z = sl.complex_amplitudes(s, np.array(sig))
        for i, sg in enumerate(sig):
            rows.append({
                "sigma": sg, "rpm": b.rpm(sg),
                "frequencies_hz": (w[i] * b.omega_ref / (2 * math.pi)).tolist(),
                "f_cr": _num(fcr[i]), "F_cr_N": _num(fcr[i] * b.force_n),
                "impacting": bool(s.forcing.amplitude > fcr[i]),
                "linear_tip_mm": float(abs(b.tip(z[i]))) * 1e3,
                "linear_root_stress_mpa": float(abs(b.stress(z[i]))) / 1e6,
                "linear_absorber_deg": float(abs(z[i][s.constrained[0]])
                                             * b.design.rattle_angle * 180 / math.pi),
            })
    out = {"design": b.summary(), "sigma_range": [lo, _num(hi)],
           "resonances": [{"sigma": float(x), "rpm": b.rpm(x)} for x in res],
           "locked_resonances": [{"sigma": float(x), "rpm": b.rpm(x)} for x in locked],
           "operating": rows}
    if as_json:
        print_json("linear", out)
        return
    from rich.table import Table

    console = make_console()
    d = out["design"]
    console.print(
        f"flexible blade ({b.label}): {b.m} modes, {d['plane']}, t={d['thickness_mm']:.4g}mm, "
        f"ω_ref={b.omega_ref:.5g}rad/s, μ={d['mass_ratio']:.4g}, α={d['station']:.4g}, "
        f"ñ={d['tuning']:.5g}, f={d['force']:.4g} ({d['force_N']:.4g} N)", soft_wrap=True)
    console.print("bare-blade bending frequencies at rest: "
                  + ", ".join(f"{v:.4g} Hz" for v in d["rest_frequencies_hz"]), soft_wrap=True)
    t = Table(title=f"Order-{d['order']:g} resonance speeds for σ in ({lo:g}, "
              f"{'∞' if math.isinf(hi) else f'{hi:g}'}]")
    for col in ("resonance", "σ", "rpm"):
        t.add_column(col, justify="left" if col == "resonance" else "right")
    for kind, key in (("coupled (absorber free)", "resonances"),
                      ("blade, absorber locked", "locked_resonances")):
        for r in out[key]:
            t.add_row(kind, f"{r['sigma']:.8f}", f"{r['rpm']:.2f}")
        if not out[key]:
            t.add_row(kind, "none", "")
    print_table(console, t)
    if rows:
        c = Table(title="At the operating speeds (linear response at the design force)")
        for col in ("σ", "rpm", "f_cr", "F_cr (N)", "tip (mm)", "root stress (MPa)",
                    "absorber (deg)", "frequencies (Hz)"):
            c.add_column(col, justify="right")
        for r in rows:
            c.add_row(f"{r['sigma']:.6g}", f"{r['rpm']:.2f}",
                      "∞" if r["f_cr"] is None else f"{r['f_cr']:.4g}",
                      "∞" if r["F_cr_N"] is None else f"{r['F_cr_N']:.4g}",
                      f"{r['linear_tip_mm']:.4g}", f"{r['linear_root_stress_mpa']:.4g}",
                      f"{r['linear_absorber_deg']:.4g}",
                      ", ".join(f"{v:.4g}" for v in r["frequencies_hz"]))
        print_table(console, c)
        console.print(", ".join(
            f"σ={r['sigma']:.4g}: {'impacting' if r['impacting'] else 'linear possible'}"
            for r in rows), soft_wrap=True)


# -- simulate -----------------------------------------------------------------------------
def _states(sim, t_from: float, t_to: float, per_period: int, period: float,
            limit: int = 2_000_000) -> np.ndarray:
    """Exact states on a grid of ``per_period`` samples per forcing period (at most
    ``limit``), in chunks."""
    n = int(min(limit, max(2, math.ceil((t_to - t_from) / period * per_period) + 1)))
    t = np.linspace(t_from, t_to, n)
    return np.concatenate([sim.trajectory(t[i:i + 200_000]) for i in range(0, n, 200_000)])


def simulate(loaded, *, sigma: str, impacts: int, t_end: float | None, transient: int,
             initial: str, stick_velocity: float, out, as_json: bool) -> None:
    """``tunedimpact simulate`` of a flexible blade: one run, its peaks in physical units."""
    from ..engine.simulate import simulate as run_sim
    from ._common import make_console, print_json

    b = _Blade(loaded)
    s = b.structure
    sg = b.sigma(sigma, "--sigma")
    n = s.ndof
    try:
        state = np.array([float(v) for v in initial.split(",")])
    except ValueError:
        raise UserError(f"--initial {initial!r}: give 2N = {2 * n} numbers (coordinates "
                        f"{', '.join(s.names)}, then their velocities)") from None
    if not np.any(state):
        state = np.zeros(2 * n)  # the default '0,0,0,0': from rest
    if state.size != 2 * n:
        raise UserError(f"--initial {initial!r}: give 2N = {2 * n} numbers for this flexible "
                        f"blade (coordinates {', '.join(s.names)}, then their velocities)")
    system = s.at(sg)
    t_stop = np.inf if t_end is None else t_end
    t0 = 0.0
    if transient:
        warm = run_sim(system, initial_state=state, t_end=t_stop, max_impacts=transient,
                       stick_velocity=stick_velocity)
        state, t0 = warm.final_state, warm.t_final
        if not t0 < t_stop:
            raise UserError("--t-end is reached during the transient; increase it")
    run = run_sim(system, initial_state=state, t0=t0, t_end=t_stop, max_impacts=impacts,
                  stick_velocity=stick_velocity)
    period = 2 * math.pi / (s.order * sg)
    st = _states(run, run.t0, run.t_final, 64, period)
    j = s.constrained[0]
    summary = {
        "design": b.summary(), "sigma": sg, "rpm": b.rpm(sg), "run_status": run.status.name,
        "message": run.message, "transient_impacts": transient, "impacts": int(run.n_impacts),
        "t0": float(run.t0), "t_final": float(run.t_final),
        "seconds": float((run.t_final - run.t0) / b.omega_ref),
        "sticking_intervals": int(run.sticking_intervals.shape[0]),
        "peak_tip_mm": float(np.max(np.abs(b.tip(st[:, :n])))) * 1e3,
        "peak_root_stress_mpa": float(np.max(np.abs(b.stress(st[:, :n])))) / 1e6,
        # sampled, and at the impacts (the stops are where it turns)
        "peak_absorber_deg": float(max(np.max(np.abs(st[:, j])), np.max(
            np.abs(run.impact_position[:, j]), initial=0.0)) * b.design.rattle_angle
            * 180 / math.pi),
        "max_impact_speed_rad_s": float(np.max(np.abs(run.impact_velocity_before[:, j]))
                                        * b.design.rattle_angle * b.omega_ref)
        if run.n_impacts else None,
    }
    if out is not None:
        from ..figures import write_dataset

        write_dataset(run.to_dataset(), out)
    if as_json:
        print_json("simulate", summary, [out])
        return
    from rich.table import Table

    table = Table(title=f"flexible blade ({b.label}, {b.m} modes) at σ={sg:g} "
                  f"({summary['rpm']:.1f} rpm)")
    table.add_column("quantity")
    table.add_column("value", justify="right")
    table.add_row("status", run.status.name)
    table.add_row("impacts", str(run.n_impacts))
    table.add_row("τ range", f"{run.t0:.6g} … {run.t_final:.6g} ({summary['seconds']:.4g} s)")
    table.add_row("sticking intervals", str(summary["sticking_intervals"]))
    table.add_row("peak tip deflection", f"{summary['peak_tip_mm']:.4g} mm")
    table.add_row("peak root bending stress", f"{summary['peak_root_stress_mpa']:.4g} MPa")
    table.add_row("peak absorber angle", f"{summary['peak_absorber_deg']:.4g}°")
    if run.n_impacts:
        table.add_row("max impact speed", f"{summary['max_impact_speed_rad_s']:.4g} rad/s")
    console = make_console()
    console.print(table)
    console.print(run.message)
    if out is not None:
        console.print(f"wrote {out}")


# -- peak ---------------------------------------------------------------------------------
def peak(loaded_all: list, *, forces: list[str] | None, speed_min: str | None,
         speed_max: str | None, points: int, cluster_points: int, transient: int | None,
         record: int, tolerance: float, grid_tolerance: float, impacts_per_period: int,
         default_transient: int, max_transient: int, half_range: float,
         as_json: bool) -> None:
    """``tunedimpact peak`` of flexible blades: the peak tip deflection (simulated, swept
    up and down) and the root stress there, in physical units."""
    from ..analysis.structural_linear import complex_amplitudes, resonance_speeds
    from ..analysis.sweeps import READING_STATUS, peak_grid, peak_response
    from ..engine.simulate import simulate as run_sim
    from ..structures.flexible_blade import tip_coordinates
    from ._common import lazy_progress, make_console, print_json

    cases = []
    for loaded in loaded_all:
        b = _Blade(loaded)
        tipped = tip_coordinates(b.structure)
        lo = None if speed_min is None else b.sigma(speed_min, "--speed-min")
        hi = None if speed_max is None else b.sigma(speed_max, "--speed-max")
        s_lock = resonance_speeds(_locked(b.structure))
        if lo is None or hi is None:
            if loaded.sigma_range is not None and loaded.sigma_range[0] > 0:
                dlo, dhi = loaded.sigma_range
            elif s_lock.size:
                dlo, dhi = s_lock[0] * (1 - half_range), s_lock[0] * (1 + half_range)
            else:
                raise UserError("--speed-min/--speed-max: this blade with the absorber locked "
                                "has no order-n resonance; give the speed range")
            lo = dlo if lo is None else lo
            hi = dhi if hi is None else hi
        if not 0.0 < lo < hi:
            raise UserError(f"--speed-min/--speed-max: need 0 < min < max (got σ = {lo:g}, "
                            f"{hi:g})")
        items = [v.strip() for raw in (forces or []) for v in raw.split(",") if v.strip()]
        fl = []
        for text in items or [f"{b.structure.forcing.amplitude:g}"]:
            if _NUMBER.match(text):
                f = float(text)
            else:
                from ..structures.units import parse_quantity

                try:
                    f = parse_quantity(text, "force", "--forces") / b.force_n
                except ParameterError as exc:
                    raise UserError(f"--forces {text!r}: {exc}") from None
            if not (math.isfinite(f) and f >= 0):
                raise UserError(f"--forces {text!r} is out of range: must be a finite f >= 0")
            fl.append((f, text))
        zeta = [z for z in (b.structure.modal_damping or ()) if z > 0]
        z1 = min(zeta) if zeta else 0.0
        need = math.ceil(4.0 / (2.0 * math.pi * z1)) if z1 > 0 else 0
        tr = min(max(default_transient, need), max_transient) if transient is None else transient
        cases.append({"blade": b, "structure": tipped, "range": (lo, hi), "forces": fl,
                      "grid": peak_grid(tipped, lo, hi, points, cluster_points=cluster_points),
                      "transient": tr, "zeta_locked": z1 if z1 > 0 else 0.001})
    from .peak import check_peak_plan

    check_peak_plan(cases, "flexible blade(s)", record, impacts_per_period)
    total = sum(2 * len(c["forces"]) for c in cases)
    done = 0
    results = []
    with lazy_progress("peak response", total, make_console(stderr=True)) as bar:
        for c in cases:
            b = c["blade"]

            def report(k, _n, base=done):
                bar(base + k, total)

            ds = peak_response(c["structure"], [f for f, _ in c["forces"]], c["grid"],
                               "simulation", transient_periods=c["transient"],
                               record_periods=record, locked_damping=c["zeta_locked"],
                               tolerance=tolerance, grid_tolerance=grid_tolerance,
                               impacts_per_period=impacts_per_period, progress=report,
                               coordinate="tip")
            done += 2 * len(c["forces"])
            rows = []
            lock = _locked(b.structure)
            for j, (f, given) in enumerate(c["forces"]):
                d = ds.isel(force=j)
                status = int(d["reading_status"])
                x_rec, x_sim = float(d["x_max_recommended"]), float(d["x_max_simulated"])
                s_pk, s_lk = float(d["sigma_simulated"]), float(d["sigma_locked"])
                # the root stress at the peak speed: one settled run from rest there
                sysm = b.structure.with_force(f).at(s_pk)
                per = 2 * math.pi / (b.structure.order * s_pk)
                t_rec = (c["transient"] + record) * per
                run = run_sim(sysm, initial_state=np.zeros(2 * b.structure.ndof), t_end=t_rec,
                              max_impacts=impacts_per_period * (c["transient"] + record)
                              + 10_000)
                st = _states(run, c["transient"] * per, run.t_final, 64, per)
                zl = complex_amplitudes(lock.replace(
                    modal_damping=(c["zeta_locked"],) * lock.ndof), s_lk, amplitude=f)
                x_lock = float(d["x_max_locked"])
                rows.append({
                    "f": f, "given": given, "force_N": f * b.force_n,
                    "status": READING_STATUS[status],
                    "reason": str(d["recommended_reason"].values),
                    "tip_peak": x_rec, "tip_peak_mm": _num(x_rec * b.tip_m * 1e3),
                    "tip_simulated": x_sim, "tip_simulated_mm": x_sim * b.tip_m * 1e3,
                    "sigma_peak": s_pk, "rpm_peak": b.rpm(s_pk),
                    "root_stress_at_peak_mpa": float(np.max(np.abs(
                        b.stress(st[:, :b.structure.ndof])))) / 1e6,
                    "tip_at_peak_speed_from_rest_mm": float(np.max(np.abs(
                        b.tip(st[:, :b.structure.ndof])))) * 1e3,
                    "tip_locked": x_lock, "tip_locked_mm": x_lock * b.tip_m * 1e3,
                    "root_stress_locked_mpa": float(abs(b.stress(zl))) / 1e6,
                    "sigma_locked": s_lk, "rpm_locked": b.rpm(s_lk),
                    "peak_change": float(d["peak_change"]),
                    "grid_change": float(d["grid_change"]),
                    "reduction": x_lock / x_rec if math.isfinite(x_rec) and x_rec > 0 else None,
                })
            lo, hi = c["range"]
            results.append({"label": b.label, "design": b.summary(), "sigma_range": [lo, hi],
                            "rpm_range": [b.rpm(lo), b.rpm(hi)],
                            "grid_points": int(c["grid"].size),
                            "transient_periods": c["transient"], "record_periods": record,
                            "locked_damping": c["zeta_locked"], "results": rows})
    if as_json:
        print_json("peak", {"designs": results, "tolerance": tolerance,
                            "grid_tolerance": grid_tolerance})
        return
    from rich.table import Table

    console = make_console()
    for r in results:
        t = Table(title=f"Peak tip deflection of {r['label']} (flexible blade, "
                  f"{r['design']['n_modes']} modes) over {r['rpm_range'][0]:.0f}–"
                  f"{r['rpm_range'][1]:.0f} rpm", title_justify="left")
        for col in ("force", "peak tip (recommended)", "simulated peak", "at speed",
                    "root stress there", "locked blade", "reduction"):
            t.add_column(col, justify="right")
        for x in r["results"]:
            t.add_row(f"f = {x['f']:.4g} ({x['force_N']:.4g} N)",
                      f"{x['tip_peak_mm']:.4g} mm" if x["status"] == "converged"
                      else "NOT CONVERGED",
                      f"{x['tip_simulated_mm']:.4g} mm",
                      f"{x['rpm_peak']:.1f} rpm", f"{x['root_stress_at_peak_mpa']:.4g} MPa",
                      f"{x['tip_locked_mm']:.4g} mm, {x['root_stress_locked_mpa']:.4g} MPa",
                      "—" if x["reduction"] is None else f"{x['reduction']:.3g}×")
        console.print(t)
        for x in r["results"]:
            console.print(f"[bold]{r['label']}[/bold], f = {x['f']:.4g}: {x['reason']}",
                          soft_wrap=True)
