"""Physical designs ↔ dimensionless :class:`~tunedimpact.structures.parameters.Parameters` (paper Sections 2, 5.1).

A :class:`Design` holds the hardware numbers of a blade and its absorber, each given either as
a float in SI units or as a string with a unit (``"6 in"``, ``"282 rad/s"``, ``"900 rpm"``);
strings are converted to SI once, in the constructor, by `pint` (one application registry,
:func:`unit_registry`; any unit of the right dimension, with prefixes and unit algebra, is
accepted, and anything else is refused in one line naming the field). The dimensionless
groups are those of Section 2:

    γ = d/L,  δ = R/L,  α = (pivot distance)/L,  μ = m/M,  ω₀ = √(K_t/M)/L,
    σ = Ω/ω₀,  f = F L/(K_t ψ₀),  ñ = √((α+δ)/γ)  (Eq. 8).

:func:`load_design` reads a TOML file with either a physical ``[design]`` table or a
dimensionless ``[parameters]`` table, plus an optional ``[operating]`` table (see
``examples/nasa_rig_order3.toml``).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .parameters import IMPACT_LAWS, ParameterError, Parameters, check_range

__all__ = [
    "DIMENSIONS",
    "UNITS",
    "Design",
    "DesignError",
    "DesignFile",
    "convert_from_si",
    "dimensionless_force",
    "load_design",
    "parse_quantity",
    "physical_angle",
    "physical_force",
    "sigma_from_speed",
    "speed_from_sigma",
    "tip_displacement",
    "unit_registry",
]


class DesignError(ParameterError):
    """A design or design-file problem that is not a simple range violation (a missing,
    unknown, conflicting or mistyped key). Subclass of ParameterError so the CLI reports it
    as one line; the message is ``"<field>: <what is wrong>"``."""

    def __init__(self, field: str, message: str, value: Any = None):
        self.field = field
        self.value = value
        self.allowed = message
        ValueError.__init__(self, f"{field}: {message}")


#: Design quantity dimensions: name → (SI unit the value is stored in, a few units named in
#: error messages). Any unit of the right dimension that pint knows is accepted, with SI
#: prefixes and unit algebra ("kN", "N*m/rad", "lbf in / rad", "mm").
DIMENSIONS: dict[str, tuple[str, tuple[str, ...]]] = {
    "length": ("m", ("m", "mm", "cm", "in", "ft")),
    "mass": ("kg", ("kg", "g", "lb")),
    "angle": ("rad", ("rad", "deg")),
    "angular_speed": ("rad/s", ("rad/s", "rpm", "Hz")),
    "force": ("N", ("N", "lbf")),
    "moment": ("N*m", ("N*m", "lbf*in")),
    "torsional_stiffness": ("N*m/rad", ("N*m/rad", "lbf*in/rad")),
}
#: Units named in messages for each dimension (examples; pint accepts many more).
UNITS: dict[str, tuple[str, ...]] = {dim: names for dim, (_si, names) in DIMENSIONS.items()}
# Power of the radian in each dimension's SI unit. pint treats the radian as dimensionless,
# so this is what tells an angle from a plain ratio ("5 %" is no angle), and a rate in
# revolutions (rpm, 1 rev/s = 2π rad/s) from a plain frequency (Hz, read as cycles per second).
_RADIAN_POWER = {"angle": 1, "angular_speed": 1, "torsional_stiffness": -1}

_QUANTITY = re.compile(r"^\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*(\S.*?)?\s*$")


@functools.cache
def unit_registry():
    """The application's one :class:`pint.UnitRegistry`, created on first use.

    Every conversion in tunedimpact goes through it (pint's import and registry build take
    about half a second, so it is not made at import time).

    Returns
    -------
    pint.UnitRegistry
    """
    import pint

    return pint.UnitRegistry()


def _what(dimension: str) -> str:
    name = dimension.replace("_", " ")
    return ("an " if name[0] in "aeiou" else "a ") + name


def _si_factor(dimension: str, unit: str, field: str, text: Any) -> float:
    """Factor from ``unit`` to the SI unit of ``dimension`` (``DesignError`` if it is none)."""
    cached = _FACTORS.get((dimension, unit))
    if cached is not None:
        return cached
    import pint

    ureg = unit_registry()
    si, names = DIMENSIONS[dimension]
    examples = ", ".join(names)
    try:
        parsed = ureg.parse_units(unit.replace("·", "*"))
    except (pint.errors.UndefinedUnitError, pint.errors.DefinitionSyntaxError, AttributeError,
            TypeError, ValueError, SyntaxError, AssertionError):
        raise DesignError(
            field, f"{text!r} has an unknown unit: expected {_what(dimension)} such as {examples}",
            text,
        ) from None
    q = ureg.Quantity(1.0, parsed)
    radians = q.to_root_units().units._units.get("radian", 0)
    want = _RADIAN_POWER.get(dimension, 0)
    try:
        factor = float(q.to(si).magnitude)
    except pint.errors.DimensionalityError:
        factor = math.nan
    # A plain frequency for a speed, or "N m" for a stiffness, counts one cycle as 2π rad
    # (speed) or is taken per radian (stiffness); an angle must be an angle.
    if dimension == "angular_speed" and radians == 0 and math.isfinite(factor):
        factor *= 2.0 * math.pi
    elif radians not in (want, 0) or (dimension == "angle" and radians != 1):
        factor = math.nan
    if not math.isfinite(factor):
        other = [d for d in DIMENSIONS if d != dimension and _fits(q, d)]
        hint = (f"'{unit}' is a unit of {other[0].replace('_', ' ')}" if other
                else f"'{unit}' has dimension {q.dimensionality}")
        raise DesignError(
            field, f"{text!r} is not {_what(dimension)} ({hint}); expected one such as {examples}",
            text,
        )
    _FACTORS[(dimension, unit)] = factor
    return factor


# Parsed unit factors: a study builds a Design per grid point, and pint's parser costs ~0.1 ms.
_FACTORS: dict[tuple[str, str], float] = {}


def _fits(q, dimension: str) -> bool:
    """Whether a pint quantity has the dimension ``dimension`` (for error hints)."""
    try:
        q.to(DIMENSIONS[dimension][0])
    except Exception:
        return False
    radians = q.to_root_units().units._units.get("radian", 0)
    return radians == _RADIAN_POWER.get(dimension, 0) or (
        dimension != "angle" and radians == 0)


def parse_quantity(value: Any, dimension: str, field: str = "quantity") -> float:
    """Convert a quantity with a unit to SI (through :func:`unit_registry`).

    Parameters
    ----------
    value : str or float
        ``"<number> <unit>"`` (e.g. ``"0.968 in"``, ``"900 rpm"``, ``"1.2 N*m/rad"``,
        ``"0.5 kN"``) or a plain real number, taken to be in SI units already. Any unit of
        the dimension that pint knows is accepted; a plain frequency (``"15 Hz"``) given for
        an angular speed counts cycles (revolutions) per second.
    dimension : str
        One of the keys of :data:`DIMENSIONS`: ``"length"``, ``"mass"``, ``"angle"``,
        ``"angular_speed"``, ``"force"``, ``"moment"``, ``"torsional_stiffness"``.
    field : str
        Name used in error messages.

    Returns
    -------
    float
        The value in SI units (m, kg, rad, rad/s, N, N·m, N·m/rad).

    Raises
    ------
    ParameterError
        For an unknown unit, a unit of another dimension, a missing number, NaN or inf.

    Examples
    --------
    >>> round(parse_quantity("900 rpm", "angular_speed"), 4)
    94.2478
    >>> round(parse_quantity("6 in", "length"), 12)
    0.1524
    """
    if dimension not in DIMENSIONS:
        raise ParameterError("dimension", dimension, f"one of {', '.join(DIMENSIONS)}")
    if isinstance(value, str):
        # The number is read here, not by pint, so that "in" alone or "2**9 m" is refused.
        m = _QUANTITY.match(value)
        if m is None or m.group(2) is None:
            raise DesignError(
                field,
                f"{value!r} is not '<number> <unit>': expected {_what(dimension)} as a number "
                f"with a unit such as {', '.join(UNITS[dimension])}",
                value,
            )
        number, unit = m.group(1), m.group(2)
        si = float(number) * _si_factor(dimension, unit, field, value)
    else:
        si = check_range(field, value)
    if not math.isfinite(si):
        raise ParameterError(field, value, "finite")
    return si


def convert_from_si(value: Any, unit: str, dimension: str) -> Any:
    """Express an SI value (float or array) in ``unit`` of ``dimension`` (inverse of parsing).

    Parameters
    ----------
    value : float or array_like
        Value(s) in SI units (m, kg, rad, rad/s, N, N·m, N·m/rad).
    unit : str
        Target unit: any unit of ``dimension`` (e.g. ``"in"``, ``"rpm"``, ``"deg"``).
    dimension : str
        A key of :data:`DIMENSIONS`.

    Returns
    -------
    float or ndarray

    Examples
    --------
    >>> round(convert_from_si(0.0254, "in", "length"), 12)
    1.0
    """
    if dimension not in DIMENSIONS:
        raise ParameterError("dimension", dimension, f"one of {', '.join(DIMENSIONS)}")
    factor = _si_factor(dimension, unit, "unit", unit)
    return np.asarray(value, dtype=float) / factor if np.ndim(value) else float(value) / factor


# Fields of Design with a physical dimension (value: the dimension name in UNITS).
_DIMENSION = {
    "blade_length": "length",
    "hub_radius": "length",
    "path_radius": "length",
    "trough_radius": "length",
    "ball_radius": "length",
    "absorber_position": "length",
    "modal_mass": "mass",
    "absorber_mass": "mass",
    "omega0": "angular_speed",
    "torsional_stiffness": "torsional_stiffness",
    "rattle_angle": "angle",
    "force_amplitude": "force",
}
#: Physical dimension of every dimensional :class:`Design` field (the rest are plain numbers).
DESIGN_DIMENSIONS = _DIMENSION
#: SI unit in which each dimension is stored.
SI_UNITS = {"length": "m", "mass": "kg", "angle": "rad", "angular_speed": "rad/s",
            "force": "N", "moment": "N m", "torsional_stiffness": "N m/rad"}
_PLACEMENTS = ("tip",)


@dataclasses.dataclass(frozen=True)
class Design:
    """A physical blade–absorber design (all dimensional fields stored in SI after parsing).

    Each dimensional field accepts a float in SI units or a string with a unit (see
    :data:`UNITS`). Alternatives (give exactly one of each group):

    * absorber path radius: ``path_radius`` d, or ``trough_radius`` and ``ball_radius``
      (a ball rolling in a circular trough: d = trough − ball, Section 5.1);
    * absorber position: ``alpha``, or ``absorber_position`` (distance αL of the absorber
      pivot from the blade's pivot), or ``placement="tip"`` (absorber mass at the blade's
      end: αL + d = L, so α = 1 − γ, as the paper does for the NASA rig);
    * mass: ``mass_ratio`` μ, or ``absorber_mass`` m together with ``modal_mass`` M;
    * stiffness: ``omega0`` ω₀, or ``torsional_stiffness`` K_t together with ``modal_mass``
      (ω₀ = √(K_t/M)/L);
    * force: ``force`` (dimensionless f), or ``force_amplitude`` F₀ together with
      ``rattle_angle`` ψ₀ and K_t (given, or from ``modal_mass`` and ω₀: K_t = Mω₀²L²);
      neither: f takes the :class:`Parameters` default.

    Parameters
    ----------
    blade_length : float or str
        L > 0 [m].
    hub_radius : float or str
        R ≥ 0 [m], hub centre to the blade's pivot.
    path_radius, trough_radius, ball_radius : float or str, optional
        d > 0 [m], or the trough and ball radii [m] with trough > ball > 0.
    alpha : float, optional
        α in (0, 1).
    absorber_position : float or str, optional
        αL in (0, L) [m].
    placement : {"tip"}, optional
    modal_mass, absorber_mass : float or str, optional
        M > 0, m ≥ 0 [kg].
    mass_ratio : float, optional
        μ ≥ 0.
    omega0 : float or str, optional
        ω₀ > 0 [rad/s], the blade's natural frequency at rest.
    torsional_stiffness : float or str, optional
        K_t > 0 [N·m/rad].
    rattle_angle : float or str, optional
        ψ₀ > 0 [rad], the absorber's rattle-space half angle (stops at |ψ| = ψ₀).
    force_amplitude : float or str, optional
        F₀ ≥ 0 [N] at the blade tip, or its moment about the pivot F₀L [N·m] (``"0.02 N*m"``;
        divided by L on reading).
    force : float, optional
        f ≥ 0, dimensionless.
    order : float or str
        Engine order n > 0 of the excitation (``"3/2"`` allowed).
    restitution, damping, impact_law
        As in :class:`Parameters` (defaults from there).

    Examples
    --------
    >>> d = Design(blade_length="6 in", hub_radius="4 in", trough_radius="1.031 in",
    ...            ball_radius="0.0625 in", placement="tip", mass_ratio=0.024,
    ...            omega0="282 rad/s", order=3)
    >>> round(d.gamma, 4), round(d.delta, 4), round(d.alpha_value, 4), round(d.tuning, 4)
    (0.1614, 0.6667, 0.8386, 3.0537)
    """

    blade_length: float
    hub_radius: float
    path_radius: float | None = None
    trough_radius: float | None = None
    ball_radius: float | None = None
    alpha: float | None = None
    absorber_position: float | None = None
    placement: str | None = None
    modal_mass: float | None = None
    absorber_mass: float | None = None
    mass_ratio: float | None = None
    omega0: float | None = None
    torsional_stiffness: float | None = None
    rattle_angle: float | None = None
    force_amplitude: float | None = None
    force: float | None = None
    order: float = 3.0
    restitution: float = Parameters.restitution
    damping: Any = (0.0, 0.0)
    impact_law: str = Parameters.impact_law

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if isinstance(self.damping, list):  # from TOML; keep the dataclass hashable
            set_(self, "damping", tuple(self.damping))
        for name, dim in _DIMENSION.items():
            v = getattr(self, name)
            if v is not None and name != "force_amplitude":
                set_(self, name, parse_quantity(v, dim, name))
        if self.force_amplitude is not None:
            set_(self, "force_amplitude", _tip_force(self.force_amplitude, self.blade_length))
        pos = {
            "blade_length": (0.0, True),
            "path_radius": (0.0, True),
            "ball_radius": (0.0, True),
            "trough_radius": (0.0, True),
            "modal_mass": (0.0, True),
            "omega0": (0.0, True),
            "torsional_stiffness": (0.0, True),
            "rattle_angle": (0.0, True),
            "hub_radius": (0.0, False),
            "absorber_mass": (0.0, False),
            "force_amplitude": (0.0, False),
            "absorber_position": (0.0, True),
        }
        for name, (lo, open_) in pos.items():
            v = getattr(self, name)
            if v is not None:
                check_range(name, v, lo, lo_open=open_)
        # Groups of alternatives: exactly one way of giving each quantity.
        self._one_of(
            "absorber path",
            path_radius=self.path_radius,
            trough_radius=self.trough_radius or self.ball_radius,
        )
        if (self.trough_radius is None) != (self.ball_radius is None):
            missing = "ball_radius" if self.ball_radius is None else "trough_radius"
            other = "trough_radius" if missing == "ball_radius" else "ball_radius"
            raise DesignError(missing, f"missing: needed together with {other}")
        if self.trough_radius is not None and self.trough_radius <= self.ball_radius:
            raise ParameterError(
                "trough_radius", self.trough_radius, f"> ball_radius = {self.ball_radius:g} m"
            )
        if self.placement is not None and self.placement not in _PLACEMENTS:
            raise ParameterError("placement", self.placement, f"one of {_PLACEMENTS}")
        self._one_of(
            "absorber position",
            alpha=self.alpha,
            absorber_position=self.absorber_position,
            placement=self.placement,
        )
        if self.alpha is not None:
            set_(
                self,
                "alpha",
                check_range("alpha", self.alpha, 0.0, 1.0, lo_open=True, hi_open=True),
            )
        if self.absorber_position is not None and self.absorber_position >= self.blade_length:
            raise ParameterError(
                "absorber_position",
                self.absorber_position,
                f"< blade_length = {self.blade_length:g} m",
            )
        if self.mass_ratio is not None:
            set_(self, "mass_ratio", check_range("mass_ratio", self.mass_ratio, 0.0))
            if self.absorber_mass is not None:
                raise DesignError(
                    "absorber_mass", "give either mass_ratio or absorber_mass, not both"
                )
        elif self.absorber_mass is None or self.modal_mass is None:
            raise DesignError(
                "mass_ratio", "missing: give mass_ratio, or absorber_mass and modal_mass"
            )
        self._one_of(
            "blade stiffness", omega0=self.omega0, torsional_stiffness=self.torsional_stiffness
        )
        if self.torsional_stiffness is not None and self.modal_mass is None:
            raise DesignError("modal_mass", "missing: needed with torsional_stiffness")
        if self.force is not None:
            set_(self, "force", check_range("force", self.force, 0.0))
            if self.force_amplitude is not None:
                raise DesignError(
                    "force_amplitude", "give either force or force_amplitude, not both"
                )
        if self.force_amplitude is not None:
            if self.rattle_angle is None:
                raise DesignError("rattle_angle", "missing: needed with force_amplitude")
            if self.stiffness is None:
                raise DesignError(
                    "modal_mass", "missing: needed with force_amplitude and omega0 (K_t = M ω₀² L²)"
                )
        # Validate the dimensionless result now, so a bad design fails where it is written.
        self.to_parameters()

    @staticmethod
    def _one_of(what: str, **options: Any) -> None:
        given = [k for k, v in options.items() if v is not None]
        if len(given) != 1:
            names = " or ".join(options)
            got = "none given" if not given else "got " + " and ".join(given)
            raise DesignError(names, f"give exactly one for the {what} ({got})")

    # -- derived quantities -------------------------------------------------------------
    @property
    def absorber_path_radius(self) -> float:
        """d [m]: ``path_radius``, or trough radius − ball radius."""
        if self.path_radius is not None:
            return self.path_radius
        return self.trough_radius - self.ball_radius

    @property
    def gamma(self) -> float:
        """γ = d/L."""
        return self.absorber_path_radius / self.blade_length

    @property
    def delta(self) -> float:
        """δ = R/L."""
        return self.hub_radius / self.blade_length

    @property
    def alpha_value(self) -> float:
        """α: given, αL/L, or 1 − γ for tip placement."""
        if self.alpha is not None:
            return self.alpha
        if self.absorber_position is not None:
            return self.absorber_position / self.blade_length
        return 1.0 - self.gamma

    @property
    def mu(self) -> float:
        """μ = m/M (or the given mass ratio)."""
        if self.mass_ratio is not None:
            return self.mass_ratio
        return self.absorber_mass / self.modal_mass

    @property
    def natural_frequency(self) -> float:
        """ω₀ [rad/s] = √(K_t/M)/L, or as given."""
        if self.omega0 is not None:
            return self.omega0
        return math.sqrt(self.torsional_stiffness / self.modal_mass) / self.blade_length

    @property
    def stiffness(self) -> float | None:
        """K_t [N·m/rad]: as given, or M ω₀² L² when the modal mass is known; else None."""
        if self.torsional_stiffness is not None:
            return self.torsional_stiffness
        if self.modal_mass is not None:
            return self.modal_mass * self.omega0**2 * self.blade_length**2
        return None

    @property
    def tuning(self) -> float:
        """ñ = √((α+δ)/γ) (Eq. 8)."""
        return math.sqrt((self.alpha_value + self.delta) / self.gamma)

    @property
    def dimensionless_force(self) -> float:
        """f = F₀ L/(K_t ψ₀), or the given f, or the :class:`Parameters` default."""
        if self.force is not None:
            return self.force
        if self.force_amplitude is not None:
            return self.force_amplitude * self.blade_length / (self.stiffness * self.rattle_angle)
        return Parameters.force

    def to_parameters(self) -> Parameters:
        """The dimensionless :class:`Parameters` of this design.

        Raises
        ------
        ParameterError
            If the geometry gives α outside (0, 1) (e.g. tip placement with d > L).
        """
        alpha = self.alpha_value
        if not 0.0 < alpha < 1.0:
            src = "placement" if self.placement else "absorber_position"
            raise ParameterError(
                src, getattr(self, src), f"a design with alpha in (0, 1), got {alpha:g}"
            )
        return Parameters(
            mass_ratio=self.mu,
            alpha=alpha,
            delta=self.delta,
            tuning=self.tuning,
            order=self.order,
            restitution=self.restitution,
            force=self.dimensionless_force,
            damping=self.damping,
            impact_law=self.impact_law,
        )


def _tip_force(value: Any, blade_length: float, field: str = "force_amplitude") -> float:
    """F₀ [N] at the tip from a force (``"0.14 N"``) or a moment about the pivot
    (``"0.0213 N*m"`` = F₀ L, the quantity f = F₀L/(K_t ψ₀) scales)."""
    if isinstance(value, str):
        try:
            return parse_quantity(value, "force", field)
        except DesignError as exc:
            try:
                return parse_quantity(value, "moment", field) / blade_length
            except DesignError:
                if "unknown unit" in str(exc) or "<number> <unit>" in str(exc):
                    raise exc from None
                raise DesignError(
                    field, f"{value!r} is neither a force nor a moment about the pivot; "
                    "expected a force such as N, lbf or a moment F₀L such as N*m, lbf*in",
                    value) from None
    return parse_quantity(value, "force", field)


def _speed_si(speed: Any, field: str = "speed") -> np.ndarray | float:
    if isinstance(speed, str):
        return parse_quantity(speed, "angular_speed", field)
    if isinstance(speed, list | tuple) and speed and all(isinstance(s, str) for s in speed):
        return np.array([parse_quantity(s, "angular_speed", field) for s in speed])
    arr = np.asarray(speed, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ParameterError(field, speed, "finite")
    return arr if arr.ndim else float(arr)


def sigma_from_speed(speed: Any, design: Design) -> Any:
    """σ = Ω/ω₀ for rotor speed(s) Ω.

    Parameters
    ----------
    speed : str, float, array_like or list of str
        ``"900 rpm"``, ``"94 rad/s"``, or numbers in rad/s; must be ≥ 0.
    design : Design
        Supplies ω₀.

    Returns
    -------
    float or ndarray
        Dimensionless speed(s) σ ≥ 0.

    Examples
    --------
    >>> d = Design(blade_length=1.0, hub_radius=0.5, path_radius=0.1, alpha=0.8,
    ...            mass_ratio=0.01, omega0="282 rad/s")
    >>> round(sigma_from_speed("900 rpm", d), 6)
    0.334212
    """
    om = _speed_si(speed)
    if np.any(np.asarray(om) < 0):
        raise ParameterError("speed", speed, ">= 0")
    return om / design.natural_frequency


def speed_from_sigma(sigma: Any, design: Design, unit: str = "rpm") -> Any:
    """Rotor speed Ω = σ ω₀ expressed in ``unit`` (``"rpm"``, ``"rad/s"`` or ``"Hz"``).

    Parameters
    ----------
    sigma : float or array_like
        σ ≥ 0.
    design : Design
    unit : str

    Returns
    -------
    float or ndarray
    """
    sig = np.asarray(sigma, dtype=float)
    if not np.all(np.isfinite(sig)) or np.any(sig < 0):
        raise ParameterError("sigma", sigma, "finite and >= 0")
    return convert_from_si(
        sig * design.natural_frequency if sig.ndim else float(sig) * design.natural_frequency,
        unit,
        "angular_speed",
    )


def dimensionless_force(force: Any, design: Design) -> float:
    """f = F L/(K_t ψ₀) for a tip force amplitude F.

    Parameters
    ----------
    force : str or float
        F ≥ 0: ``"3 N"``, ``"0.1 lbf"``, a moment about the pivot F L (``"0.02 N*m"``), or
        a number in newtons.
    design : Design
        Needs ``rattle_angle`` ψ₀ and K_t (given, or from ``modal_mass`` and ω₀).

    Returns
    -------
    float
        Dimensionless force amplitude f ≥ 0.
    """
    f_si = _tip_force(force, design.blade_length)
    check_range("force_amplitude", f_si, 0.0)
    kt, psi0 = design.stiffness, design.rattle_angle
    if kt is None or psi0 is None:
        raise DesignError("design", "force conversion needs rattle_angle and K_t (or modal_mass)")
    return f_si * design.blade_length / (kt * psi0)


def physical_force(f: float, design: Design, unit: str = "N") -> float:
    """F = f K_t ψ₀ / L, the inverse of :func:`dimensionless_force`.

    Parameters
    ----------
    f : float
        Dimensionless force amplitude f ≥ 0.
    design : Design
        Needs ``rattle_angle`` ψ₀ and K_t (given, or from ``modal_mass`` and ω₀).
    unit : str
        A force unit (``"N"``, ``"lbf"``) for the tip force, or a moment unit (``"N*m"``)
        for its moment F L about the pivot.

    Returns
    -------
    float
        Tip force amplitude (or moment) in ``unit``.
    """
    fv = check_range("force", f, 0.0)
    kt, psi0 = design.stiffness, design.rattle_angle
    if kt is None or psi0 is None:
        raise DesignError("design", "force conversion needs rattle_angle and K_t (or modal_mass)")
    force_si = fv * kt * psi0 / design.blade_length
    try:
        return convert_from_si(force_si, unit, "force")
    except DesignError:  # a moment unit: F L about the pivot
        return convert_from_si(force_si * design.blade_length, unit, "moment")


def _rattle(design: Design, what: str) -> float:
    if design.rattle_angle is None:
        raise DesignError("rattle_angle", f"missing: needed to express {what} in units")
    return design.rattle_angle


def physical_angle(z: Any, design: Design, unit: str = "deg") -> Any:
    """Blade angle θ = x ψ₀ or absorber angle ψ = y ψ₀ from the scaled coordinate.

    Parameters
    ----------
    z : float or array_like
        x or y in units of the rattle angle ψ₀ (what the dimensionless results give).
    design : Design
        Needs ``rattle_angle`` ψ₀.
    unit : str
        An angle unit (``"deg"``, ``"rad"``, ``"arcmin"``).

    Returns
    -------
    float or ndarray
    """
    return convert_from_si(np.asarray(z, dtype=float) * _rattle(design, "angles"), unit, "angle")


def tip_displacement(x: Any, design: Design, unit: str = "mm") -> Any:
    """Blade tip displacement L θ = L ψ₀ x (arc length of the rigid blade's rotation).

    Parameters
    ----------
    x : float or array_like
        Blade coordinate x = θ/ψ₀.
    design : Design
        Supplies L and ψ₀.
    unit : str
        A length unit (``"mm"``, ``"in"``).

    Returns
    -------
    float or ndarray
    """
    rad = np.asarray(x, dtype=float) * _rattle(design, "a tip displacement")
    return convert_from_si(rad * design.blade_length, unit, "length")


# -- TOML design files ----------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class DesignFile:
    """What :func:`load_design` returns.

    Attributes
    ----------
    parameters : Parameters
    design : Design or None
        The physical design (None for a ``[parameters]`` file).
    sigmas : tuple of float
        All operating speeds as σ (from ``[operating] speeds`` or ``sigma``); may be empty.
    sigma : float
        The operating speed as a number when the file gives exactly one (property; with
        none or several it raises :class:`DesignError` and ``sigmas`` holds them).
    sigma_range : (float, float) or None
        Resonance search range as σ (``[operating] speed_range`` or ``sigma_range``).
    path : Path or None
    structure : str
        The structure builder the file describes (its top-level ``structure`` key; default
        ``"paper_blade"``; ``"flexible_blade"`` for a flexible blade's ``[design]``).
    blade : FlexibleBladeDesign or None
        The physical flexible blade (``structure = "flexible_blade"``); then ``design`` is
        None and ``parameters`` is the paper's rigid blade with the same μ, α, γ, δ, n, e, f
        and the first two damping ratios (a comparison, not the blade), and σ = Ω/ω_ref with
        ω_ref the blade's first bending frequency at rest.
    disk : DiskDesign or None
        The file's ``[disk]`` table (:class:`~tunedimpact.structures.bladed_disk.DiskDesign`:
        a bladed disk of this blade), or None.
    """

    parameters: Parameters
    design: Design | None = None
    sigmas: tuple[float, ...] = ()
    sigma_range: tuple[float, float] | None = None
    path: Path | None = None
    structure: str = "paper_blade"
    blade: Any = None
    disk: Any = None

    def to_structure(self):
        """The :class:`~tunedimpact.structures.Structure` the file describes.

        Returns
        -------
        Structure
            For the paper's blade :func:`~tunedimpact.structures.paper_blade` of the design
            (or of the parameters), with the design's physical scales in ``attrs``; for a
            flexible blade :meth:`FlexibleBladeDesign.structure
            <tunedimpact.structures.flexible_blade.FlexibleBladeDesign.structure>`.
        """
        from .paper_blade import paper_blade

        if self.blade is not None:
            return self.blade.structure()

        # Only the paper's blade has design files so far (see _design_structure).
        return paper_blade(self if self.design is not None else self.parameters)

    @property
    def sigma(self) -> float:
        """The single operating speed σ = Ω/ω₀ (dimensionless, > 0); see ``sigmas``."""
        if len(self.sigmas) != 1:
            raise DesignError(
                "operating.speeds",
                f"{len(self.sigmas)} operating speeds in {self.path or 'the design'}: "
                "DesignFile.sigma needs exactly one; use DesignFile.sigmas for all",
            )
        return self.sigmas[0]


_DESIGN_KEYS = {f.name for f in dataclasses.fields(Design)}
_PARAM_KEYS = {f.name for f in dataclasses.fields(Parameters)} | {"gamma"}
_PARAM_REQUIRED = ("mass_ratio", "alpha", "delta", "order")
_OPERATING_KEYS = {"speeds", "sigma", "speed_range", "sigma_range"}


def _design_structure(value: Any, src: str) -> str:
    """The top-level ``structure`` of a design file: a registered builder that a
    ``[design]`` or ``[parameters]`` table describes (the paper's blade so far)."""
    from .builders import BUILDERS

    allowed = sorted(name for name, b in BUILDERS.items() if b.from_design)
    if not isinstance(value, str) or value not in allowed:
        what = ("a structure builder without design files" if value in BUILDERS
                else "not a known structure")
        raise ParameterError("structure", value,
                             f"one of {', '.join(allowed)} (the structures a design file "
                             f"describes; in {src})", problem=f"is {what}")
    return value


def _check_keys(table: dict, allowed: set[str], where: str, source: str) -> None:
    for key in table:
        if key not in allowed:
            raise DesignError(
                f"{where}.{key}", f"unknown key in {source}; known: {', '.join(sorted(allowed))}"
            )


def _check_type(where: str, key: str, value: Any, kinds: tuple[type, ...], what: str) -> None:
    if isinstance(value, bool) or not isinstance(value, kinds):
        raise DesignError(f"{where}.{key}", f"{value!r} has the wrong type: expected {what}", value)


def load_design(path: str | Path) -> DesignFile:
    """Read a design file (TOML).

    Exactly one of the tables

    * ``[design]``: the fields of :class:`Design`; dimensional ones as strings with units
      (``blade_length = "6 in"``; a bare number is refused there, to avoid unit mistakes);
    * ``[parameters]``: the fields of :class:`Parameters` (``mass_ratio``, ``alpha``,
      ``delta``, ``tuning`` or ``gamma``, ``order`` required; ``restitution``, ``force``,
      ``damping``, ``impact_law`` optional);

    and optionally ``[operating]`` with ``speeds`` (list of strings with units, needs
    ``[design]``) or ``sigma`` (list of numbers), and ``speed_range`` / ``sigma_range``
    (two values) for the resonance search. A top-level ``structure = "paper_blade"`` says
    which structure the file describes (default the paper's blade; a name that is not a
    registered builder with design files is refused, naming the allowed ones). An optional
    ``[disk]`` table makes the blade the sector of a bladed disk
    (:func:`~tunedimpact.structures.bladed_disk.disk_design`: number of blades, coupling
    or two nodal-diameter frequencies, mistuning). An ``[optimize]`` table is allowed and
    ignored here; ``tunedimpact optimize`` reads it
    (:func:`tunedimpact.analysis.optimize.load_optimize`).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    DesignFile

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    ParameterError
        For malformed TOML, unknown or missing keys, wrong types or invalid values; the
        message names the key (``design.blade_length``) and the file.
    """
    if not isinstance(path, str | Path):
        raise ParameterError("path", path, "a file name (str or Path)", problem="has the wrong type")
    p = Path(path)
    if p.is_dir():
        raise ParameterError("path", str(p), "a TOML file, not a directory", problem="is not valid")
    text = p.read_bytes()
    try:
        data = tomllib.loads(text.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise DesignError(str(p), f"malformed TOML: {exc}") from None
    src = str(p)
    _check_keys(data, {"design", "parameters", "operating", "structure", "optimize", "disk"},
                "top level", src)
    structure = _design_structure(data.pop("structure", "paper_blade"), src)
    # [disk]: a bladed disk of this blade (tunedimpact.structures.bladed_disk.DiskDesign)
    disk_table = data.pop("disk", None)
    disk = None
    if disk_table is not None:
        from .bladed_disk import disk_design

        if structure != "paper_blade":
            raise DesignError("disk", f"a [disk] table needs the paper's blade as its sector "
                              f"(structure = \"paper_blade\") in {src}")
        disk = disk_design(disk_table, src)
    # [optimize] is read by `tunedimpact optimize` (tunedimpact.analysis.optimize).
    data.pop("optimize", None)
    for key in data:
        if not isinstance(data[key], dict):
            raise DesignError(key, f"must be a table [{key}] in {src}")
    if structure == "flexible_blade":
        return _load_flexible(data, p, src)
    if ("design" in data) == ("parameters" in data):
        raise DesignError(src, "needs exactly one of the tables [design] or [parameters]")

    design: Design | None = None
    if "design" in data:
        table = data["design"]
        _check_keys(table, _DESIGN_KEYS, "design", src)
        for key, val in table.items():
            if key in _DIMENSION:
                _check_type(
                    "design",
                    key,
                    val,
                    (str,),
                    f'a string with a unit, e.g. "1.0 {next(iter(UNITS[_DIMENSION[key]]))}"',
                )
            elif key in ("placement", "impact_law"):
                _check_type("design", key, val, (str,), "a string")
            elif key == "order":
                _check_type("design", key, val, (int, float, str), "a number or a fraction string")
            elif key == "damping":
                _check_damping("design", val)
            else:
                _check_type("design", key, val, (int, float), "a number")
        for key in ("blade_length", "hub_radius"):
            if key not in table:
                raise DesignError(f"design.{key}", f"missing in [design] of {src}")
        design = _with_context(lambda: Design(**table), "design", src)
        params = design.to_parameters()
    else:
        table = data["parameters"]
        _check_keys(table, _PARAM_KEYS, "parameters", src)
        for key in _PARAM_REQUIRED:
            if key not in table:
                raise DesignError(f"parameters.{key}", f"missing in [parameters] of {src}")
        if ("tuning" in table) == ("gamma" in table):
            raise DesignError(
                "parameters.tuning or parameters.gamma",
                f"give exactly one in [parameters] of {src}",
            )
        for key, val in table.items():
            if key == "impact_law":
                _check_type("parameters", key, val, (str,), f"one of {IMPACT_LAWS}")
            elif key == "order":
                _check_type(
                    "parameters", key, val, (int, float, str), "a number or a fraction string"
                )
            elif key == "damping":
                _check_damping("parameters", val)
            else:
                _check_type("parameters", key, val, (int, float), "a number")
        kw = dict(table)
        if "gamma" in kw:
            g = kw.pop("gamma")
            params = _with_context(lambda: Parameters.from_gamma(g, **kw), "parameters", src)
        else:
            params = _with_context(lambda: Parameters(**kw), "parameters", src)

    sigma, sigma_range = _operating(
        data.get("operating", {}), src,
        None if design is None
        else lambda key, v: float(sigma_from_speed(_speed_str(key, v), design)))
    return DesignFile(params, design, sigma, sigma_range, p, structure, disk=disk)


def _operating(op: dict, src: str, speed_sigma: Callable[[str, str], float] | None
               ) -> tuple[tuple[float, ...], tuple[float, float] | None]:
    """The ``[operating]`` table of a design file: (σ of the operating speeds, σ range or
    None). ``speed_sigma(key, text)`` turns one speed string of ``operating.<key>`` into σ;
    None where the file has no ω₀ (speeds with units are then refused)."""
    sigma: tuple[float, ...] = ()
    sigma_range = None
    _check_keys(op, _OPERATING_KEYS, "operating", src)
    for a_key, b_key in (("speeds", "sigma"), ("speed_range", "sigma_range")):
        if a_key in op and b_key in op:
            raise DesignError(f"operating.{a_key}", f"give either {a_key} or {b_key}, not both")
    for key in ("speeds", "speed_range"):
        if key in op:
            if speed_sigma is None:
                raise DesignError(
                    f"operating.{key}", "needs a [design] table (ω₀); use sigma instead"
                )
            vals = _list_of("operating", key, op[key], str, "a list of strings with units")
            sig = [speed_sigma(key, v) for v in vals]
            if key == "speeds":
                sigma = tuple(sig)
            else:
                sigma_range = _range(key, sig)
    for key in ("sigma", "sigma_range"):
        if key in op:
            vals = _list_of("operating", key, op[key], (int, float), "a list of numbers")
            sig = [check_range(f"operating.{key}", v, 0.0) for v in vals]
            if key == "sigma":
                sigma = tuple(sig)
            else:
                sigma_range = _range(key, sig)
    return sigma, sigma_range


#: [design] keys of a flexible blade given as strings with units, and their dimension.
_FLEX_DIMENSION = {
    "length": "length", "chord": "length", "thickness": "length", "hub_radius": "length",
    "trough_radius": "length", "ball_radius": "length", "absorber_station": "length",
    "youngs_modulus": "pressure", "density": "density", "omega0": "angular_speed",
    "absorber_mass": "mass", "rattle_angle": "angle", "force_amplitude": "force",
}
_FLEX_EXAMPLE = {"length": "6 in", "pressure": "200 GPa", "density": "7850 kg/m^3",
                 "angular_speed": "282 rad/s", "mass": "0.13 g", "angle": "10 deg",
                 "force": "0.05 N"}
_FLEX_REQUIRED = ("length", "chord", "youngs_modulus", "density", "hub_radius")


def _load_flexible(data: dict, path: Path, src: str) -> DesignFile:
    """A flexible blade's design file: ``[design]`` with the fields of
    :class:`~tunedimpact.structures.flexible_blade.FlexibleBladeDesign`, ``[operating]``."""
    from .flexible_blade import FlexibleBladeDesign

    if "parameters" in data or "design" not in data:
        raise DesignError("design", f"a flexible_blade file needs a [design] table (and no "
                          f"[parameters]; the builder's numbers go in a study spec) in {src}")
    _check_keys(data, {"design", "operating"}, "top level", src)
    table = dict(data["design"])
    _check_keys(table, {f.name for f in dataclasses.fields(FlexibleBladeDesign)}, "design", src)
    for key in _FLEX_REQUIRED:
        if key not in table:
            raise DesignError(f"design.{key}", f"missing in [design] of {src}")
    for key, val in table.items():
        if key in _FLEX_DIMENSION:
            ex = _FLEX_EXAMPLE[_FLEX_DIMENSION[key]]
            _check_type("design", key, val, (str,), f'a string with a unit, e.g. "{ex}"')
        elif key == "plane":
            _check_type("design", key, val, (str,), "a string")
        elif key == "order":
            _check_type("design", key, val, (int, float, str), "a number or a fraction string")
        elif key in ("n_modes", "n_elements"):
            _check_type("design", key, val, (int,), "a whole number")
        elif key == "damping":
            if isinstance(val, list):
                if not val:
                    raise DesignError("design.damping", "an empty list: give a ratio or one "
                                      "per mode", val)
                for v in val:
                    _check_type("design", key, v, (int, float), "ratios in [0, 1)")
            else:
                _check_type("design", key, val, (int, float), "a ratio or a list of ratios")
        else:
            _check_type("design", key, val, (int, float), "a number")
    blade = _flex_context(lambda: FlexibleBladeDesign(**table), src)
    structure = _flex_context(blade.structure, src)
    a = structure.attrs
    w_ref = a["design_omega_ref"]
    zeta = structure.modal_damping or (0.0, 0.0)
    params = Parameters.from_gamma(
        a["gamma"], mass_ratio=a["mass_ratio"], alpha=a["station"], delta=a["delta"],
        order=a["order"], restitution=a["restitution"], force=a["force"],
        damping=(zeta[0], zeta[1] if len(zeta) > 1 else zeta[0]), impact_law="pivot")

    sigma, sigma_range = _operating(
        data.get("operating", {}), src,
        lambda key, v: parse_quantity(v, "angular_speed", f"operating.{key}") / w_ref)
    return DesignFile(params, None, sigma, sigma_range, path, "flexible_blade", blade)


def _flex_context(build, src: str):
    """Run a flexible-blade constructor, naming the failing field ``design.<field>`` and the
    file, and keeping what was wrong with it ("conflicts", "is not valid" …)."""
    try:
        return build()
    except ParameterError as exc:
        msg, head = str(exc), f"{exc.field} = {exc.value!r} "
        problem = (msg[len(head):].split(": must be", 1)[0] if msg.startswith(head)
                   else "is out of range")
        raise ParameterError(f"design.{exc.field}", exc.value, f"{exc.allowed} (in {src})",
                             problem=problem) from None


def _speed_str(key: str, value: str) -> str:
    parse_quantity(value, "angular_speed", f"operating.{key}")
    return value


def _range(key: str, values: list[float]) -> tuple[float, float]:
    if len(values) != 2 or not values[0] < values[1]:
        raise ParameterError(f"operating.{key}", values, "two increasing values [low, high]")
    return (values[0], values[1])


def _list_of(where: str, key: str, value: Any, kinds: Any, what: str) -> list:
    if not isinstance(value, list) or not value:
        raise DesignError(f"{where}.{key}", f"{value!r} must be a non-empty list ({what})", value)
    for v in value:
        _check_type(where, key, v, kinds if isinstance(kinds, tuple) else (kinds,), what)
    return value


def _check_damping(where: str, val: Any) -> None:
    if isinstance(val, list):
        if len(val) != 2:
            raise DesignError(
                f"{where}.damping", f"{val!r} must be a ratio or a pair [zeta1, zeta2]", val
            )
        for v in val:
            _check_type(where, "damping", v, (int, float), "numbers in [0, 1)")
    else:
        _check_type(where, "damping", val, (int, float), "a ratio or a pair [zeta1, zeta2]")


def _with_context(build, table: str, src: str):
    """Run a constructor, prefixing the failing field with the table name."""
    try:
        return build()
    except DesignError as exc:
        raise DesignError(f"{table}.{exc.field}", f"{exc.allowed} (in {src})", exc.value) from None
    except ParameterError as exc:
        raise ParameterError(
            f"{table}.{exc.field}", exc.value, f"{exc.allowed} (in {src})"
        ) from None
