"""Sphinx configuration for the tunedimpact documentation."""

import tunedimpact

project = "tunedimpact"
author = "the tunedimpact developers"
copyright = "2026, the tunedimpact developers"
release = tunedimpact.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_parser",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
myst_enable_extensions = ["dollarmath", "amsmath"]
myst_heading_anchors = 3
autosummary_generate = True
autodoc_typehints = "none"
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_validation_checks = set()
templates_path = ["_templates"]
html_theme = "pydata_sphinx_theme"
html_title = "tunedimpact"
exclude_patterns = ["_build", "_generated_cli.md.in"]
suppress_warnings = ["myst.header"]
nitpicky = False


# -- generated pages --------------------------------------------------------------------
# The API page is written from tunedimpact.__all__ and the CLI page from the Typer app, so
# both always list exactly what the package offers.
def _write_generated_pages() -> None:
    import inspect
    import pathlib

    import shutil

    here = pathlib.Path(__file__).parent
    # autosummary's stubs are written afresh: stubs of modules that were moved or removed
    # would otherwise stay behind (ignored by git) and fail the build.
    shutil.rmtree(here / "generated", ignore_errors=True)
    names = sorted(tunedimpact.__all__, key=str.lower)
    # Every public module of every layer (structures, engine, analysis, studies, figures …).
    modules = sorted(
        m.name
        for m in __import__("pkgutil").walk_packages(tunedimpact.__path__, "tunedimpact.")
        if not any(part.startswith("_") for part in m.name.split("."))
        and not m.name.startswith("tunedimpact.cli")
    )
    lines = [
        "API reference",
        "=============",
        "",
        "Everything below is exported by ``tunedimpact`` (``tunedimpact.__all__``).",
        "",
        ".. currentmodule:: tunedimpact",
        "",
        ".. autosummary::",
        "   :toctree: generated",
        "   :nosignatures:",
        "",
    ]
    lines += [f"   {n}" for n in names if not inspect.ismodule(getattr(tunedimpact, n))]
    lines += ["", "Modules", "-------", "", ".. autosummary::", "   :toctree: generated", ""]
    lines += [f"   {m.split('.', 1)[1]}" for m in modules]
    (here / "api.rst").write_text("\n".join(lines) + "\n")

    # Typer's own documentation generator writes the CLI reference (Markdown).
    import subprocess
    import sys

    typer_exe = pathlib.Path(sys.executable).with_name("typer")
    subprocess.run(
        [str(typer_exe), "tunedimpact.cli", "utils", "docs", "--name", "tunedimpact",
         "--title", "Command-line reference", "--output", str(here / "cli.md")],
        check=True,
    )


_write_generated_pages()


# Docstrings write absolute values as |y|, which reStructuredText would read as
# substitution references; escape such bars outside ``literals`` before numpydoc runs.
def _escape_bars(app, what, name, obj, options, lines):
    import re

    for i, line in enumerate(lines):
        stripped = line.strip()
        if "|" not in line or stripped.startswith("+") or (
            stripped.startswith("|") and stripped.endswith("|") and stripped.count("|") > 2
        ):
            continue  # a reStructuredText table row
        parts = re.split(r"(``.*?``)", line)
        lines[i] = "".join(p if p.startswith("``") else p.replace("|", r"\|") for p in parts)


def setup(app):
    app.connect("autodoc-process-docstring", _escape_bars, priority=100)
