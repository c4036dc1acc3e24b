"""Study specs: the TOML a study is described by, checked before any work, and the
registry of the analyses a study can run.

A spec names one registered :class:`Analysis`, a Cartesian grid over Parameters fields (or a
structure builder's parameters), for per-speed analyses a σ sweep, the analysis' options and
the block size. :func:`parse_spec` checks every key (one :class:`SpecError` naming the key, the
value and the allowed range) so that nothing is computed from a malformed file.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..structures.builders import DEFAULT_BUILDER, build_structure, get_builder
from ..structures.parameters import PARAMETER_FIELDS, ParameterError, Parameters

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


#: Called once in the driver before a study's blocks go to other processes (see
#: :func:`register_driver_setup`).
DRIVER_SETUP: list[Callable[[], None]] = []


def register_driver_setup(setup: Callable[[], None]) -> Callable[[], None]:
    """Add a function the driver runs once before it hands blocks to other processes.

    The analyses use it to fill numba's kernel cache in the driver
    (:func:`tunedimpact.analysis.warm.warm_kernels`): workers that compile the same kernel
    at once can corrupt the cache and crash.

    Parameters
    ----------
    setup : callable
        Called with no arguments; its result is ignored.

    Returns
    -------
    callable
        The same function.
    """
    if setup not in DRIVER_SETUP:
        DRIVER_SETUP.append(setup)
    return setup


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
