"""Gridded parameter studies: a TOML spec, chunked resumable Zarr results, any executor.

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
import dataclasses
import hashlib
import json
import math
import os
import shutil
import tomllib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from .model import PARAMETER_FIELDS, ParameterError, Parameters

__all__ = [
    "Analysis",
    "ANALYSES",
    "register_analysis",
    "StudySpec",
    "SpecError",
    "load_spec",
    "parse_spec",
    "run_study",
    "open_study",
    "make_executor",
]

GRID_FIELDS = (
    "mass_ratio",
    "alpha",
    "delta",
    "tuning",
    "order",
    "restitution",
    "force",
    "zeta1",
    "zeta2",
    "sigma",
)
SPEC_KEYS = (
    "analysis", "parameters", "design", "grid", "sweep", "options", "execution", "title",
)
STATUS_OK, STATUS_FAILED = 0, 1


class SpecError(ParameterError):
    """A study spec is malformed: unknown key, wrong type or out-of-range value."""

    def __init__(self, key: str, value: Any, allowed: str, *, problem: str = "is not valid"):
        super().__init__(key, value, allowed, problem=problem)


#: Largest grid axis and grid a spec may ask for (a typo such as num = 10**12 must fail
#: at once, not after trying to allocate terabytes).
MAX_AXIS = 10_000_000
MAX_POINTS = 100_000_000


@dataclasses.dataclass(frozen=True)
class Analysis:
    """A registered analysis.

    Attributes
    ----------
    name : str
    compute : callable
        ``compute(params: Parameters, sigma: float | None, sweep: dict, options: dict)``
        returning ``{name: array}`` with the shapes declared by ``outputs``.
    outputs : callable
        ``outputs(sweep: dict, options: dict) -> {name: (dims, shape, attrs)}`` for the
        per-point output arrays (``dims`` are the extra dimensions beyond the grid).
    needs_sigma : bool
        The grid must contain ``sigma`` (a per-speed analysis).
    options : dict
        Allowed option names and their defaults.
    coords : callable or None
        ``coords(sweep, options) -> {dim: array}`` for the extra dimensions.
    """

    name: str
    compute: Callable[..., dict[str, Any]]
    outputs: Callable[..., dict[str, tuple[tuple[str, ...], tuple[int, ...], dict]]]
    needs_sigma: bool = False
    options: dict[str, Any] = dataclasses.field(default_factory=dict)
    coords: Callable[..., dict[str, np.ndarray]] | None = None
    sweep_keys: tuple[str, ...] = ()


ANALYSES: dict[str, Analysis] = {}


def register_analysis(analysis: Analysis) -> Analysis:
    """Add an analysis to :data:`ANALYSES` (by its name).

    Parameters
    ----------
    analysis : Analysis

    Returns
    -------
    Analysis
        The same object, so this can be used at module level.
    """
    ANALYSES[analysis.name] = analysis
    return analysis


# -- spec --------------------------------------------------------------------------------
def _axis(key: str, value: Any, convert: Callable[[Any], float] | None = None) -> np.ndarray:
    """A grid axis from a list or from {start, stop, num} / {start, stop, step}.

    ``convert`` maps one entry (e.g. a string with a unit, "4 in") to a float; by default
    entries must be numbers.
    """
    def conv(v):
        if isinstance(v, bool) or (isinstance(v, str) and convert is None):
            raise SpecError(key, value, "numbers (not strings or booleans)",
                            problem="has the wrong type")
        return convert(v) if convert is not None else v

    if isinstance(value, dict):
        unknown = set(value) - {"start", "stop", "num", "step", "log"}
        if unknown:
            raise SpecError(f"{key}.{sorted(unknown)[0]}", value, "one of start, stop, num, step, log")
        if "num" in value and "step" in value:
            raise SpecError(f"{key}.step", value["step"], "absent when num is given (one of them)")
        try:
            start, stop = float(conv(value["start"])), float(conv(value["stop"]))
        except KeyError as exc:
            raise SpecError(f"{key}.{exc.args[0]}", value, "present (start and stop)") from None
        except SpecError:
            raise
        except (TypeError, ValueError):
            raise SpecError(key, value, "numbers for start and stop") from None
        if not (math.isfinite(start) and math.isfinite(stop)):
            raise SpecError(key, value, "finite start and stop")
        if "num" in value:
            num = value["num"]
            if isinstance(num, bool) or not isinstance(num, int) or not 1 <= num <= MAX_AXIS:
                raise SpecError(f"{key}.num", num, f"an integer in [1, {MAX_AXIS}]")
            log = value.get("log", False)
            if not isinstance(log, bool):
                raise SpecError(f"{key}.log", log, "true or false", problem="has the wrong type")
            if log:
                if start <= 0 or stop <= 0:
                    raise SpecError(key, value, "start, stop > 0 for a log axis")
                return np.geomspace(start, stop, num)
            return np.linspace(start, stop, num)
        if "step" in value:
            step = float(value["step"])
            if not (step > 0 and math.isfinite(step)) or stop < start:
                raise SpecError(f"{key}.step", value["step"], "> 0 with stop >= start")
            n = int(math.floor((stop - start) / step + 1e-9)) + 1
            if n > MAX_AXIS:
                raise SpecError(f"{key}.step", value["step"], f"giving at most {MAX_AXIS} points")
            return start + step * np.arange(n)
        raise SpecError(key, value, "a list or a table with num or step")
    if isinstance(value, int | float | str) and not isinstance(value, bool):
        value = [value]
    if not isinstance(value, list) or not value:
        raise SpecError(key, value, "a non-empty list of numbers or {start, stop, num}")
    try:
        arr = np.asarray([conv(v) for v in value], dtype=float)
    except SpecError:
        raise
    except (TypeError, ValueError):
        raise SpecError(key, value, "a list of numbers") from None
    if arr.ndim != 1 or not np.all(np.isfinite(arr)):
        raise SpecError(key, value, "a flat list of finite numbers")
    return arr


@dataclasses.dataclass(frozen=True)
class StudySpec:
    """A validated study spec (see :func:`parse_spec`)."""

    analysis: str
    base: dict[str, Any]
    grid: dict[str, np.ndarray]
    sweep: dict[str, np.ndarray]
    options: dict[str, Any]
    block: int
    title: str
    source: str  # canonical JSON, hashed to guard resumption
    design: dict[str, Any] | None = None  # a physical [design] base instead of [parameters]

    @property
    def digest(self) -> str:
        """SHA-256 of the canonical spec (what a store is tied to)."""
        return hashlib.sha256(self.source.encode()).hexdigest()

    @property
    def dims(self) -> tuple[str, ...]:
        return tuple(self.grid)

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(v) for v in self.grid.values())

    def parameters_at(self, index: tuple[int, ...]) -> tuple[Parameters, float | None]:
        """Parameters (and σ, if gridded) at a grid index."""
        kw = dict(self.base if self.design is None else self.design)
        sigma = None
        for (name, axis), i in zip(self.grid.items(), index, strict=True):
            if name == "sigma":
                sigma = float(axis[i])
            else:
                kw[name] = float(axis[i])
        if self.design is not None:
            return _make_design(kw).to_parameters(), sigma
        return _make_parameters(kw), sigma


def _make_design(kw: dict[str, Any]):
    from .units import Design

    kw = dict(kw)
    if "zeta1" in kw or "zeta2" in kw:
        d = kw.get("damping", (0.0, 0.0))
        d = (d, d) if isinstance(d, int | float) else tuple(d)
        kw["damping"] = (kw.pop("zeta1", d[0]), kw.pop("zeta2", d[1]))
    return Design(**kw)


def _make_parameters(kw: dict[str, Any]) -> Parameters:
    kw = dict(kw)
    z1 = kw.pop("zeta1", 0.0)
    z2 = kw.pop("zeta2", 0.0)
    kw["damping"] = (z1, z2)
    if "gamma" in kw:
        return Parameters.from_gamma(kw.pop("gamma"), **kw)
    return Parameters(**kw)


def parse_spec(data: dict[str, Any]) -> StudySpec:
    """Validate a study spec given as a dict (the parsed TOML).

    Keys: ``analysis`` (name in :data:`ANALYSES`), ``title``, ``[parameters]`` (fixed
    Parameters fields; ``zeta1``/``zeta2`` for damping, ``gamma`` instead of ``tuning``
    allowed), ``[grid]`` (axes over any of μ, α, δ, ñ, n, e, f, ζ₁, ζ₂, σ: a list or
    ``{start, stop, num}``), ``[sweep]`` (analysis-specific axes such as the σ range of a
    peak-response sweep), ``[options]`` (analysis options) and ``[execution]``
    (``block``: grid points per task and per stored chunk).

    Parameters
    ----------
    data : dict
        The parsed TOML.

    Returns
    -------
    StudySpec

    Raises
    ------
    SpecError
        Naming the offending key.
    """
    from . import sweeps as _sweeps  # noqa: F401

    if not isinstance(data, dict):
        raise SpecError("spec", type(data).__name__, "a TOML table")
    for k in data:
        if k not in SPEC_KEYS:
            raise SpecError(k, data[k], f"one of the keys {', '.join(SPEC_KEYS)}",
                            problem="is not a known key")
    name = data.get("analysis")
    if name not in ANALYSES:
        raise SpecError("analysis", name, f"one of {', '.join(sorted(ANALYSES))}")
    an = ANALYSES[name]
    base = data.get("parameters", {})
    if not isinstance(base, dict):
        raise SpecError("parameters", base, "a table")
    for k, v in base.items():
        if k not in PARAMETER_FIELDS:
            raise SpecError(f"parameters.{k}", v, f"one of {', '.join(PARAMETER_FIELDS)}")
    design = data.get("design")
    grid_fields: tuple[str, ...] = GRID_FIELDS
    dims_of: dict[str, str] = {}
    if design is not None:
        from .units import DESIGN_DIMENSIONS, Design, parse_quantity

        if not isinstance(design, dict):
            raise SpecError("design", design, "a table of physical quantities")
        if base:
            raise SpecError("parameters", base, "absent when a [design] table is given")
        fields = [f.name for f in dataclasses.fields(Design)]
        for k, v in design.items():
            if k not in fields:
                raise SpecError(f"design.{k}", v, f"one of {', '.join(fields)}",
                                problem="is not a known key")
            if k in DESIGN_DIMENSIONS and not isinstance(v, str):
                # as in design files: a bare number could be in any unit
                raise SpecError(f"design.{k}", v, "a string with a unit, e.g. \"6 in\"",
                                problem="has the wrong type")
        dims_of = dict(DESIGN_DIMENSIONS)
        grid_fields = tuple(
            f for f in fields if f not in ("placement", "damping", "impact_law")
        ) + ("zeta1", "zeta2", "sigma")
    grid_in = data.get("grid", {})
    if not isinstance(grid_in, dict) or not grid_in:
        raise SpecError("grid", grid_in, "a non-empty table of axes")
    grid = {}
    for k, v in grid_in.items():
        if k not in grid_fields:
            raise SpecError(f"grid.{k}", v, f"one of {', '.join(grid_fields)}")
        if k in base or (design is not None and k in design):
            raise SpecError(f"grid.{k}", v, "not also fixed in [parameters] or [design]")
        convert = None
        if k in dims_of:
            dim = dims_of[k]

            def convert(q, dim=dim, k=k):  # "4 in" -> 0.1016 (SI)
                try:
                    return parse_quantity(q, dim, f"grid.{k}")
                except ParameterError as exc:
                    raise SpecError(f"grid.{k}", q, exc.allowed) from None

        grid[k] = _axis(f"grid.{k}", v, convert)
    if math.prod(len(v) for v in grid.values()) > MAX_POINTS:
        raise SpecError("grid", {k: len(v) for k, v in grid.items()},
                        f"at most {MAX_POINTS} points in all")
    if an.needs_sigma and "sigma" not in grid:
        raise SpecError("grid.sigma", None, f"present for analysis {name!r}")
    if not an.needs_sigma and "sigma" in grid:
        raise SpecError("grid.sigma", grid_in["sigma"], f"absent for analysis {name!r} (use [sweep])")
    sweep_in = data.get("sweep", {})
    if not isinstance(sweep_in, dict):
        raise SpecError("sweep", sweep_in, "a table")
    sweep = {}
    for k, v in sweep_in.items():
        if k not in an.sweep_keys:
            raise SpecError(f"sweep.{k}", v, f"one of {', '.join(an.sweep_keys) or '(none)'}")
        sweep[k] = _axis(f"sweep.{k}", v)
    for k in an.sweep_keys:
        if k not in sweep:
            raise SpecError(f"sweep.{k}", None, f"present for analysis {name!r}")
    opts_in = data.get("options", {})
    if not isinstance(opts_in, dict):
        raise SpecError("options", opts_in, "a table")
    options = dict(an.options)
    for k, v in opts_in.items():
        if k not in an.options:
            raise SpecError(f"options.{k}", v, f"one of {', '.join(an.options) or '(none)'}")
        default = an.options[k]
        if isinstance(default, bool) != isinstance(v, bool) or (
            not isinstance(v, type(default)) and not (isinstance(default, float) and isinstance(v, int))
        ):
            raise SpecError(f"options.{k}", v, f"of type {type(default).__name__}")
        options[k] = v
    # An axis that the analysis itself produces (e.g. the force levels of a peak-response
    # sweep) cannot also be a grid axis: the stored dimensions would collide.
    produced = set(an.sweep_keys) | {
        d for dims_, _shape, _attrs in an.outputs(sweep, options).values() for d in dims_
    }
    for k in grid:
        if k in produced:
            raise SpecError(
                f"grid.{k}", grid_in[k],
                f"not a grid axis for analysis {name!r}: it is one of its output dimensions "
                "(give it in [sweep])",
            )
    ex = data.get("execution", {})
    if not isinstance(ex, dict):
        raise SpecError("execution", ex, "a table")
    for k in ex:
        if k != "block":
            raise SpecError(f"execution.{k}", ex[k], "the key block", problem="is not a known key")
    block = ex.get("block", 0)
    if isinstance(block, bool) or not isinstance(block, int) or block < 0:
        raise SpecError("execution.block", block, "an integer >= 0 (0: automatic)")
    last = list(grid.values())[-1]
    if block == 0:
        block = max(1, min(len(last), 16))
    block = min(block, len(last))
    title = data.get("title", "")
    if not isinstance(title, str):
        raise SpecError("title", title, "a string")
    # Check the parameters at the grid corners now, so a bad value fails before any work.
    spec_tmp = StudySpec(name, dict(base), grid, sweep, options, block, title, "", design)
    for corner in ({k: 0 for k in grid}, {k: len(v) - 1 for k, v in grid.items()}):
        try:
            spec_tmp.parameters_at(tuple(corner.values()))
        except ParameterError as exc:
            if exc.field in grid:
                field = f"grid.{exc.field}"
            elif design is not None:
                field = f"design.{exc.field}"
            elif exc.field in base:
                field = f"parameters.{exc.field}"
            else:
                field = exc.field
            raise SpecError(field, exc.value, exc.allowed) from None
        except TypeError as exc:
            import re

            missing = re.search(r"required (?:positional |keyword-only )?argument: '(\w+)'",
                                str(exc))
            if design is not None and missing:
                raise SpecError(f"design.{missing.group(1)}", None, "given (a required quantity)",
                                problem="is missing") from None
            raise SpecError("parameters" if design is None else "design", None, str(exc),
                            problem="is inconsistent") from None
    for axis_name, axis in grid.items():
        for v in axis:
            kw = dict(base if design is None else design)
            if axis_name == "sigma":
                if v < 0:
                    raise SpecError("grid.sigma", float(v), "finite and >= 0")
                continue
            kw[axis_name] = float(v)
            try:
                if design is None:
                    _make_parameters(kw)
                else:
                    _make_design(kw).to_parameters()
            except ParameterError as exc:
                raise SpecError(f"grid.{axis_name}", float(v), exc.allowed) from None
    canonical = json.dumps(
        {
            "analysis": name,
            "parameters": base,
            "design": design,
            "grid": {k: v.tolist() for k, v in grid.items()},
            "sweep": {k: v.tolist() for k, v in sweep.items()},
            "options": options,
            "block": block,
        },
        sort_keys=True,
    )
    return StudySpec(name, dict(base), grid, sweep, options, block, title, canonical,
                     None if design is None else dict(design))


def load_spec(path: str | Path) -> StudySpec:
    """Read and validate a study spec TOML file (see :func:`parse_spec`).

    Parameters
    ----------
    path : path

    Returns
    -------
    StudySpec
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(str(path), "malformed TOML", f"valid TOML ({exc})") from None
    return parse_spec(data)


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


