"""Meta-test: every public function and class has a numpydoc docstring that documents
every parameter of its signature (python-control's convention)."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import pytest
from numpydoc.docscrape import ClassDoc, FunctionDoc

import tunedimpact


def _public_objects():
    seen = {}
    mods = [tunedimpact] + [
        importlib.import_module(m.name)
        for m in pkgutil.walk_packages(tunedimpact.__path__, prefix="tunedimpact.")
        if not any(part.startswith("_") for part in m.name.split("."))
        and not m.name.startswith("tunedimpact.cli")
    ]
    for mod in mods:
        names = getattr(mod, "__all__", None)
        if names is None:  # modules without __all__: their own public functions
            names = [n for n, o in vars(mod).items() if not n.startswith("_")
                     and getattr(o, "__module__", None) == mod.__name__]
        for name in names:
            obj = getattr(mod, name)
            if (inspect.isfunction(obj) or inspect.isclass(obj)) and id(obj) not in seen:
                if getattr(obj, "__module__", "").startswith("tunedimpact"):
                    seen[id(obj)] = (f"{obj.__module__}.{obj.__qualname__}", obj)
    return sorted(seen.values())


OBJECTS = _public_objects()


@pytest.mark.parametrize(("name", "obj"), OBJECTS, ids=[n for n, _ in OBJECTS])
def test_public_object_has_numpydoc_docstring(name, obj):
    doc = inspect.getdoc(obj)
    assert doc and doc.strip(), f"{name} has no docstring"
    if inspect.isclass(obj):
        parsed = ClassDoc(obj)
        assert parsed["Summary"], f"{name}: no summary line"
        return
    parsed = FunctionDoc(obj)
    assert parsed["Summary"], f"{name}: no summary line"
    sig = inspect.signature(obj)
    wanted = [
        p.name
        for p in sig.parameters.values()
        if p.name not in ("self", "cls") and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)
    ]
    if not wanted:
        return
    documented = set()
    for entry in parsed["Parameters"]:
        for part in entry.name.replace(" ", "").split(","):
            documented.add(part.lstrip("*"))
    missing = [p for p in wanted if p not in documented]
    assert not missing, f"{name}: parameters not documented: {missing}"


def test_there_are_public_objects():
    assert len(OBJECTS) > 10
