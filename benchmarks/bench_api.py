"""Latency and throughput of the API on loopback: a cached design evaluation and an inverse-kinematics call
with 100 poses, from 64 concurrent clients and from 1, against uvicorn with 2 workers, in embedded mode
(memory cache per worker) and in Redis mode (a private redis-server on a free port, stopped by PID).

    python benchmarks/bench_api.py [--duration 5] [--clients 64 1] [--workers 2] [--modes embedded,redis]
                                   [--load wrk|httpx]

The load comes from wrk (Debian's package; the default when installed) or from httpx.AsyncClient. On a
2-core machine the Python client takes as much CPU as the server, so wrk measures the server. With 64
clients the latency is mostly queueing (Little's law: latency ≈ clients / throughput).
Prints a table: requests, throughput (req/s), p50 and p99 latency (ms).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np

DESIGN = {"a": 0.83, "alpha": 0.46}
EVALUATE = {"design": DESIGN, "resolution": "coarse"}
POSES = np.column_stack([np.linspace(1.85, 2.05, 100), np.linspace(-0.1, 0.1, 100),
                         np.linspace(0.05, -0.05, 100), np.linspace(-0.2, 0.2, 100)]).tolist()
KINEMATICS = {"design": DESIGN, "poses": POSES}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_redis(tmp: Path, args: tuple[str, ...] = ()) -> tuple[str, int]:
    """A private redis-server on a free port (more options in ``args``): (its URL, its PID)."""
    port = free_port()
    pidfile = tmp / "redis.pid"
    subprocess.run(["redis-server", "--daemonize", "yes", "--bind", "127.0.0.1", "--port", str(port), "--save", "",
                    "--appendonly", "no", "--pidfile", str(pidfile), "--dir", str(tmp),
                    "--logfile", str(tmp / "redis.log"), *args], check=True, stdout=subprocess.DEVNULL)
    for _ in range(100):
        if pidfile.exists() and pidfile.read_text().strip():
            return f"redis://127.0.0.1:{port}/0", int(pidfile.read_text())
        time.sleep(0.05)
    raise RuntimeError("redis-server did not start")


def start_api(env: dict, workers: int, log: Path) -> tuple[subprocess.Popen, str]:
    port = free_port()
    p = subprocess.Popen([sys.executable, "-m", "uvicorn", "--factory", "rpsp_api.main:create_app", "--host",
                          "127.0.0.1", "--port", str(port), "--workers", str(workers), "--log-level", "warning",
                          "--no-access-log"], env=env, stdout=open(log, "wb"), stderr=subprocess.STDOUT,
                         start_new_session=True)
    url = f"http://127.0.0.1:{port}"
    for _ in range(300):
        try:
            if httpx.get(url + "/health", timeout=1).status_code == 200:
                return p, url
        except httpx.HTTPError:
            pass
        time.sleep(0.1)
    raise RuntimeError(f"API did not start: {log.read_text()[-2000:]}")


async def load(url: str, path: str, body: dict, clients: int, duration: float) -> dict:
    limits = httpx.Limits(max_connections=clients, max_keepalive_connections=clients)
    lat: list[float] = []
    errors = 0
    async with httpx.AsyncClient(base_url=url, limits=limits, timeout=30) as client:
        stop = time.perf_counter() + duration

        async def one():
            nonlocal errors
            while time.perf_counter() < stop:
                t0 = time.perf_counter()
                try:
                    r = await client.post(path, json=body)
                except httpx.TransportError:
                    errors += 1
                    continue
                dt = time.perf_counter() - t0
                if r.status_code == 200:
                    lat.append(dt)
                else:
                    errors += 1

        t0 = time.perf_counter()
        await asyncio.gather(*(one() for _ in range(clients)))
        wall = time.perf_counter() - t0
    a = np.array(lat) * 1e3
    return {"n": len(lat), "errors": errors, "rps": len(lat) / wall,
            "p50": float(np.percentile(a, 50)) if a.size else float("nan"),
            "p99": float(np.percentile(a, 99)) if a.size else float("nan")}


def _ms(text: str) -> float:
    m = re.match(r"([\d.]+)(us|ms|s)", text)
    v, unit = float(m.group(1)), m.group(2)
    return v / 1000 if unit == "us" else (v * 1000 if unit == "s" else v)


def wrk_load(url: str, path: str, body: dict, clients: int, duration: float, tmp: Path) -> dict:
    """The same load from wrk (a C load generator: it leaves the CPUs to the server, where the Python
    client competes with it on this 2-core machine)."""
    script = tmp / "post.lua"
    script.write_text('wrk.method = "POST"\nwrk.body = %s\nwrk.headers["Content-Type"] = "application/json"\n'
                      % json.dumps(json.dumps(body)))
    proc = subprocess.run(["wrk", f"-t{min(2, clients)}", f"-c{clients}", f"-d{max(1, int(round(duration)))}s",
                           "--latency", "-s", str(script), url + path], capture_output=True, text=True,
                          timeout=duration + 60)
    out = proc.stdout
    found = re.search(r"(\d+) requests in", out)
    if found is None:
        raise RuntimeError(f"wrk failed: {proc.stdout[-500:]} {proc.stderr[-500:]}")
    n = int(found.group(1))
    bad = re.search(r"Non-2xx or 3xx responses: (\d+)", out)
    sock = re.search(r"Socket errors: connect (\d+), read (\d+), write (\d+), timeout (\d+)", out)
    errors = (int(bad.group(1)) if bad else 0) + (sum(int(x) for x in sock.groups()) if sock else 0)
    return {"n": n - (int(bad.group(1)) if bad else 0), "errors": errors,
            "rps": float(re.search(r"Requests/sec:\s+([\d.]+)", out).group(1)),
            "p50": _ms(re.search(r"50%\s+(\S+)", out).group(1)), "p99": _ms(re.search(r"99%\s+(\S+)", out).group(1))}


def bench_mode(mode: str, args, tmp: Path) -> list[tuple]:
    env = {k: v for k, v in os.environ.items() if k != "REDIS_URL" and not k.startswith("RPSP_")}
    redis_pid = None
    if mode == "redis":
        env["REDIS_URL"], redis_pid = start_redis(tmp)
    proc, url = start_api(env, args.workers, tmp / f"api-{mode}.log")
    rows = []
    try:
        # warm every worker's cache (embedded) / the Redis cache, and the code paths
        for _ in range(4 * args.workers):
            assert httpx.post(url + "/api/v1/designs/evaluate", json=EVALUATE, timeout=120).status_code == 200
            assert httpx.post(url + "/api/v1/kinematics/inverse", json=KINEMATICS, timeout=60).status_code == 200
        for name, path, body in [("evaluate (cached)", "/api/v1/designs/evaluate", EVALUATE),
                                 ("kinematics/inverse x100", "/api/v1/kinematics/inverse", KINEMATICS)]:
            for clients in args.clients:
                if args.load == "wrk":
                    r = wrk_load(url, path, body, clients, args.duration, tmp)
                else:
                    r = asyncio.run(load(url, path, body, clients, args.duration))
                rows.append((mode, name, clients, r["n"], r["errors"], r["rps"], r["p50"], r["p99"]))
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(20)
        if redis_pid:
            os.kill(redis_pid, signal.SIGTERM)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=5.0, help="seconds of load per operation")
    ap.add_argument("--clients", type=int, nargs="+", default=[64, 1], help="concurrent clients (one row each)")
    ap.add_argument("--load", choices=["wrk", "httpx"], default="wrk" if shutil.which("wrk") else "httpx",
                    help="load generator: wrk (Debian package, default when installed) or httpx.AsyncClient")
    ap.add_argument("--workers", type=int, default=2, help="uvicorn worker processes")
    ap.add_argument("--modes", default="embedded,redis")
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for mode in args.modes.split(","):
            rows += bench_mode(mode.strip(), args, Path(d))
    print(f"\nload from {args.load}, {args.workers} uvicorn workers, {args.duration:g} s per row, "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}")
    print(f"{'mode':<9} {'operation':<24} {'clients':>7} {'requests':>8} {'errors':>6} {'req/s':>8} {'p50 ms':>8} "
          f"{'p99 ms':>8}")
    for mode, name, clients, n, err, rps, p50, p99 in rows:
        print(f"{mode:<9} {name:<24} {clients:>7} {n:>8} {err:>6} {rps:>8.0f} {p50:>8.2f} {p99:>8.2f}")


if __name__ == "__main__":
    main()
