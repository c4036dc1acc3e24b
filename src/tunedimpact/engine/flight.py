"""Exact motion between impacts and the guaranteed first-crossing search.

The engine is general: any linear system

    M z'' + C z' + K z = F cos(ωτ + φ) + F₀,       z ∈ ℝᴺ,

with stops on one coordinate j: two-sided (lower ≤ z_j ≤ upper, the paper's |y| ≤ 1) or
one-sided (either bound infinite). The paper's blade–absorber model is one instance
(:meth:`~tunedimpact.structures.LinearSystem.from_parameters`), the classic single-degree-of-
freedom impact oscillator x'' + x = cos ωτ, x ≤ s another
(:meth:`~tunedimpact.structures.LinearSystem.impact_oscillator`).

Free flight (closed form, no time-stepping)
-------------------------------------------
With the state s = (z, z') the flow is s' = A s + b cos(ωτ+φ) + b₀. Diagonalising
A = V Λ V⁻¹ (complex; modal damping gives λ = −ζω ± iω√(1−ζ²)) and taking the particular
solution s_p(τ) = Re(S e^{iωτ}) + s_c with S = (iωI − A)⁻¹ b e^{iφ}, s_c = −A⁻¹ b₀:

    s(τ) = Re(V e^{Λ(τ−τ₀)} w) + Re(S e^{iωτ}) + s_c,     w = V⁻¹ (s(τ₀) − s_p(τ₀)).

Every coordinate, and every linear function of the state (such as the constraint force of
a held absorber), is therefore an *exponential-trigonometric sum*

    q(τ) = Re Σ_k d_k e^{λ_k(τ−τ₀)} + Re(p e^{iωτ}) + c,

whose m-th derivative is bounded for τ ≥ t by

    B_m(t) = Σ_k |d_k| |λ_k|^m e^{Re λ_k (t−τ₀)} + |p| ω^m      (Re λ_k ≤ 0).

Guaranteed first crossing
-------------------------
To find the first τ > τ₀ where q leaves (lo, hi) we step forward from a point t where the
gap g = hi − q (or q − lo) is positive. Taylor's theorem with the bound B₂ gives
g(t+h) ≥ g + g'h − B₂h²/2, which stays ≥ 0 for h ≤ h* = (g' + √(g'² + 2B₂g))/B₂. So the
step h* can never jump over a crossing, however close two crossings are and however near to
grazing the trajectory passes. Away from the stops a longer step is taken where it can be proven safe: the order-8 Taylor
enclosure q(t+s) ∈ P₇(s) ± B₈s⁸/8! is checked on [t, t+h] through its Bernstein
coefficients (all strictly inside (lo, hi) ⇒ no crossing in [t, t+h]); a step is the
larger of the certified ones. Heading for a stop, the crossing is bracketed instead: the
root h* of the Taylor polynomial is found without exponentials, and two Bernstein
enclosures on [t, t+H], H slightly past h*, prove that q′ keeps the sign of the approach and
that q(t+H) is beyond the stop — so the gap has exactly one zero there, which Newton's method
on the exact closed form then finds (usually one evaluation and a final Newton step).
Where that cannot be proven (a near graze) the safe steps go on: approaching a transversal
crossing they behave like Newton's method from the safe side (quadratic convergence), and
once the gap is below a round-off-level tolerance one Newton step places the crossing to ~1e-15 in time. A near
graze costs O(log(1/g_min)) steps, and every flight has a hard step limit, so the search
always ends. When a flight starts *at* a stop (after an impact, or at release from
sticking) the first non-vanishing derivative of the gap (g', g'' or g''') with the next
bound (B₂, B₃ or B₄) gives the first safe step; if none is positive the absorber cannot
leave the stop and the caller is told to hold it there (sticking).
"""

from __future__ import annotations

import dataclasses
import math

import numba as nb
import numpy as np

from ..structures.linear_system import LinearSystem
from ..structures.parameters import ParameterError

__all__ = [
    "EXIT_LOWER",
    "EXIT_NONE",
    "EXIT_STEPS",
    "EXIT_STICK",
    "EXIT_UPPER",
    "Crossing",
    "FlightModel",
    "HeldModel",
    "first_crossing",
]

# Exit codes of the crossing search.
EXIT_NONE = 0  # no crossing before t_max
EXIT_LOWER = -1  # q reached lo
EXIT_UPPER = 1  # q reached hi
EXIT_STICK = 2  # started at a stop and cannot leave it (caller should hold)
EXIT_STEPS = 3  # step limit reached (never expected; reported, not hidden)

MAX_STEPS = 200_000


def _state_matrix(m, c, k):
    n = m.shape[0]
    mi = np.linalg.inv(m)
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -mi @ k
    a[n:, n:] = -mi @ c
    return a, mi


