"""Tests of the k-constraint engine (issue 11) against independent references.

The references: the plain solve_ivp simulator of ``_multistop_reference`` (checked here against
today's k = 1 engine first), separate k = 1 runs of uncoupled or symmetric subsystems, the
closed-form linear response (scipy.linalg.expm) and conservation laws. Tests that need the
k-constraint API are skipped until ``tunedimpact.Constraint`` exists.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from _multistop_reference import (
    ReferenceConstraint,
    ReferenceProblem,
    reference_simulate,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.linalg import block_diag, expm
from scipy.optimize import minimize_scalar

import tunedimpact
from tunedimpact import LinearSystem, Parameters, simulate

needs_engine = pytest.mark.skipif(not hasattr(tunedimpact, "Constraint"),
                                  reason="k-constraint engine not built yet")

FIG7 = Parameters(restitution=0.5, force=0.01, damping=0.01)
SIGMA7 = 0.17


# ---------------------------------------------------------------------------------------
# Helpers
# ---------------------------------------------------------------------------------------
def _engine_system(problem: ReferenceProblem) -> LinearSystem:
    """The k-constraint LinearSystem for the same equations as a reference problem."""
    cons = [tunedimpact.Constraint(c.normal, lower=c.lower, upper=c.upper,
                                   restitution=c.restitution, direction=c.direction)
            for c in problem.constraints]
    return LinearSystem(problem.mass, problem.damping, problem.stiffness, problem.force,
                        problem.omega, phase=problem.phase,
                        constant_force=problem.constant_force, constraints=cons,
                        force_phase=problem.force_phase)


def _settled_state(system: LinearSystem, n: int = 3000, back: float = 0.123):
    """A state on the attractor reached from rest, taken a little before the n-th impact
    (inside the stops, in free flight)."""
    run = simulate(system, initial_state=np.zeros(2 * system.ndof), max_impacts=n)
    assert run.sticking_intervals.shape[0] == 0
    t = run.t_final - back
    return t, run.trajectory([t])[0]


def _chain3(damping: float = 0.01):
    """Ground–k₁–m₁–k₂–m₂–k₃–m₃: M, C (Rayleigh, light), K."""
    m = np.diag([1.0, 0.3, 0.2])
    k1, k2, k3 = 1.0, 0.6, 0.4
    k = np.array([[k1 + k2, -k2, 0.0], [-k2, k2 + k3, -k3], [0.0, -k3, k3]])
    return m, damping * (m + k), k


def _kinetic(m, v):
    return 0.5 * np.einsum("...i,ij,...j->...", v, m, v)


def _energy(m, k, z, v):
    return _kinetic(m, v) + 0.5 * np.einsum("...i,ij,...j->...", z, k, z)


def _linear_response(problem: ReferenceProblem, t0, s0, times):
    """Exact unconstrained motion: homogeneous part by expm, forced part by the complex
    amplitude (K − ω²M + iωC) Z = F e^{i(φ + φ_i)} and the static K⁻¹F₀."""
    m, c, k = (np.asarray(a, float) for a in (problem.mass, problem.damping, problem.stiffness))
    n = m.shape[0]
    w = problem.omega
    phi = np.zeros(n) if problem.force_phase is None else np.asarray(problem.force_phase)
    f0 = np.zeros(n) if problem.constant_force is None else np.asarray(problem.constant_force)
    zc = np.linalg.solve(k - w * w * m + 1j * w * c,
                         np.asarray(problem.force) * np.exp(1j * (problem.phase + phi)))
    zs = np.linalg.solve(k, f0)

    def part(t):
        e = np.exp(1j * w * t)
        return np.concatenate([(zc * e).real + zs, (1j * w * zc * e).real])

    mi = np.linalg.inv(m)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-mi @ k, -mi @ c]])
    h0 = np.asarray(s0, float) - part(t0)
    return np.array([part(t) + expm(a * (t - t0)) @ h0 for t in times])


def _congruence(t, m, c, k, f):
    """The same system in coordinates z = T w: (TᵀMT, TᵀCT, TᵀKT, TᵀF)."""
    return t.T @ m @ t, t.T @ c @ t, t.T @ k @ t, t.T @ f


def _two_copies(sa: LinearSystem, sb: LinearSystem, phase_b: float, directions: bool):
    """Block-diagonal 4-DOF problem (x_a, y_a, x_b, y_b) with stops on y_a and y_b."""
    eye = np.eye(4)
    cons = [
        ReferenceConstraint(eye[1], sa.lower, sa.upper, sa.restitution,
                            np.r_[sa.direction, 0, 0] if directions else None),
        ReferenceConstraint(eye[3], sb.lower, sb.upper, sb.restitution,
                            np.r_[0, 0, sb.direction] if directions else None),
    ]
    return ReferenceProblem(
        block_diag(sa.mass, sb.mass), block_diag(sa.damping, sb.damping),
        block_diag(sa.stiffness, sb.stiffness), np.r_[sa.force, sb.force], sa.omega,
        0.0, np.array([0.0, 0.0, phase_b, phase_b]), None, tuple(cons))


def _stack(sa, sb):
    """(z_a, z_b, z'_a, z'_b) from two 2-DOF states."""
    return np.r_[sa[:2], sb[:2], sa[2:], sb[2:]]


# ---------------------------------------------------------------------------------------
# The reference itself, checked today against the k = 1 engine
# ---------------------------------------------------------------------------------------
def test_reference_matches_k1_engine_on_paper_case():
    sysm = LinearSystem.from_parameters(FIG7, SIGMA7)
    t0, s0 = _settled_state(sysm)
    ours = simulate(sysm, initial_state=s0, t0=t0, max_impacts=50)
    ref = reference_simulate(ReferenceProblem.from_system(sysm), t0, s0, 50)
    assert ours.n_impacts == ref.n_impacts == 50
    np.testing.assert_array_equal(ours.impact_stop, ref.side)
    np.testing.assert_allclose(ours.impact_time, ref.time, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours.impact_position, ref.position, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours.impact_velocity_before, ref.velocity_before, rtol=0,
                               atol=1e-9)
    np.testing.assert_allclose(ours.impact_velocity_after, ref.velocity_after, rtol=0,
                               atol=1e-9)


def test_reference_with_two_constraints_matches_two_separate_k1_runs():
    # Two uncoupled copies, different amplitudes and phases, each with the paper's law: the
    # reference's bookkeeping of several constraints against today's engine, run twice.
    sa = LinearSystem.from_parameters(FIG7, SIGMA7)
    sb = dataclasses.replace(LinearSystem.from_parameters(FIG7.replace(force=0.012), SIGMA7), phase=0.9)
    ta, _ = _settled_state(sa)
    tb, _ = _settled_state(sb)
    t0 = min(ta, tb)
    s0a = simulate(sa, initial_state=np.zeros(4), t_end=t0).final_state
    s0b = simulate(sb, initial_state=np.zeros(4), t_end=t0).final_state
    a = simulate(sa, initial_state=s0a, t0=t0, max_impacts=60)
    b = simulate(sb, initial_state=s0b, t0=t0, max_impacts=60)
    ref = reference_simulate(_two_copies(sa, sb, 0.9, directions=True), t0,
                             _stack(s0a, s0b), 60)
    times = np.r_[a.impact_time, b.impact_time]
    order = np.argsort(times, kind="stable")[:60]
    which = np.r_[np.zeros(60, int), np.ones(60, int)][order]
    np.testing.assert_array_equal(ref.constraint, which)
    np.testing.assert_allclose(ref.time, times[order], rtol=0, atol=1e-9)
    va = np.r_[a.impact_velocity_after, b.impact_velocity_after][order]
    got = np.where(which[:, None] == 0, ref.velocity_after[:, :2], ref.velocity_after[:, 2:])
    np.testing.assert_allclose(got, va, rtol=0, atol=1e-9)


def test_reference_non_coordinate_gap_matches_k1_engine_in_gap_coordinates():
    # Gap g = z₂ − z₃ between two masses. In w = (z₁, z₂ − z₃, z₃), i.e. z = T w, it is the
    # coordinate w₂, which today's engine can stop; its momentum-consistent direction is
    # T⁻¹ M⁻¹c/(cᵀM⁻¹c), so both describe the same motion.
    m, c, k = _chain3()
    f = np.array([0.25, 0.0, 0.05])
    tmat = np.array([[1.0, 0, 0], [0, 1, 1], [0, 0, 1]])
    mw, cw, kw, fw = _congruence(tmat, m, c, k, f)
    sw = LinearSystem(mw, cw, kw, fw, 0.8, stop=1, lower=-0.3, upper=0.3, restitution=0.7)
    prob = ReferenceProblem(m, c, k, f, 0.8, constraints=(
        ReferenceConstraint(np.array([0.0, 1.0, -1.0]), -0.3, 0.3, 0.7),))
    z0, v0 = np.zeros(3), np.array([0.2, 0.3, -0.2])
    tinv = np.linalg.inv(tmat)
    ours = simulate(sw, initial_state=np.r_[tinv @ z0, tinv @ v0], max_impacts=50)
    # A transient: its sensitivity amplifies the reference's local errors to ~1e-9 at
    # rtol = 1e-12 by the 50th impact, ~3e-10 at 1e-13.
    ref = reference_simulate(prob, 0.0, np.r_[z0, v0], 50, rtol=1e-13, atol=1e-13)
    np.testing.assert_array_equal(ours.impact_stop, ref.side)
    np.testing.assert_allclose(ours.impact_time, ref.time, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours.impact_position @ tmat.T, ref.position, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours.impact_velocity_after @ tmat.T, ref.velocity_after,
                               rtol=0, atol=1e-9)


def test_reference_apex_safeguard_catches_shallow_graze():
    # x'' + x = 0 with amplitude a against a stop 1e-9 below it: the two crossings are
    # ~1e-4 apart, well inside one DOP853 step, so only the apex event sees them.
    a, miss = 0.7, 1e-9
    prob = ReferenceProblem([[1.0]], [[0.0]], [[1.0]], [0.0], 1.3, constraints=(
        ReferenceConstraint(np.array([1.0]), -np.inf, a - miss, 0.9),))
    ref = reference_simulate(prob, 0.0, [0.0, a], 1, t_end=3.0)
    assert ref.n_impacts == 1
    assert abs(ref.time[0] - math.asin((a - miss) / a)) < 1e-9
    assert ref.position[0, 0] == a - miss


def test_closed_form_linear_response_matches_solve_ivp_and_k1_engine():
    # The k = 0 reference (expm + complex amplitude), with per-DOF phases and a constant force
    # against DOP853, and with a single phase against today's engine with unreachable stops.
    m, c, k = _chain3(0.02)
    f = np.array([0.3, -0.1, 0.2])
    prob = ReferenceProblem(m, c, k, f, 0.9, phase=0.4, force_phase=np.array([0.0, 1.0, 2.5]),
                            constant_force=np.array([0.05, 0.0, -0.02]))
    s0 = np.array([0.1, -0.2, 0.05, 0.0, 0.3, -0.1])
    tt = np.linspace(1.0, 40.0, 30)
    mi = np.linalg.inv(m)
    fc = f * np.cos(0.4 + prob.force_phase)
    fs = f * np.sin(0.4 + prob.force_phase)

    def rhs(t, s):
        acc = mi @ (fc * np.cos(0.9 * t) - fs * np.sin(0.9 * t) + prob.constant_force
                    - c @ s[3:] - k @ s[:3])
        return np.r_[s[3:], acc]

    sol = solve_ivp(rhs, (1.0, 40.0), s0, method="DOP853", rtol=1e-13, atol=1e-14, t_eval=tt)
    np.testing.assert_allclose(_linear_response(prob, 1.0, s0, tt), sol.y.T, rtol=0,
                               atol=1e-10)
    sysm = LinearSystem(m, c, k, f, 0.9, phase=0.4, stop=0, lower=-1e6, upper=1e6)
    run = simulate(sysm, initial_state=s0, t0=1.0, t_end=40.0)
    assert run.n_impacts == 0
    one_phase = ReferenceProblem(m, c, k, f, 0.9, phase=0.4)
    np.testing.assert_allclose(run.trajectory(tt), _linear_response(one_phase, 1.0, s0, tt),
                               rtol=0, atol=1e-10)


# ---------------------------------------------------------------------------------------
# k = 1 through the new API
# ---------------------------------------------------------------------------------------
@needs_engine
def test_single_constraint_equals_shorthand():
    sysm = LinearSystem.from_parameters(FIG7, SIGMA7)
    assert sysm.n_constraints == 1
    (con,) = sysm.constraints
    np.testing.assert_array_equal(con.normal, [0.0, 1.0])
    explicit = _engine_system(ReferenceProblem.from_system(sysm))
    t0, s0 = _settled_state(sysm)
    a = simulate(sysm, initial_state=s0, t0=t0, max_impacts=200)
    b = simulate(explicit, initial_state=s0, t0=t0, max_impacts=200)
    np.testing.assert_allclose(b.impact_time, a.impact_time, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.impact_velocity_after, a.impact_velocity_after, rtol=0,
                               atol=1e-12)
    assert np.all(b.impact_constraint == 0)


# ---------------------------------------------------------------------------------------
# Two uncoupled copies of the paper's system = the two separate k = 1 runs
# ---------------------------------------------------------------------------------------
@needs_engine
@pytest.mark.parametrize("law", ["paper", "pivot"])
def test_two_uncoupled_copies_equal_separate_runs(law):
    # Different amplitudes and phases: the two copies never impact together. The paper's law
    # is passed as explicit directions, the pivot law is the default momentum-consistent one.
    pa = FIG7.replace(impact_law=law)
    sa = LinearSystem.from_parameters(pa, SIGMA7)
    sb = dataclasses.replace(LinearSystem.from_parameters(pa.replace(force=0.012), SIGMA7), phase=0.9)
    prob = _two_copies(sa, sb, 0.9, directions=(law == "paper"))
    big = _engine_system(prob)
    assert big.n_constraints == 2
    ta, _ = _settled_state(sa)
    tb, _ = _settled_state(sb)
    t0 = min(ta, tb)
    s0a = simulate(sa, initial_state=np.zeros(4), t_end=t0).final_state
    s0b = simulate(sb, initial_state=np.zeros(4), t_end=t0).final_state
    n = 300
    run = simulate(big, initial_state=_stack(s0a, s0b), t0=t0, max_impacts=n)
    a = simulate(sa, initial_state=s0a, t0=t0, max_impacts=n)
    b = simulate(sb, initial_state=s0b, t0=t0, max_impacts=n)
    assert run.n_impacts == n
    assert run.impact_time[-1] < min(a.impact_time[-1], b.impact_time[-1])
    # Design check: never simultaneous.
    assert np.min(np.abs(a.impact_time[:, None] - b.impact_time[None, :])) > 1e-3

    times = np.r_[a.impact_time, b.impact_time]
    order = np.argsort(times, kind="stable")[:n]
    which = np.r_[np.zeros(n, int), np.ones(n, int)][order]
    np.testing.assert_array_equal(run.impact_constraint, which)
    np.testing.assert_allclose(run.impact_time, times[order], rtol=0, atol=1e-10)
    np.testing.assert_array_equal(run.impact_stop,
                                  np.r_[a.impact_stop, b.impact_stop][order])
    # The impacting copy's state from its own log, the other copy's from its own trajectory.
    t = run.impact_time
    ia, ib = which == 0, which == 1
    own = {"position": np.r_[a.impact_position, b.impact_position][order],
           "velocity_before": np.r_[a.impact_velocity_before, b.impact_velocity_before][order],
           "velocity_after": np.r_[a.impact_velocity_after, b.impact_velocity_after][order]}
    other_b = b.trajectory(t[ia])
    other_a = a.trajectory(t[ib])
    for name, col in (("position", slice(0, 2)), ("velocity_before", slice(2, 4)),
                      ("velocity_after", slice(2, 4))):
        got = getattr(run, f"impact_{name}")
        np.testing.assert_allclose(got[ia, :2], own[name][ia], rtol=0, atol=1e-10)
        np.testing.assert_allclose(got[ib, 2:], own[name][ib], rtol=0, atol=1e-10)
        np.testing.assert_allclose(got[ia, 2:], other_b[:, col], rtol=0, atol=1e-10)
        np.testing.assert_allclose(got[ib, :2], other_a[:, col], rtol=0, atol=1e-10)
    # And the dense trajectory, at times away from impacts.
    grid = np.linspace(t0, t[-1], 4001)[1:-1]
    tr = run.trajectory(grid)
    np.testing.assert_allclose(_stack(a.trajectory(grid).T, b.trajectory(grid).T).T, tr,
                               rtol=0, atol=1e-9)


@needs_engine
def test_two_identical_copies_impact_simultaneously_as_separate_runs():
    # Identical copies from identical states hit their stops at the same instants. The two
    # constraints are M-orthogonal (c₁ᵀM⁻¹c₂ = 0), so the simultaneous law must give the single
    # run of one copy, and equal the two sequential impacts in either order.
    pa = FIG7.replace(impact_law="pivot")
    sa = LinearSystem.from_parameters(pa, SIGMA7)
    prob = _two_copies(sa, sa, 0.0, directions=False)
    big = _engine_system(prob)
    t0, s0 = _settled_state(sa)
    n = 300
    run = simulate(big, initial_state=_stack(s0, s0), t0=t0, max_impacts=n)
    one = simulate(sa, initial_state=s0, t0=t0, max_impacts=n // 2)
    assert run.n_impacts == n
    t = run.impact_time
    np.testing.assert_array_equal(t[0::2], t[1::2])
    assert np.all(np.sort(run.impact_constraint.reshape(-1, 2), axis=1) == [0, 1])
    np.testing.assert_allclose(t[0::2], one.impact_time, rtol=0, atol=1e-10)
    for name in ("position", "velocity_before", "velocity_after"):
        got = getattr(run, f"impact_{name}")[0::2]
        want = getattr(one, f"impact_{name}")
        np.testing.assert_allclose(got[:, :2], want, rtol=0, atol=1e-10)
        np.testing.assert_allclose(got[:, 2:], want, rtol=0, atol=1e-10)
        # Both rows of a simultaneous impact carry the combined states.
        np.testing.assert_array_equal(getattr(run, f"impact_{name}")[1::2], got)
    # Sequential single impacts, in either order, from the logged state before.
    cs = [np.asarray(q.normal) for q in big.constraints]
    mi = np.linalg.inv(big.mass)
    us = [mi @ c / (c @ mi @ c) for c in cs]
    e = sa.restitution

    def single(v, i):
        return v - (1 + e) * (v @ cs[i])[:, None] * us[i][None, :]

    vb = run.impact_velocity_before[0::2]
    va = run.impact_velocity_after[0::2]
    np.testing.assert_allclose(single(single(vb, 0), 1), va, rtol=0, atol=1e-13)
    np.testing.assert_allclose(single(single(vb, 1), 0), va, rtol=0, atol=1e-13)


# ---------------------------------------------------------------------------------------
# Simultaneous impacts of coupled constraints (c₁ᵀM⁻¹c₂ ≠ 0): the symmetric reduction
# ---------------------------------------------------------------------------------------
def _symmetric_problem(e):
    """Side masses m, centre mass M₀ (forced), gaps z₁ − z₂ and z₃ − z₂ in [−0.4, 0.4]."""
    ms, m0, ks, k0 = 0.3, 1.0, 0.5, 1.0
    m = np.diag([ms, m0, ms])
    k = np.array([[ks, -ks, 0.0], [-ks, k0 + 2 * ks, -ks], [0.0, -ks, ks]])
    c = 0.01 * (m + k)
    cons = (ReferenceConstraint(np.array([1.0, -1.0, 0.0]), -0.4, 0.4, e),
            ReferenceConstraint(np.array([0.0, -1.0, 1.0]), -0.4, 0.4, e))
    # ω, f chosen so that the first 30 impacts from the state below are insensitive (a 1e-13
    # change of the initial state moves them by ≤ 1e-11) and rebound fast (≥ 0.14).
    return ReferenceProblem(m, c, k, np.array([0.0, 0.6, 0.0]), 1.4, constraints=cons)


@needs_engine
@pytest.mark.parametrize("e", [0.7, 1.0])
def test_symmetric_coupled_simultaneous_impacts_follow_the_reduced_system(e):
    # In the symmetric subspace z₁ = z₃ both gaps are equal, every impact is simultaneous and
    # the unique LCP solution has both impulses active with v⁺ = −e v⁻ on both gaps: exactly
    # the k = 1 impact of the reduced 2-DOF system in q = (z₁ − z₂, z₂) with its own
    # momentum-consistent law (z = T q, T = [[1, 1], [0, 1], [1, 1]]), which today's engine
    # runs. Sequential impacts would give a different, order-dependent answer here.
    prob = _symmetric_problem(e)
    big = _engine_system(prob)
    tmat = np.array([[1.0, 1.0], [0.0, 1.0], [1.0, 1.0]])
    mq, cq, kq, fq = _congruence(tmat, prob.mass, prob.damping, prob.stiffness, prob.force)
    red = LinearSystem(mq, cq, kq, fq, prob.omega, stop=0, lower=-0.4, upper=0.4,
                       restitution=e)
    q0 = np.array([0.0, 0.1, 0.2, -0.1])
    s0 = np.r_[tmat @ q0[:2], tmat @ q0[2:]]
    n = 60
    run = simulate(big, initial_state=s0, max_impacts=n, t_end=300.0)
    one = simulate(red, initial_state=q0, max_impacts=n // 2, t_end=300.0)
    assert one.n_impacts == n // 2 and one.sticking_intervals.shape[0] == 0
    assert run.n_impacts == n
    t = run.impact_time
    np.testing.assert_array_equal(t[0::2], t[1::2])
    np.testing.assert_allclose(t[0::2], one.impact_time, rtol=0, atol=1e-10)
    np.testing.assert_allclose(run.impact_velocity_after[0::2], one.impact_velocity_after @ tmat.T,
                               rtol=0, atol=1e-10)
    # Kinetic energy across each combined impact: kept at e = 1, lost otherwise.
    kb = _kinetic(prob.mass, run.impact_velocity_before)
    ka = _kinetic(prob.mass, run.impact_velocity_after)
    if e == 1.0:
        np.testing.assert_allclose(ka, kb, rtol=1e-12)
    else:
        assert np.all(ka < kb)


# ---------------------------------------------------------------------------------------
# A 3-DOF system with two constraints against the solve_ivp reference
# ---------------------------------------------------------------------------------------
def _three_dof_two_constraints():
    m, c, k = _chain3(0.01)
    cons = (ReferenceConstraint(np.array([0.0, 1.0, -1.0]), -0.3, 0.3, 0.7),
            ReferenceConstraint(np.array([1.0, 0.0, 0.0]), -np.inf, 0.4, 0.6))
    return ReferenceProblem(m, c, k, np.array([0.25, 0.0, 0.05]), 0.5,
                            force_phase=np.array([0.0, 0.0, 0.5]), constraints=cons)


@needs_engine
def test_three_dof_two_constraints_match_reference():
    prob = _three_dof_two_constraints()
    s0 = np.array([0.0, 0.0, 0.0, 0.2, 0.3, -0.2])
    # rtol = 1e-13: this transient amplifies the reference's own errors to ~2e-10 at 1e-12.
    ref = reference_simulate(prob, 0.0, s0, 50, rtol=1e-13, atol=1e-13)
    assert set(ref.constraint) == {0, 1}  # both constraints take part
    run = simulate(_engine_system(prob), initial_state=s0, max_impacts=50)
    assert run.n_impacts == 50
    np.testing.assert_array_equal(run.impact_constraint, ref.constraint)
    np.testing.assert_array_equal(run.impact_stop, ref.side)
    np.testing.assert_allclose(run.impact_time, ref.time, rtol=0, atol=1e-8)
    np.testing.assert_allclose(run.impact_position, ref.position, rtol=0, atol=1e-8)
    np.testing.assert_allclose(run.impact_velocity_before, ref.velocity_before, rtol=0,
                               atol=1e-8)
    np.testing.assert_allclose(run.impact_velocity_after, ref.velocity_after, rtol=0, atol=1e-8)


# ---------------------------------------------------------------------------------------
# Energy: e = 1, momentum-consistent law, no damping, no forcing
# ---------------------------------------------------------------------------------------
@needs_engine
def test_energy_conserved_elastic_two_constraints_1e5_impacts():
    m, _, k = _chain3(0.0)
    cons = (ReferenceConstraint(np.array([0.0, 1.0, -1.0]), -0.3, 0.3, 1.0),
            ReferenceConstraint(np.array([1.0, 0.0, 0.0]), -0.4, 0.4, 1.0))
    prob = ReferenceProblem(m, 0 * m, k, np.zeros(3), 1.0, constraints=cons)
    s0 = np.array([0.0, 0.0, 0.0, 0.3, 0.5, -0.4])
    n = 100_000
    run = simulate(_engine_system(prob), initial_state=s0, max_impacts=n, stick_velocity=0.0)
    assert run.n_impacts == n
    assert set(np.unique(run.impact_constraint)) == {0, 1}
    e0 = _energy(m, k, s0[:3], s0[3:])
    for v in (run.impact_velocity_before, run.impact_velocity_after):
        assert np.max(np.abs(_energy(m, k, run.impact_position, v) - e0)) < 1e-10 * e0
    tt = np.linspace(run.t0, run.t_final, 2001)
    s = run.trajectory(tt)
    assert np.max(np.abs(_energy(m, k, s[:, :3], s[:, 3:]) - e0)) < 1e-10 * e0


# ---------------------------------------------------------------------------------------
# No missed impact: random systems with k = 1…4 constraints, checked densely
# ---------------------------------------------------------------------------------------
def _random_problem(rng, k):
    n = int(rng.integers(max(2, k), 5))
    a = rng.normal(size=(n, n))
    m = a @ a.T / n + 0.5 * np.eye(n)
    b = rng.normal(size=(n, n))
    kk = b @ b.T / n + 0.3 * np.eye(n)
    c = rng.uniform(0, 0.03) * m + rng.uniform(0, 0.03) * kk
    cons = []
    for _ in range(k):
        if rng.random() < 0.3:
            normal = np.eye(n)[rng.integers(n)]
        else:
            normal = rng.normal(size=n)
            normal /= np.linalg.norm(normal)
        lo, hi = -rng.uniform(0.2, 1.0), rng.uniform(0.2, 1.0)
        side = rng.random()
        if side < 0.2:
            lo = -np.inf
        elif side < 0.4:
            hi = np.inf
        cons.append(ReferenceConstraint(normal, lo, hi, float(rng.uniform(0.0, 1.0))))
    return ReferenceProblem(m, c, kk, rng.normal(size=n) * rng.uniform(0.0, 1.0),
                            float(rng.uniform(0.4, 2.0)), phase=float(rng.uniform(0, 6.3)),
                            force_phase=rng.uniform(0, 2 * np.pi, n), constraints=tuple(cons))


def _bound_excess(run, normal, lo, hi, times):
    g = run.trajectory(times)[:, : len(normal)] @ normal
    return np.maximum(g - hi, lo - g)


@needs_engine
@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(k=st.integers(1, 4), seed=st.integers(0, 2**32 - 1))
def test_no_missed_impacts_random_systems(k, seed):
    rng = np.random.default_rng(seed)
    prob = _random_problem(rng, k)
    n = prob.ndof
    s0 = np.r_[np.zeros(n), rng.normal(size=n) * 0.7]
    sysm = _engine_system(prob)
    run = simulate(sysm, initial_state=s0, max_impacts=60, t_end=150.0)
    assert run.status.successful
    normals = np.array([np.asarray(q.normal, float) for q in prob.constraints])
    lows = np.array([q.lower for q in prob.constraints])
    ups = np.array([q.upper for q in prob.constraints])
    # Every logged impact is on its bound, approaching before and not penetrating after, and
    # (momentum-consistent law, e ≤ 1) loses kinetic energy or keeps it.
    kb = _kinetic(prob.mass, run.impact_velocity_before)
    ka = _kinetic(prob.mass, run.impact_velocity_after)
    assert np.all(ka <= kb * (1 + 1e-12) + 1e-15)
    for r in range(run.n_impacts):
        i, side = int(run.impact_constraint[r]), int(run.impact_stop[r])
        bound = ups[i] if side == 1 else lows[i]
        assert math.isfinite(bound)
        assert abs(normals[i] @ run.impact_position[r] - bound) <= 1e-9 * max(1.0, abs(bound))
        assert side * (normals[i] @ run.impact_velocity_before[r]) >= -1e-9
        assert side * (normals[i] @ run.impact_velocity_after[r]) <= 1e-9
    # Densely inside everywhere, and at every sampled near-maximum of a gap refined on the
    # exact trajectory (a graze hides between samples).
    tt = np.linspace(run.t0, run.t_final, 20001)
    g = run.trajectory(tt)[:, :n] @ normals.T
    excess = np.maximum(g - ups, lows - g)
    assert np.max(excess) <= 1e-9
    for i in range(k):
        x = excess[:, i]
        peaks = np.flatnonzero((x[1:-1] >= x[:-2]) & (x[1:-1] >= x[2:]) & (x[1:-1] > -1e-3)) + 1
        for j in peaks[:20]:
            res = minimize_scalar(
                lambda t, i=i: -_bound_excess(run, normals[i], lows[i], ups[i], [t])[0],
                bounds=(tt[j - 1], tt[j + 1]), method="bounded", options={"xatol": 1e-13})
            assert -res.fun <= 1e-9


# ---------------------------------------------------------------------------------------
# k = 0: no constraints is the linear response
# ---------------------------------------------------------------------------------------
@needs_engine
def test_no_constraints_is_the_linear_response():
    m, c, k = _chain3(0.02)
    prob = ReferenceProblem(m, c, k, np.array([0.3, -0.1, 0.2]), 0.9, phase=0.4,
                            force_phase=np.array([0.0, 1.0, 2.5]),
                            constant_force=np.array([0.05, 0.0, -0.02]))
    sysm = _engine_system(prob)
    assert sysm.n_constraints == 0
    s0 = np.array([0.1, -0.2, 0.05, 0.0, 0.3, -0.1])
    run = simulate(sysm, initial_state=s0, t0=1.0, t_end=60.0)
    assert run.n_impacts == 0 and run.t_final == 60.0
    tt = np.linspace(1.0, 60.0, 50)
    np.testing.assert_allclose(run.trajectory(tt), _linear_response(prob, 1.0, s0, tt),
                               rtol=0, atol=1e-10)
