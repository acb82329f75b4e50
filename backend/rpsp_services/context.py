"""Wiring: build the cache, job store, executor and runner of one mode from :class:`Settings`."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from .cache import Cache, MemoryCache, RedisCache
from .celery_conf import make_celery
from .config import Settings
from .errors import ServiceUnavailable
from .evaluation import warm_process
from .executor import CeleryExecutor, Executor, InProcessExecutor
from .jobs import JobStore, MemoryJobStore, RedisJobStore
from .redis_policy import log_memory_warnings
from .runner import JobRunner
from .watchdog import Watchdog

if TYPE_CHECKING:
    import redis


def make_redis(settings: Settings, url: str | None = None) -> redis.Redis:
    """A redis-py client of ``url`` (default ``settings.redis_url``) with short timeouts and a single quick
    retry (reconnects after a Redis restart, fails in about a second when Redis is down)."""
    import redis  # Redis mode only: the embedded mode (and every pool process it spawns) never loads it
    from redis.backoff import ConstantBackoff
    from redis.retry import Retry

    t = settings.redis_socket_timeout_s
    return redis.Redis.from_url(url or settings.redis_url, socket_timeout=t, socket_connect_timeout=t,
                                retry=Retry(ConstantBackoff(0.05), 1), health_check_interval=15)


@dataclass
class Services:
    """One mode's services: the cache, the job store, the job executor and the runner over them; in Redis
    mode the client of the job store's Redis and the watchdog; the pool of synchronous requests."""

    settings: Settings
    cache: Cache
    store: JobStore
    executor: Executor
    runner: JobRunner
    redis: redis.Redis | None = None
    sync_executor: InProcessExecutor | None = None
    watchdog: Watchdog | None = None

    def warm_up(self) -> str:
        """Compile/load every kernel in this process and start and warm both process pools, so the first
        request costs what a later one does; returns a one-line report with the duration."""
        t0 = time.perf_counter()
        warm_process()
        n = self.executor.warm_up()
        if self.sync_executor is not None:
            n += self.sync_executor.warm_up()
        return f"numerical kernels and {n} pool processes ready in {time.perf_counter() - t0:.1f} s"

    def start_watchdog(self) -> None:
        """Redis mode: start the :class:`~rpsp_services.watchdog.Watchdog` thread (idempotent)."""
        if self.redis is None or self.watchdog is not None:
            return
        self.watchdog = Watchdog(self.store, self.executor, self.runner, self.settings.watchdog_timeout_s).start()

    def sync_compute(self, designs: list[dict], resolution: Any) -> list[dict]:
        """Evaluate designs for a synchronous request: in the process pool, off the API's GIL."""
        return self.sync_executor.compute(designs, resolution)

    @property
    def cache_kind(self) -> str:
        return self.cache.kind

    @property
    def executor_kind(self) -> str:
        return self.executor.kind

    def check(self) -> None:
        """Raise :class:`ServiceUnavailable` when a backing service is down."""
        self.cache.ping()
        self.store.ping()

    def close(self) -> None:
        if self.watchdog is not None:
            self.watchdog.stop()
        self.executor.shutdown()
        if self.sync_executor is not None:
            self.sync_executor.shutdown()
        cache_client = getattr(self.cache, "r", None)  # the cache's own instance, when it has one
        for client in {id(c): c for c in (self.redis, cache_client) if c is not None}.values():
            try:
                client.close()
            except Exception:
                pass


def build_services(settings: Settings, celery_app=None, executor: Executor | None = None) -> Services:
    """Embedded mode without ``redis_url``; Redis cache/store and Celery executor with it. Inside a worker,
    pass its ``celery_app`` so chunk tasks are published on the worker's own connection."""
    if settings.redis_url:
        r = make_redis(settings)
        rc = make_redis(settings, settings.cache_redis_url) if settings.cache_redis_url else r
        log_memory_warnings(r, None if rc is r else rc)
        cache = RedisCache(rc, settings.key_prefix, settings.cache_ttl_s)
        store = RedisJobStore(r, settings.key_prefix, settings.job_ttl_s)
        if executor is None:
            if celery_app is None:
                celery_app = make_celery(settings)
            executor = CeleryExecutor(celery_app)
    else:
        r = None
        cache = MemoryCache(settings.cache_max_entries)
        store = MemoryJobStore()
        if executor is None:
            executor = InProcessExecutor(settings.processes)
    runner = JobRunner(store, cache, executor, settings)
    # synchronous requests get their own pool, so a backlog of job evaluations never delays them
    sync = InProcessExecutor(settings.processes, job_threads=1)
    return Services(settings, cache, store, executor, runner, r, sync)


__all__ = ["Services", "build_services", "make_redis", "ServiceUnavailable"]
