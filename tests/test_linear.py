"""Linear analysis (tunedimpact.analysis.linear), checked against independent computations."""

import math

import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import brentq

from tunedimpact.analysis.linear import (
    campbell,
    complex_amplitudes,
    critical_force,
    frequency_curves,
    linear_response,
    locked_frequencies,
    locked_response,
    modal_ratios,
    natural_frequencies,
    no_resonance_band,
    perfect_tuning_amplitude,
    resonance_speeds,
    resonance_vs_tuning,
    response_denominator,
    steady_state,
)
from tunedimpact.structures.parameters import (
    ParameterError,
    Parameters,
    damping_matrix,
    mass_matrix,
    stiffness_matrix,
)

PAPER = Parameters(mass_ratio=0.024, alpha=0.84, delta=0.67, tuning=3.007, order=3, force=0.005)


def random_parameters(rng, **kw):
    base = {
        "mass_ratio": rng.uniform(0.002, 0.2),
        "alpha": rng.uniform(0.1, 0.95),
        "delta": rng.uniform(0.0, 1.5),
        "tuning": rng.uniform(1.5, 5.0),
        "order": rng.choice([1.5, 2.0, 3.0, 4.0]),
        "force": rng.uniform(0.001, 0.02),
    }
    base.update(kw)
    return Parameters(**base)


def direct_solve(p, sigma):
    m = mass_matrix(p)
    k = stiffness_matrix(p, sigma)
    w = p.order * sigma
    return np.linalg.solve(k - w * w * m, [p.force, 0.0])


def test_closed_form_xy_matches_direct_solve():
    rng = np.random.default_rng(11)
    for _ in range(40):
        p = random_parameters(rng)
        sig = rng.uniform(0.01, 1.5, size=8)
        x, y = steady_state(p, sig)
        for i, s in enumerate(sig):
            ref = direct_solve(p, s)
            np.testing.assert_allclose([x[i], y[i]], ref, rtol=1e-8)


def _gamma_printed(p, s2):
    mu, a, d, g, n = p.mass_ratio, p.alpha, p.delta, p.gamma, p.order
    return (
        a**3 * mu * n**2 * s2
        + a**2 * mu * (2 * g * n**2 + d * (-1 + n**2)) * s2
        - (d - g * n**2) * (1 + d * s2 - n**2 * s2)
        + a
        * (-1 - d**2 * mu * s2 + (1 + g**2 * mu) * n**2 * s2 + d * (-1 + g * mu * (-1 + n**2)) * s2)
    )


def test_printed_gamma_eq11_is_correct():
    """Γ as printed after Eq. (11) equals −det(K − (nσ)²M)/(μγσ²) and reproduces the solve."""
    rng = np.random.default_rng(5)
    for _ in range(20):
        p = random_parameters(rng)
        mu, a, d, g, n = p.mass_ratio, p.alpha, p.delta, p.gamma, p.order
        sig = rng.uniform(0.03, 1.4, size=5)
        printed = _gamma_printed(p, sig**2)
        np.testing.assert_allclose(response_denominator(p, sig), printed, rtol=1e-10, atol=1e-13)
        for s, gam in zip(sig, printed, strict=True):
            det = np.linalg.det(stiffness_matrix(p, s) - (n * s) ** 2 * mass_matrix(p))
            assert -det / (mu * g * s * s) == pytest.approx(gam, rel=1e-7, abs=1e-12)
            x_eq11 = -p.force * (a + d - g * n**2) / gam
            y_eq11 = p.force * (d - (a + g) * n**2) / gam
            np.testing.assert_allclose([x_eq11, y_eq11], direct_solve(p, s), rtol=1e-7)


