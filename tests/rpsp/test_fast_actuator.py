"""The compiled actuator forces (rpsp._fast.actuator_forces_fast) equal the numpy reference
(rpsp.dynamics.actuator_forces with backend="numpy"), singular and non-finite states included."""

from __future__ import annotations

import numpy as np
import pytest

from rpsp import _fast
from rpsp.dynamics import actuator_forces, dynamics_terms
from rpsp.model import make_model

pytestmark = pytest.mark.skipif(not _fast.HAVE_NUMBA, reason="numba not installed")


def test_compiled_actuator_forces_equal_numpy_reference():
    rng = np.random.default_rng(11)
    n = 3000
    q = np.column_stack([rng.uniform(1.45, 2.2, n), rng.uniform(-0.7, 0.7, (n, 2)), rng.uniform(-1.2, 1.2, n)])
    d = dynamics_terms(make_model(0.83, 0.46), q, rng.normal(size=(n, 4)), rng.normal(size=(n, 4)))
    J = d.J_s.copy()
    J[0] = 0.0                                  # singular: det 0
    J[1, :, 3] = J[1, :, 2]                     # rank 3
    J[2, 1, 1] = np.nan                         # not finite
    J[3] *= 1e-4                                # |det| = 1e-16·|det|: below 1e-12
    Q = d.Q.copy()
    Q[4, 2] = np.inf
    terms = d.__class__(**{**d.__dict__, "J_s": J, "Q": Q})
    F_np, sing_np = actuator_forces(terms, backend="numpy")
    F_nb, sing_nb = actuator_forces(terms, backend="numba")
    assert np.array_equal(sing_np, sing_nb)
    assert sing_nb[:4].all() and sing_nb[4:].mean() < 0.5
    assert np.array_equal(np.isnan(F_np), np.isnan(F_nb))
    ok = np.isfinite(F_np).all(axis=1)
    assert np.abs(F_nb[ok] - F_np[ok]).max() <= 1e-9 * np.abs(F_np[ok]).max()
    # and per state within rounding times J_s's condition number (two LU solves differ by that much)
    scale = np.abs(F_np[ok]).max(axis=1) * np.linalg.cond(J[ok])
    assert np.all(np.abs(F_nb[ok] - F_np[ok]).max(axis=1) <= 1e-14 * scale)
    with pytest.raises(ValueError, match="backend"):
        actuator_forces(terms, backend="fortran")
