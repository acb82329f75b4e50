"""JSON-ready values: numpy arrays and scalars as lists and Python numbers, NaN and ±inf as ``None``; JSON bytes
of such values straight from the arrays (:func:`dumps`); and the API's names for the core's fields."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import orjson


def finite(x: Any) -> Any:
    """ndarray/float/nested list -> JSON-ready lists with NaN and +-inf as ``None``.

    A numeric or boolean array is converted in C (``tolist``; the non-finite entries swapped for ``None`` by
    one ``np.where`` when there are any): 17x faster than the element-wise walk on a (100, 4) array
    (0.012 vs 0.20 ms)."""
    if isinstance(x, np.ndarray):
        if x.dtype.kind == "f":
            ok = np.isfinite(x)
            return x.tolist() if ok.all() else np.where(ok, x, None).tolist()
        if x.dtype.kind in "biu":
            return x.tolist()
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


_DUMPS_OPTIONS = orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_NON_STR_KEYS


def _dumpable(x: Any) -> Any:
    """What orjson encodes as :func:`finite` would have it: float64, integer and boolean C-contiguous arrays as
    they are (orjson reads them in C); any other array, and numpy scalars, through :func:`finite` (a float32
    0.1 is the double 0.10000000149011612, as ``float(np.float32(0.1))``, not orjson's shortest float32)."""
    if isinstance(x, np.ndarray):
        if x.ndim and x.flags.c_contiguous and (x.dtype == np.float64 or x.dtype == np.bool_
                                                or x.dtype == np.int64 or x.dtype == np.int32):
            return x
        return finite(x)
    if isinstance(x, dict):
        return {k: _dumpable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_dumpable(v) for v in x]
    if isinstance(x, np.generic):
        return finite(x)
    return x


def dumps(x: Any) -> bytes:
    """JSON bytes of ``x`` with the values :func:`finite` gives: NaN and ±inf as ``null``, numpy arrays as
    nested lists, every double printed so that it parses back to the same double (shortest round-trip form,
    as pydantic prints it). Arrays are encoded in C without building Python lists: a (2001, 4) float array
    in 0.9 ms against 2.9 ms for ``finite`` + pydantic's validation and encoder (best of 7, load average 6). Keys that are not strings become strings,
    as with :func:`finite`."""
    return orjson.dumps(_dumpable(x), option=_DUMPS_OPTIONS)


def public_names(v: dict) -> dict:
    """The API's name of the core's D (eq. 62's characteristic length): a field named "D" collides with
    generated clients' own variables (openapi-python-client lower-cases it to ``d``). Renames in place."""
    if "D" in v:
        v["characteristic_length"] = v.pop("D")
    return v
