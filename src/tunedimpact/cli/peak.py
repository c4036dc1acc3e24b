"""``tunedimpact peak``: the peak blade response of a design, the number to design with.

For each design (``--design`` and every ``--compare`` file) and each force level the blade's
peak response over a speed range is simulated with the design's damping, swept up and down
in speed (:func:`tunedimpact.analysis.sweeps.peak_response` on a :func:`~tunedimpact.analysis.sweeps.peak_grid`
refined at the resonances), and reported with its *recommended reading*: the simulated peak
where it is converged in dwell time and on the speed grid, otherwise flagged with what to
do. Results are given in physical units where the design has them (blade angle in degrees,
tip displacement in mm, speeds in rpm, forces in N), beside the absorber-locked blade's peak
and the reduction factor.
"""

from __future__ import annotations

import math
import re
import sys
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
from rich.table import Table

from ..structures.parameters import ParameterError
from ._app import UserError, app
from ._common import (
    JsonOpt,
    inputs_from_cli,
    lazy_progress,
    make_console,
    print_json,
    sigma_from_cli,
    with_parameter_options,
)

#: Upper bounds of the size options (documented in the option help and the user guide).
MAX_POINTS = 2001
MAX_CLUSTER_POINTS = 1001
MAX_FORCES = 50
MAX_DESIGNS = 8
MAX_PERIODS = 100_000
MAX_IMPACTS_PER_PERIOD = 100_000
#: Default transient per speed (forcing periods), lengthened for lightly damped designs to
#: the 4/(2πζ₁) periods in which the blade's free motion decays to e⁻⁴, up to the maximum.
DEFAULT_TRANSIENT = 800
MAX_AUTO_TRANSIENT = 20_000
#: Half-width of the default speed range around the locked-blade resonance (relative).
DEFAULT_HALF_RANGE = 0.05
#: Impact cap per forcing period of the command's simulations: above the ≈ 120 impacts per
#: period of a chattering absorber at e = 0.8 (peak_response's default of 100 cuts such
#: records short).
DEFAULT_IMPACTS_PER_PERIOD = 400

_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")


def _forces(values: list[str] | None, default: float, design) -> list[tuple[float, str]]:
    """``--forces`` items to (f, as given): plain numbers are f, values with a unit F₀."""
    from ..structures.units import dimensionless_force

    items = [v.strip() for raw in (values or []) for v in raw.split(",") if v.strip()]
    if not items:
        return [(float(default), f"{default:g}")]
    out = []
    for text in items:
        if _NUMBER.match(text):
            f = float(text)
            if not math.isfinite(f) or f < 0:
                raise UserError(f"--forces {text!r} is out of range: must be a finite f >= 0")
            out.append((f, text))
            continue
        if not re.match(r"^[+-]?(\d|\.\d)", text):
            raise UserError(f"--forces {text!r}: not a number or a force with a unit "
                            "(e.g. 0.005 or '0.14 N')")
        if design is None or design.rattle_angle is None or design.stiffness is None:
            raise UserError(
                f"--forces {text!r}: a force with a unit needs a physical design with "
                "rattle_angle and torsional_stiffness (or modal_mass); give f as a plain "
                "number instead")
        try:
            out.append((float(dimensionless_force(text, design)), text))
        except ParameterError as exc:
            raise UserError(f"--forces {text!r}: {exc}") from None
    if len(out) > MAX_FORCES:
        raise UserError(f"--forces: {len(out)} force levels is out of range: must be at most "
                        f"{MAX_FORCES}")
    return out


def _speed(value: str | None, design, option: str) -> float | None:
    if value is None:
        return None
    sig = sigma_from_cli([value], design, option=option)
    return float(sig[0])


