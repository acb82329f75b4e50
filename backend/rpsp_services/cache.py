"""The one cache of design evaluations: an in-memory LRU (embedded mode) or Redis with a TTL.

Values are JSON-ready dicts, stored as JSON text, keyed by :func:`rpsp.objectives.design_cache_key`.
Both classes are thread-safe. A Redis that is down raises :class:`ServiceUnavailable` after the short
socket timeout, never hangs.
"""

from __future__ import annotations

import json
import logging
import threading
from collections import OrderedDict
from typing import Any, Protocol

from .errors import ServiceUnavailable, StoreFull, redis_errors

log = logging.getLogger(__name__)


class Cache(Protocol):
    """What the services need of a cache (:class:`MemoryCache`, :class:`RedisCache`): JSON-ready dicts by
    key, ``None`` for a miss."""

    kind: str

    def get_many(self, keys: list[str]) -> list[dict | None]: ...
    def set_many(self, items: dict[str, dict]) -> None: ...
    def get(self, key: str) -> dict | None: ...
    def set(self, key: str, value: dict) -> None: ...
    def ping(self) -> None: ...


def _dumps(value: Any) -> str:
    return json.dumps(value, separators=(",", ":"), allow_nan=False)


class MemoryCache:
    """A bounded LRU of JSON text (so a caller can never mutate a cached value)."""

    kind = "memory"

    def __init__(self, max_entries: int = 100_000) -> None:
        self.max_entries = max_entries
        self._data: OrderedDict[str, str] = OrderedDict()
        self._lock = threading.Lock()

    def get_many(self, keys: list[str]) -> list[dict | None]:
        out: list[dict | None] = []
        with self._lock:
            for k in keys:
                raw = self._data.get(k)
                if raw is None:
                    out.append(None)
                else:
                    self._data.move_to_end(k)
                    out.append(json.loads(raw))
        return out

    def set_many(self, items: dict[str, dict]) -> None:
        encoded = {k: _dumps(v) for k, v in items.items()}
        with self._lock:
            for k, raw in encoded.items():
                self._data[k] = raw
                self._data.move_to_end(k)
            while len(self._data) > self.max_entries:
                self._data.popitem(last=False)

    def get(self, key: str) -> dict | None:
        return self.get_many([key])[0]

    def set(self, key: str, value: dict) -> None:
        self.set_many({key: value})

    def __len__(self) -> int:
        return len(self._data)

    def ping(self) -> None:
        return None


class RedisCache:
    """JSON strings under ``<prefix>:eval:<key>`` with a TTL (refreshed on write)."""

    kind = "redis"

    def __init__(self, client, prefix: str = "rpsp", ttl_s: int = 30 * 24 * 3600) -> None:
        self.r = client
        self.prefix = prefix
        self.ttl_s = ttl_s

    def _k(self, key: str) -> str:
        return f"{self.prefix}:eval:{key}"

    def get_many(self, keys: list[str]) -> list[dict | None]:
        if not keys:
            return []
        with redis_errors("cache"):
            raws = self.r.mget([self._k(k) for k in keys])
        return [None if raw is None else json.loads(raw) for raw in raws]

    def set_many(self, items: dict[str, dict]) -> None:
        if not items:
            return
        try:
            with redis_errors("cache"):
                pipe = self.r.pipeline(transaction=False)
                for k, v in items.items():
                    pipe.set(self._k(k), _dumps(v), ex=self.ttl_s)
                pipe.execute()
        except StoreFull as exc:  # the cache is an optimisation: a full one must not fail the request
            log.warning("cache write of %d entries skipped: %s", len(items), exc)

    def get(self, key: str) -> dict | None:
        return self.get_many([key])[0]

    def set(self, key: str, value: dict) -> None:
        self.set_many({key: value})

    def ping(self) -> None:
        with redis_errors("cache"):
            self.r.ping()


__all__ = ["Cache", "MemoryCache", "RedisCache", "ServiceUnavailable"]
