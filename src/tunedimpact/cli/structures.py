"""``tunedimpact structures``: the structure builders a study spec or design file can name."""

from __future__ import annotations

from typing import Annotated

import typer

from ._app import app, fail
from ._common import JsonOpt, make_console, print_json, print_table


@app.command("structures")
def structures_command(
    name: Annotated[str | None, typer.Argument(
        help="A builder name: show only its parameters.")] = None,
    as_json: JsonOpt = False,
) -> None:
    """List the structure builders (``[structure] builder = NAME`` in a study spec) and
    the parameters each takes, with defaults and ranges."""
    from ..structures import BUILDERS, build_structure
    from ..structures.parameters import ParameterError

    if name is not None and name not in BUILDERS:
        fail(f"NAME = {name!r} is not a known structure builder: must be one of "
             f"{', '.join(sorted(BUILDERS))}")
    chosen = [BUILDERS[name]] if name else [BUILDERS[k] for k in sorted(BUILDERS)]
    rows = []
    for b in chosen:
        # The coordinates of the builder's default structure (names and units label the
        # results of every analysis of it).
        try:
            default = build_structure(b.name)
            coordinates = [default.label(i) for i in range(default.ndof)]
        except ParameterError:  # a required parameter (e.g. the absorbers) sets them
            coordinates = []
        rows.append({
            "builder": b.name, "description": b.description,
            "design_files": b.from_design,
            "coordinates": coordinates,
            "parameters": [{"name": q.name, "default": q.default, "allowed": q.allowed,
                            "unit": q.unit, "gridded": q.gridded,
                            "description": q.description} for q in b.parameters],
        })
    if as_json:
        print_json("structures", {"builders": rows})
        return
    from rich.table import Table
    from rich.text import Text  # plain text: "[psi0]" is not markup

    console = make_console()
    for row in rows:
        t = Table(title=Text(f"{row['builder']}: {row['description']}"),
                  caption=Text(f"coordinates: {', '.join(row['coordinates'])}"
                               if row["coordinates"] else "coordinates: set by its parameters"))
        for col in ("parameter", "default", "allowed", "grid axis", "what"):
            t.add_column(col)
        for q in row["parameters"]:
            t.add_row(q["name"], "—" if q["default"] is None else str(q["default"]).lower()
                      if isinstance(q["default"], bool) else f"{q['default']}",
                      Text(q["allowed"]), "yes" if q["gridded"] else "no",
                      Text(q["description"]))
        print_table(console, t)
