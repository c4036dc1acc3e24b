"""The Typer application object and the user-error type shared by all subcommands."""

from __future__ import annotations

import typer


class UserError(ValueError):
    """A problem with the user's input that the CLI reports as one line (exit code 2)."""


def fail(message: str) -> None:
    """Raise a :class:`UserError` with ``message``."""
    raise UserError(message)


app = typer.Typer(
    name="tunedimpact",
    help="Design and evaluate tuned impact absorbers for rotating flexible structures.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


@app.callback()
def _root() -> None:
    """Design and evaluate tuned impact absorbers for rotating flexible structures."""
