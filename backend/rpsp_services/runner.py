"""The job runner: one code path for every job kind, whatever executes it.

:class:`JobRunner` owns the logic; an executor (:mod:`rpsp_services.executor`) decides *where* its steps
run: in this process (a thread per job, design evaluations in a process pool) or on Celery workers (one
task per job start and one per chunk). Every step is idempotent and re-entrant:

* ``run_job(id)``: marks the job running; an optimize job runs the optimiser loop right here, with every
  population evaluated through the cache (a redelivered task replays from the cache up to where the lost
  one stopped); a sweep or evaluate_batch job splits its designs into chunks and hands them to the
  executor.
* ``run_chunk(id, i)``: evaluates chunk ``i`` through the cache, stores its results in the job store, sets
  the progress; whoever completes the last chunk assembles the result (``finalize``).

Cancellation is a flag in the job store, read by the optimiser's ``should_stop`` and by every chunk.
"""

from __future__ import annotations

import logging
import math
import os
import socket
import threading
import uuid
from collections.abc import Callable
from datetime import datetime, timezone

from rpsp.optimize import run_optimizer

from .cache import Cache
from .config import Settings
from .errors import InvalidInput, ServiceError, ServiceUnavailable
from .evaluation import evaluate_cached
from .executor import Executor
from .job_specs import (DEFAULT_FINAL_RESOLUTION, base_design, hv_reference, is_spec_job, job_designs,
                        make_problem, make_spec_problem)
from .jobs import CANCELLED, FAILED, SUCCEEDED, TERMINAL, JobStore
from .results import design_row, failed_row, optimize_result, pareto_of
from . import design_jobs

log = logging.getLogger("rpsp_services.runner")


class LeaseHeld(ServiceError):
    """Another live worker owns this optimize job (a duplicate delivery): retry later."""


class JobHandedBack(ServiceError):
    """The worker running this optimize job is shutting down: the loop stopped between two iterations and
    released its lease; the task's message goes back to the queue and the next worker replays the loop (its
    evaluations served from the cache, so it picks up where this one stopped, with the same seed)."""


#: starts of one chunk after which it is failed instead of run again (each start beyond the first means its
#: worker was killed, the chunk hit the hard time limit, or a fault lost it): a poisoned chunk cannot
#: stall the queue by being redelivered forever
MAX_CHUNK_ATTEMPTS = 5


def _is_time_limit(exc: BaseException) -> bool:
    """Celery's SoftTimeLimitExceeded (matched by name: the services layer does not import Celery)."""
    return any(c.__name__ == "SoftTimeLimitExceeded" for c in type(exc).__mro__)