def _range(loaded, speed_min, speed_max) -> tuple[float, float, str]:
    """σ range of one design: the options, else the file's range, else ±5 % around the
    locked-blade resonance; with where it came from."""
    from ..analysis.linear import locked_resonance_speeds

    p, design = loaded.parameters, loaded.design
    lo = _speed(speed_min, design, "--speed-min")
    hi = _speed(speed_max, design, "--speed-max")
    source = "options"
    if lo is None or hi is None:
        if loaded.sigma_range is not None and loaded.sigma_range[0] > 0:
            dlo, dhi = loaded.sigma_range
            source = "design file [operating]"
        else:
            res = locked_resonance_speeds(p)
            if res.size == 0:
                raise UserError("--speed-min/--speed-max: this design's blade with the absorber "
                                "locked has no order-n resonance; give the speed range")
            dlo, dhi = res[0] * (1 - DEFAULT_HALF_RANGE), res[0] * (1 + DEFAULT_HALF_RANGE)
            source = f"±{DEFAULT_HALF_RANGE:.0%} around the locked-blade resonance"
        lo = dlo if lo is None else lo
        hi = dhi if hi is None else hi
    if not 0.0 < lo < hi or not math.isfinite(hi):
        raise UserError(f"--speed-min/--speed-max: need 0 < min < max (got σ = {lo:g}, {hi:g})")
    return lo, hi, source


def _transient(p) -> int:
    """The default transient of a design: long enough for its damping to act."""
    z1 = p.damping[0]
    need = math.ceil(4.0 / (2.0 * math.pi * z1)) if z1 > 0 else 0
    return min(max(DEFAULT_TRANSIENT, need), MAX_AUTO_TRANSIENT)


def check_peak_plan(cases: list[dict], what: str, record: int, impacts_per_period: int) -> None:
    """The size estimate of a ``peak`` run, and its refusal past the budget (stderr line).

    ``cases`` are the designs (each with its ``forces``, speed ``grid`` and ``transient``),
    ``what`` names them in the plan ("design(s)", "flexible blade(s)"); shared by the
    paper's blade and the flexible one so that both are sized by the same rule.
    """
    from .. import budget

    runs = sum(2 * len(c["forces"]) * c["grid"].size for c in cases)
    periods = sum(2 * len(c["forces"]) * c["grid"].size * (c["transient"] + record)
                  for c in cases)
    longest = max(c["transient"] for c in cases)
    # The windows run one after another, so memory is that of the largest run: its impact
    # log at the cap, plus the record's samples (64 per period) for the peak.
    impacts = impacts_per_period * max(longest, record) + 10_000
    samples = 64 * record
    budget.check_plan(
        budget.Plan("peak", f"{len(cases)} {what}, {budget.count(runs)} simulated windows "
                    f"of up to {longest} + {record} forcing periods "
                    f"({budget.count(periods)} periods)",
                    budget.BYTES_PER_IMPACT * impacts + budget.BYTES_PER_SAMPLE * samples,
                    f"{budget.BYTES_PER_IMPACT} B × {budget.count(impacts)} impacts + "
                    f"{budget.BYTES_PER_SAMPLE} B × {budget.count(samples)} samples of one "
                    "window", large=periods > 2_000_000),
        lambda line: print(line, file=sys.stderr))


