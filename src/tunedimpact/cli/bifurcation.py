"""``tunedimpact bifurcation``: simulated bifurcation diagram over a σ range, up and down."""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.console import Console

from .. import budget
from ._app import UserError, app
from ._common import (
    JsonOpt,
    lazy_progress,
    parameters_from_cli,
    print_json,
    with_parameter_options,
)


@app.command("bifurcation")
@with_parameter_options
def bifurcation_command(
    sigma_min: Annotated[float, typer.Option("--sigma-min", help="Lowest rotor speed σ.")],
    sigma_max: Annotated[float, typer.Option("--sigma-max", help="Highest rotor speed σ.")],
    points: Annotated[
        int, typer.Option("--points", help=f"σ grid points, 1 to {budget.MAX_BIFURCATION_POINTS}.")
    ] = 101,
    direction: Annotated[
        str, typer.Option("--direction", help="Sweep direction: up, down or both.")
    ] = "both",
    transient: Annotated[
        int, typer.Option("--transient", help="Impacts discarded at each σ, 0 to "
                          f"{budget.MAX_TRANSIENT_IMPACTS}.")
    ] = 2000,
    record: Annotated[
        int, typer.Option("--record", help="Impacts recorded at each σ, 3 to "
                          f"{budget.MAX_RECORD_IMPACTS}.")
    ] = 200,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Write the diagram (netCDF, .nc).")
    ] = None,
    plot: Annotated[
        Path | None, typer.Option("--plot", help="Write a plot of the diagram (PNG/PDF).")
    ] = None,
    no_lyapunov: Annotated[
        bool, typer.Option("--no-lyapunov", help="Skip the Lyapunov exponent.")
    ] = False,
    as_json: JsonOpt = False,
    inputs: dict | None = None,
) -> None:
    """Simulate σ sweeps and record the Poincaré points (x at impacts at y = +1).

    The state is carried from one σ to the next, so hysteresis shows as a difference between
    the up and down sweeps; chatter, sticking and the largest Lyapunov exponent of the impact
    map are reported per σ.
    """
    from ..analysis.sweeps import bifurcation_diagram
    from ..figures import write_dataset

    budget.check_size("--points", points, 1, budget.MAX_BIFURCATION_POINTS)
    budget.check_size("--transient", transient, 0, budget.MAX_TRANSIENT_IMPACTS)
    budget.check_size("--record", record, 3, budget.MAX_RECORD_IMPACTS)
    if direction not in ("up", "down", "both"):
        raise UserError(f"--direction = {direction!r} is not valid: must be up, down or both")
    from ..structures.parameters import check_sigma

    check_sigma([sigma_min], positive=True, name="--sigma-min")
    check_sigma([sigma_max], positive=True, name="--sigma-max")
    if not 0 < sigma_min <= sigma_max:
        raise UserError(f"--sigma-min/--sigma-max = {sigma_min}/{sigma_max}: need "
                        "0 < sigma-min <= sigma-max")
    if points > 1 and sigma_min == sigma_max:
        raise UserError("--sigma-min = --sigma-max: use --points 1 for a single speed")
    params, _design = parameters_from_cli(**inputs)
    from ..outputs import check_file

    if out is not None:
        check_file(out, "--out", "netcdf")
    if plot is not None:
        check_file(plot, "--plot", "image")
    sigma = np.linspace(sigma_min, sigma_max, points)
    console = Console(stderr=True)
    # Each sweep carries its state through σ, so a whole sweep is the unit of progress.
    nsweeps = 2 if direction == "both" else 1
    budget.check_plan(_plan(nsweeps, points, transient, record),
                      lambda line: print(line, file=sys.stderr))
    t0 = time.perf_counter()
    with lazy_progress("bifurcation sweeps", nsweeps, console) as progress:
        ds = bifurcation_diagram(
            params, sigma, direction, transient, record, lyapunov=not no_lyapunov,
            progress=progress,
        )
    elapsed = time.perf_counter() - t0
    impacts = int(ds["impacts"].sum())
    console.print(f"{impacts} impacts in {elapsed:.1f} s ({impacts / max(elapsed, 1e-9):.0f}/s, "
                  "including one-time JIT compilation); "
                  f"chatter at {int(ds['chatter'].sum())}, sticking at "
                  f"{int(ds['sticking'].sum())} of {ds.sizes['sweep'] * ds.sizes['sigma']} "
                  "speeds")
    if out is not None:
        write_dataset(ds, out)
        console.print(f"wrote {out}")
    if plot is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from ..figures import save_figure
        from ..figures.studies import plot_bifurcation_diagram

        fig = plot_bifurcation_diagram(ds)
        save_figure(fig, plot, dpi=150, bbox_inches="tight")
        plt.close(fig)
        console.print(f"wrote {plot}")
    if as_json:
        print_json("bifurcation", _summary(ds, params, direction, transient, record, elapsed),
                   [out, plot])
    elif out is None and plot is None:
        console.print("(nothing written: give --out and/or --plot)")


def _plan(nsweeps: int, points: int, transient: int, record: int) -> budget.Plan:
    """Impacts to simulate and memory: the Poincaré arrays of all sweeps plus one σ's run."""
    impacts = nsweeps * points * (transient + record)
    poincare = budget.BYTES_PER_POINCARE_POINT * nsweeps * points * record
    run = (budget.BYTES_PER_TRANSIENT_IMPACT * transient
           + budget.BYTES_PER_RECORDED_IMPACT * record)
    return budget.Plan(
        "bifurcation",
        f"{nsweeps} sweep(s) × {points} σ × ({transient} + {record}) impacts = "
        f"{budget.count(impacts)} impacts",
        poincare + run,
        f"{budget.BYTES_PER_POINCARE_POINT} B × {nsweeps} × {points} × {record} Poincaré "
        f"points + {budget.BYTES_PER_TRANSIENT_IMPACT} B × {transient} + "
        f"{budget.BYTES_PER_RECORDED_IMPACT} B × {record} for one σ's run",
        large=impacts > 1_000_000,
    )


def _summary(ds, params, direction: str, transient: int, record: int, elapsed: float) -> dict:
    """The ``--json`` result: counts and, per sweep and σ, the diagram's summary columns."""

    def col(name: str, sweep: int) -> list:
        return [_finite(v) for v in ds[name].values[sweep]]

    return {
        "parameters": params.to_attrs(),
        "direction": direction,
        "transient_impacts": transient,
        "record_impacts": record,
        "sigma": [float(s) for s in ds["sigma"].values],
        "impacts": int(ds["impacts"].sum()),
        "elapsed_s": round(elapsed, 3),
        "speeds": int(ds.sizes["sweep"] * ds.sizes["sigma"]),
        "chatter_speeds": int(ds["chatter"].sum()),
        "sticking_speeds": int(ds["sticking"].sum()),
        "sweeps": {
            str(name): {key: col(key, i) for key in
                        ("n_points", "x_spread", "peak_x", "lyapunov", "chatter", "sticking")}
            for i, name in enumerate(ds["sweep"].values)
        },
    }


def _finite(v) -> float | int | None:
    """A JSON number (NaN and ±inf become null); integer-valued arrays stay integers."""
    if isinstance(v, np.integer | np.bool_):
        return int(v)
    v = float(v)
    return v if math.isfinite(v) else None
