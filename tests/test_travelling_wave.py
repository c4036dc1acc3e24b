"""Travelling-wave orbits of a tuned bladed disk by the shift symmetry (issue 13)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from tunedimpact import (
    Mistuning,
    ParameterError,
    Parameters,
    bladed_disk,
    paper_blade,
    periodic_orbit,
    simulate,
    symmetric_orbits,
    travelling_wave_orbit,
)
from tunedimpact.analysis.orbits import _flight_model, _fly
from tunedimpact.analysis.travelling_wave import (
    force_stability_changes,
    shift_symmetry,
    stability_changes,
    travelling_wave_curve,
)


def _set_distance(a, b) -> float:
    """Largest distance between two multisets of complex numbers, optimally paired."""
    c = np.abs(np.asarray(a)[:, None] - np.asarray(b)[None, :])
    r, k = linear_sum_assignment(c)
    return float(c[r, k].max())


def _impact_table(orbit):
    """(constraint, side) → (time mod T, state) over the full period."""
    full = orbit.full_orbit()
    period = orbit.period_time
    return {(int(c), int(s)): (float(np.mod(t, period)), st)
            for t, st, s, c in zip(full.times, full.states, full.stops, full.constraints,
                                   strict=True)}


@pytest.fixture(scope="module")
def disk5():
    return bladed_disk(Parameters(), 5, 0.05)


@pytest.fixture(scope="module")
def disk12():
    return bladed_disk(Parameters(), 12, 0.05)


def test_symmetry_shift_and_interval():
    # N = 12, n = 3 backward: q = 9, g = gcd(9, 12) = 3, −r·9 ≡ 3 (mod 12) → r = 1.
    s = shift_symmetry(bladed_disk(Parameters(), 12, 0.05), 0.35)
    assert (s.q, s.h, s.shift, s.fraction, s.steps) == (9, 3, 1, 3, 4)
    omega = 3 * 0.35
    assert s.interval(omega) == pytest.approx(2 * math.pi / omega * 3 / 12, rel=1e-15)
    # N = 5: q = 2 (backward) → r = 2 (−4 ≡ 1); forward q = 3 → r = 3 (−9 ≡ 1); δ = T/5.
    assert shift_symmetry(bladed_disk(Parameters(), 5, 0.05), 0.35).shift == 2
    fw = shift_symmetry(bladed_disk(Parameters(), 5, 0.05, wave="forward"), 0.35)
    assert (fw.q, fw.shift, fw.fraction) == (3, 3, 1)
    one = shift_symmetry(bladed_disk(Parameters(), 1, 0.05), 0.35)
    assert (one.shift, one.fraction, one.steps) == (0, 1, 1)
    # Forward N = 12 (q = 3, g = 3) and N = 21 (q = 3, g = 3): the smallest r with −rq ≡ g
    # is 3 resp. 6, sharing the factor 3 with g (then P^{rL} = Q^r = I and T-periodicity
    # would not force blades N/g apart alike); the next, coprime to g, is taken.
    for n_blades, r in ((12, 7), (21, 13)):
        s = shift_symmetry(bladed_disk(Parameters(), n_blades, 0.05, wave="forward"), 0.35)
        assert (s.q, s.fraction, s.shift) == (3, 3, r)
        assert (-s.shift * s.q) % n_blades == s.fraction and math.gcd(s.shift, 3) == 1


def _carried_order(orbit):
    """The full-period impact list with every interval's simultaneous impacts in the order
    of the first interval's rows carried along the wave (the order the one-step map uses),
    intermediate states recomputed."""
    import dataclasses

    from tunedimpact.analysis.orbits import _constraint_reset

    full = orbit.full_orbit()
    fm = _flight_model(orbit.disk, orbit.sigma)
    resets = [_constraint_reset(c, orbit.disk.ndof) for c in fm.system.constraints]
    sym, k = orbit.symmetry, len(orbit.times)
    times, states, cons = [], [], []
    for step in range(sym.steps):
        rows = [int(sym.image(c, step)) for c in orbit.constraints]
        t_step = orbit.times + step * orbit.interval
        for i in range(k):
            if i == 0 or t_step[i] - t_step[i - 1] > 1e-9 * orbit.period_time:
                if not times:  # before the first group: one period on from the last impact
                    cur = _fly(fm, full.times[-1], full.states[-1],
                               full.times[0] + orbit.period_time)
                else:
                    cur = _fly(fm, times[-1], states[-1], t_step[i])
            cur = resets[rows[i]] @ cur
            times.append(t_step[i])
            states.append(cur.copy())
            cons.append(rows[i])
    return dataclasses.replace(full, times=np.array(times), states=np.array(states),
                               stops=np.tile(orbit.stops, sym.steps),
                               constraints=np.array(cons))


@pytest.mark.parametrize(("n_blades", "wave", "damping", "sigma"), [
    (6, "backward", 0.0, 0.35),   # g = 3, L = 2, r = 1: all six absorbers at one instant
    (6, "backward", 0.01, 0.35),  # the same, damped: impact order matters (module notes)
    (12, "forward", 0.0, 0.35),   # g = 3, r = 7 (the smallest, 3, shares a factor with g)
    (8, "forward", 0.0, 0.35),    # g = 1, r = 5: μ = ν^8
])
def test_multipliers_against_the_full_period(n_blades, wave, damping, sigma):
    """W^{−L}G^L is the direct product over the whole period taken in the same order of
    simultaneous impacts (exactly), and μ = e^{−2πipr/g}ν^L gives its eigenvalues;
    periodic_orbit accepts the reconstruction; blades N/g apart move alike. Undamped the
    order does not matter (the constraint-sorted reconstruction gives the same multipliers);
    damped it does (module notes), and G commutes with Q only to that size, so the block
    multipliers are then within the order spread, not exact."""
    disk = bladed_disk(Parameters(damping=damping), n_blades, 0.05, wave=wave)
    o = travelling_wave_orbit(disk, sigma)
    assert o.residual < 1e-12 and o.physical
    scale = o.max_multiplier
    carried = np.linalg.eigvals(_carried_order(o).monodromy())
    assert _set_distance(carried, np.linalg.eigvals(o.monodromy())) < 1e-10 * scale
    block = _set_distance(carried, o.multipliers) / scale
    spread = _set_distance(np.linalg.eigvals(o.full_orbit().monodromy()), carried) / scale
    if damping == 0.0:
        assert block < 1e-10 and spread < 1e-10
    else:
        assert 1e-9 < spread < 1e-5 and block < 1e-6
    po = periodic_orbit(disk, sigma, o.full_orbit())
    assert np.max(np.abs(po.states - o.full_orbit().states)) < 1e-10
    q = o.symmetry.steps  # blades N/g apart
    first = np.flatnonzero(o.times - o.times[0] < 1e-9 * o.period_time)[-1]
    s = o.states[first]  # after the whole first group of simultaneous impacts
    assert np.max(np.abs(s - s[_shift_sectors(n_blades, 2, q)])) < 1e-10
    assert set(np.unique(o.block)) == set(range(o.symmetry.fraction))


def _shift_sectors(n: int, s: int, r: int) -> np.ndarray:
    j = np.arange(n)
    block = (((j + r) % n)[:, None] * s + np.arange(s)[None, :]).ravel()
    return np.concatenate([block, block + n * s])


def test_reduced_orbit_is_a_full_period_orbit(disk5):
    """(a) The symmetry-reduced orbit is a periodic orbit of the full disk: periodic_orbit
    started on its full-period reconstruction stays there, and its multipliers are ours."""
    o = travelling_wave_orbit(disk5, 0.37)
    assert o.residual < 1e-12 and o.physical and o.stable
    full = o.full_orbit()
    assert len(full.times) == 5 * len(o.times)
    po = periodic_orbit(disk5, 0.37, full)
    assert np.max(np.abs(po.times - full.times)) < 1e-10
    assert np.max(np.abs(po.states - full.states)) < 1e-10
    assert po.physical and po.stable
    assert _set_distance(po.multipliers, o.multipliers) < 1e-10
    # The relation z(τ + δ) = P^r z(τ) holds along the flight as well as at the impacts.
    fm = _flight_model(disk5, 0.37)
    t = o.times[0] + 0.3 * o.interval
    a = _fly(fm, o.times[0], o.states[0], t)
    b = _fly(fm, full.times[len(o.times)], full.states[len(o.times)], t + o.interval)
    assert np.max(np.abs(b - o.symmetry.shifted(a))) < 1e-12
    ds = o.to_dataset()
    assert ds.sizes["impact"] == len(o.times) and ds.sizes["multiplier"] == 20
    assert ds.attrs["shift"] == 2 and ds.attrs["stable"] == 1
    np.testing.assert_array_equal(ds["state_after"].values, o.states)
    # Seeded from a full-period orbit it is the same orbit.
    again = travelling_wave_orbit(disk5, 0.37, po)
    assert np.max(np.abs(again.states - o.states)) < 1e-10


def test_simultaneous_impacts_and_multiplier_formula(disk12):
    """N = 12, n = 3: g = 3, blades 4 apart (and, the stops being symmetric, 2 apart with
    opposite sign) impact together. The full-period monodromy W^{−L}G^L, the block formula
    μ = e^{−2πipr/g}ν^L and the direct product over the reconstructed period agree."""
    o = travelling_wave_orbit(disk12, 0.355)
    assert len(o.times) == 6 and np.ptp(o.times) == pytest.approx(0.0, abs=1e-12)
    full = o.full_orbit()
    direct = np.linalg.eigvals(full.monodromy())
    product = np.linalg.eigvals(o.monodromy())
    scale = float(np.max(np.abs(direct)))
    assert _set_distance(direct, o.multipliers) < 1e-10 * scale
    assert _set_distance(product, o.multipliers) < 1e-10 * scale
    # periodic_orbit accepts the reconstruction as it is (the shooting residual vanishes).
    po = periodic_orbit(disk12, 0.355, full)
    assert np.max(np.abs(po.states - full.states)) < 1e-10
    # Blocks p = 1, 2 exist (perturbations that make blades 4 apart differ).
    assert set(np.unique(o.block)) == {0, 1, 2}


def test_long_simulation_returns_to_a_stable_wave():
    """(b) A damped disk started 1e-4 off its stable travelling wave returns to it; the
    multipliers agree with the direct full-period monodromy."""
    disk = bladed_disk(Parameters(damping=0.01), 5, 0.05)
    sig = 0.365
    o = travelling_wave_orbit(disk, sig)
    assert o.stable and o.physical
    assert _set_distance(np.linalg.eigvals(o.full_orbit().monodromy()), o.multipliers) < 1e-10
    fm = _flight_model(disk, sig)
    t_start = o.times[0] + 0.5 * (o.times[1] - o.times[0])
    s = _fly(fm, o.times[0], o.states[0], t_start)
    rng = np.random.default_rng(7)
    s_off = s + 1e-4 * rng.standard_normal(s.size) * np.max(np.abs(s))
    period = o.period_time
    periods = 300
    run = simulate(disk.at(sig), initial_state=s_off, t0=t_start,
                   t_end=t_start + periods * period)
    end = run.trajectory(np.array([t_start + periods * period]))[0]
    dist = np.max(np.abs(end - s)) / np.max(np.abs(s))
    # |μ|max^300 · 1e-4 ≈ 1e-12: far below the start offset.
    assert o.max_multiplier ** periods < 1e-7
    assert dist < 1e-8
    # Seeded from the run, the solver finds the same orbit.
    again = travelling_wave_orbit(disk, sig, run)
    assert _impact_table(again).keys() == _impact_table(o).keys()
    for key, (t, st) in _impact_table(o).items():
        t2, st2 = _impact_table(again)[key]
        assert abs(t2 - t) < 1e-9 and np.max(np.abs(st2 - st)) < 1e-9


def test_multipliers_are_the_engines_finite_difference_monodromy():
    """Independent of the saltation code: the Jacobian of the engine's one-period map of the
    whole disk by central differences (ε = 1e-6, 2·20 runs), based in a flight, has the
    multipliers of the block formula (N = 5, ζ = 1 %, no simultaneous impacts)."""
    disk = bladed_disk(Parameters(damping=0.01), 5, 0.05)
    sig = 0.365
    o = travelling_wave_orbit(disk, sig)
    t_a = 0.5 * (o.times[-1] + o.times[0] + o.interval)
    s = _fly(_flight_model(disk, sig), o.times[-1], o.states[-1], t_a)
    system, t_b = disk.at(sig), t_a + o.period_time

    def flow(x):
        return simulate(system, initial_state=x, t0=t_a, t_end=t_b).trajectory(
            np.array([t_b]))[0]

    eps = 1e-6
    jac = np.column_stack([(flow(s + eps * e) - flow(s - eps * e)) / (2 * eps)
                           for e in np.eye(s.size)])
    assert _set_distance(np.linalg.eigvals(jac), o.multipliers) < 1e-7


@pytest.mark.parametrize("n_blades", [1, 4])
def test_zero_coupling_and_one_blade_are_the_single_blade(n_blades):
    """(c) κ = 0 (any N) and N = 1: every blade moves as the single blade's symmetric orbit,
    and the multipliers are the single blade's, each N times."""
    p = Parameters()
    sig = 0.34
    single = next(s for s in symmetric_orbits(p, sig) if s.physical)
    disk = bladed_disk(p, n_blades, 0.0 if n_blades > 1 else 0.05)
    o = travelling_wave_orbit(disk, sig)
    rows = np.flatnonzero(o.full_orbit().constraints == 0)
    full = o.full_orbit()
    period = o.period_time
    t0 = np.mod(full.times[rows], period)
    order = np.argsort(t0)
    assert np.max(np.abs(t0[order] - single.times)) < 1e-12
    blade0 = full.states[rows][order][:, [0, 1, 2 * n_blades, 2 * n_blades + 1]]
    assert np.max(np.abs(blade0 - single.states)) < 1e-12
    want = np.repeat(single.multipliers, n_blades)
    assert _set_distance(o.multipliers, want) < 1e-10
    assert o.stable == single.stable and o.physical


