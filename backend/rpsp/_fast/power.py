"""Compiled twin of rpsp.objectives.power's λ_pt maximiser (the same algorithm, per pose in registers)."""

from __future__ import annotations

import contextlib
import functools

import numpy as np

from ._eig import sym_eig
from ._numba import inline, kernel
from ._pack import pack
from ._rotation import frame_values
from .dynamics import _DIRS, _PAIR_I, _PAIR_J, pose_tensor, tensor_scratch


@inline
def _dot4(a, b):
    """a·b for 4-tuples."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]


@inline
def _hrow(S, i, j, u):
    """(∇²P)_ij = 6 Σ_k S_ijk u_k."""
    return 6.0 * (S[i, j, 0] * u[0] + S[i, j, 1] * u[1] + S[i, j, 2] * u[2] + S[i, j, 3] * u[3])


@inline
def _cubic(C, u):
    """P(u) from the 20 monomial coefficients C (i ≤ j ≤ k, :func:`_coeffs1`'s order) at the 4-tuple u, in
    four partial sums (one per leading index: a short dependency chain)."""
    u0, u1, u2, u3 = u
    q00, q01, q02, q03 = u0 * u0, u0 * u1, u0 * u2, u0 * u3
    q11, q12, q13, q22, q23, q33 = u1 * u1, u1 * u2, u1 * u3, u2 * u2, u2 * u3, u3 * u3
    p0 = (C[0] * q00 + C[1] * q01 + C[2] * q02 + C[3] * q03 + C[4] * q11 + C[5] * q12 + C[6] * q13
          + C[7] * q22 + C[8] * q23 + C[9] * q33) * u0
    p1 = (C[10] * q11 + C[11] * q12 + C[12] * q13 + C[13] * q22 + C[14] * q23 + C[15] * q33) * u1
    p2 = (C[16] * q22 + C[17] * q23 + C[18] * q33) * u2
    p3 = C[19] * q33 * u3
    return (p0 + p1) + (p2 + p3)


@inline
def _bcol(v, bv, a):
    """Column a of the Householder reflection I − β v vᵀ (bv = β v)."""
    return ((1.0 if a == 0 else 0.0) - bv[0] * v[a], (1.0 if a == 1 else 0.0) - bv[1] * v[a],
            (1.0 if a == 2 else 0.0) - bv[2] * v[a], -bv[3] * v[a])


@inline
def _shifted(H0, H1, H2, H3, b, mu):
    """(H − μ I) b."""
    return (_dot4(H0, b) - mu * b[0], _dot4(H1, b) - mu * b[1], _dot4(H2, b) - mu * b[2], _dot4(H3, b) - mu * b[3])


@inline
def _refine1(S, C, u, tol, max_iter, E, Vv):
    """Riemannian Newton ascent of P(u) = S(u,u,u) on S³ with backtracking (the saddle-free Newton step of
    the numpy reference where the tangent Hessian is not negative definite), in the numpy reference's
    Householder tangent basis. Uses S's symmetry (10 distinct rows S_ij·) for ∇P and ∇²P, and the 20 monomial
    coefficients C for P. Every vector is a tuple of scalars (registers, no scratch memory on the iteration's
    dependency chain); the Newton step is an LDLᵀ solve with the pivots' reciprocals. u is a 4-tuple; returns
    (P, residual, iterations, u). E, Vv (≥ 3×3) are scratch of the rare saddle-free step."""
    P = _cubic(C, u)
    res = 1.0
    it = 0
    for it in range(max_iter):
        h00, h01, h02, h03 = _hrow(S, 0, 0, u), _hrow(S, 0, 1, u), _hrow(S, 0, 2, u), _hrow(S, 0, 3, u)
        h11, h12, h13 = _hrow(S, 1, 1, u), _hrow(S, 1, 2, u), _hrow(S, 1, 3, u)
        h22, h23, h33 = _hrow(S, 2, 2, u), _hrow(S, 2, 3, u), _hrow(S, 3, 3, u)
        H0, H1, H2, H3 = (h00, h01, h02, h03), (h01, h11, h12, h13), (h02, h12, h22, h23), (h03, h13, h23, h33)
        g = (0.5 * _dot4(H0, u), 0.5 * _dot4(H1, u), 0.5 * _dot4(H2, u), 0.5 * _dot4(H3, u))
        mu = _dot4(g, u)
        gn = np.sqrt(_dot4(g, g))
        tn = ((g[0] - mu * u[0]) ** 2 + (g[1] - mu * u[1]) ** 2 + (g[2] - mu * u[2]) ** 2
              + (g[3] - mu * u[3]) ** 2)
        res = np.sqrt(tn) / gn if gn > 0 else 0.0
        if res <= tol:
            break
        # tangent basis: columns 0..2 of the Householder reflection I − β v vᵀ, v = u + sign(u₃) e₃, that maps
        # e₃ to ∓u (as the numpy reference's _tangent_basis); tangent gradient and Hessian Bᵀ(H − μ I)B
        v = (u[0], u[1], u[2], u[3] + (1.0 if u[3] >= 0 else -1.0))
        beta = 2.0 / _dot4(v, v)
        bv = (beta * v[0], beta * v[1], beta * v[2], beta * v[3])
        b0, b1, b2 = _bcol(v, bv, 0), _bcol(v, bv, 1), _bcol(v, bv, 2)
        hb0, hb1, hb2 = _shifted(H0, H1, H2, H3, b0, mu), _shifted(H0, H1, H2, H3, b1, mu), \
            _shifted(H0, H1, H2, H3, b2, mu)
        gt0, gt1, gt2 = _dot4(b0, g), _dot4(b1, g), _dot4(b2, g)
        t00, t01, t02 = _dot4(b0, hb0), _dot4(b0, hb1), _dot4(b0, hb2)
        t11, t12, t22 = _dot4(b1, hb1), _dot4(b1, hb2), _dot4(b2, hb2)
        # LDLᵀ of −Ht: all pivots above the threshold (negative definite) → Newton step, else the saddle-free
        # step below
        thr = 1e-14 * (abs(t00) + abs(t11) + abs(t22) + 1e-300)
        ok = False
        sm = -t00
        if sm > thr:
            p0 = sm
            r0 = 1.0 / p0
            m10 = -t01 * r0
            m20 = -t02 * r0
            sm = -t11 + t01 * m10
            if sm > thr:
                p1 = sm
                r1 = 1.0 / p1
                e21 = -t12 + t02 * m10
                m21 = e21 * r1
                sm = -t22 + t02 * m20 - e21 * m21
                if sm > thr:
                    ok = True
                    r2 = 1.0 / sm
                    y1 = gt1 - m10 * gt0
                    y2 = gt2 - m20 * gt0 - m21 * y1
                    d2 = y2 * r2
                    d1 = y1 * r1 - m21 * d2
                    d0 = gt0 * r0 - m10 * d1 - m20 * d2
        if not ok:
            # saddle-free Newton, as the numpy reference: d = V·diag(1/max(|w|, δ))·Vᵀ·g_t over the tangent
            # Hessian's eigenpairs (3×3 cyclic Jacobi), an ascent direction with Newton's scaling
            E[0, 0], E[0, 1], E[0, 2] = t00, t01, t02
            E[1, 0], E[1, 1], E[1, 2] = t01, t11, t12
            E[2, 0], E[2, 1], E[2, 2] = t02, t12, t22
            sym_eig(E, Vv, 3)
            wmax = max(abs(E[0, 0]), abs(E[1, 1]), abs(E[2, 2]))
            delta = 1e-8 * (wmax + gn) + 1e-300
            d0 = d1 = d2 = 0.0
            for c in range(3):
                proj = Vv[0, c] * gt0 + Vv[1, c] * gt1 + Vv[2, c] * gt2
                coef = proj / max(abs(E[c, c]), delta)
                d0 += coef * Vv[0, c]
                d1 += coef * Vv[1, c]
                d2 += coef * Vv[2, c]
        dn = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        if dn < 1e-13:  # stationary to rounding
            break
        sc = 0.5 / dn if dn > 0.5 else 1.0
        st = (sc * (b0[0] * d0 + b1[0] * d1 + b2[0] * d2), sc * (b0[1] * d0 + b1[1] * d1 + b2[1] * d2),
              sc * (b0[2] * d0 + b1[2] * d1 + b2[2] * d2), sc * (b0[3] * d0 + b1[3] * d1 + b2[3] * d2))
        t = 1.0
        moved = False
        for _ in range(12):
            c0, c1, c2, c3 = u[0] + t * st[0], u[1] + t * st[1], u[2] + t * st[2], u[3] + t * st[3]
            rn = 1.0 / np.sqrt(c0 * c0 + c1 * c1 + c2 * c2 + c3 * c3)
            cand = (c0 * rn, c1 * rn, c2 * rn, c3 * rn)
            Pc = _cubic(C, cand)
            if Pc > P:
                u = cand
                P = Pc
                moved = True
                break
            t *= 0.5
        if not moved:
            break
    return P, res, it + 1, u


@inline
def _coeffs1(S, C):
    """C (20,) with P(u) = C @ monomials(u) (multiplicity 1, 3 or 6 times S_ijk, i ≤ j ≤ k) for one S."""
    m = 0
    for i in range(4):
        for j in range(i, 4):
            for k in range(j, 4):
                if i == j and j == k:
                    mult = 1.0
                elif i == j or j == k:
                    mult = 3.0
                else:
                    mult = 6.0
                C[m] = mult * S[i, j, k]
                m += 1


@kernel
def _monomial_coeffs(S, C):
    """C (N, 20) with P(u) = C @ monomials(u), per pose."""
    for n in range(S.shape[0]):
        _coeffs1(S[n], C[n])


@inline
def _argmax_candidates(Pk, rr, cand):
    """(k0, amax, nc): k0 the index of the largest |Pk| by numpy's argmax rule (the first NaN if any, else the
    first largest), amax = |Pk[k0]|, and cand[:nc] (in index order) the directions above rr × the running
    maximum of |P| where they are scanned (all directions if rr ≤ 0). The running maximum never exceeds
    amax, so cand holds every direction above any threshold ≥ rr·amax."""
    k0 = 0
    amax = -1.0
    lim = -1.0
    nc = 0
    for k in range(Pk.shape[0]):
        a = abs(Pk[k])
        if a > amax:
            amax = a
            k0 = k
            if rr > 0:
                lim = rr * a
        elif not (a == a):
            return k, a, 0
        cand[nc] = k  # branch-free: every index is written, the count moves past those listed
        nc += a > lim
    return k0, amax, nc


@inline
def _maximise1(Sn, Cn, Pk, U, NB, n_starts, tol, max_iter, cos_sep, restart_ratio, found, E, Vv, cand, nu_n,
               iters):
    """Refinement and restarts at one pose (tensor Sn (4, 4, 4)), given P at the K design directions Pk (K,):
    returns (λ, residual) and writes the maximiser into nu_n (4,). A restart starts only from a discrete
    local maximum of |P| (not below any design neighbour NB[k], padded with −1), so directions on the flank
    of a basin already climbed are not refined again. found (8, 4), E, Vv (4, 4) and cand (K + 1,) int64 are
    scratch; Cn (20,) are Sn's monomial coefficients."""
    best_P = -np.inf
    best_r = 0.0
    nf = 0
    rr = (1.0 - 1e-12) * restart_ratio
    k0, amax, nc = _argmax_candidates(Pk, rr, cand)
    for s in range(n_starts):
        # the best design direction farther than the separation from every maximiser found so far, a
        # discrete local maximum, and (for a restart) above restart_ratio × the best maximum: the first by
        # index among equals. Only listed directions above the threshold and above the best one so far are
        # tested
        kbest = -1
        if s == 0:  # the plain argmax of |P|, k0
            if np.isfinite(Pk[k0]):
                kbest = k0
        else:
            lim = restart_ratio * best_P
            if s == 1 and rr > 0 and not (lim >= rr * amax):
                # the list is complete above lim only if lim ≥ rr·amax: the refinement only ascends from
                # |P(k0)| = amax, so best_P < (1 − 1e-12)·amax only where P's rounding cancels; then all
                for kk in range(Pk.shape[0]):
                    cand[kk] = kk
                nc = Pk.shape[0]
            for ci in range(nc):
                kk = cand[ci]
                a = abs(Pk[kk])
                if not (a > lim):
                    continue
                excluded = False
                for f in range(nf):
                    d = (found[f, 0] * U[kk, 0] + found[f, 1] * U[kk, 1] + found[f, 2] * U[kk, 2]
                         + found[f, 3] * U[kk, 3])
                    if abs(d) > cos_sep:
                        excluded = True
                        break
                if excluded:
                    continue
                for jn in range(NB.shape[1]):  # a discrete local maximum of |P| only
                    j = NB[kk, jn]
                    if j < 0:
                        break
                    if abs(Pk[j]) > a:
                        excluded = True
                        break
                if not excluded:
                    lim = a
                    kbest = kk
        if kbest < 0:
            break
        sg = 1.0 if Pk[kbest] >= 0 else -1.0
        u = (sg * U[kbest, 0], sg * U[kbest, 1], sg * U[kbest, 2], sg * U[kbest, 3])
        if s == 0:
            P, r, it, u = _refine1(Sn, Cn, u, tol, max_iter, E, Vv)
        else:
            # a restart: a few Newton steps settle its basin (quadratic convergence); refine fully
            # only if it climbs above the best maximum so far
            P, r, it, u = _refine1(Sn, Cn, u, tol, 6, E, Vv)
            if P > best_P and r > tol:
                P, r, it2, u = _refine1(Sn, Cn, u, tol, max_iter, E, Vv)
                it += it2
        iters[0] = max(iters[0], it)
        if P > best_P:
            best_P = P
            best_r = r
            for i in range(4):
                nu_n[i] = u[i]
        for i in range(4):
            found[nf, i] = u[i]
        nf += 1
    if nf == 0:  # only for a non-finite tensor
        for i in range(4):
            nu_n[i] = np.nan
        return np.nan, np.nan
    return best_P, best_r


