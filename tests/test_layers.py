"""The package's folders are layers and every import points down (docs/architecture.md).

Each module's imports of ``tunedimpact`` modules are read with :mod:`ast` (module level and
inside functions alike, since a lazy import is still a dependency) and checked against the
layer table below. An allowed exception is listed in :data:`EXCEPTIONS` with its reason.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import tunedimpact

PACKAGE = Path(tunedimpact.__file__).resolve().parent

#: Layer of a module (its first path component below ``tunedimpact``), and the layers it may
#: import besides its own. ``_labels`` (CF names and units of variables), ``budget`` (size
#: limits, memory plans) and ``outputs`` (safe writing, interrupts) are shared helpers.
LAYERS = {
    "_labels": "helpers",
    "budget": "helpers",
    "outputs": "helpers",
    "structures": "structures",
    "engine": "engine",
    "analysis": "analysis",
    "studies": "studies",
    "figures": "presentation",
    "cli": "presentation",
    "reproduce": "presentation",
    "__main__": "presentation",
    "__init__": "package",
}
ALLOWED = {
    "structures": {"_labels"},
    "helpers": {"structures", "_labels"},
    "engine": {"structures", "_labels"},
    "analysis": {"engine", "structures", "helpers"},
    "studies": {"structures", "helpers"},
    "presentation": {"analysis", "studies", "engine", "structures", "helpers", "package"},
    "package": {"analysis", "studies", "engine", "structures", "helpers"},
}

#: (importing module, imported module) → why the arrow is allowed.
EXCEPTIONS = {
    ("tunedimpact.analysis.registry", "tunedimpact.studies.study"):
        "the one bridge: analyses register themselves with the study engine, so that the "
        "study engine never imports an analysis",
}

#: Names any module may import from the package root (no layer: the version string).
ROOT_NAMES = {"__version__"}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__" and len(parts) > 1:
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: Path) -> list[tuple[str, set[str]]]:
    """``tunedimpact`` modules imported by the file, with the names taken from each."""
    return _imports_of(_module_name(path), path.name == "__init__.py", path.read_text())


def _imports_of(name: str, is_package: bool, source: str) -> list[tuple[str, set[str]]]:
    package = name if is_package else name.rsplit(".", 1)[0]
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(a.name, set()) for a in node.names if a.name.startswith("tunedimpact")]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if not target.startswith("tunedimpact"):
                continue
            names = {a.name for a in node.names}
            if not node.module or target == "tunedimpact":
                # ``from . import x``: each x may be a module of its own
                for n in names:
                    sub = f"{target}.{n}"
                    spec = sub.split(".")[1:]
                    is_module = (PACKAGE.joinpath(*spec).is_dir()
                                 or PACKAGE.joinpath(*spec).with_suffix(".py").is_file())
                    found.append((sub, set()) if is_module else (target, {n}))
            else:
                found.append((target, names))
    return found


def _layer(module: str) -> str:
    parts = module.split(".")
    return "package" if len(parts) == 1 else LAYERS[parts[1]]


def _files() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


def test_every_module_has_a_layer():
    for path in _files():
        parts = _module_name(path).split(".")
        assert len(parts) == 1 or parts[1] in LAYERS, f"{path}: no layer in LAYERS"


def _violations(me: str, imports: list[tuple[str, set[str]]]) -> list[str]:
    mine = _layer(me)
    bad = []
    for target, names in imports:
        theirs = _layer(target)
        if theirs == mine or (me, target) in EXCEPTIONS:
            continue
        if target == "tunedimpact" and names <= ROOT_NAMES:
            continue
        if theirs not in ALLOWED[mine]:
            bad.append(f"{me} ({mine}) imports {target} ({theirs}): arrows point down only")
    return bad


@pytest.mark.parametrize("path", _files(), ids=lambda p: _module_name(p))
def test_imports_point_down(path):
    assert _violations(_module_name(path), _imports(path)) == []


def test_nothing_imports_the_presentation():
    for path in _files():
        me = _module_name(path)
        if _layer(me) in ("presentation", "package"):
            continue
        for target, _names in _imports(path):
            assert _layer(target) != "presentation", f"{me} imports {target}"


def test_studies_never_import_analyses():
    for path in (PACKAGE / "studies").rglob("*.py"):
        for target, _names in _imports(path):
            assert not target.startswith("tunedimpact.analysis"), (
                f"{_module_name(path)} imports {target}"
            )


def test_exceptions_are_still_needed():
    """An exception that no import uses any more is removed from the table."""
    used = {(_module_name(p), t) for p in _files() for t, _n in _imports(p)}
    assert set(EXCEPTIONS) <= used, set(EXCEPTIONS) - used


def test_the_checker_catches_upward_imports():
    """Relative, lazy and ``from . import module`` forms are all resolved and judged."""
    source = (
        "from ..structures.parameters import Parameters\n"
        "def f():\n"
        "    from ..analysis.orbits import response_curve\n"
        "    from .. import figures\n"
        "    from .. import __version__\n"
    )
    found = _imports_of("tunedimpact.engine.flight", False, source)
    assert [t for t, _n in found] == [
        "tunedimpact.structures.parameters", "tunedimpact.analysis.orbits",
        "tunedimpact.figures", "tunedimpact",
    ]
    assert _violations("tunedimpact.engine.flight", found) == [
        "tunedimpact.engine.flight (engine) imports tunedimpact.analysis.orbits (analysis): "
        "arrows point down only",
        "tunedimpact.engine.flight (engine) imports tunedimpact.figures (presentation): "
        "arrows point down only",
    ]