def test_eq12_needs_gamma_tilde_equal_minus_ntilde4_gamma():
    """Eq. (12) read literally (Γ̃ = Γ with γ replaced) is off by the factor −ñ⁴.

    The consistent reading is Γ̃ = −ñ⁴ Γ(γ = (α+δ)/ñ²), i.e. Γ multiplied through to clear
    the ñ² denominators (and its sign flipped)."""
    p = PAPER
    a, d, n, nt, f = p.alpha, p.delta, p.order, p.tuning, p.force
    sig = np.array([0.1, 0.2, 0.3, 0.5, 0.9])
    x_ref, y_ref = steady_state(p, sig)
    g_tilde_literal = _gamma_printed(p, sig**2)
    x12 = f * nt**2 * (nt**2 - n**2) * (a + d) / g_tilde_literal
    y12 = f * nt**2 * (d * (n**2 - nt**2) + a * n**2 * (1 + nt**2)) / g_tilde_literal
    np.testing.assert_allclose(x12 / x_ref, -(nt**4), rtol=1e-9)
    np.testing.assert_allclose(y12 / y_ref, -(nt**4), rtol=1e-9)
    g_tilde = -(nt**4) * g_tilde_literal
    np.testing.assert_allclose(f * nt**2 * (nt**2 - n**2) * (a + d) / g_tilde, x_ref, rtol=1e-9)


def test_eq14_perfect_tuning_amplitude():
    p = PAPER.replace(tuning=3.0)
    sig = np.linspace(0.05, 1.0, 30)
    _, y = steady_state(p, sig)
    np.testing.assert_allclose(perfect_tuning_amplitude(p, sig), y, rtol=1e-11)
    ref = [direct_solve(p, s)[1] for s in sig]
    np.testing.assert_allclose(perfect_tuning_amplitude(p, sig), ref, rtol=1e-8)
    with pytest.raises(ParameterError, match="sigma"):
        perfect_tuning_amplitude(p, 0.0)


@pytest.mark.parametrize("order", [1.0, 2.0, 3.0, 4.0])
def test_perfect_tuning_gives_x_zero_everywhere(order):
    p = PAPER.replace(tuning=order, order=order)
    x, y = steady_state(p, np.linspace(0.0, 3.0, 301))
    assert np.all(x == 0.0)
    assert np.all(np.abs(y[1:]) > 0)


def test_frequencies_match_determinant_roots():
    rng = np.random.default_rng(2)
    for _ in range(30):
        p = random_parameters(rng)
        sig = rng.uniform(0.0, 2.0, size=6)
        w1, w2 = natural_frequencies(p, sig)
        m = mass_matrix(p)
        for i, s in enumerate(sig):
            k = stiffness_matrix(p, s)
            coeffs = [
                np.linalg.det(m),
                -(k[0, 0] * m[1, 1] + k[1, 1] * m[0, 0] - 2 * k[0, 1] * m[0, 1]),
                np.linalg.det(k),
            ]
            lam = np.sort(np.roots(coeffs).real)
            np.testing.assert_allclose([w1[i] ** 2, w2[i] ** 2], lam, rtol=1e-8, atol=1e-12)
            ref = scipy.linalg.eigh(k, m, eigvals_only=True)
            np.testing.assert_allclose([w1[i] ** 2, w2[i] ** 2], ref, rtol=1e-9, atol=1e-12)


