"""Exception handlers: service errors -> clean HTTP answers; anything unexpected is logged, never leaked."""

from __future__ import annotations

import logging

from fastapi import FastAPI, Request
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from rpsp_services.errors import (InvalidInput, JobConflict, JobNotFound, JobNotReady, ServiceUnavailable,
                                  TooManyJobs)
from rpsp_services.jsonable import finite

log = logging.getLogger("rpsp_api")


def _detail(status: int, detail, headers: dict | None = None) -> JSONResponse:
    return JSONResponse({"detail": detail}, status_code=status, headers=headers)


def _clean_input(value, depth: int = 0):
    """An error's echoed input, JSON-safe (NaN/inf -> None) and short (long lists elided)."""
    v = finite(jsonable_encoder(value, custom_encoder={float: lambda x: x}))
    if isinstance(v, list) and len(v) > 8:
        return v[:8] + [f"... {len(v) - 8} more"]
    if isinstance(v, str) and len(v) > 200:
        return v[:200] + "..."
    return v


def _allowed_methods(app: FastAPI, path: str) -> list[str]:
    from starlette.routing import compile_path

    table = getattr(app.state, "allowed_methods", None)
    if table is None:
        table = [(compile_path(p)[0], sorted(m.upper() for m in ops)) for p, ops in app.openapi()["paths"].items()]
        app.state.allowed_methods = table
    out: set[str] = set()
    for regex, methods in table:
        if regex.match(path):
            out |= set(methods)
    return sorted(out)


def install(app: FastAPI) -> None:
    from starlette.exceptions import HTTPException as StarletteHTTPException

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException):
        headers = dict(exc.headers or {})
        if exc.status_code == 405:  # Allow must list every method of the path, not only the first route's
            methods = _allowed_methods(request.app, request.url.path)
            if methods:
                headers["Allow"] = ", ".join(methods)
        return _detail(exc.status_code, exc.detail, headers or None)

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError):
        errors = []
        for e in exc.errors():
            e = dict(e)
            if "input" in e:
                e["input"] = _clean_input(e["input"])
            if "ctx" in e:
                e["ctx"] = {k: _clean_input(v) if isinstance(v, (int, float, str, list, dict, type(None)))
                            else str(v) for k, v in e["ctx"].items()}
            e.pop("url", None)
            errors.append(e)
        return _detail(422, errors)

    @app.exception_handler(InvalidInput)
    async def _invalid(request: Request, exc: InvalidInput):
        return _detail(422, [{"type": "value_error", "loc": list(exc.loc), "msg": exc.message, "input": None}])

    @app.exception_handler(ValueError)
    async def _value(request: Request, exc: ValueError):
        # a core ValueError not tied to a field by the service layer: still the client's input
        log.info("ValueError from the core on %s: %s", request.url.path, exc)
        return _detail(422, [{"type": "value_error", "loc": ["body"], "msg": str(exc), "input": None}])

    @app.exception_handler(ServiceUnavailable)
    async def _unavailable(request: Request, exc: ServiceUnavailable):
        log.warning("service unavailable on %s: %s", request.url.path, exc)
        return _detail(503, f"service unavailable: {exc}", {"Retry-After": str(exc.retry_after_s)})

    @app.exception_handler(JobNotFound)
    async def _not_found(request: Request, exc: JobNotFound):
        return _detail(404, f"no job with id {exc}")

    @app.exception_handler(JobNotReady)
    async def _not_ready(request: Request, exc: JobNotReady):
        return _detail(409, f"no result: {exc}")

    @app.exception_handler(JobConflict)
    async def _conflict(request: Request, exc: JobConflict):
        return _detail(409, str(exc))

    @app.exception_handler(TooManyJobs)
    async def _too_many(request: Request, exc: TooManyJobs):
        return _detail(429, str(exc), {"Retry-After": "10"})

    @app.exception_handler(Exception)
    async def _unexpected(request: Request, exc: Exception):
        log.exception("unexpected error on %s %s", request.method, request.url.path)
        return _detail(500, "internal error (logged on the server)")
