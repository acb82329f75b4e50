"""A job result's rows stored in pages (rpsp_services.result_pages) by both job stores."""

from __future__ import annotations

import json
import time

import pytest
from rpsp_services import Settings, result_pages
from rpsp_services.context import make_redis
from rpsp_services.jobs import SUCCEEDED, MemoryJobStore, RedisJobStore


def _result(n: int, key: str = "grid") -> dict:
    rows = [{"a": 0.5 + i * 1e-4, "alpha": 0.1, "inv_volume": None if i % 7 == 0 else 1.0 / (i + 1),
             "empty": i % 7 == 0} for i in range(n)]
    return {"kind": "sweep", "pareto": [{"a": 0.5, "alpha": 0.1, "inv_volume": 1.0, "gamma_pt": 2.0}],
            "hypervolume": 3.0, key: rows, "n_a": n, "n_alpha": 1}


@pytest.mark.parametrize("n", [0, 1, 999, 1000, 1001, 2500])
def test_split_join_roundtrip(n):
    res = _result(n)
    summary, pages = result_pages.split(res)
    assert "grid" not in summary and summary["rows"] == {"key": "grid", "total": n, "page_size": 1000}
    assert len(pages) == -(-n // 1000)
    back = result_pages.join(summary, pages)
    assert back.pop("rows") == summary["rows"]
    assert back == res


def test_no_rows_no_pages():
    res = {"kind": "optimize", "pareto": [], "hypervolume": 0.0}
    assert result_pages.split(res) == (res, [])


@pytest.mark.parametrize("offset,limit", [(0, 1), (0, 2500), (999, 2), (1000, 1000), (1500, 5000), (2499, 9),
                                          (2500, 3), (3000, 1)])
def test_rows_window_equals_slicing(offset, limit):
    res = _result(2500)
    summary, pages = result_pages.split(res)
    read = []
    got = result_pages.rows_window(summary["rows"], offset, limit, lambda i: read.append(i) or json.loads(pages[i]))
    assert got == res["grid"][offset:offset + limit]
    assert read == sorted(set(read)) and len(read) <= -(-limit // 1000) + 1  # only the pages needed, once


@pytest.mark.parametrize("n", [0, 1, 2500])
def test_stream_json_is_the_joined_result(n):
    res = _result(n)
    summary, pages = result_pages.split(res)
    head = {k: v for k, v in summary.items()}
    text = b"".join(result_pages.stream_json(head, "grid", (p.encode() for p in pages)))
    assert json.loads(text) == {**summary, "grid": res["grid"]}


@pytest.fixture(params=["memory", "redis"])
def store(request, redis_server):
    if request.param == "memory":
        return MemoryJobStore()
    return RedisJobStore(make_redis(Settings(redis_url=redis_server.url)), f"t{time.monotonic_ns()}", job_ttl_s=120)


def test_store_pages(store):
    rec = store.create("sweep", {"kind": "sweep"})
    res = _result(2345)
    assert store.finish(rec["id"], SUCCEEDED, "done", result=res)
    summary = store.result_summary(rec["id"])
    assert summary["rows"]["total"] == 2345 and "grid" not in summary
    assert [len(json.loads(store.result_page(rec["id"], i))) for i in range(4)] == [1000, 1000, 345, 0]
    whole = store.result(rec["id"])
    assert whole["grid"] == res["grid"] and whole["hypervolume"] == 3.0
    if isinstance(store, RedisJobStore):  # one small value for the summary, the rows in a list of pages
        r = store.r
        assert r.llen(store._k(rec["id"], "rows")) == 3
        assert len(r.get(store._k(rec["id"], "result"))) < 1000
        assert 0 < r.ttl(store._k(rec["id"], "rows")) <= 120


def test_redis_store_reads_a_result_stored_whole(redis_server):
    """A record written before results were paged (the rows inline in one JSON value) still reads."""
    store = RedisJobStore(make_redis(Settings(redis_url=redis_server.url)), f"t{time.monotonic_ns()}")
    rec = store.create("sweep", {"kind": "sweep"})
    store.finish(rec["id"], SUCCEEDED, "done", result={"kind": "optimize", "pareto": []})
    old = _result(5)
    store.r.set(store._k(rec["id"], "result"), json.dumps(old))
    assert store.result(rec["id"]) == old == store.result_summary(rec["id"])


def test_a_result_with_its_own_rows_field_is_not_paged(store):
    """Only a ``rows`` record the pages wrote is read as one: a result field of that name stays as it is."""
    rec = store.create("sweep", {"kind": "sweep"})
    res = {"rows": [{"a": 0.8}, {"a": 0.9}], "note": "x"}
    store.finish(rec["id"], SUCCEEDED, "done", result=res)
    assert store.result(rec["id"]) == res == store.result_summary(rec["id"])