def test_forty_eight_blades():
    """N = 48 (the issue's largest required disk): the reduced solve (δ = T/16) gives an
    orbit that the engine's run of the whole disk, started on it, follows: after δ the
    state is the shifted one and after T the same, to 1e-11."""
    disk = bladed_disk(Parameters(), 48, 0.05)
    o = travelling_wave_orbit(disk, 0.335)
    assert (o.symmetry.fraction, o.symmetry.steps) == (3, 16) and o.residual < 1e-12
    assert o.physical and o.multipliers.size == 192
    t_a = 0.5 * (o.times[-1] + o.times[0] + o.interval)  # inside the last flight
    s = _fly(_flight_model(disk, 0.335), o.times[-1], o.states[-1], t_a)
    run = simulate(disk.at(0.335), initial_state=s, t0=t_a, t_end=t_a + o.period_time)
    assert run.n_impacts == 16 * len(o.times)
    after = run.trajectory(np.array([t_a + o.interval, t_a + o.period_time]))
    assert np.max(np.abs(after[0] - o.symmetry.shifted(s))) < 1e-11
    assert np.max(np.abs(after[1] - s)) < 1e-11


def test_zero_coupling_simulation_is_the_single_blade_on_every_blade():
    """κ = 0, a damped 4-blade disk from an arbitrary state: the engine's run of the whole
    disk (k = 4 constraints, blades 2 apart forced oppositely) gives every blade the run of
    the single blade forced with its phase −2πnj/N, impact by impact and along the dense
    trajectory, to 1e-12. Over 12 periods only: at σ = 0.36 the motion is not periodic and
    rounding differences grow (about 1e-5 after 100 periods)."""
    import dataclasses

    p = Parameters(damping=0.01)
    n, sig = 4, 0.36
    disk = bladed_disk(p, n, 0.0).at(sig)
    blade = paper_blade(p).at(sig)
    rng = np.random.default_rng(3)
    pos, vel = rng.uniform(-0.5, 0.5, (n, 2)), rng.uniform(-0.1, 0.1, (n, 2))
    t_end = 12 * 2 * math.pi / (p.order * sig)
    run = simulate(disk, initial_state=np.r_[pos.ravel(), vel.ravel()], t_end=t_end)
    ts = np.linspace(0.0, t_end, 600)
    whole = run.trajectory(ts)
    for j in range(n):
        one = simulate(dataclasses.replace(blade, phase=-2 * math.pi * p.order * j / n),
                       initial_state=np.r_[pos[j], vel[j]], t_end=t_end)
        mine = run.impact_constraint == j
        assert one.n_impacts >= 8 and mine.sum() == one.n_impacts
        assert np.max(np.abs(run.impact_time[mine] - one.impact_time)) < 1e-12
        after = run.impact_velocity_after[mine][:, 2 * j:2 * j + 2]
        assert np.max(np.abs(after - one.impact_velocity_after)) < 1e-12
        cols = [2 * j, 2 * j + 1, 2 * n + 2 * j, 2 * n + 2 * j + 1]
        assert np.max(np.abs(whole[:, cols] - one.trajectory(ts))) < 1e-12


