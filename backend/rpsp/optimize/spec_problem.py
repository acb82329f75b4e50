"""Design to a specification: N design variables, k objectives, the constraints of a spec (issue 14).

``SpecProblem(variables, objectives, spec, base, resolution, ...)``: x = the variables' values (in the
registry's order, :data:`rpsp.design_space.VARIABLE_NAMES`), F = the objectives (minimised; a maximised
one as its negative), G = ``[workspace]`` or ``[workspace, spec]``:

* ``workspace``: the evaluation's ``infeasibility`` (0 for a non-empty workspace, > 0 for an empty one), or
  ``INVALID_MODEL_VIOLATION`` + the graded pair excess for a combination the model refuses
  (``s_min >= s_max``, ...; an infeasible design with the model's reason, not an exception);
* ``spec`` (when a spec is given): 0 when :func:`rpsp.spec.check_design` says ``meets_spec``; else the
  envelope's shortfall ``max(-margin, 0)`` plus the largest relative excess over an actuator limit
  (peak |F_i|/force_max − 1, peak |ṡ_i|/speed_max − 1, peak leg power/power_max − 1), or 1.0 when the check fails for another reason (a
  path violation, a singular instant) or cannot run.

Objectives that a design does not have (an empty workspace has no V_T or Γ_pt; an invalid model has no
dynamics) get the finite placeholder :data:`PLACEHOLDER` (never inf/NaN); such a design is infeasible,
so under constrained dominance the placeholder never competes with a feasible design.

The special case ``variables = {"a", "alpha"}``, ``objectives = ["inv_volume", "gamma_pt"]``, no spec is
the paper's problem: F and G are exactly :class:`rpsp.optimize.DesignProblem`'s (same bounds, same
placeholders ``EMPTY_OBJECTIVES``), so a seeded optimiser finds the same front.

Evaluations go through ``evaluate_fn(designs, resolution) -> evaluations`` when given (the service
routes them through its cache; ``designs`` are ``{"a", "alpha", "preset", "params"}`` dicts, an
evaluation is a ``DesignEvaluation`` or its dict), else through the core in this process or a
``ProcessPoolExecutor`` of ``processes`` workers. The spec check (cheap next to the workspace) runs here.
"""

from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .base import PoolOwner, Problem
from .design import DEFAULT_BOUNDS, EMPTY_OBJECTIVES

__all__ = ["SpecProblem", "PLACEHOLDER", "DEFAULT_OBJECTIVES", "EVALUATION_FIELDS"]

#: internal objective value of a design that lacks that objective (finite, far worse than any real one)
PLACEHOLDER = EMPTY_OBJECTIVES[0]
DEFAULT_OBJECTIVES = ("inv_volume", "gamma_pt")
#: the fields of a design's evaluation a row keeps
EVALUATION_FIELDS = ("inv_volume", "gamma_pt", "volume", "n_feasible", "kci_max", "empty", "empty_reason",
                     "infeasibility", "volume_error", "gamma_pt_error", "tolerance_met")
#: default hypervolume reference of the objectives that have one independent of the job
_HV_REF = {"inv_volume": 200.0, "gamma_pt": 20.0, "margin": 0.0}


def _field(ev: Any, name: str):
    if isinstance(ev, Mapping):
        return ev.get(name)
    return getattr(ev, name, None)


def _num(v) -> float | None:
    if v is None:
        return None
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def _spec_of(spec):
    """A core Spec of ``spec`` (None, a Spec or its dict)."""
    if spec is None:
        return None
    if isinstance(spec, Mapping):
        from rpsp.spec import Spec

        return Spec.from_dict(dict(spec))
    return spec


def _has(spec, part: str) -> bool:
    if spec is None:
        return False
    v = getattr(spec, part, None)
    return bool(v) if part == "duty_cycles" else v is not None


def _limit(spec, name: str) -> float | None:
    lim = getattr(spec, "limits", None)
    if lim is None:
        return None
    v = lim.get(name) if isinstance(lim, Mapping) else getattr(lim, name, None)
    return _num(v)


def _seq(v) -> list:
    return [] if v is None else list(np.asarray(v, dtype=float).reshape(-1))