@dataclasses.dataclass(frozen=True, eq=False)
class FlightModel:
    """Closed-form free flight of a :class:`LinearSystem` (precomputed once per system).

    Attributes
    ----------
    lam : ndarray, complex, shape (2N,)
        Eigenvalues of the state matrix A.
    vec, vec_inv : ndarray, complex, shape (2N, 2N)
        Eigenvectors V and V⁻¹.
    harmonic : ndarray, complex, shape (2N,)
        S, with s_p(τ) = Re(S e^{iωτ}) + s_c.
    constant : ndarray, shape (2N,)
        s_c, the state of the constant-force equilibrium.
    omega : float
        ω.
    """

    system: LinearSystem
    a: np.ndarray
    lam: np.ndarray
    vec: np.ndarray
    vec_inv: np.ndarray
    harmonic: np.ndarray
    constant: np.ndarray
    omega: float

    @classmethod
    def build(cls, system: LinearSystem) -> FlightModel:
        """Diagonalise the state matrix and compute the particular solution.

        Raises
        ------
        ParameterError
            If the system is unstable (Re λ > 0), not diagonalisable to working accuracy, or
            forced exactly at an undamped natural frequency (no bounded particular solution).
        """
        n = system.ndof
        a, mi = _state_matrix(system.mass, system.damping, system.stiffness)
        lam, vec = np.linalg.eig(a)
        if not np.any(system.damping):
            # Undamped: the exponents are exactly imaginary. eig leaves Re λ ~ ±1e-16, which
            # over 10⁵–10⁶ time units is a systematic energy drift of ~1e-9.
            lam = 1j * lam.imag
        if np.max(lam.real) > 1e-12 * max(1.0, np.max(np.abs(lam))):
            raise ParameterError("stiffness", system.stiffness.tolist(), "a stable system (Re λ ≤ 0)")
        # Condition number in the 1-norm from the inverse we need anyway (an SVD for the
        # 2-norm costs more than the rest of the build for large N).
        try:
            vec_inv = np.linalg.inv(vec)
            cond = np.linalg.norm(vec, 1) * np.linalg.norm(vec_inv, 1)
        except np.linalg.LinAlgError:
            cond = np.inf
        if not np.isfinite(cond) or cond > 1e10:
            raise ParameterError(
                "damping", system.damping.tolist(), "a diagonalisable state matrix (no ζ = 1)"
            )
        b = np.zeros(2 * n, dtype=complex)
        if system.force_phase is None:
            b[n:] = mi @ system.force * np.exp(1j * system.phase)
        else:
            b[n:] = mi @ system.complex_force
        lhs = 1j * system.omega * np.eye(2 * n) - a
        if np.min(np.abs(1j * system.omega - lam)) < 1e-13 * max(1.0, system.omega):
            raise ParameterError(
                "omega", system.omega, "away from an undamped natural frequency (exact resonance)"
            )
        harmonic = np.linalg.solve(lhs, b)
        b0 = np.zeros(2 * n)
        b0[n:] = mi @ system.constant_force
        if np.any(b0):
            constant = -np.linalg.solve(a, b0)
        else:
            constant = np.zeros(2 * n)
        return cls(system, a, lam, vec, vec_inv, harmonic, constant, system.omega)

    # -- evaluation (NumPy level; the numba kernels below do the same for the hot paths) ----
    def particular(self, t) -> np.ndarray:
        """s_p(τ), shape ``t.shape + (2N,)``."""
        t = np.asarray(t, dtype=float)
        return (self.harmonic * np.exp(1j * self.omega * t)[..., None]).real + self.constant

    def coefficients(self, t0: float, s0) -> np.ndarray:
        """Modal coefficients w = V⁻¹(s(τ₀) − s_p(τ₀)) of a flight from (τ₀, s₀)."""
        return self.vec_inv @ (np.asarray(s0, dtype=float) - self.particular(t0))

    def state(self, t0: float, s0, t) -> np.ndarray:
        """Exact state s(τ) of the free flight from s(τ₀) = s₀, shape ``t.shape + (2N,)``."""
        t = np.asarray(t, dtype=float)
        w = self.coefficients(t0, s0)
        e = np.exp(np.multiply.outer(t - t0, self.lam))
        return ((e * w) @ self.vec.T).real + self.particular(t)

    def transition(self, dt) -> np.ndarray:
        """Φ(Δτ) = e^{AΔτ} (real), shape ``dt.shape + (2N, 2N)``."""
        dt = np.asarray(dt, dtype=float)
        e = np.exp(np.multiply.outer(dt, self.lam))
        return ((self.vec * e[..., None, :]) @ self.vec_inv).real

    def forced_response(self, dt) -> tuple[np.ndarray, np.ndarray]:
        """Affine part of a flight of length Δτ in terms of the starting forcing phase.

        Returns ``(P, q)`` with ``s(τ₀+Δτ) = Φ(Δτ) s(τ₀) + P [cos ωτ₀, sin ωτ₀] + q``;
        shapes ``dt.shape + (2N, 2)`` and ``dt.shape + (2N,)``. Linear in (cos, sin) — the
        structure used by the matching conditions of periodic orbits.
        """
        dt = np.asarray(dt, dtype=float)
        phi = self.transition(dt)
        sh = self.harmonic * np.exp(1j * self.omega * dt)[..., None]  # S e^{iωΔ}
        # Re(X e^{iωτ₀}) = Re X cos ωτ₀ − Im X sin ωτ₀
        cos_col = sh.real - np.einsum("...ij,j->...i", phi, self.harmonic.real)
        sin_col = -sh.imag + np.einsum("...ij,j->...i", phi, self.harmonic.imag)
        p = np.stack([cos_col, sin_col], axis=-1)
        q = self.constant - np.einsum("...ij,j->...i", phi, self.constant)
        return p, q

    def gap_coefficients(self, row, t0: float, s0, offset: float = 0.0):
        """Coefficients (d, p, c) of q(τ) = row·s(τ) + offset as an exponential sum."""
        row = np.asarray(row, dtype=float)
        w = self.coefficients(t0, s0)
        d = (row @ self.vec) * w
        p = complex(row @ self.harmonic)
        c = float(row @ self.constant) + offset
        return d, p, c


