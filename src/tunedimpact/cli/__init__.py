"""The ``tunedimpact`` command (Typer + Rich): one subcommand per job.

Each subcommand lives in its own module and registers itself on :data:`app` when imported
below. :func:`main` turns every user error (bad parameter, malformed design file, missing
file) into a single line on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import sys

from ._app import UserError, app, fail

# Subcommand modules register their commands on `app` at import time.
from . import bifurcation as _bifurcation
from . import figure as _figure
from . import linear as _linear
from . import orbits as _orbits
from . import reproduce as _reproduce
from . import simulate as _simulate
from . import study as _study

__all__ = ["app", "main", "UserError", "fail"]


def main(argv: list[str] | None = None) -> None:
    """Entry point of the console script."""
    from ..model import ParameterError

    try:
        app(args=argv, standalone_mode=False)
    except (ParameterError, UserError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    except FileNotFoundError as exc:
        print(f"error: file not found: {exc.filename}", file=sys.stderr)
        raise SystemExit(2) from None
    except OSError as exc:  # unwritable --out, a file where a folder is needed, no scheduler
        where = f": {exc.filename}" if getattr(exc, "filename", None) else ""
        print(f"error: {exc.strerror or exc}{where}", file=sys.stderr)
        raise SystemExit(2) from None
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        raise SystemExit(130) from None
    except SystemExit:
        raise
    except Exception as exc:  # Typer's (vendored) click usage errors arrive here
        if type(exc).__name__ == "Abort":
            raise SystemExit(130) from None
        if hasattr(exc, "format_message") and hasattr(exc, "exit_code"):
            message = exc.format_message()
            if message:  # an empty one follows the help text of a bare `tunedimpact`
                print(f"error: {message}", file=sys.stderr)
            raise SystemExit(2) from None
        raise
