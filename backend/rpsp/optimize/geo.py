"""Golden Eagle Optimizer (Mohammadi-Balani et al. 2021), single objective.

Two variants of the move (docs/optimisers.md, "GEO / MOGEO variants"):

- ``variant="code"`` (default): the authors' MATLAB GEO.m. Attack and cruise are scaled by the attack
  radius ``R = |A|`` (``dX = r1 pa R A/|A| + r2 pc R C/|C|``) with one scalar ``r1, r2 ~ U(0,1)`` per eagle
  and term; the cruise direction is orthogonal to A (hyperplane through the origin, d = 0) with free
  entries ``U(-1,1)`` and the solved index drawn among the non-zero entries of A; the propensities follow
  an inclusive ``linspace`` (iteration 1 at p0, iteration T at pT); an eagle with ``R = 0`` does not move.
- ``variant="paper"``: the paper's Eqs. 1-9. Unit vectors (``dX = r1 * pa A/|A| + r2 * pc C/|C|``, so a
  step is at most about ``pa + pc`` in the units of x), ``r1, r2`` random vectors applied elementwise, the
  schedule ``p(t) = p0 +/- (t/T)|pT - p0|`` (t = 1..T), and the cruise destination is a point ``c`` of the
  hyperplane through the eagle's position with normal A (Eq. 3, d = A.x), its free coordinates drawn in
  the bounds and the remaining one solved from Eq. 4 (with the ``c_j`` the printed equation omits);
  ``C = c - x``. Converged eagles (R = 0) do not move either.

Both clamp to the bounds and let an eagle draw its own memory as prey (random permutation).
Constraints (not in the paper): memory is replaced when the new point has a smaller total violation, or
an equal one and a smaller objective (so feasible beats infeasible).
"""

from __future__ import annotations

import numpy as np

from .base import Algorithm
from .metrics import total_violation

__all__ = ["GEO", "geo_step", "propensities"]

VARIANTS = ("code", "paper")


def check_propensity_options(options: dict) -> None:
    """Validate the attack/cruise propensity schedules ``pa`` and ``pc`` in place (GEO and MOGEO)."""
    for key in ("pa", "pc"):
        v = options[key]
        if len(v) != 2 or not np.all(np.isfinite(v)) or min(v) < 0:
            raise ValueError(f"{key} must be a (start, end) pair of non-negative numbers, got {v!r}")
        options[key] = tuple(float(x) for x in v)


def propensities(p0: float, pT: float, T: int, variant: str) -> np.ndarray:
    """Schedule of a propensity over iterations t = 1..T -> ``(T,)``."""
    if T <= 0:
        return np.zeros(0)
    if variant == "code":
        return np.linspace(p0, pT, T)
    t = np.arange(1, T + 1) / T
    sign = 1.0 if pT >= p0 else -1.0
    return p0 + sign * t * abs(pT - p0)


