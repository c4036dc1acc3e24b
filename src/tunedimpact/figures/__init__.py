"""The paper's figures 2–11: each is a *compute* function returning an xarray Dataset and a
separate *plot* function drawing it, registered under the figure's number.

:func:`make_figure` runs both and writes ``figN.png``, ``figN.pdf`` and ``figN.nc`` (the
plotted data, netCDF). Figure modules register themselves at import time (see the import
list at the bottom of this file).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

import xarray as xr

__all__ = ["FigureSpec", "FIGURES", "register", "make_figure", "save_figure", "write_dataset"]


@dataclasses.dataclass(frozen=True)
class FigureSpec:
    """A reproducible figure: ``compute(quick) -> Dataset`` and ``plot(Dataset) -> Figure``."""

    number: str
    title: str
    compute: Callable[..., xr.Dataset]
    plot: Callable[[xr.Dataset], object]


FIGURES: dict[str, FigureSpec] = {}


def register(number: str | int, title: str):
    """Register a figure's compute and plot functions under its number.

    Parameters
    ----------
    number : str or int
        Figure number of the paper.
    title : str
        One-line description.

    Returns
    -------
    callable
        ``f(compute, plot) -> FigureSpec``; use as
        ``register(2, "Natural frequencies")(compute_fig2, plot_fig2)``.
    """

    def _reg(compute, plot) -> FigureSpec:
        spec = FigureSpec(str(number), title, compute, plot)
        FIGURES[str(number)] = spec
        return spec

    return _reg


def _refuse_foreign(path: Path) -> None:
    """Never replace a file that tunedimpact did not write (see :mod:`tunedimpact.outputs`)."""
    from ..outputs import OutputError, written_by_us

    if path.exists() and not written_by_us(path):
        raise OutputError("--out", path, "a new file or one tunedimpact wrote",
                          problem="exists and was not written by tunedimpact")


def write_dataset(ds: xr.Dataset, path: Path) -> Path:
    """Write ``ds`` to netCDF atomically (temporary file in the same folder, then rename).

    The file is signed (global attribute ``created_by``) so that a later run may replace it;
    an existing file without that signature is never replaced (see :mod:`tunedimpact.outputs`).

    Parameters
    ----------
    ds : xarray.Dataset
    path : path
        Destination ``.nc`` file.

    Returns
    -------
    Path

    Raises
    ------
    tunedimpact.outputs.OutputError
        ``path`` exists and tunedimpact did not write it.
    """
    from .. import __version__
    from ..outputs import SIGNATURE, atomic_path

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    _refuse_foreign(path)
    signed = ds.assign_attrs(created_by=f"{SIGNATURE} {__version__}")
    with atomic_path(path) as tmp:
        signed.to_netcdf(tmp)
    return path


def save_figure(fig, path: str | Path, **kwargs) -> Path:
    """Save a Matplotlib figure atomically, signed as tunedimpact's, with the user's umask.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : path
        ``.png``, ``.pdf`` or ``.svg``.
    **kwargs
        Passed to ``savefig`` (default ``dpi=150, bbox_inches="tight"``).

    Returns
    -------
    Path

    Raises
    ------
    tunedimpact.outputs.OutputError
        ``path`` exists and tunedimpact did not write it.
    """
    from ..outputs import atomic_path, image_metadata

    path = Path(path)
    _refuse_foreign(path)
    opts = {"dpi": 150, "bbox_inches": "tight", **kwargs}
    with atomic_path(path) as tmp:
        fig.savefig(tmp, metadata=image_metadata(path), **opts)
    return path


_save_figure = save_figure  # the name used before it became public


def make_figure(number: str | int, out_dir: str | Path = ".", *, quick: bool = False) -> list[Path]:
    """Compute, plot and write one figure of the paper.

    Parameters
    ----------
    number : str or int
        Figure number, ``2`` … ``11``.
    out_dir : path
        Folder for ``figN.png``, ``figN.pdf`` and ``figN.nc`` (created if missing).
    quick : bool
        Coarser grids / shorter runs, for tests and previews.

    Returns
    -------
    list of Path
        The files written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    key = str(number)
    if key not in FIGURES:
        from ..structures.parameters import ParameterError

        raise ParameterError("figure", number, f"one of {', '.join(sorted(FIGURES, key=int))}")
    spec = FIGURES[key]
    from ..outputs import check_folder

    out = check_folder(out_dir, "--out", names=[f"fig{key}.{e}" for e in ("png", "pdf", "nc")])
    out.mkdir(exist_ok=True)
    ds = spec.compute(quick=quick)
    fig = spec.plot(ds)
    written = []
    for ext in ("png", "pdf"):
        p = out / f"fig{key}.{ext}"
        _save_figure(fig, p)
        written.append(p)
    plt.close(fig)
    written.append(write_dataset(ds, out / f"fig{key}.nc"))
    return written


# Figure modules register themselves when imported.
from . import linear as _linear
from . import orbits as _orbits
from . import simulation as _simulation
from . import studies as _studies