@app.command("peak")
@with_parameter_options
def peak_command(
    inputs: dict | None = None,
    compare: Annotated[
        list[Path] | None,
        typer.Option("--compare", help="Another design file to compare side by side (repeat "
                     f"for more, at most {MAX_DESIGNS} designs in all); the parameter options "
                     "apply to every design.", dir_okay=False, metavar="<file>"),
    ] = None,
    forces: Annotated[
        list[str] | None,
        typer.Option("--forces", help="Force levels: f (plain numbers) or tip forces F₀ with "
                     "a unit ('0.14 N'; needs a physical design with rattle_angle); comma-"
                     f"separated or repeated, at most {MAX_FORCES}. Default: the design's force.",
                     metavar="<forces>"),
    ] = None,
    speed_min: Annotated[
        str | None, typer.Option("--speed-min", help="Lowest speed: σ, or with a unit "
                                 "('800 rpm'). Default: the design file's range, else 5 % "
                                 "below the locked-blade resonance.")
    ] = None,
    speed_max: Annotated[
        str | None, typer.Option("--speed-max", help="Highest speed (as --speed-min).")
    ] = None,
    points: Annotated[
        int, typer.Option("--points", help=f"Uniform speed points, 2 to {MAX_POINTS}; the "
                          "grid is refined at the resonances.")
    ] = 41,
    cluster_points: Annotated[
        int, typer.Option("--cluster-points", help="Extra speed points around each "
                          f"resonance, 0 to {MAX_CLUSTER_POINTS}.")
    ] = 65,
    transient: Annotated[
        int | None, typer.Option("--transient", help="Forcing periods discarded at each speed, "
                                 f"1 to {MAX_PERIODS}. Default: {DEFAULT_TRANSIENT}, or the "
                                 "4/(2πζ₁) periods the blade's free motion needs to decay "
                                 f"if longer (at most {MAX_AUTO_TRANSIENT}).")
    ] = None,
    record: Annotated[
        int, typer.Option("--record", help="Forcing periods recorded at each speed, 2 to "
                          f"{MAX_PERIODS}.")
    ] = 200,
    tolerance: Annotated[
        float, typer.Option("--tolerance", help="Dwell-convergence tolerance (relative change "
                            "of the peak between the record's halves), in (0, 1).")
    ] = 0.02,
    grid_tolerance: Annotated[
        float, typer.Option("--grid-tolerance", help="Grid-convergence tolerance (even vs odd "
                            "speed points), in (0, 1).")
    ] = 0.05,
    impacts_per_period: Annotated[
        int, typer.Option("--impacts-per-period", help="Impact cap per forcing period of "
                          f"each simulated window, 1 to {MAX_IMPACTS_PER_PERIOD}.")
    ] = DEFAULT_IMPACTS_PER_PERIOD,
    plot: Annotated[
        Path | None, typer.Option("--plot", "--png", help="Write a plot of peak versus force "
                                  "(.png, .pdf or .svg).", dir_okay=False)
    ] = None,
    as_json: JsonOpt = False,
) -> None:
    """Peak blade response of a design over a speed range at given forces, in physical units.

    The answer is the simulated peak with the design's damping (ζ₁, ζ₂ of the file or
    --zeta1/--zeta2), swept up and down in speed, when it is converged in dwell time and on
    the speed grid; otherwise it is flagged as not converged with what to do (add damping,
    lengthen the dwell, refine the grid). Shown beside the blade with the absorber locked
    (damping ζ₁, or 0.1 % for an undamped design) and the reduction factor.
    """
    from .. import budget
    from ..analysis.sweeps import LOCKED_DAMPING, peak_grid, peak_response
    from ..figures import save_figure
    from ..outputs import check_file

    for name, value in (("--tolerance", tolerance), ("--grid-tolerance", grid_tolerance)):
        if not 0.0 < value < 1.0:
            raise UserError(f"{name} = {value!r} is out of range: must be in (0, 1)")
    budget.check_size("--points", points, 2, MAX_POINTS)
    budget.check_size("--cluster-points", cluster_points, 0, MAX_CLUSTER_POINTS)
    if transient is not None:
        budget.check_size("--transient", transient, 1, MAX_PERIODS)
    budget.check_size("--record", record, 2, MAX_PERIODS)
    budget.check_size("--impacts-per-period", impacts_per_period, 1, MAX_IMPACTS_PER_PERIOD)
    files = [inputs["design"], *(compare or [])]
    if len(files) > MAX_DESIGNS:
        raise UserError(f"--compare: {len(files)} designs is out of range: must be at most "
                        f"{MAX_DESIGNS}")
    if plot is not None:
        plot = check_file(plot, "--plot", "image")
    overrides = {k: v for k, v in inputs.items() if k != "design"}
    cases = []
    flexible = []  # flexible blades' design files: their own route (cli/_flexible.py)
    for i, path in enumerate(files):
        if i and not Path(path).is_file():  # --design is checked by inputs_from_cli
            raise UserError(f"--compare: file not found: {path}")
        loaded = inputs_from_cli(path, **overrides, flexible=True)
        if loaded.blade is not None:
            flexible.append(loaded)
            continue
        p = loaded.parameters.require_impacting()
        lo, hi, source = _range(loaded, speed_min, speed_max)
        fl = _forces(forces, p.force, loaded.design)
        grid = peak_grid(p, lo, hi, points, cluster_points=cluster_points)
        cases.append({"loaded": loaded, "params": p, "range": (lo, hi), "source": source,
                      "forces": fl, "grid": grid,
                      "transient": _transient(p) if transient is None else transient})
    if flexible:
        if cases:
            raise UserError("--compare: flexible blades and the paper's blade cannot be "
                            "compared in one table; run them separately")
        if plot is not None:
            raise UserError("--plot: not available for a flexible blade; use --json")
        from ._flexible import peak as flexible_peak

        flexible_peak(flexible, forces=forces, speed_min=speed_min, speed_max=speed_max,
                      points=points, cluster_points=cluster_points, transient=transient,
                      record=record, tolerance=tolerance, grid_tolerance=grid_tolerance,
                      impacts_per_period=impacts_per_period,
                      default_transient=DEFAULT_TRANSIENT, max_transient=MAX_AUTO_TRANSIENT,
                      half_range=DEFAULT_HALF_RANGE, as_json=as_json)
        return
    check_peak_plan(cases, "design(s)", record, impacts_per_period)

    total = sum(2 * len(c["forces"]) for c in cases)
    done = 0
    results = []
    with lazy_progress("peak response", total, make_console(stderr=True)) as bar:
        for c in cases:
            p = c["params"]
            zeta_locked = p.damping[0] if p.damping[0] > 0 else LOCKED_DAMPING

            def report(k, _n, base=done):
                bar(base + k, total)

            ds = peak_response(p, [f for f, _ in c["forces"]], c["grid"], "simulation",
                               transient_periods=c["transient"], record_periods=record,
                               locked_damping=zeta_locked, tolerance=tolerance,
                               grid_tolerance=grid_tolerance,
                               impacts_per_period=impacts_per_period, progress=report)
            done += 2 * len(c["forces"])
            results.append(_summarise(c, ds, zeta_locked))
    if plot is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig = plot_peaks(results)
        save_figure(fig, plot)
        plt.close(fig)
    if as_json:
        print_json("peak", {"designs": results, "plot": str(plot) if plot else None,
                            "tolerance": tolerance, "grid_tolerance": grid_tolerance},
                   [plot])
        return
    _print(results, plot)


