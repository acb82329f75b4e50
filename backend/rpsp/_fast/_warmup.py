"""The warm-up: compile (or load from numba's on-disk cache) every kernel of the package once, e.g. at image
build time or before a service reports ready, so that no request pays the one-off compile."""

from __future__ import annotations

import numpy as np

from ._numba import HAVE_NUMBA
from .dynamics import dynamics_terms_fast, leg_power_tensor_fast
from .kinematics import constraints_fast, kci_fast
from .workspace import grid_constraints, grid_violations, subcells_feasible


def warmup() -> None:
    """Compile (or load) every kernel with the argument types its callers pass; a no-op without numba. The
    maximiser is warmed through rpsp.objectives.power.maximise_power, which passes its search design."""
    if not HAVE_NUMBA:
        return
    from ..model import make_model

    m = make_model(0.83, 0.46)
    q = np.array([[1.9, 0.05, -0.03, 0.1]])
    leg_power_tensor_fast(m, q)
    dynamics_terms_fast(m, q, q * 0.1, q * 0.1)
    constraints_fast(m, q)
    kci_fast(m, q)
    subcells_feasible(m, q, np.full(4, 0.01))
    grid_violations(m, q[:, 0], q[:, 1], q[:, 2], q[:, 3])
    grid_constraints(m, q[:, 0], q[:, 1], q[:, 2], q[:, 3])
    from ..objectives.power import maximise_power
    maximise_power(leg_power_tensor_fast(m, q))
