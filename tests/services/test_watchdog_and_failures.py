"""The watchdog's decisions and the runner's per-design failures, on the real job stores (memory and a private
redis-server) and the real runner. The executor is a recorder: these tests are of the code around it (what
gets re-sent, which rows fail); the real Celery path is in tests/worker."""

from __future__ import annotations

import time

import pytest
from rpsp_services import Settings
from rpsp_services import evaluation as ev
from rpsp_services.cache import MemoryCache
from rpsp_services.context import make_redis
from rpsp_services.jobs import FAILED, SUCCEEDED, MemoryJobStore, RedisJobStore
from rpsp_services.runner import MAX_CHUNK_ATTEMPTS, JobRunner
from rpsp_services.watchdog import MAX_BACKOFF, Watchdog

RES = {"n_h": 4, "n_phi": 4}


class Recorder:
    """Records what would be published; ``compute`` evaluates here, raising for designs in ``poison``."""

    kind = "recorder"

    def __init__(self, poison=(), exc=RuntimeError) -> None:
        self.sent: list[tuple] = []
        self.poison = set(poison)
        self.exc = exc

    def submit_job(self, runner, job_id):
        self.sent.append(("run_job", job_id))

    def submit_chunks(self, runner, job_id, indices):
        self.sent.append(("run_chunk", job_id, list(indices)))

    def compute(self, designs, resolution):
        for d in designs:
            if d["a"] in self.poison:
                raise self.exc(f"poisoned design a={d['a']}")
        return ev.compute_evaluations(designs, resolution)


@pytest.fixture(params=["memory", "redis"])
def store(request, redis_server):
    if request.param == "memory":
        return MemoryJobStore()
    return RedisJobStore(make_redis(Settings(redis_url=redis_server.url)), f"t{time.monotonic_ns()}", 120)


def _runner(store, executor, chunk_size=2):
    settings = Settings(chunk_size=chunk_size, max_jobs_per_client=100)
    return JobRunner(store, MemoryCache(1000), executor, settings)


def _batch(n):
    return {"kind": "evaluate_batch", "designs": [{"a": a, "alpha": 0.5} for a in (0.8, 0.85, 0.9, 0.95)[:n]],
            "resolution": RES}


def test_watchdog_resends_missing_chunks_after_the_timeout_with_backoff(store):
    ex = Recorder()
    runner = _runner(store, ex)
    job = runner.submit(_batch(4) | {"designs": _batch(4)["designs"] + [{"a": 1.0, "alpha": 0.4}] * 2})  # 3 chunks
    assert ex.sent == [("run_job", job["id"])]
    runner.run_job(job["id"])
    assert ex.sent[-1] == ("run_chunk", job["id"], [0, 1, 2])
    runner.run_chunk(job["id"], 1)  # chunks 0 and 2 are "lost"
    wd = Watchdog(store, ex, runner, timeout_s=10)
    ex.sent.clear()
    now = time.time()
    assert wd.scan_once(now + 5) == []  # silent for 5 s < 10 s
    acts = wd.scan_once(now + 11)
    assert acts == [{"id": job["id"], "kind": "evaluate_batch", "sent": "run_chunk", "chunks": [0, 2]}]
    assert ex.sent == [("run_chunk", job["id"], [0, 2])]
    # the re-send restarted the clock and doubled the wait: nothing at +15 s, again after 20 s
    t1 = time.time()
    assert wd.scan_once(t1 + 15) == []
    assert [a["chunks"] for a in wd.scan_once(t1 + 21)] == [[0, 2]]
    assert wd.due({"resends": 99, "updated_at": 0.0}, 10 * MAX_BACKOFF - 1) is False  # the cap
    for i in (0, 2):
        runner.run_chunk(job["id"], i)
    assert store.get(job["id"])["status"] == SUCCEEDED
    assert wd.scan_once(time.time() + 10_000) == []  # terminal jobs leave the worklist
    assert job["id"] not in store.active_ids()


def test_watchdog_queued_split_and_optimize_cases(store):
    ex = Recorder()
    runner = _runner(store, ex)
    wd = Watchdog(store, ex, runner, timeout_s=1)
    queued = runner.submit(_batch(2))
    opt = runner.submit({"kind": "optimize", "algorithm": "mogeo", "population": 4, "iterations": 1,
                         "resolution": RES})
    store.mark_running(opt["id"], "optimising")
    assert store.acquire_lease(opt["id"], "owner-1", 60)
    ex.sent.clear()
    acts = {a["id"]: a for a in wd.scan_once(time.time() + 5)}
    assert acts[queued["id"]]["sent"] == "run_job"  # never started: its run_job again
    assert opt["id"] not in acts  # a live owner holds the lease
    store.release_lease(opt["id"], "owner-1")
    acts = {a["id"]: a for a in wd.scan_once(time.time() + 5)}
    assert acts[opt["id"]]["sent"] == "run_job"  # owner gone: replayed (from the cache) by the next worker
    # every chunk stored but never assembled (the finaliser died): run_job assembles it
    runner.run_job(queued["id"])
    store.set_chunk_result(queued["id"], 0, [])
    assert store.get(queued["id"])["status"] == "running"
    acts = {a["id"]: a for a in wd.scan_once(time.time() + 100)}
    assert acts[queued["id"]]["sent"] == "run_job"
    runner.run_job(queued["id"])
    assert store.get(queued["id"])["status"] == SUCCEEDED