@kernel
def _maximise_kernel(S, C, U, PK, NB, n_starts, tol, max_iter, cos_sep, restart_ratio, lam, nu, resid, iters):
    """:func:`_maximise1` per pose, given P at the K design directions (PK (N, K), one BLAS product)."""
    found = np.zeros((8, 4))
    E = np.zeros((4, 4))
    Vv = np.zeros((4, 4))
    cand = np.zeros(U.shape[0] + 1, dtype=np.int64)
    for n in range(S.shape[0]):
        lam[n], resid[n] = _maximise1(S[n], C[n], PK[n], U, NB, n_starts, tol, max_iter, cos_sep, restart_ratio,
                                      found, E, Vv, cand, nu[n], iters)


@kernel
def _tensor_coeffs_kernel(q, p, dirs, pair_i, pair_j, S, C):
    """The leg-power tensor S (N, 4, 4, 4) (:func:`.dynamics.pose_tensor`) and its monomial coefficients C
    (N, 20) at poses q (N, 4)."""
    L0, MV, A, T = tensor_scratch()
    for n in range(q.shape[0]):
        X0, Y0, _ = frame_values(np.sin(q[n, 1]), np.cos(q[n, 1]), np.sin(q[n, 2]), np.cos(q[n, 2]),
                                 np.sin(q[n, 3]), np.cos(q[n, 3]))
        pose_tensor(q[n, 0], X0, Y0, p, dirs, pair_i, pair_j, L0, MV, A, T, S[n])
        _coeffs1(S[n], C[n])


