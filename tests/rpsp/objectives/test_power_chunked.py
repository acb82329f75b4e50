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


def test_restart_list_falls_back_to_every_direction_when_the_search_values_overstate_the_maximum():
    """The compiled maximiser lists restart candidates while it scans for the argmax (above restart_ratio ×
    the running maximum of the search values |P_k|); that list is complete above restart_ratio × the best
    refined maximum only if the refinement did not end below the search's largest value. When it did (P's
    rounding, or here search values inflated 1.5×), it scans every direction. Then it still returns a
    maximum: at least the maximiser's own value without the inflation, stationary, and ≥ a dense search."""
    if not _fast.HAVE_NUMBA:
        pytest.skip("numba not installed")
    from rpsp._fast import power as fp
    from rpsp.objectives.power import _monomial_matrix, _neighbours, monomial_coefficients, search_directions

    m = make_model(0.5, math.pi / 4, params=NOKCI)
    q = feasible_set(m, "coarse").feasible_poses()[:300]
    S = np.ascontiguousarray(leg_power_tensor(m, q), dtype=float)
    U, M, NB = search_directions(), _monomial_matrix(), _neighbours()
    C = np.ascontiguousarray(monomial_coefficients(S))
    ref = maximise_power(S)

    def run(PK):
        lam, nu, res = np.empty(len(S)), np.empty((len(S), 4)), np.empty(len(S))
        iters = np.zeros(1, dtype=np.int64)
        fp._maximise_kernel(S, C, U, np.ascontiguousarray(PK), NB, 3, 1e-10, 50, math.cos(0.5), 0.75, lam, nu,
                            res, iters)
        return lam, nu, res

    lam0, _, _ = run(C @ M)
    assert np.array_equal(lam0, ref.lam)  # the kernel on the double product: the public path's λ here
    lam, nu, res = run(1.5 * (C @ M))
    # the fall-back ran: the refined maximum is below the inflated search maximum at every pose
    assert np.all(lam < (1 - 1e-12) * 1.5 * np.abs(C @ M).max(axis=1))
    assert np.all(lam >= ref.lam * (1 - 1e-12))  # more restarts can only find more
    assert np.mean(np.isclose(lam, ref.lam, rtol=1e-12, atol=0)) > 0.95
    assert np.all(res < 1e-7)
    assert np.allclose(np.linalg.norm(nu, axis=1), 1.0, rtol=1e-12)
    P_nu = np.einsum("nijk,ni,nj,nk->n", S, nu, nu, nu)
    assert np.allclose(P_nu, lam, rtol=1e-10, atol=0)
    rng = np.random.default_rng(7)
    dense = rng.normal(size=(20_000, 4))
    dense /= np.linalg.norm(dense, axis=1, keepdims=True)
    Pd = np.abs(np.einsum("nijk,di,dj,dk->nd", S[:40], dense, dense, dense)).max(axis=1)
    assert np.all(lam[:40] >= Pd * (1 - 1e-9))


@pytest.mark.parametrize("design", [(0.5, math.pi / 4), (0.83, 0.46), (0.6, 1.2)])
def test_the_single_precision_search_finds_the_double_ones_maxima(design):
    """The global search product C @ M runs in single precision where every pose's largest |coefficient|
    lies in (1e-30, 1e30): it only ranks directions (argmax, restart candidates); λ is refined in double.
    Over a design's feasible poses λ from the single product equals λ from the double one."""
    if not _fast.HAVE_NUMBA:
        pytest.skip("numba not installed")
    from rpsp._fast import power as fp
    from rpsp.objectives.power import _monomial_matrix, _neighbours, monomial_coefficients, search_directions

    m = make_model(*design, params=NOKCI)
    q = feasible_set(m, "coarse").feasible_poses()[:600]
    S = np.ascontiguousarray(leg_power_tensor(m, q), dtype=float)
    U, M, NB = search_directions(), _monomial_matrix(), _neighbours()
    C = np.ascontiguousarray(monomial_coefficients(S))
    C32 = np.empty(C.shape, np.float32)
    assert fp._coeffs_f32(C, C32)  # physical tensors take the single-precision product
    out = {}
    for name, PK in (("double", C @ M), ("single", C32 @ M.astype(np.float32))):
        lam, nu, res = np.empty(len(S)), np.empty((len(S), 4)), np.empty(len(S))
        fp._maximise_kernel(S, C, U, np.ascontiguousarray(PK), NB, 3, 1e-10, 50, math.cos(0.5), 0.75, lam, nu,
                            res, np.zeros(1, dtype=np.int64))
        out[name] = lam
    assert np.allclose(out["single"], out["double"], rtol=1e-12, atol=0)
    assert np.mean(out["single"] == out["double"]) > 0.99
    assert np.array_equal(maximise_power(S).lam, out["single"])  # the public path takes the single product


def test_coefficients_single_precision_cannot_hold_take_the_double_product():
    """A pose whose largest |coefficient| is ≥ 1e30 (single precision overflows at 3.4e38), ≤ 1e-30 (its
    search values would underflow), zero or not finite sends its chunk to the double product: λ of tensors
    scaled by 1e40 and 1e-46 is the scaled λ of the numpy reference (the single product would give NaN at
    every pose and λ up to 74 % low), also for one such pose among ordinary ones."""
    if not _fast.HAVE_NUMBA:
        pytest.skip("numba not installed")
    from rpsp._fast import power as fp

    m = make_model(0.83, 0.46, params=NOKCI)
    q = feasible_set(m, "coarse").feasible_poses()[:64]
    S = leg_power_tensor(m, q)
    ref = maximise_power(S, backend="numpy").lam
    C = np.ones((3, 20))
    for bad, ok in ((1e31, False), (1e-31, False), (0.0, False), (np.nan, False), (np.inf, False), (5.0, True)):
        C[1] = bad
        assert fp._coeffs_f32(C, np.empty((3, 20), np.float32)) is ok, bad
    for scale in (1e40, 1e-46):
        got = maximise_power(S * scale).lam
        assert np.allclose(got, ref * scale, rtol=1e-10, atol=0), scale
    mixed = S.copy()
    mixed[5] *= 1e-46
    got = maximise_power(mixed).lam
    assert got[5] == pytest.approx(ref[5] * 1e-46, rel=1e-10)
    assert np.allclose(np.delete(got, 5), np.delete(ref, 5), rtol=1e-10, atol=0)
