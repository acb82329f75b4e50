"""Service functions over the core: build a model from a design spec, evaluate designs through the cache,
inverse kinematics and dynamics as JSON-ready dicts. No physics here: every number comes from ``rpsp``.

A *design spec* is the JSON object of the API: ``{"a", "alpha", "preset", "params"}``. A core
``ValueError`` is re-raised as :class:`InvalidInput` carrying the location of the field it names.
"""

from __future__ import annotations

import functools
import json
import math
import time
from typing import Any, Callable, Sequence

import numpy as np

from .cache import Cache
from .errors import InvalidInput

Compute = Callable[[list[dict], Any], list[dict]]


# ---- errors ----------------------------------------------------------------------------------------
def field_of(exc: Exception) -> str:
    """The parameter a core ``ValueError`` names (messages read ``"<name>: reason"``)."""
    head = str(exc).split(":", 1)[0].strip()
    return head if head and " " not in head else ""


def design_loc(exc: Exception, loc: tuple) -> tuple:
    from rpsp.model import PARAMETERS

    name = field_of(exc)
    if name in ("a", "alpha", "preset", "params"):
        return loc + (name,)
    if name in PARAMETERS:
        return loc + ("params", name)
    if "/" in name:  # "l_cyl/l_pis: ..."
        return loc + ("params", name.split("/")[0])
    return loc


def build_model(design: dict, loc: tuple = ("body", "design")):
    """Validated :class:`rpsp.model.Model` of a design spec; ``InvalidInput`` (-> 422) otherwise."""
    from rpsp.model import make_model

    try:
        return make_model(design["a"], design["alpha"], preset=design.get("preset") or "default",
                          params=design.get("params") or None)
    except ValueError as exc:
        raise InvalidInput(design_loc(exc, loc), str(exc)) from exc


def resolve(resolution: Any, loc: tuple = ("body", "resolution")):
    from rpsp.objectives import resolve_resolution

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


# ---- JSON helpers ----------------------------------------------------------------------------------
def finite(x: Any) -> Any:
    """ndarray/float/nested list -> JSON-ready lists with NaN and +-inf as ``None``."""
    if isinstance(x, np.ndarray):
        x = x.tolist()
    if isinstance(x, (list, tuple)):
        return [finite(v) for v in x]
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, dict):
        return {str(k): finite(v) for k, v in x.items()}
    return x


# ---- design evaluation -----------------------------------------------------------------------------
def cache_key(model, resolution) -> str:
    from rpsp.objectives import design_cache_key

    return design_cache_key(model, resolution, 1.0, "twist")


def evaluation_dict(ev) -> dict:
    d = ev.to_dict() if hasattr(ev, "to_dict") else dict(ev)
    d = finite(d)
    if "infeasibility" not in d and hasattr(ev, "infeasibility"):
        d["infeasibility"] = finite(float(ev.infeasibility))
    return d


def compute_evaluations(designs: list[dict], resolution: Any) -> list[dict]:
    """Evaluate design specs with the core, no cache (top-level, so a process pool can run it)."""
    from rpsp.objectives import evaluate_design

    res = resolve(resolution)
    out = []
    for d in designs:
        model = build_model(d)
        out.append(evaluation_dict(evaluate_design(model, res)))
    return out


def warm_process() -> float:
    """Compile or load every numba kernel in this process and run one tiny evaluation through the whole
    objective path (imports, first-call allocations); returns the seconds it took. Run once in the API
    process and in every pool process before the service reports ready."""
    from rpsp._fast import warmup
    from rpsp.model import make_model
    from rpsp.objectives import evaluate_design, resolve_resolution

    t0 = time.perf_counter()
    warmup()
    evaluate_design(make_model(0.83, 0.46), resolve_resolution({"n_h": 4, "n_phi": 4}))
    return time.perf_counter() - t0


@functools.lru_cache(maxsize=4096)
def _memo_key(design_json: str, resolution_json: str) -> str:
    """Cache key of a canonical (design, resolution) JSON pair: a pure function, memoised so a cache hit
    skips rebuilding and validating the model (~1 ms) on every request."""
    return cache_key(build_model(json.loads(design_json)), resolve(json.loads(resolution_json)))


