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
import contextlib
import dataclasses
import hashlib
import json
import math
import os
import tomllib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from ..budget import STUDY_LOAD_FACTOR, STUDY_POINT_OVERHEAD, Plan, count
from ..outputs import hold_interrupts, interrupt_pending
from ..structures.builders import DEFAULT_BUILDER, build_structure, get_builder
from ..structures.parameters import PARAMETER_FIELDS, ParameterError, Parameters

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
    "analysis", "structure", "parameters", "design", "grid", "sweep", "options", "execution",
    "title",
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
#: Largest number of blocks (tasks, and chunk files per output array): each costs ~10 ms of
#: store writes and scheduler bookkeeping, whatever its size. The automatic block size grows
#: so that a grid within MAX_POINTS stays within this where its last axis allows.
MAX_BLOCKS = 100_000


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
    sweep_keys : tuple of str
        The ``[sweep]`` axes it needs.
    structures : bool
        It also runs on a structure other than the paper's blade (a spec's ``[structure]``
        table with another builder): then ``compute(structure: Structure, sigma, sweep,
        options)`` and ``outputs(sweep, options, structure=structure)``, the structure
        labelling the outputs by its coordinates' names and units. The paper's blade is
        always given to ``compute`` as its Parameters.
    """

    name: str
    compute: Callable[..., dict[str, Any]]
    outputs: Callable[..., dict[str, tuple[tuple[str, ...], tuple[int, ...], dict]]]
    needs_sigma: bool = False
    options: dict[str, Any] = dataclasses.field(default_factory=dict)
    coords: Callable[..., dict[str, np.ndarray]] | None = None
    sweep_keys: tuple[str, ...] = ()
    structures: bool = False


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


def _check_distinct(key: str, given: Any, axis: np.ndarray) -> None:
    """Refuse an axis with a repeated value (after unit conversion: "4 in" = "101.6 mm")."""
    srt = np.sort(axis)
    same = np.flatnonzero(np.abs(np.diff(srt)) <= 1e-12 * np.maximum(np.abs(srt[1:]), 1e-300))
    if same.size:
        raise SpecError(key, given, f"distinct values ({srt[same[0]]:g} appears more than once)")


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
    #: ``{"builder": name, **fixed parameters}`` of a structure other than the paper's
    #: blade (None: the paper's blade from ``base`` or ``design``).
    structure: dict[str, Any] | None = None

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
        p, sigma, _design = self.point_at(index)
        return p, sigma

    @property
    def builder(self) -> str:
        """Name of the structure builder (``"paper_blade"`` unless ``[structure]`` names
        another)."""
        return DEFAULT_BUILDER if self.structure is None else self.structure["builder"]

    def structure_at(self, index: tuple[int, ...]):
        """``(Structure, σ or None)`` at a grid index (any builder; the paper's blade from
        its Parameters)."""
        if self.structure is None:
            from ..structures import paper_blade

            p, sigma, design = self.point_at(index)
            return paper_blade(p if design is None else design), sigma
        kw = {k: v for k, v in self.structure.items() if k != "builder"}
        sigma = None
        for (name, axis), i in zip(self.grid.items(), index, strict=True):
            if name == "sigma":
                sigma = float(axis[i])
            else:
                kw[name] = float(axis[i])
        return build_structure(self.builder, kw), sigma

    def outputs(self) -> dict[str, tuple[tuple[str, ...], tuple[int, ...], dict]]:
        """The analysis's per-point outputs (labelled by the structure for a
        ``[structure]`` spec): ``{name: (extra dims, shape, attrs)}``."""
        an = ANALYSES[self.analysis]
        if self.structure is None:
            return an.outputs(self.sweep, self.options)
        first = tuple(0 for _ in self.grid)
        return an.outputs(self.sweep, self.options, structure=self.structure_at(first)[0])

    def point_at(self, index: tuple[int, ...]):
        """``(Parameters, σ or None, Design or None)`` at a grid index (the paper's blade;
        see :meth:`structure_at` for a ``[structure]`` spec)."""
        kw = dict(self.base if self.design is None else self.design)
        sigma = None
        speed = None
        for (name, axis), i in zip(self.grid.items(), index, strict=True):
            if name == "sigma":
                sigma = float(axis[i])
            elif name == "speed":
                speed = float(axis[i]) * _RPM
            else:
                kw[name] = float(axis[i])
        if self.design is not None:
            d = _make_design(kw)
            if speed is not None:
                sigma = speed / d.natural_frequency
            return d.to_parameters(), sigma, d
        return _make_parameters(kw), sigma, None


def _make_design(kw: dict[str, Any]):
    from ..structures.units import Design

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


#: Design fields that set ω₀ (σ = Ω/ω₀) and the force scale K_tψ₀/L (f = F₀L/(K_tψ₀)).
_SPEED_SCALE_FIELDS = ("omega0", "torsional_stiffness", "modal_mass", "blade_length")
_FORCE_SCALE_FIELDS = _SPEED_SCALE_FIELDS + ("rattle_angle",)
_RPM = math.pi / 30.0  # rad/s per rpm


def _base_design(design: dict[str, Any], grid: dict[str, np.ndarray]):
    """The design at the first point of the grid (for the scales that do not vary)."""
    kw = dict(design)
    kw.update({k: float(v[0]) for k, v in grid.items() if k not in ("sigma", "speed")})
    return _make_design(kw)


def _unit_error(key: str, value: Any, exc: ParameterError) -> SpecError:
    """A unit problem of ``value`` as a one-line SpecError naming ``key``: "grid.speed =
    '900 N' is not an angular speed ('N' is a unit of force): must be one such as rad/s, …"."""
    msg = str(exc.allowed)
    if isinstance(value, str) and msg.startswith(f"{value!r} "):
        problem, sep, allowed = msg[len(repr(value)) + 1:].partition("expected ")
        if sep:
            return SpecError(key, value, allowed, problem=problem.rstrip(" :;"))
    return SpecError(key, value, msg)


