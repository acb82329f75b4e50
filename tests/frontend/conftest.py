"""Fixtures of the explorer's browser tests: the real API (uvicorn in a subprocess), the explorer (in this
process, via ``build_server``), and Debian's Chromium driven by Playwright (never a browser download)."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

ROOT = Path(__file__).resolve().parents[2]
SHOTS = ROOT / "tests" / "_screenshots"
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--enable-unsafe-swiftshader"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_api(port: int, log_path: Path) -> subprocess.Popen:
    """The real API on loopback, embedded mode (no REDIS_URL): in-process jobs, memory cache."""
    env = {k: v for k, v in os.environ.items() if k not in ("REDIS_URL", "RPSP_REDIS_URL", "RPSP_API_TOKEN")}
    env.setdefault("RPSP_PROCESSES", "2")
    log = open(log_path, "w")
    proc = subprocess.Popen([sys.executable, "-m", "uvicorn", "--factory", "rpsp_api.main:create_app",
                             "--host", "127.0.0.1", "--port", str(port), "--log-level", "warning"],
                            cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    # the API answers /health once its kernels are compiled or loaded (warm start): up to ~100 s on a
    # loaded machine with an empty numba cache, ~1 s with a warm one, and over 180 s at a load of 10 after
    # the kernels' sources changed (RPSP_BROWSER_API_START_S overrides the wait)
    wait_s = float(os.environ.get("RPSP_BROWSER_API_START_S", "480"))
    deadline = time.time() + wait_s
    while time.time() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"the API exited ({proc.returncode}); see {log_path}")
        try:
            if httpx.get(f"http://127.0.0.1:{port}/health", timeout=1.0).status_code == 200:
                return proc
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    stop_api(proc)
    raise RuntimeError(f"the API did not answer /health within {wait_s:.0f} s; see {log_path}")


def stop_api(proc: subprocess.Popen) -> None:
    """Stop the API and its process-pool workers: the whole process group it leads (started above)."""
    try:
        os.killpg(proc.pid, signal.SIGTERM)
    except ProcessLookupError:
        return
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        pass
    try:
        os.killpg(proc.pid, signal.SIGKILL)  # pool workers that outlived uvicorn's shutdown
    except ProcessLookupError:
        pass


@pytest.fixture(scope="session")
def shots_dir() -> Path:
    SHOTS.mkdir(parents=True, exist_ok=True)
    return SHOTS


@pytest.fixture(scope="session")
def api_url(shots_dir):
    port = free_port()
    proc = start_api(port, shots_dir / "api.log")
    yield f"http://127.0.0.1:{port}"
    stop_api(proc)


@pytest.fixture(scope="session")
def explorer(api_url):
    from rpsp_explorer.app import build_server

    port = free_port()
    server, handle = build_server(api_url, "127.0.0.1", port)
    yield handle
    handle.stop()


@pytest.fixture(scope="session")
def browser():
    if not os.path.exists(CHROMIUM):
        pytest.skip(f"{CHROMIUM} is not installed (apt-get install chromium)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        yield b
        b.close()