def _label(loaded) -> str:
    return loaded.path.stem if loaded.path is not None else "default parameters"


def _summarise(case: dict, ds, zeta_locked: float) -> dict[str, Any]:
    """One design's result in plain numbers and physical units (the JSON layout)."""
    from ..analysis.sweeps import READING_STATUS
    from ..structures.units import (
        convert_from_si,
        physical_angle,
        physical_force,
        speed_from_sigma,
        tip_displacement,
    )

    loaded, p = case["loaded"], case["params"]
    design = loaded.design
    psi0 = design.rattle_angle if design is not None else None
    length = design.blade_length if design is not None else None
    can_force = design is not None and psi0 is not None and design.stiffness is not None

    def rpm(s: float) -> float | None:
        return float(speed_from_sigma(s, design, "rpm")) if design is not None else None

    def physical(x: float) -> dict[str, float | None]:
        # x is in units of ψ₀ (x = θ/ψ₀); the tip moves on an arc of radius L.
        if psi0 is None or not math.isfinite(x):
            return {"theta_deg": None, "tip_mm": None}
        return {"theta_deg": float(physical_angle(x, design, "deg")),
                "tip_mm": float(tip_displacement(x, design, "mm"))}

    lo, hi = case["range"]
    rows = []
    for j, (f, given) in enumerate(case["forces"]):
        d = ds.isel(force=j)
        status = int(d["reading_status"])
        x_rec = float(d["x_max_recommended"])
        x_sim = float(d["x_max_simulated"])
        x_lock = float(d["x_max_locked"])
        s_pk, s_lk = float(d["sigma_simulated"]), float(d["sigma_locked"])
        rows.append({
            "f": f, "given": given,
            "force_N": physical_force(f, design, "N") if can_force else None,
            "status": READING_STATUS[status],
            "reading": "simulated" if status == 0 else "not converged",
            "reason": str(d["recommended_reason"].values),
            "x_peak": x_rec, **{f"{k}": v for k, v in physical(x_rec).items()},
            "x_simulated": x_sim,
            "simulated": physical(x_sim),
            "sigma_peak": s_pk, "rpm_peak": rpm(s_pk),
            "peak_change": float(d["peak_change"]), "grid_change": float(d["grid_change"]),
            "x_locked": x_lock, "locked": physical(x_lock),
            "sigma_locked": s_lk, "rpm_locked": rpm(s_lk),
            "reduction": x_lock / x_rec if math.isfinite(x_rec) and x_rec > 0 else None,
        })
    return {
        "label": _label(loaded),
        "file": str(loaded.path) if loaded.path is not None else None,
        "parameters": p.to_attrs(),
        "physical": design is not None,
        "omega0_rad_s": design.natural_frequency if design is not None else None,
        "rattle_angle_deg": convert_from_si(psi0, "deg", "angle") if psi0 is not None else None,
        "blade_length_m": length,
        "sigma_range": [lo, hi], "rpm_range": [rpm(lo), rpm(hi)] if design else None,
        "range_from": case["source"],
        "grid_points": int(case["grid"].size),
        "transient_periods": int(ds.attrs["transient_periods"]),
        "record_periods": int(ds.attrs["record_periods"]),
        "locked_damping": zeta_locked,
        "results": rows,
    }