def _grid_converter(key: str, dim: str | None, design: dict[str, Any] | None):
    """Entry converter of a physical grid axis: SI for design quantities, rpm for ``speed``;
    a force amplitude may also be given as its moment about the pivot (N*m)."""
    from ..structures.units import _tip_force, parse_quantity

    def convert(q):
        try:
            if key == "speed":
                if design is None:
                    raise SpecError("grid.speed", q, "used with a [design] table (for ω₀); "
                                    "use grid.sigma with [parameters]")
                if not isinstance(q, str):
                    raise SpecError("grid.speed", q, 'a speed with a unit, e.g. "900 rpm"',
                                    problem="has the wrong type")
                return parse_quantity(q, "angular_speed", "grid.speed") / _RPM
            if key == "force_amplitude" and isinstance(q, str) and "blade_length" in design:
                # a moment F₀L about the pivot needs L; with L gridded only forces are taken
                return _tip_force(q, parse_quantity(design["blade_length"], "length"),
                                  "grid.force_amplitude")
            return parse_quantity(q, dim, f"grid.{key}")
        except SpecError:
            raise
        except ParameterError as exc:
            raise _unit_error(f"grid.{key}", q, exc) from None

    return convert


def _sweep_converter(key: str, value: Any, design: dict[str, Any] | None,
                     grid: dict[str, np.ndarray]):
    """Entry converter of a sweep axis given with units (speeds → σ, forces → f), or None.

    Only possible where the scale is one number for the whole study: ω₀ for speeds, K_tψ₀/L
    for forces; a grid over a quantity that changes the scale is refused (give σ or f)."""
    entries = list(value.values()) if isinstance(value, dict) else (
        value if isinstance(value, list) else [value])
    if not any(isinstance(e, str) for e in entries):
        return None
    if design is None or key not in ("sigma", "force"):
        return None  # _axis refuses the strings with its own message
    fields = _SPEED_SCALE_FIELDS if key == "sigma" else _FORCE_SCALE_FIELDS
    varying = [f for f in fields if f in grid]
    what = "speeds" if key == "sigma" else "forces"
    if varying:
        raise SpecError(f"sweep.{key}", value,
                        f"numbers ({'σ' if key == 'sigma' else 'f'}): {what} with units need one "
                        f"scale for the whole study, and grid.{varying[0]} changes it")
    from ..structures.units import dimensionless_force, parse_quantity

    try:
        d = _base_design(design, grid)
    except (ParameterError, TypeError) as exc:
        raise SpecError(f"sweep.{key}", value, f"a valid [design] to convert {what} ({exc})") from None

    def convert(q):
        if not isinstance(q, str):
            return q
        try:
            if key == "sigma":
                return parse_quantity(q, "angular_speed", "sweep.sigma") / d.natural_frequency
            return dimensionless_force(q, d)
        except ParameterError as exc:
            raise _unit_error(f"sweep.{key}", q, exc) from None

    return convert


