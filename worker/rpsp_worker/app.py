"""The Celery worker: ``celery -A rpsp_worker.app worker`` (or ``rpsp worker``).

Tasks are thin: ids in, a :class:`rpsp_services.runner.JobRunner` call, nothing out (results live in the
Redis job store). Both are idempotent, so late acks plus redelivery make a killed worker harmless:

* ``rpsp.run_job(job_id)``: a sweep/evaluate_batch job publishes one ``rpsp.run_chunk`` per chunk not yet
  done; an optimize job runs the optimiser loop here, under a lease renewed every few seconds (a duplicate
  delivery of a job whose owner is alive retries later; after a crash the lease lapses and the redelivered
  task replays the loop, its earlier evaluations served from the cache).
* ``rpsp.run_chunk(job_id, index)``: evaluates a few designs through the cache (well under the visibility
  timeout), stores them, and the task that completes the last chunk assembles the result.

Faults:

* A Redis outage met inside a task (the job store or cache raise :class:`ServiceUnavailable`) is waited out
  in the task, up to ``outage_wait_s``, and the step re-run: publishing a Celery retry needs the broker, the
  same Redis, and a retry that cannot be published *rejects its message without requeue* (Celery's
  ``Task.retry``), which lost the chunk. After that wait the message is rejected *with* requeue (or, if
  even that cannot reach Redis, redelivered by the visibility timeout).
* Running tasks are not cancelled when the broker connection drops (see :mod:`rpsp_services.celery_conf`).
* Every worker runs the :class:`rpsp_services.watchdog.Watchdog` thread, which re-sends the missing tasks
  of a job that has stopped moving.
* Before the worker consumes its first task, the main process compiles (or loads from numba's cache) every
  kernel, so the forked pool processes start warm and no chunk spends its time limit compiling.
"""

from __future__ import annotations

import logging
import os
import socket
import time
import uuid
import warnings

from celery import signals
from celery.exceptions import CPendingDeprecationWarning, Reject

from rpsp_services.celery_conf import TASK_RUN_CHUNK, TASK_RUN_JOB, make_celery
from rpsp_services.config import Settings
from rpsp_services.errors import ServiceUnavailable

log = logging.getLogger("rpsp_worker")

# Celery warns at every connection loss that cancelling running tasks will become its default in 6.0; this
# worker turns that off on purpose (rpsp_services.celery_conf says why), so the warning is noise
warnings.filterwarnings("ignore", message=r"\s*In Celery 5.1 we introduced", category=CPendingDeprecationWarning)


def through_outages(step, wait_s: float, pause_s: float = 1.0):
    """Run ``step()``; while it raises :class:`ServiceUnavailable`, pause and run it again, for at most
    ``wait_s`` seconds in all; then re-raise the last error."""
    deadline = time.monotonic() + wait_s
    while True:
        try:
            return step()
        except ServiceUnavailable as exc:
            if time.monotonic() + pause_s > deadline:
                raise
            log.warning("%s; retrying in %.0f s", exc, pause_s)
            time.sleep(pause_s)


def stopping_flag(node: str, main_pid: int) -> str:
    """The job store flag a worker sets when it starts its warm shutdown (its running optimize loops read it).
    The main process's pid is part of it, so a worker restarted under the same name never reads its
    predecessor's flag; pool processes know it because they fork from the main process."""
    return f"stopping:{node}:{main_pid}"


def create_app(settings: Settings | None = None):
    settings = settings or Settings()
    app = make_celery(settings, main="rpsp_worker")
    state: dict = {}

    def services():
        if "s" not in state:
            from rpsp_services.context import build_services

            state["s"] = build_services(settings, celery_app=app)
        return state["s"]

    @app.task(name=TASK_RUN_JOB, bind=True, max_retries=None, acks_late=True)
    def run_job(self, job_id: str) -> None:
        from rpsp_services.runner import JobHandedBack, LeaseHeld

        owner = f"{socket.gethostname()}:{os.getpid()}:{uuid.uuid4().hex[:8]}"
        node = self.request.hostname or socket.gethostname()

        def hand_back() -> bool:  # asked between optimiser iterations: is this worker shutting down?
            try:
                return services().store.flag(stopping_flag(node, getattr(app, "rpsp_main_pid", os.getpid())))
            except ServiceUnavailable:
                return False

        try:
            through_outages(lambda: services().runner.run_job(job_id, owner=owner, hand_back=hand_back),
                            settings.outage_wait_s)
        except JobHandedBack as exc:
            log.info("optimize job %s handed back (worker %s shutting down): requeued", job_id, node)
            raise Reject(exc, requeue=True)
        except LeaseHeld:
            # another live worker runs this job (a duplicate delivery): look again after the lease could lapse
            raise self.retry(countdown=settings.lease_ttl_s, max_retries=None)
        except ServiceUnavailable as exc:
            raise Reject(exc, requeue=True)

    @app.task(name=TASK_RUN_CHUNK, bind=True, acks_late=True,
              soft_time_limit=settings.chunk_soft_time_limit_s, time_limit=settings.chunk_soft_time_limit_s + 10)
    def run_chunk(self, job_id: str, index: int) -> None:
        try:
            through_outages(lambda: services().runner.run_chunk(job_id, int(index)), settings.outage_wait_s)
        except ServiceUnavailable as exc:
            raise Reject(exc, requeue=True)

    app.rpsp_settings = settings
    app.rpsp_services = services
    return app


app = create_app()


@signals.worker_init.connect
def _warm_up(**_) -> None:
    """Compile or load every numba kernel in the main process, before the pool forks and consumes."""
    app.rpsp_main_pid = os.getpid()  # inherited by the pool processes (see stopping_flag)
    from rpsp_services.evaluation import warm_process  # the API's warm-up too

    print(f"rpsp worker: numerical kernels ready in {warm_process():.1f} s", flush=True)


@signals.worker_ready.connect
def _start_watchdog(sender=None, **_) -> None:
    settings = app.rpsp_settings
    if not settings.redis_url:
        return
    from rpsp_services.context import build_services
    from rpsp_services.watchdog import Watchdog

    # its own services (Redis client, Celery producer): the main process's state stays empty, so a pool
    # process forked later (a replaced child) builds its own, as the first ones did
    s = build_services(settings, celery_app=app)
    app.rpsp_main_services = s
    app.rpsp_watchdog = Watchdog(s.store, s.executor, s.runner, settings.watchdog_timeout_s).start()
    log.info("watchdog started: jobs silent for %.0f s get their missing tasks re-sent", settings.watchdog_timeout_s)


@signals.worker_shutting_down.connect
def _hand_back_long_jobs(sender=None, sig=None, how=None, **_) -> None:
    """Warm shutdown (SIGTERM, ``docker stop``, ``docker-compose restart``): chunks in flight finish (each is
    well under a minute), and every optimize loop of this worker is told to stop after its current iteration
    and hand its job back to the queue, instead of holding the shutdown for hours or being SIGKILLed at the
    end of the stop grace period (which would leave its message to the visibility timeout)."""
    s = getattr(app, "rpsp_main_services", None)
    if s is None or how == "Cold":
        return
    node = str(sender or socket.gethostname())
    try:
        s.store.set_flag(stopping_flag(node, os.getpid()), ttl_s=3600)
        log.info("warm shutdown of %s (%s): optimize jobs will be handed back", node, sig)
    except ServiceUnavailable as exc:
        log.warning("warm shutdown: could not tell running optimize jobs (%s); they finish here or are "
                    "redelivered after the visibility timeout", exc)
