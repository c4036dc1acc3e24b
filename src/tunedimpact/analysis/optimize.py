"""Absorber design optimisation: the worst blade response over a speed range and a force
envelope, minimised over the absorber's design variables (``tunedimpact optimize``).

Problem
-------
A design file (``[design]`` with units, or ``[parameters]``) gives the starting design and an
``[optimize]`` table the problem (docs/user-guide.md, "Optimise the absorber"):

* ``variables``: design fields with bounds — for a ``[design]`` table ``absorber_mass`` (or
  ``mass_ratio``), ``path_radius`` (the tuning: ñ² = (α+δ)/γ, γ = d/L; with
  ``placement = "tip"`` α = 1 − γ follows it), ``absorber_position`` (or ``alpha``),
  ``rattle_angle`` ψ₀ and ``restitution``; for a ``[parameters]`` table ``mass_ratio``,
  ``tuning``, ``alpha`` and ``restitution``. Dimensional bounds are strings with units;
  results are reported in the unit of the lower bound.
* ``objectives``: ``["worst_response"]``, or it and one of ``"absorber_mass"`` /
  ``"impact_velocity"`` for a Pareto front.
* ``constraints``: upper limits on ``absorber_travel`` (d·ψ₀, the travel along the path
  from the centre to a stop), ``impact_velocity`` (the largest relative speed along the path
  at an impact, d·ψ₀ω₀·|ẏ⁻|, over the counted orbits on the speed range and the force
  envelope: a wear measure), ``absorber_mass`` and ``mass_ratio`` (the mass budget).
* ``speed_range`` (two speeds with units, or σ), ``forces`` (the force envelope: tip forces
  with units, or f), ``reading`` (which orbits count, as
  :func:`~tunedimpact.analysis.sweeps.peak_response`), and the optimiser's settings.

The worst response of a candidate is max over the forces of the tracked peak
(:mod:`tunedimpact.analysis.peak_tracking`: the orbit's matching conditions and
dP/dσ = 0, followed from force to force) with the design's damping, times ψ₀ for the blade
angle; at scan speeds where no response counts (no stable orbit, the linear response too
large for the rattle space) the locked blade's response there is taken instead, so that
the optimiser cannot gain from what the orbit readings do not describe.

Several absorbers (``absorbers = m``, 2 to 8): the design's total mass is split over m
absorbers of :func:`~tunedimpact.structures.multi_absorber_blade` (variable ``split``: the
first one's share, the rest equal) with tunings ñ + Δ(i/(m−1) − 1/2) (variable
``detuning`` Δ). Their impacting orbits have several stops, which the symmetric-orbit
machinery does not solve, so only ``reading = "linear"`` is accepted: the non-impacting
response where every absorber fits, the locked blade where one does not. It is minimised by :func:`scipy.optimize.differential_evolution` (seeded, the start
design in the initial population, constraints as
:class:`~scipy.optimize.NonlinearConstraint`). A Pareto front is built by the ε-constraint
method: the worst response minimised under a sequence of limits on the second objective.

Verification
------------
The orbit readings are not the ground truth (docs/theory.md, "Which number is the design
answer": near the locked-blade resonance the absorber can stick, and undamped the simulated
peak does not converge). So the final design(s) are simulated
(:func:`~tunedimpact.analysis.sweeps.peak_response`, ``method="simulation"``, up and down
sweeps on a :func:`~tunedimpact.analysis.sweeps.peak_grid` with the design's damping) and
reported as *confirmed* only when every force's simulated peak is converged (its
``reading_status``) and the worst simulated response is within ``verify_tolerance`` of the
predicted one.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..structures.parameters import ParameterError, Parameters
from ..structures.units import (
    Design,
    DesignError,
    DesignFile,
    convert_from_si,
    dimensionless_force,
    load_design,
    parse_quantity,
    sigma_from_speed,
)

__all__ = [
    "CONSTRAINTS",
    "DESIGN_VARIABLES",
    "OBJECTIVES",
    "PARAMETER_VARIABLES",
    "OptimizeProblem",
    "Variable",
    "evaluate_design",
    "load_optimize",
    "optimize_design",
]

#: Variables of a ``[design]`` file and their physical dimension (None: a plain number).
DESIGN_VARIABLES = {"absorber_mass": "mass", "mass_ratio": None, "path_radius": "length",
                    "absorber_position": "length", "alpha": None, "rattle_angle": "angle",
                    "restitution": None}
#: Variables of a ``[parameters]`` file (all dimensionless).
PARAMETER_VARIABLES = {"mass_ratio": None, "tuning": None, "alpha": None, "restitution": None}
#: Variables of several absorbers (``absorbers = m ≥ 2``): the first absorber's share of the
#: total mass, and the spread of the tunings ñ_i = ñ + Δ(i/(m−1) − 1/2) (ñ the centre).
MULTI_VARIABLES = {"split": None, "detuning": None}
#: Objectives: the first is always the worst response; a second makes a Pareto front.
OBJECTIVES = ("worst_response", "absorber_mass", "impact_velocity")
#: Constraints (upper limits) and their dimension.
CONSTRAINTS = {"absorber_travel": "length", "impact_velocity": "speed", "absorber_mass": "mass",
               "mass_ratio": None}
_OPT_KEYS = {"variables", "objectives", "constraints", "speed_range", "forces", "reading",
             "absorbers",
             "seed", "maxiter", "popsize", "tolerance", "pareto_points", "verify",
             "verify_tolerance", "verify_points", "scan_points"}
_UNIT = re.compile(r"^\s*[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?\s*(\S.*?)?\s*$")
#: Objective value given to a candidate that is not a valid design (e.g. α outside (0, 1)).
_INVALID = 1e30


@dataclasses.dataclass(frozen=True)
class Variable:
    """One design variable: its name, bounds in SI (or plain numbers) and display unit."""

    name: str
    lower: float
    upper: float
    unit: str = ""
    dimension: str | None = None

    def show(self, value: float) -> float:
        """``value`` (SI) in the display unit."""
        if self.dimension is None or not self.unit:
            return float(value)
        return float(convert_from_si(value, self.unit, self.dimension))


@dataclasses.dataclass(frozen=True)
class OptimizeProblem:
    """An optimisation problem read from a design file's ``[optimize]`` table.

    Attributes
    ----------
    base : DesignFile
        The starting design.
    variables : tuple of Variable
    objectives : tuple of str
        ``("worst_response",)`` or it and a second of :data:`OBJECTIVES`.
    constraints : dict
        Name → upper limit (SI, or a plain number for ``mass_ratio`` / dimensionless files).
    sigma_range : (float, float)
        Speed range as σ.
    forces : tuple of (str or float)
        The force envelope as given (tip forces with units, or f).
    reading : str
        ``"periodic"`` or ``"physical"``.
    seed, maxiter, popsize, pareto_points, scan_points : int
    verify_points : int or None
        Uniform speeds of the verifying sweeps (None: enough to resolve a peak ζ₁σ wide
        anywhere in the range, at least 41, at most 2001).
    tolerance, verify_tolerance : float
    verify : bool
    absorbers : int
        Number m of absorbers (1: the paper's blade; ≥ 2: :func:`~tunedimpact.structures.multi_absorber_blade`
        with ``split`` and ``detuning`` variables, linear reading only).
    """

    base: DesignFile
    variables: tuple[Variable, ...]
    objectives: tuple[str, ...] = ("worst_response",)
    constraints: dict = dataclasses.field(default_factory=dict)
    sigma_range: tuple[float, float] = (0.30, 0.40)
    forces: tuple = ()
    reading: str = "periodic"
    seed: int = 0
    maxiter: int = 30
    popsize: int = 8
    tolerance: float = 1e-6
    pareto_points: int = 5
    verify: bool = True
    verify_tolerance: float = 0.1
    verify_points: int | None = None
    scan_points: int = 61
    absorbers: int = 1


# ---------------------------------------------------------------------------------------
# reading the [optimize] table
# ---------------------------------------------------------------------------------------
def _err(key: str, value: Any, allowed: str, src: str, problem: str = "is out of range"
         ) -> ParameterError:
    return ParameterError(f"optimize.{key}", value, f"{allowed} (in {src})", problem=problem)


def _unit_of(text: str) -> str:
    m = _UNIT.match(text)
    return (m.group(1) or "") if m else ""


def _quantity(key: str, value: Any, dimension: str | None, physical: bool, src: str) -> float:
    """A bound or limit: a string with a unit for a dimensional quantity of a physical
    design, a plain number otherwise."""
    if dimension is not None and physical:
        if not isinstance(value, str):
            raise _err(key, value, f'a string with a unit (e.g. "1.0 {_EXAMPLE[dimension]}")',
                       src)
        if dimension == "speed":
            return _speed_si(key, value, src)
        return parse_quantity(value, dimension, f"optimize.{key}")
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise _err(key, value, "a finite number", src)
    return float(value)


_EXAMPLE = {"mass": "g", "length": "mm", "angle": "deg", "speed": "m/s"}


def _speed_si(key: str, value: str, src: str) -> float:
    """A linear speed ("0.5 m/s", "20 in/s") in m/s."""
    from ..structures.units import unit_registry

    try:
        q = unit_registry().Quantity(value)
        v = float(q.to("m/s").magnitude)
    except Exception:  # pint raises several types for bad units
        raise _err(key, value, 'a speed with a unit, e.g. "0.5 m/s"', src) from None
    if not math.isfinite(v) or v <= 0:
        raise _err(key, value, "a speed > 0", src)
    return v


def _int(key: str, value: Any, lo: int, hi: int, src: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise _err(key, value, f"an integer in [{lo}, {hi}]", src)
    return value


def _float(key: str, value: Any, lo: float, hi: float, src: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not lo < value < hi:
        raise _err(key, value, f"a number in ({lo:g}, {hi:g})", src)
    return float(value)


def load_optimize(path: str | Path) -> OptimizeProblem:
    """Read a design file with an ``[optimize]`` table (module notes).

    Parameters
    ----------
    path : str or Path
        TOML design file (a ``[design]`` or ``[parameters]`` table and ``[optimize]``).

    Returns
    -------
    OptimizeProblem

    Raises
    ------
    ParameterError
        Naming the key (``optimize.variables.path_radius``), its value and what it must be.
    FileNotFoundError
        If the file does not exist.
    """
    base = load_design(path)
    src = str(path)
    if getattr(base, "blade", None) is not None or getattr(base, "disk", None) is not None:
        raise ParameterError("structure", base.structure if base.disk is None else "disk",
                             f"the paper's blade ([design] or [parameters] without [disk]; in "
                             f"{src}) for tunedimpact optimize", problem="is not supported")
    data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    opt = data.get("optimize")
    if not isinstance(opt, dict):
        raise DesignError("optimize", f"missing: the file needs an [optimize] table ({src})")
    for key in opt:
        if key not in _OPT_KEYS:
            raise DesignError(f"optimize.{key}",
                              f"unknown key in {src}; known: {', '.join(sorted(_OPT_KEYS))}")
    physical = base.design is not None
    allowed = dict(DESIGN_VARIABLES if physical else PARAMETER_VARIABLES)
    n_abs = _int("absorbers", opt.get("absorbers", 1), 1, 8, src)
    if n_abs > 1:
        allowed.update(MULTI_VARIABLES)
    table = opt.get("variables")
    if not isinstance(table, dict) or not table:
        raise _err("variables", table, "a table of variables with [lower, upper] bounds, "
                   f"variables one of {', '.join(allowed)}", src)
    variables = []
    for name, bounds in table.items():
        if name not in allowed:
            raise _err(f"variables.{name}", name, f"one of {', '.join(allowed)} (a "
                       f"{'[design]' if physical else '[parameters]'} file)", src,
                       "is not known")
        if not isinstance(bounds, list) or len(bounds) != 2:
            raise _err(f"variables.{name}", bounds, "two bounds [lower, upper]", src)
        dim = allowed[name]
        lo, hi = (_quantity(f"variables.{name}", b, dim, physical, src) for b in bounds)
        if not lo < hi:
            raise _err(f"variables.{name}", bounds, "lower < upper", src)
        if name == "split" and not 0.0 < lo < hi < 1.0:
            raise _err(f"variables.{name}", bounds, "0 < lower < upper < 1 (the first "
                       "absorber's share of the mass)", src)
        if name == "detuning" and lo < 0.0:
            raise _err(f"variables.{name}", bounds, "bounds >= 0 (the spread of the tunings)",
                       src)
        unit = _unit_of(bounds[0]) if isinstance(bounds[0], str) else ""
        variables.append(Variable(name, lo, hi, unit, dim if physical else None))
    names = [v.name for v in variables]
    for a, b in (("absorber_mass", "mass_ratio"), ("absorber_position", "alpha")):
        if a in names and b in names:
            raise _err(f"variables.{b}", b, f"not together with {a}", src)
    if physical and "absorber_mass" in names and base.design.modal_mass is None:
        raise _err("variables.absorber_mass", "absorber_mass",
                   "a design with modal_mass (μ = m/M)", src)
    objectives = opt.get("objectives", ["worst_response"])
    if (not isinstance(objectives, list) or not 1 <= len(objectives) <= 2
            or objectives[0] != "worst_response"
            or any(o not in OBJECTIVES for o in objectives) or len(set(objectives)) != len(objectives)):
        raise _err("objectives", objectives, '["worst_response"] or "worst_response" and one '
                   'of "absorber_mass", "impact_velocity"', src, "is not valid")
    cons = {}
    ctable = opt.get("constraints", {})
    if not isinstance(ctable, dict):
        raise _err("constraints", ctable, "a table of upper limits", src)
    for name, limit in ctable.items():
        if name not in CONSTRAINTS:
            raise _err(f"constraints.{name}", name, f"one of {', '.join(CONSTRAINTS)}", src,
                       "is not known")
        if name in ("absorber_travel", "absorber_mass") and not physical:
            raise _err(f"constraints.{name}", name, "a [design] file with units", src)
        if name in ("absorber_travel", "impact_velocity") and physical and (
                base.design.rattle_angle is None):
            raise _err(f"constraints.{name}", name, "a design with rattle_angle", src)
        if name == "absorber_mass" and base.design.modal_mass is None and (
                base.design.absorber_mass is None):
            raise _err(f"constraints.{name}", name, "a design with modal_mass", src)
        v = _quantity(f"constraints.{name}", limit, CONSTRAINTS[name], physical, src)
        if v <= 0:
            raise _err(f"constraints.{name}", limit, "a limit > 0", src)
        cons[name] = v
    if "absorber_mass" in objectives and not physical:
        raise _err("objectives", objectives, "absorber_mass only for a [design] file", src)
    if "absorber_mass" in objectives and physical and base.design.modal_mass is None:
        raise _err("objectives", objectives, "absorber_mass needs a design with modal_mass",
                   src)
    if "rattle_angle" in names:
        plain = [f for f in opt.get("forces", []) if not isinstance(f, str)]
        if plain or "forces" not in opt:
            raise _err("forces", opt.get("forces"), "forces with units (tip forces, e.g. "
                       '"0.14 N") when rattle_angle is a variable (f = F₀L/(K_t ψ₀) changes '
                       "with ψ₀)", src)
    # Speed range.
    rng = opt.get("speed_range")
    if rng is None:
        if base.sigma_range is not None:
            sr = base.sigma_range
        else:
            from .linear import locked_resonance_speeds

            res = locked_resonance_speeds(base.parameters)
            if res.size == 0:
                raise _err("speed_range", None, "a speed range (the locked blade has no "
                           "order-n resonance to centre one on)", src)
            sr = (0.95 * float(res[0]), 1.05 * float(res[0]))
    else:
        if not isinstance(rng, list) or len(rng) != 2:
            raise _err("speed_range", rng, "two speeds [low, high]", src)
        sr = tuple(_sigma(base, "speed_range", v, src) for v in rng)
        if not 0 < sr[0] < sr[1]:
            raise _err("speed_range", rng, "0 < low < high", src)
    forces = opt.get("forces", [base.parameters.force])
    if not isinstance(forces, list) or not forces or len(forces) > 20:
        raise _err("forces", forces, "a list of 1 to 20 forces (tip forces with units, or f)",
                   src)
    for f in forces:
        _force(base.design, f, src)
    reading = opt.get("reading", "periodic" if n_abs == 1 else "linear")
    if reading not in ("periodic", "physical", "linear"):
        raise _err("reading", reading, 'one of "periodic", "physical", "linear"', src,
                   "is not known")
    if n_abs > 1 and reading != "linear":
        raise _err("reading", reading, '"linear" with several absorbers (their impacting '
                   "orbits have several stops, which the symmetric-orbit machinery does not "
                   "solve)", src)
    verify = opt.get("verify", True)
    if not isinstance(verify, bool):
        raise _err("verify", verify, "true or false", src, "has the wrong type")
    return OptimizeProblem(
        base=base, variables=tuple(variables), objectives=tuple(objectives), constraints=cons,
        sigma_range=(float(sr[0]), float(sr[1])), forces=tuple(forces), reading=reading,
        seed=_int("seed", opt.get("seed", 0), 0, 2**32 - 1, src),
        maxiter=_int("maxiter", opt.get("maxiter", 30), 1, 10_000, src),
        popsize=_int("popsize", opt.get("popsize", 8), 2, 1000, src),
        tolerance=_float("tolerance", opt.get("tolerance", 1e-6), 0.0, 1.0, src),
        pareto_points=_int("pareto_points", opt.get("pareto_points", 5), 2, 50, src),
        verify=verify,
        verify_tolerance=_float("verify_tolerance", opt.get("verify_tolerance", 0.1), 0.0,
                                1.0, src),
        verify_points=(None if "verify_points" not in opt else
                       _int("verify_points", opt["verify_points"], 2, 2001, src)),
        scan_points=_int("scan_points", opt.get("scan_points", 61), 8, 100_000, src),
        absorbers=n_abs,
    )


def _sigma(base: DesignFile, key: str, value: Any, src: str) -> float:
    if isinstance(value, str):
        if base.design is None:
            raise _err(key, value, "σ as a plain number (a speed with a unit needs a [design] "
                       "table)", src)
        return float(sigma_from_speed(parse_quantity(value, "angular_speed",
                                                     f"optimize.{key}"), base.design))
    if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
        raise _err(key, value, "a speed with a unit or σ > 0", src)
    return float(value)


def _force(design: Design | None, value: Any, src: str) -> float:
    """A force of the envelope as f (a tip force with a unit needs ψ₀ and K_t)."""
    if isinstance(value, str):
        if design is None or design.rattle_angle is None or design.stiffness is None:
            raise _err("forces", value, "f as a plain number (a force with a unit needs a "
                       "design with rattle_angle and modal_mass or torsional_stiffness)", src,
                       "is not valid")
        return float(dimensionless_force(value, design))
    if isinstance(value, bool) or not isinstance(value, int | float) or not (
            math.isfinite(value) and value > 0):
        raise _err("forces", value, "a tip force with a unit or f > 0", src)
    return float(value)


# ---------------------------------------------------------------------------------------
# a candidate
# ---------------------------------------------------------------------------------------
def _candidate(problem: OptimizeProblem, x: Sequence[float]) -> tuple[Parameters, Design | None]:
    """The parameters (and physical design) of a vector of variable values (SI)."""
    base = problem.base
    vals = {v.name: float(val) for v, val in zip(problem.variables, x, strict=True)
            if v.name not in MULTI_VARIABLES}
    if base.design is None:
        return base.parameters.replace(**vals), None
    ch: dict[str, Any] = {}
    for name, val in vals.items():
        if name == "path_radius":
            ch.update(path_radius=val, trough_radius=None, ball_radius=None)
        elif name == "absorber_position":
            ch.update(absorber_position=val, alpha=None, placement=None)
        elif name == "alpha":
            ch.update(alpha=val, absorber_position=None, placement=None)
        elif name == "absorber_mass":
            ch.update(absorber_mass=val, mass_ratio=None)
        elif name == "mass_ratio":
            ch.update(mass_ratio=val, absorber_mass=None)
        else:
            ch[name] = val
    d = dataclasses.replace(base.design, **ch)
    # Damping and the impact law are the design's (overrides included), the rest from d.
    p = d.to_parameters().replace(damping=base.parameters.damping,
                                  impact_law=base.parameters.impact_law)
    return p, d


def _start_vector(problem: OptimizeProblem) -> np.ndarray:
    d, p = problem.base.design, problem.base.parameters
    out = []
    for v in problem.variables:
        if v.name in MULTI_VARIABLES:
            # An even split and no detuning unless the bounds exclude them (then their middle).
            val = {"split": 0.5, "detuning": 0.0}[v.name]
            if not v.lower <= val <= v.upper:
                val = 0.5 * (v.lower + v.upper)
        elif d is None:
            val = getattr(p, v.name)
        else:
            val = {"absorber_mass": lambda: d.absorber_mass if d.absorber_mass is not None
                   else d.mu * d.modal_mass,
                   "mass_ratio": lambda: d.mu, "path_radius": lambda: d.absorber_path_radius,
                   "absorber_position": lambda: d.alpha_value * d.blade_length,
                   "alpha": lambda: d.alpha_value, "rattle_angle": lambda: d.rattle_angle,
                   "restitution": lambda: d.restitution}[v.name]()
        out.append(float(val) if val is not None else math.nan)
    return np.array(out)


def evaluate_design(problem: OptimizeProblem, x: Sequence[float] | None = None, *,
                    impact: bool | None = None) -> dict[str, Any]:
    """The worst response and the constrained quantities of one candidate design.

    Parameters
    ----------
    problem : OptimizeProblem
    x : sequence of float, optional
        Variable values (SI units, in the order of ``problem.variables``); default the
        starting design.
    impact : bool, optional
        Compute the largest impact velocity (default: when it is a constraint or objective).

    Returns
    -------
    dict
        ``x_max`` (per force, units of ψ₀), ``sigma`` (per force), ``worst_x`` (the
        largest of them and of ``hole_x``: the locked blade's response at the scan speeds
        where no response counts, whose share of the scan is ``uncovered``),
        ``worst_response`` (rad of blade angle for a physical design with ψ₀, else units
        of ψ₀), ``absorber_travel`` (m), ``absorber_mass`` (kg), ``mass_ratio``,
        ``impact_velocity`` (m/s, or units of ψ₀ω₀), ``orbit_solves``, ``params``,
        ``design``, ``forces`` (f).

    Raises
    ------
    ParameterError
        When the variables do not make a valid design (e.g. α outside (0, 1)).
    """
    from .orbits import symmetric_orbit_arrays
    from .peak_tracking import _scan_grid, _Tracker

    if x is None:
        x = _start_vector(problem)
    p, d = _candidate(problem, x)
    p = p.require_impacting()
    fs = np.array([_force(d if d is not None else problem.base.design, f, "")
                   if isinstance(f, str) else float(f) for f in problem.forces])
    if problem.absorbers > 1:
        return _evaluate_multi(problem, x, p, d, fs)
    order = np.argsort(fs)
    tr = _Tracker(problem.sigma_range, problem.reading, 1, problem.scan_points, 2)
    xs = np.empty(fs.size)
    ss = np.empty(fs.size)
    peaks: list = [None] * fs.size
    solves = 0
    for i in order:
        pk = tr.step(p, float(fs[i]), float(fs[i]))
        xs[i], ss[i], peaks[i] = pk.x_max, pk.sigma, pk
        solves += pk.orbit_solves
    worst_x = float(np.nanmax(xs)) if np.isfinite(xs).any() else math.inf
    psi0 = d.rattle_angle if d is not None else None
    want_v = impact if impact is not None else (
        "impact_velocity" in problem.constraints or "impact_velocity" in problem.objectives)
    # Speeds where no response counts (neither a counted orbit nor a fitting linear
    # response): the orbit readings say nothing there, and the motion is typically chaotic
    # or sticking, the blade then moving as the locked one (docs/theory.md). Filled with the
    # locked blade's response there, so that the optimiser cannot win by such holes.
    from .linear import complex_amplitudes, locked_response
    from .sweeps import LOCKED_DAMPING

    grid = _scan_grid(p, problem.sigma_range, problem.scan_points)
    if problem.reading == "linear":  # no orbit counts: nothing to solve
        out = {"v": np.zeros((grid.size, fs.size, 2))}
        ok = np.zeros((grid.size, fs.size, 2), dtype=bool)
    else:
        out = symmetric_orbit_arrays(p, grid, fs, 1, stability=True)
        solves += grid.size * fs.size
        ok = out["sign_ok"] & out["stable"]
        if problem.reading == "physical":
            ok &= out["physical"]
    _, yc = complex_amplitudes(p, grid, force=1.0)
    fits = np.abs(yc)[:, None] * fs[None, :] <= 1.0
    hole = ~ok.any(axis=-1) & ~fits  # (K, F)
    z = p.damping[0] if p.damping[0] > 0 else LOCKED_DAMPING
    lock = np.abs(locked_response(p.replace(force=1.0), grid, zeta=z))[:, None] * fs[None, :]
    hole_x = float(np.where(hole, lock, 0.0).max()) if hole.any() else 0.0
    worst_x = max(worst_x, hole_x)
    v_max = math.nan
    if want_v:
        v = np.where(ok, np.abs(out["v"]), 0.0)
        v_max = float(v.max()) if v.size else 0.0
        if d is not None and psi0 is not None:
            v_max *= psi0 * d.natural_frequency * d.absorber_path_radius
    travel = (d.absorber_path_radius * psi0 if d is not None and psi0 is not None
              else math.nan)
    return _evaluation(p, d, fs, xs, ss, worst_x, hole_x, hole, psi0, travel=travel,
                       v_max=v_max, solves=solves, peaks=peaks)


def _evaluation(p: Parameters, d: Design | None, fs: np.ndarray, xs: np.ndarray,
                ss: np.ndarray, worst_x: float, hole_x: float, hole: np.ndarray,
                psi0: float | None, *, travel: float, v_max: float, solves: int, peaks: list,
                **extra: Any) -> dict[str, Any]:
    """The record of :func:`evaluate_design` (its keys, in its order, then ``extra``), for
    one absorber and for several alike."""
    mass = math.nan
    if d is not None and (d.absorber_mass is not None or d.modal_mass is not None):
        mass = d.absorber_mass if d.absorber_mass is not None else d.mu * d.modal_mass
    return {
        "x_max": xs, "sigma": ss, "worst_x": worst_x, "hole_x": hole_x,
        "uncovered": float(hole.mean()),
        "worst_response": worst_x * psi0 if psi0 is not None else worst_x,
        "absorber_travel": travel, "absorber_mass": mass, "mass_ratio": p.mass_ratio,
        "impact_velocity": v_max, "orbit_solves": solves, "params": p, "design": d,
        "forces": fs, "peaks": peaks, **extra,
    }


def _multi_structure(problem: OptimizeProblem, x: Sequence[float], p: Parameters):
    """The blade with ``problem.absorbers`` absorbers: the design's total mass split (the
    first absorber's share ``split``, the rest equal) and tunings spread by ``detuning``
    around the design's tuning; placement, rattle space and restitution shared."""
    from ..structures.multi_absorber import Absorber, multi_absorber_blade

    m = problem.absorbers
    vals = {v.name: float(val) for v, val in zip(problem.variables, x, strict=True)}
    split = vals.get("split", 1.0 / m)
    spread = vals.get("detuning", 0.0)
    shares = [split] + [(1.0 - split) / (m - 1)] * (m - 1)
    tunings = [p.tuning + spread * (i / (m - 1) - 0.5) for i in range(m)]
    z1, z2 = p.damping
    return multi_absorber_blade(
        [Absorber(mass_ratio=p.mass_ratio * w, tuning=t, alpha=p.alpha,
                  restitution=p.restitution) for w, t in zip(shares, tunings, strict=True)],
        delta=p.delta, order=p.order, force=p.force, damping=[z1] + [z2] * m,
        impact_law=p.impact_law)


