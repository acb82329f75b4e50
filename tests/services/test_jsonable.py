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


def _walk(x):
    """The element-wise definition the array fast path must equal (values and Python types)."""
    if isinstance(x, np.ndarray):
        x = x.tolist()
    if isinstance(x, list):
        return [_walk(v) for v in x]
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    return x


def test_array_fast_path_equals_the_element_wise_walk():
    rng = np.random.default_rng(1)
    with_gaps = rng.normal(size=(7, 4))
    with_gaps[2, 1], with_gaps[5, 3], with_gaps[0, 0] = np.nan, np.inf, -np.inf
    for arr in (rng.normal(size=(100, 4)), with_gaps, rng.normal(size=(3, 4, 3)), np.zeros((0, 4)),
                np.array(2.5), np.array(np.nan), np.arange(4), np.array([True, False]), np.float32([0.5, np.nan])):
        got, want = finite(arr), _walk(arr)
        assert got == want or (got is None and want is None), arr
        flat_got = np.ravel(np.array(got, dtype=object)).tolist() if isinstance(got, list) else [got]
        flat_want = np.ravel(np.array(want, dtype=object)).tolist() if isinstance(want, list) else [want]
        assert [type(v) for v in flat_got] == [type(v) for v in flat_want]


def test_dumps_is_the_json_of_finite_and_round_trips_every_double():
    from rpsp_services.jsonable import dumps

    rng = np.random.default_rng(3)
    doubles = np.concatenate([rng.normal(size=500) * 10.0 ** rng.integers(-300, 300, 500),
                              [5e-324, 2.2250738585072014e-308, 1.7976931348623157e308, -0.0, 0.1, 1 / 3]])
    gaps = rng.normal(size=(6, 4))
    gaps[1, 2], gaps[4, 0], gaps[5, 3] = np.nan, np.inf, -np.inf
    x = {"d": doubles, "g": gaps, "b": np.array([True, False]), "i": np.arange(3), "f32": np.float32([0.1, np.nan]),
         "strided": gaps[:, ::2], "scalar": np.float64(np.nan), "zero_d": np.array(1.5), "empty": np.zeros((0, 4)),
         3: [np.int64(7), np.bool_(True), float("inf")], "s": "text", "none": None}
    out = json.loads(dumps(x))
    assert out == finite(x)
    assert [float(v) for v in out["d"]] == doubles.tolist()  # the same doubles, bit for bit (-0.0 included)
    assert math.copysign(1.0, out["d"][-3]) == -1.0
    assert out["f32"] == [float(np.float32(0.1)), None]  # as float(np.float32(0.1)), not orjson's float32 form
