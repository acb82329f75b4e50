"""Problem interface, termination, result and the common optimisation loop.

A problem is vectorised (pymoo style): ``evaluate(X) -> (F, G)`` with X ``(N, n_var)``, F ``(N, n_obj)``
and G ``(N, n_constr)``; a point is feasible when every ``G <= 0``. Any object with ``n_var``, ``n_obj``,
``xl``, ``xu``, ``evaluate`` (and optionally ``n_constr``, ``physical_xl``/``physical_xu``, ``var_names``,
``hv_ref``) works; subclassing :class:`Problem` adds the shape checks.

Every algorithm evaluates exactly ``population`` points at initialisation and per iteration, so a budget
of ``max_evaluations`` becomes ``(max_evaluations - population) // population`` iterations (whole
generations; the evaluations used never exceed the budget).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from .metrics import constrained_nondominated, hypervolume, total_violation

__all__ = [
    "Problem",
    "Termination",
    "OptResult",
    "Algorithm",
    "check_problem",
    "constrained_dominates",
]

Callback = Callable[[float, "float | None", dict], None]


class Problem:
    """Base class for vectorised problems; subclasses implement ``_evaluate(X) -> (F, G or None)``.

    Shapes: X ``(N, n_var)`` -> F ``(N, n_obj)``, G ``(N, n_constr)`` (G <= 0 is feasible).
    ``physical_xl``/``physical_xu`` (optional) give the range the bounds must lie in; ``hv_ref`` (optional)
    is the reference point for progress hypervolumes.
    """

    def __init__(self, n_var, n_obj, xl, xu, n_constr=0, *, physical_xl=None, physical_xu=None,
                 var_names=None, hv_ref=None):
        self.n_var = int(n_var)
        self.n_obj = int(n_obj)
        self.n_constr = int(n_constr)
        self.xl = np.asarray(xl, dtype=float).reshape(-1) * np.ones(self.n_var)
        self.xu = np.asarray(xu, dtype=float).reshape(-1) * np.ones(self.n_var)
        self.physical_xl = None if physical_xl is None else np.asarray(physical_xl, dtype=float) * np.ones(self.n_var)
        self.physical_xu = None if physical_xu is None else np.asarray(physical_xu, dtype=float) * np.ones(self.n_var)
        self.var_names = list(var_names) if var_names is not None else [f"x{i}" for i in range(self.n_var)]
        self.hv_ref = None if hv_ref is None else np.asarray(hv_ref, dtype=float)
        check_problem(self)

    def evaluate(self, X):
        """X ``(N, n_var)`` -> ``(F (N, n_obj), G (N, n_constr))``; shape errors name the expected shape."""
        X = _check_X(self, X)
        F, G = self._evaluate(X)
        return _check_FG(self, len(X), F, G)

    def _evaluate(self, X):  # pragma: no cover - abstract
        raise NotImplementedError


def _check_X(problem, X) -> np.ndarray:
    X = np.asarray(X, dtype=float)
    if X.ndim != 2 or X.shape[1] != problem.n_var:
        raise ValueError(f"X must have shape (N, n_var) = (N, {problem.n_var}), got {X.shape}")
    return X


def _check_FG(problem, n, F, G):
    n_constr = int(getattr(problem, "n_constr", 0))
    F = np.asarray(F, dtype=float)
    if F.shape != (n, problem.n_obj):
        raise ValueError(f"F must have shape (N, n_obj) = ({n}, {problem.n_obj}), got {F.shape}")
    G = np.zeros((n, 0)) if G is None else np.asarray(G, dtype=float)
    if G.shape != (n, n_constr):
        raise ValueError(f"G must have shape (N, n_constr) = ({n}, {n_constr}), got {G.shape}")
    if not np.all(np.isfinite(F)):
        raise ValueError("F must be finite (the problem returned NaN or inf)")
    if not np.all(np.isfinite(G)):
        raise ValueError("G must be finite (the problem returned NaN or inf)")
    return F, G


def check_problem(problem) -> None:
    """Validate a problem's dimensions and bounds; ``ValueError`` names the offending field."""
    for attr in ("n_var", "n_obj", "xl", "xu", "evaluate"):
        if not hasattr(problem, attr):
            raise ValueError(f"problem has no attribute {attr!r}")
    if int(problem.n_var) < 1:
        raise ValueError(f"n_var must be >= 1, got {problem.n_var}")
    if int(problem.n_obj) < 1:
        raise ValueError(f"n_obj must be >= 1, got {problem.n_obj}")
    if int(getattr(problem, "n_constr", 0)) < 0:
        raise ValueError("n_constr must be >= 0")
    n = int(problem.n_var)
    names = list(getattr(problem, "var_names", None) or [f"x{i}" for i in range(n)])
    xl = np.asarray(problem.xl, dtype=float)
    xu = np.asarray(problem.xu, dtype=float)
    for nm, v in (("xl", xl), ("xu", xu)):
        if v.shape != (n,):
            raise ValueError(f"{nm} must have shape (n_var,) = ({n},), got {v.shape}")
        if not np.all(np.isfinite(v)):
            raise ValueError(f"{nm} must be finite")
    bad = np.flatnonzero(~(xl < xu))
    if bad.size:
        i = bad[0]
        raise ValueError(f"bounds: xl must be < xu, variable {names[i]!r} has xl={xl[i]} >= xu={xu[i]}")
    pxl = getattr(problem, "physical_xl", None)
    pxu = getattr(problem, "physical_xu", None)
    if pxl is not None:
        bad = np.flatnonzero(xl < np.asarray(pxl, dtype=float))
        if bad.size:
            i = bad[0]
            raise ValueError(f"bounds: lower bound of {names[i]!r} ({xl[i]}) is below its physical range "
                             f"[{np.asarray(pxl)[i]}, ...]")
    if pxu is not None:
        bad = np.flatnonzero(xu > np.asarray(pxu, dtype=float))
        if bad.size:
            i = bad[0]
            raise ValueError(f"bounds: upper bound of {names[i]!r} ({xu[i]}) is above its physical range "
                             f"[..., {np.asarray(pxu)[i]}]")


