"""Physical design ↔ Parameters, units and design files (tunedimpact.structures.units)."""

import math
from pathlib import Path

import numpy as np
import pytest

from tunedimpact.structures.parameters import ParameterError
from tunedimpact.structures.units import (
    UNITS,
    Design,
    DesignError,
    dimensionless_force,
    load_design,
    parse_quantity,
    physical_force,
    sigma_from_speed,
    speed_from_sigma,
)

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
INCH = 0.0254


@pytest.mark.parametrize(
    ("text", "dim", "si"),
    [
        ("6 in", "length", 6 * INCH),
        ("0.968 in", "length", 0.968 * INCH),
        ("2 ft", "length", 24 * INCH),
        ("15 mm", "length", 0.015),
        ("1.5cm", "length", 0.015),
        ("3 m", "length", 3.0),
        ("0.1 kg", "mass", 0.1),
        ("21.9 g", "mass", 0.0219),
        ("2 lb", "mass", 2 * 0.45359237),
        ("2 deg", "angle", 2 * math.pi / 180),
        ("0.1 rad", "angle", 0.1),
        ("282 rad/s", "angular_speed", 282.0),
        ("900 rpm", "angular_speed", 30 * math.pi),
        ("15 Hz", "angular_speed", 30 * math.pi),
        ("3 N", "force", 3.0),
        ("1 lbf", "force", 4.4482216152605),
        ("1.2 N*m/rad", "torsional_stiffness", 1.2),
        ("1.2 N m/rad", "torsional_stiffness", 1.2),
        ("2 lbf*in/rad", "torsional_stiffness", 2 * 4.4482216152605 * INCH),
        ("-1e-3 m", "length", -1e-3),
    ],
)
def test_parse_quantity(text, dim, si):
    assert parse_quantity(text, dim) == pytest.approx(si, rel=1e-15)


# Independent SI factors (exact definitions) for every unit the messages offer.
_FACTORS = {
    "m": 1.0, "mm": 1e-3, "cm": 1e-2, "in": INCH, "ft": 12 * INCH,
    "kg": 1.0, "g": 1e-3, "lb": 0.45359237, "rad": 1.0, "deg": math.pi / 180,
    "rad/s": 1.0, "rpm": math.pi / 30, "Hz": 2 * math.pi, "N": 1.0, "lbf": 4.4482216152605,
    "N*m": 1.0, "lbf*in": 4.4482216152605 * INCH, "N*m/rad": 1.0,
    "lbf*in/rad": 4.4482216152605 * INCH,
}


def test_every_offered_unit_parses():
    for dim, names in UNITS.items():
        for unit in names:
            assert parse_quantity(f"2 {unit}", dim) == pytest.approx(2 * _FACTORS[unit], rel=1e-14)


@pytest.mark.parametrize(
    ("text", "dim", "si"),
    [
        ("6 inch", "length", 6 * INCH),  # pint: any spelling and prefix of a known unit
        ("2 µm", "length", 2e-6),
        ("0.5 kN", "force", 500.0),
        ("3 turn/s", "angular_speed", 6 * math.pi),
        ("1 N m", "torsional_stiffness", 1.0),  # per radian
        ("1 N·m/rad", "torsional_stiffness", 1.0),
        ("30 arcmin", "angle", math.pi / 360),
    ],
)
def test_parse_quantity_uses_pint(text, dim, si):
    assert parse_quantity(text, dim) == pytest.approx(si, rel=1e-14)


def test_one_registry():
    from tunedimpact.structures.units import unit_registry

    assert unit_registry() is unit_registry()


@pytest.mark.parametrize(
    ("text", "dim", "match"),
    [
        ("6 inchez", "length", r"blade_length: '6 inchez' has an unknown unit.*m, mm, cm, in, ft"),
        ("6 kg", "length", r"blade_length.*'kg' is a unit of mass"),
        ("900 rpz", "angular_speed", r"blade_length.*rad/s, rpm, Hz"),
        ("5 percent", "angle", r"blade_length: '5 percent' is not an angle"),
        ("5 s", "length", r"blade_length.*dimension \[time\]"),
        ("2**9 m", "length", r"blade_length"),
        ("6", "length", r"blade_length.*as a number with a unit"),
        ("in", "length", r"blade_length"),
        ("nan m", "length", r"blade_length"),
        ("", "length", r"blade_length"),
    ],
)
def test_parse_quantity_errors_name_the_field(text, dim, match):
    with pytest.raises(ParameterError, match=match):
        parse_quantity(text, dim, "blade_length")