def _check_summary(spec, model) -> dict:
    """Run the spec check of ``model``: its force/power peaks, margin, verdict, reasons, graded violation."""
    from rpsp.spec import check_design

    chk = check_design(model, spec)
    env = getattr(chk, "envelope", None)
    margin = _num(getattr(env, "margin", None)) if env is not None else None
    dcs = list(getattr(chk, "duty_cycles", None) or [])
    forces = [abs(float(f)) for dc in dcs for f in _seq(getattr(dc, "force_peak", None))]
    speeds = [abs(float(s)) for dc in dcs for s in _seq(getattr(dc, "speed_peak", None))]
    powers = [float(getattr(dc, "power_peak")) for dc in dcs if getattr(dc, "power_peak", None) is not None]
    leg_powers = [abs(float(p)) for dc in dcs for p in _seq(getattr(dc, "leg_power_peak", None))]
    force_peak = max(forces) if forces and all(math.isfinite(f) for f in forces) else None
    power_peak = max(powers) if powers and all(math.isfinite(p) for p in powers) else None
    meets = bool(getattr(chk, "meets_spec", False))
    reasons = [str(r) for r in (getattr(chk, "reasons", None) or [])]
    if meets:
        violation = 0.0
    else:
        v = max(-margin, 0.0) if margin is not None else 0.0
        excess = [value / lim - 1.0
                  for value, lim in ((force_peak, _limit(spec, "force_max")),
                                     (max(speeds) if speeds else None, _limit(spec, "speed_max")),
                                     (max(leg_powers) if leg_powers else None, _limit(spec, "power_max")))
                  if value is not None and lim is not None and lim > 0]
        v += max(max(excess), 0.0) if excess else 0.0
        # not met for a reason the graded parts do not see (a path violation, a singular instant): 1.0
        violation = v if v > 0 else 1.0
    return {"margin": margin, "force_peak": force_peak, "power_peak": power_peak, "meets_spec": meets,
            "reasons": reasons, "violation": float(violation)}


def _evaluate_local(designs: list[dict], resolution: Any) -> list:
    """Evaluate design specs with the core in this process (also the process-pool worker)."""
    from rpsp.model import make_model
    from rpsp.objectives import evaluate_design

    return [evaluate_design(make_model(d["a"], d["alpha"], d.get("preset") or "default", d.get("params") or None),
                            resolution) for d in designs]


