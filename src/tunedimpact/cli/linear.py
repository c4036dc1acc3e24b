"""``tunedimpact linear``: resonance speeds, no-resonance tuning band and critical forces."""

from __future__ import annotations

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
    print_json,
    print_table,
    sigma_from_cli,
    with_parameter_options,
)
from ._common import json_number as _num


def search_range(loaded, sigma_min: float | None, sigma_max: float | None
                 ) -> tuple[float, float]:
    """The σ range of the resonance search: the options, else the design file's, else
    (0, ∞); one line naming the option on a bad end (also the flexible blade's, _flexible)."""
    lo_default, hi_default = loaded.sigma_range or (0.0, math.inf)
    lo = lo_default if sigma_min is None else sigma_min
    hi = hi_default if sigma_max is None else sigma_max
    for name, v in (("--sigma-min", lo), ("--sigma-max", hi)):
        if math.isnan(v) or v < 0 or (name == "--sigma-min" and math.isinf(v)):
            raise UserError(f"{name} = {v}: must be finite and >= 0")
    if hi <= lo:
        raise UserError(f"--sigma-max = {hi:g} must be > --sigma-min = {lo:g}")
    return lo, hi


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
    from ..analysis.linear import (
        critical_force,
        locked_resonance_speeds,
        no_resonance_band,
        resonance_speeds,
    )
    from ..structures.units import speed_from_sigma

    loaded = inputs_from_cli(**inputs, flexible=True)
    if loaded.blade is not None:  # a flexible blade's design file
        from ._flexible import linear

        linear(loaded, sigma_min, sigma_max, speed, as_json)
        return
    p, phys = loaded.parameters, loaded.design
    lo, hi = search_range(loaded, sigma_min, sigma_max)
    res = resonance_speeds(p, lo, hi)
    # The blade's own order-n resonance with the absorber locked: what the absorber removes,
    # and what a rig's "expected resonance" usually means; shown beside the coupled ones.
    locked = locked_resonance_speeds(p, lo, hi)
    # Only bands a real absorber can have (γ ≤ 1): the equations also give one at ñ < 0.06,
    # where the path radius would be hundreds of blade lengths (linear.no_resonance_band).
    band = no_resonance_band(p, realisable=True)
    sig = sigma_from_cli(speed, phys) if speed else list(loaded.sigmas)
    sig = [float(s) for s in sig]
    # f_cr follows the parameters' damping (the rule of linear.critical_force); with damping
    # the undamped Eq. (11) value is shown beside it, as the two differ widely near resonance.
    fcr = [float(v) for v in critical_force(p, sig)] if sig else []
    fcr_u = (
        [float(v) for v in critical_force(p, sig, damped=False)]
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
        "locked_resonances": [
            {"sigma": float(s), "rpm": rpm(s), "omega": p.order * float(s)} for s in locked
        ],
        "no_resonance_band": [[lo_b, _num(hi_b)] for lo_b, hi_b in band],
        "tuning_in_band": any(lo_b <= p.tuning <= hi_b for lo_b, hi_b in band),
        "critical_force": [
            {
                "sigma": s,
                "rpm": rpm(s),
                "f_cr": _num(f),
                **({"f_cr_undamped": _num(fcr_u[i])} if fcr_u is not None else {}),
            }
            for i, (s, f) in enumerate(zip(sig, fcr, strict=True))
        ],
    }
    if as_json:
        print_json("linear", out)
        return
    _print_tables(out, p, phys is not None, loaded.path)


def _print_tables(out: dict[str, Any], p, physical: bool, path) -> None:
    console = make_console()
    # name=value without spaces: Rich wraps long titles at spaces, so a narrow terminal
    # breaks only between pairs, never inside one (a non-breaking space is no help there).
    title = f"μ={p.mass_ratio:g}, α={p.alpha:.4g}, δ={p.delta:.4g}, ñ={p.tuning:.6g}, n={p.order:g}"
    if path is not None:
        title = f"{path}: {title}"
    hi = out["sigma_range"][1]
    t = Table(
        title=f"Resonance speeds for σ in ({out['sigma_range'][0]:g}, {'∞' if hi is None else f'{hi:g}'}]",
        caption=title,
    )
    t.add_column("resonance")
    t.add_column("σ", justify="right")
    t.add_column("ω = nσ", justify="right")
    if physical:
        t.add_column("rpm", justify="right")
    for kind, key in (("coupled (absorber free)", "resonances"),
                      ("blade, absorber locked", "locked_resonances")):
        for r in out[key]:
            row = [kind, f"{r['sigma']:.12f}", f"{r['omega']:.10f}"]
            if physical:
                row.append(f"{r['rpm']:.3f}")
            t.add_row(*row)
        if not out[key]:
            t.add_row(kind, "none", "", *([""] if physical else []))
    print_table(console, t)

    b = Table(title="Tunings ñ with no resonance at any speed (other parameters fixed)",
              caption="realisable tunings only: γ=(α+δ)/ñ²≤1")
    b.add_column("ñ from", justify="right")
    b.add_column("ñ to", justify="right")
    for lo_b, hi_b in out["no_resonance_band"]:
        b.add_row(f"{lo_b:.10f}", "∞" if hi_b is None else f"{hi_b:.10f}")
    if not out["no_resonance_band"]:
        b.add_row("none", "")
    print_table(console, b)
    console.print(
        f"tuning ñ={p.tuning:.6g} is {'inside' if out['tuning_in_band'] else 'outside'} the band"
    )

    if out["critical_force"]:
        c = Table(title="Critical force f_cr (impacts must occur for f > f_cr)")
        c.add_column("σ", justify="right")
        if physical:
            c.add_column("rpm", justify="right")
        damped = "f_cr_undamped" in out["critical_force"][0]
        c.add_column("f_cr (damped)" if damped else "f_cr", justify="right")
        if damped:
            c.add_column("f_cr (undamped)", justify="right")
        for r in out["critical_force"]:
            row = [f"{r['sigma']:.6g}"]
            if physical:
                row.append(f"{r['rpm']:.2f}")
            row.append("∞" if r["f_cr"] is None else f"{r['f_cr']:.6g}")
            if damped:
                row.append("∞" if r["f_cr_undamped"] is None else f"{r['f_cr_undamped']:.6g}")
            c.add_row(*row)
        print_table(console, c)
        console.print(
            f"f={p.force:g}: "
            + ", ".join(
                f"σ={r['sigma']:.4g} {'impacting' if r['f_cr'] is not None and p.force > r['f_cr'] else 'linear possible'}"
                for r in out["critical_force"]
            )
        )