def constrained_dominates(Fa, CVa, Fb, CVb) -> np.ndarray:
    """Constrained dominance, broadcasting over leading axes: ``a`` beats ``b`` when ``CVa < CVb``, or
    ``CVa == CVb`` and ``Fa`` Pareto-dominates ``Fb``. Shapes: F ``(..., M)``, CV ``(...)``."""
    Fa = np.asarray(Fa)
    Fb = np.asarray(Fb)
    pareto = np.all(Fa <= Fb, axis=-1) & np.any(Fa < Fb, axis=-1)
    CVa = np.asarray(CVa)
    CVb = np.asarray(CVb)
    return (CVa < CVb) | ((CVa == CVb) & pareto)


class PoolOwner:
    """A problem that may own a process pool (``self._pool``): closed by :meth:`close`, a ``with`` block or
    garbage collection, and never pickled (a copy sent to a worker process starts without one)."""

    _pool = None

    def _set_processes(self, processes) -> None:
        """``processes`` (None: 1) pool processes for evaluations; ValueError unless a positive integer."""
        if processes is not None and (isinstance(processes, bool) or int(processes) != processes or processes < 1):
            raise ValueError(f"processes must be a positive integer, got {processes!r}")
        self.processes = int(processes or 1)
        self._pool = None

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass

    def __getstate__(self):
        state = dict(self.__dict__)
        state["_pool"] = None
        return state