def test_curve_and_stability_changes(disk5):
    """Stability along σ: the wave is stable on a window and loses it at located speeds."""
    grid = np.linspace(0.362, 0.368, 4)
    c, recs = stability_changes(disk5, grid, xtol=1e-9)
    assert c.equals(travelling_wave_curve(disk5, grid))
    assert c["converged"].all()
    assert (c["max_multiplier"] >= np.maximum(c["max_multiplier_wave"],
                                              c["max_multiplier_breaking"]) - 1e-15).all()
    assert recs, "the lower edge of the stable window is inside the grid"
    for r in recs:
        o = travelling_wave_orbit(disk5, r["sigma"])
        get = {"all": o.max_multiplier, "wave": o.max_multiplier_wave,
               "breaking": o.max_multiplier_breaking}[r["kind"]]
        assert abs(get - 1.0) < 1e-6
    assert any(r["kind"] == "all" and not r["stable_below"] for r in recs)


def test_stability_changes_in_the_force_agree_with_those_in_the_speed(disk5):
    """At σ = 0.3645 the wave of the N = 5 disk is unstable at f = 0.002 and stable at 0.003;
    the located f* (all perturbations) is a point of the σ-edge: the σ scan of the disk
    with force f* finds its change at σ = 0.3645."""
    from tunedimpact.analysis.travelling_wave import _with_force

    c, recs = force_stability_changes(disk5, 0.3645, [0.002, 0.0025, 0.003], xtol=1e-12)
    assert c["converged"].all() and c.attrs["sigma"] == 0.3645
    assert c["stable"].values.tolist() == [0, 1, 1]
    edge = [r for r in recs if r["kind"] == "all"]
    assert len(edge) == 1 and not edge[0]["stable_below"] and 0.002 < edge[0]["force"] < 0.0025
    disk = _with_force(disk5, edge[0]["force"])
    o = travelling_wave_orbit(disk, 0.3645)
    assert abs(o.max_multiplier - 1.0) < 1e-6
    _, by_speed = stability_changes(disk, [0.3640, 0.3650], xtol=1e-12)
    assert any(r["kind"] == "all" and abs(r["sigma"] - 0.3645) < 1e-7 for r in by_speed)


