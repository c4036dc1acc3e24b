"""Parameters validation, impact laws and modal damping (tunedimpact.structures.parameters)."""

import math

import numpy as np
import pytest
import scipy.linalg

from tunedimpact.structures.parameters import (
    ParameterError,
    Parameters,
    apply_impact,
    damping_matrix,
    impact_coefficient,
    impact_direction,
    mass_matrix,
    modes,
    stiffness_matrix,
)

BAD_VALUES = {
    "mass_ratio": [-0.01, math.nan, math.inf, "abc", None, True],
    "alpha": [0.0, 1.0, 1.5, -0.2, math.nan, math.inf, "x", None],
    "delta": [-0.1, math.nan, -math.inf, [1.0], None],
    "tuning": [0.0, -3.0, math.nan, math.inf, "three"],
    "order": [0, -3, math.nan, math.inf, "x/y", "1/0", None],
    "restitution": [-0.1, 1.1, math.nan, math.inf, "e"],
    "force": [-1e-9, math.nan, math.inf, {}, None],
}


@pytest.mark.parametrize(
    ("field", "value"), [(f, v) for f, vals in BAD_VALUES.items() for v in vals]
)
def test_every_field_rejects_bad_values_with_a_naming_message(field, value):
    with pytest.raises(ParameterError) as info:
        Parameters(**{field: value})
    msg = str(info.value)
    assert msg.startswith(f"{field} = ")
    assert repr(value) in msg
    assert "must be" in msg
    assert info.value.field == field


@pytest.mark.parametrize(
    ("value", "field"),
    [
        (-0.1, "damping[0]"),
        (1.0, "damping[0]"),
        ((0.01, 1.0), "damping[1]"),
        ((0.0, math.nan), "damping[1]"),
        ((0.1,), "damping"),
        ((0.1, 0.2, 0.3), "damping"),
        ("abc", "damping[0]"),
    ],
)
def test_damping_validation(value, field):
    with pytest.raises(ParameterError) as info:
        Parameters(damping=value)
    assert info.value.field == field
    assert field in str(info.value)


def test_impact_law_validation():
    with pytest.raises(ParameterError, match=r"impact_law = 'elastic'.*paper.*pivot"):
        Parameters(impact_law="elastic")


def test_ranges_are_stated_in_messages():
    with pytest.raises(ParameterError, match=r"restitution = 1\.5 .*\[0, 1\]"):
        Parameters(restitution=1.5)
    with pytest.raises(ParameterError, match=r"alpha = 1 .*\(0, 1\)"):
        Parameters(alpha=1)


def test_valid_edge_values_accepted():
    p = Parameters(mass_ratio=0.0, restitution=0.0, force=0.0, delta=0.0, order="3/2")
    assert p.order == 1.5
    assert Parameters(restitution=1.0).restitution == 1.0
    assert Parameters(damping=0.01).damping == (0.01, 0.01)


def test_tuning_so_small_that_the_mass_matrix_is_singular_is_refused():
    """ñ in range but γ = (α+δ)/ñ² ~ 1e9: M was singular to working precision and the
    orbit and modal computations failed with a LinAlgError traceback (found by the CLI
    fuzz test, ``orbits --gamma 1023366318``)."""
    with pytest.raises(ParameterError) as err:
        Parameters.from_gamma(1e9)
    assert err.value.field == "tuning" and "mass matrix" in str(err.value)
    # the largest γ still accepted gives well-defined modes
    p = Parameters.from_gamma(5e5)  # μ(α+γ)² = 6e9
    omega, phi = modes(p, np.array([0.1, 0.3]))
    m = mass_matrix(p)
    np.testing.assert_allclose(np.swapaxes(phi, -1, -2) @ m @ phi, np.broadcast_to(np.eye(2),
                               phi.shape), atol=1e-5)
    assert np.all(np.isfinite(omega))


def test_from_gamma_round_trip():
    rng = np.random.default_rng(1)
    for _ in range(20):
        a, d, nt = rng.uniform(0.05, 0.95), rng.uniform(0, 2), rng.uniform(0.5, 6)
        p = Parameters(alpha=a, delta=d, tuning=nt)
        q = Parameters.from_gamma(p.gamma, alpha=a, delta=d)
        assert q.tuning == pytest.approx(nt, rel=1e-14)
        assert q.gamma == pytest.approx(p.gamma, rel=1e-14)
    with pytest.raises(TypeError):
        Parameters.from_gamma(0.1, tuning=3.0)
    with pytest.raises(ParameterError, match="gamma"):
        Parameters.from_gamma(-0.1)


def _random_parameters(rng, law, e):
    return Parameters(
        mass_ratio=rng.uniform(0.001, 0.3),
        alpha=rng.uniform(0.05, 0.95),
        delta=rng.uniform(0.0, 2.0),
        tuning=rng.uniform(1.0, 5.0),
        restitution=e,
        impact_law=law,
    )


def test_pivot_law_conserves_kinetic_energy_at_e1():
    rng = np.random.default_rng(7)
    for _ in range(50):
        p = _random_parameters(rng, "pivot", 1.0)
        m = mass_matrix(p)
        v = rng.normal(size=(10, 2))
        w = apply_impact(p, v)
        ke_before = 0.5 * np.einsum("ni,ij,nj->n", v, m, v)
        ke_after = 0.5 * np.einsum("ni,ij,nj->n", w, m, w)
        np.testing.assert_allclose(ke_after, ke_before, rtol=1e-12)
        # and the momentum conjugate to x, M11 x' + M12 y', is conserved
        np.testing.assert_allclose(w @ m[0], v @ m[0], rtol=1e-12, atol=1e-14)


