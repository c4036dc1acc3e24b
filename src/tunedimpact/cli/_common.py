"""Option types and input resolution shared by the subcommands (linear, simulate, orbits, ...).

Decorate a Typer command with :func:`with_parameter_options` to give it ``--design`` and
every parameter override option; the command receives them as one dict ``inputs`` and passes
it to :func:`parameters_from_cli` (or :func:`inputs_from_cli` to get the ``[operating]``
table of a design file too)::

    @app.command("simulate")
    @with_parameter_options
    def simulate_command(inputs: dict, sigma: SigmaOpt = "0.33", ...):
        params, phys = parameters_from_cli(**inputs)

Every problem raises :class:`~tunedimpact.structures.parameters.ParameterError` or
:class:`~tunedimpact.cli.UserError`, which :func:`tunedimpact.cli.main` prints as one line
with exit code 2.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import re
import typing
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from ..structures.parameters import PARAMETER_FIELDS, ParameterError, Parameters
from ..structures.units import Design, DesignFile, load_design, parse_quantity, sigma_from_speed
from ._app import UserError

__all__ = [
    "AlphaOpt",
    "DeltaOpt",
    "DesignOpt",
    "ForceOpt",
    "GammaOpt",
    "ImpactLawOpt",
    "JsonOpt",
    "MassRatioOpt",
    "OrderOpt",
    "RestitutionOpt",
    "SpeedOpt",
    "TuningOpt",
    "Zeta1Opt",
    "Zeta2Opt",
    "inputs_from_cli",
    "parameters_from_cli",
    "sigma_from_cli",
    "with_parameter_options",
    "make_console",
    "lazy_progress",
    "print_json",
    "package_version",
]

_PANEL = "Parameters (override the design file)"

DesignOpt = Annotated[
    Path | None,
    typer.Option(
        "--design",
        "-d",
        help="Design file (TOML) with a \\[design] or \\[parameters] table.",
        dir_okay=False,
    ),
]
MassRatioOpt = Annotated[
    float | None, typer.Option("--mass-ratio", help="μ = m/M ≥ 0.", rich_help_panel=_PANEL)
]
AlphaOpt = Annotated[
    float | None,
    typer.Option("--alpha", help="α in (0, 1): absorber position.", rich_help_panel=_PANEL),
]
DeltaOpt = Annotated[
    float | None, typer.Option("--delta", help="δ = R/L ≥ 0.", rich_help_panel=_PANEL)
]
TuningOpt = Annotated[
    float | None, typer.Option("--tuning", help="Tuning order ñ > 0.", rich_help_panel=_PANEL)
]
GammaOpt = Annotated[
    float | None,
    typer.Option("--gamma", help="γ = d/L > 0 (instead of --tuning).", rich_help_panel=_PANEL),
]
OrderOpt = Annotated[
    str | None,
    typer.Option("--order", help="Engine order n > 0 (e.g. 3 or 3/2).", rich_help_panel=_PANEL),
]
RestitutionOpt = Annotated[
    float | None,
    typer.Option(
        "--restitution", help="Coefficient of restitution e in [0, 1].", rich_help_panel=_PANEL
    ),
]
ForceOpt = Annotated[
    float | None, typer.Option("--force", help="Dimensionless force f ≥ 0.", rich_help_panel=_PANEL)
]
Zeta1Opt = Annotated[
    float | None,
    typer.Option("--zeta1", help="Modal damping ratio ζ₁ in [0, 1).", rich_help_panel=_PANEL),
]
Zeta2Opt = Annotated[
    float | None,
    typer.Option("--zeta2", help="Modal damping ratio ζ₂ in [0, 1).", rich_help_panel=_PANEL),
]
ImpactLawOpt = Annotated[
    str | None,
    typer.Option("--impact-law", help="Impact law: paper or pivot.", rich_help_panel=_PANEL),
]
SpeedOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--speed",
        help="Rotor speed: σ (plain number) or with a unit ('900rpm', '94 rad/s'; needs a "
        "physical design). Repeat for several.",
    ),
]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")]

_OVERRIDES = PARAMETER_FIELDS


_PARAMETER_OPTIONS: dict[str, Any] = {
    "design": DesignOpt,
    "mass_ratio": MassRatioOpt,
    "alpha": AlphaOpt,
    "delta": DeltaOpt,
    "tuning": TuningOpt,
    "gamma": GammaOpt,
    "order": OrderOpt,
    "restitution": RestitutionOpt,
    "force": ForceOpt,
    "zeta1": Zeta1Opt,
    "zeta2": Zeta2Opt,
    "impact_law": ImpactLawOpt,
}


def make_console(*, stderr: bool = False):
    """A Rich console; when the output is not a terminal (a pipe, a log file) it is 160
    columns wide, since Rich's 80-column fallback truncates the result tables, unless
    ``COLUMNS`` is set (then that width, as for a terminal).

    Parameters
    ----------
    stderr : bool
        Print to standard error (progress and messages) instead of standard output.

    Returns
    -------
    rich.console.Console
    """
    import os
    import sys

    from rich.console import Console

    stream = sys.stderr if stderr else sys.stdout
    tty = hasattr(stream, "isatty") and stream.isatty()
    cols = os.environ.get("COLUMNS", "")
    width = None if tty else int(cols) if cols.isdigit() and int(cols) > 0 else 160
    return Console(stderr=stderr, width=width)


def print_table(console, table) -> None:
    """Print a Rich table, or its rows as ``name=value`` records when it would not fit.

    A wide table squeezed into a narrow terminal folds or elides its numbers; below its
    natural width each row is printed instead as ``column=value`` pairs, wrapped between
    pairs (a value with spaces, e.g. a note, may wrap between its words).

    Parameters
    ----------
    console : rich.console.Console
    table : rich.table.Table
    """
    from rich.measure import Measurement

    width = console.width
    natural = Measurement.get(console, console.options.update_width(10_000), table).maximum
    if natural <= width:
        console.print(table)
        return
    if table.title:
        console.print(str(table.title), markup=False, highlight=False)
    names = [str(c.header).replace(" ", "") for c in table.columns]
    cells = [[str(v) for v in c.cells] for c in table.columns]
    for i in range(table.row_count):
        words: list[str] = []
        for j, name in enumerate(names):
            pair = f"{name}={cells[j][i]}"
            # A pair longer than the line may break inside its value, between words.
            words.extend([pair] if len(pair) < width - 4 else pair.split(" "))
        line = "•"
        for w in words:
            if len(line) + 1 + len(w) > width and line.strip("• "):
                console.print(line, soft_wrap=True, markup=False, highlight=False)
                line = " "
            line = f"{line} {w}"
        console.print(line, soft_wrap=True, markup=False, highlight=False)
    if table.caption:
        console.print(str(table.caption), markup=False, highlight=False)


class lazy_progress:  # noqa: N801 - used like a function in `with`
    """A Rich progress bar that appears with the first report, not before.

    Input errors are usually found before any work is done; starting the bar lazily keeps
    such an error the only line on the terminal.

    Parameters
    ----------
    description : str
        Label of the bar.
    total : int
        Initial total (updated by each report).
    console : rich.console.Console
        Where to draw.
    """

    def __init__(self, description: str, total: int, console):
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeRemainingColumn,
        )

        self._bar = Progress(TextColumn("[bold]{task.description}"), BarColumn(),
                             MofNCompleteColumn(), TimeRemainingColumn(), console=console)
        self._task = self._bar.add_task(description, total=total)
        self._started = False

    def __call__(self, done: int, total: int) -> None:
        if not self._started:
            self._bar.start()
            self._started = True
        self._bar.update(self._task, completed=done, total=total)

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        if self._started:
            if exc[0] is None:
                self._bar.stop()
                return
            # An error or interrupt: its one line replaces the bar (which, off a terminal,
            # would still leave a line of its own behind).
            console = self._bar.console
            self._bar.live.transient = True
            if not console.is_terminal:
                import io

                kept, console.file = console.file, io.StringIO()
                try:
                    self._bar.stop()
                finally:
                    console.file = kept
            else:
                self._bar.stop()


def with_parameter_options(command):
    """Give a Typer command ``--design`` and all parameter override options.

    The options are added to the command's signature (so Typer shows and parses them) and
    handed to the command as one keyword argument ``inputs``: a dict with ``design`` and the
    overrides, ready for ``parameters_from_cli(**inputs)`` or ``inputs_from_cli(**inputs)``.

    Parameters
    ----------
    command : callable
        A function with a keyword parameter ``inputs`` and its own Typer options.

    Returns
    -------
    callable
        The wrapped command.
    """
    hints = typing.get_type_hints(command, include_extras=True)
    sig = inspect.signature(command)
    own = [p.replace(annotation=hints.get(p.name, p.annotation))
           for p in sig.parameters.values() if p.name != "inputs"]
    added = [inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=None,
                               annotation=ann) for name, ann in _PARAMETER_OPTIONS.items()]
    own = [p.replace(kind=inspect.Parameter.KEYWORD_ONLY) for p in own]

    @functools.wraps(command)
    def wrapper(**kwargs: Any):
        inputs = {name: kwargs.pop(name, None) for name in _PARAMETER_OPTIONS}
        return command(inputs=inputs, **kwargs)

    del wrapper.__wrapped__  # Typer must see the new signature, not the wrapped one
    wrapper.__signature__ = sig.replace(parameters=added + own,
                                        return_annotation=inspect.Signature.empty)
    wrapper.__annotations__ = {p.name: p.annotation for p in added + own}
    return wrapper


def inputs_from_cli(design: Path | None = None, *, flexible: bool = False,
                    **overrides: Any) -> DesignFile:
    """Resolve a design file and/or option overrides into a :class:`~tunedimpact.structures.units.DesignFile`.

    Parameters
    ----------
    design : Path or None
        TOML design file; without it, unspecified parameters take the :class:`Parameters`
        defaults (the paper's reference set).
    flexible : bool
        Whether the command takes a flexible blade's design file (``structure =
        "flexible_blade"``: ``linear``, ``simulate``, ``peak``); otherwise such a file is
        refused in one line.
    **overrides
        Any of ``mass_ratio``, ``alpha``, ``delta``, ``tuning`` or ``gamma``, ``order``,
        ``restitution``, ``force``, ``zeta1``, ``zeta2``, ``impact_law``; ``None`` means not
        given. They replace the dimensionless parameters only: a physical design is kept for
        converting speeds and forces (ω₀, K_t, ψ₀ do not depend on them).

    Returns
    -------
    DesignFile

    Raises
    ------
    ParameterError, UserError
    """
    unknown = set(overrides) - set(_OVERRIDES)
    if unknown:
        raise TypeError(f"unknown override(s): {', '.join(sorted(unknown))}")
    given = {k: v for k, v in overrides.items() if v is not None}
    if "tuning" in given and "gamma" in given:
        raise UserError("--tuning and --gamma: give only one of them")
    if design is not None:
        if not Path(design).is_file():
            raise UserError(f"--design: file not found: {design}")
        loaded = load_design(design)
    else:
        loaded = DesignFile(Parameters())
    if loaded.blade is not None:
        if not flexible:
            raise UserError(f"--design {design}: a flexible_blade design file is read by "
                            "'linear', 'simulate' and 'peak' only")
        if given:
            name = sorted(given)[0].replace("_", "-")
            raise UserError(f"--{name}: the parameter options change the paper's blade; "
                            f"set the flexible blade's fields in {design} instead")
        return loaded
    p = loaded.parameters
    changes: dict[str, Any] = {}
    for key in ("mass_ratio", "alpha", "delta", "order", "restitution", "force", "impact_law"):
        if key in given:
            changes[key] = given[key]
    if "zeta1" in given or "zeta2" in given:
        changes["damping"] = (given.get("zeta1", p.damping[0]), given.get("zeta2", p.damping[1]))
    if "tuning" in given:
        changes["tuning"] = given["tuning"]
    p = p.replace(**changes) if changes else p
    if "gamma" in given:
        kw = {f.name: getattr(p, f.name) for f in dataclasses.fields(p) if f.name != "tuning"}
        p = Parameters.from_gamma(given["gamma"], **kw)
    return dataclasses.replace(loaded, parameters=p)


def parameters_from_cli(
    design: Path | None = None, **overrides: Any
) -> tuple[Parameters, Design | None]:
    """The :class:`Parameters` (and the physical :class:`Design`, if any) from CLI inputs.

    See :func:`inputs_from_cli` for the arguments.
    """
    loaded = inputs_from_cli(design, **overrides)
    return loaded.parameters, loaded.design


_HAS_UNIT = re.compile(r"[A-Za-z/]")


def sigma_from_cli(
    values: list[str] | None, design: Design | None, option: str = "--speed"
) -> np.ndarray:
    """Parse ``--speed`` values to σ: plain numbers are σ, values with a unit need a design.

    Parameters
    ----------
    values : list of str or None
        E.g. ``["0.3", "900rpm", "94 rad/s"]``.
    design : Design or None
        Physical design supplying ω₀.
    option : str
        Option name for error messages.

    Returns
    -------
    ndarray
        σ values (empty if ``values`` is empty or None).
    """
    out = []
    for raw in values or []:
        text = raw.strip()
        if _is_float(text):
            v = float(text)
            if not np.isfinite(v) or v < 0:
                raise ParameterError(option, raw, "finite and >= 0 (σ)")
            out.append(v)
            continue
        if not _HAS_UNIT.search(text) or not re.match(r"^[+-]?(\d|\.\d)", text):
            raise UserError(f"{option} {raw!r}: not a number or a speed with a unit "
                            "(e.g. 0.33 or '900 rpm')")
        if design is None:
            raise UserError(
                f"{option} {raw!r}: a speed with a unit needs a physical design "
                "(--design with a [design] table); give σ as a plain number instead"
            )
        # Allow "900rpm" as well as "900 rpm".
        spaced = re.sub(r"^([+-]?[\d.]+(?:[eE][+-]?\d+)?)\s*", r"\1 ", text)
        si = parse_quantity(spaced, "angular_speed", option)
        if si < 0:
            raise ParameterError(option, raw, ">= 0")
        out.append(float(sigma_from_speed(si, design)))
    return np.asarray(out, dtype=float)


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


#: Version of the ``--json`` layout (bumped when a key changes meaning or is removed).
JSON_SCHEMA = 1


def print_json(command: str, result: dict[str, Any], files: list | tuple = ()) -> None:
    """Print a command's result as one JSON document on stdout (the ``--json`` layout).

    Every document has ``command``, ``schema`` (:data:`JSON_SCHEMA`), ``version`` (of
    tunedimpact), ``status`` (``"ok"``: the command finished) and ``files`` (the paths it
    wrote, in order); the command's own keys follow. Numbers that are not finite are
    written as ``null``, as JSON has no NaN or infinity.

    Parameters
    ----------
    command : str
        Subcommand name.
    result : dict
        The command's own keys (they must not reuse the common ones).
    files : sequence of path or None
        Files written; ``None`` entries (an option not given) are left out.
    """
    import json

    doc: dict[str, Any] = {
        "command": command,
        "schema": JSON_SCHEMA,
        "version": package_version(),
        "status": "ok",
        "files": [str(f) for f in files if f is not None],
    }
    clash = set(doc) & set(result)
    if clash:
        raise TypeError(f"result keys clash with the common --json keys: {sorted(clash)}")
    doc.update(result)
    print(json.dumps(_json_safe(doc), indent=2, ensure_ascii=False))


def json_number(x: Any) -> float | None:
    """A float, or None where it is NaN or infinite (JSON has no such numbers)."""
    import math

    x = float(x)
    return x if math.isfinite(x) else None


def _json_safe(obj: Any) -> Any:
    """NaN/inf to None, NumPy scalars and arrays to Python numbers and lists."""
    import math

    if isinstance(obj, dict):
        return {str(k): _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _json_safe(obj.tolist())
    if isinstance(obj, np.bool_ | bool):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def package_version() -> str:
    """The installed tunedimpact version (package metadata), ``"unknown"`` if not installed.

    Returns
    -------
    str
    """
    from .. import __version__

    return __version__
