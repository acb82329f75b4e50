"""The job store: job records, progress, cancellation flags, chunk results and final results.

Two implementations with one interface: :class:`MemoryJobStore` (embedded mode, one process) and
:class:`RedisJobStore` (a hash per job, so an API restart or a worker crash loses nothing).

States: ``queued -> running -> succeeded | failed | cancelled``. A terminal state is final: later
progress updates or finishes are ignored, which makes every runner step idempotent.
"""

from __future__ import annotations

import json
import threading
import time
import uuid
from datetime import datetime, timezone
from typing import Any, Protocol

from . import result_pages
from .errors import JobConflict, JobNotFound, JobNotReady, TooManyJobs, redis_errors

QUEUED, RUNNING, SUCCEEDED, FAILED, CANCELLED = "queued", "running", "succeeded", "failed", "cancelled"
TERMINAL = frozenset({SUCCEEDED, FAILED, CANCELLED})
ACTIVE = frozenset({QUEUED, RUNNING})
PUBLIC_FIELDS = ("id", "kind", "status", "progress", "message", "created_at", "started_at", "finished_at")
#: Fields of a job in a listing (:meth:`MemoryJobStore.list`): no spec, no result.
SUMMARY_FIELDS = ("id", "kind", "status", "progress", "created_at", "started_at", "finished_at", "algorithm")


class JobStore(Protocol):
    """What the runner, the watchdog and the API need of a job store (:class:`MemoryJobStore`,
    :class:`RedisJobStore`). Every method raises :class:`JobNotFound` for an unknown id, the Redis store
    :class:`ServiceUnavailable` when Redis is down."""

    kind: str

    def ping(self) -> None: ...
    def create(self, kind: str, spec: dict, client: str = "", max_active: int | None = None) -> dict: ...
    def get(self, job_id: str) -> dict: ...
    def spec(self, job_id: str) -> dict: ...
    def list(self, limit: int = 50) -> list[dict]: ...
    def mark_running(self, job_id: str, message: str = "running") -> bool: ...
    def set_progress(self, job_id: str, progress: float, message: str | None = None) -> None: ...
    def set_n_chunks(self, job_id: str, n: int) -> None: ...
    def n_chunks(self, job_id: str) -> int: ...
    def finish(self, job_id: str, status: str, message: str = "", result: dict | None = None) -> bool: ...
    def request_cancel(self, job_id: str) -> dict: ...
    def cancel_requested(self, job_id: str) -> bool: ...
    def result(self, job_id: str) -> dict: ...
    def result_summary(self, job_id: str) -> dict: ...
    def result_page(self, job_id: str, index: int) -> str: ...
    def set_chunk_result(self, job_id: str, index: int, value: Any) -> int: ...
    def chunk_state(self, job_id: str, index: int) -> tuple[bool, int]: ...
    def chunk_attempt(self, job_id: str, index: int) -> int: ...
    def chunk_results(self, job_id: str) -> dict[int, Any]: ...
    def active_ids(self) -> list[str]: ...
    def forget_active(self, job_id: str) -> None: ...
    def watch_view(self, job_id: str) -> dict: ...
    def note_resend(self, job_id: str) -> None: ...
    def try_lock(self, name: str, ttl_s: float) -> bool: ...
    def set_flag(self, name: str, ttl_s: float) -> None: ...
    def flag(self, name: str) -> bool: ...
    def acquire_lease(self, job_id: str, owner: str, ttl_s: float) -> bool: ...
    def release_lease(self, job_id: str, owner: str) -> None: ...


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds")


def _public(rec: dict) -> dict:
    out = {k: rec.get(k) for k in PUBLIC_FIELDS}
    out["progress"] = float(out["progress"] or 0.0)
    out["message"] = out["message"] or ""
    for k in ("started_at", "finished_at"):
        out[k] = out[k] or None
    out["cancel_requested"] = bool(int(rec.get("cancel") or 0))
    return out


def _summary(rec: dict) -> dict:
    out = {k: rec.get(k) for k in SUMMARY_FIELDS}
    out["progress"] = float(out["progress"] or 0.0)
    for k in ("started_at", "finished_at", "algorithm"):
        out[k] = out[k] or None
    return out


def _new_record(kind: str, spec: dict, client: str) -> dict:
    return {"id": uuid.uuid4().hex, "kind": kind, "status": QUEUED, "progress": 0.0, "message": "queued",
            "created_at": _now(), "started_at": "", "finished_at": "", "client": client, "cancel": 0,
            "spec": json.dumps(spec, allow_nan=False), "n_chunks": 0, "updated_at": time.time(), "resends": 0,
            "algorithm": str(spec.get("algorithm") or "") if kind == "optimize" else ""}


