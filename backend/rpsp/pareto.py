"""The project's one Pareto filter and its hypervolume wrapper (all objectives minimised).

``nondominated`` is the non-dominated filter every front goes through: the design sweep
(:mod:`rpsp.objectives.design_sweep`), the optimisers (:mod:`rpsp.optimize`, which re-exports both names),
and the service's job results. Pareto dominance: ``a`` dominates ``b`` when ``a <= b`` in
every objective and ``a < b`` in at least one. Exact duplicates do not dominate each other, so every copy
of a non-dominated point is kept.

A leaf module: numpy only (moocore is imported by :func:`hypervolume` when first called).
Shapes: ``F`` is ``(N, M)``; a 1-D ``F`` of length M is one point.
"""

from __future__ import annotations

import numpy as np

__all__ = ["nondominated", "hypervolume", "as_front"]


def as_front(F, name: str = "F") -> np.ndarray:
    """``F`` as a finite float array of shape (N, M); a 1-D ``F`` is one point. ``ValueError`` otherwise."""
    F = np.asarray(F, dtype=float)
    if F.ndim == 1:
        F = F[None, :] if F.size else F.reshape(0, 0)
    if F.ndim != 2:
        raise ValueError(f"{name} must have shape (N, M), got {F.shape}")
    if not np.all(np.isfinite(F)):
        raise ValueError(f"{name} must be finite (found NaN or inf)")
    return F


def _nondominated_2d(F: np.ndarray) -> np.ndarray:
    """Exact O(N log N) filter for M = 2; returns a boolean mask."""
    n = len(F)
    # unique rows (lexicographic order by f1 then f2); copies share the verdict of their row
    U, inverse = np.unique(F, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    # U is sorted by (f1, f2) with no duplicates: row i is dominated iff some earlier row has f2 <= f2_i
    prev_min = np.minimum.accumulate(np.concatenate(([np.inf], U[:-1, 1])))
    keep_u = U[:, 1] < prev_min
    mask = keep_u[inverse]
    assert mask.shape == (n,)
    return mask


def _nondominated_nd(F: np.ndarray, chunk: int = 256) -> np.ndarray:
    """Exact pairwise filter for any M (O(N^2 M) memory-chunked); returns a boolean mask."""
    n = len(F)
    dominated = np.zeros(n, dtype=bool)
    for s in range(0, n, chunk):
        B = F[s : s + chunk]  # candidates being tested
        le = np.all(F[:, None, :] <= B[None, :, :], axis=2)  # (n, b): F_j <= B_i
        lt = np.any(F[:, None, :] < B[None, :, :], axis=2)
        dominated[s : s + chunk] = np.any(le & lt, axis=0)
    return ~dominated


def nondominated(F) -> np.ndarray:
    """Indices (ascending) of the Pareto non-dominated rows of ``F`` (N, M); exact.

    O(N log N) for M = 2 (sort and sweep), pairwise O(N^2 M) otherwise. Raises ``ValueError`` on NaN/inf.
    """
    F = as_front(F)
    if len(F) == 0:
        return np.zeros(0, dtype=int)
    if F.shape[1] == 1:
        mask = F[:, 0] == F[:, 0].min()
    elif F.shape[1] == 2:
        mask = _nondominated_2d(F)
    else:
        mask = _nondominated_nd(F)
    return np.flatnonzero(mask)


def hypervolume(F, ref) -> float:
    """Hypervolume dominated by ``F`` (N, M) and bounded by the reference point ``ref`` (M,), via moocore.

    Points that do not strictly dominate ``ref`` contribute nothing; an empty front gives 0.0.
    """
    import moocore  # here, not at the top: it takes ~0.6 s to import and only this function needs it

    ref = np.asarray(ref, dtype=float).reshape(-1)
    if not np.all(np.isfinite(ref)):
        raise ValueError("ref must be finite")
    F = np.asarray(F, dtype=float)
    if F.size == 0:
        return 0.0
    F = as_front(F)
    if F.shape[1] != ref.size:
        raise ValueError(f"ref must have shape ({F.shape[1]},), got {ref.shape}")
    F = F[np.all(F < ref, axis=1)]
    if len(F) == 0:
        return 0.0
    return float(moocore.hypervolume(F, ref=ref))
