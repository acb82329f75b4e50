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
def _cubic(C, u):
    """P(u) from the 20 monomial coefficients C (i ≤ j ≤ k, :func:`_coeffs1`'s order)."""
    p = 0.0
    m = 0
    for i in range(4):
        for j in range(i, 4):
            uij = u[i] * u[j]
            for k in range(j, 4):
                p += C[m] * (uij * u[k])
                m += 1
    return p


@kernel
def _refine1(S, C, u, tol, max_iter, W):
    """Riemannian Newton ascent of P(u) = S(u,u,u) on S³ with backtracking (the saddle-free Newton step of
    the numpy reference where the tangent Hessian is not negative definite), in the numpy reference's
    Householder tangent basis. Uses S's symmetry (10 distinct rows S_ij·) for ∇P and ∇²P, and the 20 monomial
    coefficients C for P. Returns (P, residual, iterations); u is updated in place. W (8, 4, 4) is the
    caller's scratch space."""
    g = W[0, 0]
    cand = W[0, 1]
    v = W[0, 2]
    gt = W[0, 3]
    dvec = W[1, 0]
    y = W[1, 1]
    step = W[1, 2]
    H = W[2]
    B = W[3]
    Ht = W[4]
    L = W[5]
    HB = W[6]
    P = _cubic(C, u)
    res = 1.0
    it = 0
    for it in range(max_iter):
        # H = ∇²P = 6 S·u, ∇P = 3 S·u·u = ½ H u
        for i in range(4):
            for j in range(i, 4):
                hij = 6.0 * (S[i, j, 0] * u[0] + S[i, j, 1] * u[1] + S[i, j, 2] * u[2] + S[i, j, 3] * u[3])
                H[i, j] = hij
                H[j, i] = hij
        for i in range(4):
            g[i] = 0.5 * (H[i, 0] * u[0] + H[i, 1] * u[1] + H[i, 2] * u[2] + H[i, 3] * u[3])
        mu = g[0] * u[0] + g[1] * u[1] + g[2] * u[2] + g[3] * u[3]
        gn = np.sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2] + g[3] * g[3])
        tn = 0.0
        for i in range(4):
            tn += (g[i] - mu * u[i]) ** 2
        res = np.sqrt(tn) / gn if gn > 0 else 0.0
        if res <= tol:
            break
        # tangent basis: columns 0..2 of the Householder reflection I − β v vᵀ, v = u + sign(u₃) e₃, that maps
        # e₃ to ∓u (as the numpy reference's _tangent_basis)
        for i in range(4):
            v[i] = u[i]
        v[3] += 1.0 if u[3] >= 0 else -1.0
        beta = 2.0 / (v[0] * v[0] + v[1] * v[1] + v[2] * v[2] + v[3] * v[3])
        for i in range(4):
            for a in range(3):
                B[i, a] = (1.0 if i == a else 0.0) - beta * v[i] * v[a]
        # tangent gradient and Riemannian Hessian Bᵀ(H − μ I)B
        for i in range(4):
            for a in range(3):
                HB[i, a] = (H[i, 0] * B[0, a] + H[i, 1] * B[1, a] + H[i, 2] * B[2, a] + H[i, 3] * B[3, a]
                            - mu * B[i, a])
        for a in range(3):
            gt[a] = B[0, a] * g[0] + B[1, a] * g[1] + B[2, a] * g[2] + B[3, a] * g[3]
            for b in range(a, 3):
                hab = B[0, a] * HB[0, b] + B[1, a] * HB[1, b] + B[2, a] * HB[2, b] + B[3, a] * HB[3, b]
                Ht[a, b] = hab
                Ht[b, a] = hab
        # Cholesky of −Ht: negative definite → Newton step, else the saddle-free step below
        ok = True
        for a in range(3):
            for b in range(a + 1):
                sm = -Ht[a, b]
                for c in range(b):
                    sm -= L[a, c] * L[b, c]
                if a == b:
                    if sm <= 1e-14 * (abs(Ht[0, 0]) + abs(Ht[1, 1]) + abs(Ht[2, 2]) + 1e-300):
                        ok = False
                        break
                    L[a, a] = np.sqrt(sm)
                else:
                    L[a, b] = sm / L[b, b]
            if not ok:
                break
        if ok:
            for a in range(3):
                sm = gt[a]
                for c in range(a):
                    sm -= L[a, c] * y[c]
                y[a] = sm / L[a, a]
            for a in range(2, -1, -1):
                sm = y[a]
                for c in range(a + 1, 3):
                    sm -= L[c, a] * dvec[c]
                dvec[a] = sm / L[a, a]
        else:
            # saddle-free Newton, as the numpy reference: d = V·diag(1/max(|w|, δ))·Vᵀ·g_t over the tangent
            # Hessian's eigenpairs (3×3 cyclic Jacobi), an ascent direction with Newton's scaling
            E = W[7]
            Vv = L
            for a in range(3):
                for b in range(3):
                    E[a, b] = Ht[a, b]
            sym_eig(E, Vv, 3)
            wmax = max(abs(E[0, 0]), abs(E[1, 1]), abs(E[2, 2]))
            delta = 1e-8 * (wmax + gn) + 1e-300
            for a in range(3):
                dvec[a] = 0.0
            for c in range(3):
                proj = Vv[0, c] * gt[0] + Vv[1, c] * gt[1] + Vv[2, c] * gt[2]
                coef = proj / max(abs(E[c, c]), delta)
                for a in range(3):
                    dvec[a] += coef * Vv[a, c]
        dn = np.sqrt(dvec[0] ** 2 + dvec[1] ** 2 + dvec[2] ** 2)
        if dn < 1e-13:  # stationary to rounding
            break
        sc = 0.5 / dn if dn > 0.5 else 1.0
        for i in range(4):
            step[i] = sc * (B[i, 0] * dvec[0] + B[i, 1] * dvec[1] + B[i, 2] * dvec[2])
        t = 1.0
        moved = False
        for _ in range(12):
            nc = 0.0
            for i in range(4):
                cand[i] = u[i] + t * step[i]
                nc += cand[i] * cand[i]
            rn = 1.0 / np.sqrt(nc)
            for i in range(4):
                cand[i] *= rn
            Pc = _cubic(C, cand)
            if Pc > P:
                for i in range(4):
                    u[i] = cand[i]
                P = Pc
                moved = True
                break
            t *= 0.5
        if not moved:
            break
    return P, res, it + 1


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
def _maximise1(Sn, Cn, Pk, k0, U, NB, n_starts, tol, max_iter, cos_sep, restart_ratio, u, found, W, cand, nu_n,
               iters):
    """Refinement and restarts at one pose (tensor Sn (4, 4, 4)), given P at the K design directions Pk (K,)
    and the index k0 of the largest |P|: returns (λ, residual) and writes the maximiser into nu_n (4,). A
    restart starts only from a discrete local maximum of |P| (not below any design neighbour NB[k], padded
    with −1), so directions on the flank of a basin already climbed are not refined again. u (4,), found
    (8, 4), W (8, 4, 4) and cand (K + 1,) int64 are scratch; Cn (20,) are Sn's monomial coefficients."""
    best_P = -np.inf
    best_r = 0.0
    nf = 0
    nc = 0
    for s in range(n_starts):
        # the best design direction farther than the separation from every maximiser found so far, a
        # discrete local maximum, and (for a restart) above restart_ratio × the best maximum. The directions
        # above the first restart's threshold are listed once (cand, in index order); the threshold only
        # grows and the maximisers found only accumulate, so a direction that fails a test fails it at
        # every later restart and leaves the list: the same choice as a scan over all K directions
        kbest = -1
        if s == 0:  # the plain argmax of |P|, k0
            if np.isfinite(Pk[k0]):
                kbest = k0
        else:
            thr = restart_ratio * best_P
            if s == 1:  # branch-free: every index is written, the count moves past those above thr
                for kk in range(Pk.shape[0]):
                    cand[nc] = kk
                    nc += abs(Pk[kk]) > thr
            abest = -np.inf
            keep = 0
            for ci in range(nc):
                kk = cand[ci]
                a = abs(Pk[kk])
                if a <= abest:
                    cand[keep] = kk
                    keep += 1
                    continue
                excluded = a <= thr
                for f in range(nf):
                    if excluded:
                        break
                    d = (found[f, 0] * U[kk, 0] + found[f, 1] * U[kk, 1] + found[f, 2] * U[kk, 2]
                         + found[f, 3] * U[kk, 3])
                    if abs(d) > cos_sep:
                        excluded = True
                for jn in range(NB.shape[1]):  # a discrete local maximum of |P| only
                    if excluded:
                        break
                    j = NB[kk, jn]
                    if j < 0:
                        break
                    if abs(Pk[j]) > a:
                        excluded = True
                if not excluded:
                    abest = a
                    kbest = kk
                    cand[keep] = kk
                    keep += 1
            nc = keep
        if kbest < 0:
            break
        sg = 1.0 if Pk[kbest] >= 0 else -1.0
        for i in range(4):
            u[i] = sg * U[kbest, i]
        if s == 0:
            P, r, it = _refine1(Sn, Cn, u, tol, max_iter, W)
        else:
            # a restart: a few Newton steps settle its basin (quadratic convergence); refine fully
            # only if it climbs above the best maximum so far
            P, r, it = _refine1(Sn, Cn, u, tol, 6, W)
            if P > best_P and r > tol:
                P, r, it2 = _refine1(Sn, Cn, u, tol, max_iter, W)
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