def test_bare_numbers_are_si_in_python():
    assert parse_quantity(0.1524, "length") == 0.1524
    with pytest.raises(ParameterError, match="x"):
        parse_quantity(math.inf, "length", "x")
    with pytest.raises(ParameterError, match="dimension"):
        parse_quantity("1 m", "volume")


def nasa(**kw):
    base = {
        "blade_length": "6 in",
        "hub_radius": "4 in",
        "trough_radius": "1.031 in",
        "ball_radius": "0.0625 in",
        "placement": "tip",
        "mass_ratio": 0.024,
        "omega0": "282 rad/s",
        "order": 3,
        "restitution": 0.8,
    }
    base.update(kw)
    return Design(**base)


def test_nasa_rig_conversion_reproduces_section_5_1():
    d = nasa()
    p = d.to_parameters()
    # Independent of the code: d = 1.031 - 0.0625 = 0.9685 in (the paper rounds to 0.968 in).
    gamma = (1.031 - 0.0625) / 6.0
    assert d.absorber_path_radius == pytest.approx(0.9685 * INCH, rel=1e-14)
    assert d.absorber_path_radius / INCH == pytest.approx(0.968, abs=6e-4)
    assert p.gamma == pytest.approx(gamma, rel=1e-13)
    assert round(p.gamma, 2) == 0.16
    assert p.delta == pytest.approx(4 / 6, rel=1e-14)
    assert round(p.delta, 2) == 0.67
    assert p.alpha == pytest.approx(1 - gamma, rel=1e-13)
    assert round(p.alpha, 2) == 0.84
    assert p.tuning == pytest.approx(math.sqrt((1 - gamma + 4 / 6) / gamma), rel=1e-13)
    # The paper's 3.07 comes from the rounded values γ = 0.16, α = 0.84, δ = 0.67; the exact
    # geometry gives 3.054 (see docs/theory.md).
    assert math.sqrt((0.84 + 0.67) / 0.16) == pytest.approx(3.07, abs=0.003)
    assert p.tuning == pytest.approx(3.07, abs=0.02)
    assert p.order == 3 and p.mass_ratio == 0.024 and p.restitution == 0.8
    sigma = sigma_from_speed("900 rpm", d)
    assert sigma == pytest.approx(900 * 2 * math.pi / 60 / 282, rel=1e-14)
    assert sigma == pytest.approx(0.334, abs=5e-4)


def test_speed_round_trips():
    d = nasa()
    for unit in ("rpm", "rad/s", "Hz"):
        sig = np.linspace(0, 2, 41)
        back = sigma_from_speed(speed_from_sigma(sig, d, unit) * _FACTORS[unit], d)
        np.testing.assert_allclose(back, sig, rtol=1e-14, atol=1e-16)
    assert speed_from_sigma(sigma_from_speed("900 rpm", d), d) == pytest.approx(900, rel=1e-14)
    assert speed_from_sigma(sigma_from_speed("900 rpm", d), d, "rad/s") == pytest.approx(
        30 * math.pi
    )
    np.testing.assert_allclose(sigma_from_speed(["282 rad/s", "0 rpm"], d), [1.0, 0.0])
    with pytest.raises(ParameterError, match="speed"):
        sigma_from_speed("-5 rpm", d)
    with pytest.raises(ParameterError, match="sigma"):
        speed_from_sigma(-1, d)
    with pytest.raises(ParameterError, match="unit"):
        speed_from_sigma(0.3, d, "rpz")


def test_force_conversion_round_trip():
    d = nasa(modal_mass="21.9 g", rattle_angle="6 deg")
    kt = 0.0219 * 282**2 * (6 * INCH) ** 2
    assert d.stiffness == pytest.approx(kt, rel=1e-13)
    f = dimensionless_force("0.14 N", d)
    assert f == pytest.approx(0.14 * 6 * INCH / (kt * math.radians(6)), rel=1e-13)
    assert physical_force(f, d) == pytest.approx(0.14, rel=1e-14)
    assert physical_force(f, d, "lbf") == pytest.approx(0.14 / 4.4482216152605, rel=1e-14)
    d2 = nasa(modal_mass="21.9 g", rattle_angle="6 deg", force_amplitude="0.14 N")
    assert d2.to_parameters().force == pytest.approx(f, rel=1e-14)
    with pytest.raises(DesignError, match="rattle_angle"):
        dimensionless_force("1 N", nasa())