def parse_spec(data: dict[str, Any]) -> StudySpec:
    """Validate a study spec given as a dict (the parsed TOML).

    Keys: ``analysis`` (name in :data:`ANALYSES`), ``title``, ``[parameters]`` (fixed
    Parameters fields; ``zeta1``/``zeta2`` for damping, ``gamma`` instead of ``tuning``
    allowed), ``[grid]`` (axes over any of μ, α, δ, ñ, n, e, f, ζ₁, ζ₂, σ: a list or
    ``{start, stop, num}``), ``[sweep]`` (analysis-specific axes such as the σ range of a
    peak-response sweep), ``[options]`` (analysis options) and ``[execution]``
    (``block``: grid points per task and per stored chunk, counted along the last grid axis;
    0 or absent: automatic, at least 16 points and at most :data:`MAX_BLOCKS` blocks).
    Axis values must be distinct (a repeated value would be computed twice and make the
    stored coordinate ambiguous).

    With a physical ``[design]`` table instead of ``[parameters]`` (quantities with units,
    see :class:`~tunedimpact.structures.units.Design`), grid axes may be design quantities with units
    (stored in SI), ``speed`` with units instead of ``sigma`` (stored in rpm; σ = Ω/ω₀ per
    point) and ``force_amplitude`` in N or as a moment in N·m; ``[sweep]`` ``sigma`` and
    ``force`` entries may be speeds and forces with units when ω₀ (speeds) or K_tψ₀/L
    (forces) is the same at every grid point.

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
    data, structure = _parse_structure(data, an)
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
        from ..structures.units import DESIGN_DIMENSIONS, Design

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
        ) + ("zeta1", "zeta2", "sigma", "speed")
    if structure is not None:
        builder = get_builder(structure["builder"])
        grid_fields = tuple(q.name for q in builder.parameters if q.gridded) + ("sigma",)
    grid_in = data.get("grid", {})
    if not isinstance(grid_in, dict) or not grid_in:
        raise SpecError("grid", grid_in, "a non-empty table of axes")
    grid = {}
    for k, v in grid_in.items():
        if k not in grid_fields:
            raise SpecError(f"grid.{k}", v, f"one of {', '.join(grid_fields)}")
        if k in base or (design is not None and k in design):
            raise SpecError(f"grid.{k}", v, "not also fixed in [parameters] or [design]")
        if structure is not None and k in structure["given"]:
            raise SpecError(f"grid.{k}", v, "not also fixed in [structure]")
        convert = None
        if k in dims_of or k == "speed":
            convert = _grid_converter(k, dims_of.get(k), design)

        grid[k] = _axis(f"grid.{k}", v, convert)
        _check_distinct(f"grid.{k}", v, grid[k])
    if math.prod(len(v) for v in grid.values()) > MAX_POINTS:
        raise SpecError("grid", {k: len(v) for k, v in grid.items()},
                        f"at most {MAX_POINTS} points in all")
    if "sigma" in grid and "speed" in grid:
        raise SpecError("grid.speed", grid_in["speed"], "absent when grid.sigma is given (one of them)")
    speed_key = "speed" if "speed" in grid else "sigma"
    if an.needs_sigma and speed_key not in grid:
        raise SpecError("grid.sigma", None, f"present for analysis {name!r} "
                        "(or grid.speed with units and a [design])")
    if not an.needs_sigma and speed_key in grid:
        raise SpecError(f"grid.{speed_key}", grid_in[speed_key],
                        f"absent for analysis {name!r} (use [sweep])")
    reference = None  # the structure at the first grid point, for labels and checks
    if structure is not None:
        fixed = {k: v for k, v in structure.items()
                 if k not in ("builder", "given") and k not in grid}
        structure = {"builder": structure["builder"], **fixed}
        first_kw = {**fixed, **{k: float(a[0]) for k, a in grid.items() if k != "sigma"}}
        reference = _checked_structure(structure["builder"], first_kw, grid)
    sweep_in = data.get("sweep", {})
    if not isinstance(sweep_in, dict):
        raise SpecError("sweep", sweep_in, "a table")
    sweep = {}
    for k, v in sweep_in.items():
        if k not in an.sweep_keys:
            raise SpecError(f"sweep.{k}", v, f"one of {', '.join(an.sweep_keys) or '(none)'}")
        sweep[k] = _axis(f"sweep.{k}", v, _sweep_converter(k, v, design, grid))
        _check_distinct(f"sweep.{k}", v, sweep[k])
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
    outs_now = (an.outputs(sweep, options) if reference is None
                else an.outputs(sweep, options, structure=reference))
    produced = set(an.sweep_keys) | {d for dims_, _shape, _attrs in outs_now.values() for d in dims_}
    if "force" in produced:
        # the physical force is the swept f in newtons: gridded, it would be ignored (the
        # sweep's forces are what is computed at every grid point)
        produced.add("force_amplitude")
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
    npoints = math.prod(len(v) for v in grid.values())
    if block == 0:
        block = max(1, min(len(last), max(16, math.ceil(npoints / MAX_BLOCKS))))
    block = min(block, len(last))
    nblocks = (npoints // len(last)) * math.ceil(len(last) / block)
    if nblocks > MAX_BLOCKS:
        raise SpecError(
            "execution.block", block,
            f"large enough for at most {MAX_BLOCKS} blocks (this grid gives {nblocks}; blocks "
            "run along the last grid axis, so put the longest axis last or use a larger block)",
        )
    title = data.get("title", "")
    if not isinstance(title, str):
        raise SpecError("title", title, "a string")
    if structure is not None:
        _check_structure_grid(structure, grid)
        canonical = json.dumps(
            {"analysis": name, "structure": structure,
             "grid": {k: v.tolist() for k, v in grid.items()},
             "sweep": {k: v.tolist() for k, v in sweep.items()},
             "options": options, "block": block},
            sort_keys=True,
        )
        return StudySpec(name, {}, grid, sweep, options, block, title, canonical, None,
                         structure)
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
            raise _unit_error(field, exc.value, exc) from None
        except TypeError as exc:
            import re

            missing = re.search(r"required (?:positional |keyword-only )?argument: '(\w+)'",
                                str(exc))
            if design is not None and missing:
                raise SpecError(f"design.{missing.group(1)}", None, "given (a required quantity)",
                                problem="is missing") from None
            raise SpecError("parameters" if design is None else "design", None, str(exc),
                            problem="is inconsistent") from None
    # Each axis value is checked with the other axes at their first value, as they are in
    # the study: alone it could lack a quantity that another axis supplies (gridding
    # absorber_mass beside ball_radius once reported mass_ratio as "missing").
    first = {k: float(a[0]) for k, a in grid.items() if k not in ("sigma", "speed")}
    for axis_name, axis in grid.items():
        for v in _checked_values(axis):
            kw = dict(base if design is None else design)
            kw.update(first)
            if axis_name in ("sigma", "speed"):
                if v < 0:
                    raise SpecError(f"grid.{axis_name}", float(v), "finite and >= 0")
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


def _parse_structure(data: dict[str, Any], an: Analysis
                     ) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """The spec's ``[structure]`` table: ``(data, None)`` for the paper's blade (its
    parameters in [structure] moved to [parameters], so that the spec is the one it was
    before structures, digest included), else ``(data, {"builder", "given", **values})``."""
    table = data.get("structure")
    if table is None:
        return data, None
    if not isinstance(table, dict):
        raise SpecError("structure", table, "a table with builder = \"<name>\" and its parameters")
    if "builder" not in table:
        raise SpecError("structure.builder", None, "given: the name of a structure builder "
                        f"(one of {', '.join(sorted(_builders()))})", problem="is missing")
    try:
        b = get_builder(table["builder"])
    except ParameterError as exc:
        raise _as_spec_error(exc) from None
    given = {k: v for k, v in table.items() if k != "builder"}
    if b.name == DEFAULT_BUILDER:
        base = data.get("parameters", {})
        if not isinstance(base, dict):
            raise SpecError("parameters", base, "a table")
        for k, v in given.items():
            if k in base:
                raise SpecError(f"structure.{k}", v, "given once (it is also in [parameters])")
            if k not in PARAMETER_FIELDS:
                raise SpecError(f"structure.{k}", v, f"a parameter of builder 'paper_blade': "
                                f"one of {', '.join(PARAMETER_FIELDS)}", problem="is not known")
        if given and "design" in data:
            raise SpecError(f"structure.{next(iter(given))}", next(iter(given.values())),
                            "absent when a [design] table is given (the design sets it)")
        out = {k: v for k, v in data.items() if k != "structure"}
        if given:
            out["parameters"] = {**base, **given}
        return out, None
    if not an.structures:
        supported = sorted(k for k, a in ANALYSES.items() if a.structures)
        raise SpecError("analysis", an.name, f"one of {', '.join(supported)} for structure "
                        f"builder {b.name!r} (this analysis reads the paper's blade)")
    for key in ("parameters", "design"):
        if key in data:
            raise SpecError(key, data[key], f"absent with [structure] builder = {b.name!r} "
                            "(its parameters go in [structure])")
    try:
        values = b.values(given, "structure")
    except ParameterError as exc:
        raise _as_spec_error(exc) from None
    return data, {"builder": b.name, "given": set(given), **values}


def _as_spec_error(exc: ParameterError) -> SpecError:
    """The same one-line message as a SpecError (field, value, problem, allowed)."""
    head = f"{exc.field} = {exc.value!r} "
    msg = str(exc)
    problem = msg[len(head):].split(": must be ", 1)[0] if msg.startswith(head) else "is not valid"
    return SpecError(exc.field, exc.value, exc.allowed, problem=problem)


def _builders() -> list[str]:
    from ..structures.builders import BUILDERS

    return list(BUILDERS)


def _checked_structure(builder: str, kw: dict[str, Any], grid: dict[str, np.ndarray]):
    """The structure of ``builder`` at ``kw``; a bad value as a SpecError naming its key
    (``grid.<name>`` for a gridded parameter, else ``structure.<name>``)."""
    try:
        return build_structure(builder, kw)
    except ParameterError as exc:
        key = exc.field.split(".", 1)[-1]
        if key in grid:
            raise SpecError(f"grid.{key}", exc.value, exc.allowed) from None
        raise _as_spec_error(exc) from None


def _check_structure_grid(structure: dict[str, Any], grid: dict[str, np.ndarray]) -> None:
    """Build the structure at the grid's corners and at each axis value (the other axes at
    their first value), so that a bad value fails before any work."""
    fixed = {k: v for k, v in structure.items() if k != "builder"}
    axes = {k: a for k, a in grid.items() if k != "sigma"}
    if "sigma" in grid and np.any(grid["sigma"] < 0):
        raise SpecError("grid.sigma", float(np.min(grid["sigma"])), "finite and >= 0")
    for corner in (0, -1):
        _checked_structure(structure["builder"],
                           {**fixed, **{k: float(a[corner]) for k, a in axes.items()}}, grid)
    first = {k: float(a[0]) for k, a in axes.items()}
    for name, axis in axes.items():
        for v in _checked_values(axis):
            _checked_structure(structure["builder"], {**fixed, **first, name: float(v)}, grid)


#: Grid values checked one by one when a spec is read (~50 µs each); a longer axis is
#: checked at its ends and at this many evenly spaced values, and a point that still turns
#: out invalid is stored as failed with its message, like any point whose analysis fails.
_CHECK_VALUES = 10_000


def _checked_values(axis: np.ndarray) -> np.ndarray:
    """The values of ``axis`` that :func:`parse_spec` checks (all of a short axis)."""
    if axis.size <= _CHECK_VALUES:
        return axis
    pick = np.linspace(0, axis.size - 1, _CHECK_VALUES).round().astype(int)
    return np.concatenate([axis[pick], [axis.min(), axis.max()]])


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
        cluster = client = None
        try:
            # Ctrl-C in a terminal reaches the whole process group. SIGINT is blocked in this
            # thread while the cluster starts: Dask's IO-loop thread, created inside
            # LocalCluster(), inherits the mask, and so do the threads it starts the workers
            # from and the worker processes themselves (a signal mask survives fork and
            # exec), so the workers never react to SIGINT and the main process alone shuts
            # the cluster down: no traceback from every worker. A SIGINT sent meanwhile is
            # not lost (as it was when SIGINT was ignored here): it stays pending and reaches
            # our handler when the block is lifted, inside hold_interrupts.
            with _environ_without(_WORKER_ENV_DROP), hold_interrupts():
                with _sigint_blocked():
                    # ":0": the scheduler's HTTP endpoint on a free port (None means 8787,
                    # and a warning on stderr whenever another cluster has that port).
                    cluster = LocalCluster(n_workers=0, threads_per_worker=1, processes=True,
                                           dashboard_address=":0")
                    client = Client(cluster)
                    if _start_interrupted() is None:
                        cluster.scale(n)
                        _wait_spawned(cluster, n)
                if interrupt_pending() is None:
                    _wait_connected(client, n)
            yield client.get_executor(pure=False)
        finally:
            import sys

            interrupted = sys.exc_info()[1] is not None  # an interrupt or an error
            # Shut down whatever was started, also after an interrupt; a second Ctrl-C
            # during the shutdown is ignored rather than leaving workers behind.
            with hold_interrupts(swallow=True):
                _close_cluster(cluster, client, hurry=interrupted)


@contextmanager
def _sigint_blocked():
    """SIGINT blocked inside (main thread only); threads and processes started meanwhile
    inherit that. A SIGINT that arrives inside is delivered when the block is lifted."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    from multiprocessing import resource_tracker

    # The first process multiprocessing spawns starts its resource tracker, and that start
    # *unblocks* SIGINT in the spawning thread (Dask's IO loop) afterwards, so every worker
    # spawned after it would react to SIGINT again. Started here first, it is not started
    # (and nothing unblocked) in there.
    resource_tracker.ensure_running()
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _start_interrupted() -> int | None:
    """The exit code of a signal held while the cluster starts, or None: one taken by the
    handler (:func:`interrupt_pending`) or a SIGINT still pending behind
    :func:`_sigint_blocked` (then the workers are not started at all)."""
    import signal

    code = interrupt_pending()
    if code is None and signal.SIGINT in signal.sigpending():
        code = 128 + int(signal.SIGINT)
    return code


