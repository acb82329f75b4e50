"""Distributed mode for real: private redis-server, Celery worker processes, the API under uvicorn.

Fault tests: a worker SIGKILLed mid-sweep (its chunk comes back after the visibility timeout, another worker
finishes the job with the right numbers); Redis restarted with AOF (API and worker reconnect, nothing lost);
Redis stopped (the API answers 503 quickly).
"""

from __future__ import annotations

import time

import httpx
import numpy as np
import pytest
from rpsp.model import make_model
from rpsp.objectives import evaluate_design, resolve_resolution

from .conftest import wait_progress

pytestmark = [pytest.mark.redis, pytest.mark.slow, pytest.mark.timeout(240)]

RES = {"n_h": 6, "n_phi": 6}
DESIGN = {"a": 0.83, "alpha": 0.46}


def _post(api, path, body, timeout=30):
    return httpx.post(f"{api}/api/v1{path}", json=body, timeout=timeout)


def _direct(a, alpha, res=RES):
    return evaluate_design(make_model(a, alpha), resolve_resolution(res))


def test_cached_evaluate_and_optimize_through_worker(redis_server, stack_factory, waiter):
    st = stack_factory(redis_server.url)
    w = st.worker("w1")
    # warm start: the kernels were compiled or loaded before the worker said it was ready to consume
    text = w.text()
    assert "rpsp worker: numerical kernels ready in" in text
    assert text.index("numerical kernels ready") < text.index(" ready.", text.index("numerical kernels ready") + 30)
    api = st.api()
    assert httpx.get(api + "/health").json() == {"status": "ok", "cache": "redis", "executor": "celery",
                                                 "detail": None}

    body = {"design": {"a": 0.91, "alpha": 0.52}, "resolution": RES}
    r1 = _post(api, "/designs/evaluate", body).json()
    r2 = _post(api, "/designs/evaluate", body).json()
    assert r1["cached"] is False and r2["cached"] is True
    assert r2["wall_s"] < r1["wall_s"]
    assert r2["inv_volume"] == r1["inv_volume"] == pytest.approx(_direct(0.91, 0.52).inv_volume, rel=1e-12)

    spec = {"kind": "optimize", "algorithm": "mogeo", "population": 6, "iterations": 4, "seed": 3, "resolution": RES}
    r = _post(api, "/jobs", spec)
    assert r.status_code == 202, r.text
    seen: list = []
    j = waiter(api, r.json()["id"], 150, seen)
    assert j["status"] == "succeeded", j
    progress = [p for s, p in seen]
    assert progress == sorted(progress) and progress[-1] == 1.0
    assert any(s == "running" for s, _ in seen)
    res = httpx.get(api + r.json()["result_url"]).json()

    from rpsp.optimize import DesignProblem, run_optimizer

    ref = run_optimizer("mogeo", DesignProblem(resolution=RES), 6, 4, seed=3)
    ref_front = sorted((float(x[0]), float(x[1])) for x, ok in zip(ref.X, ref.feasible) if ok)
    got_front = sorted((p["a"], p["alpha"]) for p in res["pareto"])
    np.testing.assert_allclose(got_front, ref_front, rtol=1e-12)
    assert res["evaluations"] == ref.evaluations