class JobRunner:
    """Every step of every job kind: ``submit``/``cancel`` (API side), ``run_job``, ``run_chunk`` and
    ``finalize`` (wherever the executor runs them)."""

    def __init__(self, store: JobStore, cache: Cache, executor: Executor, settings: Settings) -> None:
        self.store = store
        self.cache = cache
        self.executor = executor
        self.settings = settings

    # ---- API side ----------------------------------------------------------------------------------
    def submit(self, spec: dict, client: str = "") -> dict:
        job = self.store.create(spec["kind"], spec, client=client, max_active=self.settings.max_jobs_per_client)
        try:
            self.executor.submit_job(self, job["id"])
        except ServiceUnavailable as exc:
            self.store.finish(job["id"], FAILED, f"could not be queued: {exc}")
            raise
        return job

    def cancel(self, job_id: str) -> dict:
        return self.store.request_cancel(job_id)

    # ---- execution side ----------------------------------------------------------------------------
    def run_job(self, job_id: str, owner: str | None = None, hand_back=None) -> None:
        """Start a sweep/batch job's chunks, or run an optimize job's loop here. ``hand_back()`` (optional)
        is asked between two optimiser iterations; when it answers True (this worker is shutting down) the
        loop stops and :class:`JobHandedBack` is raised for the task to requeue its message."""
        try:
            job = self.store.get(job_id)
            if job["status"] in TERMINAL:
                return
            spec = self.store.spec(job_id)
            if spec["kind"] == "optimize":
                self._run_optimize(job_id, spec, owner or f"{socket.gethostname()}:{os.getpid()}:{uuid.uuid4().hex}",
                                   hand_back)
            else:
                self._start_chunks(job_id, spec)
        except (LeaseHeld, JobHandedBack, ServiceUnavailable):
            raise
        except InvalidInput as exc:
            self.store.finish(job_id, FAILED, f"invalid input at {'.'.join(map(str, exc.loc))}: {exc.message}")
        except Exception as exc:  # a job must end failed, not hang in 'running'
            log.exception("job %s failed", job_id)
            self.store.finish(job_id, FAILED, f"{exc.__class__.__name__}: {exc}")

    def _start_chunks(self, job_id: str, spec: dict) -> None:
        designs = job_designs(spec)
        n = max(1, math.ceil(len(designs) / self.settings.chunk_size))
        self.store.set_n_chunks(job_id, n)
        if not self.store.mark_running(job_id, f"0/{n} chunks"):
            return
        if self.store.cancel_requested(job_id):
            self.store.finish(job_id, CANCELLED, "cancelled")
            return
        done = set(self.store.chunk_results(job_id))
        todo = [i for i in range(n) if i not in done]
        if not todo:
            self.finalize(job_id)
            return
        self.executor.submit_chunks(self, job_id, todo)

    def run_chunk(self, job_id: str, index: int) -> None:
        try:
            job = self.store.get(job_id)
            if job["status"] in TERMINAL:
                return
            if self.store.cancel_requested(job_id):
                self.store.finish(job_id, CANCELLED, "cancelled")
                return
            spec = self.store.spec(job_id)
            designs = job_designs(spec)
            size = self.settings.chunk_size
            n = self.store.n_chunks(job_id) or max(1, math.ceil(len(designs) / size))
            stored, n_done = self.store.chunk_state(job_id, index)
            if stored:  # a duplicate delivery (redelivered after a fault, or re-sent by the watchdog)
                if n_done >= n:
                    self.finalize(job_id)
                return
            part = designs[index * size:(index + 1) * size]
            attempt = self.store.chunk_attempt(job_id, index)
            if attempt > MAX_CHUNK_ATTEMPTS:  # it killed its worker (or hit the hard time limit) every time
                reason = (f"not evaluated: chunk {index} was started {attempt - 1} times and never finished "
                          "(its worker was killed or hit the hard time limit each time)")
                rows = [failed_row(d, reason) for d in part]
            elif spec["kind"] == "sample":
                rows = self._sample_rows(spec, part)
            else:
                rows = self._evaluate_rows(part, spec.get("resolution", "standard"))
            n_done = self.store.set_chunk_result(job_id, index, rows)
            self.store.set_progress(job_id, n_done / n, f"{n_done}/{n} chunks")
            if n_done >= n:
                self.finalize(job_id)
        except ServiceUnavailable:
            raise
        except Exception as exc:
            log.exception("job %s chunk %s failed", job_id, index)
            self.store.finish(job_id, FAILED, f"chunk {index}: {exc.__class__.__name__}: {exc}")

    def _evaluate_rows(self, part: list[dict], resolution) -> list[dict]:
        """One row per design, each through the cache (:meth:`_rows_each`)."""
        def rows_of(d):
            return [design_row(evaluate_cached([d], resolution, self.cache, compute=self.executor.compute)[0])]

        return self._rows_each(part, rows_of, failed_row,
                               lambda d: f"design {({k: d.get(k) for k in ('a', 'alpha')})}")

    def _sample_rows(self, spec: dict, part: list[dict]) -> list[dict]:
        """A sample job's rows of ``part``, design by design through the cache (:meth:`_rows_each`)."""
        def evaluate_fn(designs, resolution):
            return evaluate_cached(designs, resolution, self.cache, compute=self.executor.compute)

        def failed(d, reason):
            return dict(failed_row(d, reason), variables=d.get("variables"))

        return self._rows_each(part, lambda d: design_jobs.sample_rows(spec, [d], evaluate_fn), failed,
                               lambda d: f"sample design {d.get('variables')}")

    def _rows_each(self, part: list[dict], rows_of: Callable, failed: Callable, label: Callable) -> list[dict]:
        """``rows_of(d)`` for each design d of ``part``. A design whose evaluation raises gets the row
        ``failed(d, reason)`` (the job goes on); when the chunk's soft time limit fires, the design being
        evaluated and those after it get failed rows saying so. Outages (:class:`ServiceUnavailable`) and
        the worker's own shutdown propagate."""
        rows: list[dict] = []
        for j, d in enumerate(part):
            try:
                rows += rows_of(d)
            except ServiceUnavailable:
                raise
            except Exception as exc:
                if _is_time_limit(exc):
                    limit = getattr(self.settings, "chunk_soft_time_limit_s", None)
                    rows.append(failed(d, f"evaluation exceeded the chunk time limit ({limit} s)"))
                    rows += [failed(x, f"not evaluated: the chunk time limit ({limit} s) was spent on "
                                       f"the design before it") for x in part[j + 1:]]
                    break
                log.exception("%s failed", label(d))
                rows.append(failed(d, f"{exc.__class__.__name__}: {exc}"))
        return rows

    def finalize(self, job_id: str) -> None:
        if self.store.get(job_id)["status"] in TERMINAL:
            return
        if self.store.cancel_requested(job_id):
            self.store.finish(job_id, CANCELLED, "cancelled")
            return
        spec = self.store.spec(job_id)
        chunks = self.store.chunk_results(job_id)
        n = self.store.n_chunks(job_id)
        if len(chunks) < n:
            return
        rows = [r for i in range(n) for r in chunks[i]]
        failed = [r for r in rows if r.get("failed")]
        if rows and len(failed) == len(rows):
            self.store.finish(job_id, FAILED, f"every design failed; the first: {failed[0].get('error')}")
            return
        if spec["kind"] == "sample":
            result = design_jobs.sample_result(rows, spec)
            result["wall_s"] = _elapsed(self.store.get(job_id))
            msg = f"{len(rows)} designs sampled" + (f", {len(failed)} failed (see their rows)" if failed else "")
            self.store.finish(job_id, SUCCEEDED, msg, result=result)
            return
        pareto, hv, ref = pareto_of(rows, hv_reference(spec))
        hits = sum(1 for r in rows if r.get("cached"))
        job = self.store.get(job_id)
        result = {"kind": spec["kind"], "pareto": pareto, "hypervolume": hv, "hv_ref": ref,
                  "evaluations": len(rows), "cache_hits": hits, "wall_s": _elapsed(job),
                  "resolution": spec.get("resolution", "standard")}
        if spec["kind"] == "sweep":
            result["grid"] = rows
            result["n_a"], result["n_alpha"] = int(spec["n_a"]), int(spec["n_alpha"])
        else:
            result["results"] = rows
        result["failed"] = len(failed)
        msg = f"{len(rows)} designs evaluated" + (f", {len(failed)} failed (see their rows)" if failed else "")
        self.store.finish(job_id, SUCCEEDED, msg, result=result)

    # ---- optimize ----------------------------------------------------------------------------------
    def _run_optimize(self, job_id: str, spec: dict, owner: str, hand_back=None) -> None:
        ttl = self.settings.lease_ttl_s
        if not self.store.acquire_lease(job_id, owner, ttl):
            raise LeaseHeld(job_id)
        stop_beat = threading.Event()

        def beat():
            while not stop_beat.wait(ttl / 3):
                try:
                    self.store.acquire_lease(job_id, owner, ttl)
                except Exception:  # Redis hiccup: the next beat retries
                    pass

        hb = threading.Thread(target=beat, name=f"lease-{job_id[:8]}", daemon=True)
        hb.start()
        try:
            if not self.store.mark_running(job_id, "optimising"):
                return
            base = base_design(spec)
            resolution = spec.get("resolution", "standard")
            counts = {"hits": 0, "misses": 0}

            def evaluate_fn(pairs):
                designs = [dict(base, a=float(a), alpha=float(al)) for a, al in pairs]
                values = evaluate_cached(designs, resolution, self.cache, compute=self.executor.compute)
                for v in values:
                    counts["hits" if v["cached"] else "misses"] += 1
                return values  # DesignProblem reads the cached dicts (Mapping) as it reads DesignEvaluation

            def evaluate_designs(designs, res):  # an N-variable job's: design dicts at a resolution
                values = evaluate_cached(designs, res, self.cache, compute=self.executor.compute)
                for v in values:
                    counts["hits" if v["cached"] else "misses"] += 1
                return values

            spec_job = is_spec_job(spec)
            problem = make_spec_problem(spec, evaluate_designs) if spec_job else make_problem(spec, evaluate_fn)

            def callback(fraction, value, info):
                it = info.get("iteration") if isinstance(info, dict) else None
                self.store.set_progress(job_id, float(fraction),
                                        f"iteration {it}/{info.get('iterations')}" if it is not None else None)

            def should_stop():
                return self.store.cancel_requested(job_id) or (hand_back is not None and hand_back())

            res = run_optimizer(spec["algorithm"], problem, population=int(spec["population"]),
                                iterations=int(spec["iterations"]), seed=int(spec.get("seed", 0)),
                                callback=callback, should_stop=should_stop)
            if self.store.cancel_requested(job_id):
                self.store.finish(job_id, CANCELLED, "cancelled")
                return
            if getattr(res, "cancelled", False):  # stopped, not by a cancel: its worker is shutting down
                # (progress never goes down: 0.0 only sets the message)
                self.store.set_progress(job_id, 0.0, "handed back: its worker is shutting down; the next "
                                                     "worker replays it from the cache")
                raise JobHandedBack(job_id)
            if spec_job:  # the front again at the final resolution (through the cache)
                final_res = spec.get("final_resolution") or DEFAULT_FINAL_RESOLUTION
                self.store.set_progress(job_id, 1.0, f"re-evaluating the front at {final_res}")
                final_rows = problem.details(res.X, final_res) if len(res.X) else []
                result = design_jobs.spec_optimize_result(res, problem, counts, spec, final_rows)
            else:
                result = optimize_result(res, problem, counts, spec)
            result["wall_s"] = _elapsed(self.store.get(job_id))
            self.store.finish(job_id, SUCCEEDED, f"{result['evaluations']} evaluations", result=result)
        finally:
            stop_beat.set()
            try:
                self.store.release_lease(job_id, owner)
            except Exception:
                pass


def _elapsed(job: dict) -> float:
    """Seconds since the job started (or was created); 0.0 when its record has no usable time."""
    try:
        start = datetime.fromisoformat(job["started_at"] or job["created_at"])
        return (datetime.now(timezone.utc) - start).total_seconds()
    except Exception:
        return 0.0
