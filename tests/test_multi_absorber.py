"""The paper's blade with several absorbers (issue 11, item 6: the structure and its linear
analysis).

* m = 1 through :func:`multi_absorber_blade` is the paper's model: M, K(σ), C(σ) and the
  impact direction of :mod:`tunedimpact.structures.parameters` to 1e-15, and the engine gets
  the systems of :func:`paper_blade`;
* for m = 2 and 3 the matrices equal those of the Lagrangian written out by hand below (small
  angles), which in turn equal the Hessians of the exact rotating-frame Lagrangian (finite
  differences; the linearised Coriolis term is a total derivative, so no gyroscopic matrix);
* the linear analysis of :mod:`tunedimpact.analysis.structural_linear` (unchanged) gives, for
  m = 2, the frequencies of a direct ``scipy.linalg.eigh``, the resonance speeds of a
  determinant scan refined by Brent's method and f_cr per absorber of a direct solve;
* the tuning band of one absorber (``multi_absorber_tuning``) is the paper's for m = 1 and,
  for m = 2, agrees with the sign of the closed-form Schur complement on a grid of tunings;
* two identical absorbers: the antisymmetric mode y₁ = −y₂ leaves the blade at rest, is not
  forced and swings at the locked-blade frequency ñσ; the symmetric motions are the paper's
  model with the summed mass ratio;
* the impact directions: momentum-consistent u = M⁻¹eᵢ/(M⁻¹)ᵢᵢ ("pivot") or the paper's
  hub-centre law ("paper"), the unstruck absorbers keeping their absolute velocities.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import brentq

from tunedimpact import (
    Absorber,
    Parameters,
    multi_absorber_blade,
    multi_absorber_tuning,
    paper_blade,
    paper_blade_tuning,
)
from tunedimpact import structural_linear as sl
from tunedimpact.structures.parameters import (
    ParameterError,
    damping_matrix,
    impact_direction,
    mass_matrix,
    stiffness_matrix,
)

ONE_ABSORBER_SETS = [
    Parameters(),
    Parameters(tuning=2.9, damping=(0.01, 0.02)),
    Parameters(tuning=3.0, mass_ratio=0.1, delta=0.3, order=2, impact_law="pivot"),
    Parameters(tuning=3.2, alpha=0.3, delta=2.0, damping=(0.05, 0.001), impact_law="pivot"),
    Parameters(mass_ratio=0.006, tuning=3.28, restitution=0.3, force=0.02, delta=0.0),
]
SIGMAS = [0.0, 0.01, 0.17, 0.343, 1.7, 12.0]

# Two absorbers tuned apart around n = 3, different masses, places, rattle spaces.
TWO = dict(absorbers=[Absorber(0.012, 2.95, alpha=0.84, gap=0.8, restitution=0.7),
                      Absorber(0.018, 3.08, alpha=0.6, gap=1.3, restitution=0.9)],
           delta=0.67, order=3)
THREE = dict(absorbers=[Absorber(0.01, 2.9, alpha=0.9), Absorber(0.005, 3.1, alpha=0.5),
                        Absorber(0.02, 4.1, alpha=0.2)],
             delta=1.3, order=4)


def _one(p: Parameters):
    return multi_absorber_blade(
        [Absorber(p.mass_ratio, p.tuning, p.alpha, 1.0, p.restitution)], delta=p.delta,
        order=p.order, force=p.force, damping=p.damping, impact_law=p.impact_law)


def _close(got, want, tol=1e-15):
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    assert got.shape == want.shape
    err = float(np.max(np.abs(got - want) / np.maximum(np.abs(want), 1.0)))
    assert err <= tol, err


# -- m = 1 is the paper's model ------------------------------------------------------------
@pytest.mark.parametrize("p", ONE_ABSORBER_SETS)
def test_one_absorber_is_the_papers_model(p):
    s = _one(p)
    _close(s.mass, mass_matrix(p))
    for sigma in SIGMAS:
        _close(s.stiffness(sigma), stiffness_matrix(p, sigma))
        _close(s.stiffness0 + sigma**2 * s.stiffness1, stiffness_matrix(p, sigma))
        _close(s.damping_at(sigma), damping_matrix(p, sigma))
    sig = np.array(SIGMAS)
    _close(s.stiffness(sig), stiffness_matrix(p, sig))
    _close(s.damping_at(sig), damping_matrix(p, sig))
    (st,) = s.stops
    _close(st.direction, impact_direction(p))
    ref = paper_blade(p)
    assert (st.coordinate, st.lower, st.upper, st.restitution, st.law) == (
        1, -1.0, 1.0, p.restitution, p.impact_law)
    assert s.forcing == ref.forcing
    assert s.modal_damping == ref.modal_damping
    assert s.units == ref.units and s.names == ("x", "y1")


@pytest.mark.parametrize("p", ONE_ABSORBER_SETS[:4])
def test_one_absorber_gives_the_engine_the_paper_blade_systems(p):
    for sigma in (0.05, 0.343, 1.7):
        a, b = _one(p).at(sigma), paper_blade(p).at(sigma)
        for field in ("mass", "damping", "stiffness", "force", "direction"):
            _close(getattr(a, field), getattr(b, field))
        for field in ("omega", "phase", "stop", "lower", "upper", "restitution"):
            assert getattr(a, field) == getattr(b, field), field


# -- the Lagrangian, written out by hand ----------------------------------------------------
def _hand_lagrangian(kw, sigma):
    """M and K(σ) of the small-angle Lagrangian, by polarisation of its quadratic forms.

    Lengths in L, masses in M, time in 1/ω₀. The tip mass moves sideways at θ', absorber i
    (pivot at α_i, length γ_i, angle ψ_i relative to the blade) at (α_i+γ_i)θ' + γ_iψ_i'.
    The potential is the spring ½θ² plus the centrifugal −½σ²Σ m|r|², whose small-angle
    part is ½σ²[δθ² + Σ μ_i(δα_iθ² + δγ_i(θ+ψ_i)² + α_iγ_iψ_i²)] (|r|² of the tip is
    (δ + cos θ)² + sin²θ, of absorber i |δ + α_i e^{iθ} + γ_i e^{i(θ+ψ_i)}|²).
    """
    d = kw["delta"]
    ab = kw["absorbers"]
    mu = [a.mass_ratio for a in ab]
    al = [a.alpha for a in ab]
    ga = [(a.alpha + d) / a.tuning**2 for a in ab]  # the tuning ñ_i² = (α_i+δ)/γ_i

    def kinetic(v):
        t = v[0] ** 2
        for i in range(len(ab)):
            t += mu[i] * ((al[i] + ga[i]) * v[0] + ga[i] * v[i + 1]) ** 2
        return 0.5 * t

    def potential(q):
        c = d * q[0] ** 2
        for i in range(len(ab)):
            c += mu[i] * (d * al[i] * q[0] ** 2 + d * ga[i] * (q[0] + q[i + 1]) ** 2
                          + al[i] * ga[i] * q[i + 1] ** 2)
        return 0.5 * q[0] ** 2 + 0.5 * sigma**2 * c

    def matrix(form):
        n = len(ab) + 1
        e = np.eye(n)
        out = np.empty((n, n))
        for i in range(n):
            for j in range(n):
                out[i, j] = form(e[i] + e[j]) - form(e[i]) - form(e[j])
        return out

    return matrix(kinetic), matrix(potential)


def _exact_kinematics(kw):
    """Positions of the masses in the rotating frame (exact), their Jacobians ∂r/∂q (exact:
    ṙ = J(q)q'), and their mass ratios; lengths in L, q = (θ, ψ₁, …, ψ_m)."""
    d = kw["delta"]
    ab = kw["absorbers"]
    n = len(ab) + 1

    def e(phi):
        return np.array([math.cos(phi), math.sin(phi)])

    def de(phi):
        return np.array([-math.sin(phi), math.cos(phi)])

    def positions(q):
        pts = [np.array([d, 0.0]) + e(q[0])]
        for i, a in enumerate(ab):
            g = (a.alpha + d) / a.tuning**2
            pts.append(np.array([d, 0.0]) + a.alpha * e(q[0]) + g * e(q[0] + q[i + 1]))
        return pts

    def jacobians(q):
        tip = np.zeros((2, n))
        tip[:, 0] = de(q[0])
        out = [tip]
        for i, a in enumerate(ab):
            g = (a.alpha + d) / a.tuning**2
            j = np.zeros((2, n))
            j[:, 0] = a.alpha * de(q[0]) + g * de(q[0] + q[i + 1])
            j[:, i + 1] = g * de(q[0] + q[i + 1])
            out.append(j)
        return out

    return positions, jacobians, [1.0] + [a.mass_ratio for a in ab]


@pytest.mark.parametrize("kw", [TWO, THREE], ids=["m2", "m3"])
def test_matrices_are_the_hand_written_lagrangian(kw):
    s = multi_absorber_blade(**kw)
    for sigma in (0.0, 0.3, 2.0):
        m, k = _hand_lagrangian(kw, sigma)
        _close(s.mass, m, 1e-14)
        _close(s.stiffness(sigma), k, 1e-14)


@pytest.mark.parametrize("kw", [TWO, THREE], ids=["m2", "m3"])
def test_hand_lagrangian_is_the_exact_one_linearised(kw):
    """Mass and stiffness from the exact rotating-frame Lagrangian.

    T = ½Σm|ṙ + Ω×r|² = ½Σm|ṙ|² + ΩΣm (r×ṙ)·e_z + ½Ω²Σm|r|²: the first term gives M(0) =
    Σm JᵀJ, the last (with the spring) the stiffness (its Hessian at q = 0 by central
    differences), and the middle one a(q)·q', a(q) = Σm (r × J)·e_z, whose linearisation would
    add the gyroscopic matrix ∂a/∂q − (∂a/∂q)ᵀ, which must vanish.
    """
    positions, jacobians, masses = _exact_kinematics(kw)
    n = len(kw["absorbers"]) + 1
    j0 = jacobians(np.zeros(n))
    m_exact = sum(mk * jb.T @ jb for mk, jb in zip(masses, j0, strict=True))
    sigma = 0.7

    def v_eff(q):
        pts = positions(q)
        return 0.5 * q[0] ** 2 - 0.5 * sigma**2 * sum(
            mk * p @ p for mk, p in zip(masses, pts, strict=True))

    h = 1e-3
    e = np.eye(n) * h
    k_exact = np.array([[(v_eff(e[i] + e[j]) - v_eff(e[i] - e[j]) - v_eff(-e[i] + e[j])
                          + v_eff(-e[i] - e[j])) / (4 * h * h) for j in range(n)]
                        for i in range(n)])

    def coriolis(q):
        return sum(mk * (p[0] * jb[1] - p[1] * jb[0])
                   for mk, p, jb in zip(masses, positions(q), jacobians(q), strict=True))

    ha = 1e-5
    da = np.stack([(coriolis(ha * ei) - coriolis(-ha * ei)) / (2 * ha) for ei in np.eye(n)],
                  axis=-1)
    m_hand, k_hand = _hand_lagrangian(kw, sigma)
    np.testing.assert_allclose(m_exact, m_hand, rtol=1e-14, atol=1e-16)
    # Central differences: O(h²) truncation (relative 1e-7) and O(ε/h²) rounding (1e-10).
    np.testing.assert_allclose(k_exact, k_hand, rtol=1e-6, atol=1e-9)
    # a(q) is even in q (cosines of angle differences): ∂a/∂q itself vanishes at q = 0.
    np.testing.assert_allclose(da, 0.0, atol=1e-9)


# -- linear analysis through structural_linear (unchanged) -----------------------------------
def test_natural_frequencies_are_a_direct_eigh_of_the_hand_matrices():
    s = multi_absorber_blade(**TWO)
    sig = np.linspace(0.0, 1.2, 61)
    got = sl.natural_frequencies(s, sig)
    assert got.shape == (61, 3)
    for i, sigma in enumerate(sig):
        m, k = _hand_lagrangian(TWO, sigma)
        w2 = scipy.linalg.eigh(k, m, eigvals_only=True)
        # ω² (a rounding-level ω² ~ 1e-17 of a rigid mode at σ = 0 is ω ~ 1e-9)
        _close(got[i] ** 2, w2, 1e-12)
        if sigma > 0:
            _close(got[i], np.sqrt(w2), 1e-12)
    # At rest the two absorbers and the blade's rigid swing with them carry no stiffness.
    assert np.count_nonzero(got[0] < 1e-12) == 2


def _det_scan_roots(kw, order, hi=20.0):
    """Speeds σ where det(K(σ) − n²σ²M) changes sign: a dense scan refined by Brent."""
    m, k0 = _hand_lagrangian(kw, 0.0)
    k1 = _hand_lagrangian(kw, 1.0)[1] - k0  # the hand-written V is affine in σ² by its form
    g = k1 - order**2 * m

    def det(sigma):
        return np.linalg.det(k0 + sigma**2 * g)

    grid = np.geomspace(1e-3, hi, 20001)
    vals = np.linalg.det(k0 + grid[:, None, None] ** 2 * g)
    idx = np.flatnonzero(np.sign(vals[:-1]) * np.sign(vals[1:]) < 0)
    return np.array([brentq(det, grid[i], grid[i + 1], xtol=1e-15) for i in idx])


def _schur_resonance(kw, order):
    """The closed form: K₀ = e₀e₀ᵀ has rank one, so det(K₀ + sG) = sᵐ(s det G + det G_nn)
    (G_nn: the absorber block, diagonal) has the single root s = −1/(G₀₀ − Σ G₀ᵢ²/Gᵢᵢ)."""
    m, k0 = _hand_lagrangian(kw, 0.0)
    g = _hand_lagrangian(kw, 1.0)[1] - k0 - order**2 * m
    schur = g[0, 0] - sum(g[0, i] ** 2 / g[i, i] for i in range(1, g.shape[0]))
    return np.array([math.sqrt(-1.0 / schur)]) if schur < 0 else np.array([])


@pytest.mark.parametrize("order", [3, 2, 4, 1.5])
def test_resonance_speeds_are_a_determinant_scan(order):
    s = multi_absorber_blade(**TWO)
    got = sl.resonance_speeds(s, order=order)
    want = _det_scan_roots(TWO, order)
    assert got.size == want.size == 1
    _close(got, want, 1e-12)
    _close(got, _schur_resonance(TWO, order), 1e-13)


def test_resonance_with_both_absorbers_below_the_order():
    # ñ₁, ñ₂ < n: each absorber's locked line lies under nσ.
    kw = dict(TWO, absorbers=[Absorber(0.012, 2.8), Absorber(0.02, 2.9, alpha=0.5)])
    got = sl.resonance_speeds(multi_absorber_blade(**kw))
    want = _det_scan_roots(kw, 3)
    assert got.size == want.size == 1
    _close(got, want, 1e-12)
    _close(got, _schur_resonance(kw, 3), 1e-13)


@pytest.mark.parametrize("tunings", [(2.97, 2.99), (2.99, 3.3), (2.6, 3.01)])
def test_no_resonance_where_the_schur_complement_is_positive(tunings):
    # Absorbers just under n can leave no resonance at all (the paper's band, Fig. 5);
    # the eigen-solve and the closed form agree on whether there is one, and where.
    kw = dict(TWO, absorbers=[Absorber(0.012, tunings[0]), Absorber(0.012, tunings[1])])
    got = sl.resonance_speeds(multi_absorber_blade(**kw))
    want = _schur_resonance(kw, 3)
    assert got.size == want.size == _det_scan_roots(kw, 3).size
    if got.size:
        _close(got, want, 1e-12)


def test_one_absorber_tuning_band_is_the_papers():
    for p in ONE_ABSORBER_SETS[:3]:
        fam = multi_absorber_tuning([Absorber(p.mass_ratio, p.tuning, p.alpha)], delta=p.delta,
                                    order=p.order)
        got, want = sl.no_resonance_band(fam), sl.no_resonance_band(paper_blade_tuning(p))
        assert len(got) == len(want)
        _close(np.array(got), np.array(want), 1e-12)


@pytest.mark.parametrize("which", [0, 1])
def test_tuning_band_of_one_of_two_absorbers(which):
    """The band in ñ_w (the other absorber fixed) against the closed-form count on a grid."""
    ab = [Absorber(0.012, 2.95), Absorber(0.012, 3.05, alpha=0.6)]
    band = sl.no_resonance_band(multi_absorber_tuning(ab, which=which, delta=0.67, order=3))
    assert band
    edges = np.array([e for b in band for e in b if math.isfinite(e)])
    for nt in np.linspace(0.02, 6.0, 600):
        if np.min(np.abs(edges - nt)) < 1e-6:
            continue
        tuned = list(ab)
        tuned[which] = Absorber(0.012, nt, alpha=ab[which].alpha)
        free = _schur_resonance(dict(absorbers=tuned, delta=0.67, order=3), 3).size == 0
        assert free == any(lo <= nt <= hi for lo, hi in band), nt


def _direct_response(kw, sigma, zeta):
    """(K − ω²M + iωC)⁻¹ e₀ with C = MΦ diag(2ζω)ΦᵀM from scipy's M-orthonormal modes."""
    m, k = _hand_lagrangian(kw, sigma)
    w = kw["order"] * sigma
    dyn = (k - w * w * m).astype(complex)
    if any(zeta):
        w2, phi = scipy.linalg.eigh(k, m)
        om = np.sqrt(np.clip(w2, 0.0, None))
        dyn += 1j * w * (m @ phi @ np.diag(2 * np.asarray(zeta) * om) @ phi.T @ m)
    f = np.zeros(len(kw["absorbers"]) + 1)
    f[0] = 1.0
    return np.linalg.solve(dyn, f)


@pytest.mark.parametrize("zeta", [(0.0, 0.0, 0.0), (0.01, 0.02, 0.005)])
def test_critical_force_per_absorber_is_a_direct_solve(zeta):
    s = multi_absorber_blade(**TWO, damping=zeta)
    res = sl.resonance_speeds(s)
    sig = np.linspace(0.2, 0.5, 301)
    if not any(zeta):  # away from the undamped resonances, where both are 0 or ∞
        sig = sig[np.min(np.abs(sig[:, None] / res[None, :] - 1.0), axis=1) > 0.01]
    got = sl.critical_force(s, sig)
    assert got.shape == (sig.size, 2)
    gaps = np.array([a.gap for a in TWO["absorbers"]])
    want = np.array([gaps / np.abs(_direct_response(TWO, x, zeta)[1:]) for x in sig])
    _close(got, want, 1e-10)  # measured: 2e-12 undamped (1 % from resonance), 2e-13 damped


# -- two identical absorbers -----------------------------------------------------------------
SAME = Absorber(0.012, 3.007, alpha=0.84)
PAIR = dict(absorbers=[SAME, SAME], delta=0.67, order=3)


def test_identical_absorbers_antisymmetric_mode_is_decoupled_from_the_blade():
    s = multi_absorber_blade(**PAIR)
    v = np.array([0.0, 1.0, -1.0])
    nt = SAME.tuning
    # (K − ñ²σ²M)v = 0 exactly: v is a mode at the locked-blade frequency ñσ, x ≡ 0 in it.
    for sigma in (0.1, 0.343, 1.5):
        k = s.stiffness(sigma)
        np.testing.assert_allclose((k - (nt * sigma) ** 2 * s.mass) @ v, 0.0, atol=1e-15)
    # The eigen-solver finds it; its shape is exact where its neighbour is not too close
    # (at small σ the in-phase mode approaches ñσ from below, and a near-double eigenvalue
    # mixes the eigenvectors by ε/gap).
    sig = np.linspace(0.1, 1.0, 91)
    w, phi = s.modes(sig)
    which = np.argmin(np.abs(w - nt * sig[:, None]), axis=1)
    _close(w[np.arange(sig.size), which], nt * sig, 1e-12)
    anti = phi[np.arange(sig.size), :, which]  # (σ, N)
    scale = np.max(np.abs(anti), axis=1)
    assert np.all(np.abs(anti[:, 0]) <= 1e-11 * scale)
    assert np.all(np.abs(anti[:, 1] + anti[:, 2]) <= 1e-11 * scale)
    # The blade force does not reach it: the forced response is symmetric, y₁ = y₂.
    z = sl.steady_state(s, sig)
    np.testing.assert_allclose(z[:, 1], z[:, 2], rtol=1e-12, atol=0)
    _, locked = sl.locked_frequencies(s, sig)
    _close(locked, np.stack([nt * sig] * 2, axis=1), 1e-13)


def test_identical_absorbers_symmetric_motion_is_one_absorber_of_the_summed_mass():
    s = multi_absorber_blade(**PAIR)
    p = Parameters(mass_ratio=2 * SAME.mass_ratio, tuning=SAME.tuning, alpha=SAME.alpha,
                   delta=0.67, order=3)
    one = paper_blade(p)
    # On y₁ = y₂ (z = T(x, y)) the Lagrangian is the paper's with μ = μ₁ + μ₂.
    t = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 1.0]])
    _close(t.T @ s.mass @ t, mass_matrix(p), 1e-15)
    for sigma in (0.0, 0.343, 2.0):
        _close(t.T @ s.stiffness(sigma) @ t, stiffness_matrix(p, sigma), 1e-15)
    # So the squared frequencies are the paper's two and the antisymmetric ñ²σ².
    sig = np.linspace(0.0, 1.0, 101)
    want = np.sort(np.concatenate([sl.natural_frequencies(one, sig) ** 2,
                                   (SAME.tuning * sig[:, None]) ** 2], axis=1), axis=1)
    _close(sl.natural_frequencies(s, sig) ** 2, want, 1e-13)
    for order in (3, 2, 4):
        _close(sl.resonance_speeds(s, order=order), sl.resonance_speeds(one, order=order), 1e-10)
    sig = np.linspace(0.2, 0.5, 50)
    z2, z1 = sl.steady_state(s, sig), sl.steady_state(one, sig)
    _close(z2[:, 0], z1[:, 0], 1e-9)
    _close(z2[:, 1], z1[:, 1], 1e-9)


