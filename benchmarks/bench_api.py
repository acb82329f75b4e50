"""Latency and throughput of the API on loopback: a cached design evaluation, an inverse-kinematics call
with 100 poses and an inverse-dynamics call at 2,001 samples of eq. 98, from 64 concurrent clients and from
1, against uvicorn with 2 workers, in embedded mode (memory cache per worker) and in Redis mode (a private
redis-server on a free port, stopped by PID); and the same requests in-process (``--modes inprocess``).

    python benchmarks/bench_api.py [--duration 5] [--clients 64 1] [--workers 2]
                                   [--modes embedded,redis,inprocess] [--load wrk|httpx] [--requests 1000]

The load comes from wrk (Debian's package; the default when installed) or from httpx.AsyncClient. On a
2-core machine the Python client takes as much CPU as the server, so wrk measures the server. With 64
clients the latency is mostly queueing (Little's law: latency ≈ clients / throughput). wrk corrects its
percentiles for coordinated omission: a stall of T ms with one request in flight counts as about
T / (mean time between requests) requests, so at one client a few 200 ms pauses (a full garbage collection)
make a p99 of ~150 ms although fewer than 0.2 % of the requests waited.
Prints a table: requests, throughput (req/s), p50 and p99 latency (ms).

``inprocess`` calls the ASGI app directly (no sockets, no HTTP parser) in a tight loop, one request at a
time, and times each request twice: wall clock and the process's CPU time. On a shared machine the CPU time
is the steadier figure (a preempted request's wall time includes the other programs' turn). It also times
the core computation alone (``compute``: the kinematics and constraints, the inverse dynamics) and prints
the ratios the service is held to: kinematics ×100 p50 against the cached evaluate's, p99 against p50, and
the dynamics request against its computation.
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
DYNAMICS = {"design": DESIGN, "trajectory": {"kind": "paper"}, "n_samples": 2001}
OPERATIONS = [("evaluate (cached)", "/api/v1/designs/evaluate", EVALUATE),
              ("kinematics/inverse x100", "/api/v1/kinematics/inverse", KINEMATICS),
              ("dynamics/inverse x2001", "/api/v1/dynamics/inverse", DYNAMICS)]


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
    deadline = time.monotonic() + 600  # the warm start compiles the kernels: ~20 s idle, minutes under load
    while time.monotonic() < deadline and p.poll() is None:
        try:
            if httpx.get(url + "/health", timeout=1).status_code == 200:
                return p, url
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    if p.poll() is None:
        os.killpg(p.pid, signal.SIGTERM)
        p.wait(20)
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
    if m is None:  # no response measured
        return float("nan")
    v, unit = float(m.group(1)), m.group(2)
    return v / 1000 if unit == "us" else (v * 1000 if unit == "s" else v)


def wrk_load(url: str, path: str, body: dict, clients: int, duration: float, tmp: Path) -> dict:
    """The same load from wrk (a C load generator: it leaves the CPUs to the server, where the Python
    client competes with it on this 2-core machine)."""
    script = tmp / "post.lua"
    script.write_text('wrk.method = "POST"\nwrk.body = %s\nwrk.headers["Content-Type"] = "application/json"\n'
                      % json.dumps(json.dumps(body)))
    proc = subprocess.run(["wrk", f"-t{min(2, clients)}", f"-c{clients}", f"-d{max(1, int(round(duration)))}s",
                           "--latency", "--timeout", "30s", "-s", str(script), url + path], capture_output=True, text=True,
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
            assert httpx.post(url + "/api/v1/dynamics/inverse", json=DYNAMICS, timeout=60).status_code == 200
        for name, path, body in OPERATIONS:
            for clients in args.clients:
                if "dynamics" in name and clients > 1:
                    continue  # ~50 ms of computation each: 64 clients would queue for seconds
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


def _percentiles(a: list[float]) -> tuple[float, float]:
    x = np.array(a) * 1e3
    return float(np.percentile(x, 50)), float(np.percentile(x, 99))


def bench_inprocess(args) -> list[tuple]:
    """The operations through the ASGI app in this process, one at a time: (mode, operation, 'wall'|'cpu',
    requests, p50, p99) rows, and the core computations alone."""
    import gc

    from rpsp import dynamics
    from rpsp.kinematics import evaluate_constraints, inverse_kinematics
    from rpsp.trajectory import paper_trajectory
    from rpsp_api.main import create_app
    from rpsp_services import Settings
    from rpsp_services.specs import build_model

    app = create_app(Settings(redis_url=None, warm_start=False, processes=1))

    async def call(path: str, body: bytes) -> int:
        scope = {"type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1", "method": "POST",
                 "scheme": "http", "path": path, "raw_path": path.encode(), "query_string": b"", "root_path": "",
                 "headers": [(b"host", b"bench"), (b"content-type", b"application/json"),
                             (b"content-length", str(len(body)).encode())],
                 "client": ("127.0.0.1", 1), "server": ("127.0.0.1", 80), "state": {}}
        messages = [{"type": "http.request", "body": body, "more_body": False}]
        status = []

        async def receive():
            if messages:
                return messages.pop()
            await asyncio.Event().wait()  # no disconnect while the request is answered

        async def send(message):
            if message["type"] == "http.response.start":
                status.append(message["status"])

        await app(scope, receive, send)
        return status[0]

    def timed(fn, n: int) -> tuple[list[float], list[float]]:
        wall, cpu = [], []
        for _ in range(n):
            t, c = time.perf_counter(), time.process_time()
            fn()
            wall.append(time.perf_counter() - t)
            cpu.append(time.process_time() - c)
        return wall, cpu

    model = build_model(DESIGN)
    q = np.asarray(POSES)
    trajectory = paper_trajectory()
    compute = {"kinematics/inverse x100": lambda: evaluate_constraints(model, q, kin=inverse_kinematics(model, q),
                                                                       with_kci=True),
               "dynamics/inverse x2001": lambda: dynamics.inverse_dynamics(model, trajectory, n_samples=2001)}
    rows = []
    loop = asyncio.new_event_loop()
    try:
        for name, path, body in OPERATIONS:
            raw = json.dumps(body).encode()
            n = args.requests if "dynamics" not in name else max(20, args.requests // 20)
            for _ in range(5):  # warm: the cache entry, compiled kernels, first calls
                assert loop.run_until_complete(call(path, raw)) == 200
            collections_before = sum(g["collections"] for g in gc.get_stats())
            wall, cpu = timed(lambda: loop.run_until_complete(call(path, raw)), n)
            collections = sum(g["collections"] for g in gc.get_stats()) - collections_before
            rows.append(("inprocess", name, "wall", n, *_percentiles(wall), collections))
            rows.append(("inprocess", name, "cpu", n, *_percentiles(cpu), collections))
            if name in compute:
                compute[name]()
                wall, cpu = timed(compute[name], n)
                rows.append(("compute", name, "wall", n, *_percentiles(wall), None))
                rows.append(("compute", name, "cpu", n, *_percentiles(cpu), None))
    finally:
        loop.close()
        app.state.services.close()
    return rows


def print_inprocess(rows: list[tuple]) -> None:
    print(f"\nin-process (ASGI app called directly, one request at a time), load average {os.getloadavg()[0]:.1f}")
    print(f"{'mode':<9} {'operation':<24} {'clock':>5} {'requests':>8} {'p50 ms':>8} {'p99 ms':>8} {'GC runs':>7}")
    for mode, name, clock, n, p50, p99, gcs in rows:
        print(f"{mode:<9} {name:<24} {clock:>5} {n:>8} {p50:>8.3f} {p99:>8.3f} {'' if gcs is None else gcs:>7}")
    get = {(m, name, clock): (p50, p99) for m, name, clock, _, p50, p99, _ in rows}
    for clock in ("cpu", "wall"):
        ev = get[("inprocess", "evaluate (cached)", clock)]
        kin = get[("inprocess", "kinematics/inverse x100", clock)]
        dyn = get[("inprocess", "dynamics/inverse x2001", clock)]
        dyn_c = get[("compute", "dynamics/inverse x2001", clock)]
        print(f"{clock:>4}: kinematics p50 / evaluate p50 = {kin[0] / ev[0]:.2f} (target <= 1.5), kinematics "
              f"p99 / p50 = {kin[1] / kin[0]:.2f} (<= 2); dynamics p50 / compute p50 = {dyn[0] / dyn_c[0]:.2f} "
              f"(<= 1.5), dynamics p99 / p50 = {dyn[1] / dyn[0]:.2f} (<= 2)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=5.0, help="seconds of load per operation")
    ap.add_argument("--clients", type=int, nargs="+", default=[64, 1], help="concurrent clients (one row each)")
    ap.add_argument("--load", choices=["wrk", "httpx"], default="wrk" if shutil.which("wrk") else "httpx",
                    help="load generator: wrk (Debian package, default when installed) or httpx.AsyncClient")
    ap.add_argument("--workers", type=int, default=2, help="uvicorn worker processes")
    ap.add_argument("--modes", default="embedded,redis", help="embedded, redis (uvicorn under load) and/or "
                                                              "inprocess (the ASGI app in a tight loop)")
    ap.add_argument("--requests", type=int, default=1000,
                    help="inprocess: requests per operation (a twentieth of them for the dynamics)")
    args = ap.parse_args()
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    inprocess = bench_inprocess(args) if "inprocess" in modes else []
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for mode in modes:
            if mode != "inprocess":
                rows += bench_mode(mode, args, Path(d))
    if inprocess:
        print_inprocess(inprocess)
    if not rows:
        return
    print(f"\nload from {args.load}, {args.workers} uvicorn workers, {args.duration:g} s per row, "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}")
    print(f"{'mode':<9} {'operation':<24} {'clients':>7} {'requests':>8} {'errors':>6} {'req/s':>8} {'p50 ms':>8} "
          f"{'p99 ms':>8}")
    for mode, name, clients, n, err, rps, p50, p99 in rows:
        print(f"{mode:<9} {name:<24} {clients:>7} {n:>8} {err:>6} {rps:>8.0f} {p50:>8.2f} {p99:>8.2f}")


if __name__ == "__main__":
    main()
