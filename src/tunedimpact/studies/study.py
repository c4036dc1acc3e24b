"""Gridded parameter studies: a TOML spec, chunked resumable Zarr results, any executor.

This module runs a study and owns its store; the spec and the analysis registry live in
:mod:`tunedimpact.studies.spec`, the executors in :mod:`tunedimpact.studies.executor`, and
their public names are importable from here too.

A study evaluates one *analysis* (a registered function, see :data:`ANALYSES`) at every point
of a Cartesian grid over Parameters fields (μ, e, ñ, f, ζ, …) and, for per-speed analyses, σ.

Nothing is lost
---------------
The grid is cut into blocks along its last dimension. Each block is computed as one task,
written into the Zarr store by the driver process (a single writer), and only *then* marked
done in the ``progress/done`` array, whose elements are separate chunk files. A study killed at any
moment therefore has, on restart, every done block intact and every other block recomputed:
no point is computed twice and none is lost. The store records the spec's SHA-256; a restart
against a store made from another spec is refused.

Execution
---------
:func:`run_study` takes any :class:`concurrent.futures.Executor` (``None`` runs serially in
the calling process). A ``dask.distributed`` cluster is used through
``Client.get_executor()``, so the same code runs on an embedded ``LocalCluster`` or on an
existing cluster (see :func:`make_executor`).
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import os
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ..budget import STUDY_LOAD_FACTOR, STUDY_POINT_OVERHEAD, Plan, count
from ..outputs import hold_interrupts
from ..structures.builders import get_builder
from ..structures.parameters import ParameterError, Parameters
from .executor import LOCAL_CLUSTER_CONFIG, make_executor
from .spec import (
    _FORCE_SCALE_FIELDS,
    _SPEED_SCALE_FIELDS,
    ANALYSES,
    DRIVER_SETUP,
    GRID_FIELDS,
    MAX_AXIS,
    MAX_BLOCKS,
    MAX_POINTS,
    SPEC_KEYS,
    STATUS_FAILED,
    STATUS_OK,
    Analysis,
    SpecError,
    StudySpec,
    _base_design,
    load_spec,
    parse_spec,
    register_analysis,
    register_driver_setup,
)

__all__ = [
    "Analysis",
    "ANALYSES",
    "register_analysis",
    "study_plan",
    "StudySpec",
    "SpecError",
    "load_spec",
    "parse_spec",
    "run_study",
    "open_study",
    "make_executor",
    "GRID_FIELDS",
    "SPEC_KEYS",
    "MAX_AXIS",
    "MAX_POINTS",
    "MAX_BLOCKS",
    "STATUS_OK",
    "STATUS_FAILED",
    "LOCAL_CLUSTER_CONFIG",
    "DRIVER_SETUP",
    "register_driver_setup",
]

# -- blocks ------------------------------------------------------------------------------
def _blocks(spec: StudySpec) -> Iterator[tuple[int, tuple[int, ...], slice]]:
    """(flat block id, outer index, slice along the last grid dim) for every block."""
    shape = spec.shape
    nb = math.ceil(shape[-1] / spec.block)
    outer = list(np.ndindex(*shape[:-1])) if len(shape) > 1 else [()]
    bid = 0
    for o in outer:
        for b in range(nb):
            yield bid, tuple(o), slice(b * spec.block, min((b + 1) * spec.block, shape[-1]))
            bid += 1


def _derived_outputs(spec: StudySpec) -> dict[str, tuple[tuple[str, ...], tuple[int, ...], dict]]:
    """Per-point variables stored beside the analysis outputs: the dimensionless groups the
    grid point has (μ, ñ, γ, and f, σ or the speed for a physical design) and, for a design
    with a rattle angle, every result in units of ψ₀ also as an angle [deg] and, for the
    blade, a tip displacement [mm]. ``{name: (extra dims, shape, attrs)}``. None for
    another structure (its parameters are the grid's own axes)."""
    from .._labels import SCALES, cf_attrs

    if spec.structure is not None:
        return {}
    out: dict[str, tuple[tuple[str, ...], tuple[int, ...], dict]] = {
        "mu": ((), (), cf_attrs("mass ratio μ = m/M at the grid point")),
        "n_tilde": ((), (), cf_attrs("absorber tuning order ñ = √((α+δ)/γ) at the grid point")),
        "gamma": ((), (), cf_attrs("absorber path ratio γ = d/L at the grid point")),
    }
    if spec.design is None:
        return out
    out["f"] = ((), (), cf_attrs("force amplitude f = F₀L/(K_t ψ₀) at the grid point"))
    if "speed" in spec.grid:
        out["sigma"] = ((), (), cf_attrs("rotor speed σ = Ω/ω₀ at the grid point", "omega0"))
    elif "sigma" in spec.grid:
        out["speed"] = ((), (), {"long_name": "rotor speed Ω at the grid point", "units": "rpm"})
    if spec.design.get("rattle_angle") is None and "rattle_angle" not in spec.grid:
        return out
    outs = spec.outputs()
    for name, (edims, eshape, attrs) in outs.items():
        if attrs.get("comment") != SCALES["psi0"]:
            continue
        ln = attrs.get("long_name", name)
        out[f"{name}_deg"] = (edims, eshape, cf_attrs(f"{ln}, as an angle θ = x ψ₀ or ψ = y ψ₀",
                                                      "degree"))
        if name.startswith(("x", "X", "peak_x")):  # a blade quantity (x = θ/ψ₀)
            out[f"{name}_tip_mm"] = (edims, eshape, cf_attrs(
                f"{ln}, as the blade tip displacement L θ", "mm"))
    return out


def _derived_values(name: str, p: Parameters, sigma, design, values: dict) -> Any:
    from ..structures.units import physical_angle, speed_from_sigma, tip_displacement

    if name == "mu":
        return p.mass_ratio
    if name == "n_tilde":
        return p.tuning
    if name == "gamma":
        return p.gamma
    if name == "f":
        return p.force
    if name == "sigma":
        return sigma
    if name == "speed":
        return speed_from_sigma(sigma, design, "rpm")
    if name.endswith("_tip_mm"):
        return tip_displacement(values[name[:-len("_tip_mm")]], design, "mm")
    return physical_angle(values[name[:-len("_deg")]], design, "deg")


def _compute_block(spec: StudySpec, outer: tuple[int, ...], sl: slice) -> dict[str, np.ndarray]:
    """Run the analysis on one block (executes on a worker)."""
    an = ANALYSES[spec.analysis]
    outs = spec.outputs()
    derived = _derived_outputs(spec)
    n = sl.stop - sl.start
    result = {k: np.full((n,) + shp, np.nan)
              for k, (_d, shp, _a) in {**outs, **derived}.items()}
    status = np.zeros(n, dtype=np.int8)
    messages = [""] * n
    for i, j in enumerate(range(sl.start, sl.stop)):
        try:
            if spec.structure is not None:
                st, sigma = spec.structure_at(outer + (j,))
                values = an.compute(st, sigma, spec.sweep, spec.options)
                for k in outs:
                    result[k][i] = values[k]
                continue
            p, sigma, design = spec.point_at(outer + (j,))
            values = an.compute(p, sigma, spec.sweep, spec.options)
            for k in outs:
                result[k][i] = values[k]
            for k in derived:
                result[k][i] = _derived_values(k, p, sigma, design, values)
        except (ParameterError, ArithmeticError, np.linalg.LinAlgError, ValueError) as exc:
            status[i] = STATUS_FAILED
            messages[i] = f"{type(exc).__name__}: {exc}"[:200]
    result["status"] = status
    result["message"] = np.array(messages, dtype=object)
    return result


# -- store -------------------------------------------------------------------------------
def _create_store(spec: StudySpec, path: Path):
    import zarr

    an = ANALYSES[spec.analysis]
    outs = spec.outputs()
    from ..outputs import remove_store, store_marker_attrs

    tmp = path.with_name(path.name + ".creating")
    if tmp.exists():
        remove_store(tmp)  # a creation cut short earlier (refused unless it carries our marker)
    tmp.mkdir()
    root = zarr.open_group(str(tmp), mode="w")
    # The marker comes first, so that a creation cut short is recognised as ours next time.
    root.attrs.update(store_marker_attrs(spec.digest))
    dims = spec.dims
    chunks_grid = (1,) * (len(dims) - 1) + (spec.block,)
    from .._labels import cf_attrs
    from ..structures.units import DESIGN_DIMENSIONS, SI_UNITS

    for name, axis in spec.grid.items():
        a = root.create_array(name, shape=axis.shape, dtype="f8", dimension_names=[name])
        a[:] = axis
        if name == "speed":
            a.attrs.update({"long_name": "rotor speed Ω", "units": "rpm"})
            continue
        if spec.structure is not None and name != "sigma":
            q = get_builder(spec.builder).parameter(name)
            a.attrs.update(cf_attrs(q.description or name, q.unit))
            continue
        unit = SI_UNITS.get(DESIGN_DIMENSIONS.get(name, ""), "1")
        a.attrs.update(cf_attrs(_GRID_LONG_NAMES.get(name, name.replace("_", " ")),
                                "omega0" if name == "sigma" else unit))
    for name, axis in spec.sweep.items():
        # Sweep axes that are not output dimensions are kept as coordinates of their own.
        if name not in {d for dims_, _s, _a in outs.values() for d in dims_}:
            a = root.create_array(f"sweep_{name}", shape=axis.shape, dtype="f8",
                                  dimension_names=[f"sweep_{name}"])
            a[:] = axis
            a.attrs.update(cf_attrs(f"swept {_GRID_LONG_NAMES.get(name, name)}",
                                    "omega0" if name == "sigma" else "1"))
    extra = an.coords(spec.sweep, spec.options) if an.coords else {}
    for name, axis in extra.items():
        a = root.create_array(name, shape=np.shape(axis), dtype="f8", dimension_names=[name])
        a[:] = axis
        a.attrs.update(cf_attrs(_GRID_LONG_NAMES.get(name, name.replace("_", " ")),
                                "omega0" if name == "sigma" else "1"))
    for name, dim, values, attrs in _physical_sweep_coords(spec, set(extra)):
        a = root.create_array(name, shape=values.shape, dtype="f8", dimension_names=[dim])
        a[:] = values
        a.attrs.update(attrs)
    for name, (edims, eshape, attrs) in {**outs, **_derived_outputs(spec)}.items():
        a = root.create_array(
            name,
            shape=spec.shape + tuple(eshape),
            chunks=chunks_grid + tuple(eshape),
            dtype="f8",
            fill_value=float("nan"),
            dimension_names=list(dims) + list(edims),
        )
        a.attrs.update(attrs)
    st = root.create_array(
        "status", shape=spec.shape, chunks=chunks_grid, dtype="i1", fill_value=-1,
        dimension_names=list(dims),
    )
    st.attrs.update({"long_name": "point status", "units": "1", "flag_values": [-1, 0, 1],
                     "flag_meanings": "not_computed ok failed"})
    msg = root.create_array(
        "message", shape=spec.shape, chunks=chunks_grid, dtype=str, fill_value="",
        dimension_names=list(dims),
    )
    msg.attrs.update({"long_name": "error message of a failed point"})
    nblocks = sum(1 for _ in _blocks(spec))
    # The done-markers live in a subgroup, out of sight of xarray's view of the results.
    root.create_group("progress").create_array(
        "done", shape=(nblocks,), chunks=(1,), dtype="i1", fill_value=0,
        dimension_names=["block"],
    )
    root.attrs.update({
        "analysis": spec.analysis,
        "title": spec.title,
        "spec": spec.source,
        "spec_sha256": spec.digest,
        **{f"parameter_{k}": v for k, v in spec.base.items()},
    })
    if spec.structure is not None:
        # The builder and its fixed parameters (zarr attrs take str, numbers and booleans).
        root.attrs.update({"structure": spec.builder,
                           **{f"structure_{k}": v for k, v in spec.structure.items()
                              if k != "builder"}})
    # Array metadata never changes after creation (only chunks are written), so the
    # consolidated metadata stays valid and plain `xr.open_zarr(store)` opens it quietly.
    import warnings

    with warnings.catch_warnings():
        # zarr-python's own consolidated metadata for format 3; xarray reads it.
        warnings.simplefilter("ignore", category=UserWarning)
        zarr.consolidate_metadata(str(tmp))
    if path.is_dir():  # an empty folder given as --out: os.replace takes its place
        path.rmdir()
    os.replace(tmp, path)  # the store appears complete or not at all


#: long_name of the dimensionless grid and sweep axes in a store.
_GRID_LONG_NAMES = {
    "mass_ratio": "mass ratio μ = m/M", "alpha": "absorber position α", "delta": "hub ratio δ = R/L",
    "tuning": "absorber tuning order ñ", "order": "engine order n",
    "restitution": "coefficient of restitution e", "force": "force amplitude f = F₀L/(K_t ψ₀)",
    "zeta1": "modal damping ratio ζ₁", "zeta2": "modal damping ratio ζ₂",
    "sigma": "rotor speed σ = Ω/ω₀", "point": "Poincaré point index",
}


def _physical_sweep_coords(spec: StudySpec, output_axes: set[str]):
    """``(name, dim, values, attrs)`` of the physical companions of the sweep axes (speed in
    rpm beside σ, F₀ in N beside f) for a design whose ω₀ / K_tψ₀/L is one number for the
    whole study; none otherwise."""
    if spec.design is None:
        return []
    from ..structures.units import physical_force, speed_from_sigma

    out = []
    try:
        d = _base_design(spec.design, spec.grid)
    except (ParameterError, TypeError):
        return []
    if ("sigma" in spec.sweep and "sigma" not in spec.grid
            and not any(f in spec.grid for f in _SPEED_SCALE_FIELDS)):
        dim = "sigma" if "sigma" in output_axes else "sweep_sigma"
        out.append(("speed", dim, np.asarray(speed_from_sigma(spec.sweep["sigma"], d, "rpm")),
                    {"long_name": "rotor speed Ω of the swept σ", "units": "rpm"}))
    if ("force" in spec.sweep and "force_amplitude" not in spec.grid and d.stiffness is not None
            and d.rattle_angle is not None
            and not any(f in spec.grid for f in _FORCE_SCALE_FIELDS)):
        dim = "force" if "force" in output_axes else "sweep_force"
        values = np.array([physical_force(f, d, "N") for f in spec.sweep["force"]])
        out.append(("force_amplitude", dim, values,
                    {"long_name": "tip force amplitude F₀ of the swept f", "units": "N"}))
    return out


def _done_blocks(root) -> np.ndarray:
    arr = root["progress/done"]
    try:
        # One read of all markers: element by element takes ~0.4 ms each (an hour for the
        # 6 million blocks of a 1e8-point grid) before the first block starts.
        return np.asarray(arr[:]) == 1
    except Exception:  # a marker torn by a kill: find it element by element below
        pass
    done = np.zeros(arr.shape[0], dtype=bool)
    for i in range(arr.shape[0]):
        try:
            done[i] = bool(arr[i] == 1)
        except Exception:  # a marker torn by a kill reads as "not done"
            done[i] = False
    return done


def _write_block(root, spec: StudySpec, outer, sl, res: dict[str, np.ndarray], bid: int) -> None:
    idx = tuple(outer) + (sl,)
    for name, values in res.items():
        root[name][idx] = values
    root["progress/done"][bid] = 1


def run_study(
    spec: StudySpec,
    store: str | Path,
    *,
    executor: cf.Executor | None = None,
    progress: Callable[[int, int], None] | None = None,
    overwrite: bool = False,
    log: Callable[[str], None] | None = None,
):
    """Run (or resume) a study into a Zarr store and return the result as a Dataset.

    Parameters
    ----------
    spec : StudySpec
        From :func:`load_spec` or :func:`parse_spec`.
    store : path
        Zarr directory. Created if missing; if present it must come from the same spec
        (same SHA-256) and only its missing blocks are computed.
    executor : concurrent.futures.Executor, optional
        Where blocks run (e.g. ``Client.get_executor()`` of dask.distributed, or a
        ProcessPoolExecutor). ``None``: serially in this process.
    progress : callable, optional
        ``progress(done_points, total_points)``, called after every stored block (and once
        at the start with what was already done).
    overwrite : bool
        Replace an existing store instead of resuming it. Only a store tunedimpact made
        (it carries the marker :data:`tunedimpact.outputs.STORE_MARKER`) is replaced, and
        only once the new one, built beside it, is complete.
    log : callable, optional
        ``log(message)`` for one-line notes, such as how many blocks a resumed run reuses.

    Returns
    -------
    xarray.Dataset
        Grid coordinates as dimensions, the analysis outputs, ``status`` per point, and the
        spec in ``attrs``.

    Raises
    ------
    SpecError
        If the store was made from a different spec.
    tunedimpact.outputs.OutputError
        If ``store`` is not a usable store path (an existing folder that is not a store, the
        current directory, a file, ...); nothing is touched.
    tunedimpact.outputs.Interrupted
        On SIGINT/SIGTERM (or a KeyboardInterrupt); its ``detail`` says how many blocks are
        saved. Running again resumes.
    """
    from ..outputs import Interrupted, check_store, interrupt_caught, interrupt_cause

    path = check_store(store, "store", overwrite=overwrite)
    target = path
    counter = [0, 0]  # blocks saved, blocks in all
    try:
        # Interrupts are held everywhere (zarr and Dask wait on event-loop threads, where a
        # KeyboardInterrupt would leave coroutines never awaited and a block half written)
        # except around a block computed in this process, which may be cut at any moment.
        with hold_interrupts():
            target = _prepare_store(spec, path, overwrite)
            if executor is not None:
                for setup in DRIVER_SETUP:
                    setup()
            _fill_store(spec, target, executor, progress, log, counter)
            if target != path:
                _swap_in(target, path)
                target = path
            ds = open_study(path)
    except (KeyboardInterrupt, Exception) as exc:
        # A signal that lands while a Numba kernel calls back into Python arrives as a
        # SystemError chained to the interrupt: that is the interrupt too.
        cause = interrupt_cause(exc)
        if cause is None:
            raise
        interrupt_caught()
        nsaved, nblocks = counter
        where = str(target)
        if target != path:
            where += f" (beside {path}, which is untouched)"
        raise Interrupted(
            f"{nsaved}/{nblocks} blocks saved in {where}; run the same command to resume",
            getattr(cause, "code", 130),
        ) from None
    return ds


def _prepare_store(spec: StudySpec, path: Path, overwrite: bool) -> Path:
    """The store to fill: ``path``, or with ``overwrite`` a new one beside an existing one."""
    from ..outputs import check_store, remove_store

    target = path
    if overwrite and path.is_dir() and any(path.iterdir()):
        # Build the new store beside the old one and swap it in only when complete: an
        # interrupt or failure midway leaves the old result intact (and the same command
        # resumes the new one).
        target = path.with_name(path.name + _NEW_SUFFIX)
        check_store(target, "store")
        if target.is_dir() and any(target.iterdir()) and _store_digest(target) != spec.digest:
            remove_store(target)  # an earlier, unfinished --overwrite of another spec
    if not target.is_dir() or not any(target.iterdir()):
        _create_store(spec, target)
    return target


def _fill_store(spec, target: Path, executor, progress, log, counter: list[int]) -> None:
    """Compute and store every missing block; ``counter`` = [blocks saved, blocks]."""
    import zarr

    from ..outputs import allow_interrupts, take_interrupt

    root = zarr.open_group(str(target), mode="r+")
    if root.attrs.get("spec_sha256") != spec.digest:
        raise SpecError(
            "store", str(target),
            "a store made from this same spec (it was made from a different one; "
            "use another --out or --overwrite)",
        )
    blocks = list(_blocks(spec))
    done = _done_blocks(root)
    sizes = {bid: sl.stop - sl.start for bid, _o, sl in blocks}
    total = int(np.prod(spec.shape))
    finished = sum(sizes[b] for b in range(len(blocks)) if done[b])
    todo = [(bid, o, sl) for bid, o, sl in blocks if not done[bid]]
    counter[:] = [len(blocks) - len(todo), len(blocks)]
    if log and counter[0] and todo:
        log(f"resuming {target}: {counter[0]} blocks reused, {len(todo)} to compute")
    if progress:
        progress(finished, total)
    if executor is None:
        for bid, o, sl in todo:
            with allow_interrupts():  # an interrupt here loses this block only
                res = _compute_block(spec, o, sl)
            _write_block(root, spec, o, sl, res, bid)
            counter[0] += 1
            finished += sizes[bid]
            if progress:
                progress(finished, total)
        return
    futures = {executor.submit(_compute_block, spec, o, sl): (bid, o, sl) for bid, o, sl in todo}
    pending = set(futures)
    try:
        while pending:
            # short waits, so that a held signal is seen within 0.2 s
            ready, pending = cf.wait(pending, timeout=0.2, return_when=cf.FIRST_COMPLETED)
            for fut in ready:
                bid, o, sl = futures[fut]
                _write_block(root, spec, o, sl, fut.result(), bid)
                counter[0] += 1
                finished += sizes[bid]
                if progress:
                    progress(finished, total)
                stop = take_interrupt()
                if stop is not None:
                    raise stop
            stop = take_interrupt()
            if stop is not None:
                raise stop
    finally:
        # A Dask client releases its own futures when it closes (cancelling them here only
        # makes its event loop log each one).
        if pending and not type(executor).__module__.startswith("distributed"):
            for fut in pending:
                fut.cancel()


def _swap_in(new: Path, path: Path) -> None:
    """Replace the store ``path`` by the complete store ``new`` (two renames, then delete)."""
    from ..outputs import remove_store

    old = path.with_name(path.name + _OLD_SUFFIX)
    if old.exists():
        remove_store(old)
    os.replace(path, old)
    os.replace(new, path)
    remove_store(old)


#: Suffixes of the stores an --overwrite builds beside the old one and moves it aside to.
_NEW_SUFFIX, _OLD_SUFFIX = ".tunedimpact-new", ".tunedimpact-old"


def _store_digest(path: Path) -> str | None:
    from ..outputs import store_marker

    return (store_marker(path) or {}).get("spec_sha256")


def open_study(store: str | Path):
    """Open a study store as an xarray Dataset (loaded into memory).

    Parameters
    ----------
    store : path
        Zarr directory written by :func:`run_study`.

    Returns
    -------
    xarray.Dataset
    """
    import xarray as xr

    ds = xr.open_zarr(str(store), consolidated=False).load()
    ds.close()
    return ds


# -- built-in analyses -------------------------------------------------------------------
def _modes_outputs(sweep, options, structure=None):
    if structure is not None:  # any structure: its N frequencies on a "mode" dimension
        return {"omega": (("mode",), (structure.ndof,), {
            "long_name": f"natural frequencies ω₁ … ω_{structure.ndof}, ascending "
                         f"({structure.title or 'structure'})", "units": "1"})}
    return {
        "omega1": ((), (), {"long_name": "in-phase natural frequency ω₁", "units": "1"}),
        "omega2": ((), (), {"long_name": "out-of-phase natural frequency ω₂", "units": "1"}),
    }


def _modes_compute(p, sigma, sweep, options):
    if not isinstance(p, Parameters):  # a Structure
        return {"omega": p.modes(sigma)[0]}
    from ..structures.parameters import modes

    w, _phi = modes(p, sigma)
    return {"omega1": w[0], "omega2": w[1]}


register_analysis(
    Analysis("modes", _modes_compute, _modes_outputs, needs_sigma=True, structures=True)
)


def study_plan(spec: StudySpec, workers: int | None = None) -> Plan:
    """What a study will compute and the memory of its result, before it starts.

    Parameters
    ----------
    spec : tunedimpact.studies.study.StudySpec
        A validated spec.
    workers : int, optional
        Blocks computed at the same time (each holds its block's result); default 1.

    Returns
    -------
    tunedimpact.budget.Plan
        ``memory`` counts the result loaded at the end
        (:data:`~tunedimpact.budget.STUDY_LOAD_FACTOR` × stored bytes per point × points) and
        the blocks held by the workers.
    """
    outs = spec.outputs()
    per_point = 8 * sum(math.prod(shape) for _dims, shape, _attrs in outs.values())
    per_point += STUDY_POINT_OVERHEAD
    npoints = math.prod(spec.shape)
    last = spec.shape[-1]
    nblocks = (npoints // last) * math.ceil(last / spec.block)
    w = max(1, int(workers or 1))
    memory = STUDY_LOAD_FACTOR * per_point * (npoints + w * spec.block)
    return Plan(
        "study",
        f"{spec.analysis} at {count(npoints)} points "
        f"({' × '.join(str(n) for n in spec.shape)}) in {count(nblocks)} blocks of "
        f"{spec.block} on {w} worker{'s' if w > 1 else ''}",
        memory,
        f"{STUDY_LOAD_FACTOR} × {per_point} B per point × ({npoints} points + {w} × "
        f"{spec.block} in the workers)",
        large=True,
    )
