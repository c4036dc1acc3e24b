"""Size limits and memory estimates: work that is too big is refused before it starts.

Every size a user can ask for (grid points, impacts, recorded points, samples) has an upper
bound here, quoted in the option help and in the user guide. Within the bounds, a command
builds a :class:`Plan` (what it will compute and how much memory that takes) and hands it
to :func:`check_plan`, which refuses a plan whose memory exceeds what the machine has
available and otherwise says what will be done when the job is large.

The memory figures are *estimates*: bytes per unit of work, measured with ``tracemalloc``
on the reference runs named next to each constant, times the number of units. They count
the arrays the computation keeps (the result and its temporaries), not the Python
interpreter and the libraries already loaded (about 200 MB).
"""

from __future__ import annotations

import dataclasses
import math
import os
from typing import Any

from .structures.parameters import ParameterError

__all__ = [
    "Plan",
    "BudgetError",
    "available_memory",
    "check_plan",
    "check_size",
    "format_bytes",
    "count",
    "MAX_ORBIT_POINTS",
    "MAX_ORBIT_PERIOD",
    "MAX_TABLE_ROWS",
    "MAX_BIFURCATION_POINTS",
    "MAX_TRANSIENT_IMPACTS",
    "MAX_RECORD_IMPACTS",
    "MAX_SIMULATION_IMPACTS",
    "MAX_DENSE_SAMPLES",
    "MAX_PERIODS",
    "MAX_WORKERS_PER_CORE",
]

#: ``orbits --points``: σ grid points of a symmetric-orbit curve (≈ 2.5 kB and 50 µs each).
MAX_ORBIT_POINTS = 1_000_000
#: ``orbits --period``: the largest (odd) period N, flights of N·T/2.
MAX_ORBIT_PERIOD = 999
#: ``orbits --rows``: rows of the printed table.
MAX_TABLE_ROWS = 10_000
#: ``bifurcation --points``: σ grid points of one sweep.
MAX_BIFURCATION_POINTS = 100_000
#: ``bifurcation --transient`` (impacts discarded per σ), ``simulate --transient`` and a
#: bifurcation study's ``transient_impacts``.
MAX_TRANSIENT_IMPACTS = 100_000_000
#: ``bifurcation --record`` and a bifurcation study's ``record_impacts``: impacts recorded
#: per σ (each kept as a Poincaré point).
MAX_RECORD_IMPACTS = 1_000_000
#: ``simulate --impacts``: impacts of one run (each is kept in the impact log).
MAX_SIMULATION_IMPACTS = 1_000_000_000
#: ``simulate --dense-dt``: the dense trajectory has at most this many samples (the limit of
#: :func:`tunedimpact.engine.simulate.simulate`).
MAX_DENSE_SAMPLES = 50_000_000
#: A peak-response study's ``transient_periods`` and ``record_periods``.
MAX_PERIODS = 10_000_000
#: ``study --workers``: worker processes per core of the machine (each is a Python process
#: with NumPy, Numba and Dask loaded; more than a few per core only adds switching).
MAX_WORKERS_PER_CORE = 4

# Bytes per unit, measured with tracemalloc (peak of the traced allocations / units):
#: simulate: impact log + flight segments + chunk buffers, 100k and 400k impacts at σ = 0.33
#: (203-224 B; with chatter there are up to two segments per impact, hence the margin).
BYTES_PER_IMPACT = 300
#: simulate: the run as a Dataset for ``--out`` (105 B per impact, measured).
BYTES_PER_IMPACT_OUT = 110
#: simulate: dense trajectory samples (time + state + evaluation temporaries, 81 B measured).
BYTES_PER_SAMPLE = 90
#: orbits: response curve + located bifurcations, 2,000 and 20,000 σ points (2.17 kB).
BYTES_PER_ORBIT_POINT = 2_500
#: bifurcation: the Poincaré arrays (x, ẋ, ẏ, phase per sweep, stacked, spread temporaries),
#: 73-86 B per (sweep, σ, recorded impact) measured.
BYTES_PER_POINCARE_POINT = 90
#: bifurcation: one σ's run (impact log of the transient and the record, and the Lyapunov
#: Jacobians of the recorded impacts): 250 B per transient impact, 650 B per recorded one.
BYTES_PER_TRANSIENT_IMPACT = 250
BYTES_PER_RECORDED_IMPACT = 650


class BudgetError(ParameterError):
    """A request is larger than its documented bound or than the available memory.

    A :class:`~tunedimpact.structures.parameters.ParameterError`, so the command line prints it as one line
    (exit code 2) like every other bad value.

    Parameters
    ----------
    message : str
        The whole message (option, value, allowed range or the memory figures).
    field : str
        The option or quantity concerned.
    value : object
        The value given.
    allowed : str
        What would be accepted.
    """

    def __init__(self, message: str, field: str = "", value: Any = None, allowed: str = ""):
        self.field, self.value, self.allowed = field, value, allowed
        ValueError.__init__(self, message)