def _evaluate_multi(problem: OptimizeProblem, x, p: Parameters, d: Design | None,
                    fs: np.ndarray) -> dict[str, Any]:
    """:func:`evaluate_design` for several absorbers: the non-impacting response in closed
    form where every absorber fits its rattle space, the locked blade (all absorbers held)
    where one does not."""
    from .peak_tracking import fitting_peak
    from .structural_linear import complex_amplitudes, locked_response
    from .sweeps import LOCKED_DAMPING

    st = _multi_structure(problem, x, p)
    gaps = np.array([stop.gap for stop in st.stops])
    cols = [stop.coordinate for stop in st.stops]
    xs, ss = np.empty(fs.size), np.empty(fs.size)
    for i, f in enumerate(fs):
        def xy(s, f=f):
            z = np.abs(complex_amplitudes(st, s, amplitude=float(f)))
            return z[..., 0], (z[..., cols] / gaps).max(axis=-1)

        xs[i], ss[i], _ = fitting_peak(xy, problem.sigma_range)
    grid = np.linspace(*problem.sigma_range, 2001)
    z = np.abs(complex_amplitudes(st, grid, amplitude=1.0))
    reach = (z[:, cols] / gaps).max(axis=-1)[:, None] * fs[None, :]
    hole = reach > 1.0
    zl = p.damping[0] if p.damping[0] > 0 else LOCKED_DAMPING
    lock = np.abs(locked_response(st, grid, zeta=zl, amplitude=1.0)[:, 0])[:, None] * fs
    hole_x = float(np.where(hole, lock, 0.0).max()) if hole.any() else 0.0
    worst_x = max(float(np.nanmax(xs)) if np.isfinite(xs).any() else 0.0, hole_x)
    psi0 = d.rattle_angle if d is not None else None
    lengths = [st.attrs.get(f"gamma_{i + 1}") for i in range(problem.absorbers)]
    travel = math.nan
    if d is not None and psi0 is not None and all(g is not None for g in lengths):
        travel = max(lengths) * d.blade_length * psi0
    # Linear reading: the counted responses do not impact.
    return _evaluation(
        p, d, fs, xs, ss, worst_x, hole_x, hole, psi0, travel=travel, v_max=0.0, solves=0,
        peaks=[None] * fs.size, structure=st,
        tunings=[a for a in (st.attrs.get(f"tuning_{i + 1}")
                             for i in range(problem.absorbers))],
        mass_ratios=[st.attrs.get(f"mass_ratio_{i + 1}") for i in range(problem.absorbers)])


