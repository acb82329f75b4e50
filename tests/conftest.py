"""Generic fixtures shared by every test package: free ports and private redis-server instances.

A test never touches the Redis on 127.0.0.1:6379: ``redis_server`` starts its own daemon on a free port
(no persistence; ``RedisServer(aof=True)`` for restart tests) and stops it by PID.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import time
from pathlib import Path

import pytest


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class RedisServer:
    """A private ``redis-server --daemonize yes`` on a free loopback port, stopped by its PID."""

    def __init__(self, directory: Path, aof: bool = False, port: int | None = None,
                 args: tuple[str, ...] = ()) -> None:
        self.dir = Path(directory)
        self.args = tuple(args)  # more redis-server options, e.g. ("--maxmemory", "2mb")
        self.dir.mkdir(parents=True, exist_ok=True)
        self.aof = aof
        self.port = port or free_port()
        self.pidfile = self.dir / "redis.pid"
        self.pid: int | None = None

    @property
    def url(self) -> str:
        return f"redis://127.0.0.1:{self.port}/0"

    def client(self):
        import redis

        return redis.Redis(host="127.0.0.1", port=self.port, socket_timeout=2, socket_connect_timeout=2)

    def ping(self) -> bool:
        try:
            return bool(self.client().ping())
        except Exception:
            return False

    def start(self, timeout: float = 10.0) -> "RedisServer":
        if self.pidfile.exists():
            self.pidfile.unlink()
        cmd = ["redis-server", "--daemonize", "yes", "--bind", "127.0.0.1", "--port", str(self.port),
               "--save", "", "--pidfile", str(self.pidfile), "--dir", str(self.dir),
               "--logfile", str(self.dir / "redis.log")]
        cmd += ["--appendonly", "yes", "--appendfsync", "always"] if self.aof else ["--appendonly", "no"]
        cmd += list(self.args)
        subprocess.run(cmd, check=True, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.pidfile.exists() and self.pidfile.read_text().strip() and self.ping():
                self.pid = int(self.pidfile.read_text().strip())
                return self
            time.sleep(0.05)
        raise RuntimeError(f"redis-server on port {self.port} did not start: "
                           f"{(self.dir / 'redis.log').read_text()[-2000:] if (self.dir / 'redis.log').exists() else ''}")

    def stop(self, timeout: float = 10.0) -> None:
        pid, self.pid = self.pid, None
        if pid is None:
            return
        try:
            os.kill(pid, signal.SIGTERM)
        except ProcessLookupError:
            return
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                return
            time.sleep(0.05)
        os.kill(pid, signal.SIGKILL)

    def restart(self) -> "RedisServer":
        self.stop()
        return self.start()


@pytest.fixture
def redis_factory(tmp_path_factory):
    """``make(aof=False, args=()) -> RedisServer`` (started); every server made is stopped at teardown."""
    if shutil.which("redis-server") is None:
        pytest.skip("redis-server is not installed")
    made: list[RedisServer] = []

    def make(aof: bool = False, args: tuple[str, ...] = ()) -> RedisServer:
        s = RedisServer(tmp_path_factory.mktemp("redis"), aof=aof, args=args).start()
        made.append(s)
        return s

    yield make
    for s in made:
        s.stop()


@pytest.fixture(scope="module")
def redis_server(tmp_path_factory):
    """One private redis-server (no persistence) for a test module."""
    if shutil.which("redis-server") is None:
        pytest.skip("redis-server is not installed")
    s = RedisServer(tmp_path_factory.mktemp("redis")).start()
    yield s
    s.stop()
