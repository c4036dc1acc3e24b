"""Absorber design optimisation (analysis/optimize.py, `tunedimpact optimize`)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _cli import run_cli

from tunedimpact.analysis.optimize import evaluate_design, load_optimize, optimize_design
from tunedimpact.structures.parameters import ParameterError

KNOWN = """
[parameters]
mass_ratio = 0.024
alpha = 0.84
delta = 0.67
tuning = 2.95
order = 3
restitution = 0.8
force = 0.001
damping = [0.0, 0.0]

[optimize]
variables = {{ tuning = [2.9, 3.1] }}
speed_range = [0.30, 0.40]
forces = [0.001]
reading = "linear"
maxiter = {maxiter}
popsize = 8
seed = 3
verify = false
"""

PAPER = """
[design]
blade_length = "6 in"
hub_radius = "4 in"
trough_radius = "1.031 in"
ball_radius = "0.0625 in"
placement = "tip"
omega0 = "282 rad/s"
mass_ratio = 0.024
modal_mass = "21.9 g"
rattle_angle = "6 deg"
force_amplitude = "0.14 N"
order = 3
restitution = 0.8
damping = [0.01, 0.01]
impact_law = "paper"

[optimize]
variables = { restitution = [0.3, 0.9] }
constraints = { absorber_travel = "3 mm" }
speed_range = ["880 rpm", "960 rpm"]
forces = ["0.14 N"]
maxiter = 4
popsize = 4
seed = 2
verify_tolerance = 0.05
"""


def _write(tmp_path, text, name="design.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_known_optimum_exact_tuning(tmp_path):
    """Undamped and non-impacting, the blade's response vanishes at ñ = n for every σ: the
    optimiser must find ñ = 3 to 1e-4 (the objective is the worst linear response)."""
    problem = load_optimize(_write(tmp_path, KNOWN.format(maxiter=15)))
    assert evaluate_design(problem, [3.0])["worst_x"] < 1e-12
    assert evaluate_design(problem, [3.01])["worst_x"] > 1e-4
    r = optimize_design(problem)
    assert abs(r["optimum"]["variables"]["tuning"]["value"] - 3.0) < 1e-4
    assert r["optimum"]["worst_x"] < 1e-6 < r["start"]["worst_x"]
    assert r["improvement_over_start"] > 1.0 and r["improvement_over_locked"] > 1.0


def test_paper_design_confirmed_by_simulation(tmp_path):
    """The paper's (NASA rig) design with 1 % damping: the optimised restitution lowers the
    worst response, and the simulated peak confirms the prediction within 5 %."""
    problem = load_optimize(_write(tmp_path, PAPER))
    r = optimize_design(problem)
    assert r["feasible"]
    assert r["optimum"]["worst_x"] <= r["start"]["worst_x"]
    assert r["optimum"]["absorber_travel_mm"] <= 3.0
    v = r["verification"]
    assert v["converged"] and v["confirmed"], v
    assert v["relative_difference"] <= 0.05
    # Physical units: blade angle = x ψ₀ (6°), tip = angle × L.
    assert r["optimum"]["worst_response_deg"] == pytest.approx(6.0 * r["optimum"]["worst_x"])


def test_cli_json_and_bad_input(tmp_path):
    code, out, err = run_cli(["optimize", str(_write(tmp_path, KNOWN.format(maxiter=3))),
                              "--json"])
    assert code == 0, err
    doc = json.loads(out)
    assert doc["command"] == "optimize" and doc["status"] == "ok"
    assert doc["optimum"]["worst_x"] <= doc["start"]["worst_x"]
    assert "generation" in err  # progress on stderr
    bad = KNOWN.format(maxiter=3).replace("tuning = [2.9, 3.1]", "tuning = [3.1, 2.9]")
    code, out, err = run_cli(["optimize", str(_write(tmp_path, bad, "bad.toml"))])
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and "optimize.variables.tuning" in err
    bad = KNOWN.format(maxiter=3).replace("tuning = [2.9, 3.1]", "path_radius = [1, 2]")
    code, _, err = run_cli(["optimize", str(_write(tmp_path, bad, "bad2.toml"))])
    assert code == 2 and "path_radius" in err and err.count("\n") == 1
    code, _, err = run_cli(["optimize", str(tmp_path / "missing.toml")])
    assert code == 2 and err.count("\n") == 1
    with pytest.raises(ParameterError, match="optimize"):
        load_optimize(_write(tmp_path, KNOWN.split("[optimize]")[0], "none.toml"))
    assert np.isfinite(doc["orbit_solves"])


def test_pareto_front_worst_response_vs_mass(tmp_path):
    """Two objectives: the front of worst response against absorber mass is non-dominated,
    ordered by mass, and its lightest point is at the mass bound."""
    text = (PAPER.replace('variables = { restitution = [0.3, 0.9] }',
                          'variables = { mass_ratio = [0.012, 0.036] }')
            .replace('constraints = { absorber_travel = "3 mm" }',
                     'objectives = ["worst_response", "absorber_mass"]\npareto_points = 3\n'
                     'verify = false'))
    r = optimize_design(load_optimize(_write(tmp_path, text)))
    front = r["pareto"]
    assert len(front) >= 2
    mass = [p["absorber_mass_g"] for p in front]
    worst = [p["worst_x"] for p in front]
    assert mass == sorted(mass)
    assert all(b <= a for a, b in zip(worst, worst[1:], strict=False))
    assert mass[0] == pytest.approx(0.012 * 21.9, rel=1e-3)
    assert r["verification"] is None


MULTI = """
[parameters]
mass_ratio = 0.024
alpha = 0.84
delta = 0.67
tuning = 3.007
order = 3
restitution = 0.8
force = 0.0005
damping = [0.002, 0.002]