@dataclasses.dataclass(frozen=True, eq=False)
class HeldModel:
    """The system with a set A of constraints held at their stops (c_i·z = b_i, c_i·z' = 0).

    The remaining m = N − |A| degrees of freedom fly freely: z = z_p + T q with T (N × m) a
    basis of the motions the held constraints allow and z_p on the stops; :attr:`flight` is
    the exact :class:`FlightModel` of q (the held coordinates' stiffness coupling enters as a
    constant force). The force each held stop exerts (the Lagrange multiplier λ_i of
    M z'' + C z' + K z = F + Σ c_i λ_i) is affine in the reduced state s_r = (q, q'):

        λ(τ) = force_row · s_r(τ) + Re(force_harmonic e^{iωτ}) + force_constant,

    one row per held constraint (Appendix, Eq. 17 for the paper's one stop). At an upper
    stop holding needs λ_i ≤ 0, at a lower one λ_i ≥ 0.

    When every held constraint is a coordinate stop (c_i = e_j) the reduced coordinates are
    the other coordinates themselves (T selects them, :attr:`keep`), and λ is the reaction
    of the held coordinates' own equations of motion; otherwise T is an orthonormal basis of
    the null space of the held normals and z_p their minimum-norm solution.

    Attributes
    ----------
    system : LinearSystem
    active : tuple of int
        Indices of the held constraints.
    values : tuple of float
        The stop each is held at.
    flight : FlightModel or None
        The reduced motion (None when nothing is left to move, e.g. N = 1).
    keep : ndarray of int or None
        The free coordinates when every held constraint is a coordinate stop.
    basis : ndarray, shape (N, m)
        T.
    offset : ndarray, shape (N,)
        z_p.
    force_row : ndarray, shape (|A|, 2m)
    force_harmonic : ndarray, complex, shape (|A|,)
    force_constant : ndarray, shape (|A|,)
    """

    system: LinearSystem
    active: tuple
    values: tuple
    flight: FlightModel | None
    keep: np.ndarray | None
    basis: np.ndarray
    offset: np.ndarray
    force_row: np.ndarray
    force_harmonic: np.ndarray
    force_constant: np.ndarray

    @classmethod
    def build(cls, system: LinearSystem, value: float) -> HeldModel:
        """The single-stop system's stop coordinate held at ``value`` (a stop, or 0 for
        locking): constraint 0 held."""
        return cls.build_set(system, (0,), (float(value),))

    @classmethod
    def build_set(cls, system: LinearSystem, active, values) -> HeldModel:
        """Hold the constraints ``active`` at ``values`` (one value each).

        Raises
        ------
        ParameterError
            If the held normals are linearly dependent, or the reduced motion is unstable,
            defective or forced at an exact resonance (see :meth:`FlightModel.build`).
        """
        active = tuple(int(i) for i in active)
        values = tuple(float(v) for v in values)
        cons = [system.constraints[i] for i in active]
        coords = [c.coordinate for c in cons]
        if all(j >= 0 for j in coords):
            return cls._by_coordinates(system, active, values, coords)
        return cls._by_basis(system, active, values, cons)

    @classmethod
    def _by_coordinates(cls, system, active, values, coords) -> HeldModel:
        n = system.ndof
        held = np.array(coords, dtype=int)
        keep = np.array([i for i in range(n) if i not in coords], dtype=int)
        v = np.array(values)
        m, c, k = system.mass, system.damping, system.stiffness
        f, f0 = system.force, system.constant_force
        plain = system.force_phase is None
        eph = np.exp(1j * system.phase)
        fh = None if plain else system.complex_force
        basis = np.eye(n)[:, keep]
        offset = np.zeros(n)
        offset[held] = v
        if keep.size == 0:
            # λ_A = K_AA v − F_A e^{iωτ} − F₀_A with nothing else moving.
            harm = -f[held] * eph if plain else -fh[held]
            return cls(system, active, values, None, keep, basis, offset,
                       np.zeros((held.size, 0)), np.asarray(harm, dtype=complex),
                       k[np.ix_(held, held)] @ v - f0[held])
        mrr = m[np.ix_(keep, keep)]
        crr = c[np.ix_(keep, keep)]
        krr = k[np.ix_(keep, keep)]
        if held.size == 1:
            # The single-stop arithmetic, operation for operation (reference results).
            j, value = int(held[0]), float(v[0])
            krj = k[keep, j]
            cf = f0[keep] - krj * value
        else:
            cf = f0[keep] - k[np.ix_(keep, held)] @ v
        sub = LinearSystem(
            mass=mrr, damping=crr, stiffness=krr, force=f[keep], omega=system.omega,
            phase=system.phase, constant_force=cf, stop=0,
            lower=-np.inf, upper=np.inf, restitution=0.0,
            direction=np.eye(len(keep))[0],
            force_phase=None if plain else system.force_phase[keep],
        )
        flight = FlightModel.build(sub)
        mi = np.linalg.inv(mrr)
        if held.size == 1:
            mjr, cjr, kjr = m[j, keep], c[j, keep], k[j, keep]
            # z_r'' = M_rr⁻¹ (F_r cos + F₀_r − K_rj v − C_rr z_r' − K_rr z_r)
            g = mjr @ mi
            row = np.concatenate([kjr - g @ krr, cjr - g @ crr])[None, :]
            harm = (g @ f[keep] - f[j]) * eph if plain else g @ fh[keep] - fh[j]
            const = g @ (f0[keep] - krj * value) + k[j, j] * value - f0[j]
            harm, const = np.array([harm], dtype=complex), np.array([float(const)])
        else:
            g = m[np.ix_(held, keep)] @ mi
            row = np.hstack([k[np.ix_(held, keep)] - g @ krr, c[np.ix_(held, keep)] - g @ crr])
            harm = ((g @ f[keep] - f[held]) * eph if plain else g @ fh[keep] - fh[held])
            const = g @ cf + k[np.ix_(held, held)] @ v - f0[held]
        return cls(system, active, values, flight, keep, basis, offset,
                   np.ascontiguousarray(row, dtype=float), np.asarray(harm, dtype=complex),
                   np.asarray(const, dtype=float))

    @classmethod
    def _by_basis(cls, system, active, values, cons) -> HeldModel:
        import scipy.linalg

        ca = np.array([c.normal for c in cons])
        b = np.array(values)
        if np.linalg.matrix_rank(ca) < len(cons):
            raise ParameterError("constraints", f"<held normals of rank "
                                 f"{np.linalg.matrix_rank(ca)}>", "linearly independent")
        basis = scipy.linalg.null_space(ca)
        offset = np.linalg.lstsq(ca, b, rcond=None)[0]
        m, c, k = system.mass, system.damping, system.stiffness
        fh = system.complex_force
        f0 = system.constant_force
        mi_full = np.linalg.inv(m)
        # λ = −S⁻¹ C_A M⁻¹ (F̂ e^{iωτ} + F₀ − C z' − K z), S = C_A M⁻¹ C_Aᵀ
        gmat = np.linalg.solve(ca @ mi_full @ ca.T, ca @ mi_full)
        harm = -(gmat @ fh)
        const = gmat @ (k @ offset) - gmat @ f0
        mm = basis.shape[1]
        if mm == 0:
            return cls(system, active, values, None, None, basis, offset,
                       np.zeros((len(cons), 0)), harm.astype(complex), const.astype(float))
        fr = basis.T @ fh
        sub = LinearSystem(
            mass=basis.T @ m @ basis, damping=basis.T @ c @ basis,
            stiffness=basis.T @ k @ basis, force=np.abs(fr), omega=system.omega,
            constant_force=basis.T @ (f0 - k @ offset), stop=0, lower=-np.inf, upper=np.inf,
            restitution=0.0, direction=np.eye(mm)[0], force_phase=np.angle(fr),
        )
        flight = FlightModel.build(sub)
        row = np.hstack([gmat @ k @ basis, gmat @ c @ basis])
        return cls(system, active, values, flight, None, basis, offset,
                   np.ascontiguousarray(row, dtype=float), harm.astype(complex),
                   const.astype(float))

    @property
    def value(self) -> float:
        """The stop value of the first held constraint (single-stop systems)."""
        return self.values[0]

    def constraint_force(self, t0: float, s0_reduced, t) -> np.ndarray:
        """λ(τ) along the held motion from reduced state ``s0_reduced`` at τ₀; shape
        ``t.shape`` for one held constraint, ``t.shape + (|A|,)`` for several."""
        t = np.asarray(t, dtype=float)
        cos_part = (self.force_harmonic * np.exp(1j * self.system.omega * t)[..., None]).real
        if self.flight is None:
            out = cos_part + self.force_constant
        else:
            s = self.flight.state(t0, s0_reduced, t)
            out = s @ self.force_row.T + cos_part + self.force_constant
        return out[..., 0] if len(self.active) == 1 else out


