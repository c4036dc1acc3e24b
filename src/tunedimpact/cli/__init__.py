"""The ``tunedimpact`` command (Typer + Rich): one subcommand per job.

Each subcommand lives in its own module and registers itself on :data:`app` when imported
below. :func:`main` turns every user error (bad parameter, malformed design file, missing
file) into a single line on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import re
import sys

from ._app import UserError, app, fail

# Subcommand modules register their commands on `app` at import time.
from . import bifurcation as _bifurcation
from . import continuation as _continuation
from . import disk as _disk
from . import figure as _figure
from . import linear as _linear
from . import orbits as _orbits
from . import optimize as _optimize
from . import peak as _peak
from . import reproduce as _reproduce
from . import simulate as _simulate
from . import structures as _structures
from . import study as _study

__all__ = ["app", "main", "UserError", "fail"]


def _user_path(name) -> str:
    """The path the user gave, without the suffix of our atomic-write temporary files."""
    text = str(name)
    text = re.sub(r"\.[A-Za-z0-9_]{6,10}\.tmp$", "", text)  # tempfile.mkstemp(prefix=...)
    text = re.sub(r"\.[A-Za-z0-9_]{8}\.(png|pdf|svg)$", "", text)
    # outputs.atomic_path: ".NAME.XXXXXXXX.tmp.SUFFIX" beside NAME
    text = re.sub(r"(^|/)\.([^/]+)\.[A-Za-z0-9_]{6,10}\.tmp(\.[A-Za-z0-9]+)?$", r"\1\2", text)
    return re.sub(r"\.creating$", "", text)


def _bad_option(exc, argv: list[str]) -> str:
    """One line for a value Typer could not parse: option, value and what it must be."""
    param = exc.param
    opts = list(getattr(param, "opts", []) or [])
    name = opts[0] if opts else getattr(param, "name", "argument")
    value = None
    for i, a in enumerate(argv):
        if a in opts and i + 1 < len(argv):
            value = argv[i + 1]
        elif any(a.startswith(o + "=") for o in opts):
            value = a.split("=", 1)[1]
    text = exc.format_message().lower()
    want = ("an integer" if "integer" in text else "a number" if "number" in text
            else "a file, not a directory" if "directory" in text
            else "an existing file" if "does not exist" in text else "a valid value")
    helptext = (getattr(param, "help", "") or "").strip().rstrip(".").replace("\\[", "[")
    shown = "" if value is None else f" = {value!r}"
    return f"{name}{shown} is not valid: must be {want}" + (f" ({helptext})" if helptext else "")


def _invoke(args: list[str]):
    """Run the Typer app on ``args`` and let a KeyboardInterrupt through.

    (Typer's own entry point turns a KeyboardInterrupt into a silent return of 130, which
    would lose the interrupt's message and make the process exit 0.)
    """
    import typer.main
    from typer.exceptions import Exit

    command = typer.main.get_command(app)
    try:
        with command.make_context("tunedimpact", list(args)) as ctx:
            return command.invoke(ctx)
    except Exit as exc:  # --help, --version: exit code 0 unless told otherwise
        if exc.exit_code:
            raise SystemExit(exc.exit_code) from None
        return None


def _interrupt_line(exc: BaseException) -> str:
    from ..outputs import MANIFEST, saved

    detail = getattr(exc, "detail", "")
    if not detail:
        files = [str(p) for p in saved() if p.name != MANIFEST]
        detail = f"saved {', '.join(files)}" if files else "nothing saved"
    return f"interrupted: {detail}"


def main(argv: list[str] | None = None) -> None:
    """Entry point of the console script.

    Errors in the user's input print one line and exit with code 2. SIGINT (Ctrl-C) and
    SIGTERM end any command with one line saying what was saved and exit code 130 / 143
    (see :class:`tunedimpact.outputs.Interrupted`).

    Parameters
    ----------
    argv : list of str, optional
        Arguments (default: ``sys.argv[1:]``).
    """
    from ..outputs import install_signal_handlers, interrupt_caught, interrupt_cause, saved
    from ..structures.parameters import ParameterError

    args = list(sys.argv[1:] if argv is None else argv)
    saved(reset=True)
    restore = install_signal_handlers()
    try:
        _main(args, ParameterError)
    except (KeyboardInterrupt, Exception) as exc:  # outputs.Interrupted or a plain one
        # A signal that lands while a Numba kernel calls back into Python arrives as a
        # SystemError chained to the interrupt: that is the interrupt, not a crash.
        cause = interrupt_cause(exc)
        if cause is None:
            raise
        import signal

        for s in (signal.SIGINT, signal.SIGTERM):  # a second signal must not cut this line
            signal.signal(s, signal.SIG_IGN)
        interrupt_caught()
        print(_interrupt_line(cause), file=sys.stderr)
        raise SystemExit(getattr(cause, "code", 130)) from None
    finally:
        restore()


def _main(args: list[str], ParameterError) -> None:  # noqa: N803 - the class, imported late
    try:
        _invoke(args)
    except (ParameterError, UserError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    except FileNotFoundError as exc:
        what = _user_path(exc.filename) if exc.filename else (exc.strerror or str(exc))
        print(f"error: no such file or directory: {what}", file=sys.stderr)
        raise SystemExit(2) from None
    except OSError as exc:  # unwritable --out, a file where a folder is needed, no scheduler
        where = f": {_user_path(exc.filename)}" if getattr(exc, "filename", None) else ""
        print(f"error: {exc.strerror or exc}{where}", file=sys.stderr)
        raise SystemExit(2) from None
    except SystemExit:
        raise
    except Exception as exc:  # Typer's (vendored) click usage errors arrive here
        if type(exc).__name__ == "Abort":
            raise KeyboardInterrupt from None
        if hasattr(exc, "format_message") and hasattr(exc, "exit_code"):
            if type(exc).__name__ == "BadParameter" and getattr(exc, "param", None) is not None:
                message = _bad_option(exc, args)
            else:
                message = exc.format_message()
            if message:  # an empty one follows the help text of a bare `tunedimpact`
                print(f"error: {message}", file=sys.stderr)
            raise SystemExit(2) from None
        raise
