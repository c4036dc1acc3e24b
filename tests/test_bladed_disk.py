"""The bladed disk (issue 13): model, cyclic linear analysis, mistuned response."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tunedimpact import ParameterError, Parameters
from tunedimpact.analysis import cyclic as cy
from tunedimpact.analysis import structural_linear as sl
from tunedimpact.structures import (
    Absorber,
    Mistuning,
    bladed_disk,
    build_structure,
    coupling_from_frequencies,
    excited_harmonic,
    multi_absorber_blade,
    paper_blade,
    paper_blade_tuning,
)

P = Parameters(damping=0.01)
SIGMA = np.array([0.0, 0.1, 0.2, 0.35, 0.5, 1.3])


def _with_multiplicity(wc: np.ndarray, n: int) -> np.ndarray:
    """Per-h frequencies (…, H, s) → all disk frequencies, h and N − h counted twice."""
    parts = [np.repeat(wc[..., h, :], 1 if h == 0 or 2 * h == n else 2, axis=-1)
             for h in range(wc.shape[-2])]
    return np.sort(np.concatenate(parts, axis=-1), axis=-1)


@pytest.mark.parametrize("n", [1, 2, 3, 12])
def test_cyclic_frequencies_are_the_full_eigenvalues(n):
    disk = bladed_disk(P, n, 0.05)
    wc = cy.cyclic_frequencies(disk, SIGMA)
    assert wc.shape == SIGMA.shape + (n // 2 + 1, 2)
    full = sl.natural_frequencies(disk, SIGMA)
    # ω² (the eigenvalues): ω itself is a square root, with √ε error at the rigid ω = 0
    err = np.max(np.abs(_with_multiplicity(wc, n) ** 2 - full**2))
    assert err <= 1e-12 * np.max(full**2)


def test_a_sector_model_with_two_absorbers_plugs_in():
    sector = multi_absorber_blade([Absorber(tuning=2.95), Absorber(tuning=3.05, alpha=0.6)])
    disk = bladed_disk(sector, 5, 0.08)
    assert disk.ndof == 15 and len(disk.stops) == 10
    wc = cy.cyclic_frequencies(disk, SIGMA)
    full = sl.natural_frequencies(disk, SIGMA)
    assert np.max(np.abs(_with_multiplicity(wc, 5) ** 2 - full**2)) <= 1e-12 * np.max(full**2)


def test_one_blade_is_the_paper_blade():
    disk, blade = bladed_disk(P, 1, 0.3), paper_blade(P)
    for sg in (0.2, 0.33):
        a, b = disk.at(sg), blade.at(sg)
        for k in ("mass", "stiffness", "damping", "force", "direction"):
            assert np.array_equal(getattr(a, k), getattr(b, k)), k
        assert (a.stop, a.lower, a.upper, a.restitution, a.phase) == (
            b.stop, b.lower, b.upper, b.restitution, b.phase)
    assert np.array_equal(sl.resonance_speeds(disk), sl.resonance_speeds(blade))
    assert np.array_equal(cy.cyclic_response(disk, SIGMA[1:]),
                          sl.complex_amplitudes(blade, SIGMA[1:]))


def test_uncoupled_blades_each_respond_as_the_single_blade():
    n = 4
    z = sl.complex_amplitudes(bladed_disk(P, n, 0.0), SIGMA[1:]).reshape(-1, n, 2)
    one = sl.complex_amplitudes(paper_blade(P), SIGMA[1:])
    lag = np.exp(-2j * math.pi * P.order * np.arange(n) / n)
    assert np.max(np.abs(z - one[:, None, :] * lag[:, None])) <= 1e-12 * np.max(np.abs(one))


@pytest.mark.parametrize("n", [2, 3, 7, 12])
@pytest.mark.parametrize("wave", ["backward", "forward"])
def test_engine_order_excites_only_the_aliased_harmonic(n, wave):
    sig = np.array([0.12, 0.3, 0.41])
    for order in (1, 2, 3, 5, 11, 13, 25):
        disk = bladed_disk(P.replace(order=order), n, 0.07, wave=wave)
        q, h = cy.forced_harmonic(disk)
        assert q == ((-order if wave == "backward" else order) % n)
        assert h == excited_harmonic(order, n) == min(order % n, n - order % n)
        z = sl.complex_amplitudes(disk, sig)
        content = cy.harmonic_content(disk, z)
        others = np.delete(content, q, axis=-1)
        assert np.all(content[:, q] >= 1 - 1e-20) and np.all(others <= 1e-20)
        # the cyclic solution is the direct solve of all N sectors
        zc = cy.cyclic_response(disk, sig)
        assert np.max(np.abs(zc - z)) <= 1e-12 * np.max(np.abs(z))


@pytest.mark.parametrize("n", [2, 3, 12])
def test_resonance_speeds_per_harmonic_are_those_of_the_full_disk(n):
    for order in (3, 7):
        disk = bladed_disk(P.replace(order=order), n, 0.05)
        ds = cy.cyclic_resonance_speeds(disk)
        r = ds["resonance_sigma"].values
        mult = [1 if h == 0 or 2 * h == n else 2 for h in range(r.shape[0])]
        per_h = np.sort(np.concatenate([np.repeat(r[h][np.isfinite(r[h])], m)
                                        for h, m in enumerate(mult)]))
        full = sl.resonance_speeds(disk)
        assert per_h.shape == full.shape
        assert np.max(np.abs(per_h - full)) <= 1e-12 * full.max()
        assert int(ds["excited"].values.argmax()) == excited_harmonic(order, n)


def test_resonance_speed_of_a_nodal_diameter_in_closed_form():
    # K₀,h = (1 + κ_h)e₀e₀ᵀ has rank one: det(K₀,h + sG) = s((1 + κ_h)G₁₁ + s det G), so
    # σ_r(h) = σ_r(0)·√(1 + 2κ(1 − cos 2πh/N)) (docs/theory.md, "A bladed disk").
    n, kappa = 12, 0.05
    r = cy.cyclic_resonance_speeds(bladed_disk(P, n, kappa))["resonance_sigma"].values[:, 0]
    h = np.arange(n // 2 + 1)
    want = sl.resonance_speeds(paper_blade(P))[0] * np.sqrt(
        1 + 2 * kappa * (1 - np.cos(2 * np.pi * h / n)))
    assert np.max(np.abs(r - want)) <= 1e-13


def test_critical_force_is_the_same_on_every_blade():
    disk = bladed_disk(P, 12, 0.05)
    sig = np.linspace(0.05, 0.6, 23)
    per_blade = sl.critical_force(disk, sig)
    cyc = cy.cyclic_critical_force(disk, sig)
    assert cyc.shape == (23, 1)
    assert np.max(np.abs(per_blade - cyc)) <= 1e-12 * np.max(cyc)


def test_no_resonance_band_per_harmonic():
    # The coupling lives in K₀, which only moves the resonances: whether order n has one
    # depends on K₁ − n²M alone, so every nodal diameter has the single blade's band.
    bands = cy.cyclic_no_resonance_band(bladed_disk(P, 6, 0.05))
    single = sl.no_resonance_band(paper_blade_tuning(P))
    assert sorted(bands) == [0, 1, 2, 3]
    for band in bands.values():
        assert np.allclose(np.array(band), np.array(single), rtol=1e-12, atol=0)
    lo, hi = single[-1]
    for h in bands:  # inside the band: no resonance of the h-th sector problem
        disk = bladed_disk(P.replace(tuning=0.5 * (lo + hi)), 6, 0.05)
        assert cy.sector_structure(disk, h) is not None
        assert sl.resonance_speeds(cy.sector_structure(disk, h)).size == 0


def test_coupling_from_two_nodal_diameter_frequencies():
    for n, kappa in ((12, 0.05), (7, 0.13)):
        w = cy.cyclic_frequencies(bladed_disk(P, n, kappa), 0.0)[:, 1]  # blade family at rest
        assert abs(coupling_from_frequencies(w[0], w[-1], n) - kappa) <= 1e-12 * kappa


def test_mistuned_response_is_the_generic_solve():
    p = Parameters(damping=(0.01, 0.02))
    disks = [bladed_disk(p, 5, 0.05, Mistuning.random(5, stiffness=0.03, tuning=0.01,
                                                      mass_ratio=0.1, seed=s))
             for s in range(3)]
    sig = np.linspace(0.1, 0.5, 9)
    z = cy.disk_response(disks, sig)
    zl = cy.disk_response(disks, sig, locked=True)
    assert z.shape == (3, 9, 10) and zl.shape == (3, 9, 5)
    for i, d in enumerate(disks):
        ref = sl.complex_amplitudes(d, sig)
        assert np.max(np.abs(z[i] - ref)) <= 1e-12 * np.max(np.abs(ref))
        ref = sl.locked_response(d, sig)
        assert np.max(np.abs(zl[i] - ref)) <= 1e-12 * np.max(np.abs(ref))


def test_the_engine_system_is_the_benchmark_ring():
    # benchmarks/multistop.py assembles the same ring of sectors by hand as a LinearSystem
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "multistop.py"
    spec = importlib.util.spec_from_file_location("_multistop_bench", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    for n in (2, 12):
        ring = bench.ring(n, sigma=0.33, coupling=0.05)
        p = Parameters(mass_ratio=0.024, alpha=0.84, delta=0.67, tuning=3.007, order=3,
                       restitution=0.8, force=bench.FORCE)
        system = bladed_disk(p, n, 0.05).at(0.33)
        assert system.n_constraints == n
        for k in ("mass", "stiffness", "damping"):
            assert np.allclose(getattr(system, k), getattr(ring, k), rtol=1e-15, atol=1e-15), k
        # the same force f·e^{iφ_k} (N = 2 as ±f with one phase, N = 12 per-coordinate phases)
        assert np.allclose(system.complex_force, ring.complex_force, rtol=0, atol=1e-15)
        for a, b in zip(system.constraints, ring.constraints, strict=True):
            assert np.array_equal(a.normal, b.normal) and (a.lower, a.upper) == (b.lower, b.upper)


def test_mistuning_changes_the_disk():
    mis = Mistuning(stiffness=(0.1, 0.0, 0.0), tuning=(0.0, 0.02, 0.0), gap=(0.0, 0.0, -0.5),
                    restitution=(0.0, 0.0, 0.1))
    d = bladed_disk(P, 3, 0.05, mis)
    assert d.stiffness0[0, 0] == pytest.approx(1.1 + 0.1)
    assert d.mass[2:4, 2:4] == pytest.approx(paper_blade(P.replace(tuning=P.tuning * 1.02)).mass)
    assert (d.stops[2].lower, d.stops[2].upper) == (-0.5, 0.5)
    assert d.stops[2].restitution == pytest.approx(0.9)
    assert d.attrs["mistuned"] == 1 and d.at(0.3).n_constraints == 3
    with pytest.raises(ParameterError, match="tuned disk"):
        cy.sector_structure(d, 0)


def test_amplification_is_one_when_tuned_and_below_whitehead_when_mistuned():
    n = 12
    sig = np.linspace(0.30, 0.42, 241)  # around the locked blade resonance (σ ≈ 0.359)
    tuned = bladed_disk(P, n, 0.05)
    zero = bladed_disk(P, n, 0.05, Mistuning(stiffness=(0.0,) * n))
    one = cy.amplification([zero], tuned, sig, locked=True)
    assert float(one["amplification"].values[0]) == 1.0
    ds = cy.mistuning_study(P, n, 0.05, [0.01, 0.05], sig, samples=60, locked=True, seed=10)
    a = ds["amplification"].values
    assert a.shape == (2, 60) and np.all(a > 0.5)
    assert a.max() <= cy.whitehead_bound(n) == pytest.approx((1 + math.sqrt(12)) / 2)
    assert ds["seed"].values.tolist() == list(range(10, 70))
    assert np.all((ds["participation"].values >= 1) & (ds["participation"].values <= n + 1e-9))


def test_two_seeds_agree_within_their_standard_errors():
    sig = np.linspace(0.30, 0.42, 121)
    means, errs = [], []
    for seed in (0, 5000):
        a = cy.mistuning_study(P, 8, 0.05, [0.02], sig, samples=80, locked=True,
                               seed=seed)["amplification"].values[0]
        means.append(a.mean())
        errs.append(a.std(ddof=1) / math.sqrt(a.size))
    assert abs(means[0] - means[1]) <= 3.0 * math.hypot(*errs)
    assert means[0] != means[1]  # independent samples, not the same ones


def test_random_mistuning_is_reproducible_from_its_seed():
    a = Mistuning.random(8, stiffness=0.02, gap=0.1, seed=5, distribution="uniform")
    b = Mistuning.random(8, stiffness=0.02, gap=0.1, seed=5, distribution="uniform")
    assert a == b and max(abs(x) for x in a.stiffness) <= 0.02
    assert Mistuning.random(8, stiffness=0.02, seed=6) != Mistuning.random(8, stiffness=0.02,
                                                                           seed=5)
    alt = Mistuning.alternating(4, tuning=0.01)
    assert alt.tuning == (0.01, -0.01, 0.01, -0.01)


def test_builder_registry():
    d = build_structure("bladed_disk", {"n_blades": 6, "coupling": 0.1, "force": 0.002,
                                        "mistuning_distribution": "normal",
                                        "mistuning_stiffness": 0.02, "mistuning_seed": 3})
    ref = bladed_disk(Parameters(force=0.002), 6, 0.1,
                      Mistuning.random(6, stiffness=0.02, seed=3))
    assert np.array_equal(d.stiffness0, ref.stiffness0) and np.array_equal(d.mass, ref.mass)
    assert d.forcing == ref.forcing


@pytest.mark.parametrize(("call", "field"), [
    (lambda: bladed_disk(P, 0, 0.05), "n_blades"),
    (lambda: bladed_disk(P, 2.5, 0.05), "n_blades"),
    (lambda: bladed_disk(P, 4, -0.1), "coupling"),
    (lambda: bladed_disk(P, 4, 0.05, wave="sideways"), "wave"),
    (lambda: bladed_disk(P.replace(order="3/2"), 4, 0.05), "order"),
    (lambda: bladed_disk(P, 4, 0.05, Mistuning(stiffness=(0.1, 0.0))), "mistuning"),
    (lambda: bladed_disk(P, 2, 0.05, Mistuning(restitution=(0.5, 0.0))), "mistuning.restitution"),
    (lambda: Mistuning(stiffness=(-1.0, 0.0)), "mistuning.stiffness"),
    (lambda: Mistuning.random(4, stiffness=0.1, distribution="cauchy"), "distribution"),
    (lambda: bladed_disk(paper_blade(P), 2, 0.05, Mistuning(tuning=(0.1, 0.0))),
     "mistuning.tuning"),
    (lambda: cy.sector_structure(bladed_disk(P, 4, 0.05), 3), "h"),
    (lambda: cy.cyclic_frequencies(paper_blade(P), 0.1), "disk"),
    (lambda: coupling_from_frequencies(1.0, 0.9, 12), "omega_h"),
    (lambda: cy.mistuning_study(P, 4, 0.05, [0.01], [0.3], field="stifness"), "field"),
    (lambda: cy.mistuning_study(P, 4, 0.05, [1.5], [0.3]), "levels"),
    (lambda: cy.disk_response(bladed_disk(P, 4, 0.05), [0.0, 0.3]), "sigma"),
    (lambda: build_structure("bladed_disk", {"mistuning_tuning": 0.1}),
     "structure.mistuning_tuning"),
])
def test_bad_input_is_one_line_naming_the_field(call, field):
    with pytest.raises(ParameterError) as err:
        call()
    msg = str(err.value)
    assert "\n" not in msg and "must be" in msg
    assert msg.split(" = ", 1)[0].split("[", 1)[0] == field


def test_disk_figures():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tunedimpact.figures import disk as fd

    d = bladed_disk(P, 8, 0.05)
    figs = [fd.plot_disk_campbell(cy.cyclic_campbell(d, np.linspace(0, 0.6, 61), (2, 3, 5))),
            fd.plot_zzenf(cy.zzenf(d, 0.3)),
            fd.plot_response_map(fd.response_map(
                bladed_disk(P, 8, 0.05, Mistuning.random(8, stiffness=0.03, seed=1)),
                np.linspace(0.3, 0.42, 41), locked=True)),
            fd.plot_amplification(cy.mistuning_study(P, 8, 0.05, [0.0, 0.02],
                                                     np.linspace(0.3, 0.42, 41), samples=5,
                                                     locked=True))]
    for f in figs:
        assert f.axes and (f.axes[0].lines or f.axes[0].collections)
        plt.close(f)