class _Evaluator:
    """Cached evaluations (the objective and the constraints see the same candidates)."""

    def __init__(self, problem: OptimizeProblem):
        self.problem = problem
        self.cache: dict[tuple, dict | None] = {}
        self.evaluations = 0
        self.orbit_solves = 0

    def __call__(self, x: np.ndarray) -> dict | None:
        key = tuple(np.round(np.asarray(x, dtype=float), 15))
        if key not in self.cache:
            self.evaluations += 1
            try:
                ev = evaluate_design(self.problem, x)
                self.orbit_solves += ev["orbit_solves"]
            except ParameterError:
                ev = None
            self.cache[key] = ev
        return self.cache[key]

    def value(self, x, name: str) -> float:
        ev = self(x)
        if ev is None:
            return _INVALID
        v = ev[name]
        return float(v) if np.isfinite(v) else _INVALID


def _scales(problem: OptimizeProblem) -> np.ndarray:
    return np.array([v.upper - v.lower for v in problem.variables])


def _minimise(problem: OptimizeProblem, ev: _Evaluator, limits: dict[str, float],
              x0: np.ndarray, progress: Callable[[str], None] | None, label: str
              ) -> np.ndarray:
    """One differential-evolution run of the worst response under ``limits``.

    The variables are scaled to [0, 1] so that the optimiser's tolerance means the same for
    a mass in kg and a restitution coefficient.
    """
    from scipy.optimize import NonlinearConstraint, differential_evolution

    lo = np.array([v.lower for v in problem.variables])
    sc = _scales(problem)

    def unscale(u):
        return lo + np.asarray(u) * sc

    cons = []
    names = list(limits)
    if names:
        cons.append(NonlinearConstraint(
            lambda u: np.array([ev.value(unscale(u), n) / limits[n] for n in names]),
            -np.inf, 1.0))
    gen = [0]

    def callback(xk, convergence=None):
        gen[0] += 1
        if progress is not None:
            progress(f"{label}: generation {gen[0]}/{problem.maxiter}, best worst response "
                     f"x = {ev.value(unscale(xk), 'worst_x'):.6g}, "
                     f"{ev.evaluations} designs evaluated")

    u0 = (x0 - lo) / sc
    start = u0 if np.all(np.isfinite(u0)) and np.all((u0 >= 0) & (u0 <= 1)) else None
    res = differential_evolution(
        lambda u: ev.value(unscale(u), "worst_response"), [(0.0, 1.0)] * len(sc),
        seed=problem.seed, maxiter=problem.maxiter, popsize=problem.popsize,
        tol=problem.tolerance, atol=0.0, polish=not cons, constraints=cons or (),
        x0=start, callback=callback, updating="immediate", init="latinhypercube")
    return unscale(res.x)