def test_frequencies_mu_zero_are_locked_frequencies():
    p = PAPER.replace(mass_ratio=0.0)
    sig = np.linspace(0, 2, 2001)
    w1, w2 = natural_frequencies(p, sig)
    a = np.sqrt(1 + 0.67 * sig**2)
    b = 3.007 * sig
    np.testing.assert_allclose(w1, np.minimum(a, b), rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(w2, np.maximum(a, b), rtol=1e-14)
    w11, w22 = locked_frequencies(p, sig)
    np.testing.assert_allclose(w11, a, rtol=1e-15)
    np.testing.assert_allclose(w22, b, rtol=1e-15)
    assert np.all(w1 <= w2)


def test_locked_frequencies_definition():
    sig = np.array([0.0, 0.3, 1.0])
    w11, w22 = locked_frequencies(PAPER, sig)
    k = stiffness_matrix(PAPER, sig)
    m = mass_matrix(PAPER)
    np.testing.assert_allclose(w11, np.sqrt(k[:, 0, 0] / m[0, 0]), rtol=1e-15)
    np.testing.assert_allclose(w22, np.sqrt(k[:, 1, 1] / m[1, 1]), rtol=1e-13)


def test_modal_ratios_match_eigenvectors():
    rng = np.random.default_rng(4)
    for _ in range(20):
        p = random_parameters(rng)
        sig = rng.uniform(0.05, 2.0, size=5)
        r1, r2 = modal_ratios(p, sig)
        for i, s in enumerate(sig):
            _, vec = scipy.linalg.eigh(stiffness_matrix(p, s), mass_matrix(p))
            ref = vec[0] / vec[1]
            np.testing.assert_allclose([r1[i], r2[i]], ref, rtol=1e-7)
    r1, r2 = modal_ratios(PAPER, 0.0)
    assert r1 == 0.0
    assert r2 == pytest.approx(-PAPER.gamma / (PAPER.alpha + PAPER.gamma), rel=1e-12)


def test_vectorised_shapes_are_preserved():
    sig = np.linspace(0, 1, 12).reshape(3, 4)
    for out in (
        *natural_frequencies(PAPER, sig),
        *modal_ratios(PAPER, sig),
        *steady_state(PAPER, sig),
        critical_force(PAPER, sig),
    ):
        assert out.shape == (3, 4)


@pytest.mark.parametrize("n", [1.0, 1.5, 2.0, 3.0, 4.0, 5.0])
@pytest.mark.parametrize("delta", [0.0, 0.67, 0.9])
def test_bare_blade_resonance(n, delta):
    p = Parameters(mass_ratio=0.0, delta=delta, order=n, tuning=3.007)
    roots = resonance_speeds(p)
    assert roots.size == 1
    assert roots[0] == pytest.approx(math.sqrt(1 / (n * n - delta)), rel=1e-14)


def test_bare_blade_with_perfect_tuning_still_resonates():
    p = Parameters(mass_ratio=0.0, delta=0.67, order=3.0, tuning=3.0)
    assert resonance_speeds(p)[0] == pytest.approx(1 / math.sqrt(9 - 0.67), rel=1e-14)


def _det(s, p, n):
    return np.linalg.det(stiffness_matrix(p, s) - (n * s) ** 2 * mass_matrix(p))


def test_resonance_speeds_against_dense_sign_change_scan():
    rng = np.random.default_rng(9)
    found = 0
    for _ in range(40):
        p = random_parameters(rng)
        n = p.order
        grid = np.geomspace(1e-3, 20.0, 20001)
        k = stiffness_matrix(p, grid)
        vals = np.linalg.det(k - ((n * grid) ** 2)[:, None, None] * mass_matrix(p))
        idx = np.flatnonzero(np.sign(vals[:-1]) * np.sign(vals[1:]) < 0)
        ref = [brentq(_det, grid[i], grid[i + 1], args=(p, n), xtol=1e-15, rtol=1e-15) for i in idx]
        ours = resonance_speeds(p, 1e-3, 20.0)
        assert ours.size == len(ref)
        np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-12)
        found += len(ref)
    assert found >= 20


def test_resonance_range_and_errors():
    (s,) = resonance_speeds(PAPER)
    assert resonance_speeds(PAPER, 0.0, s).size == 1
    assert resonance_speeds(PAPER, s, 10).size == 0
    with pytest.raises(ParameterError, match="sigma_max"):
        resonance_speeds(PAPER, 0.5, 0.1)
    with pytest.raises(ParameterError, match="sigma_min"):
        resonance_speeds(PAPER, -1.0)
    with pytest.raises(ParameterError, match="order"):
        resonance_speeds(PAPER, order=0)


def test_paper_tuning_resonance_location():
    (s,) = resonance_speeds(PAPER)
    assert response_denominator(PAPER, s) == pytest.approx(0.0, abs=1e-15)
    # the in-phase mode is resonant for ñ > n (Section 3.3)
    w1, _w2 = natural_frequencies(PAPER, s)
    assert 3 * s == pytest.approx(float(w1), rel=1e-12)
    assert 0.14 < s < 0.15


def _has_resonance_brute(p):
    grid = np.geomspace(1e-3, 1e5, 40001)
    m = mass_matrix(p)
    k = stiffness_matrix(p, grid)
    d = np.linalg.det(k - ((p.order * grid) ** 2)[:, None, None] * m)
    return bool(np.any(np.sign(d[:-1]) * np.sign(d[1:]) < 0))


