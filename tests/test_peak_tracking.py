"""Peak tracking (analysis/peak_tracking.py): the tracked peak against refined grid maxima."""

from __future__ import annotations

import numpy as np
import pytest

from tunedimpact import Parameters
from tunedimpact.analysis.linear import complex_amplitudes
from tunedimpact.analysis.peak_tracking import find_peak, grid_peak, track_peak
from tunedimpact.analysis.sweeps import peak_response
from tunedimpact.structures.parameters import ParameterError

SIGMA = np.linspace(0.30, 0.40, 2000)  # the Fig. 11 grid
FORCES = np.linspace(0.0005, 0.02, 12)


@pytest.mark.parametrize("params", [
    Parameters(),                       # the paper's design (Figs. 8, 11)
    Parameters(restitution=0.5),        # Fig. 11a
    Parameters(mass_ratio=0.012),       # Fig. 11b
    Parameters(tuning=3.28),            # Fig. 11c
    Parameters(damping=0.003),          # with the design's damping
], ids=["paper", "e0.5", "mu0.012", "n3.28", "damped"])
def test_tracked_peak_equals_refined_grid_maxima(params):
    grid = grid_peak(params, FORCES, SIGMA)
    # The grid reference reads the peak exactly as peak_response does.
    ref = peak_response(params, FORCES, SIGMA, "orbits")
    np.testing.assert_allclose(grid.x_max_grid.values, ref.x_max_periodic.values, rtol=1e-14)
    assert np.all(grid.x_max.values >= grid.x_max_grid.values)
    tr = track_peak(params, FORCES, "force", (0.30, 0.40))
    rel = np.abs(tr.x_max.values - grid.x_max.values) / grid.x_max.values
    assert rel.max() <= 1e-6, rel
    np.testing.assert_allclose(tr.sigma_max.values, grid.sigma_max.values, atol=1e-6)
    # At least 10x fewer orbit solves than the 2000-point grid alone (its refinement aside).
    assert SIGMA.size * FORCES.size >= 10 * int(tr.orbit_solves.sum())
    assert int(tr.attrs["orbit_solves_total"]) == int(tr.orbit_solves.sum())
    # Like peak_response's orbit method, an orbit reading is never the design answer.
    assert set(tr.reading_status.values) == set(ref.reading_status.values.ravel()) == {3}


def test_physical_reading_and_edges():
    """The stable-and-physical peak sits on a grazing edge: located from the counting side."""
    p = Parameters(restitution=0.3)
    grid = grid_peak(p, FORCES[::2], SIGMA, reading="physical")
    tr = track_peak(p, FORCES[::2], reading="physical", rescan_every=1)
    rel = np.abs(tr.x_max.values - grid.x_max.values) / grid.x_max.values
    assert rel.max() <= 1e-6
    assert "orbit_edge" in set(tr.feature.values)
    assert set(tr.cause.values[tr.feature.values == "orbit_edge"]) <= {"grazing_loop",
                                                                        "stability"}


def test_peak_on_the_linear_response():
    """Linear reading (non-impacting response only): closed form, no orbit solve; the peak is
    where the response reaches the stops (f|Y| = 1) or an interior maximum with damping."""
    for p in (Parameters(), Parameters(damping=0.01)):
        for f in (0.001, 0.004):
            pk = find_peak(p, (0.30, 0.40), force=f, reading="linear")
            assert pk.orbit_solves == 0 and pk.branch == -1
            s = np.linspace(0.30, 0.40, 400_001)
            x, y = complex_amplitudes(p, s, force=f)
            dense = np.where(np.abs(y) <= 1.0, np.abs(x), -np.inf).max()
            assert pk.x_max >= dense * (1 - 1e-9)
            assert pk.x_max <= dense * (1 + 1e-4)
            _, yk = complex_amplitudes(p, pk.sigma, force=f)
            assert abs(complex(np.asarray(yk).reshape(()))) <= 1.0 + 1e-12
            if pk.kind == "linear_edge":
                assert abs(abs(complex(np.asarray(yk).reshape(()))) - 1.0) < 1e-9


def test_continued_in_restitution():
    """Fig. 11a sideways: x_max(e) at fixed f, each value against its refined grid."""
    es = np.linspace(0.9, 0.3, 10)
    tr = track_peak(Parameters(), es, "restitution", force=0.01)
    ref = np.array([float(grid_peak(Parameters(restitution=e), [0.01], SIGMA).x_max[0])
                    for e in es])
    np.testing.assert_allclose(tr.x_max.values, ref, rtol=1e-6)
    assert tr.x_max.values[0] > tr.x_max.values[-1]  # more dissipation, lower peak (Fig. 11a)


def test_bad_input():
    with pytest.raises(ParameterError, match="parameter"):
        track_peak(Parameters(), [0.01], "sigma")
    with pytest.raises(ParameterError, match="reading"):
        find_peak(Parameters(), reading="chaotic")
    with pytest.raises(ParameterError, match="sigma_range"):
        find_peak(Parameters(), (0.4, 0.3))
    with pytest.raises(ParameterError, match="values"):
        track_peak(Parameters(), [-0.01])