@dataclass(frozen=True)
class Termination:
    """Stop after ``iterations`` or when ``max_evaluations`` would be exceeded, whichever comes first."""

    iterations: int | None = None
    max_evaluations: int | None = None

    def planned_iterations(self, population: int) -> int:
        limits = []
        if self.iterations is not None:
            limits.append(int(self.iterations))
        if self.max_evaluations is not None:
            limits.append((int(self.max_evaluations) - population) // population)
        if not limits:
            raise ValueError("iterations: give iterations or max_evaluations")
        return max(0, min(limits))


@dataclass
class OptResult:
    """Outcome of a run. X ``(K, n_var)``, F ``(K, n_obj)``, G ``(K, n_constr)``: the final non-dominated
    set (constrained dominance; only feasible points when any exist) or, for GEO, the best point.
    ``history``: ``(evaluations, hypervolume)`` after initialisation and every iteration (for GEO the
    second entry is the best objective value; ``None`` when no reference point is known)."""

    algorithm: str
    X: np.ndarray
    F: np.ndarray
    G: np.ndarray
    evaluations: int
    iterations: int
    wall_s: float
    history: list = field(default_factory=list)
    cancelled: bool = False
    feasible: np.ndarray | None = None
    options: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {
            "algorithm": self.algorithm,
            "X": self.X.tolist(),
            "F": self.F.tolist(),
            "G": self.G.tolist(),
            "feasible": None if self.feasible is None else self.feasible.tolist(),
            "evaluations": int(self.evaluations),
            "iterations": int(self.iterations),
            "wall_s": float(self.wall_s),
            "history": [[int(e), None if h is None else float(h)] for e, h in self.history],
            "cancelled": bool(self.cancelled),
            "options": dict(self.options),
        }


class _Evaluator:
    """Counts evaluations and re-checks shapes for duck-typed problems."""

    def __init__(self, problem):
        self.problem = problem
        self.n_eval = 0

    def __call__(self, X):
        X = _check_X(self.problem, X)
        F, G = self.problem.evaluate(X)
        F, G = _check_FG(self.problem, len(X), F, G)
        self.n_eval += len(X)
        return F, G


class Algorithm:
    """Template loop (pymoo style): ``_setup`` -> ``_initial_X`` -> evaluate -> ``_initialize`` ->
    repeat ``_infill(t)`` -> evaluate -> ``_advance(t, X, F, G)``; ``_front()`` gives the result set.
    Bookkeeping (evaluations, history, callback, cancellation) lives once, in :meth:`run`."""

    name = "algorithm"
    single_objective = False
    #: option name -> default
    defaults: dict[str, Any] = {}

    def __init__(self, **options):
        unknown = sorted(set(options) - set(self.defaults))
        if unknown:
            raise ValueError(f"{unknown[0]}: unknown option for {self.name!r} "
                             f"(known: {', '.join(sorted(self.defaults)) or 'none'})")
        self.options = {**self.defaults, **options}
        self._check_options()

    def _check_options(self) -> None:
        pass

    # -- hooks ---------------------------------------------------------------------------------------
    def _setup(self) -> None:
        pass

    def _initial_X(self) -> np.ndarray:
        p = self.problem
        return p.xl + self.rng.random((self.population, p.n_var)) * (p.xu - p.xl)

    def _initialize(self, X, F, G) -> None:
        raise NotImplementedError

    def _infill(self, t: int) -> np.ndarray:
        raise NotImplementedError

    def _advance(self, t: int, X, F, G) -> None:
        raise NotImplementedError

    def _front(self):
        """-> (X, F, G) of the current result set."""
        raise NotImplementedError

    def _progress_value(self):
        """Best hypervolume (or best f for single-objective) of the current result set, or None."""
        X, F, G = self._front()
        if self.hv_ref is None or len(F) == 0:
            return None
        feas = total_violation(G) <= 0
        return hypervolume(F[feas], self.hv_ref) if feas.any() else 0.0

    # -- the loop ------------------------------------------------------------------------------------
    def run(self, problem, population: int, termination: Termination, rng: np.random.Generator,
            callback: Callback | None = None, should_stop: Callable[[], bool] | None = None,
            hv_ref=None) -> OptResult:
        check_problem(problem)
        if self.single_objective and problem.n_obj != 1:
            raise ValueError(f"name: {self.name!r} is single-objective, the problem has n_obj={problem.n_obj}")
        if not isinstance(rng, np.random.Generator):
            raise ValueError("rng must be a numpy.random.Generator")
        t0 = time.perf_counter()
        self.problem = problem
        self.population = int(population)
        self.rng = rng
        self.T = termination.planned_iterations(self.population)
        if hv_ref is None:
            hv_ref = getattr(problem, "hv_ref", None)
        self.hv_ref = None if hv_ref is None else np.asarray(hv_ref, dtype=float).reshape(-1)
        if self.hv_ref is not None and self.hv_ref.shape != (problem.n_obj,):
            raise ValueError(f"hv_ref must have shape (n_obj,) = ({problem.n_obj},), got {self.hv_ref.shape}")
        evaluator = _Evaluator(problem)
        self._setup()
        X = self._initial_X()
        F, G = evaluator(X)
        self._initialize(X, F, G)
        history = [(evaluator.n_eval, self._progress_value())]
        cancelled = False
        t = 0
        for t in range(1, self.T + 1):
            if should_stop is not None and should_stop():
                cancelled = True
                t -= 1
                break
            X = self._infill(t)
            F, G = evaluator(X)
            self._advance(t, X, F, G)
            value = self._progress_value()
            history.append((evaluator.n_eval, value))
            if callback is not None:
                callback(t / self.T, None if self.single_objective else value, self._info(t, evaluator.n_eval))
        if self.T == 0 and callback is not None:
            callback(1.0, None if self.single_objective else history[-1][1], self._info(0, evaluator.n_eval))
        Xf, Ff, Gf = self._front()
        return OptResult(
            algorithm=self.name,
            X=np.asarray(Xf, dtype=float),
            F=np.asarray(Ff, dtype=float),
            G=np.asarray(Gf, dtype=float),
            feasible=total_violation(np.asarray(Gf, dtype=float)) <= 0,
            evaluations=evaluator.n_eval,
            iterations=t,
            wall_s=time.perf_counter() - t0,
            history=history,
            cancelled=cancelled,
            options=dict(self.options),
        )

    def _info(self, t: int, n_eval: int) -> dict:
        X, F, G = self._front()
        return {"algorithm": self.name, "iteration": t, "iterations": self.T, "evaluations": n_eval,
                "front_size": int(len(F)), "n_feasible": int(np.sum(total_violation(G) <= 0))}


def final_front(X, F, G):
    """Constrained non-dominated subset of (X, F, G), exact duplicates (in X and F) removed."""
    CV = total_violation(G)
    idx = constrained_nondominated(F, CV)
    if len(idx) > 1:
        _, first = np.unique(np.hstack([X[idx], F[idx]]), axis=0, return_index=True)
        idx = idx[np.sort(first)]
    return X[idx], F[idx], G[idx]
