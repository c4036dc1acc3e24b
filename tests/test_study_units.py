"""Study specs in physical units (issue 9, §4): speeds and forces with units in [grid] and
[sweep], and stores that keep both the dimensionless and the physical coordinates with the
derived μ, ñ, γ per grid point."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tunedimpact.structures.units import Design
from tunedimpact.studies.study import SpecError, parse_spec, run_study

INCH = 0.0254
RIG = {
    "blade_length": "6 in", "hub_radius": "4 in", "trough_radius": "1.031 in",
    "ball_radius": "0.0625 in", "placement": "tip", "mass_ratio": 0.024, "omega0": "282 rad/s",
    "modal_mass": "21.9 g", "rattle_angle": "6 deg", "restitution": 0.8,
}
KT = 0.0219 * 282**2 * (6 * INCH) ** 2  # K_t = M ω₀² L² [N m/rad], independent of the code
NO_E = {k: v for k, v in RIG.items() if k != "restitution"}
F_SCALE = KT * math.radians(6) / (6 * INCH)  # F₀ per unit f [N]


def test_grid_speed_in_rpm_is_sigma_through_omega0(tmp_path):
    spec = parse_spec({"analysis": "modes",
                       "design": {k: v for k, v in RIG.items() if k != "hub_radius"},
                       "grid": {"hub_radius": ["3 in", "4 in"],
                                "speed": ["600 rpm", "900 rpm", "47.12388980384689 rad/s"]}})
    np.testing.assert_allclose(spec.grid["speed"], [600, 900, 450], rtol=1e-14)
    _p, sigma = spec.parameters_at((1, 1))
    assert sigma == pytest.approx(900 * math.pi / 30 / 282, rel=1e-14)
    ds = run_study(spec, tmp_path / "s.zarr")
    assert ds["speed"].attrs["units"] == "rpm"
    np.testing.assert_allclose(ds["sigma"].values[0], np.array([600, 900, 450]) * math.pi / 30 / 282,
                               rtol=1e-14)
    # derived dimensionless groups per grid point, from the design's own geometry
    gamma = (1.031 - 0.0625) / 6
    for i, hub in enumerate((3.0, 4.0)):
        np.testing.assert_allclose(ds["gamma"].values[i], gamma, rtol=1e-13)
        np.testing.assert_allclose(ds["n_tilde"].values[i],
                                   math.sqrt((1 - gamma + hub / 6) / gamma), rtol=1e-13)
        np.testing.assert_allclose(ds["mu"].values[i], 0.024)
    np.testing.assert_allclose(ds["hub_radius"].values, [3 * INCH, 4 * INCH], rtol=1e-14)


def test_force_amplitude_grid_in_newtons_and_newton_metres(tmp_path):
    spec = parse_spec({"analysis": "modes",
                       "design": {k: v for k, v in RIG.items()},
                       "grid": {"force_amplitude": ["0.14 N", f"{0.14 * 6} lbf*in"],
                                "sigma": [0.3]}})
    np.testing.assert_allclose(spec.grid["force_amplitude"], [0.14, 0.14 * 4.4482216152605],
                               rtol=1e-13)
    ds = run_study(spec, tmp_path / "f.zarr")
    np.testing.assert_allclose(ds["f"].values[:, 0], spec.grid["force_amplitude"] / F_SCALE,
                               rtol=1e-12)
    assert ds["speed"].values[0, 0] == pytest.approx(0.3 * 282 * 30 / math.pi, rel=1e-14)


def test_peak_sweep_in_rpm_and_newtons_with_physical_results(tmp_path):
    spec = parse_spec({
        "analysis": "peak_response", "design": NO_E, "grid": {"restitution": [0.8]},
        "sweep": {"sigma": {"start": "850 rpm", "stop": "950 rpm", "num": 30},
                  "force": ["0.05 N", "0.14 N"]},
    })
    np.testing.assert_allclose(spec.sweep["force"], np.array([0.05, 0.14]) / F_SCALE, rtol=1e-12)
    np.testing.assert_allclose(spec.sweep["sigma"][[0, -1]],
                               np.array([850, 950]) * math.pi / 30 / 282, rtol=1e-14)
    ds = run_study(spec, tmp_path / "p.zarr")
    np.testing.assert_allclose(ds["force_amplitude"].values, [0.05, 0.14], rtol=1e-12)
    np.testing.assert_allclose(ds["speed"].values[[0, -1]], [850, 950], rtol=1e-12)
    x = ds["x_max_locked"].values
    assert np.all(np.isfinite(x))
    np.testing.assert_allclose(ds["x_max_locked_deg"].values, x * 6.0, rtol=1e-13)
    np.testing.assert_allclose(ds["x_max_locked_tip_mm"].values,
                               x * math.radians(6) * 6 * 25.4, rtol=1e-13)
    assert ds["x_max_locked_deg"].attrs["units"] == "degree"


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ({"analysis": "modes", "parameters": {}, "grid": {"speed": ["900 rpm"]}},
         r"grid\.speed"),
        ({"analysis": "modes", "design": RIG, "grid": {"speed": [900]}},
         r"grid\.speed = 900 has the wrong type.*900 rpm"),
        ({"analysis": "modes", "design": RIG, "grid": {"speed": ["900 N"]}},
         r"grid\.speed.*not an angular speed"),
        ({"analysis": "modes", "design": RIG, "grid": {"speed": ["900 rpm"], "sigma": [0.3]}},
         r"grid\.speed.*absent when grid\.sigma"),
        ({"analysis": "peak_response",
          "design": {k: v for k, v in RIG.items() if k not in ("omega0", "modal_mass")}
          | {"torsional_stiffness": f"{KT} N*m/rad"},
          "grid": {"modal_mass": ["20 g", "22 g"]},
          "sweep": {"sigma": ["900 rpm"], "force": [0.005]}},
         r"sweep\.sigma.*grid\.modal_mass changes it"),
        ({"analysis": "peak_response", "design": NO_E, "grid": {"restitution": [0.8]},
          "sweep": {"sigma": [0.33, 0.34], "force": ["1 kg"]}},
         r"sweep\.force = '1 kg'"),
        ({"analysis": "peak_response", "parameters": {}, "grid": {"restitution": [0.8]},
          "sweep": {"sigma": [0.33, 0.34], "force": ["0.1 N"]}},
         r"sweep\.force"),
    ],
)
def test_physical_spec_errors_are_one_line(spec, match):
    with pytest.raises(SpecError, match=match) as info:
        parse_spec(spec)
    assert "\n" not in str(info.value)


def test_design_study_matches_the_design_conversion():
    """The per-point Parameters of a physical study are those of units.Design itself."""
    spec = parse_spec({"analysis": "modes", "design": RIG,
                       "grid": {"speed": ["900 rpm"]}})
    p, _ = spec.parameters_at((0,))
    assert p == Design(**RIG).to_parameters()