def test_no_resonance_band_against_brute_force():
    band = no_resonance_band(PAPER)
    lo, hi = band[-1]
    assert hi == 3.0
    # brute force: bisection on ñ of "det changes sign somewhere on a dense σ grid"
    a, b = 2.9, 2.99
    assert _has_resonance_brute(PAPER.replace(tuning=a))
    assert not _has_resonance_brute(PAPER.replace(tuning=b))
    for _ in range(40):
        c = 0.5 * (a + b)
        if _has_resonance_brute(PAPER.replace(tuning=c)):
            a = c
        else:
            b = c
    # the finite σ grid (up to 1e5) sees the resonance until ~1e-9 from the exact edge
    assert lo == pytest.approx(a, abs=1e-7)
    assert lo == pytest.approx(2.9665, abs=5e-5)  # the paper's value
    for nt in (2.993, 2.97, 2.9999):
        assert resonance_speeds(PAPER.replace(tuning=nt)).size == 0
    for nt in (2.96, 3.0001, 3.007, 3.2):
        assert resonance_speeds(PAPER.replace(tuning=nt)).size == 1


def test_no_resonance_band_edges_solve_b_zero():
    for p in (
        PAPER,
        PAPER.replace(mass_ratio=0.006),
        PAPER.replace(order=4.0),
        PAPER.replace(delta=0.2),
    ):
        band = no_resonance_band(p)
        assert band, p
        for lo, hi in band:
            for nt, sign in ((lo * (1 - 1e-9), 1), (0.5 * (lo + hi), 0)):
                if nt <= 0 or not math.isfinite(nt) or lo == 0.0:
                    continue
                has = resonance_speeds(p.replace(tuning=nt)).size > 0
                assert has == bool(sign)
    assert no_resonance_band(PAPER.replace(mass_ratio=0.0)) == ()


def test_resonance_vs_tuning_dataset():
    nt = np.linspace(2.8, 3.2, 41)
    ds = resonance_vs_tuning(PAPER, nt)
    for i, t in enumerate(nt):
        roots = resonance_speeds(PAPER.replace(tuning=float(t)))
        if roots.size:
            assert ds.sigma_r.values[i] == pytest.approx(roots[0], rel=1e-12)
            assert ds.branch.values[i] == (1 if t > 3 else 2)
        else:
            assert np.isnan(ds.sigma_r.values[i]) and ds.branch.values[i] == 0
    assert ds.omega_r.attrs["long_name"] and ds.attrs["mass_ratio"] == 0.024


def test_critical_force_consistency():
    rng = np.random.default_rng(6)
    for _ in range(20):
        p = random_parameters(rng)
        sig = rng.uniform(0.01, 1.5, size=20)
        _, y = steady_state(p, sig)
        fcr = critical_force(p, sig)
        np.testing.assert_allclose(fcr * np.abs(y), p.force, rtol=1e-10)
        # at f = f_cr the linear absorber amplitude is exactly the rattle space
        for s, fc in zip(sig[:3], fcr[:3], strict=True):
            _, y1 = steady_state(p.replace(force=float(fc)), s)
            assert abs(y1) == pytest.approx(1.0, rel=1e-10)


def test_critical_force_paper_statements():
    (s,) = resonance_speeds(PAPER)
    assert critical_force(PAPER, s) == pytest.approx(0.0, abs=1e-14)
    assert critical_force(PAPER.replace(tuning=3.0), 0.0) == 0.0
    under = PAPER.replace(tuning=2.993)
    sig = np.linspace(0.0, 1.0, 1001)
    assert np.all(critical_force(under, sig) > 8e-4)


def test_complex_amplitudes_match_direct_solve():
    rng = np.random.default_rng(8)
    for _ in range(15):
        p = random_parameters(rng, damping=(rng.uniform(0, 0.05), rng.uniform(0, 0.05)))
        sig = rng.uniform(0.01, 1.5, size=6)
        x, y = complex_amplitudes(p, sig)
        m = mass_matrix(p)
        for i, s in enumerate(sig):
            w = p.order * s
            k, c = stiffness_matrix(p, s), damping_matrix(p, s)
            ref = np.linalg.solve(k - w * w * m + 1j * w * c, [p.force, 0.0])
            np.testing.assert_allclose([x[i], y[i]], ref, rtol=1e-9)


