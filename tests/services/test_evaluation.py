"""rpsp_services.evaluation: the core's evaluations of design specs, through the cache."""

from __future__ import annotations

import pytest
from rpsp.model import make_model
from rpsp.objectives import evaluate_design
from rpsp_services import evaluation as ev
from rpsp_services.cache import MemoryCache
from rpsp_services.keys import design_key

from tests._support import assert_close

RES = {"n_h": 6, "n_phi": 8}
DESIGNS = [{"a": 0.83, "alpha": 0.46}, {"a": 0.96, "alpha": 0.69, "params": {"kci_min": 0.0}}]
FIELDS = ("volume", "n_feasible", "kci_max", "infeasibility")


def test_compute_evaluations_are_the_cores():
    out = ev.compute_evaluations(DESIGNS, RES)
    for d, v in zip(DESIGNS, out):
        ref = evaluate_design(make_model(d["a"], d["alpha"], params=d.get("params")), RES)
        assert_close([v[k] for k in FIELDS], [getattr(ref, k) for k in FIELDS], what=str(d))
        assert v["empty"] == ref.empty and v["cache_key"] == ref.cache_key
        if not ref.empty:
            assert_close([v["inv_volume"], v["gamma_pt"]], [ref.inv_volume, ref.gamma_pt], what=str(d))


class CountingCompute:
    def __init__(self) -> None:
        self.calls: list[int] = []

    def __call__(self, designs, resolution):
        self.calls.append(len(designs))
        return ev.compute_evaluations(designs, resolution)


def test_evaluate_cached_computes_each_miss_once_then_reads_the_cache():
    cache, compute = MemoryCache(100), CountingCompute()
    first = ev.evaluate_cached([DESIGNS[0], DESIGNS[1], dict(DESIGNS[0])], RES, cache, compute=compute)
    assert compute.calls == [2] and len(cache) == 2  # the repeated design is computed once
    assert [v["cached"] for v in first] == [False, False, False]
    assert first[0]["key"] == design_key(DESIGNS[0], RES, ()) and first[2]["volume"] == first[0]["volume"]
    again = ev.evaluate_cached(DESIGNS, RES, cache, compute=compute)
    assert compute.calls == [2] and [v["cached"] for v in again] == [True, True]
    for a, b in zip(first, again):
        assert {k: a[k] for k in FIELDS} == {k: b[k] for k in FIELDS}
    assert (again[1]["a"], again[1]["alpha"]) == (0.96, 0.69)


def test_evaluate_one_uses_the_apis_names():
    v = ev.evaluate_one(DESIGNS[0], RES, MemoryCache(10))
    assert "D" not in v and v["characteristic_length"] == 1.0 and "cache_key" not in v
    assert v["cached"] is False and v["compute_wall_s"] >= 0 and v["wall_s"] >= 0 and v["key"]


def test_evaluation_dict_adds_infeasibility():
    e = evaluate_design(make_model(0.83, 0.46), RES)
    d = ev.evaluation_dict(e)
    assert d["infeasibility"] == pytest.approx(e.infeasibility, rel=1e-15)
    assert ev.evaluation_dict({"volume": float("nan")}) == {"volume": None}