def test_bad_input_is_one_line():
    """(d) Bad input: one ParameterError line naming the field."""
    disk = bladed_disk(Parameters(), 3, 0.05)
    cases = [
        (lambda: travelling_wave_orbit(paper_blade(Parameters()), 0.34), "disk"),
        (lambda: travelling_wave_orbit(
            bladed_disk(Parameters(), 3, 0.05, Mistuning(stiffness=(0.01, 0.0, -0.01))), 0.34),
         "disk"),
        (lambda: travelling_wave_orbit(disk, -0.3), "sigma"),
        (lambda: travelling_wave_orbit(disk, 0.34, "seed"), "guess"),
        (lambda: travelling_wave_orbit(disk, 0.34, {"times": [0.0]}), "guess"),
        (lambda: travelling_wave_orbit(disk, 0.34, tol=0.0), "tol"),
        (lambda: travelling_wave_orbit(disk, 0.34, max_iter=0), "max_iter"),
        (lambda: travelling_wave_orbit(disk, 0.34, branch=3), "branch"),
        (lambda: travelling_wave_orbit(disk, 0.9), "sigma"),
        (lambda: travelling_wave_orbit(disk, [0.34, 0.35]), "sigma"),
        (lambda: travelling_wave_orbit(disk, 0.34, {"times": [[0.0, 1.0], [2.0]], "states": 0,
                                                    "stops": 1, "constraints": 0}), "guess"),
        (lambda: travelling_wave_orbit(disk, 0.34, branch=1.0), "branch"),
        (lambda: travelling_wave_curve(disk, [0.34, 0.35], branch=5), "branch"),
        (lambda: travelling_wave_curve(disk, [0.34, 0.36, 0.35]), "sigma"),
        (lambda: stability_changes(disk, [0.34, 0.35], xtol=0.0), "xtol"),
        (lambda: force_stability_changes(disk, 0.34, [0.004, -0.005]), "force"),
        (lambda: force_stability_changes(disk, 0.34, [0.004, 0.006, 0.005]), "force"),
        (lambda: force_stability_changes(disk, [0.34, 0.35], [0.004, 0.005]), "sigma"),
    ]
    for fn, field in cases:
        with pytest.raises(ParameterError) as exc:
            fn()
        msg = str(exc.value)
        assert "\n" not in msg and msg.startswith(field), msg