@inline
def _argmax_abs(Pk):
    """The index of the largest |Pk| by numpy's argmax rule: the first NaN if any, else the first largest."""
    k0 = 0
    amax = -1.0
    for k in range(Pk.shape[0]):
        a = abs(Pk[k])
        if a > amax:
            amax = a
            k0 = k
        elif not (a == a):
            return k
    return k0


@kernel
def _maximise_kernel(S, C, U, PK, NB, n_starts, tol, max_iter, cos_sep, restart_ratio, lam, nu, resid, iters):
    """:func:`_maximise1` per pose, given P at the K design directions (PK (N, K), one BLAS product)."""
    u = np.zeros(4)
    found = np.zeros((8, 4))
    W = np.zeros((8, 4, 4))
    cand = np.zeros(U.shape[0] + 1, dtype=np.int64)
    for n in range(S.shape[0]):
        lam[n], resid[n] = _maximise1(S[n], C[n], PK[n], _argmax_abs(PK[n]), U, NB, n_starts, tol, max_iter,
                                      cos_sep, restart_ratio, u, found, W, cand, nu[n], iters)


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
    The global search C (chunk, 20) @ M (20, K) is a BLAS product (0.25 µs per pose single-threaded; the
    compiled loops tried took 0.9-1.7 µs). Returns (λ, maximiser, residual, most refinement iterations)."""
    S = np.ascontiguousarray(S, dtype=float)
    N = S.shape[0]
    U = np.ascontiguousarray(U)
    M = np.ascontiguousarray(M)
    lam = np.empty(N)
    nu = np.empty((N, 4))
    res = np.empty(N)
    C = np.empty((N, 20))
    _monomial_coeffs(S, C)
    PK = np.empty((min(N, MAXIMISE_CHUNK), M.shape[1]))
    n_starts = int(min(n_starts, 8))
    cos_sep = float(np.cos(separation))
    iters = np.zeros(1, dtype=np.int64)
    with _one_blas_thread():
        for s0 in range(0, N, MAXIMISE_CHUNK):
            s1 = min(N, s0 + MAXIMISE_CHUNK)
            pk = PK[:s1 - s0]
            np.matmul(C[s0:s1], M, out=pk)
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
    PK = np.empty((n0, M.shape[1]))
    p = pack(model)
    args = (int(min(n_starts, 8)), float(tol), int(max_iter), float(np.cos(separation)), float(restart_ratio))
    with _one_blas_thread():
        for s0 in range(0, N, LAMBDA_CHUNK):
            s1 = min(N, s0 + LAMBDA_CHUNK)
            m = s1 - s0
            _tensor_coeffs_kernel(q[s0:s1], p, _DIRS, _PAIR_I, _PAIR_J, S[:m], C[:m])
            np.matmul(C[:m], M, out=PK[:m])
            _maximise_kernel(S[:m], C[:m], U, PK[:m], NB, *args, lam[s0:s1], nu[s0:s1], res[s0:s1], iters)
    return lam, nu, res, int(iters[0])
