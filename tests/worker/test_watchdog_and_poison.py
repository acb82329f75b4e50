"""Real Celery workers, a real API, a private redis-server: the watchdog brings back a job whose every
message was lost, and chunks that run out of time fail their designs, not the queue."""

from __future__ import annotations


import httpx
import pytest
import redis

from .conftest import wait_progress

pytestmark = [pytest.mark.redis, pytest.mark.slow, pytest.mark.timeout(300)]


def test_watchdog_resends_the_chunks_of_a_job_whose_messages_were_lost(redis_factory, stack_factory, waiter):
    srv = redis_factory()
    st = stack_factory(srv.url)
    # the watchdog's timeout must exceed the chunk's hard limit (soft + 10 s)
    st.env.update({"RPSP_WATCHDOG_TIMEOUT_S": "14", "RPSP_CHUNK_SOFT_TIME_LIMIT_S": "3"})
    w1 = st.worker("w1")
    api = st.api()
    designs = [{"a": 0.8 + 0.02 * i, "alpha": 0.3 + 0.05 * i} for i in range(8)]
    r = httpx.post(f"{api}/api/v1/jobs", json={"kind": "evaluate_batch", "designs": designs,
                                               "resolution": "standard"}, timeout=30)
    job_id = r.json()["id"]
    wait_progress(api, job_id, 1e-9, timeout=120)
    w1.kill()  # SIGKILL, and every message of the broker is gone: no redelivery can bring the chunks back
    r = redis.Redis(host="127.0.0.1", port=srv.port)
    lost = [k for k in (b"rpsp", b"unacked", b"unacked_index") if r.exists(k)]
    r.delete(b"rpsp", b"unacked", b"unacked_index")
    assert lost, "the broker held no message to lose"
    j = httpx.get(f"{api}/api/v1/jobs/{job_id}").json()
    assert j["status"] == "running" and j["progress"] < 1, j
    st.worker("w2")
    j = waiter(api, job_id, 120)
    assert j["status"] == "succeeded", j
    res = httpx.get(f"{api}/api/v1/jobs/{job_id}/result").json()
    assert [(x["a"], x["alpha"]) for x in res["results"]] == [(d["a"], d["alpha"]) for d in designs]
    assert not any(x.get("failed") for x in res["results"])
    logs = "".join(p.text() for p in st.procs)
    assert "watchdog: job " + job_id in logs


def test_chunks_over_the_time_limit_fail_their_designs_not_the_queue(redis_factory, stack_factory, waiter):
    srv = redis_factory()
    st = stack_factory(srv.url)
    st.env.update({"RPSP_CHUNK_SOFT_TIME_LIMIT_S": "1", "RPSP_CHUNK_SIZE": "2", "RPSP_WATCHDOG_TIMEOUT_S": "60"})
    st.worker("w1")
    api = st.api()
    # over the 1 s limit: the largest workspace of the box (0.5, pi/4) without the KCI filter on the largest
    # grid, lambda_pt at every cell (~10^6 poses); (0.9, 0.5) at 64x64 came under 1 s once the kernels were
    # sped up (a quiet fresh-clone run, 2026-12-18)
    slow = {"n_h": 64, "n_phi": 64}
    big = {"a": 0.5, "alpha": 0.7853981633974483, "params": {"kci_min": 0.0}}
    # every design too slow: the job ends failed with the reason, not running forever
    r = httpx.post(f"{api}/api/v1/jobs", json={"kind": "evaluate_batch", "resolution": slow,
                                               "designs": [big, dict(big, a=0.51)]})
    j = waiter(api, r.json()["id"], 120)
    assert j["status"] == "failed" and "time limit (1 s)" in j["message"], j
    # the queue goes on: a job after it succeeds
    r = httpx.post(f"{api}/api/v1/jobs", json={"kind": "evaluate_batch", "resolution": {"n_h": 6, "n_phi": 6},
                                               "designs": [{"a": 0.9, "alpha": 0.5}, {"a": 1.0, "alpha": 0.6}]})
    j = waiter(api, r.json()["id"], 60)
    assert j["status"] == "succeeded", j
    assert not any(x.get("failed") for x in httpx.get(f"{api}/api/v1/jobs/{j['id']}/result").json()["results"])
