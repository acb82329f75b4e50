"""Process fixtures for the distributed-mode tests: real Celery workers and a real uvicorn API as
subprocesses in their own sessions (a SIGKILL of the session takes the worker's pool children too)."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
import uuid
from pathlib import Path

import httpx
import pytest

#: short timeouts so a lost task comes back within seconds in the tests (production default: 60 s)
FAST_ENV = {"RPSP_VISIBILITY_TIMEOUT_S": "8", "RPSP_CHUNK_SOFT_TIME_LIMIT_S": "6", "RPSP_LEASE_TTL_S": "3",
            "RPSP_CHUNK_SIZE": "1", "RPSP_MAX_JOBS_PER_CLIENT": "50", "RPSP_PROCESSES": "1"}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Proc:
    def __init__(self, argv: list[str], env: dict, log: Path) -> None:
        self.log = log
        self._fh = open(log, "wb")
        self.p = subprocess.Popen(argv, env=env, stdout=self._fh, stderr=subprocess.STDOUT,
                                  stdin=subprocess.DEVNULL, start_new_session=True)

    def text(self) -> str:
        return self.log.read_text(errors="replace")

    def kill(self, sig=signal.SIGKILL) -> None:
        if self.p.poll() is None:
            try:
                os.killpg(self.p.pid, sig)
            except ProcessLookupError:
                pass
        try:
            self.p.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(self.p.pid, signal.SIGKILL)
            self.p.wait(5)
        self._fh.close()

    def stop(self) -> None:
        self.kill(signal.SIGTERM)


class Stack:
    """Start/stop workers and an API against one Redis with one key prefix."""

    def __init__(self, redis_url: str, tmp: Path) -> None:
        self.redis_url = redis_url
        self.tmp = tmp
        self.env = {**os.environ, "REDIS_URL": redis_url, "RPSP_KEY_PREFIX": f"t{uuid.uuid4().hex[:8]}",
                    "PYTHONUNBUFFERED": "1", **FAST_ENV}
        self.procs: list[Proc] = []
        self.api_url: str | None = None

    def worker(self, name: str, timeout: float = 120.0, concurrency: int = 1) -> Proc:
        argv = [sys.executable, "-m", "celery", "-A", "rpsp_worker.app", "worker", "-P", "prefork",
                "-c", str(concurrency),
                "--loglevel=info", "-n", f"{name}@%h", "--without-gossip", "--without-mingle"]
        p = Proc(argv, self.env, self.tmp / f"worker-{name}.log")
        self.procs.append(p)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if " ready." in p.text():
                return p
            if p.p.poll() is not None:
                break
            time.sleep(0.1)
        raise RuntimeError(f"worker {name} did not start:\n{p.text()[-3000:]}")

    def api(self, timeout: float = 120.0) -> str:
        port = _free_port()
        argv = [sys.executable, "-m", "uvicorn", "--factory", "rpsp_api.main:create_app", "--host", "127.0.0.1",
                "--port", str(port), "--log-level", "warning"]
        p = Proc(argv, self.env, self.tmp / f"api-{port}.log")
        self.procs.append(p)
        url = f"http://127.0.0.1:{port}"
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                if httpx.get(url + "/health", timeout=2).status_code == 200:
                    self.api_url = url
                    return url
            except httpx.HTTPError:
                pass
            if p.p.poll() is not None:
                break
            time.sleep(0.1)
        raise RuntimeError(f"API did not start:\n{p.text()[-3000:]}")

    def close(self) -> None:
        for p in reversed(self.procs):
            p.stop()


@pytest.fixture
def stack_factory(tmp_path):
    made: list[Stack] = []

    def make(redis_url: str) -> Stack:
        s = Stack(redis_url, tmp_path)
        made.append(s)
        return s

    yield make
    for s in made:
        s.close()


def wait_job(api: str, job_id: str, timeout: float, seen: list | None = None) -> dict:
    """Poll a job until it is terminal; ``seen`` collects the (status, progress) pairs observed."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        j = httpx.get(f"{api}/api/v1/jobs/{job_id}", timeout=5).json()
        if seen is not None:
            seen.append((j["status"], j["progress"]))
        if j["status"] in ("succeeded", "failed", "cancelled"):
            return j
        time.sleep(0.1)
    raise AssertionError(f"job {job_id} did not finish in {timeout} s: {j}")


def wait_progress(api: str, job_id: str, minimum: float, timeout: float = 60.0) -> dict:
    """Poll a job until its progress reaches ``minimum`` (or it is no longer queued/running)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        j = httpx.get(f"{api}/api/v1/jobs/{job_id}", timeout=5).json()
        if j["progress"] >= minimum or j["status"] not in ("queued", "running"):
            return j
        time.sleep(0.05)
    raise AssertionError(f"no progress: {j}")


def wait_job_through_outage(api, job_id: str, timeout: float) -> dict:
    """Poll a job until it is terminal, through a restart or an outage (connection errors and 503s are
    expected meanwhile). ``api``: the API's URL, or a callable giving the current one (the API restarts)."""
    url_of = api if callable(api) else (lambda: api)
    deadline = time.monotonic() + timeout
    j: dict = {}
    while time.monotonic() < deadline:
        try:
            r = httpx.get(f"{url_of()}/api/v1/jobs/{job_id}", timeout=5)
            if r.status_code == 200:
                j = r.json()
                if j["status"] in ("succeeded", "failed", "cancelled"):
                    return j
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    raise AssertionError(f"job {job_id} did not finish in {timeout} s: {j}")


@pytest.fixture
def waiter():
    return wait_job
