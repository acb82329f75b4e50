"""Compiled (numba) twins of the core's hot loops, one module per core module they accelerate.

* :mod:`.kinematics` — the constraints of eqs. 96c-f and the KCI per pose (``rpsp.kinematics``);
* :mod:`.dynamics` — Kane's equations, the actuator forces and the leg-power tensor of λ_pt
  (``rpsp.dynamics``);
* :mod:`.power` — the λ_pt maximiser, and the tensor and maximiser per chunk of poses in cache
  (``rpsp.objectives.power``);
* :mod:`.workspace` — every constraint on the workspace lattice, its boundary sub-points and the violation
  report of an empty design (``rpsp.objectives.workspace`` and ``.evaluate``);

and the helpers they share: jets in registers (:mod:`._jets`), the leg closed form (:mod:`._legs`),
R = Rz·Ry·Rx (:mod:`._rotation`), small symmetric eigen-problems (:mod:`._eig`), the model as kernel
arguments (:mod:`._pack`), the compile decorators and numba's presence (:mod:`._numba`), and the warm-up
(:mod:`._warmup`).

Each kernel runs the numpy reference's arithmetic per pose in registers; it is not a second model: each is
tested equal to its numpy reference (``backend="numpy"`` where the public function takes one). The kernels
import nothing from the modules they accelerate. Without numba ``HAVE_NUMBA`` is False and the callers take
their numpy paths (tests/rpsp/test_fast.py runs the core so and compares with the compiled results).
"""

from __future__ import annotations

from ._numba import HAVE_NUMBA
from ._warmup import warmup
from .dynamics import actuator_forces_fast, dynamics_terms_fast, leg_power_tensor_fast
from .kinematics import constraints_fast, kci_fast
from .power import LAMBDA_CHUNK, MAXIMISE_CHUNK, lambda_fast, maximise_power_fast
from .workspace import (
    grid_constraints,
    grid_feasible,
    grid_geo,
    grid_violations,
    probe_report,
    subcells_feasible,
)

__all__ = ["HAVE_NUMBA", "LAMBDA_CHUNK", "MAXIMISE_CHUNK", "actuator_forces_fast", "constraints_fast", "dynamics_terms_fast",
           "grid_constraints", "grid_feasible", "grid_geo", "grid_violations", "kci_fast", "lambda_fast",
           "leg_power_tensor_fast", "maximise_power_fast", "probe_report", "subcells_feasible", "warmup"]
