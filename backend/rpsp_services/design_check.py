"""One design against a specification (issue 14), JSON-ready and through the cache: the core's
:func:`rpsp.spec.check_design` of a design spec (``{"a", "alpha", "preset", "params"}``) and a spec
(``{"envelope", "duty_cycles", "limits"}``). No physics here: every number comes from ``rpsp``."""

from __future__ import annotations

import hashlib
import json
import re
import time
from typing import Any

from rpsp import spec as core_spec
from rpsp.model import MODEL_VERSION, Model

from .cache import Cache
from .errors import InvalidInput
from .specs import build_model

_PATH_PART = re.compile(r"([A-Za-z_][A-Za-z_0-9]*)|\[(\d+)\]")


def spec_loc(exc: ValueError, loc: tuple = ("body",)) -> tuple:
    """The location of the field a core spec ``ValueError`` names: ``"spec.duty_cycles[1].trajectory.axis:
    ..."`` -> ``loc + ("spec", "duty_cycles", 1, "trajectory", "axis")``."""
    head = str(exc).split(":", 1)[0].strip()
    if not head.startswith("spec") or " " in head:
        return loc + ("spec",)
    parts: list[Any] = []
    for m in _PATH_PART.finditer(head):
        parts.append(m.group(1) if m.group(1) is not None else int(m.group(2)))
    return loc + tuple(parts)


def parse_spec(spec: dict | None, loc: tuple = ("body",)) -> core_spec.Spec:
    """The core :class:`rpsp.spec.Spec` of a JSON spec; ``InvalidInput`` (-> 422) naming the field otherwise."""
    try:
        return core_spec.Spec.from_dict(spec)
    except ValueError as exc:
        raise InvalidInput(spec_loc(exc, loc), str(exc)) from exc


def check_key(model: Model, spec: core_spec.Spec) -> str:
    """Cache key of one design check: the model's exact key, the spec's JSON and both formula versions."""
    payload = json.dumps({"v": MODEL_VERSION, "check": core_spec.CHECK_VERSION, "model": model.cache_key(),
                          "spec": spec.to_dict()}, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return "check:" + hashlib.sha256(payload.encode()).hexdigest()[:32]


def check_design(design: dict, spec: dict | None, cache: Cache | None = None) -> dict:
    """The core's ``check_design(model, spec).to_dict()`` (``meets_spec``, ``reasons``, ``envelope``,
    ``duty_cycles``), served from ``cache`` when known, plus ``cached``, ``key`` and ``wall_s`` (this call, s)."""
    t0 = time.perf_counter()
    model = build_model(design)
    sp = parse_spec(spec)
    key = check_key(model, sp)
    hit = cache.get(key) if cache is not None else None
    if hit is None:
        value = core_spec.check_design(model, sp).to_dict()
        if cache is not None:
            cache.set(key, value)
    out = dict(hit if hit is not None else value)
    out.update(cached=hit is not None, key=key, wall_s=time.perf_counter() - t0)
    return out