def _compute_block(spec: StudySpec, outer: tuple[int, ...], sl: slice) -> dict[str, np.ndarray]:
    """Run the analysis on one block (executes on a worker)."""
    an = ANALYSES[spec.analysis]
    outs = an.outputs(spec.sweep, spec.options)
    n = sl.stop - sl.start
    result = {k: np.full((n,) + shp, np.nan) for k, (_d, shp, _a) in outs.items()}
    status = np.zeros(n, dtype=np.int8)
    messages = [""] * n
    for i, j in enumerate(range(sl.start, sl.stop)):
        try:
            p, sigma = spec.parameters_at(outer + (j,))
            values = an.compute(p, sigma, spec.sweep, spec.options)
            for k in outs:
                result[k][i] = values[k]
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
    outs = an.outputs(spec.sweep, spec.options)
    tmp = path.with_name(path.name + ".creating")
    if tmp.exists():
        shutil.rmtree(tmp)
    root = zarr.open_group(str(tmp), mode="w")
    dims = spec.dims
    chunks_grid = (1,) * (len(dims) - 1) + (spec.block,)
    from .units import DESIGN_DIMENSIONS, SI_UNITS

    for name, axis in spec.grid.items():
        a = root.create_array(name, shape=axis.shape, dtype="f8", dimension_names=[name])
        a[:] = axis
        unit = SI_UNITS.get(DESIGN_DIMENSIONS.get(name, ""), "1")
        a.attrs.update({"long_name": name.replace("_", " "), "units": unit})
    for name, axis in spec.sweep.items():
        # Sweep axes that are not output dimensions are kept as coordinates of their own.
        if name not in {d for dims_, _s, _a in outs.values() for d in dims_}:
            a = root.create_array(f"sweep_{name}", shape=axis.shape, dtype="f8",
                                  dimension_names=[f"sweep_{name}"])
            a[:] = axis
            a.attrs.update({"long_name": f"swept {name}", "units": "1"})
    extra = an.coords(spec.sweep, spec.options) if an.coords else {}
    for name, axis in extra.items():
        a = root.create_array(name, shape=np.shape(axis), dtype="f8", dimension_names=[name])
        a[:] = axis
    for name, (edims, eshape, attrs) in outs.items():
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
    st.attrs.update({"long_name": "point status", "flag_values": "-1 0 1",
                     "flag_meanings": "not_computed ok failed"})
    root.create_array(
        "message", shape=spec.shape, chunks=chunks_grid, dtype=str, fill_value="",
        dimension_names=list(dims),
    )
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
    # Array metadata never changes after creation (only chunks are written), so the
    # consolidated metadata stays valid and plain `xr.open_zarr(store)` opens it quietly.
    import warnings

    with warnings.catch_warnings():
        # zarr-python's own consolidated metadata for format 3; xarray reads it.
        warnings.simplefilter("ignore", category=UserWarning)
        zarr.consolidate_metadata(str(tmp))
    os.replace(tmp, path)  # the store appears complete or not at all