def _verify(problem: OptimizeProblem, ev: dict, progress: Callable[[str], None] | None
            ) -> dict[str, Any]:
    """Simulated peak of a design (the ground truth) against its predicted worst response.

    Two simulations: the up and down sweeps of :func:`~tunedimpact.analysis.sweeps.peak_response`
    (they follow the response they start on, usually the linear one), and, where the
    predicted worst response is an impacting orbit, a run started on that orbit at its speed
    (400 transient and 200 recorded periods): the envelope counts every coexisting response,
    so the motion a disturbance can put the blade on must be reached too. The simulated
    worst is the larger of the two.
    """
    from ..engine.simulate import DEFAULT_STICK_VELOCITY
    from .orbits import symmetric_orbit_arrays
    from .sweeps import LOCKED_DAMPING, READING_STATUS, _settle, peak_grid, peak_response

    p, forces, predicted = ev["params"], ev["forces"], ev["worst_x"]
    target = ev.get("structure") or p  # several absorbers: the structure, simulated as is
    lo, hi = problem.sigma_range
    points = problem.verify_points
    if points is None:
        # Uniform steps that resolve a damped peak anywhere in the range (the grid test of
        # the recommended reading: step ≤ 2ζ₁σ√(2·0.05) ≈ 0.63ζ₁σ), at least 41.
        z = p.damping[0]
        need = math.ceil((hi - lo) / (0.6 * z * lo)) + 1 if z > 0 else 41
        points = int(min(max(41, need), 2001))
    grid = peak_grid(target, lo, hi, points)
    z1 = p.damping[0]
    transient = max(800, math.ceil(4.0 / (2.0 * math.pi * z1)) if z1 > 0 else 0)
    if progress is not None:
        progress(f"verifying by simulation: {forces.size} force(s) × {grid.size} speeds, "
                 "up and down")
    ds = peak_response(target, forces, grid, "simulation",
                       transient_periods=min(transient, 20_000),
                       record_periods=200, impacts_per_period=400,
                       locked_damping=z1 if z1 > 0 else LOCKED_DAMPING)
    sim = ds["x_max_simulated"].values
    status = [READING_STATUS[int(s)] for s in ds["reading_status"].values]
    converged = all(s == "converged" for s in status)
    worst_sweeps = float(np.max(sim))
    on_orbit = None
    j = int(np.nanargmax(ev["x_max"])) if np.isfinite(ev["x_max"]).any() else -1
    pk = ev["peaks"][j] if j >= 0 else None
    if pk is not None and pk.kind.startswith("orbit") and pk.x_max >= ev["hole_x"]:
        f, sg = float(forces[j]), float(pk.sigma)
        o = symmetric_orbit_arrays(p, [sg], [f], 1, stability=True)
        s0 = o["state0"][0, 0, pk.branch]
        t0 = float(o["phase"][0, 0, pk.branch]) / (p.order * sg)
        _, run, (peak, first, second) = _settle(
            p.replace(force=f), sg, s0, t0, 400, 200, by_impacts=False, samples=64,
            stick_velocity=DEFAULT_STICK_VELOCITY, split=True, impacts_per_period=400)
        on_orbit = {"sigma": sg, "f": f, "x_simulated": peak,
                    "converged": bool(peak > 0 and abs(second - first) <= 0.02 * peak
                                      and run.status == 0)}
        converged = converged and on_orbit["converged"]
    worst_sim = max(worst_sweeps, on_orbit["x_simulated"] if on_orbit else 0.0)
    rel = abs(worst_sim - predicted) / worst_sim if worst_sim > 0 else math.inf
    return {"x_simulated": sim, "status": status, "worst_x_sweeps": worst_sweeps,
            "started_on_orbit": on_orbit, "worst_x_simulated": worst_sim,
            "relative_difference": rel, "tolerance": problem.verify_tolerance,
            "converged": converged,
            "confirmed": bool(converged and rel <= problem.verify_tolerance),
            "reasons": [str(r) for r in ds["recommended_reason"].values],
            "grid_points": int(grid.size), "transient_periods": int(ds.attrs["transient_periods"])}


