"""maximise_power_at: λ_pt from the poses, the compiled tensor and maximiser per chunk of poses in cache,
equal to the two numpy references (leg_power_tensor, maximise_power with backend="numpy")."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rpsp import _fast
from rpsp.dynamics import leg_power_tensor
from rpsp.model import make_model
from rpsp.objectives import feasible_set
from rpsp.objectives.power import maximise_power, maximise_power_at

NOKCI = {"kci_min": 0.0}


@pytest.mark.parametrize("design", [(0.5, math.pi / 4), (0.96, 0.69), (0.6, 1.2)])
def test_chunked_lambda_equals_the_numpy_references(design):
    if not _fast.HAVE_NUMBA:
        pytest.skip("numba not installed")
    m = make_model(*design, params=NOKCI)
    q = feasible_set(m, "coarse").feasible_poses()
    assert len(q) > _fast.LAMBDA_CHUNK  # several chunks, the last one partial
    q = q[: 2 * _fast.LAMBDA_CHUNK + 37]
    ref = maximise_power(leg_power_tensor(m, q, backend="numpy"), D=1.7, backend="numpy")
    got = maximise_power_at(m, q, D=1.7)
    unfused = maximise_power(leg_power_tensor(m, q), D=1.7)
    assert np.allclose(got.lam, ref.lam, rtol=1e-10, atol=0)
    assert np.abs(got.lam - unfused.lam).max() <= 1e-13 * np.abs(unfused.lam).max()
    # the maximiser: ‖ν‖ = D, P(ν) = λ, stationary
    assert np.allclose(np.linalg.norm(got.nu, axis=1), 1.7, rtol=1e-12)
    assert np.all(got.residual < 1e-7) and got.iterations >= 1
    np_path = maximise_power_at(m, q, D=1.7, backend="numpy")
    assert np.allclose(np_path.lam, ref.lam, rtol=1e-12, atol=0)


def test_chunked_lambda_nan_where_the_tensor_is_not_finite_and_bad_input():
    if not _fast.HAVE_NUMBA:
        pytest.skip("numba not installed")
    m = make_model(0.83, 0.46, params=NOKCI)
    q = np.array([[1.9, 0.05, -0.03, 0.1], [1.9, 0.0, 0.0, math.pi / 4 + math.pi / 2], [1.8, -0.1, 0.2, 0.3]])
    S = leg_power_tensor(m, q, backend="numpy")
    ref = maximise_power(S, backend="numpy")
    got = maximise_power_at(m, q)
    assert np.array_equal(np.isfinite(got.lam), np.isfinite(ref.lam))
    ok = np.isfinite(ref.lam)
    assert np.allclose(got.lam[ok], ref.lam[ok], rtol=1e-10)
    assert maximise_power_at(m, np.zeros((0, 4))).lam.shape == (0,)
    with pytest.raises(ValueError, match="backend"):
        maximise_power_at(m, q, backend="fortran")
    with pytest.raises(ValueError, match="q: must have shape"):
        maximise_power_at(m, np.zeros((3, 3)))
