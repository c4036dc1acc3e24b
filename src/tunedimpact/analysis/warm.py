"""Compile (or load) every numba kernel once, in this process, before others need them.

numba writes a kernel's machine code to its cache (``cache=True``) the first time it is
compiled, and two processes compiling the same kernel at once can corrupt each other's cache
files: a process that loads a half-written entry crashes (numba issue #4807, still open). A
fresh install that starts several processes at once — a Dask study's workers, pytest-xdist —
meets exactly that. :func:`warm_kernels` runs a few small computations that reach every
cached kernel of the package (the event-driven simulator with and without held motions and
with several constraints, the dense trajectory, the crossing search, the orbit scans), so a
parent process can fill the cache before it starts workers; afterwards each worker only
reads it. With a warm cache the call costs well under a second.
"""

from __future__ import annotations

import numpy as np

__all__ = ["warm_kernels"]


def warm_kernels() -> None:
    """Compile or load every cached numba kernel of tunedimpact in this process.

    Runs a short simulation of the paper's blade (impacts, chatter and sticking, the dense
    trajectory, the impact map), one of a two-constraint system, the guaranteed crossing
    search on its own, and the symmetric and general periodic orbits with their
    non-penetration scans. Results are discarded.

    Returns
    -------
    None
    """
    from ..engine.flight import first_crossing
    from ..engine.simulate import impact_map, simulate
    from ..structures import Constraint, LinearSystem
    from ..structures.parameters import Parameters
    from .orbits import periodic_orbit, symmetric_orbits

    # the paper's blade: impacts, chatter ending in sticking and release (e = 0.5, near the
    # locked resonance), the dense trajectory and the impact map
    p = Parameters(restitution=0.5, force=0.01)
    run = simulate(p, 0.3423, [0.0, 0.5, 0.0, 0.0], max_impacts=400)
    run.trajectory(np.linspace(run.t0, run.t_final, 50))
    sysm = LinearSystem.from_parameters(p, 0.3423)
    if run.n_impacts >= 2:
        s0 = np.concatenate([run.impact_position[-2], run.impact_velocity_after[-2]])
        impact_map(sysm, run.impact_time[-2], s0)
    # two constraints (the general gap c·z and simultaneous impacts go through the same
    # kernels, with other held-motion records)
    two = LinearSystem(mass=np.eye(2), damping=0.02 * np.eye(2),
                       stiffness=[[2.0, -0.5], [-0.5, 1.5]], force=[0.8, 0.3], omega=1.1,
                       constraints=[Constraint([1.0, 0.0], -1.0, 1.0, restitution=0.6),
                                    Constraint([0.0, 1.0], -1.0, 1.0, restitution=0.6)])
    simulate(two, initial_state=[0.5, -0.5, 0.0, 0.0], max_impacts=50).trajectory([0.5, 1.0])
    first_crossing(np.array([0.5 + 0j]), np.array([-0.01 + 1j]), 0.2 + 0j, 1.3, 0.0, 0.0,
                   10.0, -1.0, 1.0)
    # symmetric orbits with their flight checks, and a general periodic orbit seeded by one
    fig = Parameters(restitution=0.8, force=0.005)
    orbits = symmetric_orbits(fig, 0.345)
    if orbits:
        try:
            periodic_orbit(fig, 0.345, orbits[0])
        except Exception:  # noqa: BLE001 - only the compilation matters here
            pass
