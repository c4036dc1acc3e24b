"""``tunedimpact bifurcation``: simulated bifurcation diagram over a σ range, up and down."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.console import Console

from ._app import UserError, app
from ._common import (
    lazy_progress,
    parameters_from_cli,
    with_parameter_options,
)


@app.command("bifurcation")
@with_parameter_options
def bifurcation_command(
    sigma_min: Annotated[float, typer.Option("--sigma-min", help="Lowest rotor speed σ.")],
    sigma_max: Annotated[float, typer.Option("--sigma-max", help="Highest rotor speed σ.")],
    points: Annotated[int, typer.Option("--points", help="σ grid points (≥ 1).")] = 101,
    direction: Annotated[
        str, typer.Option("--direction", help="Sweep direction: up, down or both.")
    ] = "both",
    transient: Annotated[
        int, typer.Option("--transient", help="Impacts discarded at each σ.")
    ] = 2000,
    record: Annotated[int, typer.Option("--record", help="Impacts recorded at each σ.")] = 200,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Write the diagram (netCDF, .nc).")
    ] = None,
    plot: Annotated[
        Path | None, typer.Option("--plot", help="Write a plot of the diagram (PNG/PDF).")
    ] = None,
    no_lyapunov: Annotated[
        bool, typer.Option("--no-lyapunov", help="Skip the Lyapunov exponent.")
    ] = False,
    inputs: dict | None = None,
) -> None:
    """Simulate σ sweeps and record the Poincaré points (x at impacts at y = +1).

    The state is carried from one σ to the next, so hysteresis shows as a difference between
    the up and down sweeps; chatter, sticking and the largest Lyapunov exponent of the impact
    map are reported per σ.
    """
    from ..figures import write_dataset
    from ..sweeps import bifurcation_diagram

    if points < 1:
        raise UserError(f"--points = {points} is out of range: must be >= 1")
    from ..model import check_sigma

    check_sigma([sigma_min], positive=True, name="--sigma-min")
    check_sigma([sigma_max], positive=True, name="--sigma-max")
    if not 0 < sigma_min <= sigma_max:
        raise UserError(f"--sigma-min/--sigma-max = {sigma_min}/{sigma_max}: need "
                        "0 < sigma-min <= sigma-max")
    if points > 1 and sigma_min == sigma_max:
        raise UserError("--sigma-min = --sigma-max: use --points 1 for a single speed")
    params, _design = parameters_from_cli(**inputs)
    sigma = np.linspace(sigma_min, sigma_max, points)
    console = Console(stderr=True)
    t0 = time.perf_counter()
    # Each sweep carries its state through σ, so a whole sweep is the unit of progress.
    nsweeps = 2 if direction == "both" else 1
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

        from ..figures.studies import plot_bifurcation_diagram

        fig = plot_bifurcation_diagram(ds)
        plot.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(plot, dpi=150, bbox_inches="tight")
        plt.close(fig)
        console.print(f"wrote {plot}")
    if out is None and plot is None:
        console.print("(nothing written: give --out and/or --plot)")
