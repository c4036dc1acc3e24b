"""The Typer application object and the user-error type shared by all subcommands."""

from __future__ import annotations

from typing import Annotated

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


def _print_version(value: bool) -> None:
    if value:
        from ._common import package_version

        typer.echo(f"tunedimpact {package_version()}")
        raise typer.Exit(0)


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option("--version", help="Print the tunedimpact version and exit.",
                     callback=_print_version, is_eager=True),
    ] = False,
) -> None:
    """Design and evaluate tuned impact absorbers for rotating flexible structures."""
