"""A warm start: the real API (uvicorn in a subprocess, embedded mode, default settings) answers /health only
once its kernels are compiled or loaded and its process pools run, so the first requests cost what later
ones do. Before this, the first evaluate after a restart took 2.0 s (17.6 s after a fresh install) against
~0.1 s later, and the first optimise job sat at 0 % for 4-7 s."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import httpx
import pytest

pytestmark = [pytest.mark.slow, pytest.mark.timeout(300)]


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def api(tmp_path):
    port = _free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("RPSP_") and k != "REDIS_URL"}
    env["RPSP_PROCESSES"] = "1"
    log = tmp_path / "api.log"
    fh = open(log, "wb")
    p = subprocess.Popen([sys.executable, "-m", "uvicorn", "--factory", "rpsp_api.main:create_app", "--host",
                          "127.0.0.1", "--port", str(port), "--log-level", "warning"], env=env, stdout=fh,
                         stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline:
        try:
            if httpx.get(url + "/health", timeout=2).status_code == 200:
                break
        except httpx.HTTPError:
            pass
        assert p.poll() is None, log.read_text()
        time.sleep(0.1)
    else:
        raise AssertionError(log.read_text())
    yield url, log
    os.killpg(p.pid, signal.SIGTERM)
    try:
        p.wait(10)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
    fh.close()


def _timed_evaluate(url: str, a: float, alpha: float) -> float:
    t0 = time.perf_counter()
    r = httpx.post(url + "/api/v1/designs/evaluate", json={"design": {"a": a, "alpha": alpha},
                                                           "resolution": "standard"}, timeout=60)
    dt = time.perf_counter() - t0
    assert r.status_code == 200 and r.json()["cached"] is False, r.text
    return dt


def _time_to_first_progress(url: str, seed: int) -> float:
    t0 = time.perf_counter()
    r = httpx.post(url + "/api/v1/jobs", json={"kind": "optimize", "algorithm": "mogeo", "population": 6,
                                               "iterations": 3, "seed": seed, "resolution": "coarse"})
    assert r.status_code == 202, r.text
    job_id = r.json()["id"]
    while True:
        j = httpx.get(f"{url}/api/v1/jobs/{job_id}").json()
        if j["progress"] > 0 or j["status"] in ("succeeded", "failed"):
            assert j["status"] != "failed", j
            return time.perf_counter() - t0
        assert time.perf_counter() - t0 < 60, j
        time.sleep(0.01)


def test_first_requests_cost_what_later_ones_do(api):
    url, log = api
    assert "pool processes ready in" in log.read_text()  # said on the console, with the duration
    assert "objects frozen out of the garbage collector's sight" in log.read_text()  # gc.freeze after warming
    first = _timed_evaluate(url, 0.91, 0.52)
    later = min(_timed_evaluate(url, 0.93, 0.50), _timed_evaluate(url, 0.95, 0.48))
    print(f"first uncached evaluate {first * 1e3:.0f} ms, later uncached {later * 1e3:.0f} ms")
    assert first <= 3 * later, (first, later)
    job_first = _time_to_first_progress(url, 1)
    job_later = min(_time_to_first_progress(url, 2), _time_to_first_progress(url, 3))
    print(f"first optimise job's first progress after {job_first * 1e3:.0f} ms, later {job_later * 1e3:.0f} ms")
    assert job_first <= 3 * job_later + 0.05, (job_first, job_later)
