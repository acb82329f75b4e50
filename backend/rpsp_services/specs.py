"""Design specs: the API's design object ``{"a", "alpha", "preset", "params"}`` as a validated core model, a
resolution as the core's :class:`~rpsp.objectives.Resolution`, and the parameter table. A core ``ValueError``
is re-raised as :class:`InvalidInput` carrying the location of the field it names (-> 422)."""

from __future__ import annotations

import functools
import json
from typing import Any

from rpsp.model import PARAMETERS, PRESETS, Model, make_model
from rpsp.objectives import Resolution, resolve_resolution

from .errors import InvalidInput
from .jsonable import finite


def field_of(exc: Exception) -> str:
    """The parameter a core ``ValueError`` names (messages read ``"<name>: reason"``)."""
    head = str(exc).split(":", 1)[0].strip()
    return head if head and " " not in head else ""


def design_loc(exc: Exception, loc: tuple) -> tuple:
    """``loc`` extended by the design field a core ``ValueError`` names (``a``, ``params.<name>``, ...)."""
    name = field_of(exc)
    if name in ("a", "alpha", "preset", "params"):
        return loc + (name,)
    if name in PARAMETERS:
        return loc + ("params", name)
    if "/" in name:  # "l_cyl/l_pis: ..."
        return loc + ("params", name.split("/")[0])
    return loc


@functools.lru_cache(maxsize=256)
def _model_of(key: str) -> Model:
    a, alpha, preset, params = json.loads(key)
    return make_model(a, alpha, preset=preset, params=params)


def build_model(design: dict, loc: tuple = ("body", "design")) -> Model:
    """Validated :class:`rpsp.model.Model` of a design spec; ``InvalidInput`` (-> 422) otherwise.

    Models are memoised by their spec's exact JSON (floats round-trip exactly; a Model never changes), so
    the requests of one design share one Model and the kernels' packed arguments of it: building and
    validating a model costs 0.85 ms, twice the inverse kinematics of 100 poses (0.42 ms)."""
    args = (design["a"], design["alpha"], design.get("preset") or "default", design.get("params") or None)
    try:
        key = json.dumps(args, sort_keys=True, allow_nan=False)
    except (TypeError, ValueError):  # NaN, or not JSON: make_model says what is wrong
        key = None
    try:
        return _model_of(key) if key is not None else make_model(args[0], args[1], preset=args[2], params=args[3])
    except ValueError as exc:
        raise InvalidInput(design_loc(exc, loc), str(exc)) from exc


def resolve(resolution: Any, loc: tuple = ("body", "resolution")) -> Resolution:
    """The core's resolution of a name or ``{"n_h", "n_phi"}``; ``InvalidInput`` otherwise."""
    try:
        return resolve_resolution(resolution)
    except ValueError as exc:
        raise InvalidInput(loc, str(exc)) from exc


def resolution_json(resolution: Any) -> Any:
    """A JSON form of a resolution (a name stays a name)."""
    if isinstance(resolution, str):
        return resolution
    if isinstance(resolution, dict):
        return dict(resolution)
    return {"n_h": int(resolution.n_h), "n_phi": int(resolution.n_phi)}


def parameters_table() -> dict:
    """Every model parameter (unit, description, kind) and every preset's values, JSON-ready."""
    return {"parameters": {n: {"unit": p.unit, "description": p.description, "kind": p.kind}
                           for n, p in PARAMETERS.items()},
            "presets": {name: finite({k: list(v) if isinstance(v, tuple) else v for k, v in vals.items()})
                        for name, vals in PRESETS.items()}}
