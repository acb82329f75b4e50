"""A reference set for N-dimensional design problems: Sobol or Latin-hypercube samples over the variables.

``sample_points(xl, xu, n, method, seed)`` gives ``n`` points of the box (scipy.stats.qmc; scrambled Sobol
or LatinHypercube, seeded; Sobol's balance needs n a power of 2, other n are taken as its first n points).
``sample(problem, n, method, seed, batch, callback, should_stop)`` evaluates them in batches (cancellable
between batches) and returns every point with its constrained non-dominated front: the N-D counterpart of
the 2-D (a, α) sweep when scoring optimisers.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .base import check_problem, final_front
from .metrics import hypervolume, total_violation

__all__ = ["METHODS", "sample_points", "sample", "SampleResult"]

METHODS = ("sobol", "lhs")


def sample_points(xl, xu, n: int, method: str = "sobol", seed: int = 0) -> np.ndarray:
    """``(n, d)`` points in the box [xl, xu] (d = len(xl)); same seed -> the same points."""
    from scipy.stats import qmc

    if method not in METHODS:
        raise ValueError(f"method: must be one of {METHODS}, got {method!r}")
    if isinstance(n, bool) or int(n) != n or n < 1:
        raise ValueError(f"n: must be a positive integer, got {n!r}")
    xl = np.asarray(xl, dtype=float).reshape(-1)
    xu = np.asarray(xu, dtype=float).reshape(-1)
    if xl.shape != xu.shape or not np.all(xl < xu):
        raise ValueError("bounds: xl must be < xu in every variable")
    d = len(xl)
    if method == "sobol":
        engine = qmc.Sobol(d, scramble=True, seed=np.random.default_rng(seed))
        with warnings.catch_warnings():  # n not a power of 2: the first n points, balance not guaranteed
            warnings.simplefilter("ignore", UserWarning)
            U = engine.random(int(n))
    else:
        U = qmc.LatinHypercube(d, seed=np.random.default_rng(seed)).random(int(n))
    return qmc.scale(U, xl, xu)


@dataclass
class SampleResult:
    X: np.ndarray          # (n, n_var) every point
    F: np.ndarray          # (n, n_obj)
    G: np.ndarray          # (n, n_constr)
    feasible: np.ndarray   # (n,)
    front: np.ndarray      # indices of the constrained non-dominated, de-duplicated points
    evaluations: int
    wall_s: float
    cancelled: bool = False
    hypervolume: float | None = None
    options: dict = field(default_factory=dict)


def sample(problem, n: int, method: str = "sobol", seed: int = 0, batch: int = 64,
           callback: Callable[[float, dict], None] | None = None,
           should_stop: Callable[[], bool] | None = None, hv_ref=None) -> SampleResult:
    """Evaluate ``n`` Sobol/LHS points of ``problem``'s box in batches of ``batch``; ``callback(fraction,
    info)`` after each batch, ``should_stop()`` before each (True: return what was evaluated,
    ``cancelled=True``). ``hypervolume`` of the feasible front at ``hv_ref`` (or ``problem.hv_ref``)."""
    check_problem(problem)
    t0 = time.perf_counter()
    X = sample_points(problem.xl, problem.xu, n, method, seed)
    Fs, Gs = [], []
    cancelled = False
    done = 0
    for s in range(0, len(X), int(batch)):
        if should_stop is not None and should_stop():
            cancelled = True
            break
        F, G = problem.evaluate(X[s:s + int(batch)])
        Fs.append(np.asarray(F, float))
        Gs.append(np.asarray(G, float))
        done = min(len(X), s + int(batch))
        if callback is not None:
            callback(done / len(X), {"evaluations": done, "n": len(X)})
    X = X[:done]
    n_constr = int(getattr(problem, "n_constr", 0))
    F = np.vstack(Fs) if Fs else np.zeros((0, problem.n_obj))
    G = np.vstack(Gs) if Gs else np.zeros((0, n_constr))
    feas = total_violation(G) <= 0 if len(G) else np.zeros(0, bool)
    front = np.zeros(0, dtype=int)
    if len(X):
        Xf, Ff, _ = final_front(X, F, G)
        # indices of the front's rows in X (final_front keeps first occurrences in order)
        key = {r.tobytes(): i for i, r in reversed(list(enumerate(np.hstack([X, F]))))}
        front = np.array([key[r.tobytes()] for r in np.hstack([Xf, Ff])], dtype=int)
    ref = getattr(problem, "hv_ref", None) if hv_ref is None else hv_ref
    hv = None
    if ref is not None:
        ok = front[feas[front]] if len(front) else front
        hv = float(hypervolume(F[ok], np.asarray(ref, float))) if len(ok) else 0.0
    return SampleResult(X=X, F=F, G=G, feasible=feas, front=front, evaluations=done,
                        wall_s=time.perf_counter() - t0, cancelled=cancelled, hypervolume=hv,
                        options={"method": method, "seed": int(seed), "n": int(n)})
