"""``tunedimpact optimize``: choose the absorber's design variables within bounds to minimise
the worst blade response over a speed range and a force envelope.

The problem is the design file's ``[optimize]`` table (:mod:`tunedimpact.analysis.optimize`);
candidates are evaluated by peak tracking on the symmetric orbits with the design's damping,
the optimiser is SciPy's differential evolution (seeded), and the final design (and every
Pareto point) is verified by simulation before it is reported, in the design file's units.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table

from ._app import UserError, app
from ._common import JsonOpt, make_console, print_json, print_table

MAX_ITER = 10_000
MAX_POPSIZE = 1000


def _value(x: float | None, fmt: str = ".4g", unit: str = "") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    return f"{x:{fmt}}" + (f" {unit}" if unit and unit != "1" else "")


def _response(s: dict[str, Any]) -> str:
    text = f"x = {s['worst_x']:.4g}"
    if s.get("worst_response_deg") is not None:
        text += f" ({s['worst_response_deg']:.3g}°, tip {s['worst_tip_mm']:.3g} mm)"
    return text


@app.command("optimize")
def optimize_command(
    design: Annotated[Path, typer.Argument(help="Design file (TOML) with an \\[optimize] "
                                           "table.", dir_okay=False, show_default=False)],
    maxiter: Annotated[int | None, typer.Option(
        "--maxiter", help=f"Generations of differential evolution, 1 to {MAX_ITER} "
        "(default: the file's, else 30).")] = None,
    popsize: Annotated[int | None, typer.Option(
        "--popsize", help=f"Population per variable, 2 to {MAX_POPSIZE} (default: the "
        "file's, else 8).")] = None,
    seed: Annotated[int | None, typer.Option(
        "--seed", help="Random seed, 0 to 2³²−1 (default: the file's, else 0).")] = None,
    no_verify: Annotated[bool, typer.Option(
        "--no-verify", help="Skip the verification by simulation (the result is then "
        "unconfirmed).")] = False,
    as_json: JsonOpt = False,
) -> None:
    """Optimise the absorber of a design: worst blade response over speeds and forces.

    Reads the \\[optimize] table (variables with bounds, objectives, constraints, speed
    range, force envelope), runs a seeded differential evolution on the orbit-based
    (tracked) peak response with the design's damping, verifies the result by simulation,
    and prints it in the file's units beside the starting design and the locked blade.
    """
    import dataclasses

    from ..analysis.optimize import load_optimize, optimize_design

    if not design.is_file():
        raise UserError(f"design: file not found: {design}")
    problem = load_optimize(design)
    changes: dict[str, Any] = {}
    if maxiter is not None:
        if not 1 <= maxiter <= MAX_ITER:
            raise UserError(f"--maxiter = {maxiter} is out of range: must be in [1, {MAX_ITER}]")
        changes["maxiter"] = maxiter
    if popsize is not None:
        if not 2 <= popsize <= MAX_POPSIZE:
            raise UserError(f"--popsize = {popsize} is out of range: must be in "
                            f"[2, {MAX_POPSIZE}]")
        changes["popsize"] = popsize
    if seed is not None:
        if not 0 <= seed < 2**32:
            raise UserError(f"--seed = {seed} is out of range: must be in [0, 2^32 - 1]")
        changes["seed"] = seed
    if no_verify:
        changes["verify"] = False
    if changes:
        problem = dataclasses.replace(problem, **changes)
    err = make_console(stderr=True)
    try:
        result = optimize_design(problem, progress=lambda m: err.print(m, markup=False,
                                                                       highlight=False))
    except KeyboardInterrupt as exc:
        part = getattr(exc, "partial", None)
        if part is not None and hasattr(exc, "detail"):
            best = part["best_worst_x"]
            exc.detail = (f"nothing saved; {part['evaluations']} designs evaluated, best "
                          f"worst response so far x = {best:.4g}" if math.isfinite(best) else
                          f"nothing saved; {part['evaluations']} designs evaluated")
        raise
    result["file"] = str(design)
    if as_json:
        print_json("optimize", result)
        return
    _print(problem, result)


def _print(problem, r: dict[str, Any]) -> None:
    console = make_console()
    t = Table(title=f"Absorber optimisation of {r['file']}", title_justify="left")
    t.add_column("", style="bold")
    t.add_column("start")
    t.add_column("optimum")
    t.add_column("bounds")
    for v in problem.variables:
        s, o = r["start"]["variables"][v.name], r["optimum"]["variables"][v.name]
        t.add_row(v.name, _value(s["value"], unit=s["unit"]), _value(o["value"], unit=o["unit"]),
                  f"{v.show(v.lower):.4g} – {v.show(v.upper):.4g}"
                  + (f" {v.unit}" if v.unit else ""))
    t.add_row("worst response", _response(r["start"]), _response(r["optimum"]), "")
    t.add_row("absorber mass", _value(r["start"]["absorber_mass_g"], unit="g"),
              _value(r["optimum"]["absorber_mass_g"], unit="g"), "")
    t.add_row("absorber travel", _value(r["start"]["absorber_travel_mm"], unit="mm"),
              _value(r["optimum"]["absorber_travel_mm"], unit="mm"), "")
    iv = r["optimum"]["impact_velocity_unit"]
    t.add_row("impact velocity", _value(r["start"]["impact_velocity"], unit=iv),
              _value(r["optimum"]["impact_velocity"], unit=iv), "")
    t.add_row("locked blade", f"x = {r['locked_x_start']:.4g}", f"x = {r['locked_x']:.4g}", "")
    print_table(console, t)
    console.print(f"improvement: {r['improvement_over_start']:.3g}× over the starting design, "
                  f"{r['improvement_over_locked']:.3g}× over the locked blade "
                  f"({r['evaluations']} designs, {r['orbit_solves']} orbit solves)",
                  soft_wrap=True)
    if not r["feasible"]:
        console.print("[bold red]no design within the bounds meets the constraints[/]")
    v = r["verification"]
    if v is None:
        console.print("not verified by simulation (--no-verify)")
    else:
        word = "CONFIRMED" if v["confirmed"] else "NOT CONFIRMED"
        orbit = v["started_on_orbit"]
        where = (f"; sweeps up and down {v['worst_x_sweeps']:.4g}, started on the predicted "
                 f"orbit at σ = {orbit['sigma']:.5g} {orbit['x_simulated']:.4g}"
                 if orbit else "")
        console.print(f"verification by simulation: {word} — simulated worst x = "
                      f"{v['worst_x_simulated']:.4g} against predicted "
                      f"{r['optimum']['worst_x']:.4g} ({100 * v['relative_difference']:.2g} %, "
                      f"tolerance {100 * v['tolerance']:.2g} %){where}; sweep status "
                      f"{', '.join(v['status'])}", soft_wrap=True)
    if r["pareto"]:
        pt = Table(title=f"Pareto front: worst response vs {r['objectives'][1]}",
                   title_justify="left")
        for c in ("point", r["objectives"][1], "worst response", *[v.name for v in
                                                                  problem.variables],
                  "simulated"):
            pt.add_column(c)
        for i, row in enumerate(r["pareto"]):
            sec = (_value(row["absorber_mass_g"], unit="g") if r["objectives"][1] ==
                   "absorber_mass" else _value(row["impact_velocity"],
                                               unit=row["impact_velocity_unit"]))
            ver = row.get("verification")
            pt.add_row(str(i + 1), sec, _response(row),
                       *[_value(row["variables"][v.name]["value"],
                                unit=row["variables"][v.name]["unit"])
                         for v in problem.variables],
                       "—" if ver is None else f"x = {ver['worst_x_simulated']:.4g} ("
                       + ("confirmed" if ver["confirmed"] else "not confirmed") + ")")
        print_table(console, pt)
