"""The paper's design problem (eq. 94): minimise ``[1/V_T, Gamma_pt]`` over ``x = (a, alpha)``.

``G = [infeasibility]`` (feasible when <= 0): ``DesignEvaluation.infeasibility`` is 0 for a non-empty
workspace and grows with the distance from feasibility. A design with an empty workspace gets the finite
placeholder objectives :data:`EMPTY_OBJECTIVES` (never inf/NaN) and ``G = infeasibility > 0``; with
constrained dominance the placeholder never competes with a feasible design.

Evaluations go through ``evaluate_fn(list of (a, alpha)) -> list of DesignEvaluation`` when given (the
service routes them through its cache); otherwise ``rpsp.model.make_model`` +
``rpsp.objectives.evaluate_design`` run in-process, or in a ``ProcessPoolExecutor`` of ``processes``
workers (chunked, one chunk per worker) when ``processes > 1``.
"""

from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .base import PoolOwner, Problem

__all__ = ["DesignProblem", "DEFAULT_BOUNDS", "EMPTY_OBJECTIVES"]

DEFAULT_BOUNDS = {"a": (0.45, 1.5), "alpha": (0.0, math.pi / 2)}
#: objectives given to designs with an empty workspace (finite, far worse than any real design)
EMPTY_OBJECTIVES = (1e12, 1e12)
VAR_NAMES = ("a", "alpha")


def _field(ev: Any, name: str):
    return ev[name] if isinstance(ev, Mapping) else getattr(ev, name)


def _optional(ev: Any, name: str):
    return ev.get(name) if isinstance(ev, Mapping) else getattr(ev, name, None)


#: what :attr:`DesignProblem.errors` keeps of each evaluated design (the objectives' error bars)
ERROR_FIELDS = ("volume_error", "gamma_pt_error", "tolerance_met")


def _evaluate_designs(preset: str, params: Mapping[str, Any] | None, resolution: Any,
                      designs: Sequence[tuple[float, float]]) -> list:
    """Evaluate designs in this process (also the process-pool worker; module level so it pickles)."""
    from rpsp.model import make_model
    from rpsp.objectives import evaluate_design

    return [evaluate_design(make_model(float(a), float(al), preset, params), resolution) for a, al in designs]


class DesignProblem(PoolOwner, Problem):
    """Minimise ``[inv_volume, gamma_pt]`` over ``(a [m], alpha [rad])`` subject to ``infeasibility <= 0``.

    Shapes: X ``(N, 2)`` -> F ``(N, 2)``, G ``(N, 1)``. ``bounds`` maps "a"/"alpha" to (low, high); they
    must lie in the physical range (a in [a_min, a_max] of the preset/params, alpha in [0, pi/2]), else
    ``ValueError("bounds: ...")``. ``hv_ref`` (optional) is the reference point for progress
    hypervolumes. Use as a context manager (or call :meth:`close`) to shut the process pool down.
    """

    def __init__(self, preset: str = "default", params: Mapping[str, Any] | None = None,
                 resolution: Any = "coarse", bounds: Mapping[str, Sequence[float]] | None = None,
                 evaluate_fn: Callable[[list], list] | None = None, processes: int | None = None,
                 hv_ref=None):
        self.preset = preset
        self.params = dict(params or {})
        self.resolution = resolution
        self.evaluate_fn = evaluate_fn
        #: ``{(a, alpha): {"volume_error", "gamma_pt_error", "tolerance_met"}}`` of every non-empty design
        #: evaluated so far (the front's error bars, without evaluating it again)
        self.errors: dict[tuple[float, float], dict] = {}
        self._set_processes(processes)
        bounds = dict(DEFAULT_BOUNDS if bounds is None else bounds)
        unknown = sorted(set(bounds) - set(VAR_NAMES))
        if unknown:
            raise ValueError(f"bounds: unknown design variable(s) {unknown}; expected 'a' and 'alpha'")
        full = {**DEFAULT_BOUNDS, **bounds}
        xl, xu = [], []
        for name in VAR_NAMES:
            pair = full[name]
            if len(pair) != 2:
                raise ValueError(f"bounds: {name!r} must be a (low, high) pair, got {pair!r}")
            xl.append(float(pair[0]))
            xu.append(float(pair[1]))
        a_min, a_max = self._physical_a_range()
        super().__init__(2, 2, xl, xu, n_constr=1, physical_xl=[a_min, 0.0], physical_xu=[a_max, math.pi / 2],
                         var_names=VAR_NAMES, hv_ref=hv_ref)

    def _physical_a_range(self) -> tuple[float, float]:
        from rpsp.model import make_model

        model = make_model(None, None, self.preset, self.params)  # validates preset and params too
        return float(model.a_min), float(model.a_max)

    # -- evaluation ----------------------------------------------------------------------------------
    def evaluate_designs(self, designs: list[tuple[float, float]]) -> list:
        """``[(a, alpha), ...]`` -> list of DesignEvaluation (through ``evaluate_fn`` or the pool)."""
        if self.evaluate_fn is not None:
            out = list(self.evaluate_fn(designs))
        elif self.processes > 1 and len(designs) > 1:
            if self._pool is None:
                self._pool = ProcessPoolExecutor(max_workers=self.processes)
            n_chunks = min(self.processes, len(designs))
            chunks = [list(c) for c in np.array_split(np.asarray(designs, dtype=float), n_chunks)]
            futures = [self._pool.submit(_evaluate_designs, self.preset, self.params, self.resolution, c)
                       for c in chunks]
            out = [ev for f in futures for ev in f.result()]
        else:
            out = _evaluate_designs(self.preset, self.params, self.resolution, designs)
        if len(out) != len(designs):
            raise ValueError(f"evaluate_fn must return one evaluation per design: got {len(out)} for {len(designs)}")
        return out

    def _evaluate(self, X):
        designs = [(float(a), float(al)) for a, al in X]
        evs = self.evaluate_designs(designs)
        F = np.empty((len(X), 2))
        G = np.empty((len(X), 1))
        for i, ev in enumerate(evs):
            infeas = float(_field(ev, "infeasibility"))
            if not math.isfinite(infeas) or infeas < 0:
                raise ValueError(f"design {designs[i]}: infeasibility must be finite and >= 0, got {infeas}")
            if bool(_field(ev, "empty")):
                if infeas <= 0:
                    raise ValueError(f"design {designs[i]}: empty workspace but infeasibility = {infeas} "
                                     "(the contract requires > 0)")
                F[i] = EMPTY_OBJECTIVES
            else:
                f = (float(_field(ev, "inv_volume")), float(_field(ev, "gamma_pt")))
                if not all(math.isfinite(v) for v in f):
                    raise ValueError(f"design {designs[i]}: non-empty workspace with non-finite objectives {f}")
                F[i] = f
                self.errors[designs[i]] = {k: _optional(ev, k) for k in ERROR_FIELDS}
            G[i, 0] = infeas
        return F, G