def test_a_poisoned_design_fails_alone(store):
    ex = Recorder(poison={0.85})
    runner = _runner(store, ex)
    job = runner.submit(_batch(4))
    runner.run_job(job["id"])
    for i in range(2):
        runner.run_chunk(job["id"], i)
    j = store.get(job["id"])
    assert j["status"] == SUCCEEDED and "1 failed" in j["message"], j
    rows = store.result(job["id"])["results"]
    bad = [r for r in rows if r.get("failed")]
    assert [r["a"] for r in bad] == [0.85] and "poisoned design a=0.85" in bad[0]["error"]
    assert all(r["empty"] is not None and "error" not in r for r in rows if not r.get("failed"))
    assert store.result(job["id"])["failed"] == 1


class SoftTimeLimitExceeded(Exception):
    """Stands for Celery's (matched by name in the runner)."""


def test_time_limit_fails_the_rest_of_the_chunk_and_all_failed_fails_the_job(store):
    ex = Recorder(poison={0.8}, exc=SoftTimeLimitExceeded)
    runner = _runner(store, ex)
    job = runner.submit(_batch(2))  # one chunk: the first design runs out of time, the second is not run
    runner.run_job(job["id"])
    runner.run_chunk(job["id"], 0)
    j = store.get(job["id"])
    assert j["status"] == FAILED
    assert "every design failed" in j["message"] and "time limit" in j["message"], j


def test_a_chunk_that_keeps_killing_its_worker_is_failed(store):
    ex = Recorder()
    runner = _runner(store, ex)
    job = runner.submit(_batch(4))
    runner.run_job(job["id"])
    for _ in range(MAX_CHUNK_ATTEMPTS):  # each start "killed" the worker before it stored anything
        store.chunk_attempt(job["id"], 1)
    runner.run_chunk(job["id"], 0)
    runner.run_chunk(job["id"], 1)
    j = store.get(job["id"])
    assert j["status"] == SUCCEEDED, j
    rows = store.result(job["id"])["results"]
    assert [r.get("failed", False) for r in rows] == [False, False, True, True]
    assert f"started {MAX_CHUNK_ATTEMPTS} times" in rows[2]["error"]


def test_a_duplicate_chunk_delivery_does_no_work(store):
    ex = Recorder()
    runner = _runner(store, ex)
    job = runner.submit(_batch(4))
    runner.run_job(job["id"])
    runner.run_chunk(job["id"], 0)
    ex.poison = {0.8, 0.85}  # a second evaluation of chunk 0 would now fail: it must not happen
    runner.run_chunk(job["id"], 0)
    runner.run_chunk(job["id"], 1)
    rows = store.result(job["id"])["results"]
    assert not any(r.get("failed") for r in rows)


def test_a_sample_chunk_over_the_time_limit_fails_its_rows_not_the_job(store):
    from rpsp_services.job_specs import job_designs

    spec = {"kind": "sample", "n": 4, "method": "sobol", "seed": 1, "resolution": RES,
            "variables": {"a": [0.7, 1.0], "alpha": [0.3, 0.8]}}
    first = job_designs(spec)[0]  # the sample's designs are fixed by its seed
    ex = Recorder(poison={first["variables"]["a"]}, exc=SoftTimeLimitExceeded)
    runner = _runner(store, ex)
    job = runner.submit(spec)
    runner.run_job(job["id"])
    for i in range(2):
        runner.run_chunk(job["id"], i)
    j = store.get(job["id"])
    assert j["status"] == SUCCEEDED and "2 failed" in j["message"], j
    res = store.result(job["id"])
    rows = res["samples"]
    assert res["failed"] == 2
    bad = [r for r in rows if r.get("failed")]
    assert len(bad) == 2 and "exceeded the chunk time limit" in bad[0]["error"]
    assert "was spent on the design before it" in bad[1]["error"]
    assert bad[0]["variables"] == first["variables"]
    assert sum(1 for r in rows if not r.get("failed")) == 2
