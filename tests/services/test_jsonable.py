"""rpsp_services.jsonable: numpy values and non-finite floats made JSON-ready; the API's field names."""

from __future__ import annotations

import json
import math

import numpy as np
from rpsp_services.jsonable import finite, public_names


def test_finite_turns_numpy_and_non_finite_values_into_json():
    x = {"a": np.array([[1.0, np.nan], [np.inf, -np.inf]]), 3: (np.float64(2.5), np.int64(7), np.bool_(True)),
         "nested": [{"v": float("nan")}, np.float32(0.5)], "s": "text", "none": None}
    out = finite(x)
    assert out == {"a": [[1.0, None], [None, None]], "3": [2.5, 7, True], "nested": [{"v": None}, 0.5],
                   "s": "text", "none": None}
    assert type(out["3"][0]) is float and type(out["3"][1]) is int and type(out["3"][2]) is bool
    json.dumps(out, allow_nan=False)  # strict JSON: would raise on a NaN left behind


def test_finite_keeps_finite_floats_exact():
    v = math.pi / 7
    assert finite(np.float64(v)) == v and finite([v])[0] == v


def test_public_names_renames_D_in_place():
    v = {"D": 1.0, "volume": 0.02}
    assert public_names(v) is v and v == {"characteristic_length": 1.0, "volume": 0.02}
    assert public_names({"volume": 1}) == {"volume": 1}