def test_design_alternatives_agree():
    ref = nasa().to_parameters()
    d = nasa(trough_radius=None, ball_radius=None, path_radius="0.9685 in")
    assert d.to_parameters() == ref
    pos = nasa(placement=None, absorber_position=f"{6 - 0.9685} in")
    assert pos.to_parameters().alpha == pytest.approx(ref.alpha, rel=1e-13)
    masses = nasa(mass_ratio=None, absorber_mass="0.1316 g", modal_mass="21.93 g")
    assert masses.to_parameters().mass_ratio == pytest.approx(0.1316 / 21.93, rel=1e-14)
    kt = 0.0219 * 282**2 * (6 * INCH) ** 2
    stiff = nasa(omega0=None, torsional_stiffness=f"{kt} N*m/rad", modal_mass="21.9 g")
    assert stiff.natural_frequency == pytest.approx(282.0, rel=1e-13)
    explicit = nasa(placement=None, alpha=0.84)
    assert explicit.to_parameters().alpha == 0.84


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"alpha": 0.84}, "alpha or absorber_position or placement"),
        ({"placement": None}, "none given"),
        ({"placement": "hub"}, "placement"),
        ({"path_radius": "1 in"}, "path_radius or trough_radius"),
        ({"ball_radius": None}, "ball_radius: missing"),
        ({"trough_radius": "0.05 in"}, "trough_radius"),
        ({"blade_length": "6 kg"}, "blade_length"),
        ({"blade_length": "-6 in"}, "blade_length"),
        ({"hub_radius": "4 lightyearz"}, "hub_radius"),
        ({"force_amplitude": "1 N/m", "rattle_angle": "5 deg", "modal_mass": "1 g"},
         "force_amplitude.*neither a force"),
        ({"mass_ratio": -0.1}, "mass_ratio"),
        ({"mass_ratio": None}, "mass_ratio: missing"),
        ({"absorber_mass": "1 g"}, "absorber_mass"),
        ({"omega0": None}, "omega0 or torsional_stiffness"),
        ({"omega0": None, "torsional_stiffness": "1 N*m/rad"}, "modal_mass"),
        ({"force_amplitude": "1 N"}, "rattle_angle"),
        ({"force_amplitude": "1 N", "rattle_angle": "5 deg"}, "modal_mass"),
        ({"restitution": 2.0}, "restitution"),
        ({"placement": None, "absorber_position": "7 in"}, "absorber_position"),
        ({"trough_radius": "7 in"}, "placement"),
    ],
)
def test_design_errors_name_the_field(kw, match):
    with pytest.raises(ParameterError, match=match):
        nasa(**kw)


def test_load_nasa_example():
    loaded = load_design(EXAMPLES / "nasa_rig_order3.toml")
    assert loaded.design is not None
    assert loaded.parameters == loaded.design.to_parameters()
    p = loaded.parameters
    assert p.gamma == pytest.approx(0.9685 / 6, rel=1e-13)
    assert p.mass_ratio == 0.024 and p.order == 3 and p.restitution == 0.8
    assert p.force == pytest.approx(0.005, rel=0.02)
    assert loaded.sigmas == pytest.approx((900 * math.pi / 30 / 282,), rel=1e-14)
    assert loaded.sigma == pytest.approx(900 * math.pi / 30 / 282, rel=1e-14)  # a number
    assert loaded.sigma_range == pytest.approx(
        (100 * math.pi / 30 / 282, 3000 * math.pi / 30 / 282)
    )


def test_load_dimensionless_example():
    loaded = load_design(EXAMPLES / "paper_dimensionless.toml")
    p = loaded.parameters
    assert loaded.design is None
    assert (p.mass_ratio, p.alpha, p.delta, p.tuning, p.order) == (0.024, 0.84, 0.67, 3.007, 3)
    assert (p.restitution, p.force) == (0.8, 0.005)
    assert loaded.sigmas[1] == 0.34


