"""The boundary sub-points' KCI test (rpsp._fast.kinematics.kci_at_least): its lower bound never exceeds the
KCI, and its decision is the one of the full Jacobi iteration (KCI ≥ kci_min), thresholds near the KCI
included."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from rpsp import _fast
from rpsp.kinematics import evaluate_constraints
from rpsp.model import TABLE_I_DESIGNS, make_model

pytestmark = pytest.mark.skipif(not _fast.HAVE_NUMBA, reason="numba not installed")


@functools.lru_cache(maxsize=None)
def _kernels():
    """One compile for every test of this module (an uncached njit compiles again on every call)."""
    import numba

    from rpsp._fast import kinematics as fk
    from rpsp._fast._rotation import frame_values

    @numba.njit
    def run(q, p, bound, decided):
        J = np.zeros((4, 4))
        G = np.zeros((4, 4))
        Li = np.zeros((4, 4))
        for n in range(q.shape[0]):
            X0, Y0, _ = frame_values(np.sin(q[n, 1]), np.cos(q[n, 1]), np.sin(q[n, 2]), np.cos(q[n, 2]),
                                     np.sin(q[n, 3]), np.cos(q[n, 3]))
            bound[n] = fk._kci_lower_bound(J, G, Li) if fk._stroke_jacobian(q[n, 0], X0, Y0, p, J) else np.nan
            decided[n] = fk.kci_at_least(q[n, 0], X0, Y0, p, J, G, Li)

    return run


@pytest.mark.parametrize("name", sorted(TABLE_I_DESIGNS))
def test_kci_lower_bound_and_decision(name):
    from rpsp._fast._pack import pack
    run = _kernels()
    rng = np.random.default_rng(5)
    n = 200_000
    q = np.column_stack([rng.uniform(1.3, 2.3, n), rng.uniform(-0.7, 0.7, (n, 2)), rng.uniform(-1.5, 3.0, n)])
    m0 = make_model(*TABLE_I_DESIGNS[name])
    geo = ~evaluate_constraints(m0, q, with_kci=False).violated.any(axis=1)
    q = q[geo]
    kci = _fast.kci_fast(m0, q)
    assert len(q) > 100
    for kmin in (0.05, float(np.median(kci)), float(np.percentile(kci, 90)), float(kci[0]), float(kci[0]) * (1 + 1e-12)):
        m = make_model(*TABLE_I_DESIGNS[name], params={"kci_min": kmin})
        bound = np.empty(len(q))
        decided = np.empty(len(q), dtype=np.bool_)
        run(q, pack(m), bound, decided)
        ok = np.isfinite(bound)
        assert np.all(bound[ok] <= kci[ok] * (1 + 1e-12))
        assert np.array_equal(decided, ~(kci < kmin)), kmin