def _wait_spawned(cluster, n: int, timeout: float = 60.0) -> None:
    """Wait until the cluster's ``n`` worker processes exist (not yet connected)."""
    import time

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and _start_interrupted() is None:
        pids = [getattr(w, "pid", None) for w in list(cluster.workers.values())]
        if len(pids) >= n and all(pids):
            return
        time.sleep(0.01)


def _wait_connected(client, n: int, timeout: float = 120.0) -> None:
    """Wait until ``n`` workers are connected; return early on an interrupt (held)."""
    import time

    deadline = time.monotonic() + timeout
    while interrupt_pending() is None:
        try:
            client.wait_for_workers(n, timeout=0.5)
            return
        except TimeoutError:
            if time.monotonic() > deadline:
                raise OSError(f"the embedded Dask cluster's {n} workers did not start within "
                              f"{timeout:.0f} s") from None


#: Seconds after the cluster starts closing that the (frozen) workers of an interrupted study
#: are killed: their running block is lost anyway (it is recomputed on resume), and Dask
#: would wait up to 4 s per worker for it.
_HURRY_S = 0.5


def _close_cluster(cluster, client, *, hurry: bool) -> None:
    """Close the embedded cluster; after an interrupt quietly and within a few seconds."""
    import logging
    import signal
    import threading

    levels = {}
    timer = None
    if hurry:
        # Dask logs every cancelled task and broken heartbeat of a cluster going down;
        # after an interrupt those are expected and the user gets one line instead.
        # (Dask's logging config gives some children, such as tornado.application, levels of
        # their own, so each existing logger of these families is raised.)
        names = [n for n in list(logging.root.manager.loggerDict)
                 if n.split(".")[0] in ("distributed", "tornado", "asyncio")]
        for name in {"distributed", "tornado", "asyncio", *names}:
            levels[name] = logging.getLogger(name).level
            logging.getLogger(name).setLevel(logging.CRITICAL + 1)
        pids = [getattr(w, "pid", None) for w in getattr(cluster, "workers", {}).values()]
        pids = [p for p in pids if p]
        # The workers log from their own processes (each cancelled task, the lost
        # scheduler): frozen, they log nothing until they are killed. Killed only once the
        # cluster is closing, since a nanny whose worker dies while it runs starts a new one.
        _signal_children(pids, signal.SIGSTOP)
        timer = threading.Timer(_HURRY_S, _signal_children, args=(pids, signal.SIGKILL))
        timer.daemon = True
    try:
        # After an interrupt or an error, a slow or failing shutdown must not replace the
        # message the user gets.
        with contextlib.suppress(Exception) if hurry else contextlib.nullcontext():
            if client is not None:
                client.close(timeout=5)
            if timer is not None:
                timer.start()
            if cluster is not None:
                cluster.close(timeout=5)
    finally:
        if timer is not None:
            timer.cancel()
    # The levels stay raised after an interrupt: the client's event loop logs each released
    # future (and each broken connection) after close() has returned, while the process
    # exits. After a normal close they are restored.
    if not hurry:
        for name, level in levels.items():
            logging.getLogger(name).setLevel(level)


def _signal_children(pids: list[int], sig: int) -> None:
    """Send ``sig`` to the given processes, each only while it is still a child of this
    process (so never to a process that reused the pid of one that has exited)."""
    for pid in pids:
        try:
            status = Path(f"/proc/{pid}/status").read_text()
        except OSError:
            continue  # gone already (or no /proc: then leave it to Dask)
        ppid = next((line.split()[1] for line in status.splitlines()
                     if line.startswith("PPid:")), None)
        if ppid == str(os.getpid()):
            with contextlib.suppress(OSError):
                os.kill(pid, sig)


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
