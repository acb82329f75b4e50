"""rpsp_services.results: a job's rows, the front and hypervolume of rows, an optimize job's result."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from rpsp.pareto import hypervolume
from rpsp_services import results as rs


def _row(a, f1, f2, **kw):
    return {"a": a, "alpha": 0.5, "inv_volume": f1, "gamma_pt": f2, "empty": False, **kw}


def test_design_row_keeps_the_row_fields_only():
    v = {**_row(0.8, 10.0, 3.0), "volume": 0.1, "lam": [1, 2], "notes": [], "cached": True, "key": "k"}
    r = rs.design_row(v)
    assert set(r) == {"a", "alpha", "inv_volume", "gamma_pt", "empty", "volume", "cached"}
    assert list(r) == [k for k in rs.ROW_FIELDS if k in r]  # in the API's order


def test_failed_row():
    r = rs.failed_row({"a": 0.8, "alpha": 0.4, "preset": "default"}, "boom")
    assert r == {"a": 0.8, "alpha": 0.4, "inv_volume": None, "gamma_pt": None, "empty": None, "failed": True,
                 "error": "boom", "cached": False}
    assert rs.objectives_of(r) is None


def test_objectives_of():
    assert rs.objectives_of(_row(0.8, 10.0, 3.0)) == [10.0, 3.0]
    assert rs.objectives_of(_row(0.8, 10.0, 3.0, empty=True)) is None
    assert rs.objectives_of(_row(0.8, math.inf, 3.0)) is None and rs.objectives_of(_row(0.8, None, 3.0)) is None


def test_pareto_of_a_hand_made_set():
    rows = [_row(0.1, 10.0, 5.0), _row(0.2, 20.0, 2.0), _row(0.3, 15.0, 6.0),  # 0.3 is dominated by 0.1
            _row(0.4, 5.0, 9.0), _row(0.5, 1.0, 1.0, empty=True), rs.failed_row({"a": 0.6, "alpha": 0.5}, "x")]
    front, hv, ref = rs.pareto_of(rows, np.array([30.0, 10.0]))
    assert [p["a"] for p in front] == [0.4, 0.1, 0.2]  # sorted by 1/V_T
    assert set(front[0]) == {"a", "alpha", "inv_volume", "gamma_pt"}
    assert hv == pytest.approx(hypervolume([[5.0, 9.0], [10.0, 5.0], [20.0, 2.0]], [30.0, 10.0]), rel=1e-15)
    assert hv == pytest.approx(25 * 1 + 20 * 4 + 10 * 3, rel=1e-15) and ref == [30.0, 10.0]
    assert rs.pareto_of(rows)[1:] == (None, None)
    assert rs.pareto_of([rows[4]], [30.0, 10.0]) == ([], 0.0, [30.0, 10.0])


def test_optimize_result():
    res = SimpleNamespace(X=[[0.9, 0.5], [0.8, 0.4], [1.0, 0.6]], F=[[20.0, 2.0], [10.0, 5.0], [1.0, 1.0]],
                          feasible=np.array([True, True, False]), evaluations=12, iterations=2,
                          history=[(4, None), (8, 12.5)])
    out = rs.optimize_result(res, SimpleNamespace(hv_ref=(30.0, 10.0)), {"hits": 3, "misses": 9},
                             {"algorithm": "mogeo", "population": 4, "seed": 7, "resolution": "coarse"})
    assert [p["a"] for p in out["pareto"]] == [0.8, 0.9]  # the infeasible point is left out
    assert out["hypervolume"] == pytest.approx(20 * 5 + 10 * 3, rel=1e-15) and out["hv_ref"] == [30.0, 10.0]
    assert out["history"] == [[4, None], [8, 12.5]] and out["cache_hits"] == 3 and out["seed"] == 7
    assert "volume_error" not in out["pareto"][0]  # a problem that kept no error bars
    errs = {(0.8, 0.4): {"volume_error": 0.001, "gamma_pt_error": 0.02, "tolerance_met": True}}
    out = rs.optimize_result(res, SimpleNamespace(hv_ref=(30.0, 10.0), errors=errs), {"hits": 3, "misses": 9},
                             {"algorithm": "mogeo", "population": 4, "seed": 7, "resolution": "coarse"})
    assert out["pareto"][0] == {"a": 0.8, "alpha": 0.4, "inv_volume": 10.0, "gamma_pt": 5.0, **errs[(0.8, 0.4)]}
    assert "volume_error" not in out["pareto"][1]
    assert rs.optimize_result(res, SimpleNamespace(hv_ref=None), {"hits": 0, "misses": 0},
                              {"algorithm": "nsga2", "population": 4})["hypervolume"] is None
