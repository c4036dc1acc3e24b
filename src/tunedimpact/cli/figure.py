"""``tunedimpact figure N``: reproduce one of the paper's figures."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from ._app import app
from ._common import JsonOpt, print_json


@app.command("figure")
def figure_command(
    number: Annotated[str, typer.Argument(help="Figure number of the paper (2-11).")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Output folder.")] = Path("figures"),
    quick: Annotated[bool, typer.Option(help="Coarse grids for a fast preview.")] = False,
    as_json: JsonOpt = False,
) -> None:
    """Compute and write figure NUMBER of the paper (PNG, PDF and the data as netCDF)."""
    from ..figures import make_figure

    t0 = time.perf_counter()
    paths = make_figure(number, out, quick=quick)
    if as_json:
        print_json("figure", {"figure": number, "quick": quick, "out": str(out),
                              "elapsed_s": round(time.perf_counter() - t0, 3)}, list(paths))
        return
    console = Console()
    for p in paths:
        console.print(f"wrote {p}")