class SpecProblem(PoolOwner, Problem):
    """Minimise the ``objectives`` over the ``variables`` of a base design, subject to a non-empty
    workspace and (when given) the ``spec``.

    ``variables``: ``{name: (lo, hi)}`` (default ``{"a": (0.45, 1.5), "alpha": (0, π/2)}`` as
    DesignProblem); ``objectives``: names of :data:`rpsp.design_space.OBJECTIVES` (default
    ``["inv_volume", "gamma_pt"]``); ``spec``: a :class:`rpsp.spec.Spec` or its dict (optional);
    ``preset``/``params`` or ``base`` (a design dict): the values of every parameter that is not a
    variable; ``resolution``: the workspace grid of the search. ``hv_ref`` defaults to
    :meth:`default_hv_ref` (None when an objective has no default). Bad variables/objectives raise
    :class:`rpsp.design_space.DesignSpaceError` (a ValueError with its ``field``).
    """

    def __init__(self, variables: Mapping[str, Sequence[float]] | None = None,
                 objectives: Sequence[str] | None = None, spec=None, preset: str = "default",
                 params: Mapping[str, Any] | None = None, base: Mapping[str, Any] | None = None,
                 resolution: Any = "coarse", evaluate_fn: Callable[[list, Any], list] | None = None,
                 processes: int | None = None, hv_ref=None):
        from rpsp.design_space import check_objectives, make_variables
        from rpsp.model import make_model

        if base is None:
            base = {"a": None, "alpha": None, "preset": preset, "params": dict(params or {})}
        self.base = {"a": base.get("a"), "alpha": base.get("alpha"), "preset": base.get("preset") or "default",
                     "params": dict(base.get("params") or {})}
        base_model = make_model(self.base["a"], self.base["alpha"], self.base["preset"], self.base["params"] or None)
        if self.base["a"] is None:
            self.base["a"] = float(base_model.a)
        if self.base["alpha"] is None:
            self.base["alpha"] = float(base_model.alpha)
        self.base_model = base_model
        self.variables = make_variables(dict(DEFAULT_BOUNDS if variables is None else variables), base_model)
        self.spec = _spec_of(spec)
        self.objectives = check_objectives(list(DEFAULT_OBJECTIVES if objectives is None else objectives),
                                           _has(self.spec, "duty_cycles"), _has(self.spec, "envelope"))
        self.objective_names = [o.name for o in self.objectives]
        self.constraint_names = ["workspace"] + (["spec"] if self.spec is not None else [])
        self.resolution = resolution
        self.evaluate_fn = evaluate_fn
        self._set_processes(processes)
        self._memo: dict[bytes, dict] = {}
        names = [v.name for v in self.variables]
        if hv_ref is None:
            hv_ref = self.default_hv_ref()
        super().__init__(len(names), len(self.objectives), [v.lo for v in self.variables],
                         [v.hi for v in self.variables], n_constr=len(self.constraint_names), var_names=names,
                         hv_ref=hv_ref)

    # -- reference point -------------------------------------------------------------------------------
    def default_hv_ref(self) -> list[float] | None:
        """A hypervolume reference point (internal, minimised) that does not depend on the designs found:
        1/V_T 200, Γ_pt 20 (the 2-D jobs' [200, 20]), margin 0 (only contained designs count),
        stroke_range the widest the variables allow, force_peak/power_peak the spec's force_max/power_max.
        None when an objective has none of these (give ``hv_ref`` then)."""
        ref = []
        for o in self.objectives:
            if o.name in _HV_REF:
                ref.append(o.sign * _HV_REF[o.name] + 0.0)
            elif o.name == "stroke_range":
                b = {v.name: (v.lo, v.hi) for v in self.variables}
                s_max = b.get("s_max", (None, self.base_model.s_max))[1]
                s_min = b.get("s_min", (self.base_model.s_min, None))[0]
                ref.append(float(s_max - s_min) * 1.001 if s_max > s_min else 1.0)
            elif o.name == "force_peak" and _limit(self.spec, "force_max") is not None:
                ref.append(_limit(self.spec, "force_max"))
            elif o.name == "power_peak" and _limit(self.spec, "power_max") is not None:
                ref.append(_limit(self.spec, "power_max"))
            else:
                return None
        return ref

    # -- evaluation ------------------------------------------------------------------------------------
    def _evaluations(self, designs: list[dict], resolution) -> list:
        if not designs:
            return []
        if self.evaluate_fn is not None:
            out = list(self.evaluate_fn(designs, resolution))
        elif self.processes > 1 and len(designs) > 1:
            if self._pool is None:
                self._pool = ProcessPoolExecutor(max_workers=self.processes)
            k = min(self.processes, len(designs))
            parts = [designs[i::k] for i in range(k)]
            results = [f.result() for f in [self._pool.submit(_evaluate_local, p, resolution) for p in parts]]
            out = [None] * len(designs)
            for i, r in enumerate(results):
                out[i::k] = r
        else:
            out = _evaluate_local(designs, resolution)
        if len(out) != len(designs):
            raise ValueError(f"evaluate_fn must return one evaluation per design: got {len(out)} for {len(designs)}")
        return out

    def details(self, X, resolution=None) -> list[dict]:
        """One JSON-ready row per design of X ``(N, n_var)`` at ``resolution`` (default: the search's):
        ``variables``, ``a``, ``alpha``, ``objectives`` (natural units and sign; None when the design has
        none), ``F``/``G`` (internal), ``feasible``, ``reasons``, the evaluation's fields and the check's
        ``meets_spec``."""
        from rpsp.design_space import design_of

        res = self.resolution if resolution is None else resolution
        X = np.asarray(X, dtype=float).reshape(-1, self.n_var)
        names = self.var_names
        built = [design_of(self.base, names, x) for x in X]
        valid = [i for i, b in enumerate(built) if b[1] is not None]
        evs = self._evaluations([built[i][0] for i in valid], res)
        ev_of = dict(zip(valid, evs))
        rows = []
        for i, (x, (design, model, invalid, viol)) in enumerate(zip(X, built)):
            rows.append(self._row(x, design, model, invalid, viol, ev_of.get(i)))
        return rows

    def _row(self, x, design, model, invalid, viol, ev) -> dict:
        reasons: list[str] = []
        evaluation = {k: None for k in EVALUATION_FIELDS}
        chk = None
        G = []
        if model is None:
            reasons.append(invalid)
            G.append(viol)
            if self.spec is not None:
                G.append(1.0)
        else:
            for k in EVALUATION_FIELDS:
                evaluation[k] = _field(ev, k)
            infeas = float(_field(ev, "infeasibility"))
            if not math.isfinite(infeas) or infeas < 0:
                raise ValueError(f"design {design}: infeasibility must be finite and >= 0, got {infeas}")
            if bool(_field(ev, "empty")):
                if infeas <= 0:
                    raise ValueError(f"design {design}: empty workspace but infeasibility = {infeas}")
                reasons.append(f"empty workspace: {_field(ev, 'empty_reason')}")
            G.append(infeas)
            if self.spec is not None:
                try:
                    chk = _check_summary(self.spec, model)
                except ValueError as exc:
                    chk = {"margin": None, "force_peak": None, "power_peak": None, "meets_spec": False,
                           "reasons": [f"spec check failed: {exc}"], "violation": 1.0}
                reasons += chk["reasons"]
                G.append(chk["violation"])
        values = self._values(design, model, ev, chk)
        F = []
        for o in self.objectives:
            v = values[o.name]
            F.append(PLACEHOLDER if v is None else o.internal(v))
        if all(g <= 0 for g in G):
            missing = [o.name for o in self.objectives if values[o.name] is None]
            if missing:  # e.g. a force that is not finite: not a design to offer
                reasons.append(f"objective(s) {missing} undefined")
                if len(G) > 1:
                    G[1] = 1.0
                else:
                    G[0] = 1.0
        feasible = all(g <= 0 for g in G)
        return {"variables": {n: float(v) for n, v in zip(self.var_names, x)},
                "a": float(design["a"]), "alpha": float(design["alpha"]),
                "objectives": {o.name: values[o.name] for o in self.objectives},
                "F": [float(f) for f in F], "G": [float(g) for g in G], "feasible": bool(feasible),
                "reasons": reasons, **{k: evaluation[k] for k in EVALUATION_FIELDS},
                "meets_spec": None if chk is None else bool(chk["meets_spec"]),
                "cached": bool(_field(ev, "cached")) if ev is not None and _field(ev, "cached") is not None else None}

    def _values(self, design, model, ev, chk) -> dict:
        params = design["params"]
        s_max = params.get("s_max", self.base_model.s_max)
        s_min = params.get("s_min", self.base_model.s_min)
        out = {"stroke_range": float(s_max) - float(s_min)}
        empty = ev is None or bool(_field(ev, "empty"))
        out["inv_volume"] = None if empty else _num(_field(ev, "inv_volume"))
        out["gamma_pt"] = None if empty else _num(_field(ev, "gamma_pt"))
        out["force_peak"] = None if chk is None else chk["force_peak"]
        out["power_peak"] = None if chk is None else chk["power_peak"]
        out["margin"] = None if chk is None else chk["margin"]
        return out

    def _evaluate(self, X):
        rows = self.details(X)
        for x, r in zip(X, rows):
            if len(self._memo) < 200_000:
                self._memo[np.asarray(x, dtype=float).tobytes()] = r
        F = np.array([r["F"] for r in rows], dtype=float).reshape(len(X), self.n_obj)
        G = np.array([r["G"] for r in rows], dtype=float).reshape(len(X), self.n_constr)
        return F, G

    def search_rows(self, X) -> list[dict]:
        """The rows of designs X as the search evaluated them (from its memo; evaluated again when absent)."""
        X = np.asarray(X, dtype=float).reshape(-1, self.n_var)
        missing = [i for i, x in enumerate(X) if x.tobytes() not in self._memo]
        fresh = dict(zip(missing, self.details(X[missing]))) if missing else {}
        return [fresh[i] if i in fresh else self._memo[x.tobytes()] for i, x in enumerate(X)]

    def __getstate__(self):
        state = super().__getstate__()
        state["_memo"] = {}
        return state
