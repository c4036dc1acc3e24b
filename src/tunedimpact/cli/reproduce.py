"""``tunedimpact reproduce --out DIR``: every figure of the paper and the statement report."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from ._app import app
from ._common import JsonOpt, print_json


@app.command("reproduce")
def reproduce_command(
    out: Annotated[Path, typer.Option("--out", "-o", help="Output folder.")] = Path("results"),
    quick: Annotated[bool, typer.Option(help="Reduced grids (a fast preview).")] = False,
    as_json: JsonOpt = False,
) -> None:
    """Reproduce the paper: figures 2-11 (PNG, PDF, netCDF) and report.md / report.html."""
    from ..reproduce import reproduce

    console = Console(stderr=True)
    t0 = time.perf_counter()
    with console.status("starting") as status:

        def progress(step: str) -> None:
            console.print(f"[dim]{time.strftime('%H:%M:%S')}[/dim] {step}")
            status.update(step)

        written = reproduce(out, quick=quick, progress=progress)
    elapsed = time.perf_counter() - t0
    console.print(
        f"wrote {len(written['figures'])} figure files and {written['report'][0]} "
        f"(+ .html) in {elapsed:.1f} s"
    )
    if as_json:
        figures = [str(f) for f in written["figures"]]
        reports = [str(f) for f in written["report"]]
        print_json("reproduce", {"out": str(out), "quick": quick, "figures": figures,
                                 "report": reports, "elapsed_s": round(elapsed, 3)},
                   figures + reports)