def _write(tmp_path, text):
    f = tmp_path / "d.toml"
    f.write_text(text)
    return f


PARAMS = "[parameters]\nmass_ratio = 0.02\nalpha = 0.8\ndelta = 0.6\ntuning = 3.0\norder = 3\n"


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("[parameters\nx=1", "malformed TOML"),
        (PARAMS + "colour = 'red'\n", "parameters.colour: unknown key"),
        (PARAMS.replace("alpha = 0.8\n", ""), "parameters.alpha: missing"),
        (PARAMS.replace("0.02", "'0.02'"), "parameters.mass_ratio.*wrong type"),
        (PARAMS.replace("alpha = 0.8", "alpha = 1.8"), r"parameters.alpha = 1.8.*\(0, 1\)"),
        (PARAMS + "gamma = 0.1\n", "tuning or parameters.gamma"),
        (PARAMS + "impact_law = 'elastic'\n", "parameters.impact_law"),
        (PARAMS + "damping = [0.1]\n", "parameters.damping"),
        (PARAMS + "[operating]\nspeeds = ['900 rpm']\n", "operating.speeds: needs a \\[design\\]"),
        (PARAMS + "[operating]\nsigma = 0.3\n", "operating.sigma"),
        (PARAMS + "[operating]\nsigma_range = [0.5, 0.1]\n", "operating.sigma_range"),
        (PARAMS + "[operating]\nrpm = [1]\n", "operating.rpm: unknown key"),
        (PARAMS + "[extra]\n", "top level.extra"),
        ("[design]\nblade_length = 6\n", "design.blade_length.*string with a unit"),
        ("[design]\nblade_length = '6 in'\n", "design.hub_radius: missing"),
        ("x = 1\n", "top level.x"),
        ("", "exactly one of the tables"),
    ],
)
def test_load_design_errors(tmp_path, text, match):
    with pytest.raises(ParameterError, match=match):
        load_design(_write(tmp_path, text))


def test_load_design_parameters_with_gamma(tmp_path):
    text = PARAMS.replace("tuning = 3.0", "gamma = 0.15")
    p = load_design(_write(tmp_path, text)).parameters
    assert p.gamma == pytest.approx(0.15, rel=1e-14)


def test_load_design_field_error_from_design_table(tmp_path):
    text = (EXAMPLES / "nasa_rig_order3.toml").read_text().replace('"6 in"', '"6 parsecz"')
    with pytest.raises(ParameterError, match=r"design\.blade_length.*'6 parsecz'"):
        load_design(_write(tmp_path, text))


def test_load_design_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_design(tmp_path / "nope.toml")


def test_responses_and_forces_in_physical_units():
    """x (units of ψ₀) → blade angle in deg and tip displacement in mm; F₀ as a moment."""
    from tunedimpact.structures.units import physical_angle, tip_displacement

    d = nasa(modal_mass="21.9 g", rattle_angle="6 deg")
    assert physical_angle(2.5, d) == pytest.approx(15.0, rel=1e-14)
    np.testing.assert_allclose(physical_angle([1.0, -0.5], d, "rad"), [math.pi / 30, -math.pi / 60])
    assert tip_displacement(1.0, d) == pytest.approx(6 * 25.4 * math.pi / 30, rel=1e-14)
    assert tip_displacement(1.0, d, "in") == pytest.approx(6 * math.pi / 30, rel=1e-14)
    # F₀ given as its moment about the pivot, F₀ L, is the same design as the tip force
    by_moment = nasa(modal_mass="21.9 g", rattle_angle="6 deg", force_amplitude=f"{0.14 * 6} lbf*in")
    by_force = nasa(modal_mass="21.9 g", rattle_angle="6 deg", force_amplitude="0.14 lbf")
    assert by_moment.force_amplitude == pytest.approx(by_force.force_amplitude, rel=1e-14)
    f = by_force.dimensionless_force
    assert physical_force(f, d, "N*m") == pytest.approx(0.14 * 4.4482216152605 * 6 * INCH, rel=1e-13)
    assert dimensionless_force("0.0213 N*m", d) == pytest.approx(
        dimensionless_force(f"{0.0213 / (6 * INCH)} N", d), rel=1e-14)
    with pytest.raises(DesignError, match="rattle_angle"):
        physical_angle(1.0, nasa())