def _watch_view(rec: dict, done: set[int], lease: bool) -> dict:
    """What the watchdog needs of a job: status, kind, seconds-since-epoch of its last write, chunk count,
    the chunk indices stored, whether an optimiser owns it (a live lease) and how often it was re-sent."""
    return {"id": rec["id"], "kind": rec["kind"], "status": rec["status"],
            "updated_at": float(rec.get("updated_at") or 0.0), "n_chunks": int(rec.get("n_chunks") or 0),
            "done": done, "lease": lease, "resends": int(rec.get("resends") or 0)}


class MemoryJobStore:
    kind = "memory"

    def __init__(self) -> None:
        self._jobs: dict[str, dict] = {}
        self._results: dict[str, str] = {}  # the summary (result_pages.split)
        self._pages: dict[str, list[str]] = {}
        self._chunks: dict[str, dict[int, str]] = {}
        self._leases: dict[str, tuple[str, float]] = {}
        self._flags: dict[str, float] = {}
        self._lock = threading.RLock()

    def ping(self) -> None:
        return None

    def _rec(self, job_id: str) -> dict:
        rec = self._jobs.get(job_id)
        if rec is None:
            raise JobNotFound(job_id)
        return rec

    def create(self, kind: str, spec: dict, client: str = "", max_active: int | None = None) -> dict:
        with self._lock:
            if max_active is not None:
                n = sum(1 for r in self._jobs.values() if r["client"] == client and r["status"] in ACTIVE)
                if n >= max_active:
                    raise TooManyJobs(f"client {client!r} already has {n} queued or running jobs "
                                      f"(max_jobs_per_client = {max_active})")
            rec = _new_record(kind, spec, client)
            self._jobs[rec["id"]] = rec
            return _public(rec)

    def _touch(self, rec: dict) -> None:
        rec["updated_at"] = time.time()

    def get(self, job_id: str) -> dict:
        with self._lock:
            return _public(self._rec(job_id))

    def spec(self, job_id: str) -> dict:
        with self._lock:
            return json.loads(self._rec(job_id)["spec"])

    def list(self, limit: int = 50) -> list[dict]:
        """Summaries (``SUMMARY_FIELDS``) of the ``limit`` most recently created jobs, newest first."""
        with self._lock:
            recs = list(self._jobs.values())[::-1][:max(0, int(limit))]
            return [_summary(r) for r in recs]

    def mark_running(self, job_id: str, message: str = "running") -> bool:
        with self._lock:
            rec = self._rec(job_id)
            if rec["status"] in TERMINAL:
                return False
            if rec["status"] == QUEUED:
                rec.update(status=RUNNING, started_at=_now(), message=message)
            self._touch(rec)
            return True

    def set_progress(self, job_id: str, progress: float, message: str | None = None) -> None:
        with self._lock:
            rec = self._rec(job_id)
            if rec["status"] in TERMINAL:
                return
            rec["progress"] = max(float(rec["progress"]), min(1.0, max(0.0, float(progress))))
            if message is not None:
                rec["message"] = message
            self._touch(rec)

    def set_n_chunks(self, job_id: str, n: int) -> None:
        with self._lock:
            self._rec(job_id)["n_chunks"] = int(n)

    def n_chunks(self, job_id: str) -> int:
        with self._lock:
            return int(self._rec(job_id)["n_chunks"])

    def finish(self, job_id: str, status: str, message: str = "", result: dict | None = None) -> bool:
        assert status in TERMINAL
        with self._lock:
            rec = self._rec(job_id)
            if rec["status"] in TERMINAL:
                return False
            if result is not None:
                summary, pages = result_pages.split(result)
                self._results[job_id] = json.dumps(summary, allow_nan=False)
                self._pages[job_id] = pages
            rec.update(status=status, message=message or status, finished_at=_now())
            if status == SUCCEEDED:
                rec["progress"] = 1.0
            self._touch(rec)
            self._chunks.pop(job_id, None)
            return True

    def request_cancel(self, job_id: str) -> dict:
        with self._lock:
            rec = self._rec(job_id)
            if rec["status"] in TERMINAL:
                raise JobConflict(f"job {job_id} is already {rec['status']}")
            rec["cancel"] = 1
            if rec["status"] == QUEUED:
                rec.update(status=CANCELLED, message="cancelled before it started", finished_at=_now())
            else:
                rec["message"] = "cancellation requested"
            return _public(rec)

    def cancel_requested(self, job_id: str) -> bool:
        with self._lock:
            return bool(self._rec(job_id)["cancel"])

    def result(self, job_id: str) -> dict:
        with self._lock:
            rec = self._rec(job_id)
            if rec["status"] != SUCCEEDED:
                raise JobNotReady(rec["status"], rec["message"])
            return result_pages.join(json.loads(self._results[job_id]), self._pages.get(job_id, []))

    def result_summary(self, job_id: str) -> dict:
        """The result without its rows (``rows`` says how many, in pages of how many)."""
        with self._lock:
            rec = self._rec(job_id)
            if rec["status"] != SUCCEEDED:
                raise JobNotReady(rec["status"], rec["message"])
            return json.loads(self._results[job_id])

    def result_page(self, job_id: str, index: int) -> str:
        """Page ``index`` of the result's rows, as the JSON text of a list."""
        with self._lock:
            pages = self._pages.get(job_id, [])
            return pages[index] if 0 <= index < len(pages) else "[]"

    def set_chunk_result(self, job_id: str, index: int, value: Any) -> int:
        with self._lock:
            self._touch(self._rec(job_id))
            d = self._chunks.setdefault(job_id, {})
            d[int(index)] = json.dumps(value, allow_nan=False)
            return len(d)

    def chunk_state(self, job_id: str, index: int) -> tuple[bool, int]:
        """(is chunk ``index`` stored, how many chunks are stored)."""
        with self._lock:
            d = self._chunks.get(job_id, {})
            return int(index) in d, len(d)

    def chunk_attempt(self, job_id: str, index: int) -> int:
        """Count one more start of chunk ``index``; returns the count (1 on the first delivery)."""
        with self._lock:
            a = self._rec(job_id).setdefault("attempts", {})
            a[int(index)] = a.get(int(index), 0) + 1
            return a[int(index)]

    def active_ids(self) -> list[str]:
        with self._lock:
            return [i for i, r in self._jobs.items() if r["status"] in ACTIVE]

    def forget_active(self, job_id: str) -> None:
        return None

    def watch_view(self, job_id: str) -> dict:
        with self._lock:
            rec = self._rec(job_id)
            lease = self._leases.get(job_id)
            return _watch_view(rec, set(self._chunks.get(job_id, {})), bool(lease and lease[1] > time.monotonic()))

    def note_resend(self, job_id: str) -> None:
        with self._lock:
            rec = self._rec(job_id)
            rec["resends"] = int(rec.get("resends") or 0) + 1
            self._touch(rec)

    def try_lock(self, name: str, ttl_s: float) -> bool:
        return True

    def set_flag(self, name: str, ttl_s: float) -> None:
        """A named flag that lapses after ``ttl_s`` (e.g. "this worker is shutting down")."""
        with self._lock:
            self._flags[name] = time.monotonic() + ttl_s

    def flag(self, name: str) -> bool:
        with self._lock:
            return self._flags.get(name, 0.0) > time.monotonic()

    def chunk_results(self, job_id: str) -> dict[int, Any]:
        with self._lock:
            return {i: json.loads(v) for i, v in self._chunks.get(job_id, {}).items()}

    def acquire_lease(self, job_id: str, owner: str, ttl_s: float) -> bool:
        with self._lock:
            cur = self._leases.get(job_id)
            if cur and cur[0] != owner and cur[1] > time.monotonic():
                return False
            self._leases[job_id] = (owner, time.monotonic() + ttl_s)
            return True

    def release_lease(self, job_id: str, owner: str) -> None:
        with self._lock:
            if self._leases.get(job_id, ("",))[0] == owner:
                self._leases.pop(job_id, None)


