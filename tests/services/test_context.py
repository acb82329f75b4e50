"""rpsp_services.context: the embedded mode's wiring, and the Services container typed by its Protocols."""

from __future__ import annotations

import typing

from rpsp_services import Settings
from rpsp_services.cache import Cache, MemoryCache
from rpsp_services import context
from rpsp_services.context import Services, build_services
from rpsp_services.executor import Executor, InProcessExecutor
from rpsp_services.jobs import JobStore, MemoryJobStore
from rpsp_services.runner import JobRunner


def test_services_fields_are_typed():
    import redis  # the client's type is named under TYPE_CHECKING only (embedded mode never imports redis)

    hints = typing.get_type_hints(Services, vars(context), {"redis": redis})  # the field named redis shadows it
    assert hints["cache"] is Cache and hints["store"] is JobStore and hints["executor"] is Executor
    assert hints["runner"] is JobRunner and typing.Any not in hints.values()
    assert hints["redis"] == typing.Optional[redis.Redis]


def test_embedded_mode_wiring():
    s = build_services(Settings(redis_url=None, processes=1))
    try:
        assert isinstance(s.cache, MemoryCache) and isinstance(s.store, MemoryJobStore)
        assert isinstance(s.executor, InProcessExecutor) and isinstance(s.sync_executor, InProcessExecutor)
        assert s.sync_executor is not s.executor and s.redis is None
        assert s.runner.store is s.store and s.runner.cache is s.cache and s.runner.executor is s.executor
        assert (s.cache_kind, s.executor_kind) == ("memory", "inprocess")
        s.check()
        s.start_watchdog()  # embedded mode: no watchdog
        assert s.watchdog is None
    finally:
        s.close()


def test_every_implementation_has_its_protocols_members():
    from rpsp_services.cache import RedisCache
    from rpsp_services.executor import CeleryExecutor
    from rpsp_services.jobs import RedisJobStore

    for proto, classes in ((Cache, (MemoryCache, RedisCache)), (JobStore, (MemoryJobStore, RedisJobStore)),
                           (Executor, (InProcessExecutor, CeleryExecutor))):
        members = {n for n in vars(proto) if not n.startswith("_")} | set(proto.__annotations__)
        assert len(members) >= 6, proto
        for cls in classes:
            missing = sorted(n for n in members if not hasattr(cls, n))
            assert missing == [], f"{cls.__name__} lacks {missing} of {proto.__name__}"