def test_complex_amplitudes_undamped_and_at_resonance():
    sig = np.array([0.1, 0.3, 0.5])
    x, y = complex_amplitudes(PAPER, sig)
    xr_, yr_ = steady_state(PAPER, sig)
    np.testing.assert_allclose(x, xr_)
    np.testing.assert_allclose(y, yr_)
    (s,) = resonance_speeds(PAPER)
    xd, yd = complex_amplitudes(PAPER.replace(damping=0.01), s)
    assert np.isfinite(xd) and np.isfinite(yd)
    # damped response near resonance: phase lag between 0 and −π for the blade
    assert -math.pi < float(np.angle(xd)) < 0.0
    fcr_d = critical_force(PAPER.replace(damping=0.01), s, damped=True)
    assert fcr_d > 0
    assert fcr_d * abs(
        complex_amplitudes(PAPER.replace(damping=0.01), s, force=1.0)[1]
    ) == pytest.approx(1.0)
    with pytest.raises(ParameterError, match="mass_ratio"):
        complex_amplitudes(PAPER.replace(mass_ratio=0.0, damping=0.01), 0.3)


def test_locked_response():
    p = PAPER.replace(damping=(0.005, 0.0))
    m11 = mass_matrix(p)[0, 0]
    sig = np.linspace(0.01, 1.0, 200)
    k11 = stiffness_matrix(p, sig)[:, 0, 0]
    w = 3 * sig
    ref = p.force / (k11 - w**2 * m11 + 2j * 0.005 * np.sqrt(k11 * m11) * w)
    np.testing.assert_allclose(locked_response(p, sig), ref, rtol=1e-12)
    s_res = 1 / math.sqrt(9 * m11 - (k11[0] - 1) / sig[0] ** 2)
    peak = abs(locked_response(p, s_res))
    k_res = stiffness_matrix(p, s_res)[0, 0]
    assert peak == pytest.approx(p.force / (2 * 0.005 * k_res), rel=1e-10)
    assert abs(locked_response(p, s_res, zeta=0.01)) == pytest.approx(peak / 2, rel=1e-10)
    assert (
        np.isinf(abs(locked_response(p.replace(damping=0.0), s_res)))
        or abs(locked_response(p.replace(damping=0.0), s_res)) > 1e8
    )
    with pytest.raises(ParameterError, match="zeta"):
        locked_response(p, 0.3, zeta=1.0)


def test_datasets_are_self_describing():
    sig = np.linspace(0, 1, 11)
    for ds in (
        frequency_curves(PAPER, sig),
        campbell(PAPER, sig),
        linear_response(PAPER.replace(damping=0.01), sig[1:]),
    ):
        assert ds.attrs["mass_ratio"] == 0.024 and ds.attrs["impact_law"] == "paper"
        for v in list(ds.data_vars) + list(ds.coords):
            assert "long_name" in ds[v].attrs and "units" in ds[v].attrs
        for val in ds.attrs.values():
            assert isinstance(val, str | float | int)


def test_campbell_resonances():
    p = PAPER.replace(mass_ratio=0.0)
    ds = campbell(p, np.linspace(0, 0.5, 51), orders=(1, 2, 3, 4))
    np.testing.assert_allclose(
        ds.resonance_sigma.values, [1 / math.sqrt(n * n - 0.67) for n in (1, 2, 3, 4)], rtol=1e-14
    )
    np.testing.assert_allclose(ds.excitation.sel(order=3).values, 3 * ds.sigma.values)


def test_input_validation():
    with pytest.raises(ParameterError, match="sigma"):
        natural_frequencies(PAPER, [-0.1, 0.2])
    with pytest.raises(ParameterError, match="sigma"):
        steady_state(PAPER, np.nan)
    with pytest.raises(ParameterError, match="tuning"):
        resonance_vs_tuning(PAPER, [3.0, -1.0])