# -- impact directions ------------------------------------------------------------------------
def _absolute_velocity(kw, v):
    """Sideways speed of each absorber mass, (α_j+γ_j)x' + γ_jy_j'."""
    d = kw["delta"]
    out = []
    for j, a in enumerate(kw["absorbers"]):
        g = (a.alpha + d) / a.tuning**2
        out.append((a.alpha + g) * v[0] + g * v[j + 1])
    return np.array(out)


@pytest.mark.parametrize("law", ["pivot", "paper"])
def test_impact_directions(law):
    rng = np.random.default_rng(11)
    s = multi_absorber_blade(**THREE, impact_law=law)
    minv = np.linalg.inv(s.mass)
    d = THREE["delta"]
    for i, st in enumerate(s.stops):
        u = np.asarray(st.direction)
        assert st.coordinate == i + 1 and u[i + 1] == 1.0 and st.law == law
        for _ in range(5):
            v = rng.normal(size=4)
            after = v - (1.0 + st.restitution) * v[i + 1] * u
            assert after[i + 1] == pytest.approx(-st.restitution * v[i + 1], rel=1e-14)
            w0, w1 = _absolute_velocity(THREE, v), _absolute_velocity(THREE, after)
            others = [j for j in range(3) if j != i]
            np.testing.assert_allclose(w1[others], w0[others], rtol=0, atol=1e-14)
            if law == "pivot":
                # Momentum about the blade pivot: p_x = (Mz')_0.
                assert (s.mass @ after)[0] == pytest.approx((s.mass @ v)[0], rel=1e-13)
                e1 = v - 2.0 * v[i + 1] * u
                assert 0.5 * e1 @ s.mass @ e1 == pytest.approx(0.5 * v @ s.mass @ v, rel=1e-13)
            else:
                # The paper's Eq. (4): angular momentum about the hub centre, (1+δ)x' +
                # Σ μ_j(α_j+γ_j+δ)w_j, is conserved.
                def hub(z):
                    return (1.0 + d) * z[0] + sum(
                        a.mass_ratio * (a.alpha + (a.alpha + d) / a.tuning**2 + d) * wj
                        for a, wj in zip(THREE["absorbers"], _absolute_velocity(THREE, z), strict=True))
                assert hub(after) == pytest.approx(hub(v), rel=1e-13)
        if law == "pivot":
            np.testing.assert_allclose(u, minv[:, i + 1] / minv[i + 1, i + 1], atol=1e-15)