# ---------------------------------------------------------------------------------------
# numba kernels
# ---------------------------------------------------------------------------------------
@nb.njit(cache=True, inline="always")
def _eval(d, lam, p, omega, c, t0, t, order):
    """q^(order)(t) and the magnitude of its terms (for the round-off tolerance)."""
    acc = 0.0
    mag = 0.0
    dt = t - t0
    for k in range(d.shape[0]):
        z = d[k] * np.exp(lam[k] * dt)
        for _ in range(order):
            z *= lam[k]
        acc += z.real
        mag += abs(z)
    zp = p * np.exp(1j * omega * t)
    for _ in range(order):
        zp *= 1j * omega
    acc += zp.real
    mag += abs(zp)
    if order == 0:
        acc += c
        mag += abs(c)
    return acc, mag


@nb.njit(cache=True, inline="always")
def _value_rate(d, lam, p, omega, c, t0, t):
    """q(t) and q′(t)."""
    acc = c
    acc1 = 0.0
    dt = t - t0
    for k in range(d.shape[0]):
        z = d[k] * np.exp(lam[k] * dt)
        acc += z.real
        acc1 += (lam[k] * z).real
    zp = p * np.exp(1j * omega * t)
    acc += zp.real
    acc1 -= omega * zp.imag
    return acc, acc1


@nb.njit(cache=True, inline="always")
def _bound(dabs, lam, pabs, omega, t0, t, order, hcap):
    """B_order over [t, t + hcap]: Σ|d||λ|^m e^{Re λ (t−t0)} (growth-safe) + |p| ω^m."""
    b = pabs * omega**order
    dt = t - t0
    for k in range(dabs.shape[0]):
        re = lam[k].real
        env = math.exp(re * dt)
        if re > 0.0:
            env *= math.exp(re * hcap)
        b += dabs[k] * abs(lam[k]) ** order * env
    return b


@nb.njit(cache=True, inline="always")
def _safe_step(g, g1, b2):
    """Largest h with g + g1 h − b2 h²/2 ≥ 0 (g ≥ 0)."""
    if b2 <= 0.0:
        if g1 < 0.0:
            return g / (-g1)
        return np.inf
    disc = g1 * g1 + 2.0 * b2 * g
    return (g1 + math.sqrt(disc)) / b2


@nb.njit(cache=True, inline="always")
def _cubic(g, g1, g2, b3, h):
    return g + h * (g1 + h * (0.5 * g2 - h * b3 / 6.0))