def _locked(problem: OptimizeProblem, ev: dict) -> float:
    """Worst peak |x| of the blade with the absorber(s) locked (ζ₁, or 0.1 % undamped)."""
    from .sweeps import LOCKED_DAMPING, _locked_peak, _structure_locked_peak

    p, forces = ev["params"], ev["forces"]
    z = p.damping[0] if p.damping[0] > 0 else LOCKED_DAMPING
    sig = np.linspace(*problem.sigma_range, 2001)
    if ev.get("structure") is not None:
        return float(_structure_locked_peak(ev["structure"], 0, sig, z)[0] * forces.max())
    return float(_locked_peak(p, sig, z)[0] * forces.max())


def _summary(problem: OptimizeProblem, x: np.ndarray, ev: dict) -> dict[str, Any]:
    d = ev["design"]
    psi0 = d.rattle_angle if d is not None else None
    out = {
        "variables": {v.name: {"value": v.show(val), "unit": v.unit or "1", "si": float(val)}
                      for v, val in zip(problem.variables, x, strict=True)},
        "parameters": ev["params"].to_attrs(),
        "worst_x": ev["worst_x"],
        "x_max": ev["x_max"], "sigma_peak": ev["sigma"],
        "uncovered_share": ev["uncovered"], "uncovered_locked_x": ev["hole_x"],
        "worst_response_deg": (math.degrees(ev["worst_response"]) if psi0 is not None
                               else None),
        "worst_tip_mm": (ev["worst_response"] * d.blade_length * 1e3 if psi0 is not None
                         else None),
        "absorber_travel_mm": (ev["absorber_travel"] * 1e3
                               if np.isfinite(ev["absorber_travel"]) else None),
        "absorber_mass_g": ev["absorber_mass"] * 1e3 if np.isfinite(ev["absorber_mass"])
        else None,
        "mass_ratio": ev["mass_ratio"],
        "impact_velocity": ev["impact_velocity"] if np.isfinite(ev["impact_velocity"])
        else None,
        "impact_velocity_unit": "m/s" if psi0 is not None else "psi0*omega0",
    }
    if d is not None:
        out["tuning"] = d.tuning
        out["alpha"] = d.alpha_value
    if ev.get("structure") is not None:
        out["absorbers"] = [{"mass_ratio": m, "tuning": t}
                            for m, t in zip(ev["mass_ratios"], ev["tunings"], strict=True)]
    return out


