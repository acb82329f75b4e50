"""JSON-ready values: numpy arrays and scalars as lists and Python numbers, NaN and ±inf as ``None``; and the
API's names for the core's fields."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def finite(x: Any) -> Any:
    """ndarray/float/nested list -> JSON-ready lists with NaN and +-inf as ``None``."""
    if isinstance(x, np.ndarray):
        x = x.tolist()
    if isinstance(x, (list, tuple)):
        return [finite(v) for v in x]
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, dict):
        return {str(k): finite(v) for k, v in x.items()}
    return x


def public_names(v: dict) -> dict:
    """The API's name of the core's D (eq. 62's characteristic length): a field named "D" collides with
    generated clients' own variables (openapi-python-client lower-cases it to ``d``). Renames in place."""
    if "D" in v:
        v["characteristic_length"] = v.pop("D")
    return v