def _amount(x: float | None, phys: dict | None) -> str:
    if x is None or not math.isfinite(x):
        return "—"
    text = f"x = {x:.4g}"
    if phys and phys.get("theta_deg") is not None:
        text += f" ({phys['theta_deg']:.3g}°, {phys['tip_mm']:.3g} mm)"
    return text


def _speed_text(sigma: float, rpm: float | None) -> str:
    return f"σ = {sigma:.5g}" + (f" ({rpm:.1f} rpm)" if rpm is not None else "")


def _print(results: list[dict], plot) -> None:
    console = make_console()
    nforces = max(len(r["results"]) for r in results)
    for j in range(nforces):
        first = next(r["results"][j] for r in results if j < len(r["results"]))
        title = f"Peak blade response at f = {first['f']:.4g}"
        if all(r["results"][j]["given"] == first["given"] for r in results
               if j < len(r["results"])) and not _NUMBER.match(first["given"]):
            title = f"Peak blade response at F₀ = {first['given']}"
        t = Table(title=title, title_justify="left")
        t.add_column("", style="bold")
        for r in results:
            t.add_column(r["label"])
        def row(name, fn, t=t, j=j):
            t.add_row(name, *[fn(r, r["results"][j]) if j < len(r["results"]) else ""
                              for r in results])

        row("force", lambda r, x: f"f = {x['f']:.4g}" + (
            f" ({x['force_N']:.4g} N)" if x["force_N"] is not None else ""))
        row("speed range", lambda r, x: f"σ {r['sigma_range'][0]:.4g}–{r['sigma_range'][1]:.4g}"
            + (f" ({r['rpm_range'][0]:.0f}–{r['rpm_range'][1]:.0f} rpm)" if r["rpm_range"]
               else ""))
        row("damping ζ₁, ζ₂", lambda r, x: f"{r['parameters']['zeta1']:g}, "
            f"{r['parameters']['zeta2']:g}")
        row("peak (recommended)", lambda r, x: _amount(x["x_peak"], x)
            if x["status"] == "converged" else "NOT CONVERGED")
        row("reading", lambda r, x: x["status"].replace("_", " "))
        row("simulated peak", lambda r, x: _amount(x["x_simulated"], x["simulated"]))
        row("at speed", lambda r, x: _speed_text(x["sigma_peak"], x["rpm_peak"]))
        row("locked blade", lambda r, x: _amount(x["x_locked"], x["locked"])
            + f", ζ = {r['locked_damping']:g}")
        row("reduction", lambda r, x: "—" if x["reduction"] is None
            else f"{x['reduction']:.3g}×")
        console.print(t)
    for r in results:
        for x in r["results"]:
            console.print(f"[bold]{r['label']}[/bold], f = {x['f']:.4g}: {x['reason']}",
                          soft_wrap=True)
    if plot is not None:
        console.print(f"plot written to {plot}")


