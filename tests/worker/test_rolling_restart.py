"""Rolling restarts lose nothing (real redis-server, Celery workers and uvicorn, signals as Docker sends them).

* SIGTERM to a worker's main process (``docker stop``): warm shutdown; chunks in flight finish; a running
  optimize loop stops after its iteration, hands its job back to the queue, and the next worker replays it
  from the cache to the same front as an uninterrupted run with the same seed.
* SIGTERM to the API: the request in flight is answered before the process exits.
* Every service restarted one by one while jobs run (as ``docker-compose restart`` does): every job
  succeeds with the numbers of direct core computations.
"""

from __future__ import annotations

import os
import signal
import threading
import time

import httpx
import numpy as np
import pytest
from rpsp.model import make_model
from rpsp.objectives import evaluate_design
from rpsp.optimize import DesignProblem, run_optimizer

from tests._support import assert_close

from .conftest import wait_job_through_outage, wait_progress

pytestmark = [pytest.mark.redis, pytest.mark.slow, pytest.mark.timeout(420)]

RES = {"n_h": 8, "n_phi": 12}
OPT = {"kind": "optimize", "algorithm": "mogeo", "population": 8, "iterations": 30, "seed": 5, "resolution": RES}


def _term(proc, timeout: float = 60.0) -> float:
    """SIGTERM to the main process only (as ``docker stop`` does); seconds until it exited."""
    t0 = time.monotonic()
    os.kill(proc.p.pid, signal.SIGTERM)
    proc.p.wait(timeout)
    return time.monotonic() - t0


def _reference_front(spec: dict) -> tuple[list, int]:
    ref = run_optimizer(spec["algorithm"], DesignProblem(resolution=spec["resolution"]), spec["population"],
                        spec["iterations"], seed=spec["seed"])
    return sorted((float(x[0]), float(x[1])) for x, ok in zip(ref.X, ref.feasible) if ok), ref.evaluations


def test_sigterm_hands_an_optimize_job_to_the_next_worker(redis_factory, stack_factory):
    srv = redis_factory(aof=True)
    st = stack_factory(srv.url)
    w1 = st.worker("w1")
    api = st.api()
    r = httpx.post(f"{api}/api/v1/jobs", json=OPT, timeout=30)
    assert r.status_code == 202, r.text
    job_id = r.json()["id"]
    j = wait_progress(api, job_id, 0.15, timeout=120)
    assert j["status"] == "running" and j["progress"] < 1.0, j
    st.worker("w2")
    took = _term(w1)
    assert took < 30, f"warm shutdown held for {took:.1f} s"
    assert "handed back" in w1.text(), w1.text()[-2000:]
    j = wait_job_through_outage(api, job_id, 240)
    assert j["status"] == "succeeded", j
    res = httpx.get(f"{api}/api/v1/jobs/{job_id}/result", timeout=30).json()
    ref_front, ref_evals = _reference_front(OPT)
    assert_close(sorted((p["a"], p["alpha"]) for p in res["pareto"]), ref_front, rtol=1e-12, what="front")
    assert res["evaluations"] == ref_evals


def test_api_sigterm_answers_the_request_in_flight(redis_factory, stack_factory):
    srv = redis_factory()
    st = stack_factory(srv.url)
    api = st.api()
    # (0.5, π/4) without the KCI filter at `fine`: seconds of synchronous evaluation
    body = {"design": {"a": 0.5, "alpha": float(np.pi / 4), "params": {"kci_min": 0.0}}, "resolution": "fine"}
    out: dict = {}

    def call():
        try:
            out["r"] = httpx.post(f"{api}/api/v1/designs/evaluate", json=body, timeout=120)
        except httpx.HTTPError as exc:
            out["error"] = exc

    t = threading.Thread(target=call)
    t.start()
    time.sleep(0.7)  # the request is being computed
    proc = st.procs[-1]
    os.kill(proc.p.pid, signal.SIGTERM)
    t.join(120)
    assert "error" not in out, out.get("error")
    assert out["r"].status_code == 200, out["r"].text
    ref = evaluate_design(make_model(0.5, np.pi / 4, params={"kci_min": 0.0}), "fine")  # as the service: by name
    assert out["r"].json()["inv_volume"] == pytest.approx(ref.inv_volume, rel=1e-12)
    proc.p.wait(30)  # and then it exits


def test_every_service_restarted_one_by_one_while_jobs_run(redis_factory, stack_factory):
    srv = redis_factory(aof=True)
    st = stack_factory(srv.url)
    st.env.update({"RPSP_CHUNK_SIZE": "2"})
    workers = [st.worker("w1"), st.worker("w2")]
    apis = [st.api()]
    current = lambda: apis[-1]  # noqa: E731
    sweep = {"kind": "sweep", "n_a": 5, "n_alpha": 5, "resolution": "standard",
             "bounds": {"a": [0.7, 1.1], "alpha": [0.3, 0.7]}}
    ids = {}
    for name, spec in (("sweep", sweep), ("optimize", OPT)):
        r = httpx.post(f"{current()}/api/v1/jobs", json=spec, timeout=30)
        assert r.status_code == 202, r.text
        ids[name] = r.json()["id"]
    wait_progress(current(), ids["sweep"], 0.1, timeout=120)

    # as `docker-compose restart` does it: each service stopped (SIGTERM), then started again
    for k in range(2):
        _term(workers[k])
        workers[k] = st.worker(f"w{k + 1}b")
    api_proc = next(p for p in st.procs if "uvicorn" in " ".join(p.p.args))
    _term(api_proc)
    apis.append(st.api())
    srv.stop()
    srv.start()

    for name, job_id in ids.items():
        j = wait_job_through_outage(current, job_id, 300)
        assert j["status"] == "succeeded", (name, j)
    res = httpx.get(f"{current()}/api/v1/jobs/{ids['sweep']}/result", timeout=30).json()
    grid = res["grid"]
    assert len(grid) == 25 and res["failed"] == 0
    std = "standard"  # the service passes the name (refined to its tolerance)
    compared = 0
    for row in grid[::3]:
        ref = evaluate_design(make_model(row["a"], row["alpha"]), std)
        assert row["empty"] == ref.empty, row
        if not ref.empty:
            assert row["inv_volume"] == pytest.approx(ref.inv_volume, rel=1e-12)
            assert row["gamma_pt"] == pytest.approx(ref.gamma_pt, rel=1e-12)
            compared += 1
    assert compared >= 3, "too few non-empty designs compared"
    res = httpx.get(f"{current()}/api/v1/jobs/{ids['optimize']}/result", timeout=30).json()
    ref_front, _ = _reference_front(OPT)
    assert_close(sorted((p["a"], p["alpha"]) for p in res["pareto"]), ref_front, rtol=1e-12, what="front")
