"""What jobs over N design variables and k objectives return (issue 14): an ``optimize`` job that gives
``variables``, ``objectives``, ``spec`` or ``final_resolution``, and the ``sample`` job (Sobol/LHS points of
the variables, a reference set for scoring optimisers in N-D, as the 2-D sweep is). What their specs mean
(the problem, the validation, the sample points) is :mod:`rpsp_services.job_specs`'.

The problem is the core's :class:`rpsp.optimize.SpecProblem`; evaluations go through the service's cache
(:func:`rpsp_services.evaluation.evaluate_cached`) at the search's resolution, and the final front again at
``final_resolution`` (default ``"standard"``), so a front found at ``coarse`` carries ``standard`` numbers;
each result row reports both (``objectives``, final; ``objectives_search``). An optimize job without any of
those four fields is today's (a, α) job, untouched (:mod:`rpsp_services.job_specs`).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from rpsp.optimize import SpecProblem
from rpsp.pareto import hypervolume

from .job_specs import DEFAULT_FINAL_RESOLUTION, make_spec_problem, natural_hv_ref

#: least-violating designs reported when no design is feasible
N_CLOSEST = 10

# ---- results ------------------------------------------------------------------------------------------
def _public(row: dict) -> dict:
    """A result row of one design (no internal F/G)."""
    return {k: v for k, v in row.items() if k not in ("F", "G")}


def pareto_row(search: dict, final: dict | None) -> dict:
    """A front row: ``a``, ``alpha``, ``inv_volume``, ``gamma_pt`` (final resolution, the search's when the
    final has none), ``variables``, ``objectives`` (final), ``objectives_search``, ``feasible`` and
    ``reasons`` (final), ``feasible_search``."""
    fin = final or search
    row = {"a": search["a"], "alpha": search["alpha"],
           "inv_volume": fin["inv_volume"] if fin["inv_volume"] is not None else search["inv_volume"],
           "gamma_pt": fin["gamma_pt"] if fin["gamma_pt"] is not None else search["gamma_pt"],
           "variables": dict(search["variables"]), "objectives": dict(fin["objectives"]),
           "objectives_search": dict(search["objectives"]), "feasible": bool(fin["feasible"]),
           "feasible_search": bool(search["feasible"]), "reasons": list(fin["reasons"]),
           "meets_spec": fin.get("meets_spec")}
    src = fin if fin["inv_volume"] is not None else search  # the error bars of the numbers shown
    row.update({k: src.get(k) for k in ("volume_error", "gamma_pt_error", "tolerance_met")})
    return row


def _hv(rows: list[dict], ref) -> float | None:
    if ref is None:
        return None
    F = np.array([r["F"] for r in rows if r["feasible"]], dtype=float)
    return float(hypervolume(F, np.asarray(ref, float))) if len(F) else 0.0


def _closest(rows: list[dict]) -> tuple[list[dict], list[str]]:
    """The least-violating designs (when none is feasible) and their reasons, each once."""
    order = sorted(rows, key=lambda r: sum(max(g, 0.0) for g in r["G"]))[:N_CLOSEST]
    reasons: list[str] = []
    for r in order:
        for x in r["reasons"]:
            if x not in reasons:
                reasons.append(x)
    return [_public(r) for r in order], reasons[:20]


def spec_optimize_result(res, problem: SpecProblem, counts: dict, spec: dict,
                         final_rows: list[dict] | None) -> dict:
    """An N-variable optimize job's result: today's fields plus the variables, objectives, both
    resolutions and, when no design is feasible, the closest designs and why they fail."""
    X = np.asarray(res.X, dtype=float).reshape(-1, problem.n_var)
    search = problem.search_rows(X)
    final = final_rows if final_rows is not None else [None] * len(search)
    feas = [i for i, r in enumerate(search) if r["feasible"]]
    pareto = [pareto_row(search[i], final[i]) for i in feas]
    key_rows = [search[i] for i in feas]
    order = sorted(range(len(pareto)), key=lambda j: tuple(key_rows[j]["F"]))
    pareto = [pareto[j] for j in order]
    ref = problem.hv_ref
    final_feas = [final[i] for i in feas if final[i] is not None]
    out = {"kind": "optimize", "algorithm": spec["algorithm"], "pareto": pareto,
           "hypervolume": _hv(final_feas, ref) if final_rows is not None else _hv(key_rows, ref),
           "hypervolume_search": _hv(key_rows, ref),
           "hv_ref": natural_hv_ref(problem),
           "evaluations": int(res.evaluations), "iterations": int(getattr(res, "iterations", 0)),
           "cache_hits": counts["hits"], "cache_misses": counts["misses"],
           "history": [[int(e), None if h is None else float(h)] for e, h in getattr(res, "history", [])],
           "seed": int(spec.get("seed", 0)), "population": int(spec["population"]),
           "resolution": spec.get("resolution", "standard"),
           "final_resolution": spec.get("final_resolution") or DEFAULT_FINAL_RESOLUTION,
           "variable_names": list(problem.var_names), "objective_names": list(problem.objective_names),
           "objective_units": [o.unit for o in problem.objectives],
           "objective_directions": [o.direction for o in problem.objectives]}
    if not pareto:
        out["closest"], out["reasons"] = _closest(search)
    return out


# ---- sample jobs ----------------------------------------------------------------------------------------
def sample_rows(spec: dict, part: list[dict], evaluate_fn: Callable) -> list[dict]:
    """The rows of some of a sample job's designs (one SpecProblem row each, through ``evaluate_fn``)."""
    problem = make_spec_problem(spec, evaluate_fn=evaluate_fn)
    X = np.array([[d["variables"][n] for n in problem.var_names] for d in part], dtype=float)
    return problem.details(X)


def sample_result(rows: list[dict], spec: dict) -> dict:
    """A sample job's result: every row, the non-dominated feasible rows (``pareto``) and their hypervolume."""
    from rpsp.optimize.metrics import constrained_nondominated, total_violation

    problem = make_spec_problem(spec, evaluate_fn=lambda d, r: [])
    ok = [r for r in rows if not r.get("failed")]
    front: list[dict] = []
    if ok:
        F = np.array([r["F"] for r in ok], dtype=float)
        G = np.array([r["G"] for r in ok], dtype=float).reshape(len(ok), -1)
        idx = constrained_nondominated(F, total_violation(G))
        front = sorted((ok[i] for i in idx if ok[i]["feasible"]), key=lambda r: tuple(r["F"]))
    ref = problem.hv_ref
    out = {"kind": "sample", "pareto": [pareto_row(r, None) for r in front], "hypervolume": _hv(front, ref),
           "hv_ref": natural_hv_ref(problem),
           "evaluations": len(rows), "cache_hits": sum(1 for r in rows if r.get("cached")),
           "resolution": spec.get("resolution", "standard"), "method": spec.get("method", "sobol"),
           "n": int(spec["n"]), "seed": int(spec.get("seed", 0)),
           "variable_names": list(problem.var_names), "objective_names": list(problem.objective_names),
           "objective_units": [o.unit for o in problem.objectives],
           "objective_directions": [o.direction for o in problem.objectives],
           "samples": [_public(r) for r in rows], "failed": sum(1 for r in rows if r.get("failed"))}
    if not front and ok:
        out["closest"], out["reasons"] = _closest(ok)
    return out
