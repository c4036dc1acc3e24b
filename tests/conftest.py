"""Test-session setup.

With pytest-xdist the controller compiles (or loads) every numba kernel once before the
workers start: two workers compiling the same cached kernel at once can corrupt numba's
cache and crash (numba issue #4807; seen once in CI on a fresh clone, a worker lost in
tests/test_simulate.py). :func:`tunedimpact.analysis.warm.warm_kernels` reaches every
cached kernel; with a warm cache it costs about a second.
"""

from __future__ import annotations


def pytest_configure(config):
    if hasattr(config, "workerinput"):
        return  # an xdist worker: the controller has filled the cache
    if config.pluginmanager.hasplugin("xdist") and config.getoption("numprocesses", None):
        from tunedimpact.analysis.warm import warm_kernels

        warm_kernels()
