"""``tunedimpact linear``: resonance speeds, no-resonance tuning band and critical forces."""

from __future__ import annotations

import json
import math
from typing import Annotated, Any

import typer
from rich.table import Table

from ._app import UserError, app
from ._common import (
    JsonOpt,
    SpeedOpt,
    inputs_from_cli,
    make_console,
    sigma_from_cli,
    with_parameter_options,
)


def _num(x: float) -> float | None:
    """JSON-safe float (inf/NaN become None, as JSON has no such numbers)."""
    return float(x) if math.isfinite(x) else None


@app.command("linear")
@with_parameter_options
def linear_command(
    inputs: dict | None = None,
    sigma_min: Annotated[
        float | None, typer.Option("--sigma-min", help="Lower end of the resonance search (σ).")
    ] = None,
    sigma_max: Annotated[
        float | None, typer.Option("--sigma-max", help="Upper end of the resonance search (σ).")
    ] = None,
    speed: SpeedOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Linear analysis: resonance speeds, the no-resonance tuning band, f_cr at given speeds.

    Parameters come from --design (a TOML file) and/or the options; without either, the
    paper's reference set (μ = 0.024, α = 0.84, δ = 0.67, ñ = 3.007, n = 3) is used.
    """
    from ..linear import critical_force, no_resonance_band, resonance_speeds
    from ..units import speed_from_sigma

    loaded = inputs_from_cli(**inputs)
    p, phys = loaded.parameters, loaded.design
    lo_default, hi_default = loaded.sigma_range or (0.0, math.inf)
    lo = lo_default if sigma_min is None else sigma_min
    hi = hi_default if sigma_max is None else sigma_max
    for name, v in (("--sigma-min", lo), ("--sigma-max", hi)):
        if math.isnan(v) or v < 0 or (name == "--sigma-min" and math.isinf(v)):
            raise UserError(f"{name} = {v}: must be finite and >= 0")
    if hi <= lo:
        raise UserError(f"--sigma-max = {hi:g} must be > --sigma-min = {lo:g}")
    res = resonance_speeds(p, lo, hi)
    band = no_resonance_band(p)
    sig = sigma_from_cli(speed, phys) if speed else list(loaded.sigma)
    sig = [float(s) for s in sig]
    fcr = [float(v) for v in critical_force(p, sig)] if sig else []
    fcr_d = (
        [float(v) for v in critical_force(p, sig, damped=True)]
        if sig and p.damping != (0.0, 0.0)
        else None
    )

    def rpm(s: float) -> float | None:
        return float(speed_from_sigma(s, phys, "rpm")) if phys is not None else None

    out: dict[str, Any] = {
        "parameters": p.to_attrs(),
        "omega0_rad_s": phys.natural_frequency if phys is not None else None,
        "sigma_range": [lo, _num(hi)],
        "resonances": [
            {"sigma": float(s), "rpm": rpm(s), "omega": p.order * float(s)} for s in res
        ],
        "no_resonance_band": [[lo_b, _num(hi_b)] for lo_b, hi_b in band],
        "tuning_in_band": any(lo_b <= p.tuning <= hi_b for lo_b, hi_b in band),
        "critical_force": [
            {
                "sigma": s,
                "rpm": rpm(s),
                "f_cr": _num(f),
                **({"f_cr_damped": _num(fcr_d[i])} if fcr_d is not None else {}),
            }
            for i, (s, f) in enumerate(zip(sig, fcr, strict=True))
        ],
    }
    if as_json:
        typer.echo(json.dumps(out, indent=2, ensure_ascii=False))
        return
    _print_tables(out, p, phys is not None, loaded.path)


def _print_tables(out: dict[str, Any], p, physical: bool, path) -> None:
    console = make_console()
    title = f"μ = {p.mass_ratio:g}, α = {p.alpha:.4g}, δ = {p.delta:.4g}, ñ = {p.tuning:.6g}, n = {p.order:g}"
    if path is not None:
        title = f"{path}: {title}"
    hi = out["sigma_range"][1]
    t = Table(
        title=f"Resonance speeds for σ in ({out['sigma_range'][0]:g}, {'∞' if hi is None else f'{hi:g}'}]",
        caption=title,
    )
    t.add_column("σ", justify="right")
    t.add_column("ω = nσ", justify="right")
    if physical:
        t.add_column("rpm", justify="right")
    for r in out["resonances"]:
        row = [f"{r['sigma']:.12f}", f"{r['omega']:.10f}"]
        if physical:
            row.append(f"{r['rpm']:.3f}")
        t.add_row(*row)
    if not out["resonances"]:
        t.add_row("none", "", *([""] if physical else []))
    console.print(t)

    b = Table(title="Tunings ñ with no resonance at any speed (other parameters fixed)")
    b.add_column("ñ from", justify="right")
    b.add_column("ñ to", justify="right")
    for lo_b, hi_b in out["no_resonance_band"]:
        b.add_row(f"{lo_b:.10f}", "∞" if hi_b is None else f"{hi_b:.10f}")
    if not out["no_resonance_band"]:
        b.add_row("none", "")
    console.print(b)
    console.print(
        f"tuning ñ = {p.tuning:.6g} is {'inside' if out['tuning_in_band'] else 'outside'} the band"
    )

    if out["critical_force"]:
        c = Table(title="Critical force f_cr (impacts must occur for f > f_cr)")
        c.add_column("σ", justify="right")
        if physical:
            c.add_column("rpm", justify="right")
        c.add_column("f_cr", justify="right")
        damped = "f_cr_damped" in out["critical_force"][0]
        if damped:
            c.add_column("f_cr (damped)", justify="right")
        for r in out["critical_force"]:
            row = [f"{r['sigma']:.6g}"]
            if physical:
                row.append(f"{r['rpm']:.2f}")
            row.append("∞" if r["f_cr"] is None else f"{r['f_cr']:.6g}")
            if damped:
                row.append("∞" if r["f_cr_damped"] is None else f"{r['f_cr_damped']:.6g}")
            c.add_row(*row)
        console.print(c)
        console.print(
            f"f = {p.force:g}: "
            + ", ".join(
                f"σ={r['sigma']:.4g} {'impacting' if r['f_cr'] is not None and p.force > r['f_cr'] else 'linear possible'}"
                for r in out["critical_force"]
            )
        )
