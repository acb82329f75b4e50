"""What jobs return: a row per design (:func:`design_row`, :func:`failed_row`), the Pareto front and
hypervolume of a set of rows (:func:`pareto_of`, through :mod:`rpsp.pareto`), and an optimize job's result
(:func:`optimize_result`)."""

from __future__ import annotations

import math

import numpy as np

from rpsp.pareto import hypervolume, nondominated

#: the objectives of a row, both minimised: 1/V_T (1/(m·rad³)) and Γ_pt (W)
OBJECTIVES = ("inv_volume", "gamma_pt")
#: the fields of a design's evaluation a job's row keeps
ROW_FIELDS = ("a", "alpha", "inv_volume", "gamma_pt", "volume", "n_feasible", "kci_max", "empty",
              "empty_reason", "infeasibility", "cached", "volume_error", "gamma_pt_error", "volume_rel_error",
              "gamma_pt_rel_error", "tolerance", "tolerance_met")
#: a front entry's estimated errors (one σ, absolute: m·rad³ and W), copied from its row when present
FRONT_ERRORS = ("volume_error", "gamma_pt_error", "tolerance_met")


def design_row(v: dict) -> dict:
    """A job's row of one design's evaluation (a JSON dict of the core's ``DesignEvaluation`` plus the
    service's ``cached``): the :data:`ROW_FIELDS` it has."""
    return {k: v.get(k) for k in ROW_FIELDS if k in v}


def failed_row(d: dict, reason: str) -> dict:
    """The row of a design that could not be evaluated: no objectives (never on a front), the reason."""
    return {"a": float(d["a"]), "alpha": float(d["alpha"]), "inv_volume": None, "gamma_pt": None,
            "empty": None, "failed": True, "error": reason, "cached": False}


def objectives_of(v: dict) -> list[float] | None:
    """(inv_volume, gamma_pt) of a non-empty design, else None."""
    if v.get("empty"):
        return None
    f = [v.get(k) for k in OBJECTIVES]
    if any(x is None or not math.isfinite(x) for x in f):
        return None
    return [float(x) for x in f]


def pareto_of(rows: list[dict], ref=None) -> tuple[list[dict], float | None, list | None]:
    """Non-dominated rows (objectives minimised, empty workspaces excluded) sorted by (1/V_T, Γ_pt), their
    hypervolume up to ``ref`` (None without ``ref``) and ``ref`` as a list."""
    feas = [(r, f) for r in rows if (f := objectives_of(r)) is not None]
    if not feas:
        return [], 0.0, None if ref is None else [float(x) for x in ref]
    F = np.array([f for _, f in feas])
    idx = np.asarray(nondominated(F), dtype=int)
    front = sorted((feas[i][0] for i in idx), key=lambda r: (r["inv_volume"], r["gamma_pt"]))
    hv = float(hypervolume(F[idx], ref)) if ref is not None else None
    pareto = [{"a": r["a"], "alpha": r["alpha"], "inv_volume": r["inv_volume"], "gamma_pt": r["gamma_pt"],
               **{k: r[k] for k in FRONT_ERRORS if k in r}} for r in front]
    return pareto, hv, None if ref is None else [float(x) for x in ref]


def optimize_result(res, problem, counts: dict, spec: dict) -> dict:
    """An optimize job's result from the optimiser's ``OptResult`` ``res`` on ``problem``; ``counts``: the
    cache's ``{"hits", "misses"}``."""
    X = np.asarray(res.X, dtype=float).reshape(-1, 2)
    F = np.asarray(res.F, dtype=float).reshape(len(X), -1)
    feas = np.asarray(res.feasible if getattr(res, "feasible", None) is not None else np.ones(len(X), bool))
    errors = getattr(problem, "errors", {})  # each front design's error bars, kept as it was evaluated
    pareto = [{"a": float(x[0]), "alpha": float(x[1]), "inv_volume": float(f[0]), "gamma_pt": float(f[1]),
               **errors.get((float(x[0]), float(x[1])), {})}
              for x, f, ok in zip(X, F, feas) if ok]
    pareto.sort(key=lambda r: (r["inv_volume"], r["gamma_pt"]))
    ref = getattr(problem, "hv_ref", None)
    hv = float(hypervolume(F[feas], ref)) if ref is not None and feas.any() else (0.0 if ref is not None else None)
    return {"kind": "optimize", "algorithm": spec["algorithm"], "pareto": pareto, "hypervolume": hv,
            "hv_ref": None if ref is None else [float(x) for x in np.asarray(ref).ravel()],
            "evaluations": int(res.evaluations), "iterations": int(getattr(res, "iterations", 0)),
            "cache_hits": counts["hits"], "cache_misses": counts["misses"],
            "history": [[int(e), None if h is None else float(h)] for e, h in getattr(res, "history", [])],
            "seed": int(spec.get("seed", 0)), "population": int(spec["population"]),
            "resolution": spec.get("resolution", "standard")}
