"""``tunedimpact figure N``: reproduce one of the paper's figures."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from ._app import app


@app.command("figure")
def figure_command(
    number: Annotated[str, typer.Argument(help="Figure number of the paper (2-11).")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Output folder.")] = Path("figures"),
    quick: Annotated[bool, typer.Option(help="Coarse grids for a fast preview.")] = False,
) -> None:
    """Compute and write figure NUMBER of the paper (PNG, PDF and the data as netCDF)."""
    from ..figures import make_figure

    paths = make_figure(number, out, quick=quick)
    console = Console()
    for p in paths:
        console.print(f"wrote {p}")
