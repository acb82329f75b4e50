"""Redis memory is bounded and job records are never evicted (private redis-servers with a maxmemory).

The deployment runs two Redis instances: the broker and the job store with ``noeviction`` (nothing in it is
ever evicted; when it is full, writes fail and the API answers 503 with Retry-After), and the cache of design
evaluations in its own bounded instance with ``allkeys-lru`` (a full cache forgets its least recently used
entries; a miss only costs a re-evaluation).
"""

from __future__ import annotations

import json
import time

import pytest
import redis as redis_py
from fastapi.testclient import TestClient
from rpsp_api.main import create_app
from rpsp_services import Settings
from rpsp_services.context import build_services
from rpsp_services.redis_policy import memory_warnings

CACHE_BOUND = ("--maxmemory", "4mb", "--maxmemory-policy", "allkeys-lru")
JOBS_BOUND = ("--maxmemory", "64mb", "--maxmemory-policy", "noeviction")
SPEC = {"kind": "sweep", "n_a": 2, "n_alpha": 2, "resolution": {"n_h": 6, "n_phi": 6},
        "bounds": {"a": [0.8, 0.9], "alpha": [0.4, 0.5]}}


def _settings(jobs, cache=None, **over) -> Settings:
    return Settings(redis_url=jobs.url, cache_redis_url=cache.url if cache else None, warm_start=False,
                    api_token=None, cors_origins="", **over)


def _info(server, section="memory") -> dict:
    return server.client().info(section)


def test_a_full_cache_evicts_cache_entries_and_never_a_job_record(redis_factory):
    jobs, cache = redis_factory(args=JOBS_BOUND), redis_factory(args=CACHE_BOUND)
    services = build_services(_settings(jobs, cache))
    try:
        store, cache_ = services.store, services.cache
        written = {}
        for i in range(20):
            job = store.create("sweep", dict(SPEC))
            store.mark_running(job["id"])
            result = {"rows": [{"a": 0.8 + i * 1e-3, "alpha": 0.4, "note": "x" * 500} for _ in range(20)]}
            assert store.finish(job["id"], "succeeded", result=result)
            written[job["id"]] = result
        # Redis's LRU is approximate: it evicts the longest-idle of sampled keys, and idle time has a 1 s
        # resolution, so entries written within the same second are evicted in random order (the first of 2,000
        # entries written in 0.2 s can survive: CI saw it). What it does promise: entries idle for seconds go
        # before fresh ones. So 150 entries (~1.5 MB, under the bound) are written, left idle 2.2 s, and then
        # 5x the bound in evaluation-sized entries (~10 kB each) follows.
        value = {"inv_volume": 1.0, "gamma_pt": 2.0, "pad": "y" * 10_000}
        old = [f"old-{i}" for i in range(150)]
        cache_.set_many({key: value for key in old})
        assert _info(cache, "stats")["evicted_keys"] == 0
        time.sleep(2.2)
        keys = [f"design-{i}" for i in range(1850)]
        for k in range(0, len(keys), 100):
            cache_.set_many({key: value for key in keys[k:k + 100]})
        mem, stats = _info(cache), _info(cache, "stats")
        assert stats["evicted_keys"] > 0, "the cache never reached its bound: the test filled too little"
        assert mem["used_memory"] <= 1.05 * mem["maxmemory"]
        assert cache.client().dbsize() < len(keys)
        assert [k for k in old if cache_.get(k) is not None] == []  # LRU: every long-idle entry went first
        assert all(cache_.get(k) == value for k in keys[-10:])  # and the newest are kept
        # the job store is another instance: untouched by the cache's evictions, every record and result intact
        assert _info(jobs, "stats")["evicted_keys"] == 0
        assert not any(k.startswith(b"rpsp:eval:") for k in jobs.client().keys("*"))
        for job_id, result in written.items():
            assert store.get(job_id)["status"] == "succeeded"
            assert store.result(job_id) == result
    finally:
        services.close()


def test_a_full_job_store_answers_503_with_retry_after_and_loses_nothing(redis_factory):
    jobs = redis_factory(args=JOBS_BOUND)
    cache = redis_factory(args=CACHE_BOUND)
    app = create_app(_settings(jobs, cache))
    with TestClient(app) as client:
        before = client.post("/api/v1/jobs", json=SPEC)
        assert before.status_code == 202, before.text
        r = jobs.client()
        for i in range(20):  # 2 MB of someone else's data, then the bound set below what is used: full
            r.set(f"filler:{i}", "z" * 100_000)
        used = int(r.info("memory")["used_memory"])
        r.config_set("maxmemory", str(used - 512 * 1024))
        with pytest.raises(redis_py.exceptions.OutOfMemoryError):
            r.set("one-more", "z")
        full = client.post("/api/v1/jobs", json=SPEC)
        assert full.status_code == 503, full.text
        assert full.headers["retry-after"].isdigit()
        assert "full" in full.json()["detail"]
        # reads still work; the job accepted before is there and unchanged, the refused one left no record
        listed = client.get("/api/v1/jobs").json()
        assert [j["id"] for j in listed["jobs"]] == [before.json()["id"]]
        assert client.get(f"/api/v1/jobs/{before.json()['id']}").json()["status"] == "queued"
        # a synchronous evaluation is unaffected (its cache is the other instance)
        ev = client.post("/api/v1/designs/evaluate", json={"design": {"a": 0.83, "alpha": 0.46},
                                                           "resolution": {"n_h": 6, "n_phi": 6}})
        assert ev.status_code == 200, ev.text
        # room made: accepted again
        r.delete(*[f"filler:{i}" for i in range(20)])
        again = client.post("/api/v1/jobs", json=SPEC)
        assert again.status_code == 202, again.text
    app.state.services.close()


def test_an_evicting_policy_on_the_job_store_is_reported(redis_factory):
    shared = redis_factory(args=("--maxmemory", "64mb", "--maxmemory-policy", "allkeys-lru"))
    warnings = memory_warnings(shared.client(), shares_cache=True)
    assert len(warnings) == 1 and "allkeys-lru" in warnings[0] and "job records" in warnings[0]
    volatile = redis_factory(args=("--maxmemory", "64mb", "--maxmemory-policy", "volatile-lru"))
    assert "volatile-lru" in memory_warnings(volatile.client(), shares_cache=True)[0]
    safe = redis_factory(args=JOBS_BOUND)
    assert memory_warnings(safe.client(), shares_cache=False) == []
    unbounded = redis_factory()  # no maxmemory: bounded only by the host (said, not refused)
    (w,) = memory_warnings(unbounded.client(), shares_cache=True)
    assert "maxmemory" in w and "unbounded" in w
    cache_only = redis_factory(args=CACHE_BOUND)
    assert memory_warnings(cache_only.client(), role="cache") == []


def test_cache_entries_are_json_under_the_prefix_with_a_ttl(redis_factory):
    jobs, cache = redis_factory(args=JOBS_BOUND), redis_factory(args=CACHE_BOUND)
    services = build_services(_settings(jobs, cache, cache_ttl_s=3600))
    try:
        services.cache.set("k", {"v": 1})
        raw = cache.client().get("rpsp:eval:k")
        assert json.loads(raw) == {"v": 1} and 3500 < cache.client().ttl("rpsp:eval:k") <= 3600
    finally:
        services.close()