def format_bytes(n: float) -> str:
    """``n`` bytes as a short human-readable string (``"1.5 GB"``, decimal units).

    Parameters
    ----------
    n : float
        Bytes (≥ 0).

    Returns
    -------
    str
    """
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if abs(n) < 1000 or unit == "PB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.3g} {unit}"
        n /= 1000.0
    return f"{n:.3g} PB"  # pragma: no cover - the loop always returns


def available_memory() -> int | None:
    """Memory the operating system can give this process now, in bytes.

    ``psutil.virtual_memory().available`` (psutil comes with dask.distributed); without
    psutil, ``MemAvailable`` of ``/proc/meminfo``. ``TUNEDIMPACT_MEMORY_LIMIT`` (bytes), if
    set, caps the figure (e.g. the share of a machine a batch job may use).

    Returns
    -------
    int or None
        Bytes, or None where neither source exists (then no plan is refused for memory).
    """
    avail: int | None = None
    try:
        import psutil

        avail = int(psutil.virtual_memory().available)
    except Exception:  # no psutil, or a sandbox that hides the figures
        try:
            with open("/proc/meminfo") as fh:
                for line in fh:
                    if line.startswith("MemAvailable:"):
                        avail = int(line.split()[1]) * 1024
                        break
        except OSError:
            avail = None
    cap = os.environ.get("TUNEDIMPACT_MEMORY_LIMIT")
    if cap:
        try:
            limit = int(float(cap))  # inf: OverflowError, nan: ValueError
            if limit <= 0:
                raise ValueError
        except (ValueError, OverflowError):
            raise BudgetError(f"TUNEDIMPACT_MEMORY_LIMIT = {cap!r} is not valid: must be a "
                              "positive, finite number of bytes", "TUNEDIMPACT_MEMORY_LIMIT",
                              cap, "a positive, finite number of bytes") from None
        avail = limit if avail is None else min(avail, limit)
    return avail


def check_size(name: str, value: Any, lo: int, hi: int) -> int:
    """An integer size option in ``[lo, hi]``, or a :class:`BudgetError` naming it.

    Parameters
    ----------
    name : str
        Option name for the message (``"--points"``).
    value : int
        The value given.
    lo, hi : int
        Inclusive bounds.

    Returns
    -------
    int

    Raises
    ------
    BudgetError
        ``--points = 100000000 is out of range: must be an integer in [1, 100000]``.
    """
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise BudgetError(f"{name} = {value!r} is out of range: must be an integer in "
                          f"[{lo}, {hi}]", name, value, f"an integer in [{lo}, {hi}]")
    return value


@dataclasses.dataclass(frozen=True)
class Plan:
    """What a job will compute and the memory it needs, before it starts.

    Attributes
    ----------
    command : str
        The job (``"bifurcation"``).
    work : str
        What will be computed, in words with the counts (``"2 sweeps × 101 σ × 2200
        impacts = 444,400 impacts"``).
    memory : int
        Estimated peak memory of the job's arrays, bytes.
    how : str
        How ``memory`` was computed (bytes per unit × units).
    large : bool
        Announce the plan even when it fits (a long job).
    """

    command: str
    work: str
    memory: int
    how: str
    large: bool = False

    def line(self) -> str:
        """The plan as one line: ``command: work; estimated memory M (how)``."""
        return (f"{self.command}: {self.work}; estimated memory {format_bytes(self.memory)} "
                f"({self.how})")


#: Plans estimated above this much memory are announced even when not marked large.
ANNOUNCE_BYTES = 500_000_000


def check_plan(plan: Plan, announce=None) -> None:
    """Refuse a plan that needs more memory than is available; announce a large one.

    Parameters
    ----------
    plan : Plan
    announce : callable, optional
        ``announce(line)`` prints the plan (to stderr); called when the plan is large or
        needs more than :data:`ANNOUNCE_BYTES`.

    Raises
    ------
    BudgetError
        With the estimate, how it was computed and the available memory.
    """
    avail = available_memory()
    if avail is not None and plan.memory > avail:
        raise BudgetError(
            f"{plan.command}: {plan.work} needs an estimated {format_bytes(plan.memory)} "
            f"({plan.how}) but {format_bytes(avail)} of memory is available: ask for less",
            plan.command, plan.memory, f"at most {avail} bytes",
        )
    if announce is not None and (plan.large or plan.memory > ANNOUNCE_BYTES):
        announce(plan.line())


def count(n: float) -> str:
    """An integer count with thousands separators (``444,400``); ``3.17e+16`` past 10¹⁵.

    Parameters
    ----------
    n : float
        The count.

    Returns
    -------
    str
    """
    if not math.isfinite(n):
        return str(n)
    return f"{int(n):,}" if abs(n) < 1e15 else f"{float(n):.3g}"


#: study: per stored point, besides the outputs: the status (1 B) and the message (an object
#: reference and its string, 16 B for the empty message of a point that succeeded).
STUDY_POINT_OVERHEAD = 17
#: study: the driver's peak while :func:`tunedimpact.studies.study.open_study` loads the store is
#: twice the stored size (65 B per point measured for 33 B stored, 100,000-point modes study).
STUDY_LOAD_FACTOR = 2
