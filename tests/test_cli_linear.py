"""``tunedimpact linear``: good runs, JSON output, and one-line errors with exit code 2."""

import json
import math
from pathlib import Path

import pytest
from _cli import run_cli

from tunedimpact.analysis.linear import critical_force, no_resonance_band, resonance_speeds
from tunedimpact.cli._common import parameters_from_cli, sigma_from_cli
from tunedimpact.structures.parameters import ParameterError, Parameters
from tunedimpact.structures.units import load_design

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
NASA = str(EXAMPLES / "nasa_rig_order3.toml")


def test_default_table():
    code, out, err = run_cli(["linear"])
    assert code == 0, err
    (s,) = resonance_speeds(Parameters())
    assert f"{s:.12f}" in out
    assert "2.9664723988" in out and "3.0000000000" in out


def test_nasa_design_with_speeds():
    code, out, err = run_cli(
        ["linear", "--design", NASA, "--speed", "900rpm", "--speed", "0.3"]
    )
    assert code == 0, err
    assert "900.00" in out and "rpm" in out
    loaded = load_design(NASA)
    fcr = critical_force(loaded.parameters, 900 * math.pi / 30 / 282)
    assert f"{float(fcr):.6g}" in out


def test_json_is_parseable_and_consistent():
    code, out, err = run_cli(["linear", "--design", NASA, "--json"])
    assert code == 0, err
    data = json.loads(out)
    p = load_design(NASA).parameters
    lo, hi = load_design(NASA).sigma_range
    (s,) = resonance_speeds(p, lo, hi)
    assert data["resonances"][0]["sigma"] == pytest.approx(s, rel=1e-15)
    assert data["resonances"][0]["rpm"] == pytest.approx(s * 282 * 30 / math.pi, rel=1e-13)
    assert data["no_resonance_band"] == [list(b) for b in no_resonance_band(p, realisable=True)]
    assert data["critical_force"][0]["rpm"] == pytest.approx(900.0)
    assert data["tuning_in_band"] is False
    assert data["parameters"]["tuning"] == pytest.approx(p.tuning)


def test_json_options_override():
    code, out, err = run_cli(
        [
            "linear",
            "--json",
            "--tuning",
            "2.993",
            "--speed",
            "0.345",
            "--zeta1",
            "0.01",
            "--zeta2",
            "0.01",
        ]
    )
    assert code == 0, err
    data = json.loads(out)
    assert data["resonances"] == []
    assert data["tuning_in_band"] is True
    # f_cr follows the parameters' damping (here ζ = 0.01); the undamped value rides along.
    damped = Parameters(tuning=2.993, damping=(0.01, 0.01))
    assert data["critical_force"][0]["f_cr"] == pytest.approx(
        float(critical_force(damped, 0.345)), rel=1e-12
    )
    assert data["critical_force"][0]["f_cr_undamped"] == pytest.approx(
        float(critical_force(Parameters(tuning=2.993), 0.345)), rel=1e-12
    )


def test_gamma_option_and_range():
    code, out, err = run_cli(
        ["linear", "--json", "--gamma", "0.16", "--sigma-min", "0.3", "--sigma-max", "0.35"]
    )
    assert code == 0, err
    data = json.loads(out)
    assert data["parameters"]["gamma"] == pytest.approx(0.16)
    p = Parameters.from_gamma(0.16)
    assert [r["sigma"] for r in data["resonances"]] == list(resonance_speeds(p, 0.3, 0.35))


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--alpha", "1.5"], "alpha = 1.5"),
        (["--mass-ratio", "-1"], "mass_ratio"),
        (["--restitution", "2"], "restitution"),
        (["--order", "x"], "order"),
        (["--impact-law", "elastic"], "impact_law"),
        (["--zeta1", "1.0"], "damping[0]"),
        (["--alpha", "abc"], "--alpha"),
        (["--tuning", "3", "--gamma", "0.1"], "--tuning and --gamma"),
        (["--speed", "900rpm"], "--speed '900rpm'"),
        (["--speed", "fast"], "--speed 'fast'"),
        (["--speed", "-0.3"], "--speed"),
        (["--design", NASA, "--speed", "900 rpz"], "--speed"),  # rps is a unit to pint
        (["--sigma-min", "0.5", "--sigma-max", "0.1"], "--sigma-max"),
        (["--sigma-min", "-1"], "--sigma-min"),
        (["--design", "/nonexistent/x.toml"], "not found"),
        (["--bogus"], "--bogus"),
    ],
)
def test_bad_input_one_line_exit_2(argv, needle):
    code, out, err = run_cli(["linear", *argv])
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("error: ")
    assert needle in err
    assert "Traceback" not in err + out


def test_bad_design_file(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("[parameters]\nmass_ratio = 0.02\nalpha = 0.8\n")
    code, _, err = run_cli(["linear", "--design", str(f)])
    assert code == 2 and "parameters.delta: missing" in err and err.count("\n") == 1
    f.write_text("[design\n")
    code, _, err = run_cli(["linear", "--design", str(f)])
    assert code == 2 and "malformed TOML" in err and err.count("\n") == 1


def test_parameters_from_cli_helpers():
    p, d = parameters_from_cli(Path(NASA), restitution=0.5, zeta2=0.02)
    assert p.restitution == 0.5 and p.damping == (0.0, 0.02) and d is not None
    p, d = parameters_from_cli(None, order="3/2")
    assert p.order == 1.5 and d is None
    with pytest.raises(TypeError):
        parameters_from_cli(None, colour="red")
    assert sigma_from_cli(
        ["0.3", "900 rpm"], d := load_design(NASA).design
    ).tolist() == pytest.approx([0.3, 900 * math.pi / 30 / 282])
    assert d is not None
    with pytest.raises(ParameterError):
        sigma_from_cli(["nan"], None)


def test_linear_names_coupled_and_locked_resonances():
    """The NASA example's 900 rpm is near the absorber-locked blade resonance; the coupled
    resonance of the overtuned design is lower. Both are printed and named (issue 9, §4)."""
    from tunedimpact.analysis.linear import locked_frequencies, locked_resonance_speeds

    loaded = load_design(NASA)
    p = loaded.parameters
    (locked,) = locked_resonance_speeds(p)
    # independent check: ω₁₁(σ) = nσ there, and μ = 0 is the bare blade σ = 1/√(n² − δ)
    assert float(locked_frequencies(p, locked)[0]) == pytest.approx(p.order * locked, rel=1e-13)
    (bare,) = locked_resonance_speeds(p.replace(mass_ratio=0.0))
    assert bare == pytest.approx(1 / math.sqrt(p.order**2 - p.delta), rel=1e-14)
    code, out, err = run_cli(["linear", "--design", NASA, "--json"])
    assert code == 0, err
    data = json.loads(out)
    (lr,) = data["locked_resonances"]
    (cr,) = data["resonances"]
    assert lr["sigma"] == pytest.approx(locked, rel=1e-14)
    assert lr["rpm"] == pytest.approx(locked * 282 * 30 / math.pi, rel=1e-12)
    assert 900 < lr["rpm"] < 935 and 720 < cr["rpm"] < 735
    code, out, err = run_cli(["linear", "--design", NASA])
    assert code == 0, err
    assert "absorber locked" in out and "coupled" in out
    assert f"{lr['rpm']:.3f}" in out and f"{cr['rpm']:.3f}" in out
    text = Path(NASA).read_text()
    assert "921.9 rpm" in text and "728.7 rpm" in text  # the example's comment names both
