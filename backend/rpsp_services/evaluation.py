"""Design evaluation through the cache: the core's :func:`rpsp.objectives.evaluate_design` of design specs
(``{"a", "alpha", "preset", "params"}``, :mod:`rpsp_services.specs`) as JSON-ready dicts, read from or
written to the cache under :mod:`rpsp_services.keys`' keys; and the warm-up of a process. No physics here:
every number comes from ``rpsp``."""

from __future__ import annotations

import time
from typing import Any, Callable, Sequence

from rpsp._fast import warmup
from rpsp.model import make_model
from rpsp.objectives import DesignEvaluation, evaluate_design, resolve_resolution

from .cache import Cache
from .jsonable import finite, public_names
from .keys import design_key
from .specs import build_model, resolution_json, resolve

#: ``compute(designs, resolution) -> evaluations``: where cache misses are evaluated (an executor's compute)
Compute = Callable[[list[dict], Any], list[dict]]


def evaluation_dict(ev: DesignEvaluation | dict) -> dict:
    """The JSON-ready dict of a core evaluation (``DesignEvaluation.to_dict()`` with ``infeasibility``)."""
    d = ev.to_dict() if hasattr(ev, "to_dict") else dict(ev)
    d = finite(d)
    if "infeasibility" not in d and hasattr(ev, "infeasibility"):
        d["infeasibility"] = finite(float(ev.infeasibility))
    return d


def compute_evaluations(designs: list[dict], resolution: Any) -> list[dict]:
    """Evaluate design specs with the core, no cache (top-level, so a process pool can run it)."""
    res = resolve(resolution)
    arg = resolution if isinstance(resolution, str) else res  # a preset name refines to its tolerance
    out = []
    for d in designs:
        model = build_model(d)
        out.append(evaluation_dict(evaluate_design(model, arg)))
    return out


def warm_process() -> float:
    """Compile or load every numba kernel in this process and run one tiny evaluation through the whole
    objective path (imports, first-call allocations); returns the seconds it took. Run once in the API
    process and in every pool process before the service reports ready."""
    t0 = time.perf_counter()
    warmup()
    evaluate_design(make_model(0.83, 0.46), resolve_resolution({"n_h": 4, "n_phi": 4}))
    return time.perf_counter() - t0


def evaluate_cached(designs: Sequence[dict], resolution: Any, cache: Cache, compute: Compute | None = None,
                    loc: tuple = ("body", "designs")) -> list[dict]:
    """Evaluate design specs through the cache: hits are read, misses computed by ``compute`` (default:
    here, serially) and written back. Each result is the core's ``DesignEvaluation.to_dict()`` plus
    ``a``, ``alpha``, ``cached`` and ``key``."""
    resolve(resolution)
    keys = [design_key(d, resolution, loc + (i,) if len(designs) > 1 else loc) for i, d in enumerate(designs)]
    found = cache.get_many(keys)
    miss = [i for i, v in enumerate(found) if v is None]
    fresh: dict[str, dict] = {}
    if miss:
        uniq: dict[str, int] = {}
        for i in miss:
            uniq.setdefault(keys[i], i)
        todo = [designs[i] for i in uniq.values()]
        values = (compute or compute_evaluations)(todo, resolution_json(resolution))
        fresh = dict(zip(uniq.keys(), values))
        cache.set_many(fresh)
    out = []
    for i, d in enumerate(designs):
        hit = found[i] is not None
        v = dict(found[i] if hit else fresh[keys[i]])
        v.update(a=float(d["a"]), alpha=float(d["alpha"]), cached=hit, key=keys[i])
        out.append(v)
    return out


def evaluate_one(design: dict, resolution: Any, cache: Cache, compute: Compute | None = None) -> dict:
    """``POST /designs/evaluate``: one design through the cache, with the API's field names, the core's
    time (``compute_wall_s``) and this request's (``wall_s``)."""
    t0 = time.perf_counter()
    v = evaluate_cached([design], resolution, cache, compute, loc=("body", "design"))[0]
    v.pop("cache_key", None)  # the core's key of the evaluation; ``key`` (the service's cache key) is kept
    public_names(v)
    v["compute_wall_s"] = v.get("wall_s")
    v["wall_s"] = time.perf_counter() - t0
    return v
