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


@functools.cache
def _kernels():
    """One compile for every test of this module (an uncached njit compiles again on every call)."""
    import numba
    from rpsp._fast import kinematics as fk
    from rpsp._fast._rotation import frame_values

    @numba.njit
    def run(q, p, bound, decided):
        J = np.zeros((4, 4))
        for n in range(q.shape[0]):
            X0, Y0, _ = frame_values(np.sin(q[n, 1]), np.cos(q[n, 1]), np.sin(q[n, 2]), np.cos(q[n, 2]),
                                     np.sin(q[n, 3]), np.cos(q[n, 3]))
            bound[n] = fk._kci_bounds(J, 0.0)[0] if fk._stroke_jacobian(q[n, 0], X0, Y0, p, J) else np.nan
            decided[n] = fk.kci_at_least(q[n, 0], X0, Y0, p, J)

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


def test_ratio_at_least_is_the_converged_ratios_decision():
    """The early-stopped Jacobi decision (rpsp._fast._eig.ratio_at_least) equals ``not (singular_ratio(J) <
    k)`` on random, ill-conditioned, rank-deficient and zero 4×4 matrices, at thresholds far from and at the
    ratio (equal, one ulp-scale above and below), and it does stop early for most thresholds away from it."""
    from rpsp._fast._eig import _hestenes, ratio_at_least, singular_ratio

    rng = np.random.default_rng(11)
    mats = [rng.normal(size=(4, 4)) for _ in range(3000)]
    for _ in range(500):  # prescribed singular values down to 1e-6 of the largest
        u, _, vt = np.linalg.svd(rng.normal(size=(4, 4)))
        mats.append(u @ np.diag(np.sort(10.0 ** rng.uniform(-6, 0, 4))[::-1]) @ vt * 10.0 ** rng.uniform(-3, 3))
    rank3 = rng.normal(size=(4, 4))
    rank3[:, 3] = rank3[:, 0] + rank3[:, 1]
    mats += [rank3, np.zeros((4, 4)), np.eye(4), np.diag([1.0, 1.0, 1.0, 0.05])]
    early = total = 0
    for J in mats:
        r = singular_ratio(J.copy())
        for k in (0.01, 0.05, 0.3, 0.9, r, r * (1 + 1e-12), r * (1 - 1e-12), r * 1.05, r * 0.95):
            if not k > 0:
                continue
            assert ratio_at_least(J.copy(), k) == (not (r < k)), (J, k, r)
            total += 1
            early += _hestenes(J.copy(), k)[1] >= 0
    assert early > 0.5 * total, (early, total)


@functools.cache
def _bound_kernel():
    import numba
    from rpsp._fast import kinematics as fk

    @numba.njit
    def run(Js, lb, ub):
        for n in range(Js.shape[0]):
            b, u = fk._kci_bounds(Js[n], np.inf)
            lb[n] = fk.lb_margin(b)
            ub[n] = fk.ub_margin(u)

    return run


def _matrices(rng):
    mats = [rng.normal(size=(4, 4)) for _ in range(5000)]
    for _ in range(2000):  # prescribed singular values down to 1e-9 of the largest, scaled over 1e±3
        u, _, vt = np.linalg.svd(rng.normal(size=(4, 4)))
        mats.append(u @ np.diag(np.sort(10.0 ** rng.uniform(-9, 0, 4))[::-1]) @ vt * 10.0 ** rng.uniform(-3, 3))
    for _ in range(2000):  # the largest 1, the others down to 1e-7: KCIs 1e-7 .. 1
        u, _, vt = np.linalg.svd(rng.normal(size=(4, 4)))
        s = np.sort(10.0 ** rng.uniform(-7, 0, 4))[::-1]
        s[0] = 1.0
        mats.append(u @ np.diag(s) @ vt * 10.0 ** rng.uniform(-3, 3))
    rank3 = rng.normal(size=(4, 4))
    rank3[:, 3] = rank3[:, 0] + rank3[:, 1]
    mats += [rank3, np.zeros((4, 4)), np.eye(4), np.diag([1.0, 1.0, 1.0, 0.05]), np.diag([1e-8, 1.0, 1.0, 1.0])]
    return np.array(mats)


