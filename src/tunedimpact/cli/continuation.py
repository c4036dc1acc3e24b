"""``tunedimpact continue``: pseudo-arclength continuation of symmetric orbits and of their
bifurcations (grazing, fold, symmetry-breaking curves) in one or two parameters."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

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

_MAX_POINTS = 100_000


def _setting(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` of ``--set``: numbers as float, true/false as bool, else the string."""
    if "=" not in text:
        raise UserError(f"--set = {text!r} is not valid: must be KEY=VALUE (e.g. stop=0.5)")
    key, raw = (part.strip() for part in text.split("=", 1))
    if not key:
        raise UserError(f"--set = {text!r} is not valid: must be KEY=VALUE with a key")
    low = raw.lower()
    if low in ("true", "false"):
        return key, low == "true"
    try:
        return key, float(raw)
    except ValueError:
        return key, raw


@app.command("continue", short_help="Continue symmetric impacting orbits through folds, or a bifurcation point in two parameters.")
@with_parameter_options
def continue_command(
    inputs: dict | None = None,
    parameter: Annotated[str, typer.Option(
        "--parameter", "-p", help="Continued parameter: sigma, force, restitution, tuning, "
        "mass_ratio, zeta1, … (for --structure, its numeric parameters).")] = "sigma",
    start: Annotated[float, typer.Option("--start", help="Its value where the branch starts "
                                         "(within --min/--max).")] = 0.30,
    low: Annotated[float, typer.Option("--min", help="Lowest value of the parameter.")] = 0.30,
    high: Annotated[float, typer.Option("--max", help="Highest value of the parameter.")] = 0.40,
    sigma: Annotated[float | None, typer.Option(
        "--sigma", help="Fixed rotor speed σ when the parameter (or --second) is not sigma.")
    ] = None,
    branch: Annotated[int, typer.Option("--branch", help="Root at the start: 0 (larger "
                                        "impact speed) or 1.")] = 0,
    period: Annotated[int, typer.Option("--period", help="N (odd): flights of N·T/2.")] = 1,
    down: Annotated[bool, typer.Option("--down", help="First step towards lower values.")
                    ] = False,
    max_points: Annotated[int, typer.Option(
        "--max-points", help=f"Most branch points, 2 to {_MAX_POINTS}.")] = 2000,
    step: Annotated[float | None, typer.Option(
        "--step", help="First arclength step (scaled), 1e-9 to 1 (default 1e-3).")] = None,
    curve: Annotated[str | None, typer.Option(
        "--curve", help="Continue this codimension-one point in two parameters (--parameter "
        "and --second): grazing_saddle_node, grazing_loop, fold, symmetry_breaking, "
        "period_doubling or neimark_sacker.")
    ] = None,
    second: Annotated[str, typer.Option("--second", help="Second parameter of --curve.")
                      ] = "force",
    second_start: Annotated[float | None, typer.Option(
        "--second-start", help="Its value where the point is first located (default: the "
        "system's).")] = None,
    second_min: Annotated[float | None, typer.Option("--second-min",
                                                     help="Lowest value of --second.")] = None,
    second_max: Annotated[float | None, typer.Option("--second-max",
                                                     help="Highest value of --second.")] = None,
    structure: Annotated[str | None, typer.Option(
        "--structure", help="A structure builder (see `tunedimpact structures`) instead of "
        "the paper's parameters.")] = None,
    settings: Annotated[list[str] | None, typer.Option(
        "--set", help="KEY=VALUE parameter of --structure (repeat).")] = None,
    out: Annotated[Path | None, typer.Option("--out", help="Write the branch (netCDF).")] = None,
    plot: Annotated[Path | None, typer.Option("--plot", help="Write a PNG of the branch or "
                                              "curve.")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Follow a branch of symmetric impacting orbits by pseudo-arclength (through folds) and
    locate its events (fold, grazing, symmetry breaking, period doubling, Neimark–Sacker) to
    ~1e-12; with --curve, follow a grazing, fold or symmetry-breaking point in two
    parameters and report the codimension-two points on the curve.
    """
    from ..analysis.continuation import CURVE_KINDS
    from ..outputs import check_file
    from ..structures.parameters import ParameterError

    budget.check_size("--max-points", max_points, 2, _MAX_POINTS)
    if branch not in (0, 1):
        raise UserError(f"--branch = {branch} is not valid: must be 0 or 1")
    budget.check_size("--period", period, 1, budget.MAX_ORBIT_PERIOD)
    if period % 2 == 0:
        raise UserError(f"--period = {period} is not valid: must be odd (1, 3, 5, ...)")
    if curve is not None and curve not in CURVE_KINDS:
        raise UserError(f"--curve = {curve!r} is not valid: must be one of "
                        f"{', '.join(CURVE_KINDS)}")
    if sigma is not None and "sigma" in (parameter, second if curve else None):
        raise UserError("--sigma: not when sigma is continued (give --start/--min/--max, or "
                        "--second-start for --second sigma)")
    given = {k: v for k, v in inputs.items() if v is not None}
    force = None
    if structure is not None:
        # --force is the forcing amplitude of any structure; the rest is the paper's model.
        force = given.pop("force", None)
        if given:
            raise UserError(f"--{next(iter(given)).replace('_', '-')}: not with --structure "
                            "(give the structure's parameters with --set KEY=VALUE)")
        values = dict(_setting(s) for s in settings or [])
        system: Any = (structure, values)
        from ..structures.builders import build_structure, get_builder

        get_builder(structure, "--structure")
        build_structure(structure, values, where="--set")  # one line for a bad name/value
        attrs: dict[str, Any] = {"structure": structure, **values}
    else:
        if settings:
            raise UserError("--set: only with --structure")
        params, _design = parameters_from_cli(**inputs)
        system = params
        attrs = params.to_attrs()
    from ..analysis.continuation import continuation_parameters

    names = continuation_parameters(system)
    for option, name in (("--parameter", parameter), ("--second", second if curve else None)):
        if name is not None and name not in names:
            raise UserError(f"{option} = {name!r} cannot be continued: must be one of "
                            f"{', '.join(names)}")
    if curve is not None and second == parameter:
        raise UserError(f"--second = {second!r} is not valid: must differ from --parameter")
    if out is not None:
        check_file(out, "--out", "netcdf")
    if plot is not None:
        check_file(plot, "--plot", "image")
    direction = -1 if down else 1
    try:
        ds, result = _run(system, parameter, start, low, high, sigma, force, branch, period,
                          direction, step, max_points, curve, second, second_start,
                          second_min, second_max)
    except ParameterError as exc:
        # Name the command's options, not the function's arguments.
        option = _OPTIONS.get(exc.field)
        if option is None:
            raise
        raise UserError(f"{option}{str(exc)[len(exc.field):]}") from None
    if out is not None:
        from ..figures import write_dataset

        write_dataset(ds, out)
    if plot is not None:
        _plot(ds, parameter, second if curve else None, plot)
    if as_json:
        print_json("continue", {"system": attrs, **result,
                                "out": str(out) if out else None,
                                "plot": str(plot) if plot else None}, [out, plot])
        return
    _print(result, parameter, second if curve else None)
    console = make_console()
    for f in (out, plot):
        if f is not None:
            console.print(f"wrote {f}")


_OPTIONS = {"parameter": "--parameter", "parameters": "--parameter/--second",
            "sigma": "--sigma", "start": "--start", "start[0]": "--start",
            "start[1]": "--second-start", "bounds": "--min/--max", "bounds.low": "--min",
            "bounds.high": "--max", "bounds[0]": "--min/--max", "bounds[0].low": "--min",
            "bounds[0].high": "--max", "bounds[1]": "--second-min/--second-max",
            "bounds[1].low": "--second-min", "bounds[1].high": "--second-max",
            "step": "--step", "max_points": "--max-points", "branch": "--branch",
            "kind": "--curve"}


def _run(system, parameter, start, low, high, sigma, force, branch, period, direction, step,
         max_points, curve, second, second_start, second_min, second_max):
    from ..analysis.continuation import continue_bifurcation, continue_orbits

    fixed_sigma = None if "sigma" in (parameter, second if curve else None) else sigma
    if force is not None and "force" in (parameter, second if curve else None):
        force = None  # the continued force starts at --start / --second-start
    if curve is None:
        ds = continue_orbits(system, parameter, start, (low, high), sigma=fixed_sigma,
                             force=force, branch=branch, period=period, direction=direction, step=step,
                             max_points=max_points)
        result = _branch_summary(ds, parameter)
    else:
        s2 = second_start
        if s2 is None:
            s2 = force if second == "force" and force is not None else _current(system, second,
                                                                                 sigma)
        lo2 = s2 / 2 if second_min is None else second_min
        hi2 = s2 * 2 if second_max is None else second_max
        ds = continue_bifurcation(system, curve, (parameter, second), (start, s2),
                                  ((low, high), (lo2, hi2)), sigma=fixed_sigma, force=force,
                                  branch=branch,
                                  period=period, direction=direction, step=step,
                                  max_points=max_points)
        result = _curve_summary(ds, parameter, second)
    return ds, result


def _current(system: Any, name: str, sigma: float | None) -> float:
    """The system's own value of ``name`` (the default start of --second)."""
    if name == "sigma":
        if sigma is None:
            raise UserError("--second-start: give it (or --sigma) when --second is sigma")
        return sigma
    from ..structures.parameters import Parameters

    if isinstance(system, Parameters):
        if name in ("zeta1", "zeta2"):
            return system.damping[0 if name == "zeta1" else 1]
        if hasattr(system, name):
            return float(getattr(system, name))
    else:
        from ..structures.builders import get_builder

        b = get_builder(system[0], "--structure")
        vals = b.values(system[1], "--set")
        if name in vals and isinstance(vals[name], float):
            return vals[name]
        if name == "force":
            from ..structures.builders import build_structure

            return build_structure(system[0], system[1]).forcing.amplitude
    raise UserError(f"--second-start: give a value for --second {name}")


def _branch_summary(ds, parameter: str) -> dict[str, Any]:
    events = []
    for i in range(ds.sizes["event"]):
        events.append({
            "kind": str(ds["event_kind"].values[i]),
            parameter: float(ds[f"event_{parameter}"].values[i]),
            "residual": _num(ds["event_residual"].values[i]),
            "multiplier_real": _num(ds["event_multiplier_real"].values[i]),
            "multiplier_imag": _num(ds["event_multiplier_imag"].values[i]),
            "stable_before": bool(ds["event_stable_before"].values[i]),
            "stable_after": bool(ds["event_stable_after"].values[i]),
            "physical_before": bool(ds["event_physical_before"].values[i]),
            "physical_after": bool(ds["event_physical_after"].values[i]),
        })
    vals = ds[parameter].values
    return {
        "parameter": parameter, "points": int(ds.sizes["point"]),
        "range": [float(vals.min()), float(vals.max())],
        "stop_reason": ds.attrs["stop_reason"],
        "max_residual": float(np.max(ds["residual"].values)),
        "stable_points": int(ds["stable"].sum()), "physical_points": int(ds["physical"].sum()),
        "events": events,
    }


def _curve_summary(ds, p1: str, p2: str) -> dict[str, Any]:
    cod = [{"kind": str(ds["codim2_kind"].values[i]),
            p1: float(ds[f"codim2_{p1}"].values[i]), p2: float(ds[f"codim2_{p2}"].values[i]),
            "residual": _num(ds["codim2_residual"].values[i])}
           for i in range(ds.sizes["codim2"])]
    return {
        "kind": ds.attrs["kind"], "parameters": [p1, p2], "points": int(ds.sizes["point"]),
        "stop_reason": ds.attrs["stop_reason"],
        "max_residual": float(np.max(ds["residual"].values)),
        "curve": {p1: ds[p1].values.tolist(), p2: ds[p2].values.tolist()},
        "codim2": cod,
    }


def _print(result: dict[str, Any], p1: str, p2: str | None) -> None:
    console = make_console()
    if p2 is None:
        t = Table(title=f"Events along the branch in {p1} ({result['points']} points, "
                        f"{result['stop_reason']})")
        for col in ("kind", p1, "residual", "multiplier", "stable before/after",
                    "physical before/after"):
            t.add_column(col, overflow="fold")
        for e in result["events"]:
            mr, mi = e["multiplier_real"], e["multiplier_imag"]
            mult = "—" if mr is None else f"{mr:.6f}{mi:+.6f}i"
            t.add_row(e["kind"], f"{e[p1]:.13g}", f"{e['residual']:.1e}", mult,
                      f"{int(e['stable_before'])}/{int(e['stable_after'])}",
                      f"{int(e['physical_before'])}/{int(e['physical_after'])}")
        print_table(console, t)
        return
    t = Table(title=f"{result['kind']} curve in ({p1}, {p2}): {result['points']} points, "
                    f"{result['stop_reason']}")
    for col in ("codimension-two point", p1, p2, "residual"):
        t.add_column(col, overflow="fold")
    for c in result["codim2"]:
        t.add_row(c["kind"], f"{c[p1]:.12g}", f"{c[p2]:.12g}", f"{c['residual']:.1e}")
    print_table(console, t)


def _plot(ds, p1: str, p2: str | None, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..figures import save_figure

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    if p2 is None:
        x = ds[p1].values
        yv = ds["peak"].values[:, 0]
        stable = ds["stable"].values.astype(bool)
        physical = ds["physical"].values.astype(bool)
        for mask, style, label in ((stable & physical, "-", "stable, physical"),
                                   (~stable & physical, "--", "unstable, physical"),
                                   (~physical, ":", "non-physical")):
            ax.plot(x, np.where(mask, yv, np.nan), style, color="k", lw=1.2, label=label)
        for i in range(ds.sizes["event"]):
            xe, ye = ds[f"event_{p1}"].values[i], ds["event_peak"].values[i, 0]
            ax.plot(xe, ye, "o", ms=4)
            ax.annotate(str(ds["event_kind"].values[i]), (xe, ye), fontsize=6, rotation=30)
        ax.set_ylabel(f"peak |{ds['coordinate'].values[0]}|")
        ax.set_title(f"symmetric orbits continued in {p1}", fontsize=9)
        ax.legend(fontsize=7)
    else:
        ax.plot(ds[p1].values, ds[p2].values, "-", color="k", lw=1.2, label=ds.attrs["kind"])
        for i in range(ds.sizes["codim2"]):
            ax.plot(ds[f"codim2_{p1}"].values[i], ds[f"codim2_{p2}"].values[i], "o", ms=4)
            ax.annotate(str(ds["codim2_kind"].values[i]), (ds[f"codim2_{p1}"].values[i],
                        ds[f"codim2_{p2}"].values[i]), fontsize=6, rotation=30)
        ax.set_ylabel(p2)
        ax.set_title(f"{ds.attrs['kind']} curve", fontsize=9)
        ax.legend(fontsize=7)
    ax.set_xlabel(p1)
    fig.tight_layout()
    save_figure(fig, path, dpi=150, bbox_inches=None)
    plt.close(fig)


# ---------------------------------------------------------------------------------------
# tunedimpact map
# ---------------------------------------------------------------------------------------
_MAP_OPTIONS = {"parameters": "--second", "parameters[1]": "--second",
                "bounds[0]": "--sigma-min/--sigma-max", "bounds[0].low": "--sigma-min",
                "bounds[0].high": "--sigma-max", "bounds[1]": "--second-min/--second-max",
                "bounds[1].low": "--second-min", "bounds[1].high": "--second-max",
                "grid": "--points/--second-points", "levels": "--levels",
                "scan_points": "--scan-points", "period": "--period"}


@app.command("map", short_help="Operating map in (σ, a second parameter): regions and their continued boundaries.")
@with_parameter_options
def map_command(
    inputs: dict | None = None,
    design_file: Annotated[Path | None, typer.Argument(
        help="Design file (TOML) with a \\[design] or \\[parameters] table (as --design).",
        show_default=False)] = None,
    second: Annotated[str, typer.Option(
        "--second", help="The map's second parameter beside σ: force, tuning, restitution, "
        "mass_ratio, …")] = "force",
    sigma_min: Annotated[float, typer.Option("--sigma-min", help="Lowest rotor speed σ.")
                         ] = 0.30,
    sigma_max: Annotated[float, typer.Option("--sigma-max", help="Highest rotor speed σ.")
                         ] = 0.40,
    second_min: Annotated[float | None, typer.Option(
        "--second-min", help="Lowest value of --second (default: for force 0.001, else "
        "0.9 × the design's).")] = None,
    second_max: Annotated[float | None, typer.Option(
        "--second-max", help="Highest value of --second (default: for force 0.012, else "
        "1.1 × the design's).")] = None,
    points: Annotated[int, typer.Option("--points", help="Grid points along σ, 2 to 2000.")
                      ] = 200,
    second_points: Annotated[int, typer.Option(
        "--second-points", help="Grid points along --second, 2 to 2000.")] = 200,
    levels: Annotated[int, typer.Option(
        "--levels", help="Levels of --second where curves are seeded, 1 to 50.")] = 5,
    no_curves: Annotated[bool, typer.Option(
        "--no-curves", help="Regions only (no continued curves).")] = False,
    period: Annotated[int, typer.Option("--period", help="N (odd): flights of N·T/2.")] = 1,
    out: Annotated[Path | None, typer.Option("--out", help="Write the map (netCDF).")] = None,
    plot: Annotated[Path | None, typer.Option("--plot", help="Write a PNG of the map.")
                    ] = None,
    as_json: JsonOpt = False,
) -> None:
    """Operating map in (σ, --second): where the system stays non-impacting, where impacts
    are required, where a stable symmetric impacting orbit exists or coexists with the
    non-impacting response (hysteresis), and where none is stable (chaos, chatter,
    one-sided motion); the region boundaries continued as grazing, fold and
    symmetry-breaking curves, with their codimension-two points.
    """
    import time

    from ..analysis.operating_map import REGIONS, operating_map
    from ..outputs import check_file
    from ..structures.parameters import ParameterError

    if design_file is not None:
        if inputs.get("design") is not None:
            raise UserError("--design: not with a DESIGN argument (give one of them)")
        inputs = {**inputs, "design": design_file}
    for option, value in (("--points", points), ("--second-points", second_points)):
        budget.check_size(option, value, 2, 2000)
    budget.check_size("--levels", levels, 1, 50)
    budget.check_size("--period", period, 1, budget.MAX_ORBIT_PERIOD)
    if period % 2 == 0:
        raise UserError(f"--period = {period} is not valid: must be odd (1, 3, 5, ...)")
    params, _design = parameters_from_cli(**inputs)
    from ..analysis.continuation import continuation_parameters

    names = [n for n in continuation_parameters(params) if n != "sigma"]
    if second not in names:
        raise UserError(f"--second = {second!r} is not valid: must be one of {', '.join(names)}")
    here = _current(params, second, None)
    lo2 = second_min if second_min is not None else (0.001 if second == "force" else 0.9 * here)
    hi2 = second_max if second_max is not None else (0.012 if second == "force" else 1.1 * here)
    if out is not None:
        check_file(out, "--out", "netcdf")
    if plot is not None:
        check_file(plot, "--plot", "image")
    t0 = time.perf_counter()
    try:
        ds = operating_map(params, ("sigma", second), ((sigma_min, sigma_max), (lo2, hi2)),
                           grid=(points, second_points), period=period,
                           curves=not no_curves, levels=levels)
    except ParameterError as exc:
        option = _MAP_OPTIONS.get(exc.field)
        if option is None:
            raise
        raise UserError(f"{option}{str(exc)[len(exc.field):]}") from None
    seconds = time.perf_counter() - t0
    counts = np.bincount(ds["region"].values.ravel(), minlength=len(REGIONS))
    result: dict[str, Any] = {
        "system": params.to_attrs(), "parameters": ["sigma", second],
        "grid": [points, second_points], "seconds": seconds,
        "region_fractions": {r: float(c) / counts.sum() for r, c in zip(REGIONS, counts,
                                                                        strict=True)},
        "curves": [], "codim2": [],
    }
    if not no_curves:
        for i in range(ds.sizes["curve"]):
            a, b = ds["curve_sigma"].values[i], ds[f"curve_{second}"].values[i]
            ok = np.isfinite(a)
            result["curves"].append({
                "kind": str(ds["curve_kind"].values[i]), "points": int(ok.sum()),
                "sigma_range": [float(a[ok].min()), float(a[ok].max())],
                f"{second}_range": [float(b[ok].min()), float(b[ok].max())],
                "stop_reason": str(ds["curve_stop_reason"].values[i])})
        for i in range(ds.sizes["codim2"]):
            result["codim2"].append({"kind": str(ds["codim2_kind"].values[i]),
                                     "sigma": float(ds["codim2_sigma"].values[i]),
                                     second: float(ds[f"codim2_{second}"].values[i])})
    if out is not None:
        from ..figures import write_dataset

        write_dataset(ds, out)
    if plot is not None:
        import matplotlib

        matplotlib.use("Agg")
        from ..figures import save_figure
        from ..figures.maps import plot_operating_map

        save_figure(plot_operating_map(ds), plot)
    if as_json:
        print_json("map", {**result, "out": str(out) if out else None,
                           "plot": str(plot) if plot else None}, [out, plot])
        return
    console = make_console()
    t = Table(title=f"Operating map in (sigma, {second}), {points} x {second_points} grid, "
                    f"{seconds:.1f} s")
    t.add_column("region")
    t.add_column("fraction of the grid")
    for r, frac in result["region_fractions"].items():
        t.add_row(r, f"{100 * frac:.1f} %")
    print_table(console, t)
    if result["curves"]:
        t = Table(title="Continued boundary curves")
        for col in ("kind", "points", "sigma range", f"{second} range"):
            t.add_column(col)
        for c in result["curves"]:
            t.add_row(c["kind"], str(c["points"]),
                      f"{c['sigma_range'][0]:.6g} – {c['sigma_range'][1]:.6g}",
                      f"{c[f'{second}_range'][0]:.6g} – {c[f'{second}_range'][1]:.6g}")
        print_table(console, t)
    for f in (out, plot):
        if f is not None:
            console.print(f"wrote {f}")
