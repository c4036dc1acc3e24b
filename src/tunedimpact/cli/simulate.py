"""``tunedimpact simulate``: one exact event-driven run, its impact log, plots and netCDF."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from ._app import UserError, app
from ._common import (
    parameters_from_cli,
    sigma_from_cli,
    with_parameter_options,
)

_PLOTS = ("phase", "time", "poincare")


@app.command("simulate")
@with_parameter_options
def simulate_command(
    inputs: dict | None = None,
    sigma: Annotated[
        str, typer.Option("--sigma", help="Rotor speed: σ, or with a unit ('900rpm').")
    ] = "0.33",
    impacts: Annotated[int, typer.Option("--impacts", help="Maximum number of impacts.")] = 10_000,
    t_end: Annotated[
        float | None, typer.Option("--t-end", help="End time τ (default: impacts decide).")
    ] = None,
    transient: Annotated[
        int, typer.Option("--transient", help="Impacts run first and discarded.")
    ] = 0,
    initial: Annotated[
        str, typer.Option("--initial", help="Initial state 'x,y,xdot,ydot' (|y| ≤ 1).")
    ] = "0,0,0,0",
    stick_velocity: Annotated[
        float, typer.Option("--stick-velocity", help="Rebound speed ending chatter in sticking.")
    ] = 1e-6,
    dense_dt: Annotated[
        float | None, typer.Option("--dense-dt", help="Store the trajectory every Δτ.")
    ] = None,
    plot: Annotated[
        str | None, typer.Option("--plot", help="Plot: phase, time or poincare.")
    ] = None,
    png: Annotated[Path, typer.Option("--png", help="PNG path for --plot.")] = Path(
        "simulation.png"
    ),
    out: Annotated[Path | None, typer.Option("--out", help="Write the run (netCDF).")] = None,
) -> None:
    """Simulate the absorber exactly (impacts, chatter, sticking) and summarise the run."""
    from ..simulate import simulate

    params, phys = parameters_from_cli(**inputs)
    sig = sigma_from_cli([sigma], phys, option="--sigma")
    s = float(sig[0])
    if plot is not None and plot not in _PLOTS:
        raise UserError(f"--plot {plot!r}: must be one of {', '.join(_PLOTS)}")
    if plot is not None and png.suffix.lower() not in (".png", ".pdf", ".svg"):
        raise UserError(f"--png = {str(png)!r}: must end in .png, .pdf or .svg")
    try:
        state = [float(v) for v in initial.split(",")]
    except ValueError:
        raise UserError(f"--initial {initial!r}: give four numbers 'x,y,xdot,ydot'") from None
    if impacts < 1:
        raise UserError(f"--impacts {impacts}: must be ≥ 1")
    if transient < 0:
        raise UserError(f"--transient {transient}: must be ≥ 0")
    if plot in ("time", "phase") and dense_dt is None:
        dense_dt = 2.0 * math.pi / (params.order * s) / 100.0
    t_stop = np.inf if t_end is None else t_end
    console = Console(stderr=True)
    t0 = 0.0
    if transient:
        warm = simulate(params, s, state, t_end=t_stop, max_impacts=transient,
                        stick_velocity=stick_velocity)
        state, t0 = warm.final_state, warm.t_final
        if not t0 < t_stop:
            raise UserError("--t-end is reached during the transient; increase it")
    total = impacts
    with Progress(
        TextColumn("simulating"), BarColumn(), TextColumn("{task.completed}/{task.total} impacts"),
        TimeElapsedColumn(), console=console, transient=True, disable=total < 200_000,
    ) as bar:
        task = bar.add_task("run", total=total)

        def report(n: int, t: float) -> None:
            bar.update(task, completed=n)

        run = simulate(params, s, state, t0=t0, t_end=t_stop, max_impacts=impacts,
                       stick_velocity=stick_velocity, dense_dt=dense_dt, progress=report,
                       chunk=20_000)
    table = Table(title=f"simulation at σ = {s:g}")
    table.add_column("quantity")
    table.add_column("value", justify="right")
    table.add_row("status", run.status.name)
    table.add_row("impacts", str(run.n_impacts))
    table.add_row("τ range", f"{run.t0:.6g} … {run.t_final:.6g}")
    table.add_row("sticking intervals", str(run.sticking_intervals.shape[0]))
    if run.n_impacts:
        table.add_row("max |x| at impact", f"{np.max(np.abs(run.x)):.6g}")
        table.add_row("max |ẏ| before impact", f"{np.max(np.abs(run.ydot_before)):.6g}")
    out_console = Console()
    out_console.print(table)
    out_console.print(run.message)
    if out is not None:
        from ..figures import write_dataset

        write_dataset(run.to_dataset(), out)
        out_console.print(f"wrote {out}")
    if plot is not None:
        _plot(run, plot, png)
        out_console.print(f"wrote {png}")


def _plot(run, kind: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 4.0), layout="constrained")
    if kind == "phase":
        ax.plot(run.dense_state[:, 1], run.dense_state[:, 3], lw=0.6)
        ax.set_xlabel("y")
        ax.set_ylabel("ẏ")
    elif kind == "time":
        ax.plot(run.dense_time, run.dense_state[:, 0], lw=0.6)
        ax.set_xlabel("τ")
        ax.set_ylabel("x")
    else:
        sec = run.poincare()
        ax.plot(sec["x"], sec["xdot_after"], ".", ms=1.5)
        ax.set_xlabel("x")
        ax.set_ylabel("ẋ")
        ax.set_title("impacts at y = +1")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=150)
    plt.close(fig)