@nb.njit(cache=True)
def _cubic_safe_step(g, g1, g2, b3):
    """A lower bound of the first h > 0 with g + g1 h + g2 h²/2 − b3 h³/6 = 0 (g > 0).

    The cubic is the Taylor lower bound with |g‴| ≤ b3; it keeps the sign of the current
    curvature, so it steps much further than the quadratic bound where the gap is convex
    (turning away from the stop). The critical points of the cubic split [0, ∞) into
    monotone pieces; the root is bracketed on the first decreasing piece where the cubic
    changes sign and bisected, always returning the left (safe) end.
    """
    if b3 <= 0.0:
        return 0.0
    a = 0.0
    b = -1.0
    disc = g2 * g2 + 2.0 * b3 * g1
    if disc > 0.0:
        sq = math.sqrt(disc)
        hm = (g2 - sq) / b3  # local minimum
        hp = (g2 + sq) / b3  # local maximum
        if hp > 0.0:
            if hm > 0.0 and _cubic(g, g1, g2, b3, hm) <= 0.0:
                b = hm
            else:
                a = hp
    if b < 0.0:
        # Decreasing from a to ∞: find a right end with a negative value.
        step = max(a, math.sqrt(2.0 * g / b3) if g1 <= 0.0 else g / g1, 1e-300)
        b = a + step
        for _ in range(200):
            if _cubic(g, g1, g2, b3, b) < 0.0:
                break
            b = a + 2.0 * (b - a)
    # Regula falsi kept safe: on a convex piece the tangent from a, on a concave piece
    # the chord a-b, both meet zero before the root; a few rounds suffice because the
    # quadratic step is taken if it is larger anyway.
    fa = _cubic(g, g1, g2, b3, a)
    fb = _cubic(g, g1, g2, b3, b)
    for _ in range(3):
        da = g1 + a * (g2 - 0.5 * b3 * a)
        cand = a + fa * (b - a) / (fa - fb)
        if da < 0.0:
            cand = min(cand, a - fa / da) if g2 - b3 * a > 0.0 else cand
        mid = 0.5 * (a + b)
        fm = _cubic(g, g1, g2, b3, mid)
        if fm > 0.0:
            a, fa = mid, fm
        else:
            b, fb = mid, fm
        fc = _cubic(g, g1, g2, b3, cand)
        if fc > 0.0 and a < cand < b:
            a, fa = cand, fc
        elif a < cand < b:
            b, fb = cand, fc
    return a


# Order M of the Taylor enclosure used by the Bernstein step, and the degree-M Bernstein
# conversion W[i, k] = C(i, k)/C(M, k): b_i = Σ_{k≤i} W[i, k] a_k for P(s) = Σ a_k (s/h)^k.
_ORDER = 8  # the crossing kernel's derivative sums are unrolled for M = 8


def _bernstein_matrix(m):
    w = np.zeros((m + 1, m + 1))
    for i in range(m + 1):
        for k in range(i + 1):
            w[i, k] = math.comb(i, k) / math.comb(m, k)
    return w


_BERN = _bernstein_matrix(_ORDER)
_INV_FACT = np.array([1.0 / math.factorial(k) for k in range(_ORDER + 1)])


@nb.njit(cache=True, inline="always")
def _bernstein_ok(der, bm, c, lo, hi, margin, h, a):
    """True if lo < q < hi is proven on [t, t+h] from q⁽ᵏ⁾(t) = der[k] (k < M), |q⁽ᴹ⁾| ≤ bm.

    q(t+s) ∈ P(s) ± bm s^M/M! with P the Taylor polynomial (plus the constant c). The
    Bernstein coefficients of P on [0, h] (degree M) enclose its range there; the remainder
    r·(s/h)^M, r = bm h^M/M!, only changes the last one. ``margin`` absorbs round-off.
    """
    mm = _ORDER
    hk = 1.0
    scale = abs(c)
    for k in range(mm):
        a[k] = der[k] * hk * _INV_FACT[k]
        scale += abs(a[k])
        hk *= h
    a[0] += c
    r = bm * hk * _INV_FACT[mm]
    tol = margin + 4e-16 * scale
    for i in range(mm + 1):
        b = 0.0
        for k in range(min(i + 1, mm)):
            b += _BERN[i, k] * a[k]
        rr = r if i == mm else 0.0
        if not (b - rr - lo > tol and hi - b - rr > tol):
            return False
    return True


@nb.njit(cache=True)
def _bernstein_step(der, bm, c, gmin, lo, hi, margin, hcap, hfloor, work):
    """A step longer than ``hfloor`` certified by :func:`_bernstein_ok`, or 0.

    First try: about the step whose remainder alone uses the whole gap, (M!·gmin/B_M)^{1/M};
    then shrink geometrically (a few tries) while still longer than ``hfloor``.
    """
    if bm > 0.0:
        x = gmin / (bm * _INV_FACT[_ORDER])
        if _ORDER == 8:
            h = 0.9 * math.sqrt(math.sqrt(math.sqrt(x)))
        else:
            h = 0.9 * x ** (1.0 / _ORDER)
    else:
        h = hcap
    if h > hcap:
        h = hcap
    for _ in range(4):
        if h <= hfloor:
            return 0.0
        if _bernstein_ok(der, bm, c, lo, hi, margin, h, work):
            return h
        h *= 0.6
    return 0.0


# Degree-(M−1) conversion for the enclosure of q′ (its Taylor polynomial has degree M−2).
_BERN_D = _bernstein_matrix(_ORDER - 1)


@nb.njit(cache=True, inline="always")
def _taylor(der, h):
    """P(h) = Σ_{k<M} q⁽ᵏ⁾ hᵏ/k! and P′(h) (Horner)."""
    acc = der[_ORDER - 1] * _INV_FACT[_ORDER - 1]
    acc1 = 0.0
    for k in range(_ORDER - 2, -1, -1):
        acc1 = acc1 * h + acc
        acc = acc * h + der[k] * _INV_FACT[k]
    return acc, acc1


