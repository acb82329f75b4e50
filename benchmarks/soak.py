"""Faults under load: 32 clients on the API while a sweep, an evaluate_batch and an optimize job run on two
Celery workers, and a worker is SIGKILLed, Redis restarted (AOF on) and one uvicorn worker process SIGKILLed.

    .venv/bin/python benchmarks/soak.py [--clients 32] [--short] [--json out.json]

Everything is a real process: a private redis-server (a free port, AOF ``appendfsync always``, stopped by PID),
two Celery workers (prefork, one process each, short visibility timeout so a lost chunk comes back in
seconds), uvicorn with two worker processes (its supervisor respawns a killed one). Clients (asyncio +
httpx, one process) cycle through a cached ``designs/evaluate``, ``kinematics/inverse`` with 100 poses and a
job-status poll. The faults are timed by the sweep's progress
(the longest job), so they land while the jobs run whatever the machine's speed:

* at 10 %: SIGKILL the first Celery worker's whole session (the chunk it holds is never acknowledged);
  a replacement starts at once in the background, as a supervisor (compose ``restart:``) would;
* at 30 %: Redis stopped (SIGTERM: AOF flushed), started again 3 s later on the same port and directory;
* at 50 %: SIGKILL one uvicorn worker process.

The load runs until every job is terminal (at most ``--timeout``). Then every check below must hold, and the
script prints the counts and exits 0, else 1 (naming what failed):

* every job succeeded; each sweep and batch row equals a direct core evaluation at the same resolution
  (relative 1e-12); the optimize job's front equals the optimiser replayed in-process with the same seed;
* no 5xx other than 503; every 503 carries a Retry-After header; 503s only while Redis was down or within
  ``--grace`` seconds after it answered again;
* recovery times: Redis up → first job-status 200; uvicorn kill → its replacement process.

Connection errors (requests in flight on the killed uvicorn process, reset by the kernel) are counted
separately: the client saw no HTTP status for them.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
import uuid
from collections import Counter
from pathlib import Path

import httpx
import numpy as np
import bench_scale  # this directory is on sys.path
from bench_api import free_port

DESIGN = {"a": 0.83, "alpha": 0.46}
POSES = np.column_stack([np.linspace(1.85, 2.05, 100), np.linspace(-0.1, 0.1, 100),
                         np.linspace(0.05, -0.05, 100), np.linspace(-0.2, 0.2, 100)]).tolist()
ENV = {"RPSP_VISIBILITY_TIMEOUT_S": "8", "RPSP_CHUNK_SOFT_TIME_LIMIT_S": "30", "RPSP_LEASE_TTL_S": "3",
       "RPSP_CHUNK_SIZE": "1", "RPSP_MAX_JOBS_PER_CLIENT": "50", "RPSP_PROCESSES": "1",
       "RPSP_WATCHDOG_TIMEOUT_S": "60", "PYTHONUNBUFFERED": "1"}


class Redis:
    """A private redis-server with AOF (appendfsync always) on a fixed port and directory, restartable."""

    def __init__(self, tmp: Path) -> None:
        self.dir, self.port, self.pid = tmp / "redis", free_port(), None
        self.dir.mkdir()
        self.url = f"redis://127.0.0.1:{self.port}/0"

    def start(self) -> None:
        pidfile = self.dir / "redis.pid"
        pidfile.unlink(missing_ok=True)
        subprocess.run(["redis-server", "--daemonize", "yes", "--bind", "127.0.0.1", "--port", str(self.port),
                        "--save", "", "--appendonly", "yes", "--appendfsync", "always", "--pidfile", str(pidfile),
                        "--dir", str(self.dir), "--logfile", str(self.dir / "redis.log")],
                       check=True, stdout=subprocess.DEVNULL, stdin=subprocess.DEVNULL)
        import redis
        for _ in range(200):
            try:
                if pidfile.exists() and redis.Redis(port=self.port, socket_timeout=1).ping():
                    self.pid = int(pidfile.read_text())
                    return
            except redis.RedisError:
                pass
            time.sleep(0.05)
        raise RuntimeError("redis-server did not start")

    def stop(self) -> None:
        pid, self.pid = self.pid, None
        if pid is None:
            return
        os.kill(pid, signal.SIGTERM)
        for _ in range(200):
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                return
            time.sleep(0.05)
        os.kill(pid, signal.SIGKILL)


def spawn(argv: list[str], env: dict, log: Path) -> subprocess.Popen:
    return subprocess.Popen(argv, env=env, stdout=open(log, "wb"), stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL, start_new_session=True)


def start_worker(env: dict, tmp: Path, name: str) -> subprocess.Popen:
    """A Celery worker with one pool process, ready to consume (bench_scale's start-up and wait)."""
    return bench_scale.start_worker(env, 1, tmp / f"worker-{name}.log")


def start_api(env: dict, tmp: Path) -> tuple[subprocess.Popen, str]:
    port = free_port()
    p = spawn([sys.executable, "-m", "uvicorn", "--factory", "rpsp_api.main:create_app", "--host", "127.0.0.1",
               "--port", str(port), "--workers", "2", "--log-level", "warning", "--no-access-log"],
              env, tmp / "api.log")
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline:
        try:
            if len(children(p.pid)) == 2 and httpx.get(url + "/health", timeout=1).status_code == 200:
                return p, url
        except httpx.HTTPError:
            pass
        time.sleep(0.1)
    raise RuntimeError(f"API did not start:\n{(tmp / 'api.log').read_text(errors='replace')[-3000:]}")


def children(pid: int) -> list[int]:
    """uvicorn's worker processes: the children of its supervisor started by multiprocessing's spawn (not
    the resource tracker it also starts)."""
    try:
        kids = [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except FileNotFoundError:
        return []
    out = []
    for c in kids:
        try:
            cmd = Path(f"/proc/{c}/cmdline").read_bytes()
        except FileNotFoundError:
            continue
        if b"spawn_main" in cmd:
            out.append(c)
    return out


def killpg(p: subprocess.Popen, sig: int = signal.SIGKILL) -> None:
    try:
        os.killpg(p.pid, sig)
    except ProcessLookupError:
        pass
    try:
        p.wait(30)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)


class Load:
    """Clients cycling through three requests; every answer's status, time and Retry-After recorded."""

    def __init__(self, url: str, clients: int, job_ids: list[str]) -> None:
        self.url, self.clients, self.job_ids = url, clients, job_ids
        self.records: list[tuple[float, str, int, bool]] = []  # (t, route, status or -1, has Retry-After)
        self.stop = False

    async def run(self) -> None:
        limits = httpx.Limits(max_connections=self.clients, max_keepalive_connections=self.clients)
        requests = [("evaluate", "POST", "/api/v1/designs/evaluate", {"design": DESIGN, "resolution": "coarse"}),
                    ("kinematics", "POST", "/api/v1/kinematics/inverse", {"design": DESIGN, "poses": POSES})]
        requests += [(f"status", "GET", f"/api/v1/jobs/{j}", None) for j in self.job_ids]
        async with httpx.AsyncClient(base_url=self.url, limits=limits, timeout=15) as client:
            async def one(k: int) -> None:
                i = k
                while not self.stop:
                    name, method, path, body = requests[i % len(requests)]
                    i += 1
                    try:
                        r = await client.request(method, path, json=body)
                        self.records.append((time.monotonic(), name, r.status_code, "retry-after" in r.headers))
                    except httpx.HTTPError:
                        self.records.append((time.monotonic(), name, -1, False))
                        await asyncio.sleep(0.05)
            await asyncio.gather(*(one(k) for k in range(self.clients)))


def check_results(results: dict, specs: dict) -> list[str]:
    """Each job's numbers against the core, computed here in-process."""
    from rpsp.model import make_model
    from rpsp.objectives import evaluate_design
    from rpsp.optimize import DesignProblem, run_optimizer

    bad = []

    def same(row: dict, a: float, alpha: float, res) -> bool:
        ref = evaluate_design(make_model(a, alpha), res)  # a preset by its name, as the service evaluates it
        if row.get("failed") or bool(row["empty"]) != bool(ref.empty):
            return False
        return ref.empty or (abs(row["inv_volume"] / ref.inv_volume - 1) <= 1e-12
                             and abs(row["gamma_pt"] / ref.gamma_pt - 1) <= 1e-12)

    sw = specs["sweep"]
    (a0, a1), (l0, l1) = sw["bounds"]["a"], sw["bounds"]["alpha"]
    grid = results["sweep"]["grid"]
    pairs = zip(np.repeat(np.linspace(a0, a1, sw["n_a"]), sw["n_alpha"]),
                np.tile(np.linspace(l0, l1, sw["n_alpha"]), sw["n_a"]))
    if len(grid) != sw["n_a"] * sw["n_alpha"]:
        bad.append(f"sweep: {len(grid)} rows, expected {sw['n_a'] * sw['n_alpha']}")
    bad += [f"sweep row ({a:.4f}, {al:.4f}) differs from the core" for (a, al), row in zip(pairs, grid)
            if not same(row, a, al, sw["resolution"])]
    rows = results["batch"]["results"]
    if len(rows) != len(specs["batch"]["designs"]):
        bad.append(f"batch: {len(rows)} rows, expected {len(specs['batch']['designs'])}")
    bad += [f"batch row {d} differs from the core" for d, row in zip(specs["batch"]["designs"], rows)
            if not same(row, d["a"], d["alpha"], specs["batch"]["resolution"])]
    op = specs["optimize"]
    ref = run_optimizer(op["algorithm"], DesignProblem(resolution=op["resolution"]), op["population"],
                        op["iterations"], seed=op["seed"])
    ref_front = sorted((float(x[0]), float(x[1])) for x, ok in zip(ref.X, ref.feasible) if ok)
    got_front = sorted((p["a"], p["alpha"]) for p in results["optimize"]["pareto"])
    if len(ref_front) != len(got_front) or not np.allclose(got_front, ref_front, rtol=1e-12, atol=0):
        bad.append(f"optimize front ({len(got_front)} designs) differs from the replay ({len(ref_front)})")
    return bad


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--clients", type=int, default=32)
    ap.add_argument("--short", action="store_true", help="smaller jobs (the test suite's form)")
    ap.add_argument("--timeout", type=float, default=170.0, help="longest soak (s) before it fails")
    ap.add_argument("--grace", type=float, default=10.0, help="503s allowed this long after Redis is back (s)")
    ap.add_argument("--json", type=Path, help="write the figures here too")
    args = ap.parse_args()

    rng = np.random.default_rng(7)
    n = 8 if args.short else 12
    specs = {
        "sweep": {"kind": "sweep", "n_a": n, "n_alpha": n, "resolution": "standard",
                  "bounds": {"a": [0.7, 1.1], "alpha": [0.2, 1.2]}},
        "batch": {"kind": "evaluate_batch", "resolution": "coarse",
                  "designs": [{"a": float(a), "alpha": float(al)} for a, al in
                              zip(rng.uniform(0.55, 1.15, n * n), rng.uniform(0.1, 1.4, n * n))]},
        "optimize": {"kind": "optimize", "algorithm": "mogeo", "population": 6, "iterations": 10 if args.short else 20,
                     "seed": 11, "resolution": "coarse"},
    }
    tmp = Path(tempfile.mkdtemp(prefix="rpsp-soak-"))
    redis = Redis(tmp)
    redis.start()
    env = {**os.environ, **ENV, "REDIS_URL": redis.url, "RPSP_KEY_PREFIX": f"soak{uuid.uuid4().hex[:6]}"}
    procs: list[subprocess.Popen] = []
    t_events: dict[str, float] = {}
    t_setup = time.monotonic()
    try:
        w1 = start_worker(env, tmp, "w1")
        procs.append(w1)
        procs.append(start_worker(env, tmp, "w2"))
        api, url = start_api(env, tmp)
        procs.append(api)
        r = httpx.post(url + "/api/v1/designs/evaluate", json={"design": DESIGN, "resolution": "coarse"}, timeout=30)
        assert r.status_code == 200, r.text  # cached from here on
        ids = {}
        for name, spec in specs.items():
            r = httpx.post(url + "/api/v1/jobs", json=spec, timeout=30)
            assert r.status_code == 202, r.text
            ids[name] = r.json()["id"]
        load = Load(url, args.clients, list(ids.values()))
        final: dict[str, dict] = {}
        progress: dict[str, float] = {}

        async def poll_jobs(t0: float) -> None:
            async with httpx.AsyncClient(base_url=url, timeout=10) as c:
                while len(final) < len(ids) and time.monotonic() - t0 < args.timeout:
                    for name, jid in ids.items():
                        if name in final:
                            continue
                        try:
                            j = (await c.get(f"/api/v1/jobs/{jid}")).json()
                        except (httpx.HTTPError, ValueError):
                            continue
                        progress[name] = float(j.get("progress") or 0.0)
                        if j.get("status") in ("succeeded", "failed", "cancelled"):
                            final[name] = j
                            t_events[f"{name}_done"] = time.monotonic()
                    await asyncio.sleep(0.25)

        async def orchestrate() -> None:
            t0 = time.monotonic()
            t_events["start"] = t0
            task = asyncio.create_task(load.run())
            polling = asyncio.create_task(poll_jobs(t0))

            async def at(fraction: float) -> None:  # the sweep (the longest job) is the clock
                while progress.get("sweep", 0.0) < fraction and "sweep" not in final:
                    await asyncio.sleep(0.1)

            async def replace_worker() -> None:
                procs.append(await asyncio.to_thread(start_worker, env, tmp, "w1b"))
                t_events["worker_replaced"] = time.monotonic()

            await at(0.1)
            killpg(w1)
            t_events["worker_killed"] = time.monotonic()
            replacing = asyncio.create_task(replace_worker())  # in the background: the schedule goes on
            await at(0.3)
            redis.stop()
            t_events["redis_down"] = time.monotonic()
            await asyncio.sleep(3)
            await asyncio.to_thread(redis.start)
            t_events["redis_up"] = time.monotonic()
            await at(0.5)
            before = children(api.pid)
            os.kill(before[0], signal.SIGKILL)
            t_events["uvicorn_killed"] = time.monotonic()
            while time.monotonic() - t0 < args.timeout:
                now = children(api.pid)
                if len(now) == 2 and before[0] not in now:
                    t_events["uvicorn_replaced"] = time.monotonic()
                    break
                await asyncio.sleep(0.1)
            await polling
            load.stop = True
            await task
            await replacing

        asyncio.run(orchestrate())
        failures: list[str] = []
        for name in ids:
            if final.get(name, {}).get("status") != "succeeded":
                failures.append(f"job {name}: {final.get(name, 'not finished in time')}")
        t_check = time.monotonic()
        results = {}
        if not failures:
            for name, jid in ids.items():
                results[name] = httpx.get(f"{url}/api/v1/jobs/{jid}/result", timeout=30).json()
            failures += check_results(results, specs)
        t_check = time.monotonic() - t_check
    finally:
        for p in reversed(procs):
            killpg(p, signal.SIGTERM)
        redis.stop()

    t0 = t_events["start"]
    recs = load.records
    codes = Counter(c for _, _, c, _ in recs)
    by_route = {name: dict(Counter(c for _, n_, c, _ in recs if n_ == name)) for name in ("evaluate", "kinematics",
                                                                                           "status")}
    down, up = t_events["redis_down"], t_events["redis_up"]
    other_5xx = [(t - t0, n_, c) for t, n_, c, _ in recs if c >= 500 and c != 503]
    no_retry = [(t - t0, n_) for t, n_, c, ra in recs if c == 503 and not ra]
    stray_503 = [(t - t0, n_) for t, n_, c, _ in recs if c == 503 and not (down - 1 <= t <= up + args.grace)]
    last_done = max((t_events.get(f"{k}_done", float("inf")) for k in ids), default=float("inf"))
    for ev in ("worker_killed", "redis_down", "uvicorn_killed"):
        if t_events[ev] >= last_done:
            failures.append(f"{ev} at {t_events[ev] - t0:.1f} s came after every job had finished "
                            f"({last_done - t0:.1f} s): make the jobs longer")
    if other_5xx:
        failures.append(f"{len(other_5xx)} 5xx other than 503, first {other_5xx[:3]}")
    if no_retry:
        failures.append(f"{len(no_retry)} 503 without Retry-After, first {no_retry[:3]}")
    if stray_503:
        failures.append(f"{len(stray_503)} 503 outside the Redis outage (+{args.grace} s), first {stray_503[:3]}")
    first_ok = min((t for t, n_, c, _ in recs if n_ == "status" and c == 200 and t > up), default=float("nan"))
    figures = {
        "clients": args.clients, "short": args.short, "requests": len(recs),
        "duration_s": round(max(t for t, *_ in recs) - t0, 1) if recs else 0.0,
        "by_code": {str(k): v for k, v in sorted(codes.items())}, "by_route": by_route,
        "connection_errors": codes.get(-1, 0),
        "503_with_retry_after": sum(1 for *_, c, ra in recs if c == 503 and ra),
        "redis_down_s": round(up - down, 2),
        "status_200_after_redis_up_s": round(first_ok - up, 2),
        "worker_replacement_ready_s": round(t_events.get("worker_replaced", float("nan"))
                                            - t_events["worker_killed"], 1),
        "faults_at_s": {k: round(t_events[k] - t0, 1) for k in ("worker_killed", "redis_down", "redis_up",
                                                                 "uvicorn_killed")},
        "uvicorn_replacement_s": round(t_events.get("uvicorn_replaced", float("nan")) - t_events["uvicorn_killed"], 2),
        "jobs_done_at_s": {k[:-5]: round(v - t0, 1) for k, v in t_events.items() if k.endswith("_done")},
        "setup_s": round(t0 - t_setup, 1), "check_s": round(t_check, 1),
        "failures": failures,
    }
    print(json.dumps(figures, indent=2))
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2))
    print("SOAK OK" if not failures else "SOAK FAILED: " + "; ".join(failures))
    return 0 if not failures else 1


if __name__ == "__main__":
    sys.exit(main())
