"""The FastAPI app factory: ``create_app(settings=None)`` (``uvicorn --factory rpsp_api.main:create_app``)."""

from __future__ import annotations

import gc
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


def _limits_into_document(doc: dict, settings: Settings) -> dict:
    """State the server's configurable request limits (``Settings.max_*``) in the OpenAPI document, where a
    JSON Schema can state them: grid sizes, list lengths, sample counts, t_end, population and iterations,
    and which named resolutions fit under max_n_h/max_n_phi. What a schema cannot state (products such as
    population × (iterations + 1) ≤ max_evaluations, strictly increasing times) is in the descriptions."""
    from rpsp.objectives import RESOLUTIONS

    schemas = doc["components"]["schemas"]

    def prop(model: str, name: str) -> dict:
        p = schemas[model]["properties"][name]
        for alt in p.get("anyOf", []):  # an optional field: the non-null branch
            if alt.get("type") not in (None, "null"):
                return alt
        return p

    def cap(model: str, name: str, key: str, value) -> None:
        if model in schemas:
            p = prop(model, name)
            p[key] = min(p.get(key, value), value)
            outer = schemas[model]["properties"][name]
            if key == "maximum" and isinstance(outer.get("default"), (int, float)) and outer["default"] > value:
                outer["default"] = value  # the server caps a left-out field's default the same way (deps)

    cap("ResolutionGrid", "n_h", "maximum", settings.max_n_h)
    cap("ResolutionGrid", "n_phi", "maximum", settings.max_n_phi)
    cap("WorkspaceSliceRequest", "n_phi", "maximum", settings.max_n_phi)
    cap("InverseKinematicsRequest", "poses", "maxItems", settings.max_poses)
    for m in ("InverseDynamicsRequest", "ForwardDynamicsRequest"):
        cap(m, "n_samples", "maximum", settings.max_trajectory_samples)
    cap("SampledTrajectory", "t", "maxItems", settings.max_trajectory_samples)
    cap("SampledTrajectory", "q", "maxItems", settings.max_trajectory_samples)
    cap("ForwardDynamicsRequest", "t_end", "maximum", settings.max_t_end)
    cap("DutyCycle", "n_samples", "maximum", settings.max_trajectory_samples)
    # population >= 4 and iterations >= 1, so population x (iterations + 1) <= max_evaluations bounds each
    cap("OptimizeJob", "population", "maximum", min(settings.max_population, settings.max_evaluations // 2))
    cap("OptimizeJob", "iterations", "maximum", min(settings.max_iterations, settings.max_evaluations // 4 - 1))
    cap("SweepJob", "n_a", "maximum", settings.max_sweep_designs)
    cap("SweepJob", "n_alpha", "maximum", settings.max_sweep_designs)
    cap("EvaluateBatchJob", "designs", "maxItems", settings.max_batch_designs)
    cap("SampleJob", "n", "maximum", settings.max_sweep_designs)

    from .deps import fitting_resolutions

    allowed = fitting_resolutions(settings)

    def walk(x):
        if isinstance(x, dict):
            if sorted(x.get("enum") or []) == sorted(RESOLUTIONS):
                if allowed:
                    x["enum"] = [n for n in RESOLUTIONS if n in allowed]
                else:  # no named grid fits: only explicit {n_h, n_phi}
                    x.clear()
                    x["not"] = {}
            d = x.get("default")
            if isinstance(d, str) and d in RESOLUTIONS and allowed and d not in allowed:
                x["default"] = allowed[-1]  # as rpsp_api.deps.default_resolution does
            for v in x.values():
                walk(v)
        elif isinstance(x, list):
            for v in x:
                walk(v)
    walk(doc)
    return doc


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
            # Out of the collector's sight, the ~180,000 objects of the loaded libraries (numpy, scipy, numba,
            # pydantic, the compiled kernels): a full collection walked them all (42 ms for the freshly built
            # app on an idle machine, 88-241 ms under load), and FastAPI's lists for a 100-pose request set
            # one off every ~700 requests (the one-client p99 of /kinematics/inverse, docs/service.md).
            # Frozen, a full collection walks only the objects made since.
            gc.collect()
            gc.freeze()
            print(f"rpsp API: {gc.get_freeze_count()} objects frozen out of the garbage collector's sight",
                  file=sys.stderr, flush=True)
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

    def openapi() -> dict:
        if app.openapi_schema is None:
            from fastapi.openapi.utils import get_openapi

            doc = get_openapi(title=app.title, version=app.version, description=app.description,
                              routes=app.routes)
            app.openapi_schema = _limits_into_document(doc, settings)
        return app.openapi_schema

    app.openapi = openapi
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