@kernel
def _coeffs_f32(C, C32):
    """C32 = C in single precision for the global search product; False where a pose's largest |coefficient|
    is not inside (1e-30, 1e30) (single precision would overflow, underflow, or C is not finite: then the
    caller's product runs in double precision, as the numpy reference's)."""
    for n in range(C.shape[0]):
        cm = 0.0
        for m in range(C.shape[1]):
            a = abs(C[n, m])
            C32[n, m] = C[n, m]
            if not (a <= cm):  # NaN propagates
                cm = a
        if not (1e-30 < cm < 1e30):
            return False
    return True


def _search_product(C, M, M32, C32, PK, PK32):
    """P at the K design directions for the monomial coefficients C (m, 20): C @ M as one BLAS product, in
    single precision where :func:`_coeffs_f32` allows (sgemm takes half of dgemm's 0.38 µs a pose; the
    product only ranks directions for the argmax and the restart candidates, every refinement and λ are in
    double precision: λ_pt at the 11,540 feasible `standard` poses of (0.83, 0.46) came out bitwise equal).
    Returns the (m, K) block."""
    m = C.shape[0]
    if _coeffs_f32(C, C32[:m]):
        np.matmul(C32[:m], M32, out=PK32[:m])
        return PK32[:m]
    np.matmul(C, M, out=PK[:m])
    return PK[:m]


