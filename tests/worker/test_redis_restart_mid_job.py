"""Regression: a job running while Redis restarts is not lost.

The operator's scenario that lost a job 4 times out of 4: a 19×19 sweep at ``standard`` (91 chunks of 4
designs) on one worker with 2 pool processes, Redis with AOF stopped by SIGTERM at ~20 % progress and
restarted on the same port and directory 3 s later. Before the fix the two chunks executing at the restart
were terminated by Celery's connection-loss cancel, acknowledged once Redis was back, and the job stayed
``running`` at 89/91 chunks forever.
"""

from __future__ import annotations

import time

import httpx
import numpy as np
import pytest
from rpsp.model import make_model
from rpsp.objectives import evaluate_design

from .conftest import wait_job_through_outage, wait_progress

pytestmark = [pytest.mark.redis, pytest.mark.slow, pytest.mark.timeout(600)]

N = 19


def test_sweep_survives_redis_restart_at_20_percent(redis_factory, stack_factory):
    srv = redis_factory(aof=True)
    st = stack_factory(srv.url)
    # the operator's set-up: chunks of 4 (the default), one worker with a 2-process pool, the production
    # visibility timeout and chunk limit; the watchdog is held off (600 s) so that this tests the fix itself,
    # not the safety net (tests/worker/test_watchdog_and_poison.py tests that)
    st.env.update({"RPSP_CHUNK_SIZE": "4", "RPSP_VISIBILITY_TIMEOUT_S": "60", "RPSP_CHUNK_SOFT_TIME_LIMIT_S": "45",
                   "RPSP_WATCHDOG_TIMEOUT_S": "600"})
    st.worker("w1", concurrency=2)
    api = st.api()
    r = httpx.post(f"{api}/api/v1/jobs", json={"kind": "sweep", "n_a": N, "n_alpha": N, "resolution": "standard"},
                   timeout=30)
    assert r.status_code == 202, r.text
    job_id = r.json()["id"]
    j = wait_progress(api, job_id, 0.2, timeout=240)
    assert j["status"] == "running", j

    srv.stop()  # SIGTERM: AOF flushed; the two chunks executing lose their broker connection
    time.sleep(3.0)
    srv.start()  # same port, same directory
    t_back = time.monotonic()

    j = wait_job_through_outage(api, job_id, 200)
    assert j["status"] == "succeeded", j
    print(f"job completed {time.monotonic() - t_back:.1f} s after Redis came back")
    res = httpx.get(f"{api}/api/v1/jobs/{job_id}/result", timeout=30).json()
    grid = res["grid"]
    assert len(grid) == N * N

    # spot-check rows against direct core evaluations (every 37th design covers the whole grid)
    from rpsp_services.job_specs import sweep_designs

    designs = sweep_designs({"kind": "sweep", "n_a": N, "n_alpha": N})
    res_std = "standard"  # the service passes the name: refined to its tolerance, as here
    for i in range(0, N * N, 37):
        d, row = designs[i], grid[i]
        assert (row["a"], row["alpha"]) == pytest.approx((d["a"], d["alpha"]), abs=1e-15)
        ref = evaluate_design(make_model(d["a"], d["alpha"]), res_std)
        assert row["empty"] == ref.empty
        if not ref.empty:
            assert row["inv_volume"] == pytest.approx(ref.inv_volume, rel=1e-12)
            assert row["gamma_pt"] == pytest.approx(ref.gamma_pt, rel=1e-12)
    assert np.all([r["a"] is not None for r in grid])
