"""Job specifications: what the spec of a job (the API's job request, as JSON) means, for the runner, the
API's check before queueing and the CLI alike: its base design, its bounds, its design list (a sweep's grid
is :func:`rpsp.objectives.design_sweep.design_grid`'s), its hypervolume reference point and its optimiser
problem; and :func:`validate_job_spec`, the check with the core."""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from rpsp.design_space import DesignSpaceError
from rpsp.model import PRESETS
from rpsp.objectives.design_sweep import design_grid
from rpsp.optimize import DesignProblem, SpecProblem
from rpsp.optimize.sampling import sample_points

from .errors import InvalidInput
from .specs import build_model, design_loc, resolve

#: hypervolume reference point (1/V_T in 1/(m·rad³), Γ_pt) unless a job gives ``hv_ref``: beyond every
#: non-empty design of the default box (1/V_T ~ 7-100, Γ_pt ~ 1.5-13), fixed so fronts compare across jobs
DEFAULT_HV_REF = (200.0, 20.0)


def base_design(spec: dict) -> dict:
    """The design spec every design of the job shares but (a, alpha): preset, params, and the preset's
    (a, alpha), or an a inside the job's a range when params move it."""
    preset = spec.get("preset") or "default"
    p = PRESETS.get(preset, PRESETS["default"])
    params = spec.get("params") or {}
    lo, hi = params.get("a_min", p["a_min"]), params.get("a_max", p["a_max"])
    a = p["a"]
    try:
        if not (float(lo) <= a <= float(hi)):  # params moved the a range: any design inside it
            a = 0.5 * (float(lo) + float(hi))
    except (TypeError, ValueError):
        pass  # the core names the bad a_min/a_max
    return {"a": a, "alpha": p["alpha"], "preset": preset, "params": params}


def job_bounds(spec: dict) -> dict:
    """``{"a": [lo, hi], "alpha": [lo, hi]}``: the model's [a_min, a_max] and [0, pi/2] unless the spec's
    ``bounds`` say otherwise."""
    model = build_model(base_design(spec), ("body",))
    b = {"a": [float(model.a_min), float(model.a_max)], "alpha": [0.0, math.pi / 2]}
    b.update({k: [float(v[0]), float(v[1])] for k, v in (spec.get("bounds") or {}).items() if v is not None})
    return b


def sweep_designs(spec: dict) -> list[dict]:
    """The sweep's grid, a-major: ``n_a`` values of a times ``n_alpha`` values of alpha, bounds inclusive
    (:func:`rpsp.objectives.design_sweep.design_grid`, the core sweep's grid)."""
    b = job_bounds(spec)
    base = base_design(spec)
    a_vals, al_vals = design_grid(int(spec["n_a"]), int(spec["n_alpha"]), (b["a"], b["alpha"]))
    return [dict(base, a=float(a), alpha=float(al)) for a in a_vals for al in al_vals]


def job_designs(spec: dict) -> list[dict]:
    """The design specs of a sweep or evaluate_batch job, in the order of its result rows."""
    if spec["kind"] == "sweep":
        return sweep_designs(spec)
    if spec["kind"] == "evaluate_batch":
        return [{"a": d["a"], "alpha": d["alpha"], "preset": d.get("preset") or "default",
                 "params": d.get("params") or {}} for d in spec["designs"]]
    if spec["kind"] == "sample":
        return sample_designs(spec)
    raise ValueError(f"kind: {spec['kind']!r} has no design list")


def hv_reference(spec: dict) -> np.ndarray:
    """The job's hypervolume reference point (``spec["hv_ref"]`` or :data:`DEFAULT_HV_REF`)."""
    return np.asarray(spec.get("hv_ref") or DEFAULT_HV_REF, dtype=float)


def make_problem(spec: dict, evaluate_fn: Callable[[list], list] | None = None,
                 processes: int | None = None) -> DesignProblem:
    """The optimize job's :class:`rpsp.optimize.DesignProblem`: its base design, resolution, bounds and
    hypervolume reference; designs evaluated by ``evaluate_fn`` (the runner's, through the cache) or by
    the core in ``processes`` processes (the CLI). (A job with variables/objectives/spec/final_resolution
    is an N-variable job: :func:`rpsp_services.design_jobs.make_spec_problem`.)"""
    base = base_design(spec)
    return DesignProblem(preset=base["preset"], params=base["params"] or None,
                         resolution=spec.get("resolution", "standard"),
                         bounds={k: tuple(v) for k, v in job_bounds(spec).items()}, evaluate_fn=evaluate_fn,
                         processes=processes, hv_ref=tuple(float(x) for x in hv_reference(spec)))