[optimize]
absorbers = 2
variables = { split = [0.2, 0.8], detuning = [0.0, 0.4] }
speed_range = [0.30, 0.40]
forces = [0.0005]
maxiter = 8
popsize = 6
seed = 1
verify = false
"""


def test_two_absorbers_split_and_detuning(tmp_path):
    """Two absorbers (multi_absorber_blade), non-impacting regime: an even split with no
    detuning is the single absorber (same linear peak); the optimiser moves mass onto the
    absorber nearer exact tuning ñ = n and lowers the worst response."""
    from tunedimpact import Parameters
    from tunedimpact.analysis.peak_tracking import find_peak

    problem = load_optimize(_write(tmp_path, MULTI))
    even = evaluate_design(problem, [0.5, 0.0])
    single = find_peak(Parameters(damping=0.002), (0.30, 0.40), force=0.0005,
                       reading="linear")
    assert even["worst_x"] == pytest.approx(single.x_max, rel=1e-9)
    r = optimize_design(problem)
    assert r["optimum"]["worst_x"] < 0.9 * r["start"]["worst_x"]
    (a1, a2) = r["optimum"]["absorbers"]
    assert a1["mass_ratio"] > a2["mass_ratio"] and abs(a1["tuning"] - 3) < abs(a2["tuning"] - 3)
    bad = MULTI.replace('verify = false', 'verify = false\nreading = "periodic"')
    with pytest.raises(ParameterError, match="several absorbers"):
        load_optimize(_write(tmp_path, bad, "bad.toml"))


# -- malformed [optimize] tables: a ParameterError naming the key, never anything else -------
_VALUES = ["0.3", "-1", "0", "1e9", '"0.5 g"', '"3 mm"', '"abc"', "true", "[0.1, 0.2]",
           '["0.3 g", "0.8 g"]', '["1 in", "0.5 in"]', "[2.9, 3.1]", "[]", "{}", '"linear"',
           '["worst_response", "absorber_mass"]', "nan", "inf"]
_KEYS = ["variables.tuning", "variables.mass_ratio", "variables.path_radius", "variables.split",
         "constraints.mass_ratio", "constraints.absorber_mass", "objectives", "speed_range",
         "forces", "reading", "seed", "maxiter", "popsize", "tolerance", "verify",
         "verify_tolerance", "absorbers", "scan_points", "bogus"]


def test_fuzz_optimize_table(tmp_path):
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    head = KNOWN.format(maxiter=3).split("[optimize]")[0]

    @settings(max_examples=60, deadline=None,
              suppress_health_check=[HealthCheck.function_scoped_fixture])
    @given(st.dictionaries(st.sampled_from(_KEYS), st.sampled_from(_VALUES), max_size=5))
    def run(entries):
        tables: dict[str, list[str]] = {"": [], "variables": [], "constraints": []}
        for key, value in entries.items():
            table, _, name = key.rpartition(".")
            tables[table].append(f"{name} = {value}")
        text = head + "[optimize]\n" + "\n".join(tables[""]) + "\n"
        for t in ("variables", "constraints"):
            if tables[t]:
                text += f"[optimize.{t}]\n" + "\n".join(tables[t]) + "\n"
        path = tmp_path / "fuzz.toml"
        path.write_text(text)
        try:
            problem = load_optimize(path)
        except ParameterError as exc:
            assert "optimize" in str(exc) or "parameters" in str(exc), exc
            return
        try:
            evaluate_design(problem)
        except ParameterError:
            pass

    run()