def _done_blocks(root) -> np.ndarray:
    arr = root["progress/done"]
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
        Discard an existing store instead of resuming.

    Returns
    -------
    xarray.Dataset
        Grid coordinates as dimensions, the analysis outputs, ``status`` per point, and the
        spec in ``attrs``.

    Raises
    ------
    SpecError
        If the store was made from a different spec.
    """
    import zarr

    path = Path(store)
    if path.exists() and overwrite:
        shutil.rmtree(path)
    if not path.exists():
        _create_store(spec, path)
    root = zarr.open_group(str(path), mode="r+")
    if root.attrs.get("spec_sha256") != spec.digest:
        raise SpecError(
            "store", str(path),
            "a store made from this same spec (it was made from a different one; "
            "use another --out or --overwrite)",
        )
    blocks = list(_blocks(spec))
    done = _done_blocks(root)
    sizes = {bid: sl.stop - sl.start for bid, _o, sl in blocks}
    total = int(np.prod(spec.shape))
    finished = sum(sizes[b] for b in range(len(blocks)) if done[b])
    if progress:
        progress(finished, total)
    todo = [(bid, o, sl) for bid, o, sl in blocks if not done[bid]]
    if executor is None:
        for bid, o, sl in todo:
            res = _compute_block(spec, o, sl)
            _write_block(root, spec, o, sl, res, bid)
            finished += sizes[bid]
            if progress:
                progress(finished, total)
    else:
        futures = {executor.submit(_compute_block, spec, o, sl): (bid, o, sl) for bid, o, sl in todo}
        for fut in cf.as_completed(futures):
            bid, o, sl = futures[fut]
            res = fut.result()
            _write_block(root, spec, o, sl, res, bid)
            finished += sizes[bid]
            if progress:
                progress(finished, total)
    return open_study(path)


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


@contextmanager
def make_executor(workers: int | None = None, scheduler: str | None = None):
    """Context manager yielding the executor for a study.

    Parameters
    ----------
    workers : int, optional
        ``1``: run serially (yields ``None``). Otherwise the number of worker processes of an
        embedded ``dask.distributed.LocalCluster`` (default: all cores).
    scheduler : str, optional
        Address of an existing ``dask.distributed`` scheduler (``tcp://host:8786``); the
        study then runs there with no other change.
    """
    if scheduler is None and workers == 1:
        yield None
        return
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, ValueError, TimeoutError) as exc:
            raise SpecError("--scheduler", scheduler,
                            f"the address of a running dask.distributed scheduler ({exc})",
                            ) from None
        try:
            yield client.get_executor(pure=False)
        finally:
            client.close()
        return
    import dask

    n = workers or os.cpu_count() or 1
    with dask.config.set(LOCAL_CLUSTER_CONFIG):
        # The worker processes inherit this process's environment when they are spawned, and
        # every earlier LocalCluster's nannies have written Dask's default pre-spawn variables
        # into it (``os.environ.update``), so the config alone does not keep them out.
        with _environ_without(_WORKER_ENV_DROP):
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   dashboard_address=None)
        with cluster, Client(cluster) as client:
            yield client.get_executor(pure=False)


#: Variables the embedded cluster's workers are started without (see LOCAL_CLUSTER_CONFIG).
_WORKER_ENV_DROP = ("MALLOC_TRIM_THRESHOLD_",)


@contextmanager
def _environ_without(names):
    """``os.environ`` without ``names`` inside the block; restored as it was afterwards."""
    saved = {k: os.environ.pop(k) for k in names if k in os.environ}
    try:
        yield
    finally:
        os.environ.update(saved)


#: Settings of the embedded cluster, made for CPU-bound studies that fill every core.
#:
#: * Dask starts its workers with ``MALLOC_TRIM_THRESHOLD_=65536`` (so that long-lived data
#:   workers hand freed memory back to the OS). For our tasks — NumPy temporaries of
#:   10–100 kB, allocated and freed thousands of times — that turns each free into pages
#:   returned and each allocation into page faults: measured on a Fig. 11 orbit task,
#:   8,600 minor faults instead of 2,400 and 20–35 % more time than the same call in a plain
#:   process. The workers here get glibc's own (adaptive) thresholds and the thread-count
#:   variables Dask sets anyway; the fault count and the time then match a plain process.
#: * The default housekeeping (statistical profiler sampling every task's stack each 10 ms,
#:   event-loop watchdog every 20 ms, memory monitors and work stealing every 100 ms, system
#:   monitor every 500 ms) costs an idle 2-worker cluster 16 % of a core here; with these
#:   settings 3 %. There is no dashboard to show profiles, and memory is still watched
#:   (every second).
#:
#: A cluster given with ``--scheduler`` keeps its own configuration.
LOCAL_CLUSTER_CONFIG = {
    "distributed.nanny.pre-spawn-environ": {
        "OMP_NUM_THREADS": 1, "MKL_NUM_THREADS": 1, "OPENBLAS_NUM_THREADS": 1,
    },
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.scheduler.work-stealing-interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
}


# -- built-in analyses -------------------------------------------------------------------
def _modes_outputs(sweep, options):
    return {
        "omega1": ((), (), {"long_name": "in-phase natural frequency ω₁", "units": "1"}),
        "omega2": ((), (), {"long_name": "out-of-phase natural frequency ω₂", "units": "1"}),
    }


def _modes_compute(p: Parameters, sigma, sweep, options):
    from .model import modes

    w, _phi = modes(p, sigma)
    return {"omega1": w[0], "omega2": w[1]}


register_analysis(
    Analysis("modes", _modes_compute, _modes_outputs, needs_sigma=True)
)
