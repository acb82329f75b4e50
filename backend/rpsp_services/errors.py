"""Errors the service layer raises; the API maps them to HTTP statuses."""

from __future__ import annotations

import contextlib


class ServiceError(Exception):
    """Base class."""


class ServiceUnavailable(ServiceError):
    """A backing service (Redis, the Celery broker) cannot be reached -> HTTP 503 with Retry-After."""

    retry_after_s = 5


class StoreFull(ServiceUnavailable):
    """Redis refuses writes: it reached its maxmemory under ``noeviction`` -> HTTP 503; nothing was written
    (and nothing evicted); it clears when retention or an operator frees memory."""

    retry_after_s = 30


class JobNotFound(ServiceError):
    """No job with that id -> 404."""


class JobNotReady(ServiceError):
    """The job has no result (yet) -> 409."""

    def __init__(self, status: str, message: str = "") -> None:
        super().__init__(f"job is {status}" + (f": {message}" if message else ""))
        self.status = status


class JobConflict(ServiceError):
    """The job cannot be changed in its current state (e.g. cancelling a finished job) -> 409."""


class TooManyJobs(ServiceError):
    """A client already has max_jobs_per_client queued or running jobs -> 429."""


class InvalidInput(ServiceError):
    """A core ValueError re-raised with the field it concerns (``loc``) -> 422."""

    def __init__(self, loc: tuple, message: str) -> None:
        super().__init__(message)
        self.loc = loc
        self.message = message


@contextlib.contextmanager
def redis_errors(what: str):
    """Turn redis-py connection/timeout errors into :class:`ServiceUnavailable`, a full Redis (OOM under
    ``noeviction``) into :class:`StoreFull`."""
    import redis.exceptions as rex

    try:
        yield
    except rex.OutOfMemoryError as exc:
        raise StoreFull(f"Redis ({what}) is full (maxmemory reached, nothing evicted): {exc}") from exc
    except (rex.ConnectionError, rex.TimeoutError, rex.BusyLoadingError, OSError) as exc:
        raise ServiceUnavailable(f"Redis ({what}) unavailable: {exc.__class__.__name__}: {exc}") from exc
