"""The orientation slice of a design spec (its feasible orientations at one heave, with λ_pt), JSON-ready and
through the cache."""

from __future__ import annotations

import time

from rpsp.objectives import orientation_slice, slice_cache_key

from .cache import Cache
from .errors import InvalidInput
from .jsonable import finite, public_names
from .specs import build_model, field_of


def _slice_input(exc: ValueError) -> InvalidInput:
    name = field_of(exc)
    return InvalidInput(("body", name) if name in ("h", "n_phi") else ("body",), str(exc))


def workspace_slice(design: dict, h: float, n_phi: int, cache: Cache) -> dict:
    """The core's :func:`rpsp.objectives.orientation_slice` (feasible orientations at heave ``h`` with
    λ_pt; D = 1, "twist") of a design spec, JSON-ready, through the cache under the core's
    ``slice_cache_key``. Adds ``cached``, ``key``, ``compute_wall_s`` (the core's time when it was computed)
    and ``wall_s`` (this request)."""
    t0 = time.perf_counter()
    model = build_model(design)
    try:
        key = slice_cache_key(model, h, n_phi, 1.0, "twist")
    except ValueError as exc:
        raise _slice_input(exc) from exc
    hit = cache.get(key)
    if hit is None:
        try:
            value = finite(orientation_slice(model, h, n_phi=n_phi, D=1.0, convention="twist"))
        except ValueError as exc:
            raise _slice_input(exc) from exc
        value["compute_wall_s"] = time.perf_counter() - t0
        cache.set(key, value)
    v = public_names(dict(hit if hit is not None else value))
    v.update(cached=hit is not None, key=key, wall_s=time.perf_counter() - t0)
    return v
