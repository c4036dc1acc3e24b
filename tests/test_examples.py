"""Every example script runs and produces what it says (small settings where offered)."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
pytestmark = pytest.mark.skipif(not EXAMPLES.exists(), reason="examples not shipped")


def _load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_linear_design_check(tmp_path, capsys):
    out = _load("linear_design_check").main(["--out", str(tmp_path)])
    assert (tmp_path / "linear_design_check.png").stat().st_size > 0
    assert abs(out["tuning"] - 3.0537) < 1e-3
    assert 0.2 < out["resonance_sigma"] < 0.3
    assert "f_cr" in capsys.readouterr().out


def test_chattering_simulation(tmp_path):
    out = _load("chattering_simulation").main(["--out", str(tmp_path), "--t-end", "60"])
    assert (tmp_path / "chattering.png").exists() and (tmp_path / "chattering.nc").exists()
    assert out["sticking_intervals"] >= 1
    assert out["max_fc_release"] < 1e-10  # released exactly where F_c = 0


def test_peak_response_study(tmp_path):
    out = _load("peak_response_study").main(["--out", str(tmp_path), "--sim-forces", "2"])
    assert (tmp_path / "peak_response.png").exists()
    assert math.isfinite(out["x_max_sim_first"]) and out["x_max_sim_first"] > 0


@pytest.mark.parametrize("name", ["nasa_rig_order3", "paper_dimensionless"])
def test_design_files_load(name):
    import tunedimpact as ti

    rig = ti.load_design(EXAMPLES / f"{name}.toml")
    assert rig.parameters.order == 3


def test_study_spec_examples_parse():
    from tunedimpact.studies.study import load_spec

    spec = load_spec(EXAMPLES / "fig11_restitution.toml")
    assert spec.analysis == "peak_response" and spec.shape == (4,)
    hub = load_spec(EXAMPLES / "hub_radius_study.toml")
    assert hub.shape == (3, 41) and hub.design is not None
