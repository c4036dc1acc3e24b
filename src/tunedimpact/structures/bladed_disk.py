"""A bladed disk: N blade–absorber sectors coupled through the disk (paper Section 6).

Sector j (j = 0 … N−1) is a copy of a sector model — the paper's blade with its absorber
(:func:`~tunedimpact.structures.paper_blade`, coordinates x_j, y_j in ψ₀) or any other
:class:`~tunedimpact.structures.Structure` whose first coordinate (or ``blade``) is the blade
coordinate the disk couples. Adjacent blades are coupled by a spring κ, so that the blade row
of sector j gets κ(2x_j − x_{j−1} − x_{j+1}) (indices mod N, a cyclic chain); the coupling is
structural stiffness, part of K₀ (it does not stiffen with speed). The disk is

    M z'' + C(σ) z' + (K₀ + σ²K₁) z = f Re(F e^{inστ}),    z = (x_0, y_0, …, x_{N−1}, y_{N−1}),

with block-diagonal M, K₁ and K₀ = blockdiag(K₀,j) + κ L ⊗ e_b e_bᵀ (L the cyclic Laplacian).

Engine-order excitation: blade j is forced by f cos(nστ − 2πnj/N) (``wave="backward"``).
The blade index j increases *against* the sense of rotation; the pattern then travels toward
increasing j at the rotor speed σ relative to the rotor, which is how a pattern of n lobes
standing still in the absolute frame (n upstream vanes, say) is seen from the rotor: a
backward travelling wave. ``wave="forward"`` takes f cos(nστ + 2πnj/N) (the same pattern with
the blades numbered the other way, or a pattern travelling with the rotor). In the cyclic
basis e^{2πiqj/N} the backward excitation is harmonic q ≡ −n (mod N), the forward one
q ≡ n: either way the nodal diameter h ≡ ±n (mod N), h ∈ [0, N/2].

N = 1: there is no neighbour (κ(2x_0 − x_0 − x_0) = 0) and the disk is the sector itself.
N = 2: both neighbours of blade 0 are blade 1 (the disk joins them on both sides), so the
coupling is 2κ(x_0 − x_1), the same formula, which keeps the frequencies of the nodal
diameters h = 0, N/2 at ω² = ω²₀ + 4κ/m like every even N.

Mistuning (:class:`Mistuning`): per-blade deviations of the structural stiffness at rest
(K₀,j = (1 + k_j)K₀; for the paper's blade the blade spring K_t(1 + k_j)), the absorber
tuning ñ_j = ñ(1 + t_j), the mass ratio μ_j = μ(1 + m_j), the restitution e_j = e + r_j
(absolute) and the rattle space (stops at ±(1 + g_j)), given as a pattern or drawn with
:meth:`Mistuning.random` (normal or uniform, with a seed). The disk's damping is modal: the
sector's ratios (ζ₁, ζ₂), each repeated N times in ascending order of frequency (the lower N
modes are the first blade family while the two families do not overlap; with ζ₁ = ζ₂ the
assignment does not matter).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from ._structure import EngineOrderForcing, Stops, Structure
from .paper_blade import _parameters, paper_blade
from .parameters import ParameterError, Parameters, check_range

__all__ = [
    "DESIGN_DISTRIBUTIONS",
    "DISTRIBUTIONS",
    "MAX_BLADES",
    "DiskDesign",
    "Mistuning",
    "bladed_disk",
    "coupling_from_frequencies",
    "disk_design",
    "excited_harmonic",
]

#: Distributions :meth:`Mistuning.random` draws from.
DISTRIBUTIONS = ("normal", "uniform")
#: Largest number of blades (the disk has N·s coordinates).
MAX_BLADES = 512
_FIELDS = ("stiffness", "tuning", "mass_ratio", "restitution", "gap")


def _check_blades(n_blades: Any) -> int:
    if (isinstance(n_blades, bool) or not isinstance(n_blades, int | np.integer | float)
            or not float(n_blades).is_integer() or not 1 <= n_blades <= MAX_BLADES):
        raise ParameterError("n_blades", n_blades, f"an integer in [1, {MAX_BLADES}]")
    return int(n_blades)


@dataclasses.dataclass(frozen=True)
class Mistuning:
    """Per-blade deviations of a bladed disk from its tuned design.

    Each field is None (no deviation) or one value per blade; relative deviations except
    ``restitution``.

    Parameters
    ----------
    stiffness : sequence of float, optional
        k_j: the sector's stiffness at rest becomes (1 + k_j)K₀ (the blade spring); > −1.
    tuning : sequence of float, optional
        t_j: absorber tuning ñ_j = ñ(1 + t_j) (paper sectors only); > −1.
    mass_ratio : sequence of float, optional
        m_j: μ_j = μ(1 + m_j) (paper sectors only); > −1.
    restitution : sequence of float, optional
        r_j: e_j = e + r_j, which must stay in [0, 1].
    gap : sequence of float, optional
        g_j: the stops of sector j at (1 + g_j) times the tuned ones (rattle space); > −1.
    description : str
        How the pattern was made (kept in the structure's attrs), e.g.
        ``"normal seed=3 stiffness=0.02"``.

    Examples
    --------
    >>> Mistuning(stiffness=(0.01, -0.01)).n_blades
    2
    >>> Mistuning.random(4, stiffness=0.02, seed=1).description
    'normal seed=1 stiffness=0.02'
    """

    stiffness: tuple[float, ...] | None = None
    tuning: tuple[float, ...] | None = None
    mass_ratio: tuple[float, ...] | None = None
    restitution: tuple[float, ...] | None = None
    gap: tuple[float, ...] | None = None
    description: str = "pattern"

    def __post_init__(self) -> None:
        n = None
        for name in _FIELDS:
            v = getattr(self, name)
            if v is None:
                continue
            try:
                a = np.atleast_1d(np.asarray(v, dtype=float)) if not isinstance(v, str) else None
            except (TypeError, ValueError):
                a = None
            if a is None or a.ndim != 1 or a.size == 0 or not np.all(np.isfinite(a)):
                raise ParameterError(f"mistuning.{name}", v, "finite values, one per blade")
            if n is not None and a.size != n:
                raise ParameterError(f"mistuning.{name}", f"<{a.size} values>",
                                     f"{n} values (one per blade, as the other fields)")
            n = a.size
            if name != "restitution" and np.any(a <= -1.0):
                j = int(np.flatnonzero(a <= -1.0)[0])
                raise ParameterError(f"mistuning.{name}[{j}]", float(a[j]),
                                     "> -1 (a relative deviation)")
            object.__setattr__(self, name, tuple(float(x) for x in a))
        if not isinstance(self.description, str):
            raise ParameterError("mistuning.description", self.description, "a string")

    @property
    def n_blades(self) -> int | None:
        """Number of blades the pattern is for (None if it has no deviation at all)."""
        for name in _FIELDS:
            v = getattr(self, name)
            if v is not None:
                return len(v)
        return None

    @property
    def is_zero(self) -> bool:
        """Whether every deviation is 0 (a tuned disk)."""
        return all(getattr(self, f) is None or not any(getattr(self, f)) for f in _FIELDS)

    def deviations(self, name: str, n_blades: int) -> np.ndarray:
        """The deviations of field ``name`` (zeros if not given), shape (N,).

        Parameters
        ----------
        name : str
            One of stiffness, tuning, mass_ratio, restitution, gap.
        n_blades : int
            N, checked against the pattern's length.

        Returns
        -------
        ndarray
        """
        if name not in _FIELDS:
            raise ParameterError("name", name, f"one of {', '.join(_FIELDS)}")
        v = getattr(self, name)
        if v is None:
            return np.zeros(n_blades)
        if len(v) != n_blades:
            raise ParameterError(f"mistuning.{name}", f"<{len(v)} values>",
                                 f"{n_blades} values, one per blade")
        return np.array(v)

    @classmethod
    def random(cls, n_blades: int, *, stiffness: float = 0.0, tuning: float = 0.0,
               mass_ratio: float = 0.0, restitution: float = 0.0, gap: float = 0.0,
               distribution: str = "normal", seed: int = 0) -> Mistuning:
        """Independent random deviations of every blade, reproducible from ``seed``.

        Parameters
        ----------
        n_blades : int
            N in [1, 512].
        stiffness, tuning, mass_ratio, restitution, gap : float
            Level of each field's deviations, in [0, 1] (0: none): the standard deviation
            (``"normal"``) or the half-width (``"uniform"``, deviations in [−w, w]).
        distribution : {"normal", "uniform"}
            The distribution of every deviation (zero mean).
        seed : int
            Seed of :func:`numpy.random.default_rng` (≥ 0); the fields are drawn in the order
            stiffness, tuning, mass_ratio, restitution, gap, N values each.

        Returns
        -------
        Mistuning
            With ``description`` naming the distribution, the seed and the levels.
        """
        n = _check_blades(n_blades)
        if distribution not in DISTRIBUTIONS:
            raise ParameterError("distribution", distribution, f"one of {', '.join(DISTRIBUTIONS)}")
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise ParameterError("seed", seed, "an integer ≥ 0")
        levels = {"stiffness": stiffness, "tuning": tuning, "mass_ratio": mass_ratio,
                  "restitution": restitution, "gap": gap}
        rng = np.random.default_rng(int(seed))
        out: dict[str, Any] = {}
        for name, level in levels.items():
            w = check_range(name, level, 0.0, 1.0)
            draw = (rng.standard_normal(n) if distribution == "normal"
                    else rng.uniform(-1.0, 1.0, n))
            if w:
                out[name] = tuple(w * draw)
        text = " ".join(f"{k}={v:g}" for k, v in levels.items() if v)
        return cls(**out, description=f"{distribution} seed={int(seed)} {text}".strip())

    @classmethod
    def alternating(cls, n_blades: int, **amplitudes: float) -> Mistuning:
        """The pattern +a, −a, +a, … (intentional, alternating mistuning).

        Parameters
        ----------
        n_blades : int
            N in [1, 512].
        **amplitudes : float
            Field name (stiffness, tuning, mass_ratio, restitution, gap) → a; e.g.
            ``tuning=0.01`` alternates ñ_j = ñ(1 ± 0.01).

        Returns
        -------
        Mistuning
        """
        n = _check_blades(n_blades)
        sign = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
        out = {}
        for name, a in amplitudes.items():
            if name not in _FIELDS:
                raise ParameterError(name, a, f"a field: one of {', '.join(_FIELDS)}",
                                     problem="is not known")
            out[name] = tuple(check_range(name, a, -1.0, 1.0, lo_open=True) * sign)
        text = " ".join(f"{k}={v:g}" for k, v in amplitudes.items())
        return cls(**out, description=f"alternating {text}".strip())


def excited_harmonic(order: Any, n_blades: int) -> int:
    """The nodal diameter h ∈ [0, N/2] an engine order n excites: h ≡ ±n (mod N).

    Parameters
    ----------
    order : int
        Engine order n ≥ 1 (an integer: the excitation is periodic around the disk).
    n_blades : int
        N in [1, 512].

    Returns
    -------
    int

    Examples
    --------
    >>> excited_harmonic(3, 12), excited_harmonic(10, 12), excited_harmonic(13, 12)
    (3, 2, 1)
    """
    n = _check_blades(n_blades)
    o = check_range("order", order, 0.0, lo_open=True, fractions=True)
    if n > 1 and not o.is_integer():
        raise ParameterError("order", order, f"an integer for a disk of N = {n} blades "
                             "(the excitation must be periodic around the disk)")
    r = int(round(o)) % n
    return min(r, n - r)


def coupling_from_frequencies(omega_zero: float, omega_h: float, n_blades: int,
                              h: int | None = None) -> float:
    """The coupling κ from the first blade family's frequencies at two nodal diameters.

    At rest (σ = 0) the absorber carries no stiffness and the paper's blade family has
    ω_h² = ω₀²(1 + 2κ(1 − cos 2πh/N)) (docs/theory.md, "A bladed disk"), so two measured
    frequencies give κ = (ω_h²/ω₀² − 1)/(2(1 − cos 2πh/N)); for h = N/2 (even N) that is
    (ω²_{N/2}/ω₀² − 1)/4.

    Parameters
    ----------
    omega_zero : float
        ω₀ > 0, the frequency of the zero-nodal-diameter mode (any unit).
    omega_h : float
        ω_h ≥ ω₀, the frequency of nodal diameter h (same unit).
    n_blades : int
        N in [2, 512].
    h : int, optional
        The nodal diameter of ``omega_h``, 1 ≤ h ≤ N/2 (default ⌊N/2⌋).

    Returns
    -------
    float
        κ ≥ 0, dimensionless (coupling spring over the blade spring K_t).

    Examples
    --------
    >>> round(coupling_from_frequencies(1.0, 1.1, 24), 6)
    0.0525
    """
    n = _check_blades(n_blades)
    if n < 2:
        raise ParameterError("n_blades", n_blades, "≥ 2 (one blade has no nodal diameters)")
    w0 = check_range("omega_zero", omega_zero, 0.0, lo_open=True)
    wh = check_range("omega_h", omega_h, w0)
    hh = n // 2 if h is None else h
    if isinstance(hh, bool) or not isinstance(hh, int | np.integer) or not 1 <= hh <= n // 2:
        raise ParameterError("h", h, f"an integer in [1, {n // 2}]")
    return ((wh / w0) ** 2 - 1.0) / (2.0 * (1.0 - math.cos(2.0 * math.pi * hh / n)))


def _sector(source: Any) -> tuple[Structure, Parameters | None, dict[str, Any]]:
    if isinstance(source, Structure):
        return source, None, dict(source.attrs)
    p, physical = _parameters(source)
    return paper_blade(p), p, physical


def _mistuned_sector(base: Structure, p: Parameters | None, mis: Mistuning, j: int,
                     n: int) -> Structure:
    """Sector j with its deviations applied."""
    d = {f: float(mis.deviations(f, n)[j]) for f in _FIELDS}
    if p is not None:
        changes = {}
        if d["tuning"]:
            changes["tuning"] = p.tuning * (1.0 + d["tuning"])
        if d["mass_ratio"]:
            changes["mass_ratio"] = p.mass_ratio * (1.0 + d["mass_ratio"])
        if d["restitution"]:
            e = p.restitution + d["restitution"]
            if not 0.0 <= e <= 1.0:
                raise ParameterError(f"mistuning.restitution[{j}]", d["restitution"],
                                     f"such that e + r_j is in [0, 1] (e = {p.restitution:g})")
            changes["restitution"] = e
        s = paper_blade(p.replace(**changes)) if changes else base
    else:
        for f in ("tuning", "mass_ratio"):
            if d[f]:
                raise ParameterError(f"mistuning.{f}", getattr(mis, f),
                                     "None for a sector given as a Structure (the paper's "
                                     "sector only: give Parameters)")
        s = base
        if d["restitution"]:
            stops = []
            for st in s.stops:
                e = st.restitution + d["restitution"]
                if not 0.0 <= e <= 1.0:
                    raise ParameterError(f"mistuning.restitution[{j}]", d["restitution"],
                                         f"such that e + r_j is in [0, 1] (e = {st.restitution:g})")
                stops.append(dataclasses.replace(st, restitution=e))
            s = s.replace(stops=tuple(stops))
    if d["gap"]:
        g = 1.0 + d["gap"]
        s = s.replace(stops=tuple(dataclasses.replace(st, lower=st.lower * g, upper=st.upper * g)
                                  for st in s.stops))
    return s


def bladed_disk(params: Any, n_blades: int, coupling: float,
                mistuning: Mistuning | None = None, *, blade: int = 0,
                wave: str = "backward") -> Structure:
    """N blade–absorber sectors on a disk, coupled blade to blade, with engine-order forcing.

    Parameters
    ----------
    params : Parameters, Design, DesignFile or Structure
        The sector: the paper's blade with its absorber (from its dimensionless parameters
        or a physical design, as :func:`~tunedimpact.structures.paper_blade`), or any sector
        Structure (e.g. :func:`~tunedimpact.structures.multi_absorber_blade`), whose forcing
        (shape, order, phases, amplitude f), stops and damping every sector copies.
    n_blades : int
        N in [1, 512].
    coupling : float
        κ ≥ 0 (≤ 1e6), the blade-to-blade coupling stiffness through the disk over the blade
        spring K_t: the blade row of sector j gets κ(2x_j − x_{j−1} − x_{j+1}). See
        :func:`coupling_from_frequencies` for κ from two nodal-diameter frequencies.
    mistuning : Mistuning, optional
        Per-blade deviations (default: a tuned disk).
    blade : int
        The sector coordinate the disk couples, in [0, s) (default 0, the paper's x).
    wave : {"backward", "forward"}
        Blade j forced by f cos(nστ ∓ 2πnj/N); "backward" (−, the default) is a pattern at
        rest in the absolute frame with j counted against the rotation (module notes).

    Returns
    -------
    Structure
        Coordinates ``x_0, y_0, …`` (the sector's names with ``_j``), their units, one
        :class:`~tunedimpact.structures.Stops` per absorber (on y_j, with the sector's impact
        law embedded), modal damping as in the module notes, and ``attrs`` recording the
        builder (``structure = "bladed_disk"``, ``n_blades``, ``coupling``, ``sector_dof``,
        ``blade_coordinate``, ``wave``, ``mistuning``, ``mistuned``) and the sector's
        parameters.

    Raises
    ------
    ParameterError
        A bad N, κ, wave, blade, mistuning length or value, a non-integer engine order for
        N ≥ 2, or a sector whose damping is not modal or constant.

    Examples
    --------
    >>> d = bladed_disk(Parameters(), 3, 0.05)
    >>> d.names, d.constrained
    (('x_0', 'y_0', 'x_1', 'y_1', 'x_2', 'y_2'), (1, 3, 5))
    """
    n = _check_blades(n_blades)
    kappa = check_range("coupling", coupling, 0.0, 1e6)
    if wave not in ("backward", "forward"):
        raise ParameterError("wave", wave, "one of backward, forward")
    if mistuning is None:
        mistuning = Mistuning(description="tuned")
    if not isinstance(mistuning, Mistuning):
        raise ParameterError("mistuning", mistuning, "a Mistuning", problem="has the wrong type")
    if mistuning.n_blades not in (None, n):
        raise ParameterError("mistuning", f"<pattern for {mistuning.n_blades} blades>",
                             f"a pattern for N = {n} blades")
    base, p, extra = _sector(params)
    s = base.ndof
    if isinstance(blade, bool) or not isinstance(blade, int | np.integer) or not 0 <= blade < s:
        raise ParameterError("blade", blade, f"a coordinate index in [0, {s})")
    order = base.forcing.order
    if n > 1:
        excited_harmonic(order, n)  # refuses a non-integer order
    sectors = [_mistuned_sector(base, p, mistuning, j, n) for j in range(n)]
    k_dev = mistuning.deviations("stiffness", n)
    size = n * s
    mass = np.zeros((size, size))
    k0 = np.zeros((size, size))
    k1 = np.zeros((size, size))
    for j, sec in enumerate(sectors):
        sl = slice(j * s, (j + 1) * s)
        mass[sl, sl] = sec.mass
        k0[sl, sl] = (1.0 + k_dev[j]) * sec.stiffness0
        k1[sl, sl] = sec.stiffness1
    lap = np.zeros((size, size))
    if n > 1:
        for j in range(n):
            b = j * s + blade
            lap[b, b] += 2.0
            for nb in ((j - 1) % n, (j + 1) % n):
                lap[b, nb * s + blade] -= 1.0
    k0 += kappa * lap

    def exact(sigma: Any) -> np.ndarray:
        sig = np.asarray(sigma, dtype=float)
        out = np.zeros(sig.shape + (size, size))
        for j, sec in enumerate(sectors):
            sl = slice(j * s, (j + 1) * s)
            out[..., sl, sl] = sec.stiffness(sig)
            if k_dev[j]:
                out[..., sl, sl] += k_dev[j] * sec.stiffness0
        if n > 1:
            out += kappa * lap
        return out

    sign = -1.0 if wave == "backward" else 1.0
    shape = np.tile(base.forcing.shape, n)
    phase = np.concatenate([np.asarray(base.forcing.phase)
                            + (sign * 2.0 * math.pi * order * j / n if n > 1 else 0.0)
                            for j in range(n)])
    forcing = EngineOrderForcing(tuple(shape), order=base.forcing.order,
                                 phase=tuple(phase), amplitude=base.forcing.amplitude)
    stops = []
    for j, sec in enumerate(sectors):
        for st in sec.stops:
            u = None
            if st.direction is not None:
                u = np.zeros(size)
                u[j * s:(j + 1) * s] = st.direction
                u = tuple(u)
            stops.append(Stops(j * s + st.coordinate, st.lower, st.upper, st.restitution,
                               direction=u, law=st.law))
    modal = damping = None
    if base.modal_damping is not None:
        modal = tuple(z for z in base.modal_damping for _ in range(n))
    elif base.damping is not None:
        damping = np.kron(np.eye(n), base.damping)
    names = tuple(f"{nm}_{j}" for j in range(n) for nm in base.names)
    units = tuple(u for _ in range(n) for u in base.units)
    flat = {k: v for k, v in extra.items() if isinstance(v, str | int | float) and k != "structure"}
    attrs = {**flat, "structure": "bladed_disk", "sector": str(base.attrs.get("structure", "")),
             "n_blades": n, "coupling": kappa, "sector_dof": s, "blade_coordinate": int(blade),
             "wave": wave, "mistuning": mistuning.description,
             "mistuned": int(not mistuning.is_zero)}
    if p is not None:
        attrs.update(p.to_attrs())
    return Structure(
        mass=mass, stiffness0=k0, stiffness1=k1, forcing=forcing, stops=tuple(stops),
        modal_damping=modal, damping=damping, names=names, units=units,
        title=f"bladed disk of {n} sectors ({base.title or 'sector'}), κ = {kappa:g}"
              + (f", mistuned ({mistuning.description})" if not mistuning.is_zero else ""),
        exact_stiffness=exact, attrs=attrs,
    )


# -- the [disk] table of a design file -----------------------------------------------------
#: Distributions a design file's ``mistuning_distribution`` may name ("alternating": the
#: pattern ±level, :meth:`Mistuning.alternating`).
DESIGN_DISTRIBUTIONS = (*DISTRIBUTIONS, "alternating")
_DISK_KEYS = ("n_blades", "coupling", "frequency_zero", "frequency_h", "nodal_diameter",
              "wave", "mistuning_level", "mistuning_field", "mistuning_distribution",
              "mistuning_seed", "mistuning_samples")


@dataclasses.dataclass(frozen=True)
class DiskDesign:
    """A bladed disk of a design file's blade: its ``[disk]`` table (:func:`disk_design`).

    Parameters
    ----------
    n_blades : int
        N in [1, 512].
    coupling : float
        κ ≥ 0 (given, or from two measured nodal-diameter frequencies by
        :func:`coupling_from_frequencies`).
    wave : {"backward", "forward"}
        The engine-order wave (:func:`bladed_disk`).
    mistuning_level : float
        Level in [0, 1] of the random or alternating deviations (0: tuned).
    mistuning_field : str
        The mistuned property: stiffness, tuning, mass_ratio, restitution or gap.
    mistuning_distribution : {"normal", "uniform", "alternating"}
        How the deviations are made.
    mistuning_seed : int
        Seed (≥ 0) of the first random sample.
    mistuning_samples : int
        Monte Carlo samples (≥ 1) for ``tunedimpact disk mistuning``.
    frequencies : tuple or None
        (ω₀, ω_h, h) in rad/s when κ came from measured frequencies, for the record.

    Examples
    --------
    >>> DiskDesign(24, 0.0525).mistuning() is None
    True
    """

    n_blades: int
    coupling: float
    wave: str = "backward"
    mistuning_level: float = 0.0
    mistuning_field: str = "stiffness"
    mistuning_distribution: str = "normal"
    mistuning_seed: int = 0
    mistuning_samples: int = 100
    frequencies: tuple[float, float, int] | None = None

    def mistuning(self, sample: int = 0) -> Mistuning | None:
        """The mistuning of sample ``sample`` (seed ``mistuning_seed + sample``), or None.

        Parameters
        ----------
        sample : int
            ≥ 0.

        Returns
        -------
        Mistuning or None
            None for a tuned disk (level 0).
        """
        if not self.mistuning_level:
            return None
        kw = {self.mistuning_field: self.mistuning_level}
        if self.mistuning_distribution == "alternating":
            return Mistuning.alternating(self.n_blades, **kw)
        return Mistuning.random(self.n_blades, **kw, distribution=self.mistuning_distribution,
                                seed=self.mistuning_seed + int(sample))

    def structure(self, params: Any, sample: int = 0) -> Structure:
        """The disk of this design's sector (mistuned as sample ``sample``).

        Parameters
        ----------
        params : Parameters, Design or DesignFile
            The sector (as :func:`bladed_disk`).
        sample : int
            Mistuning sample, ≥ 0.

        Returns
        -------
        Structure
        """
        return bladed_disk(params, self.n_blades, self.coupling, self.mistuning(sample),
                           wave=self.wave)


def disk_design(table: Any, source: str = "the design file") -> DiskDesign:
    """Read a design file's ``[disk]`` table.

    Keys: ``n_blades`` (required); the coupling either as ``coupling`` = κ or as two
    measured frequencies of the first blade family at rest, ``frequency_zero`` (nodal
    diameter 0) and ``frequency_h`` (nodal diameter ``nodal_diameter``, default ⌊N/2⌋),
    strings with units ("45 Hz", "282 rad/s"), κ = (ω_h²/ω₀² − 1)/(2(1 − cos 2πh/N))
    (:func:`coupling_from_frequencies`); ``wave``; ``mistuning_level`` (default 0),
    ``mistuning_field`` (stiffness), ``mistuning_distribution`` (normal, uniform or
    alternating), ``mistuning_seed`` (0) and ``mistuning_samples`` (100).

    Parameters
    ----------
    table : dict
        The parsed table.
    source : str
        The file, for messages.

    Returns
    -------
    DiskDesign

    Raises
    ------
    ParameterError
        Naming the key (``disk.n_blades``), the value and what is allowed.
    """
    from .units import parse_quantity

    if not isinstance(table, dict):
        raise ParameterError("disk", table, f"a table [disk] (in {source})")
    for k, v in table.items():
        if k not in _DISK_KEYS:
            raise ParameterError(f"disk.{k}", v, f"one of {', '.join(_DISK_KEYS)} (in {source})",
                                 problem="is not a known key")

    def whole(key: str, default: Any, lo: int, hi: int) -> int:
        v = table.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise ParameterError(f"disk.{key}", v, f"an integer in [{lo}, {hi}] (in {source})")
        return v

    def number(key: str, default: float, lo: float, hi: float) -> float:
        v = table.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise ParameterError(f"disk.{key}", v, f"a number in [{lo:g}, {hi:g}] (in {source})",
                                 problem="has the wrong type")
        return check_range(f"disk.{key}", v, lo, hi)

    def choice(key: str, default: str, allowed: tuple[str, ...]) -> str:
        v = table.get(key, default)
        if v not in allowed:
            raise ParameterError(f"disk.{key}", v, f"one of {', '.join(allowed)} (in {source})")
        return v

    if "n_blades" not in table:
        raise ParameterError("disk.n_blades", None, f"given: the number of blades N in "
                             f"[1, {MAX_BLADES}] (in {source})", problem="is missing")
    n = whole("n_blades", None, 1, MAX_BLADES)
    freq_keys = [k for k in ("frequency_zero", "frequency_h") if k in table]
    frequencies = None
    if "coupling" in table:
        if freq_keys or "nodal_diameter" in table:
            bad = (freq_keys or ["nodal_diameter"])[0]
            raise ParameterError(f"disk.{bad}", table[bad], "absent when disk.coupling is "
                                 f"given (κ, or two frequencies: one of them; in {source})")
        kappa = number("coupling", 0.0, 0.0, 1e6)
    elif freq_keys:
        if len(freq_keys) != 2:
            missing = "frequency_h" if "frequency_zero" in table else "frequency_zero"
            raise ParameterError(f"disk.{missing}", None, "given with the other frequency "
                                 f"(a string with a unit, e.g. \"45 Hz\"; in {source})",
                                 problem="is missing")
        w = []
        for k in ("frequency_zero", "frequency_h"):
            if not isinstance(table[k], str):
                raise ParameterError(f"disk.{k}", table[k], f'a frequency with a unit, e.g. '
                                     f'"45 Hz" (in {source})', problem="has the wrong type")
            w.append(parse_quantity(table[k], "angular_speed", f"disk.{k}"))
        if n < 2:
            raise ParameterError("disk.n_blades", n, "≥ 2 to derive the coupling from two "
                                 f"nodal-diameter frequencies (give coupling; in {source})")
        h = whole("nodal_diameter", n // 2, 1, n // 2)
        if w[1] < w[0]:  # say it in the file's units, not in rad/s
            raise ParameterError("disk.frequency_h", table["frequency_h"],
                                 f"≥ disk.frequency_zero = {table['frequency_zero']!r} (the "
                                 f"disk stiffens nodal diameter h ≥ 1; in {source})")
        try:
            kappa = coupling_from_frequencies(w[0], w[1], n, h)
        except ParameterError as exc:
            key = {"omega_zero": "frequency_zero", "omega_h": "frequency_h",
                   "n_blades": "n_blades", "h": "nodal_diameter"}.get(exc.field, exc.field)
            raise ParameterError(f"disk.{key}", table.get(key, exc.value),
                                 f"{exc.allowed} (in {source})") from None
        frequencies = (w[0], w[1], h)
    else:
        raise ParameterError("disk.coupling", None, "given: κ ≥ 0, or frequency_zero and "
                             f"frequency_h (in {source})", problem="is missing")
    return DiskDesign(
        n_blades=n, coupling=kappa, wave=choice("wave", "backward", ("backward", "forward")),
        mistuning_level=number("mistuning_level", 0.0, 0.0, 1.0),
        mistuning_field=choice("mistuning_field", "stiffness", _FIELDS),
        mistuning_distribution=choice("mistuning_distribution", "normal",
                                      DESIGN_DISTRIBUTIONS),
        mistuning_seed=whole("mistuning_seed", 0, 0, 2**62),
        mistuning_samples=whole("mistuning_samples", 100, 1, 100_000),
        frequencies=frequencies)
