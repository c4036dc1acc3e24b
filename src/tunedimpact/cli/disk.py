"""``tunedimpact disk``: a bladed disk of N paper blades, each with its absorber.

``disk linear`` is the tuned disk in cyclic coordinates (frequencies per nodal diameter,
the excited harmonic, resonance speeds per nodal diameter, f_cr; a Campbell or ZZENF
figure); ``disk mistuning`` is the linear Monte Carlo of the amplification factor. Both
call :mod:`tunedimpact.analysis.cyclic` and print its numbers unchanged. ``disk orbit``
is the tuned disk's travelling-wave orbit (:mod:`tunedimpact.analysis.travelling_wave`),
with a scan for its stability changes.
"""

from __future__ import annotations

import math
import os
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
from ._common import json_number as _num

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

BladesOpt = Annotated[int | None, typer.Option(
    "--blades", "-N", help="Number of blades N, 1 to 512 (default the design file's \\[disk] "
    "n_blades, else 24).")]
CouplingOpt = Annotated[float | None, typer.Option(
    "--coupling", help="Blade-to-blade coupling κ through the disk (over the blade spring), "
    "0 to 1e6 (default the design file's \\[disk], else 0.05).")]
WaveOpt = Annotated[str | None, typer.Option(
    "--wave", help="Engine-order wave: backward (blade j forced by f·cos(nστ − 2πnj/N)) or "
    "forward (default the design file's \\[disk], else backward).")]
SigmaMinOpt = Annotated[float | None, typer.Option("--sigma-min", help="Lower end of the σ range.")]
SigmaMaxOpt = Annotated[float | None, typer.Option("--sigma-max", help="Upper end of the σ range.")]


def _disk(inputs: dict, blades: int | None, coupling: float | None, wave: str | None):
    """The loaded design file and the tuned disk of its parameters (one line on bad input):
    N, κ and the wave from the options, else the design file's [disk] table, else 24,
    0.05, backward. Returns (loaded, disk, (N, κ, wave))."""
    from ..structures.bladed_disk import MAX_BLADES, bladed_disk
    from ..structures.parameters import ParameterError

    loaded = inputs_from_cli(**inputs)
    table = loaded.disk
    if blades is None:
        blades = table.n_blades if table is not None else 24
    if coupling is None:
        coupling = table.coupling if table is not None else 0.05
    if wave is None:
        wave = table.wave if table is not None else "backward"
    budget.check_size("--blades", blades, 1, MAX_BLADES)
    if not math.isfinite(coupling) or not 0.0 <= coupling <= 1e6:
        raise UserError(f"--coupling = {coupling!r} is out of range: must be in [0, 1e6]")
    if wave not in ("backward", "forward"):
        raise UserError(f"--wave = {wave!r} is not valid: must be backward or forward")
    try:
        disk = bladed_disk(loaded.parameters, blades, coupling, wave=wave)
    except ParameterError as exc:
        if exc.field == "order":  # a fractional order cannot travel round a disk
            raise UserError(f"--order{str(exc)[len(exc.field):]}") from None
        raise
    return loaded, disk, (int(blades), float(coupling), str(wave))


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
    blades: BladesOpt = None,
    coupling: CouplingOpt = None,
    wave: WaveOpt = None,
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
    loaded, disk, (blades, coupling, wave) = _disk(inputs, blades, coupling, wave)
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


def _compared_range(loaded, disk, p, sigma_min: float | None, sigma_max: float | None
                    ) -> tuple[float, float]:
    """The σ range of ``disk mistuning`` and ``disk worst-case``: the options, else the
    design file's finite range, else :func:`_default_grid` (checked by :func:`_range`)."""
    default = loaded.sigma_range if loaded.sigma_range and math.isfinite(
        loaded.sigma_range[1]) else None
    if default is None and (sigma_min is None or sigma_max is None):
        default = _default_grid(disk, p)
    return _range(sigma_min, sigma_max, default or (0.0, 0.0))