def _cruise_code(A: np.ndarray, moving: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Cruise vectors orthogonal to A (MATLAB: d = 0, free entries U(-1,1)). Shapes (N, n)."""
    N, n = A.shape
    C = 2.0 * rng.random((N, n)) - 1.0
    # solved index: uniform among the non-zero entries of A (a random key maximised over the mask)
    keys = np.where(A != 0, rng.random((N, n)), -1.0)
    k = np.argmax(keys, axis=1)
    rows = np.arange(N)
    Ak = A[rows, k]
    Ak_safe = np.where(moving, Ak, 1.0)
    s = np.sum(A * C, axis=1) - Ak * C[rows, k]
    C[rows, k] = np.where(moving, -s / Ak_safe, 0.0)
    C[~moving] = 0.0
    return C


def _cruise_paper(A, X, xl, xu, moving, rng):
    """Paper Eqs. 3-5: destination c on the hyperplane A.(c - x) = 0, free c_j ~ U(xl_j, xu_j); C = c - x."""
    N, n = A.shape
    c = xl + rng.random((N, n)) * (xu - xl)
    keys = np.where(A != 0, rng.random((N, n)), -1.0)
    k = np.argmax(keys, axis=1)
    rows = np.arange(N)
    Ak = A[rows, k]
    Ak_safe = np.where(moving, Ak, 1.0)
    d = np.sum(A * X, axis=1)
    s = np.sum(A * c, axis=1) - Ak * c[rows, k]
    c[rows, k] = np.where(moving, (d - s) / Ak_safe, X[rows, k])
    C = c - X
    C[~moving] = 0.0
    return C


def _unit(V: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(V, axis=1, keepdims=True)
    return np.divide(V, norm, out=np.zeros_like(V), where=norm > 0)


def geo_step(X, prey, pa: float, pc: float, xl, xu, rng: np.random.Generator, variant: str = "code"):
    """One GEO move for every eagle: X ``(N, n)`` towards ``prey`` ``(N, n)`` -> new X ``(N, n)``, clamped
    to ``[xl, xu]``. Pure apart from drawing from ``rng``."""
    X = np.asarray(X, dtype=float)
    A = np.asarray(prey, dtype=float) - X
    R = np.linalg.norm(A, axis=1)
    moving = R > 0
    N, n = X.shape
    if variant == "code":
        C = _cruise_code(A, moving, rng)
        r1 = rng.random((N, 1))
        r2 = rng.random((N, 1))
        step = r1 * pa * R[:, None] * _unit(A) + r2 * pc * R[:, None] * _unit(C)
    elif variant == "paper":
        C = _cruise_paper(A, X, xl, xu, moving, rng)
        r1 = rng.random((N, n))
        r2 = rng.random((N, n))
        step = r1 * pa * _unit(A) + r2 * pc * _unit(C)
    else:
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
    step[~moving] = 0.0
    return np.clip(X + step, xl, xu)


def _better(F_new, CV_new, F_old, CV_old):
    """Deb's rule for a single objective: (N,) masks."""
    return (CV_new < CV_old) | ((CV_new == CV_old) & (F_new < F_old))


class GEO(Algorithm):
    """Single-objective GEO. Options: ``variant`` ("code" | "paper"), ``pa`` (start, end) = (0.5, 2),
    ``pc`` (start, end) = (1, 0.5). Published population 50, iterations 1000."""

    name = "geo"
    single_objective = True
    defaults = {"variant": "code", "pa": (0.5, 2.0), "pc": (1.0, 0.5)}

    def _check_options(self):
        if self.options["variant"] not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {self.options['variant']!r}")
        check_propensity_options(self.options)

    def _setup(self):
        v = self.options["variant"]
        self.pa = propensities(*self.options["pa"], self.T, v)
        self.pc = propensities(*self.options["pc"], self.T, v)

    def _initialize(self, X, F, G):
        self.X = X
        self.mX, self.mF, self.mG = X.copy(), F[:, 0].copy(), G.copy()
        self.mCV = total_violation(G)

    def _infill(self, t):
        prey = self.mX[self.rng.permutation(self.population)]
        p = self.problem
        self.X = geo_step(self.X, prey, self.pa[t - 1], self.pc[t - 1], p.xl, p.xu, self.rng,
                          self.options["variant"])
        return self.X

    def _advance(self, t, X, F, G):
        CV = total_violation(G)
        imp = _better(F[:, 0], CV, self.mF, self.mCV)
        self.mX[imp], self.mF[imp], self.mG[imp], self.mCV[imp] = X[imp], F[imp, 0], G[imp], CV[imp]

    def _best(self):
        order = np.lexsort((self.mF, self.mCV))
        return order[0]

    def _front(self):
        i = self._best()
        return self.mX[i : i + 1], self.mF[i : i + 1, None], self.mG[i : i + 1]

    def _progress_value(self):
        return float(self.mF[self._best()])

    def _info(self, t, n_eval):
        i = self._best()
        return {"algorithm": self.name, "iteration": t, "iterations": self.T, "evaluations": n_eval,
                "best_f": float(self.mF[i]), "best_violation": float(self.mCV[i])}
