"""``tunedimpact simulate``: one exact event-driven run, its impact log, plots and netCDF."""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.console import Console
from rich.progress import (
    BarColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table

from .. import budget
from ._app import UserError, app
from ._common import (
    JsonOpt,
    inputs_from_cli,
    make_console,
    print_json,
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
    impacts: Annotated[
        int, typer.Option("--impacts", help="Maximum number of impacts, 1 to "
                          f"{budget.MAX_SIMULATION_IMPACTS} (each is kept in the log).")
    ] = 10_000,
    t_end: Annotated[
        float | None, typer.Option("--t-end", help="End time τ > 0, finite (default: impacts "
                                   "decide).")
    ] = None,
    transient: Annotated[
        int, typer.Option("--transient", help="Impacts run first and discarded, 0 to "
                          f"{budget.MAX_TRANSIENT_IMPACTS}.")
    ] = 0,
    initial: Annotated[
        str, typer.Option("--initial", help="Initial state 'x,y,xdot,ydot' (|y| ≤ 1).")
    ] = "0,0,0,0",
    stick_velocity: Annotated[
        float, typer.Option("--stick-velocity", help="Rebound speed ≥ 0 ending chatter in "
                            "sticking.")
    ] = 1e-6,
    dense_dt: Annotated[
        float | None, typer.Option("--dense-dt", help="Store the trajectory every Δτ > 0 (at "
                                   f"most {budget.MAX_DENSE_SAMPLES} samples).")
    ] = None,
    plot: Annotated[
        str | None, typer.Option("--plot", help="Plot: phase, time or poincare.")
    ] = None,
    png: Annotated[Path, typer.Option("--png", help="PNG path for --plot.")] = Path(
        "simulation.png"
    ),
    out: Annotated[Path | None, typer.Option("--out", help="Write the run (netCDF).")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Simulate the absorber exactly (impacts, chatter, sticking) and summarise the run."""
    from ..engine.simulate import simulate

    loaded = inputs_from_cli(**inputs, flexible=True)
    if loaded.blade is not None:  # a flexible blade's design file
        if plot is not None or dense_dt is not None:
            raise UserError(f"--{'plot' if plot is not None else 'dense-dt'}: not available "
                            "for a flexible blade; write the run with --out")
        from ..outputs import check_file
        from ._flexible import simulate as flexible_simulate

        budget.check_size("--impacts", impacts, 1, budget.MAX_SIMULATION_IMPACTS)
        budget.check_size("--transient", transient, 0, budget.MAX_TRANSIENT_IMPACTS)
        if t_end is not None and not (math.isfinite(t_end) and t_end > 0):
            raise UserError(f"--t-end = {t_end} is out of range: must be finite and > 0")
        if not (math.isfinite(stick_velocity) and stick_velocity >= 0):
            raise UserError(f"--stick-velocity = {stick_velocity} is out of range: must be "
                            "finite and >= 0")
        if out is not None:
            check_file(out, "--out", "netcdf")
        flexible_simulate(loaded, sigma=sigma, impacts=impacts, t_end=t_end,
                          transient=transient, initial=initial, stick_velocity=stick_velocity,
                          out=out, as_json=as_json)
        return
    params, phys = loaded.parameters, loaded.design
    sig = sigma_from_cli([sigma], phys, option="--sigma")
    s = float(sig[0])
    if plot is not None and plot not in _PLOTS:
        raise UserError(f"--plot {plot!r}: must be one of {', '.join(_PLOTS)}")
    from ..outputs import check_file

    # every output path is checked before the run, not after it
    if plot is not None:
        check_file(png, "--png", "image")
    if out is not None:
        check_file(out, "--out", "netcdf")
    try:
        state = [float(v) for v in initial.split(",")]
    except ValueError:
        raise UserError(f"--initial {initial!r}: give four numbers 'x,y,xdot,ydot'") from None
    budget.check_size("--impacts", impacts, 1, budget.MAX_SIMULATION_IMPACTS)
    budget.check_size("--transient", transient, 0, budget.MAX_TRANSIENT_IMPACTS)
    if t_end is not None and not (math.isfinite(t_end) and t_end > 0):
        raise UserError(f"--t-end = {t_end} is out of range: must be finite and > 0")
    if not (math.isfinite(stick_velocity) and stick_velocity >= 0):
        raise UserError(f"--stick-velocity = {stick_velocity} is out of range: must be finite "
                        "and >= 0")
    if dense_dt is not None and not (math.isfinite(dense_dt) and dense_dt > 0):
        raise UserError(f"--dense-dt = {dense_dt} is out of range: must be finite and > 0")
    if not s > 0:
        raise UserError(f"--sigma = {sigma!r} is out of range: must be > 0")
    default_dt = plot in ("time", "phase") and dense_dt is None
    if default_dt:
        dense_dt = 2.0 * math.pi / (params.order * s) / 100.0
    budget.check_plan(_plan(params, s, impacts, transient, t_end, dense_dt, default_dt,
                            out is not None), lambda line: print(line, file=sys.stderr))
    t_stop = np.inf if t_end is None else t_end
    console = Console(stderr=True)
    t0 = 0.0
    if transient:
        warm = simulate(params, s, state, t_end=t_stop, max_impacts=transient,
                        stick_velocity=stick_velocity)
        state, t0 = warm.final_state, warm.t_final
        del warm  # its impact log is not needed: the estimate counts one run's log at a time
        if not t0 < t_stop:
            raise UserError("--t-end is reached during the transient; increase it")
    total = impacts
    with Progress(
        TextColumn("simulating"), BarColumn(), TextColumn("{task.completed}/{task.total} impacts"),
        TimeElapsedColumn(), TimeRemainingColumn(), console=console, transient=True,
        # off a terminal the bar is never drawn, only a blank line left where it was
        disable=total < 200_000 or not console.is_terminal,
    ) as bar:
        task = bar.add_task("run", total=total)

        def report(n: int, t: float) -> None:
            bar.update(task, completed=n)

        run = simulate(params, s, state, t0=t0, t_end=t_stop, max_impacts=impacts,
                       stick_velocity=stick_velocity, dense_dt=dense_dt, progress=report,
                       chunk=20_000)
    if as_json:
        if out is not None:
            from ..figures import write_dataset

            write_dataset(run.to_dataset(), out)
        if plot is not None:
            _plot(run, plot, png)
        print_json("simulate", _summary(run, params, s, transient), [out, png if plot else None])
        return
    table = Table(title=f"simulation at σ={s:g}")
    table.add_column("quantity")
    table.add_column("value", justify="right")
    table.add_row("status", run.status.name)
    table.add_row("impacts", str(run.n_impacts))
    table.add_row("τ range", f"{run.t0:.6g} … {run.t_final:.6g}")
    table.add_row("sticking intervals", str(run.sticking_intervals.shape[0]))
    if run.n_impacts:
        table.add_row("max |x| at impact", f"{np.max(np.abs(run.x)):.6g}")
        table.add_row("max |ẏ| before impact", f"{np.max(np.abs(run.ydot_before)):.6g}")
    out_console = make_console()
    out_console.print(table)
    out_console.print(run.message)
    if out is not None:
        from ..figures import write_dataset

        write_dataset(run.to_dataset(), out)
        out_console.print(f"wrote {out}")
    if plot is not None:
        _plot(run, plot, png)
        out_console.print(f"wrote {png}")


def _plan(params, s: float, impacts: int, transient: int, t_end: float | None,
          dense_dt: float | None, default_dt: bool, write: bool) -> budget.Plan:
    """The run's impacts, dense samples and memory; too many samples are refused here.

    The impact log is bounded by ``impacts`` (the transient's log is freed before the run).
    The dense samples are exact with ``--t-end`` (τ span ≤ t_end); without it the τ span is
    estimated as one impact per half forcing period, T/2 = π/(nσ), of the recorded run.
    """
    how = [f"{budget.BYTES_PER_IMPACT} B × {max(impacts, transient)} impacts"]
    memory = budget.BYTES_PER_IMPACT * max(impacts, transient)
    if write:
        memory += budget.BYTES_PER_IMPACT_OUT * impacts
        how.append(f"{budget.BYTES_PER_IMPACT_OUT} B × {impacts} for --out")
    work = f"up to {budget.count(impacts)} impacts" + (
        f" after {budget.count(transient)} transient ones" if transient else "")
    samples = 0
    if dense_dt is not None:
        if t_end is not None:
            span, basis = t_end, f"τ span ≤ --t-end = {t_end:g}"
        else:
            span = impacts * math.pi / (params.order * s)
            basis = (f"τ span ≈ {impacts} impacts × T/2 = {span:.4g} without --t-end, one "
                     "impact per half forcing period")
        samples = math.floor(span / dense_dt) + 1
        what = ("--plot's default Δτ = T/100" if default_dt else "--dense-dt")
        if samples > budget.MAX_DENSE_SAMPLES:
            raise UserError(
                f"{what} = {dense_dt:.6g} gives about {budget.count(samples)} trajectory "
                f"samples ({basis}): at most {budget.count(budget.MAX_DENSE_SAMPLES)}; give a "
                "larger --dense-dt, fewer --impacts or a shorter --t-end")
        per = budget.BYTES_PER_SAMPLE + (40 if write else 0)
        memory += per * samples
        how.append(f"{per} B × {samples} dense samples")
        work += f", {budget.count(samples)} trajectory samples"
    return budget.Plan("simulate", work, memory, " + ".join(how),
                       large=impacts + transient > 2_000_000 or samples > 5_000_000)


def _summary(run, params, s: float, transient: int) -> dict:
    """The ``--json`` result of a run."""
    n = run.n_impacts
    return {
        "parameters": params.to_attrs(),
        "sigma": s,
        "run_status": run.status.name,
        "message": run.message,
        "transient_impacts": transient,
        "impacts": int(n),
        "t0": float(run.t0),
        "t_final": float(run.t_final),
        "sticking_intervals": int(run.sticking_intervals.shape[0]),
        "max_abs_x_at_impact": float(np.max(np.abs(run.x))) if n else None,
        "max_abs_ydot_before_impact": float(np.max(np.abs(run.ydot_before))) if n else None,
        "dense_samples": 0 if run.dense_time is None else int(run.dense_time.size),
    }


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
    from ..figures import save_figure

    save_figure(fig, path, dpi=150, bbox_inches=None)
    plt.close(fig)