@nb.njit(cache=True)
def _monotone_bracket(der, bm, target, sgn, gtol, dtol, hmax, work):
    """Certify that q reaches ``target`` exactly once in (t, t+H], monotonically.

    ``sgn`` = +1 if q rises towards the target (the upper stop), −1 if it falls. From the
    Taylor data at t (der, |q⁽ᴹ⁾| ≤ bm) the root h* of P(h) = target is found by Newton's
    method on the polynomial (no exponentials). It is certified with H = h* + δ by two
    enclosures: sgn·q′ > 0 on [t, t+H] (the degree-(M−2) Taylor polynomial of q′ in the
    Bernstein basis, remainder bm sᴹ⁻¹/(M−1)!) and sgn·(q(t+H) − target) > 0 (P(H) beyond
    the target by more than the remainder bm Hᴹ/M!). Then the gap falls strictly from
    g(t) > 0 to g(t+H) < 0: it has exactly one zero there, and none of the opposite stop
    (q only moves away from it). Returns (h*, H), or (0, 0) if not certified.
    """
    g0 = sgn * (target - der[0])
    rate0 = sgn * der[1]
    if g0 <= 0.0 or rate0 <= 0.0:
        return 0.0, 0.0
    h = g0 / rate0
    if h > hmax:
        return 0.0, 0.0
    slope = rate0
    converged = False
    for _ in range(12):
        pv, pd = _taylor(der, h)
        slope = sgn * pd
        if slope <= 0.0:
            return 0.0, 0.0
        dh = sgn * (pv - target) / slope
        h -= dh
        if not (0.0 < h < hmax):
            return 0.0, 0.0
        if abs(dh) <= 1e-15 * h:
            converged = True
            break
    if not converged:
        # From a far start (q′ ≈ 0 at t) Newton may still be on its way after 12 steps: h
        # would not be P's root and the margin below would not be H − h*. The caller then
        # steps on as if there were no certificate.
        return 0.0, 0.0
    mm = _ORDER
    # Past the root by twice what the remainder and round-off can move P.
    r = bm * h**mm * _INV_FACT[mm]
    hc = h + 2.0 * (r + gtol) / slope + 4e-16 * h
    if hc > hmax:
        return 0.0, 0.0
    pv, pd = _taylor(der, hc)
    if not (sgn * (pv - target) - bm * hc**mm * _INV_FACT[mm] > gtol):
        return 0.0, 0.0
    # sgn·q′(t+s) on [0, hc]: coefficients of its Taylor polynomial in s/hc, then Bernstein.
    hk = 1.0
    scale = 0.0
    for k in range(mm - 1):
        work[k] = sgn * der[k + 1] * hk * _INV_FACT[k]
        scale += abs(work[k])
        hk *= hc
    rd = bm * hk * _INV_FACT[mm - 1]
    tol = dtol + 4e-16 * scale
    for i in range(mm):
        b = 0.0
        for k in range(min(i + 1, mm - 1)):
            b += _BERN_D[i, k] * work[k]
        if i == mm - 1:
            b -= rd
        if not b > tol:
            return 0.0, 0.0
    return h, hc


@nb.njit(cache=True)
def _newton_in_bracket(d, lam, p, omega, c, t0, stop, sg, a, b, x, gtol, b2):
    """The single crossing of ``stop`` in a certified monotone bracket [a, b], from x.

    Newton's method on the exact closed form, kept inside the bracket (bisection if a step
    leaves it); sg·(q − stop) < 0 left of the crossing. Ends when the gap is at its
    round-off floor ``gtol`` or when the step's own error (≤ B₂ dx²/2|q′|) is below the
    time resolution, with that last step taken. Returns (time, evaluations).
    """
    ev = 0
    for _ in range(8):
        ev += 1
        qx, qx1 = _value_rate(d, lam, p, omega, c, t0, x)
        fx = sg * (qx - stop)
        if fx < 0.0:
            a = x
        else:
            b = x
        if sg * qx1 > 0.0:
            xn = x - (qx - stop) / qx1
        elif abs(fx) <= gtol:
            xn = x  # slope lost to round-off right at the crossing
        else:
            xn = 0.5 * (a + b)
        dx = xn - x
        if abs(fx) <= gtol or xn == x or b2 * dx * dx <= 2e-16 * abs(qx1) * (1.0 + abs(x)):
            return min(max(xn, a), b), ev
        x = xn if a < xn < b else 0.5 * (a + b)
    return x, ev


@nb.njit(cache=True, inline="always")
def _newton(g, rate, gtol, b2):
    """Final Newton step g/rate onto a stop, never backwards and never beyond the span in
    which the gap is below its round-off floor anyway.

    Everything before the current point is certified gap-positive, so a round-off-negative
    gap must not move the crossing back (divided by a slow approach speed it would, by far:
    a run then found the "next" impact before the previous one); a near-zero approach
    speed must not throw it far ahead either.
    """
    if g <= 0.0:
        return 0.0
    h = g / rate
    if b2 > 0.0:
        h = min(h, math.sqrt(2.0 * gtol / b2))
    return h