def optimize_design(problem: OptimizeProblem, *,
                    progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Minimise the worst blade response of an :class:`OptimizeProblem` (module notes).

    Parameters
    ----------
    problem : OptimizeProblem
        From :func:`load_optimize`.
    progress : callable, optional
        ``progress(message)`` after each generation and before each verification.

    Returns
    -------
    dict
        ``start``, ``optimum`` (variables in their display units and SI, worst response as
        x, blade angle in degrees and tip displacement in mm where the design has ψ₀,
        absorber travel, mass, impact velocity), ``locked_x`` (worst peak of the blade with
        the absorber locked), ``improvement_over_start`` and ``improvement_over_locked``
        (ratios of worst responses, > 1 is better), ``verification`` (simulated peaks,
        their status and whether the prediction is confirmed; None if ``verify`` is off),
        ``pareto`` (a list of front points when two objectives are given, each with its
        verification), ``evaluations`` and ``orbit_solves``.

    Raises
    ------
    ParameterError
        When the starting design is not valid for the problem.
    """
    ev = _Evaluator(problem)
    try:
        return _optimize(problem, ev, progress)
    except KeyboardInterrupt as exc:
        # Say how far it got: the best feasible design evaluated so far.
        done = [e for e in ev.cache.values() if e is not None
                and _feasible(e, problem.constraints)]
        exc.partial = {"evaluations": ev.evaluations, "orbit_solves": ev.orbit_solves,
                       "best_worst_x": min((e["worst_x"] for e in done), default=math.nan)}
        raise


def _optimize(problem: OptimizeProblem, ev: _Evaluator,
              progress: Callable[[str], None] | None) -> dict[str, Any]:
    x0 = _start_vector(problem)
    start = ev(x0)
    if start is None:
        raise ParameterError("design", str(problem.base.path), "a valid starting design")
    limits = dict(problem.constraints)
    x_opt = _minimise(problem, ev, limits, x0, progress, "optimising")
    best = ev(x_opt)
    if start is not None and _feasible(start, limits) and (
            best is None or start["worst_response"] < best["worst_response"]):
        x_opt, best = x0, start  # never report a design worse than the start
    if best is None:
        raise ParameterError("optimize.variables", "<bounds>",
                             "bounds that contain at least one valid design")
    fs = best["forces"]
    out: dict[str, Any] = {
        "start": _summary(problem, x0, start),
        "optimum": _summary(problem, x_opt, best),
        "feasible": _feasible(best, limits),
        "constraints": {k: v for k, v in problem.constraints.items()},
        "objectives": list(problem.objectives),
        "reading": problem.reading,
        "sigma_range": list(problem.sigma_range),
        "forces_f": fs,
        "seed": problem.seed,
    }
    locked = _locked(problem, best)
    out["locked_x"] = locked
    out["locked_x_start"] = _locked(problem, start)
    out["improvement_over_start"] = start["worst_x"] * _psi(start) / (
        best["worst_x"] * _psi(best)) if best["worst_x"] > 0 else math.inf
    out["improvement_over_locked"] = locked / best["worst_x"] if best["worst_x"] > 0 else math.inf
    pareto = []
    if len(problem.objectives) == 2:
        second = problem.objectives[1]
        x_min2 = _minimise_second(problem, ev, limits, second, x_opt, progress)
        lo2 = ev.value(x_min2, second)
        hi2 = ev.value(x_opt, second)
        levels = np.linspace(lo2, hi2, problem.pareto_points) if hi2 > lo2 else [hi2]
        for i, lv in enumerate(levels):
            lim = dict(limits)
            lim[second] = min(lim.get(second, math.inf), float(lv) * (1 + 1e-9))
            xi = x_opt if i == len(levels) - 1 else _minimise(
                problem, ev, lim, x_min2, progress, f"Pareto point {i + 1}/{len(levels)}")
            e = ev(xi)
            if e is not None and _feasible(e, lim):
                pareto.append((xi, e))
        pareto = _non_dominated(pareto, second)
    if problem.verify:
        out["verification"] = _verify(problem, best, progress)
    else:
        out["verification"] = None
    out["pareto"] = []
    for xi, e in pareto:
        row = _summary(problem, xi, e)
        row["second_objective"] = problem.objectives[1]
        row["second_value"] = e[problem.objectives[1]]
        if problem.verify:
            row["verification"] = _verify(problem, e, progress)
        out["pareto"].append(row)
    out["evaluations"] = ev.evaluations
    out["orbit_solves"] = ev.orbit_solves
    return out


def _psi(ev: dict) -> float:
    d = ev["design"]
    return d.rattle_angle if d is not None and d.rattle_angle is not None else 1.0


def _feasible(ev: dict, limits: dict[str, float]) -> bool:
    return all(np.isfinite(ev[k]) and ev[k] <= lim * (1 + 1e-9) for k, lim in limits.items())


def _minimise_second(problem, ev, limits, second, x0, progress) -> np.ndarray:
    """The design with the smallest second objective under the constraints (the front's
    other end)."""
    from scipy.optimize import NonlinearConstraint, differential_evolution

    lo = np.array([v.lower for v in problem.variables])
    sc = _scales(problem)
    names = list(limits)
    cons = [NonlinearConstraint(
        lambda u: np.array([ev.value(lo + u * sc, n) / limits[n] for n in names]),
        -np.inf, 1.0)] if names else []
    if progress is not None:
        progress(f"Pareto front: smallest {second}")
    res = differential_evolution(lambda u: ev.value(lo + u * sc, second),
                                 [(0.0, 1.0)] * len(sc), seed=problem.seed,
                                 maxiter=problem.maxiter, popsize=problem.popsize,
                                 tol=problem.tolerance, polish=not cons,
                                 constraints=cons or ())
    return lo + res.x * sc


def _non_dominated(points: list, second: str) -> list:
    """The points no other point beats in both objectives, by increasing second objective."""
    keep = []
    for i, (_, a) in enumerate(points):
        dominated = any(
            (b["worst_response"] <= a["worst_response"] and b[second] <= a[second]) and
            (b["worst_response"] < a["worst_response"] or b[second] < a[second])
            for j, (_, b) in enumerate(points) if j != i)
        if not dominated:
            keep.append(points[i])
    keep.sort(key=lambda t: t[1][second])
    return keep