# -- the structure itself ---------------------------------------------------------------------
def test_structure_fields():
    s = multi_absorber_blade(**TWO, force=0.01, damping=(0.01, 0.02, 0.03))
    assert s.ndof == 3 and s.names == ("x", "y1", "y2") and s.units == ("psi0",) * 3
    assert s.constrained == (1, 2) and s.free == (0,)
    assert [(st.lower, st.upper, st.restitution) for st in s.stops] == [
        (-0.8, 0.8, 0.7), (-1.3, 1.3, 0.9)]
    assert s.forcing.shape == (1.0, 0.0, 0.0) and s.forcing.amplitude == 0.01
    assert s.order == 3.0 and s.modal_damping == (0.01, 0.02, 0.03)
    assert s.attrs["n_absorbers"] == 2 and s.attrs["gap_2"] == 1.3
    assert s.attrs["gamma_1"] == pytest.approx((0.84 + 0.67) / 2.95**2, rel=1e-15)
    assert all(isinstance(v, str | int | float) for v in s.attrs.values())
    # A mapping per absorber (as a spec file gives it) builds the same structure.
    t = multi_absorber_blade([{"mass_ratio": 0.012, "tuning": 2.95, "gap": 0.8,
                               "restitution": 0.7},
                              {"mass_ratio": 0.018, "tuning": 3.08, "alpha": 0.6, "gap": 1.3,
                               "restitution": 0.9}], force=0.01, damping=(0.01, 0.02, 0.03))
    assert np.array_equal(t.mass, s.mass) and np.array_equal(t.stiffness1, s.stiffness1)
    assert t.stops == s.stops
    # A scalar damping ratio is given to every mode.
    assert multi_absorber_blade(**TWO, damping=0.02).modal_damping == (0.02,) * 3


