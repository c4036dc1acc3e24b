"""warm_kernels reaches every cached numba kernel of the package (see tests/conftest.py).

A kernel that Python code calls must be compiled (or loaded) by warm_kernels; a kernel that
only other kernels call is compiled inside them (and cached with them), so it is reached
through its callers.
"""

from __future__ import annotations

import ast
import importlib
import pkgutil
import subprocess
import sys
from pathlib import Path

import numba

import tunedimpact

PACKAGE = Path(tunedimpact.__file__).parent


def _cached_kernels():
    out = {}
    for info in pkgutil.walk_packages(tunedimpact.__path__, "tunedimpact."):
        mod = importlib.import_module(info.name)
        for name, obj in vars(mod).items():
            if (isinstance(obj, numba.core.registry.CPUDispatcher)
                    and obj.__module__ == mod.__name__
                    and type(obj._cache).__name__ != "NullCache"
                    and obj.targetoptions.get("inline") != "always"):
                out[name] = obj
    return out


def _is_kernel(node: ast.FunctionDef) -> bool:
    return any("njit" in ast.unparse(d) or "jit(" in ast.unparse(d) for d in node.decorator_list)


def _called_from_python(names: set[str]) -> set[str]:
    """The names among ``names`` that some non-kernel code of the package calls."""
    found = set()
    for path in PACKAGE.rglob("*.py"):
        tree = ast.parse(path.read_text())
        stack: list[ast.AST] = [(tree, False)]
        while stack:
            node, in_kernel = stack.pop()
            for child in ast.iter_child_nodes(node):
                k = in_kernel
                if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                    k = _is_kernel(child)
                if (isinstance(child, ast.Call) and not in_kernel
                        and isinstance(child.func, ast.Name | ast.Attribute)):
                    name = child.func.id if isinstance(child.func, ast.Name) else child.func.attr
                    if name in names:
                        found.add(name)
                stack.append((child, k))
    return found


_CHECK = """
import importlib, sys
from tunedimpact.analysis.warm import warm_kernels
warm_kernels()
missing = []
for item in sys.argv[1:]:
    mod, name = item.rsplit(".", 1)
    if not getattr(importlib.import_module(mod), name).signatures:
        missing.append(item)
print(" ".join(missing))
"""


def test_warm_kernels_compiles_every_kernel_python_calls():
    kernels = _cached_kernels()
    assert len(kernels) >= 15  # the engine's and the orbit scans' kernels
    entry = _called_from_python(set(kernels))
    assert {"_run_kernel", "_dense_kernel", "first_crossing_kernel"} <= entry
    # in a fresh process: here other tests may already have compiled them
    names = [f"{kernels[n].__module__}.{n}" for n in sorted(entry)]
    out = subprocess.run([sys.executable, "-c", _CHECK, *names], capture_output=True,
                         text=True, check=True, timeout=600)
    missing = out.stdout.split()
    assert not missing, f"kernels called from Python that warm_kernels does not reach: {missing}"
