"""The array routes' fast path: a well-formed request answered without FastAPI's per-request overhead.

FastAPI answers a sync route after ``json.loads`` of the body, a Python-level validation of the parsed lists,
a thread-pool hop per sync dependency, one for the endpoint and one for the response validation, then a
re-validation of the returned lists against the response model before encoding them. For an array endpoint
(``/kinematics/inverse``: ~1,700 numbers in and out at 100 poses; ``/dynamics/inverse``: ~56,000 numbers out
at 2,001 samples) that costs more than the computation, and the tens of thousands of Python lists it builds
set off the garbage collector within the request.

:class:`ArrayRoute` keeps the route as declared (its OpenAPI document, validation and errors are FastAPI's)
and answers the requests it can vouch for itself:

1. a JSON body (``application/json`` or ``+json``) is parsed and validated in one pass by pydantic's JSON
   validator (``Model.model_validate_json``: the same strict model, its bounds, NaN/inf and shapes);
2. the route's dependencies are resolved in place (settings, services, the bearer token);
3. the endpoint (marked with :func:`fast_path`) runs on the event loop when its request is small (well
   under a millisecond of work), otherwise in the thread pool (one hop);
4. the endpoint returns the JSON bytes itself (:func:`json_response`, encoded from the numpy arrays by
   :func:`rpsp_services.jsonable.dumps`), so nothing is converted to lists or validated twice.

Anything it cannot vouch for (a body the JSON validator refuses, another content type, a missing or wrong
token, a dependency it does not know) goes to FastAPI's own handler, which answers exactly as it would
without this class: the same 422 bodies naming the field, the same 401. A request the fast path accepts is
one the standard path accepts with the same values (``tests/api/test_array_fastpath.py`` sends valid and
invalid bodies down both and compares the answers); errors the endpoint raises (request limits, a core
``ValueError``) reach the same exception handlers either way. ``app.state.fast_path = False`` turns it off.
"""

from __future__ import annotations

import email.message
import secrets
from typing import Any, Callable

from fastapi import Request, Response
from fastapi.routing import APIRoute
from pydantic import BaseModel, ValidationError
from rpsp_services.jsonable import dumps
from starlette.concurrency import run_in_threadpool

from .deps import get_services, get_settings, require_token

_MARK = "__rpsp_fast_path__"


def fast_path(inline: Callable[[Any], bool] | None = None):
    """Mark an endpoint that returns a :class:`Response` (:func:`json_response`) for :class:`ArrayRoute`'s fast
    path. It runs on the event loop when ``inline(request_model)`` holds (work small enough that a thread-pool
    hop costs more than it saves), otherwise in the thread pool."""
    def mark(endpoint):
        setattr(endpoint, _MARK, {"inline": inline})
        return endpoint
    return mark


def json_response(model: type[BaseModel], data: dict) -> Response:
    """``data`` (numpy arrays and numbers by field name) as the JSON of ``model``: its fields in its order, a
    field left out at its default, NaN/±inf as null. The bytes are those FastAPI's response validation and
    encoding would give (``tests/api/test_array_fastpath.py`` compares them), without building lists."""
    out = {}
    for name, field in model.model_fields.items():
        if name in data:
            out[name] = data[name]
        elif not field.is_required():
            out[name] = field.get_default(call_default_factory=True)
        else:
            raise KeyError(f"{model.__name__}: the result has no {name!r}")
    extra = set(data) - set(out)
    if extra:
        raise KeyError(f"{model.__name__}: undeclared fields {sorted(extra)}")
    return Response(content=dumps(out), media_type="application/json")


def _is_json(content_type: str | None) -> bool:
    """FastAPI's own test of a JSON body's content type."""
    if not content_type:
        return False
    message = email.message.Message()
    message["content-type"] = content_type
    if message.get_content_maintype() != "application":
        return False
    subtype = message.get_content_subtype()
    return subtype == "json" or subtype.endswith("+json")


def _token_ok(request: Request, settings) -> bool:
    """:func:`rpsp_api.deps.require_token` would let this request through."""
    if not settings.api_token:
        return True
    scheme, _, credentials = (request.headers.get("authorization") or "").partition(" ")
    return scheme.lower() == "bearer" and bool(credentials) and secrets.compare_digest(
        credentials.encode(), settings.api_token.encode())


class ArrayRoute(APIRoute):
    """An APIRoute whose well-formed JSON requests skip FastAPI's request pipeline (module docstring)."""

    def get_route_handler(self):
        standard = super().get_route_handler()
        plan = self._plan()
        if plan is None:
            return standard
        body_name, model, params, inline = plan
        endpoint = self.endpoint

        async def handler(request: Request) -> Response:
            if not getattr(request.app.state, "fast_path", True) or not _is_json(request.headers.get("content-type")):
                return await standard(request)
            services = get_services(request)
            settings = services.settings
            if not _token_ok(request, settings):
                return await standard(request)
            try:
                req = model.model_validate_json(await request.body())
            except ValidationError:
                return await standard(request)  # FastAPI's own 422 (its locations, messages, echoed input)
            values = {body_name: req}
            for name, what in params:
                values[name] = settings if what == "settings" else services
            if inline is not None and inline(req):
                return endpoint(**values)
            return await run_in_threadpool(endpoint, **values)

        return handler

    def _plan(self):
        """(body parameter, its model, the other parameters, the inline predicate), or None when the endpoint is
        not marked with :func:`fast_path` or has dependencies the fast path does not resolve itself."""
        mark = getattr(self.endpoint, _MARK, None)
        d = self.dependant
        if mark is None or len(d.body_params) != 1 or d.query_params or d.path_params or d.header_params or d.cookie_params \
                or d.request_param_name or d.response_param_name or d.background_tasks_param_name:
            return None
        model = d.body_params[0].field_info.annotation
        if not (isinstance(model, type) and issubclass(model, BaseModel)):
            return None
        params = []
        for sub in d.dependencies:
            if sub.call is get_settings and sub.name:
                params.append((sub.name, "settings"))
            elif sub.call is get_services and sub.name:
                params.append((sub.name, "services"))
            elif sub.call is require_token and sub.name is None:
                pass  # checked by _token_ok
            else:
                return None
        return d.body_params[0].name, model, params, mark["inline"]
