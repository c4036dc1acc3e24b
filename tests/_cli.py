"""Shared helper for the tests that run the command line in this process."""

from __future__ import annotations

import contextlib
import io

from tunedimpact.cli import main


def run_cli(args: list[str]) -> tuple[int, str, str]:
    """Run ``tunedimpact ARGS`` in this process: (exit code, stdout, stderr).

    A normal return and ``SystemExit(None)`` both count as exit code 0.
    """
    out, err = io.StringIO(), io.StringIO()
    code = 0
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            main(list(args))
        except SystemExit as exc:
            code = 0 if exc.code is None else exc.code
    return code, out.getvalue(), err.getvalue()