@nb.njit(cache=True)
def first_crossing_kernel(d, lam, p, omega, c, t0, tmax, lo, hi, depart, max_steps):
    """First τ in (t0, tmax] where q(τ) reaches ``lo`` or ``hi``.

    Parameters
    ----------
    d : complex array (K,)
        Exponential coefficients of q (see module docstring).
    lam : complex array (K,)
        Exponents.
    p : complex
        Harmonic coefficient; q contains Re(p e^{iωτ}).
    omega : float
    c : float
        Constant term.
    t0, tmax : float
        Search window.
    lo, hi : float
        Bounds (±inf allowed).
    depart : int
        +1 / −1 if the flight starts exactly at hi / lo (gap zero), else 0.
    max_steps : int

    Returns
    -------
    t : float
        Crossing time (``tmax`` if none).
    code : int
        EXIT_UPPER, EXIT_LOWER, EXIT_NONE, EXIT_STICK or EXIT_STEPS.
    steps : int
        Number of steps taken (work measure).
    """
    pabs = abs(p)
    has_hi = hi < np.inf
    has_lo = lo > -np.inf
    t = t0
    hcap = tmax - t0
    # -- leaving a stop: first non-vanishing derivative of the gap decides ----------------
    kk = d.shape[0]
    if depart != 0:
        sgn = -1.0 if depart == 1 else 1.0  # gap = sgn*(q - stop)
        # At t0 the exponentials are 1: derivatives and bounds B_m = Σ|d||λ|^m + |p|ω^m
        # come from the coefficients directly.
        zp = p * np.exp(1j * omega * t0)
        iw = 1j * omega
        q1 = (iw * zp).real
        q2 = (iw * iw * zp).real
        q3 = (iw * iw * iw * zp).real
        m1 = pabs * omega
        m2 = m1 * omega
        m3 = m2 * omega
        m4 = m3 * omega
        for k in range(kk):
            la = abs(lam[k])
            za = abs(d[k])
            if lam[k].real > 0.0:
                za *= math.exp(lam[k].real * hcap)
            lz = lam[k] * d[k]
            q1 += lz.real
            lz = lam[k] * lz
            q2 += lz.real
            lz = lam[k] * lz
            q3 += lz.real
            m1 += la * za
            m2 += la * la * za
            m3 += la * la * la * za
            m4 += la * la * la * la * za
        g1 = sgn * q1
        g2 = sgn * q2
        g3 = sgn * q3
        tol1 = 1e-12 * (1.0 + m1)
        tol2 = 1e-10 * (1.0 + m2)
        tol3 = 1e-10 * (1.0 + m3)
        if g1 > tol1:
            # g(h) ≥ g1 h + g2 h²/2 − B3 h³/6 and ≥ g1 h − B2 h²/2: take the longer safe step.
            h = 2.0 * g1 / m2
            if m3 > 0.0:
                a3 = m3 / 3.0
                h = max(h, (0.5 * g2 + math.sqrt(0.25 * g2 * g2 + 2.0 * a3 * g1)) / a3)
        elif g1 < -tol1:
            return t0, (EXIT_UPPER if depart == 1 else EXIT_LOWER), 0
        elif g2 > tol2:
            h = 1.5 * g2 / m3
        elif g2 < -tol2:
            return t0, EXIT_STICK, 0
        elif g3 > tol3:
            h = 2.0 * g3 / m4
        else:
            return t0, EXIT_STICK, 0
        if has_hi and has_lo:
            # The opposite stop bounds the first step too (gap hi − lo, slope −g1, curvature
            # −g2): without this a short, fast flight across the rattle space is jumped.
            go = hi - lo
            ho = max(_safe_step(go, -g1, m2), _cubic_safe_step(go, -g1, -g2, m3))
            h = min(h, ho)
        t = t0 + min(h, tmax - t0)
        if t >= tmax:
            return tmax, EXIT_NONE, 1
    steps = 0
    grow = 0.0
    for k in range(kk):
        grow = max(grow, lam[k].real)
    der = np.empty(_ORDER)
    work = np.empty(_ORDER)
    while steps < max_steps:
        steps += 1
        # One exponential per term gives the derivatives q, q', …, q^(M−1) at t, the bounds
        # B₂, B₃, B_M on |q⁽²⁾|, |q⁽³⁾|, |q⁽ᴹ⁾| for all later τ (|d e^{λ(τ−τ₀)}| only
        # decays) and the magnitudes for the round-off floor.
        dt = t - t0
        # (M = 8, unrolled: the sums stay in registers.)
        e0 = e1 = e2 = e3 = e4 = e5 = e6 = e7 = 0.0
        mag = abs(c)
        m1 = 0.0
        b2 = 0.0
        b3 = 0.0
        bm = 0.0
        for k in range(kk):
            lk = lam[k]
            # At the start of the search e^{λ·0} = 1 exactly: the first step (most searches
            # need only one) costs no exponential.
            z = d[k] * np.exp(lk * dt) if dt != 0.0 else d[k]
            za = abs(z)
            la = abs(lk)
            e0 += z.real
            z *= lk
            e1 += z.real
            z *= lk
            e2 += z.real
            z *= lk
            e3 += z.real
            z *= lk
            e4 += z.real
            z *= lk
            e5 += z.real
            z *= lk
            e6 += z.real
            z *= lk
            e7 += z.real
            la2 = la * la
            la4 = la2 * la2
            mag += za
            m1 += la * za
            b2 += la2 * za
            b3 += la2 * la * za
            bm += la4 * la4 * za
        if grow > 0.0:
            # Round-off-positive Re λ: allow for the growth up to tmax.
            gf = math.exp(grow * (tmax - t))
            b2 *= gf
            b3 *= gf
            bm *= gf
        zp = p * np.exp(1j * omega * t)
        # Derivatives of Re(zp e^{iω s}) at s = 0: ±Re/Im of zp times ω^m.
        xr = zp.real
        xi = zp.imag
        w2 = omega * omega
        w4 = w2 * w2
        der[0] = e0 + xr
        der[1] = e1 - omega * xi
        der[2] = e2 - w2 * xr
        der[3] = e3 + w2 * omega * xi
        der[4] = e4 + w4 * xr
        der[5] = e5 - w4 * omega * xi
        der[6] = e6 - w4 * w2 * xr
        der[7] = e7 + w4 * w2 * omega * xi
        bm += pabs * w4 * w4
        q = der[0] + c
        q1 = der[1]
        q2 = der[2]
        mag += pabs
        m1 += pabs * omega
        b2 += pabs * omega * omega
        b3 += pabs * omega * omega * omega
        # Round-off floor of the gap: the terms' magnitude, plus what the time grid itself
        # resolves (|q'|·ulp(t), which dominates late in long runs); without the latter the
        # safe step falls below ulp(t) next to a crossing and the search stalls.
        gtol = 1e-13 + 8e-16 * mag + 4.5e-16 * abs(t) * m1
        h_hi = np.inf
        h_lo = np.inf
        g_hi = hi - q
        g_lo = q - lo
        if has_hi:
            if g_hi <= gtol:
                if q1 > 0.0:
                    t += _newton(g_hi, q1, gtol, b2)  # one Newton step onto the stop
                return t, EXIT_UPPER, steps
            h_hi = _safe_step(g_hi, -q1, b2)
        if has_lo:
            if g_lo <= gtol:
                if q1 < 0.0:
                    t += _newton(g_lo, -q1, gtol, b2)
                return t, EXIT_LOWER, steps
            h_lo = _safe_step(g_lo, q1, b2)
        h = min(h_hi, h_lo)
        # Heading for a stop with the crossing within the Taylor polynomial's reach: certify
        # a monotone bracket and finish with Newton's method on the exact closed form (one
        # or two evaluations instead of the safe side's quadratic approach).
        if q1 != 0.0 and (has_hi if q1 > 0.0 else has_lo):
            sg = 1.0 if q1 > 0.0 else -1.0
            gg = g_hi if q1 > 0.0 else g_lo
            h0 = 1.5 * gg / abs(q1)
            x8 = h0 * h0
            x8 *= x8
            x8 *= x8
            if h0 > h and bm * x8 * _INV_FACT[_ORDER] <= 0.25 * gg:
                stop = hi if q1 > 0.0 else lo
                hs, hc = _monotone_bracket(der, bm, stop - c, sg, gtol,
                                           1e-13 + 8e-16 * m1, tmax - t, work)
                if hc > 0.0:
                    x, ev = _newton_in_bracket(d, lam, p, omega, c, t0, stop, sg, t, t + hc,
                                               t + hs, gtol, b2)
                    steps += ev
                    return x, (EXIT_UPPER if sg > 0.0 else EXIT_LOWER), steps
        # The order-M Taylor enclosure q ∈ P_{M−1} ± B_M s^M/M!, certified on [t, t+H] by
        # its Bernstein coefficients: away from the stops it steps much further than the
        # quadratic/cubic bounds (a near graze costs a few steps instead of a dozen).
        hb = _bernstein_step(der, bm, c, min(g_hi, g_lo), lo, hi, gtol, tmax - t, h, work)
        if hb > h:
            h = hb
        else:
            # The cubic bound (≈ 100 ns) only where it can lengthen the binding step: first
            # on the side with the shorter quadratic step, on the other only if that one
            # then binds.
            if h_hi <= h_lo:
                h_hi = max(h_hi, _cubic_safe_step(g_hi, -q1, -q2, b3))
                if has_lo and h_lo < h_hi:
                    h_lo = max(h_lo, _cubic_safe_step(g_lo, q1, q2, b3))
            else:
                h_lo = max(h_lo, _cubic_safe_step(g_lo, q1, q2, b3))
                if has_hi and h_hi < h_lo:
                    h_hi = max(h_hi, _cubic_safe_step(g_hi, -q1, -q2, b3))
            h = min(h_hi, h_lo)
        if t + h >= tmax:
            # The bound proves the gap stays positive up to tmax.
            return tmax, EXIT_NONE, steps
        if t + h == t:
            # Below the time resolution at t: the crossing is here to within ulp(t).
            return t, (EXIT_UPPER if (has_hi and g_hi <= g_lo) else EXIT_LOWER), steps
        t += h
    return t, EXIT_STEPS, steps


