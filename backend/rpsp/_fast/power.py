"""Compiled twin of rpsp.objectives.power's λ_pt maximiser (the same algorithm, per pose in registers)."""

from __future__ import annotations

import contextlib
import functools

import numpy as np

from ._eig import sym_eig
from ._numba import kernel


@kernel
def _cubic(S, u):
    p = 0.0
    for i in range(4):
        for j in range(4):
            sij = 0.0
            for k in range(4):
                sij += S[i, j, k] * u[k]
            p += sij * u[i] * u[j]
    return p


@kernel
def _refine1(S, u, tol, max_iter, W):
    """Riemannian Newton ascent of P(u) = S(u,u,u) on S³ with backtracking (the saddle-free Newton step of
    the numpy reference where the tangent Hessian is not negative definite). Returns (P, residual,
    iterations); u is updated in place. W (8, 4, 4) is the caller's scratch space."""
    g = W[0, 0]
    cand = W[0, 1]
    v = W[0, 2]
    gt = W[0, 3]
    dvec = W[1, 0]
    y = W[1, 1]
    H = W[2]
    B = W[3]
    Ht = W[4]
    L = W[5]
    P = _cubic(S, u)
    res = 1.0
    it = 0
    for it in range(max_iter):
        for i in range(4):
            gi = 0.0
            for j in range(4):
                hij = 0.0
                for k in range(4):
                    hij += S[i, j, k] * u[k]
                H[i, j] = 6.0 * hij
                gi += hij * u[j]
            g[i] = 3.0 * gi
        mu = 0.0
        gn = 0.0
        for i in range(4):
            mu += g[i] * u[i]
            gn += g[i] * g[i]
        gn = np.sqrt(gn)
        tn = 0.0
        for i in range(4):
            tn += (g[i] - mu * u[i]) ** 2
        res = np.sqrt(tn) / gn if gn > 0 else 0.0
        if res <= tol:
            break
        # tangent basis: the three coordinate axes other than u's largest, Gram-Schmidt against u
        imax = 0
        for i in range(1, 4):
            if abs(u[i]) > abs(u[imax]):
                imax = i
        col = 0
        for e in range(4):
            if e == imax:
                continue
            for i in range(4):
                v[i] = 0.0
            v[e] = 1.0
            d = u[e]
            for i in range(4):
                v[i] -= d * u[i]
            for c in range(col):
                d = 0.0
                for i in range(4):
                    d += v[i] * B[i, c]
                for i in range(4):
                    v[i] -= d * B[i, c]
            nv = 0.0
            for i in range(4):
                nv += v[i] * v[i]
            nv = np.sqrt(nv)
            for i in range(4):
                B[i, col] = v[i] / nv
            col += 1
        # tangent gradient and Riemannian Hessian Bᵀ(H − μ I)B
        for a in range(3):
            s = 0.0
            for i in range(4):
                s += B[i, a] * g[i]
            gt[a] = s
            for b in range(3):
                s = 0.0
                for i in range(4):
                    for j in range(4):
                        s += B[i, a] * H[i, j] * B[j, b]
                    s -= mu * B[i, a] * B[i, b]
                Ht[a, b] = s
        # Cholesky of −Ht: negative definite → Newton step, else the saddle-free step below
        for a in range(4):
            for b in range(4):
                L[a, b] = 0.0
        ok = True
        for a in range(3):
            for b in range(a + 1):
                s = -Ht[a, b]
                for c in range(b):
                    s -= L[a, c] * L[b, c]
                if a == b:
                    if s <= 1e-14 * (abs(Ht[0, 0]) + abs(Ht[1, 1]) + abs(Ht[2, 2]) + 1e-300):
                        ok = False
                        break
                    L[a, a] = np.sqrt(s)
                else:
                    L[a, b] = s / L[b, b]
            if not ok:
                break
        for a in range(4):
            dvec[a] = 0.0
            y[a] = 0.0
        if ok:
            for a in range(3):
                s = gt[a]
                for c in range(a):
                    s -= L[a, c] * y[c]
                y[a] = s / L[a, a]
            for a in range(2, -1, -1):
                s = y[a]
                for c in range(a + 1, 3):
                    s -= L[c, a] * dvec[c]
                dvec[a] = s / L[a, a]
        else:
            # saddle-free Newton, as the numpy reference: d = V·diag(1/max(|w|, δ))·Vᵀ·g_t over the tangent
            # Hessian's eigenpairs (3×3 cyclic Jacobi), an ascent direction with Newton's scaling
            E = W[6]
            Vv = W[7]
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
        if dn > 0.5:
            for a in range(3):
                dvec[a] *= 0.5 / dn
        t = 1.0
        moved = False
        for _ in range(12):
            nc = 0.0
            for i in range(4):
                cand[i] = u[i] + t * (B[i, 0] * dvec[0] + B[i, 1] * dvec[1] + B[i, 2] * dvec[2])
                nc += cand[i] * cand[i]
            nc = np.sqrt(nc)
            for i in range(4):
                cand[i] /= nc
            Pc = _cubic(S, cand)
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


