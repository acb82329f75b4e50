"""Driving the explorer in a headless browser: Debian's Chromium and its flags, a free loopback port, and the
real API started in embedded mode in a subprocess. Used by the browser tests, the browser benchmarks and
``scripts/make_screenshot.py``; usable by anyone checking the explorer from a script."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx

#: Debian's Chromium (package ``chromium``), driven by Playwright with ``executable_path`` (no browser download)
CHROMIUM = "/usr/bin/chromium"
#: headless in a container: no sandbox, software WebGL (SwiftShader), nothing fetched in the background
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--enable-unsafe-swiftshader"]
#: s the API may take to answer /health: it compiles or loads its kernels first (~1 s with a warm numba
#: cache, up to ~100 s on a loaded machine with an empty one, over 180 s at a load of 10 after the kernels'
#: sources changed); ``RPSP_BROWSER_API_START_S`` overrides it
API_START_S = 480.0


def free_port() -> int:
    """A TCP port free on 127.0.0.1 now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_api(log_path: Path, port: int | None = None, cwd: Path | None = None) -> tuple[subprocess.Popen, str]:
    """The real API (uvicorn) on loopback in embedded mode (REDIS_URL and the API token removed: in-process
    jobs, memory cache), leading its own process group; (its process, its URL) once /health answers.
    RuntimeError with the log's path when it exits or does not answer in time."""
    port = free_port() if port is None else port
    env = {k: v for k, v in os.environ.items() if k not in ("REDIS_URL", "RPSP_REDIS_URL", "RPSP_API_TOKEN")}
    env.setdefault("RPSP_PROCESSES", "2")
    proc = subprocess.Popen([sys.executable, "-m", "uvicorn", "--factory", "rpsp_api.main:create_app",
                             "--host", "127.0.0.1", "--port", str(port), "--log-level", "warning"],
                            cwd=cwd, env=env, stdout=open(log_path, "w"), stderr=subprocess.STDOUT,
                            start_new_session=True)
    url = f"http://127.0.0.1:{port}"
    wait_s = float(os.environ.get("RPSP_BROWSER_API_START_S", API_START_S))
    deadline = time.time() + wait_s
    while time.time() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"the API exited ({proc.returncode}); see {log_path}")
        try:
            if httpx.get(f"{url}/health", timeout=1.0).status_code == 200:
                return proc, url
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    stop_api(proc)
    raise RuntimeError(f"the API did not answer /health within {wait_s:.0f} s; see {log_path}")


def stop_api(proc: subprocess.Popen) -> None:
    """Stop the API and its process-pool workers: the whole process group it leads (:func:`start_api`)."""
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