def validate_job_spec(spec: dict) -> None:
    """Check a job's designs, parameters, bounds and resolution with the core before queueing it (an
    N-variable optimize or a sample job also its variables, objectives, spec: 422 naming the field)."""
    resolve(spec.get("resolution", "standard"))
    if spec["kind"] == "evaluate_batch":
        for i, d in enumerate(spec["designs"]):
            build_model(d, ("body", "designs", i))
        return
    model = build_model(base_design(spec), ("body",))
    b = job_bounds(spec)
    lo, hi = b["a"]
    if lo < model.a_min or hi > model.a_max:
        raise InvalidInput(("body", "bounds", "a"),
                           f"a: bounds [{lo}, {hi}] leave [a_min, a_max] = [{model.a_min}, {model.a_max}] m")
    if spec["kind"] in ("optimize", "sample") and is_spec_job(spec):
        validate_spec_job(spec)
        return
    ref = spec.get("hv_ref")
    if ref is not None and (len(ref) != 2 or not all(float(v) > 0 for v in ref)):
        raise InvalidInput(("body", "hv_ref"), f"hv_ref: must be [1/V_T, Γ_pt], 2 positive values, got {list(ref)}")
    if spec["kind"] == "optimize":
        try:
            make_problem(spec, evaluate_fn=lambda p: [])
        except ValueError as exc:
            raise InvalidInput(design_loc(exc, ("body",)), str(exc)) from exc


# ---- N design variables, k objectives, a spec (issue 14) ------------------------------------------
#: the fields that make an optimize job an N-variable job
SPEC_FIELDS = ("variables", "objectives", "spec", "final_resolution")
DEFAULT_FINAL_RESOLUTION = "standard"


def is_spec_job(spec: dict) -> bool:
    """An optimize job with variables/objectives/spec/final_resolution, or a sample job."""
    return spec.get("kind") == "sample" or any(spec.get(k) is not None for k in SPEC_FIELDS)


def _variables(spec: dict) -> dict:
    if spec.get("variables"):
        return {k: tuple(v) for k, v in spec["variables"].items()}
    b = job_bounds(spec)
    return {"a": tuple(b["a"]), "alpha": tuple(b["alpha"])}


def make_spec_problem(spec: dict, evaluate_fn: Callable | None = None,
                      processes: int | None = None) -> SpecProblem:
    """The job's :class:`rpsp.optimize.SpecProblem` (``DesignSpaceError``/``ValueError`` on bad input);
    designs evaluated by ``evaluate_fn`` (the runner's, through the cache) or by the core in ``processes``
    processes (the CLI)."""
    base = base_design(spec)
    problem = SpecProblem(variables=_variables(spec), objectives=spec.get("objectives"), spec=spec.get("spec"),
                          base=base, resolution=spec.get("resolution", "standard"), evaluate_fn=evaluate_fn,
                          processes=processes)
    ref = spec.get("hv_ref")
    if ref is not None and len(ref) == problem.n_obj:  # the job's is in each objective's own sense
        problem.hv_ref = np.array([o.sign * float(v) + 0.0 for o, v in zip(problem.objectives, ref)])
    return problem


def natural_hv_ref(problem: SpecProblem) -> list[float] | None:
    """The problem's (internal, minimised) reference point in each objective's own sense."""
    if problem.hv_ref is None:
        return None
    return [o.sign * float(v) + 0.0 for o, v in zip(problem.objectives, np.asarray(problem.hv_ref).ravel())]


def _loc_of(exc: ValueError) -> tuple:
    if isinstance(exc, DesignSpaceError):
        return ("body",) + exc.field
    head = str(exc).split(":", 1)[0].strip()
    if head.startswith("spec.") or head == "spec":  # rpsp.spec names the field path
        parts = []
        for p in head.split("."):
            if "[" in p:
                name, idx = p.split("[", 1)
                parts += [name, int(idx.rstrip("]"))] if idx.rstrip("]").isdigit() else [p]
            else:
                parts.append(p)
        return ("body",) + tuple(parts)
    return ("body",)


def validate_spec_job(spec: dict) -> None:
    """422 (``InvalidInput``) naming the field: unknown variable/objective names, bad bounds, k < 2, a bad
    spec, an hv_ref of the wrong length, a bad final_resolution."""
    if spec.get("final_resolution") is not None:
        resolve(spec["final_resolution"], ("body", "final_resolution"))
    objectives = spec.get("objectives")
    if objectives is not None and len(objectives) < 2:
        raise InvalidInput(("body", "objectives"), f"objectives: give at least 2 objectives, got {len(objectives)}")
    try:
        problem = make_spec_problem(spec, evaluate_fn=lambda d, r: [])
    except ValueError as exc:
        raise InvalidInput(_loc_of(exc), str(exc)) from exc
    if spec.get("hv_ref") is not None and len(spec["hv_ref"]) != problem.n_obj:
        raise InvalidInput(("body", "hv_ref"), f"hv_ref: must have one value per objective ({problem.n_obj}: "
                                               f"{problem.objective_names}), got {len(spec['hv_ref'])}")


def sample_designs(spec: dict) -> list[dict]:
    """The sample job's points as design specs (``{"a", "alpha", "preset", "params", "variables"}``), in the
    order of its result rows (seeded: the same job gives the same points)."""
    problem = make_spec_problem(spec, evaluate_fn=lambda d, r: [])
    X = sample_points(problem.xl, problem.xu, int(spec["n"]), spec.get("method", "sobol"), int(spec.get("seed", 0)))
    base = base_design(spec)
    out = []
    for x in X:
        values = {n: float(v) for n, v in zip(problem.var_names, x)}
        params = dict(base["params"], **{n: v for n, v in values.items() if n not in ("a", "alpha")})
        out.append({"a": values.get("a", base["a"]), "alpha": values.get("alpha", base["alpha"]),
                    "preset": base["preset"], "params": params, "variables": values})
    return out