#: Poses per BLAS product C @ M in :func:`maximise_power_fast` (keeps the (chunk, K) block in cache).
MAXIMISE_CHUNK = 512
#: Poses per chunk of :func:`lambda_fast`.
LAMBDA_CHUNK = 256


@functools.lru_cache(maxsize=1)
def _blas_controller():
    try:
        from threadpoolctl import ThreadpoolController
    except ImportError:  # pragma: no cover - a declared dependency
        return None
    return ThreadpoolController()


def _one_blas_thread():
    """A context holding BLAS to one thread: these products are small, and the callers run one design
    per process (sweeps, workers), where a threaded BLAS would oversubscribe the cores. ~4 µs per use."""
    c = _blas_controller()
    return contextlib.nullcontext() if c is None else c.limit(limits=1, user_api="blas")


def maximise_power_fast(S: np.ndarray, U: np.ndarray, M: np.ndarray, NB: np.ndarray, n_starts: int, tol: float,
                        max_iter: int, separation: float, restart_ratio: float):
    """(λ on the unit sphere, maximiser, residual) per pose: compiled twin of the objectives' maximiser.
    The global search C (chunk, 20) @ M (20, K) is a BLAS product (:func:`_search_product`; dgemm took
    0.25-0.38 µs per pose single-threaded, the compiled loops tried 0.9-1.7 µs). Returns (λ, maximiser, residual, most refinement iterations)."""
    S = np.ascontiguousarray(S, dtype=float)
    N = S.shape[0]
    U = np.ascontiguousarray(U)
    M = np.ascontiguousarray(M)
    lam = np.empty(N)
    nu = np.empty((N, 4))
    res = np.empty(N)
    C = np.empty((N, 20))
    _monomial_coeffs(S, C)
    n0 = min(N, MAXIMISE_CHUNK)
    PK, PK32, C32 = np.empty((n0, M.shape[1])), np.empty((n0, M.shape[1]), np.float32), np.empty((n0, 20), np.float32)
    M32 = M.astype(np.float32)
    n_starts = int(min(n_starts, 8))
    cos_sep = float(np.cos(separation))
    iters = np.zeros(1, dtype=np.int64)
    with _one_blas_thread():
        for s0 in range(0, N, MAXIMISE_CHUNK):
            s1 = min(N, s0 + MAXIMISE_CHUNK)
            pk = _search_product(C[s0:s1], M, M32, C32, PK, PK32)
            _maximise_kernel(S[s0:s1], C[s0:s1], U, pk, NB, n_starts, float(tol), int(max_iter), cos_sep,
                             float(restart_ratio), lam[s0:s1], nu[s0:s1], res[s0:s1], iters)
    return lam, nu, res, int(iters[0])


