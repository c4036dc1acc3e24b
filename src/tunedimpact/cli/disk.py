"""``tunedimpact disk``: a bladed disk of N paper blades, each with its absorber.

``disk linear`` is the tuned disk in cyclic coordinates (frequencies per nodal diameter,
the excited harmonic, resonance speeds per nodal diameter, f_cr; a Campbell or ZZENF
figure); ``disk mistuning`` is the linear Monte Carlo of the amplification factor. Both
call :mod:`tunedimpact.analysis.cyclic` and print its numbers unchanged.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
from rich.table import Table

from .. import budget
from ._app import UserError, app
from ._common import (
    JsonOpt,
    SpeedOpt,
    inputs_from_cli,
    make_console,
    print_json,
    print_table,
    sigma_from_cli,
    with_parameter_options,
)

disk_app = typer.Typer(
    name="disk",
    help="A bladed disk: N blades with an absorber each, coupled through the disk.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
app.add_typer(disk_app, name="disk")

#: Largest σ grid of ``disk mistuning`` and of the Campbell diagram.
_MAX_POINTS = 100_000
#: Largest number of mistuning samples per level.
_MAX_SAMPLES = 100_000
#: Most disk solves (levels × samples × speeds) one ``disk mistuning`` run may ask for:
#: 10⁸ is of the order of an hour for 24 blades (the benchmark is 10⁶ in < 30 s).
_MAX_SOLVES = 100_000_000
_FIELDS = ("stiffness", "tuning", "mass_ratio", "restitution", "gap")

BladesOpt = Annotated[int, typer.Option("--blades", "-N", help="Number of blades N, 1 to 512.")]
CouplingOpt = Annotated[float, typer.Option(
    "--coupling", help="Blade-to-blade coupling κ through the disk (over the blade spring), "
    "0 to 1e6.")]
WaveOpt = Annotated[str, typer.Option(
    "--wave", help="Engine-order wave: backward (blade j forced by f·cos(nστ − 2πnj/N)) or "
    "forward.")]
SigmaMinOpt = Annotated[float | None, typer.Option("--sigma-min", help="Lower end of the σ range.")]
SigmaMaxOpt = Annotated[float | None, typer.Option("--sigma-max", help="Upper end of the σ range.")]


def _num(x: Any) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def _disk(inputs: dict, blades: int, coupling: float, wave: str):
    """The loaded design file and the tuned disk of its parameters (one line on bad input)."""
    from ..structures.bladed_disk import MAX_BLADES, bladed_disk
    from ..structures.parameters import ParameterError

    budget.check_size("--blades", blades, 1, MAX_BLADES)
    if not math.isfinite(coupling) or not 0.0 <= coupling <= 1e6:
        raise UserError(f"--coupling = {coupling!r} is out of range: must be in [0, 1e6]")
    if wave not in ("backward", "forward"):
        raise UserError(f"--wave = {wave!r} is not valid: must be backward or forward")
    loaded = inputs_from_cli(**inputs)
    try:
        disk = bladed_disk(loaded.parameters, blades, coupling, wave=wave)
    except ParameterError as exc:
        if exc.field == "order":  # a fractional order cannot travel round a disk
            raise UserError(f"--order{str(exc)[len(exc.field):]}") from None
        raise
    return loaded, disk


def _range(lo: float | None, hi: float | None, default: tuple[float, float]) -> tuple[float, float]:
    lo = default[0] if lo is None else lo
    hi = default[1] if hi is None else hi
    # 1e6 is the analyses' own limit on σ (check_sigma).
    if math.isnan(lo) or not 0 <= lo <= 1e6:
        raise UserError(f"--sigma-min = {lo!r} is out of range: must be in [0, 1e6]")
    if math.isnan(hi) or hi < 0 or (math.isfinite(hi) and hi > 1e6):
        raise UserError(f"--sigma-max = {hi!r} is out of range: must be in [0, 1e6] or inf")
    if hi <= lo:
        raise UserError(f"--sigma-max = {hi:g} is out of range: must be > --sigma-min = {lo:g}")
    return lo, hi


@disk_app.command("linear")
@with_parameter_options
def disk_linear_command(
    inputs: dict | None = None,
    blades: BladesOpt = 24,
    coupling: CouplingOpt = 0.05,
    wave: WaveOpt = "backward",
    sigma_min: SigmaMinOpt = None,
    sigma_max: SigmaMaxOpt = None,
    speed: SpeedOpt = None,
    plot: Annotated[Path | None, typer.Option(
        "--plot", help="Write the figure (PNG, PDF or SVG) chosen by --diagram.")] = None,
    diagram: Annotated[str, typer.Option(
        "--diagram", help="Figure of --plot: campbell (over the σ range) or zzenf (at the "
        "first --speed).")] = "campbell",
    as_json: JsonOpt = False,
) -> None:
    """Tuned disk in cyclic coordinates: per nodal diameter h the frequencies at the given
    speeds and the resonance speeds of engine order n in the σ range, the nodal diameter n
    excites (h ≡ ±n mod N), and f_cr per blade.

    Parameters are the paper's blade (--design and/or the options, as `tunedimpact linear`);
    the resonance range defaults to the design file's, else (0, ∞).
    """
    from ..analysis import cyclic as cy
    from ..outputs import check_file
    from ..structures.parameters import ParameterError

    if diagram not in ("campbell", "zzenf"):
        raise UserError(f"--diagram = {diagram!r} is not valid: must be campbell or zzenf")
    loaded, disk = _disk(inputs, blades, coupling, wave)
    p, phys = loaded.parameters, loaded.design
    lo, hi = _range(sigma_min, sigma_max, loaded.sigma_range or (0.0, math.inf))
    sig = [float(s) for s in (sigma_from_cli(speed, phys) if speed else loaded.sigmas)]
    if plot is not None:
        check_file(plot, "--plot", "image")
        if diagram == "zzenf" and not sig:
            raise UserError("--diagram zzenf: needs a speed (give --speed σ)")
    res = cy.cyclic_resonance_speeds(disk, lo, hi)
    h_ex = int(res.attrs["excited_harmonic"])
    damped = p.damping != (0.0, 0.0)
    try:
        freq = cy.cyclic_frequencies(disk, np.array(sig)) if sig else np.zeros((0, 0, 0))
        fcr = cy.cyclic_critical_force(disk, np.array(sig)) if sig else np.zeros((0, 1))
        fcr_u = (cy.cyclic_critical_force(disk, np.array(sig), damped=False)
                 if sig and damped else None)
    except ParameterError as exc:  # a speed past the analyses' range: name the option
        if exc.field != "sigma":
            raise
        raise UserError(f"--speed{str(exc)[len(exc.field):]}") from None

    def rpm(s: float) -> float | None:
        if phys is None:
            return None
        from ..structures.units import speed_from_sigma

        return float(speed_from_sigma(s, phys, "rpm"))

    harmonics = []
    for h in res["harmonic"].values.tolist():
        r = res["resonance_sigma"].values[h]
        r = r[np.isfinite(r)]
        harmonics.append({
            "h": h, "excited": h == h_ex,
            "resonances": [{"sigma": float(s), "rpm": rpm(s), "omega": p.order * float(s)}
                           for s in r],
            "frequencies": [[float(w) for w in freq[i, h]] for i in range(len(sig))],
        })
    out: dict[str, Any] = {
        "parameters": p.to_attrs(),
        "n_blades": blades, "coupling": float(coupling), "wave": wave,
        "order": float(p.order), "excited_harmonic": h_ex,
        "sigma_range": [lo, _num(hi)], "speeds": sig,
        "harmonics": harmonics,
        "critical_force": [
            {"sigma": s, "rpm": rpm(s), "f_cr": _num(fcr[i, 0]),
             **({"f_cr_undamped": _num(fcr_u[i, 0])} if fcr_u is not None else {})}
            for i, s in enumerate(sig)],
    }
    if plot is not None:
        _plot_linear(disk, diagram, lo, hi, sig, res, p.order, plot)
    if as_json:
        print_json("disk linear", out, [plot])
        return
    _print_linear(out, p)
    if plot is not None:
        make_console().print(f"wrote {plot}")


def _plot_linear(disk, diagram: str, lo: float, hi: float, sig: list[float], res, order,
                 path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..analysis import cyclic as cy
    from ..figures import disk as fd
    from ..figures import save_figure

    if diagram == "zzenf":
        fig = fd.plot_zzenf(cy.zzenf(disk, sig[0]))
    else:
        if math.isinf(hi):
            # Past the last resonance and far enough for the order line to pass every
            # frequency family (where the locked blade would resonate).
            r = res["resonance_sigma"].values
            r = r[np.isfinite(r)]
            top = float(np.max(cy.cyclic_frequencies(disk, lo)))
            ends = [1.3 * top / float(order), 2.0 * lo] + ([1.25 * float(r.max())] if r.size else [])
            hi = min(max(ends), 1e6)
            if hi <= lo:
                raise UserError(f"--sigma-min = {lo!r} is out of range: must be below 1e6 for "
                                "the Campbell diagram")
        orders = sorted({1.0, 2.0, 3.0, 4.0, float(order)})
        fig = fd.plot_disk_campbell(cy.cyclic_campbell(disk, np.linspace(lo, hi, 401), orders))
    save_figure(fig, path)
    plt.close(fig)


def _print_linear(out: dict[str, Any], p) -> None:
    console = make_console()
    caption = (f"μ={p.mass_ratio:g}, α={p.alpha:.4g}, δ={p.delta:.4g}, ñ={p.tuning:.6g}, "
               f"n={p.order:g}, N={out['n_blades']}, κ={out['coupling']:g}")
    hi = out["sigma_range"][1]
    t = Table(title=f"Resonance speeds of order n={p.order:g} per nodal diameter, σ in "
                    f"({out['sigma_range'][0]:g}, {'∞' if hi is None else f'{hi:g}'}]",
              caption=caption)
    t.add_column("h", justify="right")
    t.add_column("excited")
    t.add_column("σ_r", justify="right")
    for row in out["harmonics"]:
        t.add_row(str(row["h"]), "yes" if row["excited"] else "",
                  ", ".join(f"{r['sigma']:.10f}" for r in row["resonances"]) or "none")
    print_table(console, t)
    console.print(f"engine order n={p.order:g} excites nodal diameter h={out['excited_harmonic']}"
                  " (h ≡ ±n mod N); the other crossings matter only when mistuned")
    for i, s in enumerate(out["speeds"]):
        f = Table(title=f"Natural frequencies ω at σ={s:g} (order line nσ={p.order * s:.6g})")
        f.add_column("h", justify="right")
        for k in range(len(out["harmonics"][0]["frequencies"][i])):
            f.add_column(f"family {k + 1}", justify="right")
        for row in out["harmonics"]:
            f.add_row(str(row["h"]), *(f"{w:.10f}" for w in row["frequencies"][i]))
        print_table(console, f)
    if out["critical_force"]:
        c = Table(title="Critical force f_cr per blade (every blade, excited harmonic)")
        c.add_column("σ", justify="right")
        c.add_column("f_cr", justify="right")
        damped = "f_cr_undamped" in out["critical_force"][0]
        if damped:
            c.add_column("f_cr (undamped)", justify="right")
        for r in out["critical_force"]:
            row = [f"{r['sigma']:.6g}", "∞" if r["f_cr"] is None else f"{r['f_cr']:.6g}"]
            if damped:
                row.append("∞" if r["f_cr_undamped"] is None else f"{r['f_cr_undamped']:.6g}")
            c.add_row(*row)
        print_table(console, c)


def _default_grid(disk, p) -> tuple[float, float]:
    """The speeds both absorber states are compared on: from 0.8 × the lower of the tuned
    disk's resonance of the excited nodal diameter (absorbers free) and the locked blade's
    resonance, to 1.2 × the locked resonance raised by the coupling's stiffening (a free
    absorber flattens the blade's peak and moves it below the locked resonance)."""
    from ..analysis import cyclic as cy
    from ..analysis.linear import locked_resonance_speeds

    res = cy.cyclic_resonance_speeds(disk)
    free = res["resonance_sigma"].values[int(res.attrs["excited_harmonic"])]
    free = free[np.isfinite(free)]
    held = locked_resonance_speeds(p)
    if not held.size:
        raise UserError("--sigma-min/--sigma-max: the locked blade has no resonance of this "
                        "order to centre the speeds on; give the σ range")
    kappa = float(disk.attrs["coupling"])
    lo = min([float(held.min())] + [float(r) for r in free])
    return 0.8 * lo, 1.2 * float(held.max()) * math.sqrt(1.0 + 4.0 * kappa)