def design_key(design: dict, resolution: Any, loc: tuple) -> str:
    try:
        dj = json.dumps({"a": design["a"], "alpha": design["alpha"], "preset": design.get("preset") or "default",
                         "params": design.get("params") or {}}, sort_keys=True, allow_nan=False)
        rj = json.dumps(resolution_json(resolution), sort_keys=True)
    except (TypeError, ValueError):
        dj = None
    if dj is None:
        return cache_key(build_model(design, loc), resolve(resolution))
    try:
        return _memo_key(dj, rj)
    except InvalidInput as exc:  # re-raise with the caller's location
        raise InvalidInput(loc + exc.loc[2:] if exc.loc[:2] == ("body", "design") else exc.loc, exc.message) from exc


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
    t0 = time.perf_counter()
    v = evaluate_cached([design], resolution, cache, compute, loc=("body", "design"))[0]
    v.pop("cache_key", None)  # the core's key of the evaluation; ``key`` (the service's cache key) is kept
    _public_names(v)
    v["compute_wall_s"] = v.get("wall_s")
    v["wall_s"] = time.perf_counter() - t0
    return v


# ---- orientation slice (workspace at one heave) -----------------------------------------------------
def _slice_input(exc: ValueError) -> InvalidInput:
    name = field_of(exc)
    return InvalidInput(("body", name) if name in ("h", "n_phi") else ("body",), str(exc))


def workspace_slice(design: dict, h: float, n_phi: int, cache: Cache) -> dict:
    """The core's :func:`rpsp.objectives.orientation_slice` (feasible orientations at heave ``h`` with
    λ_pt; D = 1, "twist") of a design spec, JSON-ready, through the cache under the core's
    ``slice_cache_key``. Adds ``cached``, ``key``, ``compute_wall_s`` (the core's time when it was computed)
    and ``wall_s`` (this request)."""
    from rpsp.objectives import orientation_slice, slice_cache_key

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
    v = _public_names(dict(hit if hit is not None else value))
    v.update(cached=hit is not None, key=key, wall_s=time.perf_counter() - t0)
    return v


def _public_names(v: dict) -> dict:
    """The API's name of the core's D (eq. 62's characteristic length): a field named "D" collides with
    generated clients' own variables (openapi-python-client lower-cases it to ``d``)."""
    if "D" in v:
        v["characteristic_length"] = v.pop("D")
    return v


# ---- kinematics ------------------------------------------------------------------------------------
def inverse_kinematics(design: dict, poses: list[list[float]]) -> dict:
    from rpsp.kinematics import evaluate_constraints, inverse_kinematics as ik

    model = build_model(design)
    q = np.asarray(poses, dtype=float).reshape(-1, 4)
    kin = ik(model, q)
    con = evaluate_constraints(model, q, kin=kin, with_kci=True)
    return {
        "strokes": finite(kin.strokes),
        "slider_offsets": finite(kin.slider_offsets),
        "kci": finite(con.kci),
        "feasible": [bool(v) for v in np.asarray(con.feasible)],
        "violations": [list(con.names(i)) for i in range(len(q))],
    }


# ---- dynamics --------------------------------------------------------------------------------------
def trajectory_of(traj: dict):
    """A core :class:`rpsp.trajectory.Trajectory`: eq. 98, or the core's smooth spline through samples."""
    from rpsp import trajectory as tr

    if traj["kind"] == "paper":
        return tr.paper_trajectory()
    try:
        return tr.spline_trajectory(traj["t"], traj["q"])
    except ValueError as exc:
        raise InvalidInput(("body", "trajectory", field_of(exc) or "t"), str(exc)) from exc


def inverse_dynamics(design: dict, traj: dict, n_samples: int) -> dict:
    from rpsp.dynamics import inverse_dynamics as idyn

    model = build_model(design)
    r = idyn(model, trajectory_of(traj), n_samples=int(n_samples))
    keys = ("t", "q", "stroke_rates", "forces", "powers", "power_total", "power_max", "power_min",
            "singular_times", "singular_intervals", "strokes", "kci", "near_singular", "force_max_abs",
            "force_max_abs_reason")
    out = {k: finite(getattr(r, k)) for k in keys if hasattr(r, k)}
    out["violations"] = finite({str(k): [list(iv) for iv in v] for k, v in (r.violations or {}).items()})
    return out