def _speed_span(results: list[dict]) -> str:
    """The swept speed range for a plot title: in rpm where every design has one, else σ;
    "the speed range" when the designs were swept over different ranges."""
    rpm = [tuple(r["rpm_range"]) if r.get("rpm_range") else None for r in results]
    sig = [tuple(r["sigma_range"]) for r in results]
    if None not in rpm and len(set(rpm)) == 1:
        return f"{rpm[0][0]:.4g}–{rpm[0][1]:.4g} rpm"
    if len(set(sig)) == 1:
        return f"σ {sig[0][0]:.4g}–{sig[0][1]:.4g}"
    return "the speed range"


def plot_peaks(results: list[dict]):
    """Peak versus force for one or more designs (a ``tunedimpact peak`` result).

    Filled markers: converged recommended peaks; open markers: simulated peaks that are
    not converged (lower bounds or dwell-dependent); dashed with crosses: the absorber-locked
    blade. The title names the swept speed range.
    In degrees of blade angle against the tip force in N when every design is physical
    with a rattle angle, else in units of ψ₀ against f.

    Parameters
    ----------
    results : list of dict
        The ``designs`` entries of ``tunedimpact peak --json``.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    physical = all(r["rattle_angle_deg"] is not None and
                   all(x["force_N"] is not None for x in r["results"]) for r in results)
    fig, ax = plt.subplots(figsize=(7.5, 4.5), layout="constrained")
    colors = plt.cm.tab10(np.arange(len(results)) % 10)
    for color, r in zip(colors, results, strict=True):
        xs = np.array([x["force_N"] if physical else x["f"] for x in r["results"]])
        scale = r["rattle_angle_deg"] if physical else 1.0
        sim = np.array([x["x_simulated"] for x in r["results"]]) * scale
        ok = np.array([x["status"] == "converged" for x in r["results"]])
        lock = np.array([x["x_locked"] for x in r["results"]]) * scale
        order = np.argsort(xs)
        ax.plot(xs[order], sim[order], "-", color=color, lw=1.0, alpha=0.6)
        ax.plot(xs[ok], sim[ok], "o", color=color, gid=f"converged:{r['label']}",
                label=f"{r['label']}: peak (converged)")
        if (~ok).any():
            ax.plot(xs[~ok], sim[~ok], "o", mfc="none", color=color,
                    gid=f"not_converged:{r['label']}",
                    label=f"{r['label']}: simulated, NOT converged")
        # Marked as well as dashed: with one force the line is a single point and would
        # not show at all.
        ax.plot(xs[order], lock[order], "x--", color=color, lw=1.0, gid=f"locked:{r['label']}",
                label=f"{r['label']}: absorber locked (ζ = {r['locked_damping']:g})")
    ax.set_xlabel("tip force amplitude F₀ (N)" if physical else "force amplitude f")
    ax.set_ylabel("peak blade angle (deg)" if physical else "peak blade response x (units of ψ₀)")
    ax.set_ylim(bottom=0.0)
    ax.set_title(f"Peak blade response over {_speed_span(results)}, swept up and down",
                 fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return fig
