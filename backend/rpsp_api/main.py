"""The FastAPI app factory: ``create_app(settings=None)`` (``uvicorn --factory rpsp_api.main:create_app``)."""

from __future__ import annotations

import logging
import sys
from contextlib import asynccontextmanager

from fastapi import Depends, FastAPI
from fastapi.middleware.cors import CORSMiddleware
from fastapi.routing import APIRoute
from rpsp_services import Settings, build_services

from . import errors
from .deps import require_token
from .middleware import BodySizeLimit
from .routes import designs, dynamics, health, jobs, kinematics
from .schemas import ErrorMessage

API_PREFIX = "/api/v1"
VERSION = "1.0.0"

COMMON_RESPONSES = {
    400: {"model": ErrorMessage, "description": "Malformed request (e.g. a body that is not JSON)."},
    401: {"model": ErrorMessage, "description": "Missing or wrong bearer token (when RPSP_API_TOKEN is set)."},
    413: {"model": ErrorMessage, "description": "Request body larger than max_body_bytes."},
    503: {"model": ErrorMessage, "description": "Redis or the Celery broker cannot be reached."},
}


def _operation_id(route: APIRoute) -> str:
    return f"{route.tags[0]}-{route.name}" if route.tags else route.name


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or Settings()
    services = build_services(settings)

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        if settings.warm_start:  # before uvicorn listens: /health answers only once the service is warm
            from starlette.concurrency import run_in_threadpool

            print(f"rpsp API: warming up ({settings.processes} + {settings.processes} pool processes) ...",
                  file=sys.stderr, flush=True)
            print(f"rpsp API: {await run_in_threadpool(services.warm_up)}", file=sys.stderr, flush=True)
        services.start_watchdog()  # Redis mode: re-sends the missing tasks of jobs that stopped moving
        yield
        services.close()

    app = FastAPI(
        title="rpsp: 4RPSP+PS design explorer API",
        version=VERSION,
        description="Kinematics, dynamics, design objectives and optimisation jobs of the 4RPSP+PS "
                    "flight-simulator manipulator. SI units: m, rad, s, N, W, kg. A pose is "
                    "[h, phi_x, phi_y, phi_z] with R = Rz·Ry·Rx. When the server sets RPSP_API_TOKEN, every "
                    "/api/v1 route needs 'Authorization: Bearer <token>'.",
        lifespan=lifespan,
        generate_unique_id_function=_operation_id,
    )
    app.state.services = services
    app.state.settings = settings
    errors.install(app)

    app.include_router(health.router, responses={503: COMMON_RESPONSES[503]})
    # the bearer scheme appears in the document (and is enforced) only when a token is configured
    secured = [Depends(require_token)] if settings.api_token else []
    for module in (kinematics, dynamics, designs, jobs):
        app.include_router(module.router, prefix=API_PREFIX, dependencies=secured, responses=COMMON_RESPONSES)

    app.add_middleware(BodySizeLimit, max_bytes=settings.max_body_bytes)
    origins = settings.cors_origin_list
    if origins:
        app.add_middleware(CORSMiddleware, allow_origins=origins, allow_methods=["GET", "POST", "DELETE"],
                           allow_headers=["Authorization", "Content-Type"])
    logging.getLogger("rpsp_api").debug("app built: cache=%s executor=%s", services.cache_kind,
                                        services.executor_kind)
    return app