class RedisJobStore:
    """Keys: ``<p>:job:<id>`` (hash), ``<p>:job:<id>:result`` (JSON: the result without its rows), ``<p>:job:<id>:rows`` (list: the rows in pages of
    JSON text, :mod:`.result_pages`), ``<p>:job:<id>:chunks`` (hash
    index -> JSON), ``<p>:job:<id>:lease`` (owner, with a TTL), ``<p>:client:<c>:active`` (set of ids),
    ``<p>:jobs`` (sorted set of ids by creation time, for :meth:`list`; an id whose hash has expired is
    dropped from it when a listing meets it, and ids older than twice the job TTL on every create)."""

    kind = "redis"

    def __init__(self, client, prefix: str = "rpsp", job_ttl_s: int = 7 * 24 * 3600) -> None:
        self.r = client
        self.p = prefix
        self.job_ttl_s = job_ttl_s

    def _k(self, job_id: str, suffix: str = "") -> str:
        return f"{self.p}:job:{job_id}" + (f":{suffix}" if suffix else "")

    def ping(self) -> None:
        with redis_errors("job store"):
            self.r.ping()

    def _load(self, job_id: str) -> dict:
        with redis_errors("job store"):
            rec = self.r.hgetall(self._k(job_id))
        if not rec:
            raise JobNotFound(job_id)
        return {k.decode() if isinstance(k, bytes) else k: v.decode() if isinstance(v, bytes) else v
                for k, v in rec.items()}

    def _cas(self, job_id: str, fn) -> Any:
        """Optimistic transaction: ``fn(record) -> (mapping to HSET or None, return value)``."""
        key = self._k(job_id)
        import redis

        with redis_errors("job store"):
            with self.r.pipeline() as pipe:
                for _ in range(50):
                    try:
                        pipe.watch(key)
                        raw = pipe.hgetall(key)
                        if not raw:
                            raise JobNotFound(job_id)
                        rec = {k.decode(): v.decode() for k, v in raw.items()}
                        update, ret, extra = (fn(rec) + (None,))[:3]
                        pipe.multi()
                        if update:
                            pipe.hset(key, mapping=update)
                        if extra:
                            extra(pipe)
                        pipe.execute()
                        return ret
                    except redis.WatchError:
                        continue
        raise RuntimeError("job store: too much contention")

    def create(self, kind: str, spec: dict, client: str = "", max_active: int | None = None) -> dict:
        rec = _new_record(kind, spec, client)
        active_key = f"{self.p}:client:{client}:active"
        with redis_errors("job store"):
            if max_active is not None:
                ids = [i.decode() for i in self.r.smembers(active_key)]
                if ids:
                    pipe = self.r.pipeline(transaction=False)
                    for i in ids:
                        pipe.hget(self._k(i), "status")
                    statuses = pipe.execute()
                    stale = [i for i, s in zip(ids, statuses) if s is None or s.decode() in TERMINAL]
                    if stale:
                        self.r.srem(active_key, *stale)
                    n = len(ids) - len(stale)
                    if n >= max_active:
                        raise TooManyJobs(f"client {client!r} already has {n} queued or running jobs "
                                          f"(max_jobs_per_client = {max_active})")
            now = time.time()
            pipe = self.r.pipeline(transaction=True)
            pipe.hset(self._k(rec["id"]), mapping={k: repr(v) if isinstance(v, float) else str(v)
                                                   for k, v in rec.items()})
            pipe.sadd(active_key, rec["id"])
            pipe.sadd(self._active, rec["id"])
            pipe.expire(active_key, self.job_ttl_s)
            pipe.zadd(self._index, {rec["id"]: now})
            pipe.zremrangebyscore(self._index, "-inf", now - 2 * self.job_ttl_s)
            pipe.execute()
        return _public(rec)

    @property
    def _index(self) -> str:
        return f"{self.p}:jobs"

    @property
    def _active(self) -> str:
        """Set of the ids of every queued or running job (the watchdog's worklist)."""
        return f"{self.p}:active"

    def list(self, limit: int = 50) -> list[dict]:
        """Summaries (``SUMMARY_FIELDS``) of the ``limit`` most recently created jobs, newest first."""
        limit = max(0, int(limit))
        if limit == 0:
            return []
        out: list[dict] = []
        seen: set[str] = set()  # a job created meanwhile shifts the ranks: never list one twice
        start = 0
        with redis_errors("job store"):
            while len(out) < limit:
                ids = [i.decode() for i in self.r.zrevrange(self._index, start, start + limit - len(out) - 1)]
                if not ids:
                    break
                start += len(ids)
                pipe = self.r.pipeline(transaction=False)
                for i in ids:
                    pipe.hmget(self._k(i), list(SUMMARY_FIELDS))
                gone = []
                for i, vals in zip(ids, pipe.execute()):
                    if vals[0] is None:  # the job's hash has expired
                        gone.append(i)
                        continue
                    if i in seen:
                        continue
                    seen.add(i)
                    out.append(_summary({k: v.decode() if isinstance(v, bytes) else v
                                         for k, v in zip(SUMMARY_FIELDS, vals)}))
                if gone:
                    self.r.zrem(self._index, *gone)
                    start -= len(gone)
        return out

    def get(self, job_id: str) -> dict:
        return _public(self._load(job_id))

    def spec(self, job_id: str) -> dict:
        return json.loads(self._load(job_id)["spec"])

    def mark_running(self, job_id: str, message: str = "running") -> bool:
        def fn(rec):
            if rec["status"] in TERMINAL:
                return None, False
            if rec["status"] == QUEUED:
                return {"status": RUNNING, "started_at": _now(), "message": message,
                        "updated_at": repr(time.time())}, True
            return {"updated_at": repr(time.time())}, True
        return self._cas(job_id, fn)

    def set_progress(self, job_id: str, progress: float, message: str | None = None) -> None:
        def fn(rec):
            if rec["status"] in TERMINAL:
                return None, None
            p = max(float(rec.get("progress") or 0), min(1.0, max(0.0, float(progress))))
            upd = {"progress": repr(p), "updated_at": repr(time.time())}
            if message is not None:
                upd["message"] = message
            return upd, None
        self._cas(job_id, fn)

    def set_n_chunks(self, job_id: str, n: int) -> None:
        with redis_errors("job store"):
            self.r.hset(self._k(job_id), "n_chunks", int(n))

    def n_chunks(self, job_id: str) -> int:
        return int(self._load(job_id).get("n_chunks") or 0)

    def finish(self, job_id: str, status: str, message: str = "", result: dict | None = None) -> bool:
        assert status in TERMINAL
        payload, pages = None, []
        if result is not None:
            summary, pages = result_pages.split(result)
            payload = json.dumps(summary, allow_nan=False)

        def fn(rec):
            if rec["status"] in TERMINAL:
                return None, False
            upd = {"status": status, "message": message or status, "finished_at": _now(),
                   "updated_at": repr(time.time())}
            if status == SUCCEEDED:
                upd["progress"] = "1.0"
            client = rec.get("client", "")

            def extra(pipe):
                if payload is not None:
                    pipe.set(self._k(job_id, "result"), payload, ex=self.job_ttl_s)
                    pipe.delete(self._k(job_id, "rows"))
                    if pages:
                        pipe.rpush(self._k(job_id, "rows"), *pages)
                        pipe.expire(self._k(job_id, "rows"), self.job_ttl_s)
                pipe.expire(self._k(job_id), self.job_ttl_s)
                pipe.delete(self._k(job_id, "chunks"), self._k(job_id, "attempts"))
                pipe.srem(f"{self.p}:client:{client}:active", job_id)
                pipe.srem(self._active, job_id)
            return upd, True, extra
        return self._cas(job_id, fn)

    def request_cancel(self, job_id: str) -> dict:
        def fn(rec):
            if rec["status"] in TERMINAL:
                raise JobConflict(f"job {job_id} is already {rec['status']}")
            if rec["status"] == QUEUED:
                upd = {"cancel": "1", "status": CANCELLED, "message": "cancelled before it started",
                       "finished_at": _now()}

                def extra(pipe):
                    pipe.expire(self._k(job_id), self.job_ttl_s)
                    pipe.srem(f"{self.p}:client:{rec.get('client', '')}:active", job_id)
                    pipe.srem(self._active, job_id)
            else:
                upd = {"cancel": "1", "message": "cancellation requested"}
                extra = None
            rec.update(upd)
            return upd, _public(rec), extra
        return self._cas(job_id, fn)

    def cancel_requested(self, job_id: str) -> bool:
        with redis_errors("job store"):
            v = self.r.hget(self._k(job_id), "cancel")
        return bool(v and int(v))

    def result(self, job_id: str) -> dict:
        summary = self.result_summary(job_id)
        if result_pages.meta(summary) is None:
            return summary  # no rows, or a result stored whole before results were paged
        with redis_errors("job store"):
            pages = self.r.lrange(self._k(job_id, "rows"), 0, -1)
        return result_pages.join(summary, pages)

    def result_summary(self, job_id: str) -> dict:
        """The result without its rows (``rows`` says how many, in pages of how many)."""
        rec = self._load(job_id)
        if rec["status"] != SUCCEEDED:
            raise JobNotReady(rec["status"], rec.get("message", ""))
        with redis_errors("job store"):
            raw = self.r.get(self._k(job_id, "result"))
        if raw is None:
            raise JobNotReady("expired", "the result has expired")
        return json.loads(raw)

    def result_page(self, job_id: str, index: int) -> str:
        """Page ``index`` of the result's rows, as the JSON text of a list."""
        with redis_errors("job store"):
            raw = self.r.lindex(self._k(job_id, "rows"), int(index))
        return "[]" if raw is None else raw.decode() if isinstance(raw, bytes) else raw

    def set_chunk_result(self, job_id: str, index: int, value: Any) -> int:
        key = self._k(job_id, "chunks")
        with redis_errors("job store"):
            pipe = self.r.pipeline(transaction=True)
            pipe.hset(key, str(int(index)), json.dumps(value, allow_nan=False))
            pipe.expire(key, self.job_ttl_s)
            pipe.hset(self._k(job_id), "updated_at", repr(time.time()))
            pipe.hlen(key)
            return int(pipe.execute()[-1])

    def chunk_state(self, job_id: str, index: int) -> tuple[bool, int]:
        """(is chunk ``index`` stored, how many chunks are stored): O(1), for every chunk delivery."""
        key = self._k(job_id, "chunks")
        with redis_errors("job store"):
            pipe = self.r.pipeline(transaction=False)
            pipe.hexists(key, str(int(index)))
            pipe.hlen(key)
            exists, n = pipe.execute()
        return bool(exists), int(n)

    def chunk_attempt(self, job_id: str, index: int) -> int:
        """Count one more start of chunk ``index``; returns the count (1 on the first delivery)."""
        key = self._k(job_id, "attempts")
        with redis_errors("job store"):
            pipe = self.r.pipeline(transaction=True)
            pipe.hincrby(key, str(int(index)), 1)
            pipe.expire(key, self.job_ttl_s)
            return int(pipe.execute()[0])

    def active_ids(self) -> list[str]:
        with redis_errors("job store"):
            return sorted(i.decode() for i in self.r.smembers(self._active))

    def forget_active(self, job_id: str) -> None:
        """Drop an id from the worklist (its record expired or it is terminal)."""
        with redis_errors("job store"):
            self.r.srem(self._active, job_id)

    def watch_view(self, job_id: str) -> dict:
        rec = self._load(job_id)
        with redis_errors("job store"):
            pipe = self.r.pipeline(transaction=False)
            pipe.hkeys(self._k(job_id, "chunks"))
            pipe.exists(self._k(job_id, "lease"))
            keys, lease = pipe.execute()
        rec["id"] = job_id
        return _watch_view(rec, {int(k) for k in keys}, bool(lease))

    def note_resend(self, job_id: str) -> None:
        with redis_errors("job store"):
            pipe = self.r.pipeline(transaction=True)
            pipe.hincrby(self._k(job_id), "resends", 1)
            pipe.hset(self._k(job_id), "updated_at", repr(time.time()))
            pipe.execute()

    def try_lock(self, name: str, ttl_s: float) -> bool:
        """A fleet-wide mutex that lapses by itself after ``ttl_s`` (one watchdog scan at a time)."""
        with redis_errors("job store"):
            return bool(self.r.set(f"{self.p}:lock:{name}", "1", nx=True, px=max(1, int(ttl_s * 1000))))

    def set_flag(self, name: str, ttl_s: float) -> None:
        """A fleet-visible flag ``<p>:flag:<name>`` that lapses after ``ttl_s`` (e.g. a worker shutting down)."""
        with redis_errors("job store"):
            self.r.set(f"{self.p}:flag:{name}", "1", px=max(1, int(ttl_s * 1000)))

    def flag(self, name: str) -> bool:
        with redis_errors("job store"):
            return bool(self.r.exists(f"{self.p}:flag:{name}"))

    def chunk_results(self, job_id: str) -> dict[int, Any]:
        with redis_errors("job store"):
            raw = self.r.hgetall(self._k(job_id, "chunks"))
        return {int(k): json.loads(v) for k, v in raw.items()}

    def acquire_lease(self, job_id: str, owner: str, ttl_s: float) -> bool:
        key = self._k(job_id, "lease")
        ms = max(1, int(ttl_s * 1000))
        with redis_errors("job store"):
            if self.r.set(key, owner, nx=True, px=ms):
                return True
            cur = self.r.get(key)
            if cur is not None and cur.decode() == owner:
                self.r.pexpire(key, ms)
                return True
            return False

    def release_lease(self, job_id: str, owner: str) -> None:
        key = self._k(job_id, "lease")
        with redis_errors("job store"):
            cur = self.r.get(key)
            if cur is not None and cur.decode() == owner:
                self.r.delete(key)
