"""Where the runner's steps execute.

* :class:`InProcessExecutor` (embedded mode): a thread per running job and per chunk, and a
  ``ProcessPoolExecutor`` (spawned children) that evaluates designs, so a long sweep never holds the API's
  event loop or its GIL.
* :class:`CeleryExecutor` (distributed mode): ``submit_job``/``submit_chunks`` publish Celery tasks
  (``rpsp.run_job``, ``rpsp.run_chunk``: JSON arguments, ids only); inside a worker, ``compute`` evaluates
  in the worker's own process.
"""

from __future__ import annotations

import logging
import multiprocessing
import threading
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Protocol

from . import evaluation as ev
from .errors import ServiceUnavailable, StoreFull

log = logging.getLogger("rpsp_services.executor")


class JobSteps(Protocol):
    """The runner's steps an executor schedules (:class:`rpsp_services.runner.JobRunner`)."""

    def run_job(self, job_id: str, owner: str | None = None) -> None: ...
    def run_chunk(self, job_id: str, index: int) -> None: ...


class Executor(Protocol):
    """Where the runner's steps run (:class:`InProcessExecutor`, :class:`CeleryExecutor`) and where design
    evaluations are computed (``compute``: design specs -> JSON evaluations, in order)."""

    kind: str

    def submit_job(self, runner: JobSteps, job_id: str) -> None: ...
    def submit_chunks(self, runner: JobSteps, job_id: str, indices: list[int]) -> None: ...
    def compute(self, designs: list[dict], resolution: Any) -> list[dict]: ...
    def warm_up(self) -> int: ...
    def ping(self) -> None: ...
    def shutdown(self) -> None: ...


class InProcessExecutor:
    kind = "inprocess"

    def __init__(self, processes: int = 2, job_threads: int = 4) -> None:
        self.processes = max(1, int(processes))
        self.job_threads = job_threads
        self._jobs: ThreadPoolExecutor | None = None
        self._chunks: ThreadPoolExecutor | None = None
        self._pool: ProcessPoolExecutor | None = None
        self._lock = threading.Lock()

    def _threads(self, which: str) -> ThreadPoolExecutor:
        """The job or chunk thread pool, created on first use (and again after :meth:`shutdown`)."""
        with self._lock:
            if which == "jobs":
                if self._jobs is None:
                    self._jobs = ThreadPoolExecutor(self.job_threads, thread_name_prefix="rpsp-job")
                return self._jobs
            if self._chunks is None:
                self._chunks = ThreadPoolExecutor(2 * self.processes, thread_name_prefix="rpsp-chunk")
            return self._chunks

    def _get_pool(self) -> ProcessPoolExecutor:
        with self._lock:
            if self._pool is None:
                self._pool = ProcessPoolExecutor(self.processes, mp_context=multiprocessing.get_context("spawn"))
            return self._pool

    def submit_job(self, runner: JobSteps, job_id: str) -> None:
        self._threads("jobs").submit(runner.run_job, job_id)

    def submit_chunks(self, runner: JobSteps, job_id: str, indices: list[int]) -> None:
        pool = self._threads("chunks")
        for i in indices:
            pool.submit(runner.run_chunk, job_id, i)

    def compute(self, designs: list[dict], resolution: Any) -> list[dict]:
        """Evaluate designs in the process pool, split evenly over its processes."""
        if not designs:
            return []
        k = min(self.processes, len(designs))
        parts = [designs[i::k] for i in range(k)]
        pool = self._get_pool()
        try:
            futures = [pool.submit(ev.compute_evaluations, p, resolution) for p in parts]
            results = [f.result() for f in futures]
        except BrokenProcessPool:
            with self._lock:
                self._pool = None
            raise
        out: list[dict] = [None] * len(designs)  # type: ignore[list-item]
        for i, res in enumerate(results):
            out[i::k] = res
        return out

    def warm_up(self) -> int:
        """Start every pool process and warm it (:func:`rpsp_services.evaluation.warm_process`) now, not on
        the first request; returns the number of processes."""
        pool = self._get_pool()
        # one task per process, submitted together: a spawn pool starts a new process for each task that
        # finds no idle one, so every process is started and warmed
        for f in [pool.submit(ev.warm_process) for _ in range(self.processes)]:
            f.result()
        return self.processes

    def ping(self) -> None:
        return None

    def shutdown(self) -> None:
        with self._lock:
            pools, self._jobs, self._chunks, self._pool = (self._jobs, self._chunks, self._pool), None, None, None
        for p in pools:
            if p is not None:
                p.shutdown(wait=False, cancel_futures=True)


class CeleryExecutor:
    kind = "celery"

    #: publish retries: a broker that just restarted gets a second chance, a dead one fails in ~1 s.
    RETRY_POLICY = {"max_retries": 2, "interval_start": 0.1, "interval_step": 0.3, "interval_max": 0.5}

    def __init__(self, celery_app) -> None:
        self.app = celery_app

    def _send(self, name: str, args: list) -> None:
        from kombu.exceptions import OperationalError
        from redis.exceptions import OutOfMemoryError

        try:
            self.app.send_task(name, args=args, retry=True, retry_policy=self.RETRY_POLICY)
        except OutOfMemoryError as exc:
            raise StoreFull(f"Celery broker's Redis is full (maxmemory reached): {exc}") from exc
        except (OperationalError, OSError, ConnectionError) as exc:
            raise ServiceUnavailable(f"Celery broker unavailable: {exc}") from exc

    def submit_job(self, runner: JobSteps, job_id: str) -> None:
        self._send("rpsp.run_job", [job_id])

    def submit_chunks(self, runner: JobSteps, job_id: str, indices: list[int]) -> None:
        for i in indices:
            self._send("rpsp.run_chunk", [job_id, int(i)])

    def compute(self, designs: list[dict], resolution: Any) -> list[dict]:
        return ev.compute_evaluations(designs, resolution)

    def warm_up(self) -> int:
        """Nothing to start here: the workers warm themselves before they consume (rpsp_worker.app)."""
        return 0

    def ping(self) -> None:
        return None

    def shutdown(self) -> None:
        return None