def test_simulator_takes_one_absorber_and_several_only_through_the_k_constraint_engine():
    s = multi_absorber_blade(**TWO)
    _one(Parameters()).at(0.343)  # m = 1: the engine of today
    try:
        system = s.at(0.343)
    except ParameterError as err:
        # Until the k-constraint engine lands, Structure.at refuses, naming the field.
        assert err.field == "stops" and "exactly one" in str(err) and "2" in str(err)
    else:
        # Once it has landed, every absorber is one constraint with its stops and law.
        cons = system.constraints
        assert len(cons) == 2
        for c, st in zip(cons, s.stops, strict=True):
            assert np.flatnonzero(np.asarray(c.normal)).tolist() == [st.coordinate]
            assert (c.lower, c.upper, c.restitution) == (st.lower, st.upper, st.restitution)
            if c.direction is not None:
                np.testing.assert_allclose(c.direction, st.direction, rtol=0, atol=1e-15)


@pytest.mark.parametrize(("call", "field"), [
    (lambda: multi_absorber_blade([]), "absorbers"),
    (lambda: multi_absorber_blade(Absorber()), "absorbers"),
    (lambda: multi_absorber_blade([Absorber(), 3.0]), "absorbers[1]"),
    (lambda: multi_absorber_blade([Absorber(), {"mass_ratio": 0.0}]), "absorbers[1].mass_ratio"),
    (lambda: multi_absorber_blade([{"alpha": 1.0}]), "absorbers[0].alpha"),
    (lambda: multi_absorber_blade([{"tunning": 3.0}]), "absorbers[0]"),
    (lambda: multi_absorber_blade([{"gap": 0.0}]), "absorbers[0].gap"),
    (lambda: multi_absorber_blade([{}, {"mass_ratio": math.nan}]), "absorbers[1].mass_ratio"),
    (lambda: multi_absorber_blade([{"restitution": 1.2}]), "absorbers[0].restitution"),
    (lambda: multi_absorber_blade([{"tuning": 1e-7}]), "absorbers[0].tuning"),
    (lambda: multi_absorber_blade([Absorber()], delta=-1.0), "delta"),
    (lambda: multi_absorber_blade([Absorber()], order=0.0), "order"),
    (lambda: multi_absorber_blade([Absorber()], force=math.nan), "force"),
    (lambda: multi_absorber_blade([Absorber()], damping=(0.0, 0.0, 0.0)), "damping"),
    (lambda: multi_absorber_blade([Absorber()], damping=(0.0, 1.0)), "damping[1]"),
    (lambda: multi_absorber_blade([Absorber()], impact_law="newton"), "impact_law"),
    (lambda: multi_absorber_tuning([Absorber()], which=1), "which"),
    (lambda: multi_absorber_tuning([Absorber()], delta=-0.1), "delta"),
])
def test_bad_input_is_one_error_naming_the_field(call, field):
    with pytest.raises(ParameterError) as info:
        call()
    assert info.value.field == field
    assert str(info.value).startswith(f"{field} = ")
    assert "\n" not in str(info.value)
