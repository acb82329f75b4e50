"""Health: the service and its backing services (cache, job store, executor) answer; 503 when one does not."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import JSONResponse
from rpsp_services import ServiceUnavailable

from ..deps import ServicesDep
from ..schemas import Health

router = APIRouter(tags=["health"])


@router.get("/health", response_model=Health, responses={503: {"model": Health, "description": "Redis down"}})
def check(services: ServicesDep):
    """Liveness and mode: which cache and executor this server uses; 503 when Redis cannot be reached."""
    body = {"status": "ok", "cache": services.cache_kind, "executor": services.executor_kind}
    try:
        services.check()
    except ServiceUnavailable as exc:
        return JSONResponse({**body, "status": "unavailable", "detail": str(exc)}, status_code=503,
                            headers={"Retry-After": "5"})
    return body