def test_kci_bounds_hold_down_to_ill_conditioned_matrices():
    """The narrowed lower bound (lb_margin of _kci_bounds' first) is never above, and the widened Rayleigh
    upper bound (ub_margin of its second) never below, the KCI that singular_ratio computes for the same matrix,
    with singular values spread down to 1e-9 of the largest (where G = JᵀJ has lost every digit of its
    smallest eigenvalue); on random matrices the upper bound is tight (median within 2 %)."""
    from rpsp._fast._eig import singular_ratio

    Js = _matrices(np.random.default_rng(23))
    lb, ub = np.empty(len(Js)), np.empty(len(Js))
    _bound_kernel()(Js, lb, ub)
    r = np.array([singular_ratio(J.copy()) for J in Js])
    assert np.all(ub >= r), np.flatnonzero(ub < r)[:5]
    assert np.all(lb <= r), np.flatnonzero(lb > r)[:5]
    pos = r > 1e-6
    assert np.median(ub[pos] / r[pos]) < 1.02, np.median(ub[pos] / r[pos])
    assert (lb == 0).sum() >= 1  # the rank-deficient and zero matrices take the column-norm branch
    assert (lb > 0).sum() > 0.8 * len(lb)  # the others: KCI below ~3e-7, where the narrowed bound is ≤ 0


@pytest.mark.parametrize("name", sorted(TABLE_I_DESIGNS))
def test_grid_feasible_equals_the_full_kci_grid(name):
    """grid_feasible (exact KCI only where its bounds leave the decision or the largest open) returns the geo
    and feasible arrays of grid_constraints and its largest KCI over geo, at thresholds 0, 0.05, the median
    and exactly the largest KCI (which leaves its point feasible); it computes far fewer exact KCIs than points."""
    from rpsp.objectives.workspace import feasible_set

    m0 = make_model(*TABLE_I_DESIGNS[name])
    ws = feasible_set(m0, "coarse")
    lat = ws.lattice
    axes = [np.arange(lo, hi) for lo, hi in ws.box]
    args = (lat.h(axes[0]), lat.phi_xy(axes[1]), lat.phi_xy(axes[2]), lat.phi_z(axes[3]))
    g0, _, k0 = _fast.grid_constraints(m0, *args)
    kmax = _fast.grid_feasible(m0, *args)[2]  # float64: the grid's array is float32
    assert float(np.float32(kmax)) == float(np.nanmax(k0[g0])) == ws.kci_max
    for kmin in (0.0, 0.05, float(np.nanmedian(k0[g0])), kmax):
        m = make_model(*TABLE_I_DESIGNS[name], params={"kci_min": kmin})
        g, f, k = _fast.grid_constraints(m, *args)
        stats = {}
        g2, f2, top = _fast.grid_feasible(m, *args, stats=stats)
        assert np.array_equal(g, g2) and np.array_equal(f, f2), kmin
        assert float(np.float32(top)) == float(np.nanmax(k[g])), (top, kmin)
        if kmin == kmax:
            assert f.sum() >= 1
        if kmin in (0.0, 0.05):
            assert stats["n_exact"] < 0.3 * g.sum(), (stats, g.sum())


@pytest.mark.parametrize("name", sorted(TABLE_I_DESIGNS))
def test_compiled_stroke_jacobian_is_the_numpy_one(name):
    """The compiled J_s_twist (rpsp._fast.kinematics._stroke_jacobian, from the legs' jets) equals
    rpsp.kinematics.jacobians' at random poses of every Table I design (relative 1e-12 of the largest
    entry), and flags the same poses as not finite."""
    import numba
    from rpsp._fast import kinematics as fk
    from rpsp._fast._pack import pack
    from rpsp._fast._rotation import frame_values
    from rpsp.kinematics import jacobians

    @numba.njit
    def run(q, p, out, ok):
        J = np.zeros((4, 4))
        for n in range(q.shape[0]):
            X0, Y0, _ = frame_values(np.sin(q[n, 1]), np.cos(q[n, 1]), np.sin(q[n, 2]), np.cos(q[n, 2]),
                                     np.sin(q[n, 3]), np.cos(q[n, 3]))
            ok[n] = fk._stroke_jacobian(q[n, 0], X0, Y0, p, J)
            out[n] = J

    m = make_model(*TABLE_I_DESIGNS[name])
    rng = np.random.default_rng(3)
    n = 2000
    q = np.column_stack([rng.uniform(1.3, 2.3, n), rng.uniform(-0.7, 0.7, (n, 2)), rng.uniform(-1.5, 3.0, n)])
    out = np.empty((n, 4, 4))
    ok = np.empty(n, dtype=np.bool_)
    run(q, pack(m), out, ok)
    ref = jacobians(m, q).J_s_twist
    fin = np.isfinite(ref).all(axis=(1, 2))
    assert fin.sum() > 0.9 * n and np.array_equal(ok, fin)
    scale = np.abs(ref[fin]).max(axis=(1, 2))
    assert np.all(np.abs(out[fin] - ref[fin]).max(axis=(1, 2)) <= 1e-12 * scale)