def test_worker_sigkill_mid_sweep_is_recovered(redis_factory, stack_factory, waiter):
    srv = redis_factory()
    st = stack_factory(srv.url)
    # a fine design takes up to 1.5 s on a quiet machine, several on a loaded one: a chunk limit well above
    # that, so no row fails by time (the watchdog's timeout must exceed the hard limit, 30 + 10 s)
    st.env.update({"RPSP_CHUNK_SOFT_TIME_LIMIT_S": "30", "RPSP_WATCHDOG_TIMEOUT_S": "60"})
    w1 = st.worker("w1")
    api = st.api()
    n_a, n_alpha = 3, 3
    # 0.05-1.5 s per design (5.4 s for the nine, measured 2026-12-14 after the objectives' speed-ups; 8×10
    # took 0.28 s for all nine and finished before the kill): the kill lands mid-sweep
    res_kill = {"n_h": 40, "n_phi": 56}
    r = _post(api, "/jobs", {"kind": "sweep", "n_a": n_a, "n_alpha": n_alpha, "resolution": res_kill,
                             "bounds": {"a": [0.7, 1.1], "alpha": [0.3, 0.9]}})
    job_id = r.json()["id"]
    j = wait_progress(api, job_id, 2 / (n_a * n_alpha))
    assert j["status"] == "running", j
    w1.kill()  # SIGKILL to the worker's whole session: its chunk in flight is never acked
    j = httpx.get(f"{api}/api/v1/jobs/{job_id}").json()
    assert j["status"] == "running" and j["progress"] < 1.0
    t_kill = time.monotonic()
    w2 = st.worker("w2")
    t_ready = time.monotonic()
    j = waiter(api, job_id, 90)
    assert j["status"] == "succeeded", j
    done = time.monotonic()
    print(f"w2 ready {t_ready - t_kill:.1f} s after the SIGKILL, job completed {done - t_ready:.1f} s after "
          f"that (visibility timeout 8 s in this test, watchdog 60 s)")
    # the broker's redelivery (visibility timeout 8 s, restore sweep every 2 s) must finish the job, not the
    # watchdog's re-send at 60 s; the new worker's start (numba's cache load, slower on a loaded machine) is
    # not part of the recovery it measures
    assert done - t_ready < 50, w2.text()[-3000:]
    res = httpx.get(f"{api}/api/v1/jobs/{job_id}/result").json()
    grid = res["grid"]
    assert len(grid) == n_a * n_alpha
    for a, al, row in zip(np.repeat(np.linspace(0.7, 1.1, n_a), n_alpha),
                          np.tile(np.linspace(0.3, 0.9, n_alpha), n_a), grid):
        ref = _direct(a, al, res_kill)
        assert (row["a"], row["alpha"]) == pytest.approx((a, al))
        assert not row.get("failed"), row
        assert row["empty"] == ref.empty
        if not ref.empty:
            assert row["inv_volume"] == pytest.approx(ref.inv_volume, rel=1e-12)
            assert row["gamma_pt"] == pytest.approx(ref.gamma_pt, rel=1e-12)


def test_redis_restart_then_stop(redis_factory, stack_factory, waiter):
    srv = redis_factory(aof=True)
    st = stack_factory(srv.url)
    st.worker("w1")
    api = st.api()
    r = _post(api, "/jobs", {"kind": "evaluate_batch", "designs": [DESIGN, {"a": 1.0, "alpha": 0.7}],
                             "resolution": RES})
    first = r.json()["id"]
    assert waiter(api, first, 60)["status"] == "succeeded"

    srv.restart()  # SIGTERM (AOF flushed), then the same port and directory
    deadline = time.monotonic() + 15
    while httpx.get(api + "/health", timeout=5).status_code != 200:
        assert time.monotonic() < deadline, "API did not reconnect"
        time.sleep(0.2)
    assert httpx.get(f"{api}/api/v1/jobs/{first}").json()["status"] == "succeeded"  # nothing lost
    assert len(httpx.get(f"{api}/api/v1/jobs/{first}/result").json()["results"]) == 2
    r = _post(api, "/jobs", {"kind": "evaluate_batch", "designs": [{"a": 0.9, "alpha": 0.3}], "resolution": RES})
    assert r.status_code == 202, r.text
    assert waiter(api, r.json()["id"], 60)["status"] == "succeeded"  # the worker reconnected too

    srv.stop()
    for method, path, body in [("GET", "/health", None),
                               ("POST", "/api/v1/designs/evaluate", {"design": DESIGN, "resolution": RES}),
                               ("POST", "/api/v1/jobs", {"kind": "sweep", "n_a": 1, "n_alpha": 1}),
                               ("GET", f"/api/v1/jobs/{first}", None)]:
        t0 = time.monotonic()
        r = httpx.request(method, api + path, json=body, timeout=10)
        assert r.status_code == 503, (path, r.status_code, r.text)
        assert time.monotonic() - t0 < 3.0, path
        assert "unavailable" in r.text.lower()