def test_paper_law_does_not_conserve_energy_exactly():
    p = Parameters(restitution=1.0)
    m = mass_matrix(p)
    v = np.array([0.3, -2.0])
    w = apply_impact(p, v)
    assert abs(w @ m @ w - v @ m @ v) > 1e-8


def test_kinetic_energy_change_at_impact_pivot_never_gains_paper_can():
    """With e < 1 the pivot law always loses kinetic energy, ΔT = −½(1−e²)ẏ⁻²uᵀMu; the
    paper's law (Eq. 4) is not momentum-consistent and can gain a little (measured: up to
    8.5e-4 of T at e = 1 and ~1.6e-6 at e = 0.8, for impacts with |ẋ⁻| ≫ |ẏ⁻|)."""
    rng = np.random.default_rng(3)
    v = rng.normal(size=(20000, 2)) * np.c_[rng.choice([0.01, 0.1, 1, 10], 20000), np.ones(20000)]
    for e, paper_bound in ((1.0, 1e-3), (0.8, 3e-6), (0.5, 1e-6)):
        for law in ("pivot", "paper"):
            p = Parameters(restitution=e, impact_law=law)
            m = mass_matrix(p)
            w = apply_impact(p, v)
            t0 = 0.5 * np.einsum("ni,ij,nj->n", v, m, v)
            rel = (0.5 * np.einsum("ni,ij,nj->n", w, m, w) - t0) / t0
            if law == "pivot":
                u = np.array([-m[0, 1] / m[0, 0], 1.0])
                np.testing.assert_allclose(
                    rel * t0, -0.5 * (1 - e**2) * v[:, 1] ** 2 * (u @ m @ u), atol=1e-12 * t0.max())
            else:
                assert rel.max() > 0.0  # it does gain energy in some impacts
                assert rel.max() < paper_bound


def test_paper_law_matches_eq4_term_by_term():
    rng = np.random.default_rng(3)
    for _ in range(30):
        p = _random_parameters(rng, "paper", rng.uniform(0, 1))
        mu, a, d, e = p.mass_ratio, p.alpha, p.delta, p.restitution
        g = (a + d) / p.tuning**2
        numerator = g * mu * (1 + e) * (a + d + g)
        denominator = 1 + d + mu * (a + g) * (a + g + d)
        e_eq4 = numerator / denominator
        assert impact_coefficient(p) == pytest.approx(e_eq4, rel=1e-14)
        v = rng.normal(size=2)
        w = apply_impact(p, v)
        assert w[0] == pytest.approx(v[0] + e_eq4 * v[1], rel=1e-13)
        assert w[1] == pytest.approx(-e * v[1], rel=1e-14)
        u = impact_direction(p)
        np.testing.assert_allclose(v - (1 + e) * v[1] * u, w, rtol=1e-12, atol=1e-15)


def test_impact_coefficients_at_paper_parameters():
    p = Parameters(mass_ratio=0.024, alpha=0.84, delta=0.67, tuning=3.007, restitution=0.8)
    mu, a, _d, g = 0.024, 0.84, 0.67, 1.51 / 3.007**2
    e_pivot = 1.8 * mu * g * (a + g) / (1 + mu * (a + g) ** 2)
    assert impact_coefficient(p.replace(impact_law="pivot")) == pytest.approx(e_pivot, rel=1e-14)
    assert impact_coefficient(p) == pytest.approx(0.00707, abs=1e-5)
    assert e_pivot == pytest.approx(0.00709, abs=1e-5)


@pytest.mark.parametrize("sigma", [0.05, 0.2, 0.345, 0.8, 2.0])
def test_damping_matrix_gives_modal_damping_ratios(sigma):
    p = Parameters(damping=(0.013, 0.047))
    m, k, c = mass_matrix(p), stiffness_matrix(p, sigma), damping_matrix(p, sigma)
    minv = np.linalg.inv(m)
    state = np.block([[np.zeros((2, 2)), np.eye(2)], [-minv @ k, -minv @ c]])
    lam = np.linalg.eigvals(state)
    lam = lam[lam.imag > 0]
    lam = lam[np.argsort(np.abs(lam))]
    w_ref = np.sqrt(scipy.linalg.eigh(k, m, eigvals_only=True))
    np.testing.assert_allclose(np.abs(lam), w_ref, rtol=1e-9)
    np.testing.assert_allclose(-lam.real / np.abs(lam), [0.013, 0.047], rtol=1e-8)


def test_modes_are_mass_normalised():
    p = Parameters()
    w, phi = modes(p, [0.1, 0.5])
    m = mass_matrix(p)
    k = stiffness_matrix(p, [0.1, 0.5])
    for i in range(2):
        np.testing.assert_allclose(phi[i].T @ m @ phi[i], np.eye(2), atol=1e-12)
        np.testing.assert_allclose(phi[i].T @ k[i] @ phi[i], np.diag(w[i] ** 2), atol=1e-10)
    with pytest.raises(ParameterError, match="mass_ratio"):
        modes(p.replace(mass_ratio=0.0), 0.3)