def forward_dynamics(design: dict, traj: dict, t_end: float, n_samples: int, max_wall_s: float = 10.0) -> dict:
    """Replay the inverse-dynamics forces open-loop from the trajectory's initial state over [t0, t0+t_end].

    The integration is stopped after ``max_wall_s`` seconds of wall time (a stiff or exploding motion can
    make the adaptive integrator crawl): the answer is ``success: false`` with the samples reached and a
    ``reason`` naming ``max_forward_wall_s``, never a hung request.
    Non-finite forces (a trajectory on a singular pose) end it at once with ``success: false`` and the
    ``reason``; a crossed type-II singularity is reported in ``singular_times`` and ``warning``, with the
    peak force fed to the integrator (``force_peak``, N).
    """
    from rpsp import dynamics

    model = build_model(design)
    trj = trajectory_of(traj)
    t0 = float(trj.t_start)
    t1 = min(t0 + float(t_end), float(trj.t_end))
    q0, qd0, _ = trj(np.array([t0]))
    t_eval = np.linspace(t0, t1, int(n_samples))
    forces = dynamics.inverse_dynamics_forces_fn(model, trj)
    deadline = time.monotonic() + float(max_wall_s)
    over = {"t": None}

    def forces_fn(tt):
        if time.monotonic() > deadline:  # out of budget: NaN forces stop the core's integration at once
            over["t"] = over["t"] if over["t"] is not None else float(np.ravel(tt)[0])
            return np.full(4, np.nan)
        return forces(tt)

    r = dynamics.forward_dynamics(model, forces_fn, q0[0], qd0[0], t1, t_start=t0, t_eval=t_eval,
                                  reference=trj)
    if over["t"] is not None:
        r.success = False
        r.reason = (f"stopped at t = {over['t']:.6g} s: the simulation did not finish within the server limit "
                    f"max_forward_wall_s = {max_wall_s} s of computation (a stiff or exploding motion); the "
                    f"samples up to there are returned; shorten t_end or check the parameters")
    return {"t": finite(r.t), "q": finite(r.q), "q_reference": finite(r.q_reference),
            "max_deviation": finite(r.max_deviation), "deviation": finite(r.deviation),
            "success": bool(r.success), "message": str(r.message), "reason": r.reason, "warning": r.warning,
            "singular_times": finite(list(r.singular_times)), "singular_intervals": finite(r.singular_intervals),
            "force_peak": finite(r.force_peak), "force_peak_t": finite(r.force_peak_t)}


# ---- tables and job validation ---------------------------------------------------------------------
def parameters_table() -> dict:
    from rpsp.model import PARAMETERS, PRESETS

    return {"parameters": {n: {"unit": p.unit, "description": p.description, "kind": p.kind}
                           for n, p in PARAMETERS.items()},
            "presets": {name: finite({k: list(v) if isinstance(v, tuple) else v for k, v in vals.items()})
                        for name, vals in PRESETS.items()}}


def validate_job_spec(spec: dict) -> None:
    """Check a job's designs, parameters, bounds and resolution with the core before queueing it."""
    from .runner import _base_design, job_bounds

    resolve(spec.get("resolution", "standard"))
    if spec["kind"] == "evaluate_batch":
        for i, d in enumerate(spec["designs"]):
            build_model(d, ("body", "designs", i))
        return
    base = _base_design(spec)
    model = build_model(base, ("body",))
    b = job_bounds(spec)
    lo, hi = b["a"]
    if lo < model.a_min or hi > model.a_max:
        raise InvalidInput(("body", "bounds", "a"),
                           f"a: bounds [{lo}, {hi}] leave [a_min, a_max] = [{model.a_min}, {model.a_max}] m")
    if spec["kind"] == "optimize":
        from rpsp.optimize import DesignProblem

        from .runner import make_problem
        try:
            make_problem(DesignProblem, base, spec.get("resolution", "standard"), b, evaluate_fn=lambda p: [],
                         hv_ref=spec.get("hv_ref"))
        except ValueError as exc:
            raise InvalidInput(design_loc(exc, ("body",)), str(exc)) from exc
