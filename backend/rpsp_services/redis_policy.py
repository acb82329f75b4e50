"""Redis memory policy: what a deployment's Redis instances may evict, checked at start-up.

Two roles. The **job store** (job records, chunk results, the Celery broker's queues) must never lose a key:
it runs with ``maxmemory-policy noeviction``, so when it reaches its ``maxmemory`` writes fail (the API
answers 503 with Retry-After) and nothing is dropped. The **cache** of design evaluations may forget
anything: its own bounded instance with ``allkeys-lru`` (``RPSP_CACHE_REDIS_URL``). When one instance holds
both, no policy is right for both (an evicting policy can drop a finished job's record, whose keys carry the
retention TTL, or a queued chunk; ``noeviction`` makes a full cache refuse job writes), so that layout is
reported. The checks read ``CONFIG GET``; a managed Redis that forbids CONFIG is not second-guessed.
"""

from __future__ import annotations

import logging

log = logging.getLogger(__name__)

EVICTING = ("allkeys-lru", "allkeys-lfu", "allkeys-random", "volatile-lru", "volatile-lfu", "volatile-random",
            "volatile-ttl")


def _config(client) -> tuple[int, str] | None:
    """(maxmemory in bytes, maxmemory-policy), or None when CONFIG is not allowed."""
    try:
        mm = client.config_get("maxmemory")
        pol = client.config_get("maxmemory-policy")
    except Exception:  # ACL or managed Redis without CONFIG: nothing to check
        return None
    return int(mm.get("maxmemory", 0) or 0), str(pol.get("maxmemory-policy", "noeviction"))


def memory_warnings(client, shares_cache: bool = False, role: str = "jobs") -> list[str]:
    """Sentences describing what could go wrong with this instance's memory settings (empty when sound).

    ``role="jobs"``: the instance of the job store and broker; ``shares_cache`` when the cache is in it too.
    ``role="cache"``: a cache-only instance."""
    cfg = _config(client)
    if cfg is None:
        return []
    maxmemory, policy = cfg
    out = []
    if role == "cache":
        if maxmemory == 0:
            out.append("the cache's Redis has no maxmemory: it grows with every design evaluated "
                       "(set maxmemory and maxmemory-policy allkeys-lru)")
        elif policy not in EVICTING:
            out.append(f"the cache's Redis has maxmemory-policy {policy}: when full, cache writes are skipped "
                       "instead of old entries evicted (use allkeys-lru)")
        return out
    if policy in EVICTING and maxmemory > 0:
        out.append(f"the job store's Redis has maxmemory-policy {policy}: at its maxmemory it can evict job records,"
                   " results or queued chunks; use noeviction there and put the cache in its own instance "
                   "(RPSP_CACHE_REDIS_URL) with allkeys-lru")
    elif maxmemory == 0 and shares_cache:
        out.append("the job store's Redis has no maxmemory and also holds the cache: its memory is unbounded "
                   "(grows with every design evaluated); give the cache its own bounded instance "
                   "(RPSP_CACHE_REDIS_URL, maxmemory + allkeys-lru) and the job store maxmemory + noeviction")
    return out


def log_memory_warnings(jobs_client, cache_client=None) -> list[str]:
    """Check both roles and log each warning; returns them (for the tests)."""
    shares = cache_client is None or cache_client is jobs_client
    warnings = memory_warnings(jobs_client, shares_cache=shares)
    if not shares:
        warnings += memory_warnings(cache_client, role="cache")
    for w in warnings:
        log.warning("Redis memory: %s", w)
    return warnings


__all__ = ["EVICTING", "memory_warnings", "log_memory_warnings"]
