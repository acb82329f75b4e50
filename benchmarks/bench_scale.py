"""Scale-out of the Celery service: sweep and evaluate_batch throughput with 1 and 2 worker processes.

    .venv/bin/python benchmarks/bench_scale.py [--n 20] [--batch 2000] [--resolution standard]
                                               [--chunk-sizes 4] [--processes 1 2] [--repeat 1]

Each run starts its own redis-server (a free port, stopped by PID) and real Celery workers (`celery -A
rpsp_worker.app worker -c P`, prefork, prefetch 1 as the service configures it), waits until they are ready
(kernels loaded from numba's cache), then submits through the service layer (the same `JobRunner.submit`
the API calls) an n × n sweep at ``--resolution`` and an evaluate_batch of ``--batch`` designs drawn in the
default box, on a cold cache (a fresh Redis per run), and times submit → succeeded. Prints designs/s per
(job, chunk size, processes) and the speed-up of P processes over 1. Run it on a quiet machine: the figure
is throughput of the whole machine.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import numpy as np
from bench_api import start_redis  # the same private redis-server (this directory is on sys.path)


def start_worker(env: dict, processes: int, log: Path) -> subprocess.Popen:
    argv = [sys.executable, "-m", "celery", "-A", "rpsp_worker.app", "worker", "-P", "prefork", "-c", str(processes),
            "--loglevel=info", "-n", f"bench-{uuid.uuid4().hex[:6]}@%h", "--without-gossip", "--without-mingle"]
    fh = open(log, "wb")
    p = subprocess.Popen(argv, env=env, stdout=fh, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                         start_new_session=True)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:
        if " ready." in log.read_text(errors="replace"):
            return p
        if p.poll() is not None:
            break
        time.sleep(0.1)
    raise RuntimeError(f"worker did not start:\n{log.read_text(errors='replace')[-3000:]}")


def stop_worker(p: subprocess.Popen) -> None:
    try:
        os.killpg(p.pid, signal.SIGTERM)
        p.wait(30)
    except (ProcessLookupError, subprocess.TimeoutExpired):
        os.killpg(p.pid, signal.SIGKILL)


def run_job(services, spec: dict, timeout: float = 3600) -> tuple[float, dict]:
    t0 = time.perf_counter()
    job = services.runner.submit(spec)
    while True:
        rec = services.store.get(job["id"])
        if rec["status"] not in ("queued", "running"):
            break
        if time.perf_counter() - t0 > timeout:
            raise RuntimeError(f"job did not finish in {timeout} s: {rec}")
        time.sleep(0.05)
    wall = time.perf_counter() - t0
    if rec["status"] != "succeeded":
        raise RuntimeError(f"job ended {rec['status']}: {rec.get('message')}")
    return wall, services.store.result(job["id"])


def measure(processes: int, chunk_size: int, args) -> dict[str, float]:
    from rpsp_services import Settings
    from rpsp_services.context import build_services

    with tempfile.TemporaryDirectory(prefix="rpsp-scale-") as tmp:
        tmp = Path(tmp)
        # bounded, noeviction: the layout the service recommends (and no start-up warning)
        redis_url, redis_pid = start_redis(tmp, ("--maxmemory", "4gb", "--maxmemory-policy", "noeviction"))
        prefix = f"bench{uuid.uuid4().hex[:6]}"
        env = {**os.environ, "REDIS_URL": redis_url, "RPSP_KEY_PREFIX": prefix, "RPSP_CHUNK_SIZE": str(chunk_size),
               "RPSP_MAX_SWEEP_DESIGNS": "1000000", "RPSP_MAX_BATCH_DESIGNS": "1000000", "PYTHONUNBUFFERED": "1",
               "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
        worker = start_worker(env, processes, tmp / "worker.log")
        services = build_services(Settings(redis_url=redis_url, key_prefix=prefix, chunk_size=chunk_size,
                                           warm_start=False, max_sweep_designs=1_000_000,
                                           max_batch_designs=1_000_000))
        try:
            out = {}
            sweep = {"kind": "sweep", "n_a": args.n, "n_alpha": args.n, "resolution": args.resolution}
            wall, res = run_job(services, sweep)
            out["sweep"] = res["evaluations"] / wall
            rng = np.random.default_rng(0)
            designs = [{"a": float(a), "alpha": float(al)}
                       for a, al in zip(rng.uniform(0.45, 1.5, args.batch), rng.uniform(0.0, np.pi / 2, args.batch))]
            batch = {"kind": "evaluate_batch", "designs": designs, "resolution": args.resolution}
            wall, res = run_job(services, batch)
            out["evaluate_batch"] = len(res["results"]) / wall
            return out
        finally:
            services.close()
            stop_worker(worker)
            try:
                os.kill(redis_pid, signal.SIGTERM)
            except ProcessLookupError:
                pass


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=20, help="sweep of n x n designs (default 20: 400 designs)")
    ap.add_argument("--batch", type=int, default=2000, help="designs of the evaluate_batch job")
    ap.add_argument("--resolution", default="standard")
    ap.add_argument("--chunk-sizes", type=int, nargs="+", default=[4])
    ap.add_argument("--processes", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeat", type=int, default=1, help="runs per configuration; the best is kept")
    args = ap.parse_args()
    print(f"cores: {os.cpu_count()}; sweep {args.n}x{args.n} and evaluate_batch of {args.batch} at "
          f"{args.resolution}, cold cache, prefetch 1")
    print("\n| job | chunk size | worker processes | designs/s | speed-up over 1 |")
    print("|---|---:|---:|---:|---:|")
    for cs in args.chunk_sizes:
        rates: dict[int, dict[str, float]] = {}
        for p in args.processes:
            runs = [measure(p, cs, args) for _ in range(args.repeat)]
            rates[p] = {k: max(r[k] for r in runs) for k in runs[0]}
        for job in ("sweep", "evaluate_batch"):
            base = rates.get(1, {}).get(job)
            for p in args.processes:
                up = f"{rates[p][job] / base:.2f}x" if base else "-"
                print(f"| {job} | {cs} | {p} | {rates[p][job]:.1f} | {up} |", flush=True)


if __name__ == "__main__":
    main()
