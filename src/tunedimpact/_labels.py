"""CF-labelled xarray variables, the one helper every result-building module shares."""

from __future__ import annotations

from typing import Any

import numpy as np


def cf_variable(values: Any, dims: tuple[str, ...] | str, long_name: str,
                units: str = "1") -> tuple:
    """``(dims, array, {"long_name", "units"})`` for an ``xarray.Dataset`` constructor."""
    return (dims, np.asarray(values), {"long_name": long_name, "units": units})
