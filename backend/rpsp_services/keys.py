"""Cache keys of design evaluations: the core's :func:`rpsp.objectives.design_cache_key` of a design spec
and a resolution (D = 1, the twist convention: what the service evaluates)."""

from __future__ import annotations

import functools
import json
from typing import Any

from rpsp.model import Model
from rpsp.objectives import Resolution, design_cache_key

from .errors import InvalidInput
from .specs import build_model, resolution_json, resolve


def cache_key(model: Model, resolution: Resolution | str) -> str:
    """A preset name keys apart from its grid given explicitly (the name refines to its tolerance)."""
    return design_cache_key(model, resolution, 1.0, "twist")


def _res(resolution: Any) -> Resolution | str:
    r = resolve(resolution)
    return resolution if isinstance(resolution, str) else r


@functools.lru_cache(maxsize=4096)
def _memo_key(design_json: str, res_json: str) -> str:
    """Cache key of a canonical (design, resolution) JSON pair: a pure function, memoised so a cache hit
    skips rebuilding and validating the model (~1 ms) on every request."""
    return cache_key(build_model(json.loads(design_json)), _res(json.loads(res_json)))


def design_key(design: dict, resolution: Any, loc: tuple) -> str:
    """The cache key of a design spec at ``resolution``; ``InvalidInput`` at ``loc`` for a bad design."""
    try:
        dj = json.dumps({"a": design["a"], "alpha": design["alpha"], "preset": design.get("preset") or "default",
                         "params": design.get("params") or {}}, sort_keys=True, allow_nan=False)
        rj = json.dumps(resolution_json(resolution), sort_keys=True)
    except (TypeError, ValueError):
        dj = None
    if dj is None:
        return cache_key(build_model(design, loc), _res(resolution))
    try:
        return _memo_key(dj, rj)
    except InvalidInput as exc:  # re-raise with the caller's location
        raise InvalidInput(loc + exc.loc[2:] if exc.loc[:2] == ("body", "design") else exc.loc, exc.message) from exc
