"""The Celery configuration the API (producer) and the worker (consumer) share."""

from __future__ import annotations

from .config import Settings

TASK_RUN_JOB = "rpsp.run_job"
TASK_RUN_CHUNK = "rpsp.run_chunk"
QUEUE = "rpsp"


def make_celery(settings: Settings, main: str = "rpsp"):
    """A Celery app on ``settings.redis_url`` (broker and result backend): JSON only, late acks, prefetch 1,
    tasks of a lost worker rejected and redelivered, time limits, expiring results."""
    from celery import Celery

    url = settings.redis_url
    app = Celery(main, broker=url or "memory://", backend=url or "cache+memory://")
    t = settings.redis_socket_timeout_s
    transport = {
        "visibility_timeout": settings.visibility_timeout_s,
        # sweep for abandoned (unacked) messages every few seconds, scanning Redis every time: kombu's
        # defaults (10 s x throttle 10) would add up to ~100 s to the visibility timeout
        "unacked_restore_interval": max(1, min(5, settings.visibility_timeout_s // 4)),
        "unacked_restore_throttle": 1,
        # the sweep holds a Redis lock while it scans; kombu lets a lock of a consumer killed mid-scan live
        # 300 s, blocking every other consumer's sweep (and so every redelivery) that long. A scan takes
        # milliseconds, and restore_by_tag's WATCH transaction already keeps two sweeps from restoring one
        # message twice.
        "unacked_mutex_expire": max(5, settings.visibility_timeout_s // 2),
        "socket_connect_timeout": max(t, 1.0),
        "socket_timeout": max(5.0, 4 * t),  # above the 1 s BRPOP poll of an idle worker
        "retry_on_timeout": True,
    }
    app.conf.update(
        task_serializer="json",
        result_serializer="json",
        accept_content=["json"],
        result_accept_content=["json"],
        task_acks_late=True,
        task_reject_on_worker_lost=True,
        worker_prefetch_multiplier=1,
        task_soft_time_limit=settings.job_soft_time_limit_s,
        task_time_limit=settings.job_soft_time_limit_s + 60,
        task_ignore_result=True,  # results live in the job store
        result_expires=settings.result_expires_s,
        task_default_queue=QUEUE,
        task_track_started=True,
        broker_transport_options=transport,
        result_backend_transport_options={"socket_connect_timeout": max(t, 1.0), "socket_timeout": max(5.0, 4 * t),
                                          "retry_on_timeout": True},
        redis_socket_connect_timeout=max(t, 1.0),
        redis_socket_timeout=max(5.0, 4 * t),
        broker_connection_timeout=max(2.0, 2 * t),
        broker_connection_retry_on_startup=True,
        broker_connection_max_retries=None,
        broker_channel_error_retry=True,
        # False: a task running when the broker connection drops (a Redis restart) runs to its end. True made
        # Celery terminate it and announce the cancellation to the result backend -- the same Redis, still
        # down -- which raised before the request was marked cancelled, so the terminated task was handled as
        # revoked and its message acknowledged (deleted) once Redis was back: the job waited forever for its
        # chunk. Now nothing is terminated; the task's ack (or, if the ack is lost, the visibility timeout's
        # redelivery of an idempotent chunk) settles the message.
        worker_cancel_long_running_tasks_on_connection_loss=False,
        worker_send_task_events=False,
        worker_hijack_root_logger=False,
        timezone="UTC",
    )
    return app
