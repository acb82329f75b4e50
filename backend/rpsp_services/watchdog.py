"""The job watchdog: the safety net that re-sends the missing tasks of a job that stopped moving.

Every step of a job is idempotent (:mod:`rpsp_services.runner`), so sending a task twice costs at most a
repeated evaluation (a chunk that is already stored returns at once). The watchdog uses that: a queued or
running job with no write to its record (progress, a chunk, a status change) for ``timeout_s`` seconds gets
its missing tasks sent again:

* a sweep or evaluate_batch job that has split into chunks: one ``run_chunk`` per chunk not stored (when
  every chunk is stored but the result was never assembled, a ``run_job``, which assembles it);
* a job not split yet (still ``queued``, or its ``run_job`` died before publishing chunks): ``run_job``;
* an optimize job: ``run_job`` only when no worker holds its lease (the lease is renewed every
  ``lease_ttl_s / 3`` by the owner; a live owner is left alone, however long its iterations take).

After each re-send the job's clock restarts, and the next re-send waits twice as long (``timeout_s · 2^k``,
capped at 64×), so a job that is only waiting behind a long queue gets a handful of cheap duplicates, never
a storm. The watchdog never fails a job: a job that cannot run fails through its own chunks
(:data:`rpsp_services.runner.MAX_CHUNK_ATTEMPTS`).

It runs as a daemon thread in every Celery worker and in the API (Redis mode); a fleet-wide lock in Redis
lets one scan run per interval, whoever holds it.
"""

from __future__ import annotations

import logging
import threading
import time

from .errors import JobNotFound, ServiceUnavailable
from .jobs import QUEUED, RUNNING

log = logging.getLogger("rpsp_services.watchdog")

#: the back-off's largest multiple of ``timeout_s``
MAX_BACKOFF = 64


class Watchdog:
    def __init__(self, store, executor, runner, timeout_s: float, interval_s: float | None = None) -> None:
        self.store = store
        self.executor = executor
        self.runner = runner
        self.timeout_s = float(timeout_s)
        self.interval_s = float(interval_s if interval_s is not None else max(1.0, min(30.0, timeout_s / 4)))
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # ---- one scan ------------------------------------------------------------------------------------
    def due(self, view: dict, now: float) -> bool:
        """Has the job been silent for longer than its (backed-off) timeout?"""
        wait = self.timeout_s * min(MAX_BACKOFF, 2 ** view["resends"])
        return now - view["updated_at"] > wait

    def scan_once(self, now: float | None = None) -> list[dict]:
        """Look at every queued or running job once; returns what was re-sent
        (``[{"id", "kind", "sent": "run_job" | "run_chunk", "chunks": [...]}]``)."""
        now = time.time() if now is None else now
        actions: list[dict] = []
        for job_id in self.store.active_ids():
            try:
                view = self.store.watch_view(job_id)
            except JobNotFound:  # the record expired: drop it from the worklist
                self.store.forget_active(job_id)
                continue
            if view["status"] not in (QUEUED, RUNNING):
                self.store.forget_active(job_id)
                continue
            if not self.due(view, now):
                continue
            action = self._resend(view)
            if action is not None:
                self.store.note_resend(job_id)
                actions.append(action)
                log.warning("watchdog: job %s (%s) silent for %.0f s: re-sent %s %s", job_id, view["kind"],
                            now - view["updated_at"], action["sent"], action.get("chunks") or "")
        return actions

    def _resend(self, view: dict) -> dict | None:
        job_id, kind = view["id"], view["kind"]
        if kind == "optimize":
            if view["lease"]:  # a live worker runs it
                return None
            self.executor.submit_job(self.runner, job_id)
            return {"id": job_id, "kind": kind, "sent": "run_job"}
        n = view["n_chunks"]
        if view["status"] == QUEUED or n <= 0:
            self.executor.submit_job(self.runner, job_id)
            return {"id": job_id, "kind": kind, "sent": "run_job"}
        missing = [i for i in range(n) if i not in view["done"]]
        if not missing:  # every chunk stored, result never assembled
            self.executor.submit_job(self.runner, job_id)
            return {"id": job_id, "kind": kind, "sent": "run_job"}
        self.executor.submit_chunks(self.runner, job_id, missing)
        return {"id": job_id, "kind": kind, "sent": "run_chunk", "chunks": missing}

    # ---- the thread ----------------------------------------------------------------------------------
    def tick(self) -> list[dict]:
        """One scan if this process wins the fleet-wide lock for this interval; outages are logged."""
        try:
            if not self.store.try_lock("watchdog", self.interval_s * 0.9):
                return []
            return self.scan_once()
        except ServiceUnavailable as exc:
            log.info("watchdog: %s (next scan in %.0f s)", exc, self.interval_s)
        except Exception:  # never let the thread die
            log.exception("watchdog scan failed")
        return []

    def start(self) -> "Watchdog":
        if self._thread is None or not self._thread.is_alive():
            self._stop.clear()
            self._thread = threading.Thread(target=self._loop, name="rpsp-watchdog", daemon=True)
            self._thread.start()
        return self

    def _loop(self) -> None:
        while not self._stop.wait(self.interval_s):
            self.tick()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