@disk_app.command("mistuning")
@with_parameter_options
def disk_mistuning_command(
    inputs: dict | None = None,
    blades: BladesOpt = 24,
    coupling: CouplingOpt = 0.05,
    wave: WaveOpt = "backward",
    level: Annotated[list[float] | None, typer.Option(
        "--level", help="Mistuning level in [0, 1]: standard deviation (normal) or "
        "half-width (uniform) of the relative deviations. Repeat for several.")] = None,
    field: Annotated[str, typer.Option(
        "--field", help="Mistuned property: stiffness, tuning, mass_ratio, restitution or "
        "gap.")] = "stiffness",
    distribution: Annotated[str, typer.Option(
        "--distribution", help="normal or uniform.")] = "normal",
    samples: Annotated[int, typer.Option(
        "--samples", help=f"Mistuning samples per level, 1 to {_MAX_SAMPLES}.")] = 100,
    seed: Annotated[int, typer.Option(
        "--seed", help="Seed of the first sample (sample i uses seed + i), >= 0.")] = 0,
    absorbers: Annotated[str, typer.Option(
        "--absorbers", help="free (impact absorbers moving, linear) or locked (held: one "
        "coordinate per blade, Whitehead's model).")] = "free",
    zeta: Annotated[float | None, typer.Option(
        "--zeta", help="With --absorbers locked: modal damping ratio in [0, 1) of the "
        "locked modes (default ζ₁).")] = None,
    sigma_min: SigmaMinOpt = None,
    sigma_max: SigmaMaxOpt = None,
    points: Annotated[int, typer.Option(
        "--points", help=f"Speeds in the σ range, 2 to {_MAX_POINTS}.")] = 1001,
    plot: Annotated[Path | None, typer.Option(
        "--plot", help="Write the amplification factor vs mistuning level (PNG, PDF, SVG).")
    ] = None,
    as_json: JsonOpt = False,
) -> None:
    """Linear Monte Carlo of mistuned disks: the amplification factor (largest blade
    response over blades and speeds, over the tuned disk's) per mistuning level — median,
    95 %, 99 % and largest sample — beside Whitehead's bound (1 + √N)/2.

    The disk needs damping (--zeta1/--zeta2, or --zeta when locked). The σ range defaults
    to the design file's, else to one that holds the tuned disk's resonance of the excited
    nodal diameter (absorbers free) and the locked blade's, the same for both absorber
    states.
    """
    from ..analysis import cyclic as cy
    from ..outputs import check_file
    from ..structures.bladed_disk import DISTRIBUTIONS
    from ..structures.parameters import ParameterError

    levels = [0.02] if not level else list(level)
    for v in levels:
        if not math.isfinite(v) or not 0.0 <= v <= 1.0:
            raise UserError(f"--level = {v!r} is out of range: must be in [0, 1]")
    if field not in _FIELDS:
        raise UserError(f"--field = {field!r} is not valid: must be one of {', '.join(_FIELDS)}")
    if distribution not in DISTRIBUTIONS:
        raise UserError(f"--distribution = {distribution!r} is not valid: must be one of "
                        f"{', '.join(DISTRIBUTIONS)}")
    budget.check_size("--samples", samples, 1, _MAX_SAMPLES)
    if seed < 0:
        raise UserError(f"--seed = {seed!r} is out of range: must be an integer >= 0")
    if absorbers not in ("free", "locked"):
        raise UserError(f"--absorbers = {absorbers!r} is not valid: must be free or locked")
    locked = absorbers == "locked"
    if zeta is not None:
        if not locked:
            raise UserError("--zeta: only with --absorbers locked (free absorbers use ζ₁, ζ₂)")
        if not math.isfinite(zeta) or not 0.0 <= zeta < 1.0:
            raise UserError(f"--zeta = {zeta!r} is out of range: must be in [0, 1)")
    budget.check_size("--points", points, 2, _MAX_POINTS)
    solves = len(levels) * samples * points
    if solves > _MAX_SOLVES:
        raise UserError(f"--level × --samples × --points = {solves} disk solves is out of "
                        f"range: must be at most {_MAX_SOLVES}")
    loaded, disk = _disk(inputs, blades, coupling, wave)
    p = loaded.parameters
    # Undamped, a peak is as tall as the grid lets it come near the resonance: the ratio of
    # two such peaks measures the grid, not the mistuning.
    if locked and (zeta if zeta is not None else p.damping[0]) == 0.0:
        raise UserError("--zeta = 0 is out of range: the locked disk needs damping, must be "
                        "in (0, 1) (give --zeta or --zeta1)")
    if not locked and p.damping == (0.0, 0.0):
        raise UserError("--zeta1/--zeta2 = 0 is out of range: the disk needs damping, must be "
                        "in (0, 1) (e.g. --zeta1 0.01 --zeta2 0.01)")
    if plot is not None:
        check_file(plot, "--plot", "image")
    default = loaded.sigma_range if loaded.sigma_range and math.isfinite(
        loaded.sigma_range[1]) else None
    if default is None and (sigma_min is None or sigma_max is None):
        default = _default_grid(disk, p)
    lo, hi = _range(sigma_min, sigma_max, default or (0.0, 0.0))
    if lo <= 0.0:  # the forced response at rest is not an engine-order response
        raise UserError(f"--sigma-min = {lo!r} is out of range: must be > 0")
    if math.isinf(hi):
        raise UserError(f"--sigma-max = {hi!r} is out of range: must be finite")
    sig = np.linspace(lo, hi, points)
    try:
        ds = cy.mistuning_study(p, blades, coupling, levels, sig, samples=samples,
                                field=field, distribution=distribution, seed=seed,
                                locked=locked, zeta=zeta)
    except ParameterError as exc:
        # A deviation the design cannot take (e.g. e + r_j outside [0, 1]): name the options.
        if exc.field.startswith("mistuning."):
            raise UserError(f"--level/--field: {exc}") from None
        raise
    a = ds["amplification"].values  # (level, sample)
    rows = []
    for i, lv in enumerate(levels):
        k = int(np.argmax(a[i]))
        rows.append({
            "level": float(lv),
            "median": float(np.percentile(a[i], 50)),
            "p95": float(np.percentile(a[i], 95)),
            "p99": float(np.percentile(a[i], 99)),
            "max": float(a[i].max()),
            "mean": float(a[i].mean()),
            "above_bound": int(np.sum(a[i] > ds.attrs["whitehead_bound"])),
            "worst": {"seed": int(ds["seed"].values[k]),
                      "blade": int(ds["blade"].values[i, k]),
                      "sigma": float(ds["sigma_peak"].values[i, k]),
                      "participation": float(ds["participation"].values[i, k])},
            "amplification": [float(x) for x in a[i]],
        })
    out: dict[str, Any] = {
        "parameters": p.to_attrs(),
        "n_blades": blades, "coupling": float(coupling), "wave": wave,
        "field": field, "distribution": distribution, "samples": samples, "seed": seed,
        "absorbers": absorbers, "zeta": zeta, "sigma_range": [float(lo), float(hi)],
        "points": points, "tuned_peak": float(ds.attrs["tuned_peak"]),
        "whitehead_bound": float(ds.attrs["whitehead_bound"]),
        "levels": rows,
    }
    if plot is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from ..figures import disk as fd
        from ..figures import save_figure

        fig = fd.plot_amplification(ds)
        save_figure(fig, plot)
        plt.close(fig)
    if as_json:
        print_json("disk mistuning", out, [plot])
        return
    console = make_console()
    t = Table(title=f"Amplification factor of {samples} mistuned disks per level "
                    f"({field}, {distribution}, seeds {seed}…{seed + samples - 1})",
              caption=f"N={blades}, κ={coupling:g}, absorbers {absorbers}, σ in "
                      f"[{lo:.6g}, {hi:.6g}] ({points} speeds); Whitehead bound "
                      f"(1+√N)/2={out['whitehead_bound']:.6g}")
    for col in ("level", "median", "95 %", "99 %", "max", "worst blade", "worst σ",
                "> bound"):
        t.add_column(col, justify="right")
    for r in rows:
        t.add_row(f"{r['level']:g}", f"{r['median']:.6g}", f"{r['p95']:.6g}",
                  f"{r['p99']:.6g}", f"{r['max']:.6g}", str(r["worst"]["blade"]),
                  f"{r['worst']['sigma']:.6g}", str(r["above_bound"]))
    print_table(console, t)
    if plot is not None:
        console.print(f"wrote {plot}")
