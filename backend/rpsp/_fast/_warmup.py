"""The warm-up: compile (or load from numba's on-disk cache) every kernel of the package once, e.g. at image
build time or before a service reports ready, so that no request pays the one-off compile."""

from __future__ import annotations

import numpy as np

from ._numba import HAVE_NUMBA
from .dynamics import actuator_forces_fast, dynamics_terms_fast, leg_power_tensor_fast
from .kinematics import constraints_fast, kci_fast
from .power import lambda_fast, maximise_power_fast
from .workspace import (
    grid_constraints,
    grid_feasible,
    grid_geo,
    grid_violations,
    probe_report,
    subcells_feasible,
)


def _search_design():
    """A 4-direction stand-in for rpsp.objectives.power's search design with the argument types it passes
    (read-only float64 directions (K, 4) and monomials (20, K), read-only int64 neighbours padded with −1):
    numba compiles per argument type, so these compile the maximiser that λ_pt runs."""
    U, M, NB = np.eye(4), np.zeros((20, 4)), np.full((4, 1), -1, dtype=np.int64)
    for x in (U, M, NB):
        x.setflags(write=False)
    return U, M, NB


def warmup() -> None:
    """Compile (or load) every kernel with the argument types its callers pass; a no-op without numba
    (tests/rpsp/test_fast.py checks that the public paths compile nothing after it)."""
    if not HAVE_NUMBA:
        return
    from ..model import make_model

    m = make_model(0.83, 0.46)
    q = np.array([[1.9, 0.05, -0.03, 0.1]])
    S = leg_power_tensor_fast(m, q)
    d = dynamics_terms_fast(m, q, q * 0.1, q * 0.1)
    actuator_forces_fast(d[7], d[1])
    constraints_fast(m, q)
    kci_fast(m, q)
    subcells_feasible(m, q, np.full(4, 0.01))
    grid_violations(m, q[:, 0], q[:, 1], q[:, 2], q[:, 3])
    probe_report(m, q[:, 0], q[:, 1], q[:, 2], q[:, 3], 1)
    grid_constraints(m, q[:, 0], q[:, 1], q[:, 2], q[:, 3])
    grid_geo(m, q[:, 0], q[:, 1], q[:, 2], q[:, 3])
    grid_feasible(m, q[:, 0], q[:, 1], q[:, 2], q[:, 3])
    maximise_power_fast(S, *_search_design(), n_starts=3, tol=1e-10, max_iter=50, separation=0.5,
                        restart_ratio=0.75)
    # a tensor whose coefficients single precision cannot hold takes the double-precision search product
    maximise_power_fast(np.zeros_like(S), *_search_design(), n_starts=3, tol=1e-10, max_iter=50, separation=0.5,
                        restart_ratio=0.75)
    lambda_fast(m, q, *_search_design(), n_starts=3, tol=1e-10, max_iter=50, separation=0.5, restart_ratio=0.75)