@kernel
def _monomial_coeffs(S, C):
    """C (N, 20) with P(u) = C @ monomials(u) (multiplicity 1, 3 or 6 times S_ijk, i ≤ j ≤ k)."""
    for n in range(S.shape[0]):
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
                    C[n, m] = mult * S[n, i, j, k]
                    m += 1


@kernel
def _maximise_kernel(S, U, PK, K0, NB, n_starts, tol, max_iter, cos_sep, restart_ratio, lam, nu, resid, iters):
    """Refinement and restarts per pose, given P at the K design directions (PK (N, K), one BLAS product).
    A restart starts only from a discrete local maximum of |P| (not below any design neighbour NB[k],
    padded with −1), so directions on the flank of a basin already climbed are not refined again."""
    N = S.shape[0]
    K = U.shape[0]
    u = np.zeros(4)
    found = np.zeros((8, 4))
    W = np.zeros((8, 4, 4))
    for n in range(N):
        Sn = S[n]
        Pk = PK[n]
        best_P = -np.inf
        best_r = 0.0
        nf = 0
        for s in range(n_starts):
            # the best design direction farther than the separation from every maximiser found so far,
            # and (for a restart) above restart_ratio × the best maximum: the threshold is tested first,
            # so the distance test runs only for the few directions that pass it
            kbest = -1
            if s == 0:  # the plain argmax of |P|, K0 (numpy's SIMD argmax over the chunk)
                if np.isfinite(Pk[K0[n]]):
                    kbest = K0[n]
            else:
                thr = restart_ratio * best_P
                abest = -np.inf
                for kk in range(K):
                    a = abs(Pk[kk])
                    if a <= abest or a <= thr:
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
                        abest = a
                        kbest = kk
            if kbest < 0:
                break
            sg = 1.0 if Pk[kbest] >= 0 else -1.0
            for i in range(4):
                u[i] = sg * U[kbest, i]
            if s == 0:
                P, r, it = _refine1(Sn, u, tol, max_iter, W)
            else:
                # a restart: a few Newton steps settle its basin (quadratic convergence); refine fully
                # only if it climbs above the best maximum so far
                P, r, it = _refine1(Sn, u, tol, 6, W)
                if P > best_P and r > tol:
                    P, r, it2 = _refine1(Sn, u, tol, max_iter, W)
                    it += it2
            iters[0] = max(iters[0], it)
            if P > best_P:
                best_P = P
                best_r = r
                for i in range(4):
                    nu[n, i] = u[i]
            for i in range(4):
                found[nf, i] = u[i]
            nf += 1
        lam[n] = best_P if nf > 0 else np.nan  # nf = 0 only for a non-finite tensor
        resid[n] = best_r if nf > 0 else np.nan
        if nf == 0:
            for i in range(4):
                nu[n, i] = np.nan


#: Poses per BLAS product C @ M in :func:`maximise_power_fast` (keeps the (chunk, K) block in cache).
MAXIMISE_CHUNK = 512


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
    AK = np.empty_like(PK)
    n_starts = int(min(n_starts, 8))
    cos_sep = float(np.cos(separation))
    iters = np.zeros(1, dtype=np.int64)
    with _one_blas_thread():
        for s0 in range(0, N, MAXIMISE_CHUNK):
            s1 = min(N, s0 + MAXIMISE_CHUNK)
            pk = PK[:s1 - s0]
            np.matmul(C[s0:s1], M, out=pk)
            ak = np.abs(pk, out=AK[:s1 - s0])
            k0 = ak.argmax(axis=1)
            _maximise_kernel(S[s0:s1], U, pk, k0, NB, n_starts, float(tol), int(max_iter), cos_sep,
                             float(restart_ratio), lam[s0:s1], nu[s0:s1], res[s0:s1], iters)
    return lam, nu, res, int(iters[0])