def lambda_fast(model, q: np.ndarray, U: np.ndarray, M: np.ndarray, NB: np.ndarray, n_starts: int, tol: float,
                max_iter: int, separation: float, restart_ratio: float):
    """(λ on the unit sphere, maximiser, residual, most refinement iterations) per pose q (N, 4), twist
    convention: the leg-power tensor of :func:`.dynamics.leg_power_tensor_fast` and the maximiser of
    :func:`maximise_power_fast`, per chunk of LAMBDA_CHUNK poses (tensor, coefficients and the (chunk, K)
    block stay in cache; no (N, 4, 4, 4) array)."""
    q = np.ascontiguousarray(q, dtype=float)
    N = q.shape[0]
    lam = np.empty(N)
    nu = np.empty((N, 4))
    res = np.empty(N)
    iters = np.zeros(1, dtype=np.int64)
    n0 = min(N, LAMBDA_CHUNK)
    S = np.empty((n0, 4, 4, 4))
    C = np.empty((n0, 20))
    PK, PK32, C32 = np.empty((n0, M.shape[1])), np.empty((n0, M.shape[1]), np.float32), np.empty((n0, 20), np.float32)
    M32 = M.astype(np.float32)
    p = pack(model)
    args = (int(min(n_starts, 8)), float(tol), int(max_iter), float(np.cos(separation)), float(restart_ratio))
    with _one_blas_thread():
        for s0 in range(0, N, LAMBDA_CHUNK):
            s1 = min(N, s0 + LAMBDA_CHUNK)
            m = s1 - s0
            _tensor_coeffs_kernel(q[s0:s1], p, _DIRS, _PAIR_I, _PAIR_J, S[:m], C[:m])
            pk = _search_product(C[:m], M, M32, C32, PK, PK32)
            _maximise_kernel(S[:m], C[:m], U, pk, NB, *args, lam[s0:s1], nu[s0:s1], res[s0:s1], iters)
    return lam, nu, res, int(iters[0])
