"""A big job end to end in Redis mode: a 200 × 200 sweep (40,000 designs) at `coarse` on real Celery workers,
its progress, and the API's memory while its result is fetched whole (streamed) and page by page.

    .venv/bin/python benchmarks/bench_big_sweep.py [--n 200] [--resolution coarse] [--processes 2]
                                                   [--chunk-size 4]

A private redis-server (free port, stopped by PID), one Celery worker with ``--processes`` pool processes,
uvicorn with one process. Prints the progress every 10 %, the wall time and designs/s, then for the
fetches: bytes, time and the API process's peak resident memory above its level before the fetch
(VmHWM, reset through /proc/<pid>/clear_refs), and, for comparison, the peak Python allocation of building
the same result whole as one response (what GET /result did before results were paged: the store's JSON
parsed, validated through the response model and encoded), measured in this process with tracemalloc.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
import tracemalloc
import uuid
from pathlib import Path

import httpx
from bench_api import start_api, start_redis  # this directory is on sys.path
from bench_scale import start_worker, stop_worker


def _kib(pid: int, field: str) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    raise KeyError(field)


def measure_fetch(pid: int, fn) -> tuple[float, int, int]:
    """(seconds, bytes, peak RSS above the level before, KiB) of ``fn() -> bytes``."""
    Path(f"/proc/{pid}/clear_refs").write_text("5")  # reset VmHWM to the current RSS
    before = _kib(pid, "VmRSS")
    t0 = time.perf_counter()
    n = fn()
    dt = time.perf_counter() - t0
    return dt, n, _kib(pid, "VmHWM") - before


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--resolution", default="coarse")
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--chunk-size", type=int, default=4)
    args = ap.parse_args()

    tmp = Path(tempfile.mkdtemp(prefix="rpsp-big-"))
    url, redis_pid = start_redis(tmp)
    env = {**os.environ, "REDIS_URL": url, "RPSP_KEY_PREFIX": f"big{uuid.uuid4().hex[:6]}",
           "RPSP_CHUNK_SIZE": str(args.chunk_size), "RPSP_MAX_SWEEP_DESIGNS": str(max(40_000, args.n ** 2)),
           "RPSP_PROCESSES": "1", "PYTHONUNBUFFERED": "1"}
    worker = api = None
    try:
        worker = start_worker(env, args.processes, tmp / "worker.log")
        api, base = start_api(env, 1, tmp / "api.log")
        pid = api.pid  # uvicorn with one process serves in the process it started
        spec = {"kind": "sweep", "n_a": args.n, "n_alpha": args.n, "resolution": args.resolution}
        t0 = time.perf_counter()
        r = httpx.post(base + "/api/v1/jobs", json=spec, timeout=60)
        assert r.status_code == 202, r.text
        jid = r.json()["id"]
        shown = -1
        while True:
            j = httpx.get(f"{base}/api/v1/jobs/{jid}", timeout=30).json()
            tenth = int(j["progress"] * 10)
            if tenth > shown:
                shown = tenth
                print(f"  {time.perf_counter() - t0:7.1f} s  {j['status']:9s} progress {j['progress']:.3f}  "
                      f"{j.get('message', '')}", flush=True)
            if j["status"] not in ("queued", "running"):
                break
            time.sleep(1.0)
        wall = time.perf_counter() - t0
        assert j["status"] == "succeeded", j
        n = args.n ** 2
        print(f"sweep {args.n}x{args.n} at {args.resolution}: {wall:.1f} s, {n / wall:.0f} designs/s "
              f"({args.processes} pool processes, chunks of {args.chunk_size})")
        rss0 = _kib(pid, "VmRSS")

        def whole() -> int:
            with httpx.stream("GET", f"{base}/api/v1/jobs/{jid}/result", timeout=300) as resp:
                assert resp.status_code == 200
                body = b"".join(resp.iter_bytes())
            res = json.loads(body)
            assert len(res["grid"]) == n, len(res["grid"])
            return len(body)

        def paged() -> int:
            total, offset, rows = 0, 0, 0
            with httpx.Client(base_url=base, timeout=60) as c:
                while offset is not None:
                    resp = c.get(f"/api/v1/jobs/{jid}/rows", params={"offset": offset, "limit": 1000,
                                                                      "format": "columns"})
                    b = resp.json()
                    total += len(resp.content)
                    rows += len(next(iter(b["columns"].values()))) if b["columns"] else 0
                    offset = b["next_offset"]
            assert rows == n, rows
            return total

        print(f"API process RSS after the job: {rss0 / 1024:.0f} MiB")
        for name, fn in (("GET /result (streamed)", whole), ("GET /rows, 40 windows of 1,000 as columns", paged),
                         ("GET /result (streamed), again", whole)):
            dt, nbytes, peak = measure_fetch(pid, fn)
            print(f"{name:45s} {nbytes / 1e6:7.1f} MB in {dt:5.2f} s; API peak RSS +{peak / 1024:.1f} MiB")

        # the old way, for comparison: the whole result parsed, validated by the response model, encoded
        from rpsp_api.schemas import JobResult
        from rpsp_services import Settings
        from rpsp_services.context import make_redis
        from rpsp_services.jobs import RedisJobStore

        store = RedisJobStore(make_redis(Settings(redis_url=url)), env["RPSP_KEY_PREFIX"])
        tracemalloc.start()
        res = store.result(jid)
        text = JobResult.model_validate(res).model_dump_json()
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        print(f"{'whole result built as one response (old way)':45s} {len(text) / 1e6:7.1f} MB; peak Python "
              f"allocation {peak / 2**20:.0f} MiB")
    finally:
        if api is not None:
            api.terminate()
            api.wait(30)
        if worker is not None:
            stop_worker(worker)
        os.kill(redis_pid, 15)


if __name__ == "__main__":
    main()
