"""The lattice kernels (grid_geo, grid_constraints, grid_feasible, probe_report: per-axis sines, a row's tilt
test, the probe's orientations that fail at every h skipped, early-decided KCI) give the geometric feasibility of rpsp._fast.constraints_fast pose by pose, on the
probe's whole nominal box: small and large workspaces, and a narrow offset range that rules out most
orientations."""

from __future__ import annotations

import numpy as np
import pytest
from rpsp import _fast
from rpsp.model import TABLE_I_DESIGNS, make_model
from rpsp.objectives.resolution import resolve_resolution
from rpsp.objectives.workspace import Lattice, _probe_chunk_layers

pytestmark = pytest.mark.skipif(not _fast.HAVE_NUMBA, reason="numba not installed")

CASES = [(a, al, {}) for a, al in sorted(TABLE_I_DESIGNS.values())] + [
    (1.05, 0.673, {}), (0.9, 1.346, {}), (0.5, np.pi / 4, {"kci_min": 0.0}),
    (0.6, 0.5, {"b_min": 0.4, "b_max": 0.45}),
]


@pytest.mark.parametrize("a, alpha, params", CASES)
def test_grid_kernels_equal_the_per_pose_constraints(a, alpha, params):
    m = make_model(a, alpha, params=params)
    lat = Lattice.for_model(m, resolve_resolution("coarse"))
    box = lat.nominal_box()
    axes = [np.arange(lo, hi) for lo, hi in box]
    f = (lat.h(axes[0]), lat.phi_xy(axes[1]), lat.phi_xy(axes[2]), lat.phi_z(axes[3]))
    H, PX, PY, PZ = np.meshgrid(*f, indexing="ij")
    q = np.column_stack([H.ravel(), PX.ravel(), PY.ravel(), PZ.ravel()])
    V, _, _ = _fast.constraints_fast(m, q)
    ref = ~V.any(axis=1).reshape(H.shape)
    assert np.array_equal(_fast.grid_geo(m, *f), ref)
    g = _fast.grid_constraints(m, *f)[0]
    assert np.array_equal(g, ref)
    assert np.array_equal(_fast.grid_feasible(m, *f)[0], ref)
    for geo_first in (True, False):  # a geo pass skipping orientations that fail at every h, or the report's
        assert np.array_equal(_fast.probe_report(m, *f, _probe_chunk_layers(tuple(axes)), geo_first)[0], ref)
