"""``tunedimpact orbits``: symmetric impacting orbits over a σ range and their bifurcations."""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.table import Table

from .. import budget
from ._app import UserError, app
from ._common import (
    JsonOpt,
    make_console,
    parameters_from_cli,
    print_json,
    print_table,
    with_parameter_options,
)
from ._common import json_number as _num


@app.command("orbits")
@with_parameter_options
def orbits_command(
    inputs: dict | None = None,
    sigma_min: Annotated[float, typer.Option("--sigma-min", help="Lowest σ.")] = 0.30,
    sigma_max: Annotated[float, typer.Option("--sigma-max", help="Highest σ.")] = 0.40,
    points: Annotated[
        int, typer.Option("--points", help=f"σ grid points, 2 to {budget.MAX_ORBIT_POINTS}.")
    ] = 2000,
    period: Annotated[
        int, typer.Option("--period", help="N (odd, 1 to "
                          f"{budget.MAX_ORBIT_PERIOD}): flights of N·T/2.")
    ] = 1,
    rows: Annotated[
        int, typer.Option("--rows", help="Rows of the orbit table shown, 1 to "
                          f"{budget.MAX_TABLE_ROWS}.")
    ] = 15,
    out: Annotated[Path | None, typer.Option("--out", help="Write the curve (netCDF).")] = None,
    plot: Annotated[Path | None, typer.Option("--plot", help="Write a Fig. 8 style PNG.")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Symmetric impacting orbits on a σ grid (Section 4) and the located bifurcations.

    Parameters come from --design and/or the options (default: the paper's Fig. 8 set with
    e = 0.8, f = 0.005). The table shows, at evenly spaced σ, each root of the matching
    conditions with its impact state, peak |x|, non-penetration and stability; the second
    table lists grazings, folds and stability changes located to ~1e-12 in σ.
    """
    from ..analysis.orbits import bifurcations_dataset, locate_bifurcations, response_curve
    from ..figures import write_dataset

    params, _design = parameters_from_cli(**inputs)
    from ..structures.parameters import check_sigma

    check_sigma([sigma_min], positive=True, name="--sigma-min")
    check_sigma([sigma_max], positive=True, name="--sigma-max")
    if not (0 < sigma_min < sigma_max) or not math.isfinite(sigma_max):
        raise UserError(f"--sigma-min/--sigma-max: need 0 < min < max (got {sigma_min}, "
                        f"{sigma_max})")
    budget.check_size("--points", points, 2, budget.MAX_ORBIT_POINTS)
    budget.check_size("--rows", rows, 1, budget.MAX_TABLE_ROWS)
    budget.check_size("--period", period, 1, budget.MAX_ORBIT_PERIOD)
    if period % 2 == 0:
        raise UserError(f"--period = {period} is not valid: must be odd (1, 3, 5, ...)")
    budget.check_plan(
        budget.Plan("orbits", f"symmetric orbits at {budget.count(points)} σ points (N = "
                    f"{period})", budget.BYTES_PER_ORBIT_POINT * points,
                    f"{budget.BYTES_PER_ORBIT_POINT} B × {points} σ points",
                    large=points * period > 200_000),
        lambda line: print(line, file=sys.stderr))
    from ..outputs import check_file

    if out is not None:
        check_file(out, "--out", "netcdf")
    if plot is not None:
        check_file(plot, "--plot", "image")
    sig = np.linspace(sigma_min, sigma_max, points)
    ds = response_curve(params, sig, period=period)
    recs = locate_bifurcations(params, sig, period=period, curve=ds)
    if out is not None:
        ev = bifurcations_dataset(recs)
        full = ds.copy()
        for name in ("kind", "sigma", "branch"):
            full[f"event_{name}"] = ev[name]
        write_dataset(full, out)
    if plot is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from ..figures.orbits import plot_fig8

        full = ds.copy()
        ev = bifurcations_dataset(recs)
        for name in ("kind", "sigma", "branch"):
            full[f"event_{name}"] = ev[name]
        fig = plot_fig8(full)  # its title names N and the parameters
        from ..figures import save_figure

        save_figure(fig, plot, dpi=150, bbox_inches=None)
        plt.close(fig)
    pick = np.unique(np.linspace(0, points - 1, max(1, min(rows, points))).round().astype(int))
    orbit_rows = []
    for i in pick:
        for br in range(ds.sizes["branch"]):
            if not ds["exists"].values[i, br]:
                continue
            orbit_rows.append({
                "sigma": float(sig[i]), "branch": br,
                "phase": _num(ds["phase"].values[i, br]), "x0": _num(ds["x0"].values[i, br]),
                "xdot0": _num(ds["xdot0"].values[i, br]),
                "ydot0": _num(ds["ydot0"].values[i, br]),
                "peak_x": _num(ds["peak_x"].values[i, br]),
                "physical": bool(ds["physical"].values[i, br]),
                "stable": bool(ds["stable"].values[i, br]),
                "neutral": bool(ds["neutral"].values[i, br]),
                "stability": ("stable" if ds["stable"].values[i, br] else
                              "neutral" if ds["neutral"].values[i, br] else "unstable"),
                "max_multiplier": _num(ds["max_multiplier"].values[i, br]),
            })
    bif_rows = [{"kind": r["kind"], "sigma": r["sigma"], "branch": r["branch"],
                 "residual": r["residual"], "note": r["note"]} for r in recs]
    if as_json:
        print_json("orbits", {"parameters": params.to_attrs(), "period": period,
                              "points": points, "orbits": orbit_rows,
                              "bifurcations": bif_rows, "out": str(out) if out else None,
                              "plot": str(plot) if plot else None}, [out, plot])
        return
    console = make_console()
    t = Table(title=f"Symmetric orbits (N={period}, {points} σ points; every "
                    f"{max(1, points // max(1, rows))}th shown)")
    for col in ("σ", "branch", "nστ₀", "x₀", "ẋ₀", "ẏ₀", "peak |x|", "physical", "stability",
                "max|μ|"):
        # fold, not ellipsis: a narrow terminal wraps a number over lines but never hides digits
        t.add_column(col, justify="right", overflow="fold")
    fmt = lambda v, f=".4g": "—" if v is None else format(v, f)
    for r in orbit_rows:
        t.add_row(f"{r['sigma']:.5f}", str(r["branch"]), fmt(r["phase"], ".4f"), fmt(r["x0"]),
                  fmt(r["xdot0"]), fmt(r["ydot0"]), fmt(r["peak_x"]),
                  "yes" if r["physical"] else "no", r["stability"],
                  fmt(r["max_multiplier"], ".4f"))
    print_table(console, t)
    b = Table(title="Located bifurcations")
    for col in ("kind", "σ", "branch", "residual", "note"):
        b.add_column(col)
    for r in bif_rows:
        b.add_row(r["kind"], f"{r['sigma']:.12f}", str(r["branch"]), f"{r['residual']:.1e}",
                  r["note"])
    print_table(console, b)
    if out is not None:
        console.print(f"wrote {out}")
    if plot is not None:
        console.print(f"wrote {plot}")
