"""``tunedimpact study SPEC --out STORE``: run a gridded study, resumably, on Dask."""

from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from .. import budget
from ._app import app, fail
from ._common import JsonOpt, lazy_progress, print_json


@app.command("study")
def study_command(
    spec: Annotated[Path, typer.Argument(help="Study spec (TOML).")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Result store (Zarr directory).")],
    workers: Annotated[
        int, typer.Option(help="Worker processes (1: serial), at most "
                          f"{budget.MAX_WORKERS_PER_CORE} per core. Default: all cores.")
    ] = 0,
    scheduler: Annotated[
        str | None, typer.Option(help="Address of an existing dask.distributed scheduler.")
    ] = None,
    overwrite: Annotated[
        bool,
        typer.Option(help="Replace an existing store that tunedimpact made (the old one stays "
                     "until the new one is complete)."),
    ] = False,
    as_json: JsonOpt = False,
) -> None:
    """Run the study described by SPEC into OUT; re-running resumes where it stopped."""
    from ..studies.study import load_spec, make_executor, run_study, study_plan

    if not spec.exists():
        fail(f"spec file not found: {spec}")
    max_workers = budget.MAX_WORKERS_PER_CORE * (os.cpu_count() or 1)
    if not 0 <= workers <= max_workers:
        fail(f"--workers = {workers} is out of range: must be in [0, {max_workers}] "
             f"({budget.MAX_WORKERS_PER_CORE} per core; 0: one per core)")
    s = load_spec(spec)
    from ..outputs import check_store

    check_store(out, "--out", overwrite=overwrite, fmt="zarr")  # before any work
    console = Console(stderr=True)
    # Blocks computed at once: the embedded cluster has one single-threaded worker per core;
    # an external cluster's size is not known here (its memory is its own).
    parallel = 1 if workers == 1 and scheduler is None else (workers or os.cpu_count() or 1)
    budget.check_plan(study_plan(s, 1 if scheduler else parallel),
                      lambda line: print(line, file=sys.stderr))
    t0 = time.perf_counter()
    with lazy_progress(s.analysis, math.prod(s.shape), console) as bar, \
            make_executor(workers or None, scheduler) as ex:
        eta = _FirstBlockEstimate(bar, console, s.block, None if scheduler else parallel)
        ds = run_study(s, out, executor=ex, progress=eta, overwrite=overwrite,
                       log=lambda line: print(line, file=sys.stderr))
    ok, failed = int((ds["status"] == 0).sum()), int((ds["status"] == 1).sum())
    elapsed = time.perf_counter() - t0
    console.print(f"wrote {out}: {ok} points ok, {failed} failed, {elapsed:.1f} s")
    if as_json:
        print_json("study", {
            "spec": str(spec), "analysis": s.analysis, "structure": s.builder,
            "title": s.title,
            "dims": list(s.dims), "shape": list(s.shape), "points": math.prod(s.shape),
            "block": s.block, "points_ok": ok, "points_failed": failed,
            "points_not_computed": int((ds["status"] == -1).sum()),
            "elapsed_s": round(elapsed, 3), "store": str(out),
        }, [out])


class _FirstBlockEstimate:
    """Progress callback that prints the time estimate once the first new block is stored.

    The first call reports what a resumed store already holds; the next one comes when the
    first block of this run is stored. With ``workers`` blocks running at once, the rest
    takes about (that block's time) × (points left) / (block points × workers).
    """

    def __init__(self, bar, console, block: int, workers: int | None):
        self._bar, self._console = bar, console
        self._block, self._workers = block, workers
        self._start: tuple[float, int] | None = None
        self._told = False

    def __call__(self, done: int, total: int) -> None:
        now = time.perf_counter()
        if self._start is None:
            self._start = (now, done)
        elif not self._told and done > self._start[1]:
            self._told = True
            took = now - self._start[0]
            left = total - done
            if left > 0:
                if self._workers is None:
                    rest = took * left / self._block
                    where = "for one worker (divide by the cluster's workers)"
                else:
                    rest = took * left / (self._block * self._workers)
                    where = f"on {self._workers} worker{'s' if self._workers > 1 else ''}"
                self._console.print(
                    f"first block: {done - self._start[1]} points in {took:.1f} s; about "
                    f"{_duration(rest)} for the remaining {left:,} points {where} (the first "
                    "block includes one-time start-up; the bar follows the measured rate)",
                    markup=False, highlight=False, soft_wrap=True)
        self._bar(done, total)


def _duration(seconds: float) -> str:
    """``seconds`` as a short duration: ``45 s``, ``12 min``, ``3.4 h``, ``2.1 days``."""
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    if seconds < 172_800:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 86_400:.1f} days"