@disk_app.command("mistuning")
@with_parameter_options
def disk_mistuning_command(
    inputs: dict | None = None,
    blades: BladesOpt = None,
    coupling: CouplingOpt = None,
    wave: WaveOpt = None,
    level: Annotated[list[float] | None, typer.Option(
        "--level", help="Mistuning level in [0, 1]: standard deviation (normal) or "
        "half-width (uniform) of the relative deviations. Repeat for several (default the "
        "design file's \\[disk] mistuning_level, else 0.02).")] = None,
    field: Annotated[str | None, typer.Option(
        "--field", help="Mistuned property: stiffness, tuning, mass_ratio, restitution or "
        "gap (default the design file's, else stiffness).")] = None,
    distribution: Annotated[str | None, typer.Option(
        "--distribution", help="normal or uniform (default the design file's, else "
        "normal).")] = None,
    samples: Annotated[int | None, typer.Option(
        "--samples", help=f"Mistuning samples per level, 1 to {_MAX_SAMPLES} (default the "
        "design file's, else 100).")] = None,
    seed: Annotated[int | None, typer.Option(
        "--seed", help="Seed of the first sample (sample i uses seed + i), >= 0 (default "
        "the design file's, else 0).")] = None,
    absorbers: Annotated[str, typer.Option(
        "--absorbers", help="free (impact absorbers moving, linear), locked (held: one "
        "coordinate per blade, Whitehead's model) or impacting (the whole disk simulated "
        "with impacts at --impact-speed).")] = "free",
    zeta: Annotated[float | None, typer.Option(
        "--zeta", help="With --absorbers locked: modal damping ratio in [0, 1) of the "
        "locked modes (default ζ₁).")] = None,
    damping: Annotated[str, typer.Option(
        "--damping", help="Linear models: every_speed (modal damping recomputed at every "
        "σ, exact) or tuned_peak (held at the tuned disk's peak speed: one formula per "
        "disk, much faster with free absorbers).")] = "every_speed",
    impact_speed: Annotated[str | None, typer.Option(
        "--impact-speed", help="With --absorbers impacting: the rotor speed of the "
        "simulations (σ or with a unit, e.g. '900 rpm'; default the design file's "
        "operating speed).")] = None,
    periods: Annotated[int, typer.Option(
        "--periods", help="With --absorbers impacting: forcing periods simulated per disk "
        "(the last fifth recorded), 10 to 100000.")] = 1000,
    sigma_min: SigmaMinOpt = None,
    sigma_max: SigmaMaxOpt = None,
    points: Annotated[int, typer.Option(
        "--points", help=f"Speeds in the σ range, 2 to {_MAX_POINTS}.")] = 1001,
    out: Annotated[Path | None, typer.Option(
        "--out", "-o", help="Run as a resumable study into this Zarr store (the study "
        "engine: Dask workers, a stored sample dimension with its seeds; run again to "
        "resume).")] = None,
    workers: Annotated[int, typer.Option(
        "--workers", help="With --out: worker processes (1: serial; 0: one per core).")] = 1,
    overwrite: Annotated[bool, typer.Option(
        "--overwrite", help="With --out: replace a store that tunedimpact made.")] = False,
    plot: Annotated[Path | None, typer.Option(
        "--plot", help="Write the amplification factor vs mistuning level (PNG, PDF, SVG).")
    ] = None,
    figure: Annotated[str, typer.Option(
        "--figure", help="What --plot draws: percentiles (50/95/99 % and the largest vs "
        "level) or distribution (one violin per level).")] = "percentiles",
    as_json: JsonOpt = False,
) -> None:
    """Monte Carlo of mistuned disks: the amplification factor (largest blade response over
    blades and speeds, over the tuned disk's) per mistuning level — median, 95 %, 99 % and
    largest sample, the blade and localisation of the worst — beside Whitehead's bound
    (1 + √N)/2.

    The disk needs damping (--zeta1/--zeta2, or --zeta when locked). The σ range defaults
    to the design file's, else to one that holds the tuned disk's resonance of the excited
    nodal diameter (absorbers free) and the locked blade's, the same for both absorber
    states. --absorbers impacting simulates every sample at one speed (the disk's damping
    makes the record settle; the share of settled samples is reported). With --out the
    samples are a resumable study (`tunedimpact study` on a written spec does the same).
    """
    from ..analysis import cyclic as cy
    from ..outputs import check_file, check_store
    from ..structures.bladed_disk import DISTRIBUTIONS
    from ..structures.parameters import ParameterError

    loaded, disk, (blades, coupling, wave) = _disk(inputs, blades, coupling, wave)
    table = loaded.disk
    if level is None:
        level = [table.mistuning_level if table is not None and table.mistuning_level
                 else 0.02]
    levels = list(level)
    field = field or (table.mistuning_field if table is not None else "stiffness")
    if distribution is None:
        distribution = "normal"
        if table is not None and table.mistuning_distribution in DISTRIBUTIONS:
            distribution = table.mistuning_distribution
    samples = samples if samples is not None else (
        table.mistuning_samples if table is not None else 100)
    seed = seed if seed is not None else (table.mistuning_seed if table is not None else 0)
    for v in levels:
        if not math.isfinite(v) or not 0.0 <= v <= 1.0:
            raise UserError(f"--level = {v!r} is out of range: must be in [0, 1]")
    if len(set(levels)) != len(levels):
        raise UserError(f"--level = {levels!r} is not valid: must be distinct levels")
    if field not in _FIELDS:
        raise UserError(f"--field = {field!r} is not valid: must be one of {', '.join(_FIELDS)}")
    if distribution not in DISTRIBUTIONS:
        raise UserError(f"--distribution = {distribution!r} is not valid: must be one of "
                        f"{', '.join(DISTRIBUTIONS)}")
    budget.check_size("--samples", samples, 1, _MAX_SAMPLES)
    if seed < 0:
        raise UserError(f"--seed = {seed!r} is out of range: must be an integer >= 0")
    if absorbers not in ("free", "locked", "impacting"):
        raise UserError(f"--absorbers = {absorbers!r} is not valid: must be free, locked or "
                        "impacting")
    if damping not in ("every_speed", "tuned_peak"):
        raise UserError(f"--damping = {damping!r} is not valid: must be every_speed or "
                        "tuned_peak")
    locked = absorbers == "locked"
    if zeta is not None:
        if not locked:
            raise UserError("--zeta: only with --absorbers locked (free absorbers use ζ₁, ζ₂)")
        if not math.isfinite(zeta) or not 0.0 <= zeta < 1.0:
            raise UserError(f"--zeta = {zeta!r} is out of range: must be in [0, 1)")
    budget.check_size("--points", points, 2, _MAX_POINTS)
    budget.check_size("--periods", periods, 10, 100_000)
    solves = len(levels) * samples * (points if absorbers != "impacting" else periods // 10)
    if solves > _MAX_SOLVES:
        raise UserError(f"--level × --samples × --points = {solves} disk solves is out of "
                        f"range: must be at most {_MAX_SOLVES}")
    max_workers = budget.MAX_WORKERS_PER_CORE * (os.cpu_count() or 1)
    if not 0 <= workers <= max_workers:
        raise UserError(f"--workers = {workers} is out of range: must be in [0, {max_workers}]")
    if out is None and (workers != 1 or overwrite):
        opt = f"--workers = {workers}" if workers != 1 else "--overwrite"
        raise UserError(f"{opt} is not valid: must be given with --out (a run without a "
                        "store is serial and writes nothing)")
    p = loaded.parameters
    # Undamped, a peak is as tall as the grid lets it come near the resonance: the ratio of
    # two such peaks measures the grid, not the mistuning.
    if locked and (zeta if zeta is not None else p.damping[0]) == 0.0:
        raise UserError("--zeta = 0 is out of range: the locked disk needs damping, must be "
                        "in (0, 1) (give --zeta or --zeta1)")
    if not locked and p.damping == (0.0, 0.0):
        raise UserError("--zeta1/--zeta2 = 0 is out of range: the disk needs damping, must be "
                        "in (0, 1) (e.g. --zeta1 0.01 --zeta2 0.01)")
    if figure not in ("percentiles", "distribution"):
        raise UserError(f"--figure = {figure!r} is not valid: must be percentiles or "
                        "distribution")
    if plot is not None:
        check_file(plot, "--plot", "image")
    if out is not None:
        check_store(out, "--out", overwrite=overwrite, fmt="zarr")  # before any work
    impact_sigma = None
    if absorbers == "impacting":
        if impact_speed is not None:
            impact_sigma = float(sigma_from_cli([impact_speed], loaded.design,
                                                "--impact-speed")[0])
        elif len(loaded.sigmas) == 1:
            impact_sigma = loaded.sigmas[0]
        else:
            raise UserError("--impact-speed is missing: must be given with --absorbers "
                            "impacting (the design file gives no single operating speed)")
        if not 0.0 < impact_sigma <= 1e6:
            raise UserError(f"--impact-speed = {impact_speed!r} is out of range: must be a "
                            "speed σ in (0, 1e6]")
    lo, hi = _compared_range(loaded, disk, p, sigma_min, sigma_max)
    if lo <= 0.0:  # the forced response at rest is not an engine-order response
        raise UserError(f"--sigma-min = {lo!r} is out of range: must be > 0")
    if math.isinf(hi):
        raise UserError(f"--sigma-max = {hi!r} is out of range: must be finite")
    sig = np.linspace(lo, hi, points)
    run = {"p": p, "blades": blades, "coupling": coupling, "wave": wave, "levels": levels,
           "field": field, "distribution": distribution, "samples": samples, "seed": seed,
           "absorbers": absorbers, "zeta": zeta, "damping": damping, "sig": sig,
           "impact_sigma": impact_sigma, "periods": periods, "figure": figure}
    try:
        if out is not None:
            ds = _mistuning_store(run, out, workers, overwrite)
        elif absorbers == "impacting":
            ds = _mistuning_impacting(run)
        else:
            d_sig = None
            if damping == "tuned_peak":
                from ..analysis.mistuning import damping_speed

                d_sig = damping_speed(disk, sig, locked=locked, zeta=zeta, damping=damping)
            ds = cy.mistuning_study(p, blades, coupling, levels, sig, samples=samples,
                                    field=field, distribution=distribution, seed=seed,
                                    locked=locked, zeta=zeta, damping_sigma=d_sig)
    except ParameterError as exc:
        # A deviation the design cannot take (e.g. e + r_j outside [0, 1]): name the options.
        if exc.field.startswith(("mistuning.", "structure.mistuning")):
            raise UserError(f"--level/--field: {exc}") from None
        raise
    _report_mistuning(ds, run, out, plot, as_json, lo, hi, points)


def _mistuning_spec(run: dict) -> dict:
    """The ``disk_mistuning`` study spec of a ``disk mistuning`` run."""
    p = run["p"]
    model = run["absorbers"]
    structure = {"builder": "bladed_disk", "mass_ratio": p.mass_ratio, "alpha": p.alpha,
                 "delta": p.delta, "tuning": p.tuning, "order": float(p.order),
                 "restitution": p.restitution, "force": p.force, "zeta1": p.damping[0],
                 "zeta2": p.damping[1], "impact_law": p.impact_law,
                 "n_blades": float(run["blades"]), "coupling": run["coupling"],
                 "wave": run["wave"], "mistuning_distribution": run["distribution"],
                 "mistuning_seed": float(run["seed"])}
    sig = run["sig"]
    options: dict[str, Any] = {"models": model, "damping": run["damping"]}
    if run["zeta"] is not None:
        options["locked_damping"] = run["zeta"]
    if model == "impacting":
        options.update(impact_sigma=run["impact_sigma"],
                       transient_periods=run["periods"] - run["periods"] // 5,
                       record_periods=run["periods"] // 5)
    return {"analysis": "disk_mistuning",
            "title": f"disk mistuning: N = {run['blades']}, {run['field']}, {model}",
            "structure": structure,
            "grid": {f"mistuning_{run['field']}": run["levels"],
                     "sample": {"start": 0, "stop": run["samples"] - 1,
                                "num": run["samples"]}},
            "sweep": {"sigma": {"start": float(sig[0]), "stop": float(sig[-1]),
                                "num": int(sig.size)}},
            "options": options}


def _mistuning_store(run: dict, out: Path, workers: int, overwrite: bool):
    """Run the samples as a resumable study; the result in mistuning_study's layout."""
    import xarray as xr

    from ..analysis import cyclic as cy
    from ..studies.spec import SpecError
    from ..studies.study import make_executor, parse_spec, run_study
    from ._common import lazy_progress

    spec = parse_spec(_mistuning_spec(run))
    console = make_console(stderr=True)
    try:
        with lazy_progress("disk_mistuning", math.prod(spec.shape), console) as bar, \
                make_executor(workers or None) as ex:
            ds = run_study(spec, out, executor=ex, overwrite=overwrite,
                           progress=bar,
                           log=lambda line: console.print(line))
    except SpecError as exc:
        if exc.field != "store":
            raise
        # a store of another run: name the option the user gave
        raise UserError(f"--out = {str(out)!r} is not valid: must be a store of this same "
                        "run (it holds another: give another --out, or --overwrite)") from None
    m = run["absorbers"]
    dim = f"mistuning_{run['field']}"
    failed = int((ds["status"] != 0).sum())
    if failed:
        first = str(ds["message"].values[ds["status"].values != 0][0])
        raise UserError(f"--out: {failed} samples failed in {out} (first: {first})")
    res = xr.Dataset({k: ds[f"{k}_{m}"] for k in ("amplification", "blade", "participation",
                                                 "localised_blades")
                      if f"{k}_{m}" in ds})
    if f"sigma_peak_{m}" in ds:
        res["sigma_peak"] = ds[f"sigma_peak_{m}"]
    if m == "impacting":
        res["settled"] = ds["settled_impacting"]
    res = res.rename({dim: "level"}).assign_coords(seed=("sample", ds["seed"].values[0]))
    return res.assign_attrs(tuned_peak=float(ds[f"tuned_peak_{m}"].values.flat[0]),
                            whitehead_bound=cy.whitehead_bound(run["blades"]),
                            n_blades=run["blades"], locked=int(m == "locked"),
                            field=run["field"], distribution=run["distribution"])


def _mistuning_impacting(run: dict):
    """The impacting Monte Carlo in this process (no store)."""
    import xarray as xr

    from ..analysis import cyclic as cy
    from ..analysis.mistuning import impacting_sample
    from ..structures.bladed_disk import Mistuning, bladed_disk

    p, n = run["p"], run["blades"]
    tuned = bladed_disk(p, n, run["coupling"], wave=run["wave"])
    rows = {k: np.zeros((len(run["levels"]), run["samples"]))
            for k in ("amplification", "blade", "participation", "localised_blades", "settled")}
    tuned_peak = math.nan
    for i, lv in enumerate(run["levels"]):
        for s in range(run["samples"]):
            mis = Mistuning.random(n, **{run["field"]: lv}, distribution=run["distribution"],
                                   seed=run["seed"] + s)
            d = bladed_disk(p, n, run["coupling"], mis, wave=run["wave"])
            r = impacting_sample(d, run["impact_sigma"],
                                 transient_periods=run["periods"] - run["periods"] // 5,
                                 record_periods=run["periods"] // 5, tuned=tuned)
            tuned_peak = r["tuned_peak"]
            for k in rows:
                rows[k][i, s] = r[k]
    dims = ("level", "sample")
    return xr.Dataset({k: (dims, v) for k, v in rows.items()},
                      coords={"level": list(run["levels"]),
                              "seed": ("sample", run["seed"] + np.arange(run["samples"]))},
                      attrs={"tuned_peak": tuned_peak,
                             "whitehead_bound": cy.whitehead_bound(n),
                             "n_blades": n, "locked": 0, "field": run["field"],
                             "distribution": run["distribution"]})


def _report_mistuning(ds, run: dict, out: Path | None, plot: Path | None, as_json: bool,
                      lo: float, hi: float, points: int) -> None:
    a = ds["amplification"].values  # (level, sample)
    levels = run["levels"]
    rows = []
    for i, lv in enumerate(levels):
        k = int(np.argmax(a[i]))
        worst = {"seed": int(ds["seed"].values[k]), "blade": int(ds["blade"].values[i, k]),
                 "participation": float(ds["participation"].values[i, k]),
                 "localised_blades": int(ds["localised_blades"].values[i, k])}
        if "sigma_peak" in ds:
            worst["sigma"] = float(ds["sigma_peak"].values[i, k])
        row = {
            "level": float(lv),
            "median": float(np.percentile(a[i], 50)),
            "p95": float(np.percentile(a[i], 95)),
            "p99": float(np.percentile(a[i], 99)),
            "max": float(a[i].max()),
            "mean": float(a[i].mean()),
            "stderr": float(a[i].std(ddof=1) / math.sqrt(a[i].size)) if a[i].size > 1
            else None,
            "above_bound": int(np.sum(a[i] > ds.attrs["whitehead_bound"])),
            "median_localised_blades": float(np.median(ds["localised_blades"].values[i])),
            "worst": worst,
            "amplification": [float(x) for x in a[i]],
        }
        if "settled" in ds:
            row["settled"] = float(np.mean(ds["settled"].values[i]))
        rows.append(row)
    p = run["p"]
    result: dict[str, Any] = {
        "parameters": p.to_attrs(),
        "n_blades": run["blades"], "coupling": float(run["coupling"]), "wave": run["wave"],
        "field": run["field"], "distribution": run["distribution"],
        "samples": run["samples"], "seed": run["seed"], "absorbers": run["absorbers"],
        "zeta": run["zeta"], "damping": run["damping"],
        "sigma_range": [float(lo), float(hi)], "points": points,
        "impact_sigma": run["impact_sigma"],
        "periods": run["periods"] if run["absorbers"] == "impacting" else None,
        "tuned_peak": float(ds.attrs["tuned_peak"]),
        "whitehead_bound": float(ds.attrs["whitehead_bound"]),
        "store": None if out is None else str(out),
        "levels": rows,
    }
    if plot is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from ..figures import disk as fd
        from ..figures import save_figure

        fig = (fd.plot_amplification_distribution(ds) if run["figure"] == "distribution"
               else fd.plot_amplification(ds))
        save_figure(fig, plot)
        plt.close(fig)
    if as_json:
        print_json("disk mistuning", result, [out, plot])
        return
    console = make_console()
    where = (f"σ = {run['impact_sigma']:.6g}, {run['periods']} periods simulated"
             if run["absorbers"] == "impacting" else
             f"σ in [{lo:.6g}, {hi:.6g}] ({points} speeds)")
    t = Table(title=f"Amplification factor of {run['samples']} mistuned disks per level "
                    f"({run['field']}, {run['distribution']}, seeds {run['seed']}…"
                    f"{run['seed'] + run['samples'] - 1})",
              caption=f"N={run['blades']}, κ={run['coupling']:g}, absorbers "
                      f"{run['absorbers']}, {where}; Whitehead bound (1+√N)/2="
                      f"{result['whitehead_bound']:.6g} (one coordinate per blade)")
    cols = ["level", "median", "95 %", "99 %", "max", "worst blade", "worst σ",
            "blades (90 %)", "> bound"]
    if "settled" in ds:
        cols.append("settled")
    for col in cols:
        t.add_column(col, justify="right")
    for r in rows:
        cells = [f"{r['level']:g}", f"{r['median']:.6g}", f"{r['p95']:.6g}",
                 f"{r['p99']:.6g}", f"{r['max']:.6g}", str(r["worst"]["blade"]),
                 f"{r['worst']['sigma']:.6g}" if "sigma" in r["worst"] else "",
                 f"{r['median_localised_blades']:g}", str(r["above_bound"])]
        if "settled" in r:
            cells.append(f"{100 * r['settled']:.0f} %")
        t.add_row(*cells)
    print_table(console, t)
    if out is not None:
        console.print(f"wrote {out}")
    if plot is not None:
        console.print(f"wrote {plot}")


@disk_app.command("simulate")
@with_parameter_options
def disk_simulate_command(
    inputs: dict | None = None,
    blades: BladesOpt = None,
    coupling: CouplingOpt = None,
    wave: WaveOpt = None,
    speed: Annotated[str | None, typer.Option(
        "--speed", help="Rotor speed: σ or with a unit ('900 rpm'; needs a physical "
        "design). Default the design file's operating speed.")] = None,
    level: Annotated[float | None, typer.Option(
        "--level", help="Mistuning level in [0, 1] of this disk (default the design "
        "file's \\[disk] mistuning_level, else 0: tuned).")] = None,
    field: Annotated[str | None, typer.Option(
        "--field", help="Mistuned property: stiffness, tuning, mass_ratio, restitution or "
        "gap (default the design file's, else stiffness).")] = None,
    distribution: Annotated[str | None, typer.Option(
        "--distribution", help="normal, uniform or alternating (default the design "
        "file's, else normal).")] = None,
    seed: Annotated[int | None, typer.Option(
        "--seed", help="Seed of the random mistuning, >= 0 (default the design file's "
        "mistuning_seed, else 0).")] = None,
    periods: Annotated[int, typer.Option(
        "--periods", help="Forcing periods simulated from rest, 10 to 100000; the last "
        "--record of them are read.")] = 1000,
    record: Annotated[int | None, typer.Option(
        "--record", help="Periods recorded at the end, 2 to --periods (default a fifth).")
    ] = None,
    as_json: JsonOpt = False,
) -> None:
    """Simulate the whole disk with impacts (one constraint pair per absorber: impacts,
    chatter and sticking on every blade) from rest at one speed; per blade the largest
    |x_j| and |y_j| over the recorded periods and its impacts, the blade of the largest
    response and how many blades carry it, and whether the record has settled (its two
    halves within 2 %; the disk needs damping for that).
    """
    from ..analysis import cyclic as cy
    from ..analysis.mistuning import SETTLED_TOLERANCE, dwell_periods, impacting_peaks
    from ..structures.bladed_disk import DESIGN_DISTRIBUTIONS, Mistuning, bladed_disk
    from ..structures.parameters import ParameterError

    loaded, tuned, (blades, coupling, wave) = _disk(inputs, blades, coupling, wave)
    table = loaded.disk
    level = level if level is not None else (table.mistuning_level if table is not None
                                             else 0.0)
    field = field or (table.mistuning_field if table is not None else "stiffness")
    distribution = distribution or (table.mistuning_distribution if table is not None
                                    else "normal")
    seed = seed if seed is not None else (table.mistuning_seed if table is not None else 0)
    if not math.isfinite(level) or not 0.0 <= level <= 1.0:
        raise UserError(f"--level = {level!r} is out of range: must be in [0, 1]")
    if field not in _FIELDS:
        raise UserError(f"--field = {field!r} is not valid: must be one of {', '.join(_FIELDS)}")
    if distribution not in DESIGN_DISTRIBUTIONS:
        raise UserError(f"--distribution = {distribution!r} is not valid: must be one of "
                        f"{', '.join(DESIGN_DISTRIBUTIONS)}")
    if seed < 0:
        raise UserError(f"--seed = {seed!r} is out of range: must be an integer >= 0")
    budget.check_size("--periods", periods, 10, 100_000)
    record = periods // 5 if record is None else record
    if not 2 <= record <= periods:
        raise UserError(f"--record = {record!r} is out of range: must be in [2, {periods}]")
    if speed is not None:
        sigma = float(sigma_from_cli([speed], loaded.design)[0])
    elif len(loaded.sigmas) == 1:
        sigma = loaded.sigmas[0]
    else:
        raise UserError("--speed is missing: must be given (σ, or a speed with a unit; the "
                        "design file gives no single operating speed)")
    if not 0.0 < sigma <= 1e6:
        raise UserError(f"--speed = {speed!r} is out of range: must be a speed σ in (0, 1e6]")
    mis = None
    if level:
        kw = {field: level}
        mis = (Mistuning.alternating(blades, **kw) if distribution == "alternating" else
               Mistuning.random(blades, **kw, distribution=distribution, seed=seed))
    try:
        disk = bladed_disk(loaded.parameters, blades, coupling, mis, wave=wave)
    except ParameterError as exc:
        if exc.field.startswith("mistuning."):
            raise UserError(f"--level/--field: {exc}") from None
        raise
    import time

    t0 = time.perf_counter()
    r = impacting_peaks(disk, sigma, transient_periods=periods - record,
                        record_periods=record)
    elapsed = time.perf_counter() - t0
    x = r["peaks"]
    part, count = cy.localisation(x)
    j = int(np.argmax(x))
    settled = (r["status"] == "T_END" and r["peak_change"] <= SETTLED_TOLERANCE
               and periods - record >= dwell_periods(disk))
    rpm = None
    if loaded.design is not None:
        from ..structures.units import speed_from_sigma

        rpm = float(speed_from_sigma(sigma, loaded.design, "rpm"))
    out: dict[str, Any] = {
        "parameters": loaded.parameters.to_attrs(),
        "n_blades": blades, "coupling": coupling, "wave": wave,
        "mistuning": disk.attrs["mistuning"], "sigma": sigma, "rpm": rpm,
        "periods": periods, "record_periods": record,
        "blades": [{"blade": i, "x_max": float(x[i]),
                    "y_max": float(r["absorber_peaks"][i]) if i < r["absorber_peaks"].size
                    else None, "impacts": int(r["impacts"][i])} for i in range(blades)],
        "x_max": float(x[j]), "blade_max": j, "participation": float(part),
        "localised_blades": int(count), "impacts_record": int(r["impacts"].sum()),
        "impacts_transient": r["transient_impacts"],
        "peak_change": float(r["peak_change"]), "settled": bool(settled),
        "simulation_status": r["status"], "elapsed_s": round(elapsed, 3),
    }
    if as_json:
        print_json("disk simulate", out)
        return
    console = make_console()
    t = Table(title=f"Disk of {blades} blades with impacts at σ = {sigma:.6g}"
                    + (f" ({rpm:.1f} rpm)" if rpm is not None else "")
                    + f": the last {record} of {periods} forcing periods")
    for col in ("blade", "max |x_j|", "max |y_j|", "impacts"):
        t.add_column(col, justify="right")
    for b in out["blades"]:
        t.add_row(str(b["blade"]), f"{b['x_max']:.6g}",
                  "" if b["y_max"] is None else f"{b['y_max']:.6g}", str(b["impacts"]))
    print_table(console, t)
    console.print(f"κ = {coupling:g}, mistuning: {disk.attrs['mistuning']}; largest |x| = "
                  f"{x[j]:.6g} on blade {j}; {count} blades hold 90 % of Σx² "
                  f"(participation {part:.3g}); {out['impacts_record']} impacts in the record; "
                  f"{'settled' if settled else 'NOT settled'} (the record halves differ by "
                  f"{100 * r['peak_change']:.2g} %, tolerance {100 * SETTLED_TOLERANCE:g} %; "
                  f"transient {periods - record} periods, needs "
                  f"{dwell_periods(disk):.4g} = 4/(2πζ))",
                  soft_wrap=True)


@disk_app.command("worst-case")
@with_parameter_options
def disk_worst_case_command(
    inputs: dict | None = None,
    blades: BladesOpt = None,
    coupling: CouplingOpt = None,
    level: Annotated[float | None, typer.Option(
        "--level", help="Bound on the blade-stiffness deviations |δ_j| ≤ level, in (0, 0.5] "
        "(default the design file's \\[disk] mistuning_level, else 0.02).")] = None,
    absorbers: Annotated[str, typer.Option(
        "--absorbers", help="locked (Whitehead's model; modal damping recomputed at every "
        "speed) or free (linear; modal damping of each pattern held at the tuned disk's "
        "peak speed).")] = "locked",
    zeta: Annotated[float | None, typer.Option(
        "--zeta", help="With --absorbers locked: modal damping ratio in (0, 1) (default ζ₁).")
    ] = None,
    samples: Annotated[int, typer.Option(
        "--samples", help="Uniform Monte Carlo samples within the bound first (their two "
        "worst start the optimiser), 0 to 100000.")] = 200,
    starts: Annotated[int, typer.Option(
        "--starts", help="Random optimiser starts besides those, 0 to 100.")] = 2,
    seed: Annotated[int, typer.Option("--seed", help="Seed of samples and starts, >= 0.")] = 0,
    sigma_min: SigmaMinOpt = None,
    sigma_max: SigmaMaxOpt = None,
    points: Annotated[int, typer.Option(
        "--points", help="Speeds in the σ range, 2 to 20000.")] = 401,
    as_json: JsonOpt = False,
) -> None:
    """Worst-case blade-stiffness mistuning within a bound: an optimiser (L-BFGS-B from the
    worst Monte Carlo samples and random starts) maximises the amplification factor over the
    pattern; the pattern, its factor, blade and localisation, against the Monte Carlo's
    largest and Whitehead's bound (1 + √N)/2.
    """
    from ..analysis import cyclic as cy
    from ..analysis.mistuning import worst_case
    from ..structures.bladed_disk import Mistuning

    loaded, disk, (blades, coupling, _wave) = _disk(inputs, blades, coupling, None)
    table = loaded.disk
    if level is None:
        level = table.mistuning_level if table is not None and table.mistuning_level else 0.02
    if not math.isfinite(level) or not 0.0 < level <= 0.5:
        raise UserError(f"--level = {level!r} is out of range: must be in (0, 0.5]")
    if absorbers not in ("locked", "free"):
        raise UserError(f"--absorbers = {absorbers!r} is not valid: must be locked or free")
    locked = absorbers == "locked"
    if blades < 2:
        raise UserError(f"--blades = {blades} is out of range: must be >= 2 for a worst case")
    if zeta is not None and (not locked or not math.isfinite(zeta) or not 0.0 < zeta < 1.0):
        raise UserError(f"--zeta = {zeta!r} is not valid: must be in (0, 1), with --absorbers "
                        "locked")
    budget.check_size("--samples", samples, 0, 100_000)
    budget.check_size("--starts", starts, 0, 100)
    budget.check_size("--points", points, 2, 20_000)
    if seed < 0:
        raise UserError(f"--seed = {seed!r} is out of range: must be an integer >= 0")
    p = loaded.parameters
    if (zeta if zeta is not None and locked else p.damping[0]) == 0.0:
        raise UserError("--zeta1 = 0 is out of range: the disk needs damping, must be in "
                        "(0, 1) (give --zeta1, or --zeta when locked)")
    if samples == 0 and starts == 0:
        raise UserError("--starts = 0 is out of range: must be >= 1 when --samples is 0")
    lo, hi = _compared_range(loaded, disk, p, sigma_min, sigma_max)
    if lo <= 0.0 or math.isinf(hi):
        raise UserError(f"--sigma-min/--sigma-max = {lo!r}, {hi!r} is out of range: must be a "
                        "finite range above 0")
    sig = np.linspace(lo, hi, points)
    damping = "every_speed" if locked else "tuned_peak"
    mc_max, initial = None, None
    if samples:
        from ..analysis.mistuning import damping_speed

        d_sig = damping_speed(disk, sig, locked=locked, zeta=zeta, damping=damping)
        mc = cy.mistuning_study(p, blades, coupling, [level], sig, samples=samples,
                                distribution="uniform", seed=seed, locked=locked, zeta=zeta,
                                damping_sigma=d_sig)
        a = mc["amplification"].values[0]
        mc_max = float(a.max())
        top = np.argsort(a)[-2:]
        initial = [Mistuning.random(blades, stiffness=level, distribution="uniform",
                                    seed=seed + int(i)).stiffness for i in top]
    w = worst_case(p, blades, coupling, level, sig, locked=locked, zeta=zeta,
                   damping=damping, starts=starts, seed=seed, initial=initial)
    out: dict[str, Any] = {
        "parameters": p.to_attrs(), "n_blades": blades, "coupling": coupling,
        "level": level, "absorbers": absorbers, "sigma_range": [lo, hi], "points": points,
        "damping": damping, "damping_sigma": _num(float(w.attrs["damping_sigma"])),
        "amplification": float(w["amplification"]), "blade": int(w["blade"]),
        "sigma": float(w["sigma_peak"]), "participation": float(w["participation"]),
        "localised_blades": int(w["localised_blades"]),
        "pattern": [float(v) for v in w["pattern"].values],
        "monte_carlo_samples": samples, "monte_carlo_max": mc_max,
        "whitehead_bound": float(w.attrs["whitehead_bound"]),
        "starts": [float(v) for v in w["start_amplification"].values],
    }
    if as_json:
        print_json("disk worst-case", out)
        return
    console = make_console()
    console.print(
        f"worst blade-stiffness mistuning within ±{level:g} (N = {blades}, κ = {coupling:g}, "
        f"absorbers {absorbers}): amplification {out['amplification']:.6g} on blade "
        f"{out['blade']} at σ = {out['sigma']:.6g}, {out['localised_blades']} blades hold "
        f"90 % of Σx²" + (f"; Monte Carlo largest of {samples}: {mc_max:.6g}" if mc_max
                           else "") + f"; Whitehead bound {out['whitehead_bound']:.6g}",
        soft_wrap=True)
    console.print("pattern δ_j: " + " ".join(f"{v:+.4f}" for v in out["pattern"]),
                  soft_wrap=True)


#: Most grid points of a ``disk orbit --scan`` (each a Newton solve on one shift interval).
_MAX_SCAN_POINTS = 2001
#: Names of the API's event classes (``stability_changes``) in the table.
_EVENT_CLASS = {"all": "all perturbations", "wave": "wave-keeping",
                "breaking": "symmetry-breaking"}


def _complex(z: complex) -> list[float]:
    """A complex number as [real, imag] for JSON (which has no complex type)."""
    return [float(z.real), float(z.imag)]


def _mode_kind(wave_keeping: bool) -> str:
    return "wave-keeping" if wave_keeping else "symmetry-breaking"


def _scan_range(option: str, pair: tuple[float, float]) -> tuple[float, float]:
    """A scan's (low, high): finite, 0 < low < high ≤ 1e6 (one line naming the option)."""
    lo, hi = (float(v) for v in pair)
    if not (math.isfinite(lo) and math.isfinite(hi)) or not 0.0 < lo < hi <= 1e6:
        raise UserError(f"{option} = {lo!r} {hi!r} is out of range: must be two values "
                        "0 < low < high <= 1e6")
    return lo, hi


def _orbit_record(o) -> dict[str, Any]:
    """The JSON fields of one TravellingWaveOrbit (the API's numbers unchanged)."""
    sym = o.symmetry
    return {
        "period": o.period_time, "interval": o.interval, "shift": sym.shift,
        "fraction": sym.fraction, "steps": sym.steps, "forced_harmonic": sym.q,
        "nodal_diameter": sym.h, "impacts": len(o.times),
        "peak_blade": o.peak_blade, "peak_absorber": o.peak_absorber,
        "physical": o.physical, "max_multiplier": o.max_multiplier,
        "multiplier": _complex(o.multipliers[0]),
        "shift_multiplier": _complex(o.shift_multipliers[0]),
        "stable": o.stable, "stability": o.stability,
        "critical_mode": {"kind": _mode_kind(o.symmetric_perturbation),
                          "nodal_diameter": o.critical_harmonic, "block": int(o.block[0])},
        "max_multiplier_wave": o.max_multiplier_wave,
        "max_multiplier_breaking": o.max_multiplier_breaking,
        "residual": o.residual, "iterations": o.iterations,
    }


@disk_app.command("orbit")
@with_parameter_options
def disk_orbit_command(
    inputs: dict | None = None,
    blades: BladesOpt = None,
    coupling: CouplingOpt = None,
    wave: WaveOpt = None,
    speed: Annotated[str | None, typer.Option(
        "--speed", help="Rotor speed: σ or with a unit ('900 rpm'; needs a physical "
        "design). Default the design file's operating speed; not used by --scan.")] = None,
    level: Annotated[float | None, typer.Option(
        "--level", help="Mistuning level (default the design file's \\[disk] "
        "mistuning_level, else 0); must be 0: a travelling wave needs the tuned disk.")
    ] = None,
    branch: Annotated[int | None, typer.Option(
        "--branch", help="Root of the sector's symmetric orbit that seeds Newton, 0 or 1 "
        "(default a physical stable one).")] = None,
    scan: Annotated[tuple[float, float] | None, typer.Option(
        "--scan", metavar="SIGMA_MIN SIGMA_MAX", help="Scan σ over this range (--points "
        "speeds, each orbit seeding the next) and locate where the wave changes stability.")
    ] = None,
    scan_force: Annotated[tuple[float, float] | None, typer.Option(
        "--scan-force", metavar="F_MIN F_MAX", help="Scan the force amplitude f over this "
        "range at --speed and locate where the wave changes stability.")] = None,
    points: Annotated[int, typer.Option(
        "--points", help=f"Grid points of a scan, 2 to {_MAX_SCAN_POINTS}.")] = 21,
    out: Annotated[Path | None, typer.Option(
        "--out", "-o", help="Write the orbit's dataset (with a scan: the curve) to this "
        "netCDF file.")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Travelling-wave orbit of the tuned disk (z(τ + δ) = P^r z(τ)) by Newton on one shift
    interval δ: impacts per interval, peak blade |x| and absorber |y|, whether it is
    physical, the largest Floquet multiplier over all N-sector perturbations and the kind
    of the most unstable mode (wave-keeping, or symmetry-breaking: the onset of
    localisation) with its nodal diameter. --scan / --scan-force locate the stability
    changes along σ or f. Mistuned disks have no such orbit and are refused.
    """
    from ..analysis import travelling_wave as tw
    from ..outputs import check_file
    from ..structures.parameters import ParameterError

    loaded, disk, (blades, coupling, wave) = _disk(inputs, blades, coupling, wave)
    table = loaded.disk
    source = ""
    if level is None:
        level = table.mistuning_level if table is not None else 0.0
        source = " (the design file's [disk] mistuning_level)"
    if level != 0.0:
        raise UserError(f"--level = {level!r}{source} is not valid: must be 0 (a mistuned disk "
                        "has no cyclic symmetry, so no travelling-wave orbit; give --level 0 "
                        "for the tuned disk, or simulate the mistuned one with 'disk "
                        "simulate')")
    if branch is not None and branch not in (0, 1):
        raise UserError(f"--branch = {branch!r} is not valid: must be 0 or 1")
    if scan is not None and scan_force is not None:
        raise UserError("--scan and --scan-force: give only one of them")
    scanning = scan is not None or scan_force is not None
    budget.check_size("--points", points, 2, _MAX_SCAN_POINTS)
    p = loaded.parameters
    if p.force <= 0.0 and scan_force is None:
        raise UserError(f"--force = {p.force!r} is out of range: must be > 0 (an unforced "
                        "disk has no impacting travelling wave)")
    sigma = None
    if scan is None:
        if speed is not None:
            sigma = float(sigma_from_cli([speed], loaded.design)[0])
        elif len(loaded.sigmas) == 1:
            sigma = float(loaded.sigmas[0])
        else:
            raise UserError("--speed is missing: must be given (σ, or a speed with a unit; "
                            "the design file gives no single operating speed)")
        if not 0.0 < sigma <= 1e6:
            raise UserError(f"--speed = {speed!r} is out of range: must be a speed σ in "
                            "(0, 1e6]")
    if out is not None:
        check_file(out, "--out", "netcdf")  # before any work

    def rename(exc: ParameterError) -> UserError | ParameterError:
        # Name the command's options, not the solver's arguments.
        if exc.field == "sigma":
            text = str(exc)[len(exc.field):].replace(" (or give a guess)", "")
            return UserError(f"--speed{text}")
        if exc.field == "guess":
            return UserError(f"--speed = {sigma:g} is out of range: must be a speed where "
                             "Newton finds the travelling wave from the sector's orbit "
                             f"(it stopped at {exc.value}; try --branch or a nearby speed)")
        return exc

    result: dict[str, Any] = {
        "parameters": p.to_attrs(), "n_blades": blades, "coupling": coupling, "wave": wave,
        "force": float(p.force) if scan_force is None else None, "sigma": sigma,
    }
    if not scanning:
        try:
            orb = tw.travelling_wave_orbit(disk, sigma, branch=branch)
        except ParameterError as exc:
            raise rename(exc) from None
        result.update(_orbit_record(orb))
        ds = orb.to_dataset()
    else:
        axis = "sigma" if scan is not None else "force"
        option = "--scan" if scan is not None else "--scan-force"
        lo, hi = _scan_range(option, scan if scan is not None else scan_force)
        grid = np.linspace(lo, hi, points)
        try:
            if scan is not None:
                ds, events = tw.stability_changes(disk, grid, branch=branch)
            else:
                ds, events = tw.force_stability_changes(disk, sigma, grid, branch=branch)
        except ParameterError as exc:
            raise rename(exc) from None
        curve = []
        for i, v in enumerate(grid):
            row = {k: ds[k].values[i] for k in (
                "converged", "physical", "stable", "max_multiplier", "critical_harmonic",
                "peak_blade", "peak_absorber", "impacts")}
            ok = bool(row["converged"])
            curve.append({
                axis: float(v), "converged": ok, "physical": bool(row["physical"]),
                "stable": bool(row["stable"]), "max_multiplier": float(row["max_multiplier"]),
                "critical_mode": {"kind": _mode_kind(bool(ds["symmetric_perturbation"]
                                                          .values[i])),
                                  "nodal_diameter": int(row["critical_harmonic"])}
                if ok else None,
                "peak_blade": float(row["peak_blade"]),
                "peak_absorber": float(row["peak_absorber"]),
                "impacts": int(row["impacts"]) if ok else None})
        result["scan"] = {
            "axis": axis, "range": [lo, hi], "points": points, "curve": curve,
            "events": [{**e, "multiplier": _complex(e["multiplier"]),
                        "shift_multiplier": _complex(e["shift_multiplier"])} for e in events],
        }
    if out is not None:
        from ..figures import write_dataset

        write_dataset(ds, out)
    if as_json:
        print_json("disk orbit", result, [out])
        return
    _print_orbit(result, p)
    if out is not None:
        make_console().print(f"wrote {out}")


def _print_orbit(res: dict[str, Any], p) -> None:
    console = make_console()
    caption = (f"μ={p.mass_ratio:g}, α={p.alpha:.4g}, δ={p.delta:.4g}, ñ={p.tuning:.6g}, "
               f"n={p.order:g}, e={p.restitution:g}, ζ=({p.damping[0]:g}, {p.damping[1]:g}), "
               f"N={res['n_blades']}, κ={res['coupling']:g}, {res['wave']} wave")
    if "scan" not in res:
        t = Table(title=f"Travelling-wave orbit of the tuned disk at σ = {res['sigma']:.6g}, "
                        f"f = {res['force']:g}", caption=caption)
        for col in ("shift interval δ", "impacts/δ", "max |x|", "max |y|", "physical",
                    "|μ|max", "stability", "critical mode"):
            t.add_column(col, justify="right")
        m = res["critical_mode"]
        t.add_row(f"{res['interval']:.8g} (T/{res['steps']})", str(res["impacts"]),
                  f"{res['peak_blade']:.6g}", f"{res['peak_absorber']:.6g}",
                  "yes" if res["physical"] else "NO", f"{res['max_multiplier']:.8g}",
                  res["stability"], f"{m['kind']}, h={m['nodal_diameter']}")
        print_table(console, t)
        console.print(f"nodal diameter h={res['nodal_diameter']} (forced harmonic "
                      f"q={res['forced_harmonic']}): z(τ + δ) = P^{res['shift']} z(τ); "
                      f"|μ|max wave-keeping {res['max_multiplier_wave']:.6g}, "
                      f"symmetry-breaking {res['max_multiplier_breaking']:.6g}; Newton "
                      f"residual {res['residual']:.2g} in {res['iterations']} iterations",
                      soft_wrap=True)
        return
    sc = res["scan"]
    axis = sc["axis"]
    name = "σ" if axis == "sigma" else "f"
    where = (f"f = {res['force']:g}" if axis == "sigma" else f"σ = {res['sigma']:.6g}")
    t = Table(title=f"Travelling waves of the tuned disk over {name} in "
                    f"[{sc['range'][0]:g}, {sc['range'][1]:g}] ({sc['points']} points, {where})",
              caption=caption)
    for col in (name, "max |x|", "max |y|", "physical", "|μ|max", "stable", "critical mode"):
        t.add_column(col, justify="right")
    for r in sc["curve"]:
        if not r["converged"]:
            t.add_row(f"{r[axis]:.6g}", "no orbit found", "", "", "", "", "")
            continue
        m = r["critical_mode"]
        t.add_row(f"{r[axis]:.6g}", f"{r['peak_blade']:.6g}", f"{r['peak_absorber']:.6g}",
                  "yes" if r["physical"] else "NO", f"{r['max_multiplier']:.6g}",
                  "yes" if r["stable"] else "no", f"{m['kind']}, h={m['nodal_diameter']}")
    print_table(console, t)
    if not sc["events"]:
        console.print("no stability change located in the range")
        return
    e = Table(title=f"Stability changes along {name}")
    for col in (name, "class", "stable", "|μ|", "ν", "nodal diameter", "physical"):
        e.add_column(col, justify="right")
    for ev in sc["events"]:
        mu = complex(*ev["multiplier"])
        nu = complex(*ev["shift_multiplier"])
        e.add_row(f"{ev[axis]:.10g}", _EVENT_CLASS[ev["kind"]],
                  "below" if ev["stable_below"] else "above", f"{abs(mu):.6g}",
                  f"{nu.real:+.4f}{nu.imag:+.4f}i", str(ev["critical_harmonic"]),
                  "yes" if ev["physical"] else "NO")
    print_table(console, e)
