"""The registry of structure builders: a structure by name and named parameters.

A study spec (``[structure] builder = "impact_oscillator"``), a design file
(``structure = "paper_blade"``) or a script names a builder and gives its parameters as
plain numbers and strings; :func:`build_structure` checks them against the builder's
declared parameters (name, range, default) and builds the
:class:`~tunedimpact.structures.Structure`. A bad name or value is one
:class:`~tunedimpact.structures.parameters.ParameterError` naming the field, the value and
what is allowed.

A new structure (several absorbers, a flexible blade, a bladed disk) is one builder function
in its own module and one :func:`register_builder` call at the end of this file (see
"Registered builders" below); the studies, design files and the CLI then find it by name.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any

from ._structure import Stops, Structure
from .flexible_blade import (
    FORCE_DISTRIBUTIONS,
    PLANES,
    BeamAbsorber,
    flexible_blade,
    tapered,
)
from .impact_oscillator import impact_oscillator
from .multi_absorber import multi_absorber_blade
from .paper_blade import paper_blade
from .parameters import _BIG, _SMALL, IMPACT_LAWS, ParameterError, Parameters, check_range

__all__ = [
    "BUILDERS",
    "DEFAULT_BUILDER",
    "BuilderParameter",
    "StructureBuilder",
    "build_structure",
    "check_builder",
    "get_builder",
    "register_builder",
]

#: The builder of a spec or design file that names none: the paper's blade.
DEFAULT_BUILDER = "paper_blade"


@dataclasses.dataclass(frozen=True)
class BuilderParameter:
    """One named parameter of a structure builder.

    Parameters
    ----------
    name : str
        The key in a spec's ``[structure]`` table (and a grid axis if ``gridded``).
    default : float, bool, str or None
        Used when the parameter is not given; None: no default (``required``) or, for an
        optional alternative such as the paper's ``gamma``, absent.
    lo, hi : float or None
        Range of a number (None: unbounded on that side).
    lo_open, hi_open : bool
        Whether the bound itself is excluded.
    kind : {"number", "bool", "choice", "tables"}
        A real number, true/false, one of ``choices``, or a non-empty list of tables (TOML
        ``[[structure.NAME]]``, e.g. one per absorber; their keys are checked by the
        builder).
    choices : tuple of str
        The allowed values of a ``"choice"``.
    description : str
        What it is (the long_name of a grid axis over it).
    unit : str
        Its unit (``"1"``: dimensionless).
    required : bool
        Must be given (``default`` is then ignored).
    fractions : bool
        A number may also be a fraction string such as ``"3/2"`` (an engine order).
    """

    name: str
    default: Any = None
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    kind: str = "number"
    choices: tuple[str, ...] = ()
    description: str = ""
    unit: str = "1"
    required: bool = False
    fractions: bool = False

    @property
    def gridded(self) -> bool:
        """Whether a study may grid it (numbers only)."""
        return self.kind == "number"

    @property
    def allowed(self) -> str:
        """What the parameter accepts, as the end of an error message."""
        if self.kind == "bool":
            return "true or false"
        if self.kind == "tables":
            return f"a non-empty list of tables ([[structure.{self.name}]])"
        if self.kind == "choice":
            return f"one of {', '.join(self.choices)}"
        left = "(" if (self.lo is None or self.lo_open) else "["
        right = ")" if (self.hi is None or self.hi_open) else "]"
        lo = "-inf" if self.lo is None else f"{self.lo:g}"
        hi = "inf" if self.hi is None else f"{self.hi:g}"
        return f"in {left}{lo}, {hi}{right}"

    def check(self, value: Any, field: str | None = None) -> Any:
        """The value, validated (numbers as float).

        Parameters
        ----------
        value : float, bool or str
        field : str, optional
            Name in the error message (default ``name``; e.g. ``"structure.stop"``).

        Returns
        -------
        float, bool or str

        Raises
        ------
        ParameterError
            Naming the field, the value and :attr:`allowed`.
        """
        field = field or self.name
        if self.kind == "bool":
            if not isinstance(value, bool):
                raise ParameterError(field, value, self.allowed, problem="has the wrong type")
            return value
        if self.kind == "tables":
            if (not isinstance(value, list | tuple) or not value
                    or not all(isinstance(v, Mapping) for v in value)):
                raise ParameterError(field, value, self.allowed, problem="has the wrong type")
            return [dict(v) for v in value]
        if self.kind == "choice":
            if value not in self.choices:
                raise ParameterError(field, value, self.allowed, problem="is not valid")
            return value
        return check_range(field, value, self.lo, self.hi, lo_open=self.lo_open,
                           hi_open=self.hi_open, fractions=self.fractions)


@dataclasses.dataclass(frozen=True)
class StructureBuilder:
    """A registered structure builder.

    Parameters
    ----------
    name : str
        Its name in specs and design files.
    build : callable
        ``build(values: dict) -> Structure`` with every declared parameter present (given or
        its default; an absent optional one is left out).
    parameters : tuple of BuilderParameter
        The parameters it takes.
    description : str
        One line: what it models.
    from_design : bool
        Whether a physical ``[design]`` table (:class:`tunedimpact.structures.units.Design`)
        describes it (the paper's blade only, so far).
    """

    name: str
    build: Callable[[dict[str, Any]], Structure]
    parameters: tuple[BuilderParameter, ...]
    description: str = ""
    from_design: bool = False

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """Names of its parameters, in declaration order."""
        return tuple(p.name for p in self.parameters)

    def parameter(self, name: str, where: str = "structure") -> BuilderParameter:
        """The declared parameter ``name``.

        Parameters
        ----------
        name : str
        where : str
            Prefix of the field in the error message.

        Returns
        -------
        BuilderParameter

        Raises
        ------
        ParameterError
            If the builder has no such parameter (the message lists those it has).
        """
        for p in self.parameters:
            if p.name == name:
                return p
        raise ParameterError(f"{where}.{name}", name,
                             f"a parameter of builder {self.name!r}: one of "
                             f"{', '.join(self.parameter_names)}", problem="is not known")

    def values(self, given: Mapping[str, Any], where: str = "structure") -> dict[str, Any]:
        """All parameter values: ``given`` checked, defaults filled in.

        Parameters
        ----------
        given : mapping
            Parameter name → value (unknown names are refused).
        where : str
            Prefix of the fields in error messages (``"structure"`` → ``structure.stop``).

        Returns
        -------
        dict
        """
        out: dict[str, Any] = {}
        for k, v in given.items():
            if k not in self.parameter_names:
                raise ParameterError(f"{where}.{k}", v,
                                     f"a parameter of builder {self.name!r}: one of "
                                     f"{', '.join(self.parameter_names)}", problem="is not known")
            out[k] = self.parameter(k, where).check(v, f"{where}.{k}")
        for p in self.parameters:
            if p.name in out:
                continue
            if p.required:
                raise ParameterError(f"{where}.{p.name}", None,
                                     f"given for builder {self.name!r} ({p.allowed})",
                                     problem="is missing")
            if p.default is not None:
                out[p.name] = p.default
        return out

    def __call__(self, **given: Any) -> Structure:
        """Build from keyword parameters (checked; defaults filled in).

        Parameters
        ----------
        **given
            Parameter name → value.

        Returns
        -------
        Structure
        """
        return self.build(self.values(given))


#: name → :class:`StructureBuilder`; filled by :func:`register_builder` below.
BUILDERS: dict[str, StructureBuilder] = {}


def register_builder(builder: StructureBuilder) -> StructureBuilder:
    """Add a builder to :data:`BUILDERS` (by its name).

    Parameters
    ----------
    builder : StructureBuilder

    Returns
    -------
    StructureBuilder
        The same object.
    """
    if not isinstance(builder, StructureBuilder):
        raise ParameterError("builder", type(builder).__name__, "a StructureBuilder",
                             problem="has the wrong type")
    BUILDERS[builder.name] = builder
    return builder


def check_builder(name: Any, field: str = "structure.builder") -> str:
    """The builder name, or one error naming ``field``, the value and the registered names.

    Parameters
    ----------
    name : str
    field : str
        Name of the key in the message (``structure.builder``, ``structure`` …).

    Returns
    -------
    str
    """
    if not isinstance(name, str) or name not in BUILDERS:
        raise ParameterError(field, name, f"one of {', '.join(sorted(BUILDERS))}",
                             problem="is not a known structure builder")
    return name


def get_builder(name: str, field: str = "structure.builder") -> StructureBuilder:
    """The registered builder ``name`` (see :func:`check_builder`).

    Parameters
    ----------
    name : str
    field : str
        Name of the key in an error message.

    Returns
    -------
    StructureBuilder
    """
    return BUILDERS[check_builder(name, field)]


def build_structure(name: str, parameters: Mapping[str, Any] | None = None, *,
                    where: str = "structure") -> Structure:
    """Build the structure ``name`` from its named parameters.

    Parameters
    ----------
    name : str
        A key of :data:`BUILDERS` (``"paper_blade"``, ``"impact_oscillator"`` …).
    parameters : mapping, optional
        Parameter name → value; missing ones take their defaults.
    where : str
        Prefix of the fields in error messages.

    Returns
    -------
    Structure

    Raises
    ------
    ParameterError
        Naming the field, value and allowed range (unknown builder, unknown parameter,
        value out of range).

    Examples
    --------
    >>> build_structure("impact_oscillator", {"stop": 0.5, "two_sided": True}).stops[0].lower
    -0.5
    >>> build_structure("paper_blade", {"restitution": 0.5}).names
    ('x', 'y')
    """
    b = get_builder(name, f"{where}.builder")
    values = b.values(dict(parameters or {}), where)
    try:
        return b.build(values)
    except ParameterError as exc:
        key = exc.field.split("[", 1)[0].split(".", 1)[0]
        if key in b.parameter_names:  # a check inside the builder: name the key
            head = f"{exc.field} = {exc.value!r} "
            msg = str(exc)
            problem = (msg[len(head):].rsplit(": must be ", 1)[0] if msg.startswith(head)
                       else "is not valid")
            raise ParameterError(f"{where}.{exc.field}", exc.value, exc.allowed,
                                 problem=problem) from None
        raise


# ---------------------------------------------------------------------------------------
# Registered builders
# ---------------------------------------------------------------------------------------
def paper_parameters_from(values: Mapping[str, Any]) -> Parameters:
    """The :class:`Parameters` of the paper-blade builder's flat values.

    ``zeta1``/``zeta2`` are the modal damping ratios and ``gamma`` may replace ``tuning``,
    as in a study spec's ``[parameters]`` table.

    Parameters
    ----------
    values : mapping
        Any of the fields of :data:`~tunedimpact.structures.parameters.PARAMETER_FIELDS`.

    Returns
    -------
    Parameters
    """
    kw = dict(values)
    kw["damping"] = (kw.pop("zeta1", 0.0), kw.pop("zeta2", 0.0))
    if "gamma" in kw:
        if "tuning" in kw:
            raise ParameterError("gamma", kw["gamma"], "absent when tuning is given (one of them)")
        return Parameters.from_gamma(kw.pop("gamma"), **kw)
    return Parameters(**kw)


def _paper(values: dict[str, Any]) -> Structure:
    return paper_blade(paper_parameters_from(values))


_D = Parameters()
register_builder(StructureBuilder(
    "paper_blade", _paper,
    (
        BuilderParameter("mass_ratio", _D.mass_ratio, _SMALL, _BIG,
                         description="mass ratio μ = m/M"),
        BuilderParameter("alpha", _D.alpha, 0.0, 1.0, lo_open=True, hi_open=True,
                         description="absorber position α"),
        BuilderParameter("delta", _D.delta, 0.0, _BIG, description="hub ratio δ = R/L"),
        BuilderParameter("tuning", None, _SMALL, _BIG,
                         description=f"absorber tuning order ñ (default {_D.tuning:g}, "
                                     "or from gamma)"),
        BuilderParameter("gamma", None, 0.0, None, lo_open=True,
                         description="absorber path ratio γ = d/L (instead of tuning)"),
        BuilderParameter("order", _D.order, _SMALL, _BIG, fractions=True,
                         description="engine order n"),
        BuilderParameter("restitution", _D.restitution, 0.0, 1.0,
                         description="coefficient of restitution e"),
        BuilderParameter("force", _D.force, 0.0, _BIG,
                         description="force amplitude f = F₀L/(K_t ψ₀)"),
        BuilderParameter("zeta1", 0.0, 0.0, 1.0, hi_open=True,
                         description="modal damping ratio ζ₁"),
        BuilderParameter("zeta2", 0.0, 0.0, 1.0, hi_open=True,
                         description="modal damping ratio ζ₂"),
        BuilderParameter("impact_law", _D.impact_law, kind="choice", choices=IMPACT_LAWS,
                         description="impact law"),
    ),
    "the paper's blade with its pendulum absorber (coordinates x, y in ψ₀; stops y = ±1)",
    from_design=True,
))


def _oscillator(values: dict[str, Any]) -> Structure:
    s = impact_oscillator(values["restitution"], values["stop"], values["zeta"])
    if not values["two_sided"]:
        return s
    if not values["stop"] > 0.0:
        raise ParameterError("stop", values["stop"], "> 0 for two-sided stops ±stop")
    st = s.stops[0]
    return s.replace(
        stops=Stops(st.coordinate, -st.upper, st.upper, restitution=st.restitution,
                    direction=st.direction, law=st.law),
        title="impact oscillator, two-sided stops",
        attrs={**s.attrs, "two_sided": 1})


register_builder(StructureBuilder(
    "impact_oscillator", _oscillator,
    (
        BuilderParameter("restitution", 0.8, 0.0, 1.0, description="coefficient of restitution r"),
        BuilderParameter("stop", 1.0, -1e6, 1e6, description="stop position s"),
        BuilderParameter("zeta", 0.0, 0.0, 1.0, hi_open=True, description="damping ratio ζ"),
        BuilderParameter("two_sided", False, kind="bool",
                         description="stops at ±s (symmetric) instead of x ≤ s"),
    ),
    "the one-degree-of-freedom impact oscillator x'' + 2ζx' + x = a cos ωτ (σ plays ω)",
))

def _multi(values: dict[str, Any]) -> Structure:
    return multi_absorber_blade(values["absorbers"], delta=values["delta"],
                                order=values["order"], force=values["force"],
                                damping=values["damping"], impact_law=values["impact_law"])


register_builder(StructureBuilder(
    "multi_absorber_blade", _multi,
    (
        BuilderParameter("absorbers", None, kind="tables", required=True,
                         description="one table per absorber: mass_ratio, tuning, alpha, gap, "
                                     "restitution"),
        BuilderParameter("delta", 0.67, 0.0, _BIG, description="hub ratio δ = R/L"),
        BuilderParameter("order", 3.0, _SMALL, _BIG, fractions=True,
                         description="engine order n"),
        BuilderParameter("force", 0.005, 0.0, _BIG,
                         description="force amplitude f = F₀L/(K_t ψ₀)"),
        BuilderParameter("damping", 0.0, 0.0, 1.0, hi_open=True,
                         description="modal damping ratio of every mode"),
        BuilderParameter("impact_law", "pivot", kind="choice", choices=IMPACT_LAWS,
                         description="impact law"),
    ),
    "the paper's blade with several pendulum absorbers (coordinates x, y1 … ym; stops "
    "yᵢ = ±gapᵢ)",
))



def _whole(values: dict[str, Any], key: str) -> int:
    v = values[key]
    if not float(v).is_integer():
        raise ParameterError(key, v, "a whole number", problem="is not valid")
    return int(v)


def _flexible(values: dict[str, Any]) -> Structure:
    m_prof, e_prof = (None, None) if values["taper"] == 1.0 else tapered(values["taper"])
    absorber = BeamAbsorber(mass_ratio=values["mass_ratio"], station=values["station"],
                            tuning=values["tuning"], gap=values["gap"],
                            restitution=values["restitution"])
    return flexible_blade(_whole(values, "n_modes"), n_elements=_whole(values, "n_elements"),
                          delta=values["delta"], plane=values["plane"], absorber=absorber,
                          order=values["order"], force=values["force"],
                          force_distribution=values["force_distribution"],
                          damping=values["damping"], mass_profile=m_prof,
                          stiffness_profile=e_prof)


register_builder(StructureBuilder(
    "flexible_blade", _flexible,
    (
        BuilderParameter("n_modes", 4, 1, 40, description="blade modes kept m"),
        BuilderParameter("n_elements", 24, 2, 2000, description="Hermite beam elements"),
        BuilderParameter("delta", 0.67, 0.0, _BIG, description="hub ratio δ = R/L"),
        BuilderParameter("plane", "in_plane", kind="choice", choices=PLANES,
                         description="bending plane"),
        BuilderParameter("mass_ratio", 0.024, _SMALL, _BIG,
                         description="mass ratio μ = m_a/m₁ (first-mode modal mass)"),
        BuilderParameter("station", 0.84, 0.0, 1.0, lo_open=True,
                         description="absorber pivot station α = r_a/L"),
        BuilderParameter("tuning", 3.007, _SMALL, _BIG, description="absorber tuning order ñ"),
        BuilderParameter("gap", 1.0, _SMALL, _BIG, description="rattle space (stops y = ±gap)"),
        BuilderParameter("restitution", 0.8, 0.0, 1.0,
                         description="coefficient of restitution e"),
        BuilderParameter("order", 3.0, _SMALL, _BIG, fractions=True,
                         description="engine order n"),
        BuilderParameter("force", 0.005, 0.0, _BIG,
                         description="force amplitude f = F₀L/(k_ref ψ₀)"),
        BuilderParameter("force_distribution", "tip", kind="choice",
                         choices=FORCE_DISTRIBUTIONS, description="where the force acts"),
        BuilderParameter("damping", 0.0, 0.0, 1.0, hi_open=True,
                         description="modal damping ratio of every mode"),
        BuilderParameter("taper", 1.0, 0.0, 10.0, lo_open=True,
                         description="thickness ratio tip/root (1: uniform)"),
    ),
    "a rotating cantilever beam (Hermite elements, m modes) with a pendulum absorber "
    "(coordinates x1 … xm, y in ψ₀; stops y = ±gap)",
    # a physical [design] table: FlexibleBladeDesign (structures.units._load_flexible)
    from_design=True,
))

# Each further builder is registered here: one
# register_builder(StructureBuilder(name, build, parameters, description)) call, with build
# taking the dict of its parameter values.

_MISTUNED = ("stiffness", "tuning", "mass_ratio", "restitution", "gap")


def _disk(values: dict[str, Any]) -> Structure:
    from .bladed_disk import Mistuning, bladed_disk

    kw = dict(values)
    n = kw.pop("n_blades")
    if not float(n).is_integer():
        raise ParameterError("n_blades", n, "an integer in [1, 512]")
    n = int(n)
    coupling, wave = kw.pop("coupling"), kw.pop("wave")
    dist = kw.pop("mistuning_distribution")
    seed = kw.pop("mistuning_seed")
    sample = kw.pop("sample")
    if not float(sample).is_integer():
        raise ParameterError("sample", sample, "an integer ≥ 0")
    levels = {f: kw.pop(f"mistuning_{f}") for f in _MISTUNED}
    if dist == "none":
        given = [f for f, v in levels.items() if v]
        if given:
            raise ParameterError(f"mistuning_{given[0]}", levels[given[0]],
                                 "0 unless mistuning_distribution is normal, uniform or "
                                 "alternating")
        mis = None
    elif dist == "alternating":
        mis = Mistuning.alternating(n, **{f: v for f, v in levels.items() if v})
    else:
        if not float(seed).is_integer():
            raise ParameterError("mistuning_seed", seed, "an integer ≥ 0")
        # sample i of a Monte Carlo study (a grid axis) is the pattern of seed + i
        mis = Mistuning.random(n, **levels, distribution=dist, seed=int(seed) + int(sample))
    return bladed_disk(paper_parameters_from(kw), n, coupling, mis, wave=wave)


register_builder(StructureBuilder(
    "bladed_disk", _disk,
    BUILDERS["paper_blade"].parameters + (
        BuilderParameter("n_blades", 12.0, 1.0, 512.0, description="number of blades N"),
        BuilderParameter("coupling", 0.05, 0.0, _BIG,
                         description="blade-to-blade coupling κ (over the blade spring)"),
        BuilderParameter("wave", "backward", kind="choice", choices=("backward", "forward"),
                         description="engine-order wave f cos(nστ ∓ 2πnj/N)"),
        BuilderParameter("mistuning_distribution", "none", kind="choice",
                         choices=("none", "normal", "uniform", "alternating"),
                         description="how the per-blade deviations are made"),
        BuilderParameter("mistuning_seed", 0.0, 0.0, 2.0**63 - 1,
                         description="seed of the random deviations"),
        BuilderParameter("sample", 0.0, 0.0, 2.0**62,
                         description="mistuning sample i (the pattern of seed "
                                     "mistuning_seed + i)"),
        *(BuilderParameter(f"mistuning_{f}", 0.0, 0.0, 1.0,
                           description=f"mistuning level of {f.replace('_', ' ')} (standard "
                                       "deviation, half-width or alternating amplitude)")
          for f in _MISTUNED),
    ),
    "N blade–absorber sectors of the paper's blade coupled blade to blade (coordinates x_j, "
    "y_j; stops y_j = ±1), engine-order travelling-wave forcing, optional mistuning",
))

del _D