def test_shooting_residual_wrap_is_the_one_interval_condition(disk5):
    """orbits.shooting_residual with ``wrap`` = W = P^{−r} (the solver's conditions over one
    shift interval): zero at the orbit, its Jacobian exact (central differences along random
    directions); the identity permutation is the plain call; a non-permutation is refused."""
    from tunedimpact.analysis.orbits import flight_model, impact_surfaces, shooting_residual

    o = travelling_wave_orbit(disk5, 0.37)
    fm = flight_model(disk5, 0.37)
    surf = impact_surfaces(fm.system)
    z = np.column_stack([o.times, np.array([o.states[i, surf[int(c)].keep]
                                            for i, c in enumerate(o.constraints)])])
    perm = o.symmetry.perm

    def shoot(zz, wrap=perm):
        return shooting_residual(fm, zz, o.stops, o.interval, o.constraints, wrap=wrap)

    res, jac = shoot(z)
    assert np.max(np.abs(res)) < 1e-10
    rng = np.random.default_rng(3)
    eps = 1e-6
    for _ in range(3):
        d = rng.standard_normal(z.shape)
        fd = (shoot(z + eps * d)[0] - shoot(z - eps * d)[0]) / (2 * eps)
        assert np.max(np.abs(fd - jac @ d.ravel())) < 1e-6 * max(1.0, np.max(np.abs(fd)))
    # Without the permutation the last flight misses impact 0 (another blade's state).
    plain = shooting_residual(fm, z, o.stops, o.interval, o.constraints)
    assert np.max(np.abs(plain[0])) > 1e-3
    ident = shoot(z, np.arange(perm.size))
    np.testing.assert_array_equal(ident[0], plain[0])
    np.testing.assert_array_equal(ident[1], plain[1])
    for bad in (perm[:-1], np.zeros_like(perm), perm.astype(float)):
        with pytest.raises(ParameterError) as exc:
            shoot(z, bad)
        assert str(exc.value).startswith("wrap") and "\n" not in str(exc.value)
