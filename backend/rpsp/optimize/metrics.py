"""Pareto utilities and quality indicators (all objectives minimised).

``nondominated`` and ``hypervolume`` live in :mod:`rpsp.pareto` (the project's one filter and its
hypervolume wrapper) and are re-exported here. Pareto dominance: ``a`` dominates ``b`` when ``a <= b``
in every objective and ``a < b`` in at least one.

Shapes: ``F`` is ``(N, M)``; a 1-D ``F`` of length M is one point.
"""

from __future__ import annotations

import numpy as np

from ..pareto import as_front as _as_front
from ..pareto import hypervolume, nondominated

__all__ = [
    "nondominated",
    "constrained_nondominated",
    "total_violation",
    "hypervolume",
    "igd",
    "coverage",
    "eta",
]


def total_violation(G) -> np.ndarray:
    """Total constraint violation ``sum(max(G, 0))`` per row of ``G`` (N, n_constr) -> (N,)."""
    G = np.asarray(G, dtype=float)
    if G.ndim != 2:
        raise ValueError(f"G must have shape (N, n_constr), got {G.shape}")
    return np.maximum(G, 0.0).sum(axis=1)


def constrained_nondominated(F, CV) -> np.ndarray:
    """Indices of the non-dominated rows under constrained dominance.

    ``a`` beats ``b`` when ``CV_a < CV_b``, or ``CV_a == CV_b`` and ``F_a`` Pareto-dominates ``F_b``. So a
    feasible point (CV = 0) beats every infeasible one, the smaller total violation wins among infeasible
    points, and when any point is feasible only feasible points are returned.
    """
    F = _as_front(F)
    CV = np.asarray(CV, dtype=float).reshape(-1)
    if len(CV) != len(F):
        raise ValueError(f"CV must have shape ({len(F)},), got {CV.shape}")
    if len(F) == 0:
        return np.zeros(0, dtype=int)
    best = np.flatnonzero(CV == CV.min())
    return best[nondominated(F[best])]


def igd(F, ref_front) -> float:
    """Inverted generational distance: mean over ``ref_front`` (K, M) of the distance to the nearest row of
    ``F`` (N, M) (Euclidean, p = 1, as pymoo's IGD)."""
    F = _as_front(F)
    R = _as_front(ref_front, "ref_front")
    if len(F) == 0 or len(R) == 0:
        raise ValueError("igd needs non-empty F and ref_front")
    if F.shape[1] != R.shape[1]:
        raise ValueError(f"F and ref_front must have the same number of objectives, got {F.shape[1]} and {R.shape[1]}")
    d = np.empty(len(R))
    for s in range(0, len(R), 1024):
        diff = R[s : s + 1024, None, :] - F[None, :, :]
        d[s : s + 1024] = np.sqrt((diff**2).sum(axis=2)).min(axis=1)
    return float(d.mean())


def coverage(A, B) -> float:
    """Zitzler's C-metric C(A, B): the fraction of ``B`` weakly dominated (<= in every objective) by at
    least one member of ``A``. C(A, B) = 1 means every point of B is matched or beaten by A."""
    A = _as_front(A, "A")
    B = _as_front(B, "B")
    if len(B) == 0:
        raise ValueError("coverage needs a non-empty B")
    if len(A) == 0:
        return 0.0
    if A.shape[1] != B.shape[1]:
        raise ValueError(f"A and B must have the same number of objectives, got {A.shape[1]} and {B.shape[1]}")
    covered = np.any(np.all(A[:, None, :] <= B[None, :, :], axis=2), axis=0)
    return float(covered.mean())


def eta(value, reference) -> np.ndarray:
    """Relative error |value - reference| / |reference| (paper eq. 97), elementwise over the broadcast inputs.

    Always an array, of the broadcast shape: 0-d for two numbers (``float(eta(v, r))`` gives the number)."""
    value = np.asarray(value, dtype=float)
    reference = np.asarray(reference, dtype=float)
    if np.any(reference == 0):
        raise ValueError("reference must be non-zero")
    return np.asarray(np.abs(value - reference) / np.abs(reference))