@dataclasses.dataclass(frozen=True)
class Crossing:
    """Result of :func:`first_crossing`: time, which bound (+1 upper, −1 lower, 0 none,
    2 must stick, 3 step limit) and the number of steps used."""

    time: float
    code: int
    steps: int


def first_crossing(
    d, lam, p: complex, omega: float, c: float, t0: float, t_max: float,
    lower: float = -np.inf, upper: float = np.inf, depart: int = 0,
) -> Crossing:
    """Guaranteed first time q(τ) = Re Σ d e^{λ(τ−τ₀)} + Re(p e^{iωτ}) + c reaches a bound.

    Parameters
    ----------
    d, lam : array_like of complex
        Exponential coefficients and exponents (Re λ ≤ 0).
    p : complex
        Harmonic coefficient.
    omega : float
        Forcing frequency ω > 0.
    c : float
        Constant term.
    t0, t_max : float
        Search window τ₀ < τ ≤ t_max.
    lower, upper : float
        Bounds (±inf for none).
    depart : {0, 1, -1}
        The flight starts exactly at the upper (1) or lower (−1) bound.

    Returns
    -------
    Crossing
    """
    t, code, steps = first_crossing_kernel(
        np.asarray(d, dtype=np.complex128), np.asarray(lam, dtype=np.complex128), complex(p),
        float(omega), float(c), float(t0), float(t_max), float(lower), float(upper), int(depart),
        MAX_STEPS,
    )
    return Crossing(float(t), int(code), int(steps))
