"""Partial sticking, held motions on demand and the simultaneous-impact law (issue 11).

What ``test_multistop.py`` does not cover: runs in which some constraints are held while
others fly or impact (against separate k = 1 runs of uncoupled copies, and against a slow
solve_ivp reference of a held non-coordinate gap written here), the held motions being built
only for the sets that occur (k = 24), and the Newton-type LCP impact law through the
kernel's own helpers (``_lcp``, ``_impact_set``): sequential equivalence for M-orthogonal
constraints, complementarity against brute-force enumeration, and the energy balance.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import itertools
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import block_diag, null_space

from tunedimpact import Constraint, LinearSystem, Parameters, simulate
from tunedimpact.engine.simulate import HybridModel, _impact_set, _lcp

SIGMA = 0.3  # with f = 0.1-0.2 the absorber of the paper's blade sticks at its stops


# ---------------------------------------------------------------------------------------
# Helpers
# ---------------------------------------------------------------------------------------
def _copy(e: float, f: float, phase: float) -> LinearSystem:
    p = Parameters(restitution=e, force=f, damping=0.01, impact_law="pivot")
    return dataclasses.replace(LinearSystem.from_parameters(p, SIGMA), phase=phase)


def _two_copies(sa: LinearSystem, sb: LinearSystem) -> LinearSystem:
    """(x_a, y_a, x_b, y_b): block-diagonal, stops on y_a and y_b (default momentum law)."""
    eye = np.eye(4)
    cons = [Constraint(eye[1], sa.lower, sa.upper, sa.restitution),
            Constraint(eye[3], sb.lower, sb.upper, sb.restitution)]
    return LinearSystem(block_diag(sa.mass, sb.mass), block_diag(sa.damping, sb.damping),
                        block_diag(sa.stiffness, sb.stiffness), np.r_[sa.force, sb.force],
                        sa.omega, constraints=cons,
                        force_phase=np.array([sa.phase, sa.phase, sb.phase, sb.phase]))


def _stack(a, b):
    return np.r_[a[:2], b[:2], a[2:], b[2:]]


def _held_intervals(sim, col: int) -> np.ndarray:
    """Maximal intervals (start, end, side) in which constraint ``col`` is held (from
    ``segment_modes``; consecutive segments held at the same side are one interval)."""
    modes = sim.segment_modes[:, col]
    ends = np.append(sim.segment_time, sim.t_final)
    out, start, side = [], None, 0
    for i, m in enumerate(modes):
        if m != side:
            if side != 0:
                out.append((start, ends[i], side))
            start, side = ends[i], int(m)
    if side != 0:
        out.append((start, ends[-1], side))
    return np.array(out, dtype=float).reshape(-1, 3)


def _held_at(intervals: np.ndarray, t: np.ndarray) -> np.ndarray:
    """True where t lies strictly inside one of the intervals."""
    return np.array([np.any((intervals[:, 0] < x) & (x < intervals[:, 1])) for x in t],
                    dtype=bool)


def _kinetic(m, v):
    return 0.5 * np.einsum("...i,ij,...j->...", v, m, v)


def _key(modes) -> tuple[int, int]:
    mask = up = 0
    for i, m in enumerate(modes):
        if m:
            mask |= 1 << i
            up |= (1 << i) if m == 1 else 0
    return mask, up


# ---------------------------------------------------------------------------------------
# Partial sticking: two uncoupled copies = the two separate k = 1 runs
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("e, t_end", [(0.0, 400.0), (0.3, 60.0)])
def test_partial_sticking_two_copies_equal_separate_runs(e, t_end):
    # Copy a at f = 0.2, copy b at f = 0.15 with another phase: each sticks at its stops on
    # its own schedule, so the 4-DOF run holds one, the other or both, and impacts of one
    # copy happen while the other is held.
    sa, sb = _copy(e, 0.2, 0.0), _copy(e, 0.15, 0.9)
    big = _two_copies(sa, sb)
    s0a, s0b = np.array([0.0, 0.5, 0.0, 0.0]), np.array([0.1, -0.3, 0.0, 0.2])
    run = simulate(big, initial_state=_stack(s0a, s0b), t_end=t_end, max_impacts=10**6)
    a = simulate(sa, initial_state=s0a, t_end=t_end, max_impacts=10**6)
    b = simulate(sb, initial_state=s0b, t_end=t_end, max_impacts=10**6)
    assert run.status.name == a.status.name == b.status.name == "T_END"
    assert a.sticking_intervals.shape[0] >= 10 and b.sticking_intervals.shape[0] >= 10
    assert run.n_impacts == a.n_impacts + b.n_impacts > 200

    times = np.r_[a.impact_time, b.impact_time]
    order = np.argsort(times, kind="stable")
    which = np.r_[np.zeros(a.n_impacts, int), np.ones(b.n_impacts, int)][order]
    np.testing.assert_array_equal(run.impact_constraint, which)
    np.testing.assert_array_equal(run.impact_stop, np.r_[a.impact_stop, b.impact_stop][order])
    vb = np.r_[a.impact_velocity_before[:, 1], b.impact_velocity_before[:, 1]][order]
    dt = np.abs(run.impact_time - times[order])
    if e == 0.0:
        # Every impact sticks or departs at once: all of them are well conditioned.
        well = np.ones(run.n_impacts, bool)
    else:
        # The tail of a chatter sequence (approach speeds down to stick_velocity = 1e-6) is
        # placed only to round-off/|v|: the 2- and 4-DOF flights differ by ~1e-16, which
        # moves those impacts by ~1e-7. The holds they end in are released at the same
        # instants (below), so nothing of it is carried on.
        well = np.abs(vb) >= 1e-3
        assert np.max(dt * np.abs(vb)) < 1e-11
    assert well.sum() > 150
    np.testing.assert_allclose(run.impact_time[well], times[order][well], rtol=0, atol=1e-9)
    own = {name: np.r_[getattr(a, f"impact_{name}"), getattr(b, f"impact_{name}")][order]
           for name in ("position", "velocity_before", "velocity_after")}
    ia, ib = (which == 0) & well, (which == 1) & well
    other_b = b.trajectory(run.impact_time[ia])
    other_a = a.trajectory(run.impact_time[ib])
    for name, col in (("position", slice(0, 2)), ("velocity_before", slice(2, 4)),
                      ("velocity_after", slice(2, 4))):
        got = getattr(run, f"impact_{name}")
        np.testing.assert_allclose(got[ia, :2], own[name][ia], rtol=0, atol=1e-9)
        np.testing.assert_allclose(got[ib, 2:], own[name][ib], rtol=0, atol=1e-9)
        np.testing.assert_allclose(got[ia, 2:], other_b[:, col], rtol=0, atol=1e-9)
        np.testing.assert_allclose(got[ib, :2], other_a[:, col], rtol=0, atol=1e-9)

    # Per constraint, the held intervals are the single runs' ones.
    for col, single in ((0, a), (1, b)):
        mine, theirs = _held_intervals(run, col), _held_intervals(single, 0)
        assert mine.shape == theirs.shape and mine.shape[0] >= 10
        np.testing.assert_array_equal(mine[:, 2], theirs[:, 2])
        np.testing.assert_allclose(mine[:, 1], theirs[:, 1], rtol=0, atol=1e-9)  # releases
        starts = np.searchsorted(single.impact_time, theirs[:, 0])
        hit = starts < single.n_impacts
        hit[hit] = single.impact_time[starts[hit]] == theirs[hit, 0]
        v_start = np.where(hit, np.abs(single.impact_velocity_before[
            np.minimum(starts, single.n_impacts - 1), 1]), 1.0)
        tol = 1e-9 if e == 0.0 else np.maximum(1e-9, 1e-11 / v_start)
        assert np.all(np.abs(mine[:, 0] - theirs[:, 0]) <= tol)

    # A free constraint impacts while the other is held (by the single runs' own account),
    # and both are held at once at times.
    held_a, held_b = _held_intervals(a, 0), _held_intervals(b, 0)
    while_held = (np.count_nonzero(_held_at(held_b, a.impact_time))
                  + np.count_nonzero(_held_at(held_a, b.impact_time)))
    assert while_held >= 20
    modes = run.segment_modes
    assert np.any(np.all(modes != 0, axis=1))
    # The dense trajectory of the big run is the two single ones, held pieces included.
    grid = np.linspace(0.0, t_end, 3001)[1:-1]
    np.testing.assert_allclose(run.trajectory(grid),
                               _stack(a.trajectory(grid).T, b.trajectory(grid).T).T,
                               rtol=0, atol=1e-8 if e else 1e-9)


# ---------------------------------------------------------------------------------------
# Coupled constraints held together: the symmetric reduction
# ---------------------------------------------------------------------------------------
def _symmetric_sticking(e):
    """Side masses 0.3, centre mass 1 (forced hard enough to stick), gaps z₁ − z₂ and
    z₃ − z₂ in [−0.4, 0.4]: coupled (c₁ᵀM⁻¹c₂ ≠ 0). In the subspace z₁ = z₃ both gaps are
    one, and the motion is the k = 1 motion of q = (z₁ − z₂, z₂), z = T q."""
    m = np.diag([0.3, 1.0, 0.3])
    k = np.array([[0.5, -0.5, 0.0], [-0.5, 2.0, -0.5], [0.0, -0.5, 0.5]])
    c = 0.01 * (m + k)
    f, omega = np.array([0.0, 1.2, 0.0]), 0.7
    cons = [Constraint([1.0, -1.0, 0.0], -0.4, 0.4, restitution=e),
            Constraint([0.0, -1.0, 1.0], -0.4, 0.4, restitution=e)]
    big = LinearSystem(m, c, k, f, omega, constraints=cons)
    tmat = np.array([[1.0, 1.0], [0.0, 1.0], [1.0, 1.0]])
    red = LinearSystem(tmat.T @ m @ tmat, tmat.T @ c @ tmat, tmat.T @ k @ tmat, tmat.T @ f,
                       omega, stop=0, lower=-0.4, upper=0.4, restitution=e)
    return big, red, tmat


# e = 0.3 once failed: the two crossings of a slow symmetric approach fell 2.4e-11 apart
# (beyond the time tolerance), and a held gap lifted off by the other's impulse at a speed
# below stick_velocity started a chatter that swapped the two forever. Gaps on a stop and
# moving into it now impact together, and a slow lift-off stays held if the forces hold it.
@pytest.mark.parametrize("e", [0.0, 0.3])
def test_coupled_constraints_stick_and_release_together(e):
    # Every impact is simultaneous on both (coupled) gaps, the LCP makes them stick together
    # (the multi-constraint plastic impact and held set of two non-coordinate normals) and
    # both multipliers vanish at the same instant: the reduced k = 1 run, holds included.
    big, red, tmat = _symmetric_sticking(e)
    q0 = np.array([0.0, 0.1, 0.2, -0.1])
    s0 = np.r_[tmat @ q0[:2], tmat @ q0[2:]]
    t_end = 150.0
    one = simulate(red, initial_state=q0, t_end=t_end, max_impacts=10**5)
    run = simulate(big, initial_state=s0, t_end=t_end, max_impacts=20 * one.n_impacts)
    assert one.status.name == "T_END" and one.sticking_intervals.shape[0] >= 20
    assert run.status.name == "T_END"
    # Held together or not at all.
    modes = run.segment_modes
    assert np.all(modes[:, 0] == modes[:, 1])
    want = _held_intervals(one, 0)
    for col in (0, 1):
        got = _held_intervals(run, col)
        assert got.shape == want.shape
        np.testing.assert_array_equal(got[:, 2], want[:, 2])
        np.testing.assert_allclose(got[:, 1], want[:, 1], rtol=0, atol=1e-9)
        if e == 0.0:
            np.testing.assert_allclose(got[:, 0], want[:, 0], rtol=0, atol=1e-9)
    if e == 0.0:
        assert run.n_impacts == 2 * one.n_impacts
        np.testing.assert_array_equal(run.impact_time[0::2], run.impact_time[1::2])
        np.testing.assert_allclose(run.impact_time[0::2], one.impact_time, rtol=0, atol=1e-9)
        np.testing.assert_allclose(run.impact_velocity_after[0::2],
                                   one.impact_velocity_after @ tmat.T, rtol=0, atol=1e-9)
    tt = np.linspace(0.0, t_end, 3001)[1:-1]
    np.testing.assert_allclose(run.trajectory(tt)[:, :3], one.trajectory(tt)[:, :2] @ tmat.T,
                               rtol=0, atol=1e-8)


# ---------------------------------------------------------------------------------------
# Held motions are built on demand, only for the sets met
# ---------------------------------------------------------------------------------------
def _allowed_keys(run) -> set:
    """Held sets a run may have had to build: those it was in, and at each impact instant
    the modes just before or just after it with some of the constraints impacting then
    added at their stops (a sticking test looks a set up even where the stop then does not
    hold, and held constraints that lift off in the impact leave it first)."""
    modes = run.segment_modes
    keys = {_key(r) for r in np.unique(modes, axis=0) if np.any(r)}
    before = np.maximum(np.searchsorted(run.segment_time, run.impact_time, "left") - 1, 0)
    after = np.maximum(np.searchsorted(run.segment_time, run.impact_time, "right") - 1, 0)
    for r in range(run.n_impacts):
        now = np.flatnonzero(run.impact_time == run.impact_time[r])
        for base in (modes[before[r]], modes[after[r]]):
            for size in range(1, len(now) + 1):
                for sub in itertools.combinations(now, size):
                    m = base.copy()
                    m[run.impact_constraint[list(sub)]] = run.impact_stop[list(sub)]
                    keys.add(_key(m))
    return keys


def test_held_motions_built_only_for_sets_met_two_copies():
    big = _two_copies(_copy(0.0, 0.2, 0.0), _copy(0.0, 0.15, 0.9))
    model = HybridModel.build(big)
    assert len(model._held) == 0  # nothing is prepared for k > 1
    run = simulate(model, None, _stack([0.0, 0.5, 0.0, 0.0], [0.1, -0.3, 0.0, 0.2]),
                   t_end=200.0, max_impacts=10**6)
    met = {_key(r) for r in np.unique(run.segment_modes, axis=0) if np.any(r)}
    assert len(met) >= 4
    assert met <= set(model._held) <= _allowed_keys(run)
    # Built ones are reused: a second run builds nothing new.
    before = dict(model._held)
    simulate(model, None, _stack([0.0, 0.5, 0.0, 0.0], [0.1, -0.3, 0.0, 0.2]), t_end=200.0,
             max_impacts=10**6)
    assert model._held.keys() == before.keys()
    assert all(model._held[key] is before[key] for key in before)


def _ring():
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "multistop.py"
    spec = importlib.util.spec_from_file_location("_multistop_benchmark", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.ring


def test_ring_of_24_builds_only_the_held_sets_it_meets():
    # The benchmark's ring (48 DOF, k = 24; 3^24 − 1 held sets exist). As benchmarked
    # (e = 0.8) nothing sticks in 2000 impacts and nothing is built. Forced 10× harder with
    # e = 0.3, absorbers chatter and stick, several at once, and exactly the sets met are
    # built (each build is an eigen-decomposition of the reduced system, so this part is kept
    # to 700 impacts: about 55 sets).
    ring = _ring()(24)
    s0 = np.zeros(2 * ring.ndof)
    s0[1:ring.ndof:2] = np.random.default_rng(1).uniform(-0.5, 0.5, 24)
    model = HybridModel.build(ring)
    run = simulate(model, None, s0, max_impacts=2000)
    assert run.n_impacts == 2000 and len(set(run.impact_constraint)) == 24
    assert run.sticking_intervals.shape[0] == 0 and len(model._held) == 0

    sysm = dataclasses.replace(
        ring, force=10.0 * ring.force,
        constraints=[dataclasses.replace(c, restitution=0.3) for c in ring.constraints])
    model = HybridModel.build(sysm)
    assert len(model._held) == 0
    run = simulate(model, None, s0, max_impacts=700)
    assert run.n_impacts == 700
    modes = run.segment_modes
    assert np.max(np.count_nonzero(modes, axis=1)) >= 4  # several held at once
    met = {_key(r) for r in np.unique(modes, axis=0) if np.any(r)}
    assert len(met) >= 20
    assert met <= set(model._held) <= _allowed_keys(run)
    assert len(model._held_list) == len(model._held) == len(model._held_index)


# ---------------------------------------------------------------------------------------
# A held non-coordinate gap against a slow reference
# ---------------------------------------------------------------------------------------
def _chain3():
    m = np.diag([1.0, 0.3, 0.2])
    k1, k2, k3 = 1.0, 0.6, 0.4
    k = np.array([[k1 + k2, -k2, 0.0], [-k2, k2 + k3, -k3], [0.0, -k3, k3]])
    return m, 0.01 * (m + k), k


def _plastic_gap_reference(m, c, k, f, omega, normal, lo, hi, t_end):
    """solve_ivp reference for one gap g = normal·z in [lo, hi] with e = 0 (from rest).

    Free flight: the full equations with terminal events at the bounds. Impact: the gap
    velocity is removed along U = M⁻¹c/(cᵀM⁻¹c). Then, if the multiplier
    λ = −(cᵀM⁻¹(F − Cz' − Kz))/(cᵀM⁻¹c) pushes onto the stop (λ ≤ 0 at the upper bound,
    ≥ 0 at the lower), the reduced system z = z_p + T q (T an orthonormal null-space basis
    of cᵀ) is integrated until λ reaches 0 (a terminal event), where the gap is released.
    Returns the impacts (time, side, z, z'⁻, z'⁺) and the held intervals (start, end, side).
    """
    n = len(normal)
    cn = np.asarray(normal, float)
    mi = np.linalg.inv(m)
    sc = cn @ mi @ cn
    u = mi @ cn / sc
    tb = null_space(cn[None, :])
    mr, cr, kr = tb.T @ m @ tb, tb.T @ c @ tb, tb.T @ k @ tb
    opts = {"method": "DOP853", "rtol": 1e-12, "atol": 1e-13}

    def lam(t, z, v):
        return -(cn @ mi @ (f * np.cos(omega * t) - c @ v - k @ z)) / sc

    def free(t, s):
        return np.r_[s[n:], mi @ (f * np.cos(omega * t) - c @ s[n:] - k @ s[:n])]

    def up(t, s):
        return cn @ s[:n] - hi

    def down(t, s):
        return cn @ s[:n] - lo

    up.terminal = down.terminal = True
    up.direction, down.direction = 1, -1
    t, s = 0.0, np.zeros(2 * n)
    impacts, holds = [], []
    while t < t_end:
        sol = solve_ivp(free, (t, t_end), s, events=(up, down), **opts)
        hits = [(te[0], side, ye[0]) for te, ye, side in
                zip(sol.t_events, sol.y_events, (1, -1), strict=True) if len(te)]
        if not hits:
            break
        t, side, s = min(hits, key=lambda h: h[0])
        bound = hi if side == 1 else lo
        z, vb = s[:n] + (bound - cn @ s[:n]) * u, s[n:].copy()
        va = vb - (cn @ vb) * u
        impacts.append((t, side, z, vb, va))
        s = np.r_[z, va]
        if side * lam(t, z, va) > 0.0:
            continue  # pulled off the stop: flies on from it
        zp = cn * bound / (cn @ cn)

        def held(t, r, zp=zp):
            q, qd = r[:n - 1], r[n - 1:]
            rhs = tb.T @ (f * np.cos(omega * t) - k @ zp) - cr @ qd - kr @ q
            return np.r_[qd, np.linalg.solve(mr, rhs)]

        def release(t, r, zp=zp):
            return lam(t, zp + tb @ r[:n - 1], tb @ r[n - 1:])

        release.terminal = True
        release.direction = side
        r0 = np.r_[tb.T @ (z - zp), tb.T @ va]
        sol = solve_ivp(held, (t, t_end), r0, events=release, **opts)
        t_rel = sol.t_events[0][0] if len(sol.t_events[0]) else t_end
        r1 = sol.y_events[0][0] if len(sol.t_events[0]) else sol.y[:, -1]
        holds.append((t, t_rel, side))
        t, s = t_rel, np.r_[zp + tb @ r1[:n - 1], tb @ r1[n - 1:]]
    return impacts, np.array(holds, float).reshape(-1, 3)


def test_held_non_coordinate_gap_matches_reference():
    # The gap z₂ − z₃ between the two outer masses of a chain, e = 0: every impact is
    # plastic, the two masses then move together until their contact force vanishes.
    m, c, k = _chain3()
    f, omega, gap = np.array([0.3, 0.0, 0.2]), 0.8, 0.2
    normal = np.array([0.0, 1.0, -1.0])
    sysm = LinearSystem(m, c, k, f, omega,
                        constraints=[Constraint(normal, -gap, gap, restitution=0.0)])
    t_end = 60.0
    run = simulate(sysm, initial_state=np.zeros(6), t_end=t_end, max_impacts=10**6)
    impacts, holds = _plastic_gap_reference(m, c, k, f, omega, normal, -gap, gap, t_end)
    assert len(impacts) >= 10 and holds.shape[0] >= 10
    assert run.n_impacts == len(impacts)
    np.testing.assert_array_equal(run.impact_stop, [h[1] for h in impacts])
    np.testing.assert_allclose(run.impact_time, [h[0] for h in impacts], rtol=0, atol=1e-8)
    for col, name in ((2, "position"), (3, "velocity_before"), (4, "velocity_after")):
        np.testing.assert_allclose(getattr(run, f"impact_{name}"),
                                   np.array([h[col] for h in impacts]), rtol=0, atol=1e-8)
    mine = _held_intervals(run, 0)
    assert mine.shape == holds.shape
    np.testing.assert_array_equal(mine[:, 2], holds[:, 2])
    np.testing.assert_allclose(mine[:, :2], holds[:, :2], rtol=0, atol=1e-8)
    # While held, the gap stays on its stop and its velocity at zero (dense, exact).
    for t0, t1, side in mine:
        tt = np.linspace(t0, t1, 50)
        s = run.trajectory(tt)
        np.testing.assert_allclose(s[:, :3] @ normal, side * gap, rtol=0, atol=1e-12)
        np.testing.assert_allclose(s[:, 3:] @ normal, 0.0, rtol=0, atol=1e-12)


# ---------------------------------------------------------------------------------------
# The simultaneous-impact law: the kernel's LCP helpers on small arrays
# ---------------------------------------------------------------------------------------
def _random_mass(rng, n):
    a = rng.normal(size=(n, n))
    return a @ a.T / n + 0.3 * np.eye(n)


def _directions(m, normals):
    mi = np.linalg.inv(m)
    return np.array([mi @ c / (c @ mi @ c) for c in normals])


def _law(m, normals, sides, e, v):
    """Apply the kernel's simultaneous impact to velocity v; returns (v⁺, p)."""
    n, k = m.shape[0], normals.shape[0]
    s = np.r_[np.zeros(n), v]
    p = np.zeros(k)
    ok = _impact_set(np.full(k, -1, np.int64), np.ascontiguousarray(normals),
                     _directions(m, normals), np.arange(k, dtype=np.int64),
                     np.asarray(sides, np.int64), np.asarray(e, float), k, s, n, p)
    assert ok
    return s[n:], p


def _approaching(rng, normals, sides, n):
    """A velocity with every gap approaching its stop (side·c·v > 0)."""
    for _ in range(1000):
        v = rng.normal(size=n)
        if np.all(sides * (normals @ v) > 0.05):
            return v
    # fall back: solve for prescribed approach speeds
    return np.linalg.lstsq(normals, sides * rng.uniform(0.1, 1.0, normals.shape[0]),
                           rcond=None)[0]


def test_m_orthogonal_simultaneous_impact_equals_sequential_in_either_order():
    rng = np.random.default_rng(11)
    for _ in range(200):
        n = int(rng.integers(2, 6))
        k = int(rng.integers(2, n + 1))
        m = _random_mass(rng, n)
        mi = np.linalg.inv(m)
        # Gram–Schmidt in the M⁻¹ inner product: c_iᵀ M⁻¹ c_j = 0 for i ≠ j.
        normals = []
        for _j in range(k):
            c = rng.normal(size=n)
            for q in normals:
                c = c - (q @ mi @ c) / (q @ mi @ q) * q
            normals.append(c)
        normals = np.array(normals)
        sides = rng.choice([-1, 1], size=k)
        e = rng.uniform(0.0, 1.0, size=k)  # unequal restitutions are fine here
        v = _approaching(rng, normals, sides, n)
        got, _p = _law(m, normals, sides, e, v)
        u = _directions(m, normals)
        for order in (range(k), reversed(range(k))):
            w = v.copy()
            for i in order:
                w = w - (1.0 + e[i]) * (normals[i] @ w) * u[i]
            np.testing.assert_allclose(got, w, rtol=0, atol=1e-12 * (1 + np.abs(v).max()))


def _complementary_solutions(w, q, tol=1e-10):
    """Every p ≥ 0 with y = q + W p ≥ 0, p·y = 0, by enumeration of the active sets."""
    k = q.shape[0]
    out = []
    for r in range(k + 1):
        for act in itertools.combinations(range(k), r):
            act = list(act)
            p = np.zeros(k)
            if act:
                p[act] = np.linalg.solve(w[np.ix_(act, act)], -q[act])
            y = q + w @ p
            scale = tol * (1.0 + np.abs(q).max() + np.abs(p).max())
            if p.min() >= -scale and y.min() >= -scale:
                out.append(p)
    return out


def _random_p_matrix(rng, k):
    kind = rng.integers(3)
    if kind == 0:
        # the impact law's own form: (side-signed) C M⁻¹ Cᵀ D⁻¹, D = diag(cᵀM⁻¹c)
        n = int(rng.integers(k, k + 3))
        m = _random_mass(rng, n)
        normals = rng.normal(size=(k, n))
        sides = rng.choice([-1, 1], size=k)
        g = (sides[:, None] * sides[None, :]) * (normals @ np.linalg.inv(m) @ normals.T)
        return g / np.diag(g)[None, :]
    if kind == 1:
        # positive-definite symmetric part, not symmetric (a P-matrix too)
        a = rng.normal(size=(k, k))
        skew = rng.normal(size=(k, k))
        return a @ a.T + 0.1 * np.eye(k) + 2.0 * (skew - skew.T)
    # a positive diagonal times an SPD matrix
    a = rng.normal(size=(k, k))
    return np.diag(rng.uniform(0.2, 5.0, k)) @ (a @ a.T + 0.1 * np.eye(k))


def test_lcp_solution_is_the_unique_complementary_one():
    rng = np.random.default_rng(5)
    for _ in range(400):
        k = int(rng.integers(1, 7))
        w = _random_p_matrix(rng, k)
        # P-matrix: every principal minor positive (so exactly one solution exists).
        for r in range(1, k + 1):
            for act in itertools.combinations(range(k), r):
                assert np.linalg.det(w[np.ix_(act, act)]) > 0
        q = rng.normal(size=k)
        p = np.zeros(k)
        assert _lcp(np.ascontiguousarray(w), q, p, 1e-14 * (1 + np.abs(q).max()))
        y = q + w @ p
        scale = 1e-10 * (1.0 + np.abs(q).max() + np.abs(p).max())
        assert p.min() >= 0.0 and y.min() >= -scale
        assert np.max(np.abs(p * y)) <= scale * (1.0 + np.abs(y).max())
        sols = _complementary_solutions(w, q)
        assert len(sols) == 1
        np.testing.assert_allclose(p, sols[0], rtol=1e-9, atol=1e-12)


def _energy_case(rng, equal_e: bool, approaching: bool):
    n = int(rng.integers(2, 6))
    k = int(rng.integers(2, min(n, 4) + 1))
    m = _random_mass(rng, n)
    while True:
        # well-separated normals: nearly dependent ones need impulses ≫ the energy, and
        # the balance is then checked only to their round-off
        normals = rng.normal(size=(k, n))
        normals /= np.linalg.norm(normals, axis=1)[:, None]
        if np.linalg.cond(normals @ normals.T) < 1e3:
            break
    sides = rng.choice([-1, 1], size=k)
    e = np.full(k, rng.uniform(0.0, 1.0)) if equal_e else rng.uniform(0.0, 1.0, size=k)
    if not equal_e and rng.random() < 0.2:
        e[rng.integers(k)] = 1.0
    v = _approaching(rng, normals, sides, n) if approaching else rng.normal(size=n)
    return m, normals, sides, e, v


def test_kinetic_energy_never_increases_for_equal_restitution():
    # ΔT = −(1−e)/(2(1+e)) Pᵀ G P with P = D⁻¹p (impulses in force units), G the side-
    # signed C M⁻¹ Cᵀ: any velocity before, even gaps already separating, e ≤ 1.
    rng = np.random.default_rng(7)
    for i in range(3000):
        m, normals, sides, e, v = _energy_case(rng, True, approaching=i % 2 == 0)
        if i % 10 == 0:
            e[:] = 1.0
        vp, p = _law(m, normals, sides, e, v)
        t0, t1 = _kinetic(m, v), _kinetic(m, vp)
        mi = np.linalg.inv(m)
        g = (sides[:, None] * sides[None, :]) * (normals @ mi @ normals.T)
        big_p = p / np.diag(g)
        work = big_p @ g @ big_p
        tol = 1e-11 * (t0 + work)
        assert t1 <= t0 + tol
        assert abs((t1 - t0) + (1 - e[0]) / (2 * (1 + e[0])) * work) <= tol


def test_unequal_restitution_energy_balance_and_when_it_can_increase():
    # For any e_i the law gives ΔT = ½ Σ_a (1 − e_a) P_a v⁻_a (v⁻_a = −side_a c_a·z'⁻,
    # positive = separating, P = D⁻¹p ≥ 0). So with every participating gap approaching or
    # at rest — the only case the event loop creates (crossings, and held constraints with
    # zero gap velocity) — kinetic energy cannot increase. A gap that is already separating
    # but is pushed into its stop by the others' impulses (P_a > 0 with v⁻_a > 0) gains
    # energy when its e_a is smaller than the others': the random search finds such cases.
    rng = np.random.default_rng(3)
    gains = 0
    for i in range(4000):
        approaching = i % 2 == 0
        m, normals, sides, e, v = _energy_case(rng, False, approaching)
        vp, p = _law(m, normals, sides, e, v)
        t0, t1 = _kinetic(m, v), _kinetic(m, vp)
        mi = np.linalg.inv(m)
        g = (sides[:, None] * sides[None, :]) * (normals @ mi @ normals.T)
        big_p = p / np.diag(g)
        vm = -sides * (normals @ v)
        terms = 0.5 * (1.0 - e) * big_p * vm
        scale = 1e-11 * (t0 + np.abs(terms).sum() + big_p @ g @ big_p)
        assert abs((t1 - t0) - terms.sum()) <= scale
        if approaching:
            assert t1 <= t0 + scale
        elif t1 > t0 + scale:
            gains += 1
            assert np.any((big_p > 0) & (vm > 0))  # a separating gap took an impulse
    assert gains > 0


def test_rebounds_below_the_gap_round_off_floor_end_in_holding():
    """Two absorbers of μ/2 tuned 2.98/3.03 at f = 0.02, σ = 0.3423 (0.1 % damping), from rest:
    after ~620 periods one absorber is pressed onto its stop (gap acceleration ≈ 6) and its
    chatter reaches rebound speeds of 2–9e-6 — above the default stick_velocity 1e-6, but with
    apex heights v²/2a below the gap's round-off floor (~5e-12). Without the round-off rule it
    went on at those speeds (1.5e4 impacts per period, the run hit any impact cap); with it the
    chatter ends in holding and every period keeps a few hundred impacts."""
    from tunedimpact.structures import Absorber, multi_absorber_blade

    two = multi_absorber_blade([Absorber(0.012, 2.98, alpha=0.84, restitution=0.8),
                                Absorber(0.012, 3.03, alpha=0.84, restitution=0.8)],
                               force=0.02, damping=0.001)
    sysm = two.at(0.3423)
    period = 2 * np.pi / sysm.omega
    run = simulate(sysm, initial_state=np.zeros(6), t_end=700 * period, max_impacts=2_000_000)
    assert run.status.successful, run.message
    per_period = np.bincount(np.floor(run.impact_time / period).astype(int))
    assert per_period.max() < 1500, per_period.max()
    # the sequences did end in holding on a stop
    assert np.count_nonzero(np.any(run.segment_modes != 0, axis=1)) > 100
