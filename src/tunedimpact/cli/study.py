"""``tunedimpact study SPEC --out STORE``: run a gridded study, resumably, on Dask."""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from ._app import app, fail
from ._common import lazy_progress


@app.command("study")
def study_command(
    spec: Annotated[Path, typer.Argument(help="Study spec (TOML).")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Result store (Zarr directory).")],
    workers: Annotated[
        int, typer.Option(help="Worker processes (1: serial). Default: all cores.")
    ] = 0,
    scheduler: Annotated[
        str | None, typer.Option(help="Address of an existing dask.distributed scheduler.")
    ] = None,
    overwrite: Annotated[bool, typer.Option(help="Discard an existing store.")] = False,
) -> None:
    """Run the study described by SPEC into OUT; re-running resumes where it stopped."""
    from ..study import load_spec, make_executor, run_study

    if not spec.exists():
        fail(f"spec file not found: {spec}")
    if workers < 0:
        fail(f"--workers = {workers} is out of range: must be >= 0")
    s = load_spec(spec)
    console = Console(stderr=True)
    t0 = time.perf_counter()
    with lazy_progress(s.analysis, math.prod(s.shape), console) as progress, \
            make_executor(workers or None, scheduler) as ex:
        ds = run_study(s, out, executor=ex, progress=progress, overwrite=overwrite)
    failed = int((ds["status"] == 1).sum())
    console.print(
        f"wrote {out}: {int((ds['status'] == 0).sum())} points ok, {failed} failed, "
        f"{time.perf_counter() - t0:.1f} s"
    )
