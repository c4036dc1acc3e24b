"""examples/flexible_blade_conjecture.py: orbit peaks vs force for m = 1, 2, 4, 6 modes, checked
by simulation, and the energy split (issue 12, the paper's Section 6 conjecture)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

PATH = Path(__file__).resolve().parents[1] / "examples" / "flexible_blade_conjecture.py"


@pytest.fixture(scope="module")
def result():
    spec = importlib.util.spec_from_file_location("flexible_blade_conjecture", PATH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.main(["--quick"])


def test_orbit_peaks_for_every_model_and_force(result):
    peaks = result["peaks"]
    assert set(peaks) == {"rigid", "m=1", "m=2", "m=4", "m=6"}
    for r in peaks.values():
        per, phys = np.array(r["x_max_periodic"]), np.array(r["x_max_physical"])
        assert per.shape == (4,) and np.all(per > 0) and np.all(phys <= per + 1e-12)
        # the absorber lowers the locked blade's peak
        assert np.all(per < np.array(r["x_max_locked"]))
        if "x_max_any" in r:  # stable orbits are some of all the orbits
            assert np.all(per <= np.array(r["x_max_any"]) + 1e-12)
    assert all("x_max_any" in r for k, r in peaks.items() if k != "rigid")
    # the paper's conjecture at the reference design: six modes peak lower than one
    assert np.all(np.array(peaks["m=6"]["x_max_periodic"])
                  < np.array(peaks["m=1"]["x_max_periodic"]))


def test_orbits_survive_simulation_and_energy_balances(result):
    rows = [r for r in result["checks"] if r.get("orbit_tip") is not None]
    assert len(rows) >= 10
    for r in rows:
        # started on the stable orbit, the engine stays on it for every period flown
        assert r["on_orbit_drift"] < 1e-9 * max(1.0, r["orbit_tip"])
        assert r["max_multiplier"] < 1.0
        # the general shooting from one simulated cycle: the same orbit, the same multiplier
        assert r["shooting_stable"] and r["shooting_state_difference"] < 1e-9
        assert abs(r["shooting_max_multiplier"] - r["max_multiplier"]) < 1e-10
        # impacts + forcing = damping over a period (exact modal split; the trapezoidal rule
        # over 4000 samples a period errs by ~1e-4 across each impact's velocity jump, one
        # impact more or less would be ~10 %)
        assert r["balance_error"] < 1e-3
        assert sum(r["energy_share"]) == pytest.approx(1.0, rel=1e-12)
        assert r["impact_loss_per_period"] > 0
        if r["m"] == 1:
            assert r["higher_share_energy"] == 0.0
        else:
            assert 0.0 < r["higher_share_energy"] < 0.1 and r["higher_damping_share"] > 0
