"""λ_pt (eq. 90): the maximum of |P_trans(ν)| over ‖ν‖ = D, for many poses at once.

P_trans(ν) = Σ S_ijk ν_i ν_j ν_k is a cubic form (``rpsp.dynamics.leg_power_tensor`` gives the symmetric
S). It is odd, so max |P| over the sphere equals max P, and a hemisphere of directions suffices for the
global search. The maximiser:

1. **Global search.** A fixed spherical design of ``N_DIRECTIONS`` antipodal pairs (the 120 vertices of
   the 600-cell, an 11-design on S³, under several fixed rotations; one of each pair is kept) is
   evaluated for every pose as one matrix product ``C (N, 20) @ M (20, K)`` of the 20 cubic monomials'
   coefficients with the monomials of the directions.
2. **Refinement.** The best direction, and up to ``n_starts − 1`` further discrete local maxima of the
   design values, are refined per pose by saddle-free Riemannian Newton on S³ (KKT system of eq. 88;
   |eigenvalues| of the tangent Hessian, so every step ascends) with backtracking, until the tangential
   gradient ‖∇P − (∇P·ν)ν‖ (eq. 89: ∇P = 2λν) is below ``tol``·‖∇P‖.

λ_pt(D) = D³·max_{‖u‖=1} P(u).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from itertools import combinations_with_replacement, permutations

import numpy as np

from .. import _fast

#: The 20 cubic monomials u_i u_j u_k (i ≤ j ≤ k) and their multiplicities in Σ S_ijk u_i u_j u_k.
MONOMIALS = np.array(list(combinations_with_replacement(range(4), 3)))
MULTIPLICITY = np.array([len(set(permutations(m))) for m in map(tuple, MONOMIALS)], dtype=float)

#: Number of fixed 600-cell rotations making up the search design (60 hemisphere directions each).
N_ROTATIONS = 5


def _cell600() -> np.ndarray:
    """The 120 unit vertices of the 600-cell (a spherical 11-design on S³)."""
    pts = []
    for i in range(4):
        for s in (1.0, -1.0):
            v = np.zeros(4)
            v[i] = s
            pts.append(v)
    for signs in np.ndindex(2, 2, 2, 2):
        pts.append(0.5 * (1 - 2 * np.array(signs, dtype=float)))
    phi = (1 + 5 ** 0.5) / 2
    base = np.array([phi, 1.0, 1 / phi, 0.0]) / 2
    even = [p for p in permutations(range(4))
            if sum(1 for a in range(4) for b in range(a + 1, 4) if p[a] > p[b]) % 2 == 0]
    for p in even:
        for signs in np.ndindex(2, 2, 2):
            v = base.copy()
            v[:3] *= 1 - 2 * np.array(signs, dtype=float)
            pts.append(v[list(p)])
    P = np.unique(np.round(np.array(pts), 12), axis=0)
    assert P.shape == (120, 4)
    return P


def _canonical_hemisphere(V: np.ndarray) -> np.ndarray:
    """One of each antipodal pair: the sign that makes the first nonzero coordinate positive."""
    first = np.argmax(np.abs(V) > 1e-9, axis=1)
    V = V * np.sign(V[np.arange(len(V)), first])[:, None]
    return np.unique(np.round(V, 12), axis=0)


@lru_cache(maxsize=None)
def search_directions(n_rotations: int = N_ROTATIONS) -> np.ndarray:
    """Hemisphere directions (K, 4): the 600-cell under ``n_rotations`` fixed (seeded) rotations, one of
    each antipodal pair (60 per copy). A union of rotated t-designs is again a t-design."""
    V = _canonical_hemisphere(_cell600())
    assert V.shape == (60, 4)
    rng = np.random.default_rng(20220611)
    out = [V]
    for _ in range(n_rotations - 1):
        Q, R = np.linalg.qr(rng.normal(size=(4, 4)))
        out.append(V @ (Q * np.sign(np.diag(R))).T)
    D = np.ascontiguousarray(np.concatenate(out))
    D.setflags(write=False)
    return D


@lru_cache(maxsize=None)
def _monomial_matrix(n_rotations: int = N_ROTATIONS) -> np.ndarray:
    U = search_directions(n_rotations)
    M = U[:, MONOMIALS[:, 0]] * U[:, MONOMIALS[:, 1]] * U[:, MONOMIALS[:, 2]]
    M = np.ascontiguousarray(M.T)  # (20, K)
    M.setflags(write=False)
    return M


#: Two design directions are neighbours within this angle (rad; with ±u identified): 7-16 neighbours each.
NEIGHBOUR_ANGLE = 0.5


@lru_cache(maxsize=None)
def _neighbours(n_rotations: int = N_ROTATIONS, angle: float = NEIGHBOUR_ANGLE) -> np.ndarray:
    """NB (K, n_max) int64: the design neighbours of each direction (|u·v| > cos angle), padded with −1."""
    U = search_directions(n_rotations)
    G = np.abs(U @ U.T)
    np.fill_diagonal(G, 0.0)
    close = G > np.cos(angle)
    n_max = int(close.sum(axis=1).max())
    NB = np.full((len(U), n_max), -1, dtype=np.int64)
    for k, row in enumerate(close):
        idx = np.flatnonzero(row)
        NB[k, :len(idx)] = idx
    NB.setflags(write=False)
    return NB


def monomial_coefficients(S: np.ndarray) -> np.ndarray:
    """C (N, 20) with P(u) = C @ monomials(u)."""
    return S[:, MONOMIALS[:, 0], MONOMIALS[:, 1], MONOMIALS[:, 2]] * MULTIPLICITY


def monomials(u: np.ndarray) -> np.ndarray:
    """The 20 cubic monomials of u (N, 4) → (N, 20)."""
    return u[:, MONOMIALS[:, 0]] * u[:, MONOMIALS[:, 1]] * u[:, MONOMIALS[:, 2]]


def cubic_form(S: np.ndarray, u: np.ndarray, C: np.ndarray | None = None) -> np.ndarray:
    """P(u) = Σ S_ijk u_i u_j u_k for S (N,4,4,4), u (N,4) (C: precomputed monomial coefficients)."""
    C = monomial_coefficients(S) if C is None else C
    return np.sum(C * monomials(u), axis=1)


def cubic_gradient(S: np.ndarray, u: np.ndarray) -> np.ndarray:
    """∇P(u) = 3·S·u·u (N, 4)."""
    N = S.shape[0]
    Su = np.matmul(S.reshape(N, 16, 4), u[:, :, None]).reshape(N, 4, 4)
    return 3.0 * np.matmul(Su, u[:, :, None])[..., 0]


def stationarity_residual(S: np.ndarray, u: np.ndarray) -> np.ndarray:
    """‖∇P − (∇P·û)û‖ / ‖∇P‖ at û = u/‖u‖ (eq. 89; 0 at a constrained stationary point)."""
    u = u / np.linalg.norm(u, axis=1, keepdims=True)
    g = cubic_gradient(S, u)
    t = g - np.sum(g * u, axis=1, keepdims=True) * u
    gn = np.linalg.norm(g, axis=1)
    return np.linalg.norm(t, axis=1) / np.where(gn > 0, gn, 1.0)


@dataclass
class PowerMaximum:
    lam: np.ndarray        # (N,) λ_pt = D³·max P on the unit sphere (W)
    nu: np.ndarray         # (N, 4) maximiser with ‖ν‖ = D
    residual: np.ndarray   # (N,) relative tangential gradient at the maximiser
    iterations: int        # most refinement iterations any pose needed


def _tangent_basis(u: np.ndarray) -> np.ndarray:
    """Orthonormal bases (N, 4, 3) of the tangent spaces u⊥ (Householder reflection of e_1..e_3)."""
    s = np.where(u[:, 3] >= 0, 1.0, -1.0)
    v = u.copy()
    v[:, 3] += s  # Householder vector mapping e_4 to -s·u
    Hh = np.eye(4)[None] - 2.0 * v[:, :, None] * v[:, None, :] / np.sum(v * v, axis=1)[:, None, None]
    return Hh[:, :, :3]


def _refine(S: np.ndarray, u: np.ndarray, tol: float, max_iter: int, C: np.ndarray | None = None
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Saddle-free Riemannian Newton ascent of P on S³ with backtracking, vectorised over poses.

    In a tangent basis B of u⊥: g_t = Bᵀ∇P, H_t = Bᵀ(∇²P − (u·∇P)I)B (the Riemannian Hessian). The step
    d = −V·diag(1/−max(|λ|, δ))·Vᵀ·g_t is the Newton step wherever H_t is negative definite (quadratic
    convergence at a nondegenerate maximum) and an ascent direction elsewhere; u ← (u + B d)/‖·‖,
    halved until P does not decrease. Stops per pose when ‖g_t‖ ≤ tol·‖∇P‖ (eq. 89) or when no step
    along the direction increases P (stationary to rounding).
    """
    N = u.shape[0]
    C = monomial_coefficients(S) if C is None else C
    P = cubic_form(S, u, C)
    res = np.full(N, np.inf)
    active = np.arange(N)
    it = 0
    eye3 = np.eye(3)
    for it in range(1, max_iter + 1):
        Sa, ua = S[active], u[active]
        n = active.size
        Su = np.matmul(Sa.reshape(n, 16, 4), ua[:, :, None]).reshape(n, 4, 4)
        g = 3.0 * np.matmul(Su, ua[:, :, None])[..., 0]
        mu = np.sum(g * ua, axis=1)
        B = _tangent_basis(ua)
        gt = np.matmul(g[:, None, :], B)[:, 0, :]
        gn = np.linalg.norm(g, axis=1)
        r = np.linalg.norm(gt, axis=1) / np.where(gn > 0, gn, 1.0)
        res[active] = r
        keep = r > tol
        if not keep.any():
            active = active[:0]
            break
        active, Sa, ua, Su, mu, B, gt, gn = (x[keep] for x in (active, Sa, ua, Su, mu, B, gt, gn))
        Ht = np.matmul(np.swapaxes(B, 1, 2), np.matmul(6.0 * Su, B)) - mu[:, None, None] * eye3
        w, V = np.linalg.eigh(Ht)
        delta = 1e-8 * (np.abs(w).max(axis=1) + gn)[:, None] + 1e-300
        wm = np.maximum(np.abs(w), delta)
        d = np.matmul(V, (np.matmul(gt[:, None, :], V)[:, 0, :] / wm)[:, :, None])[..., 0]
        dn = np.linalg.norm(d, axis=1, keepdims=True)
        d = d * np.minimum(1.0, 0.5 / np.where(dn > 0, dn, 1.0))  # at most 0.5 rad per step
        step = np.matmul(B, d[:, :, None])[..., 0]
        Ca = C[active]
        Pa = P[active]
        un = ua.copy()
        Pn = Pa.copy()
        todo = np.ones(active.size, dtype=bool)
        t = 1.0
        for _ in range(12):
            sel = np.flatnonzero(todo)
            cand = ua[sel] + t * step[sel]
            cand /= np.linalg.norm(cand, axis=1, keepdims=True)
            Pc = np.sum(Ca[sel] * monomials(cand), axis=1)
            ok = Pc >= Pa[sel]
            un[sel[ok]], Pn[sel[ok]] = cand[ok], Pc[ok]
            todo[sel[ok]] = False
            if not todo.any():
                break
            t *= 0.5
        u[active] = un
        P[active] = Pn
        if todo.any():  # no ascent possible along the step: stationary to rounding
            res[active[todo]] = r[keep][todo]
            active = active[~todo]
            if active.size == 0:
                break
    if active.size:
        res[active] = stationarity_residual(S[active], u[active])
    return u, P, res, it


def maximise_power(S: np.ndarray, D: float = 1.0, n_starts: int = 3, tol: float = 1e-10,
                   max_iter: int = 50, n_rotations: int = N_ROTATIONS, separation: float = 0.5,
                   restart_ratio: float = 0.75, backend: str = "auto") -> PowerMaximum:
    """λ_pt = max over ‖ν‖ = D of |P_trans(ν)| for every pose's tensor S (N, 4, 4, 4).

    Start 1 is the best design direction. Start k+1 is the best design direction that is a discrete local
    maximum of |P| (not below any design neighbour within ``NEIGHBOUR_ANGLE``; the flank of a basin
    already climbed is not a new basin) and lies farther than ``separation`` rad from the maximisers found
    so far, refined only for the poses where its value exceeds ``restart_ratio`` times the best maximum found
    so far (a basin whose best design direction is that far below cannot hold the global maximum for the
    design's covering radius; checked against a 100,000-direction dense search in the tests).

    ``backend="auto"`` runs the same algorithm compiled (:func:`rpsp._fast.maximise_power_fast`, per pose in
    registers) when numba is available; ``backend="numpy"`` is this vectorised reference.
    """
    S = np.asarray(S, dtype=float)
    if S.ndim != 4 or S.shape[1:] != (4, 4, 4):
        raise ValueError(f"S: must have shape (N, 4, 4, 4), got {S.shape}")
    if backend not in ("auto", "numpy", "numba"):
        raise ValueError(f"backend: must be 'auto', 'numpy' or 'numba', got {backend!r}")
    N = S.shape[0]
    if N == 0:
        return PowerMaximum(np.zeros(0), np.zeros((0, 4)), np.zeros(0), 0)
    if backend != "numpy" and _fast.HAVE_NUMBA:
        lam, u, res, iters = _fast.maximise_power_fast(S, search_directions(n_rotations),
                                                       _monomial_matrix(n_rotations), _neighbours(n_rotations),
                                                       n_starts, tol, max_iter, separation, restart_ratio)
        return PowerMaximum(lam=lam * D ** 3, nu=u * D, residual=res, iterations=iters)
    U = search_directions(n_rotations)
    C = monomial_coefficients(S)
    Pk = C @ _monomial_matrix(n_rotations)  # (N, K) on the hemisphere
    # P on the full sphere is ±Pk; work with the K hemisphere values and their signs
    kmax, kmin = np.argmax(Pk, axis=1), np.argmin(Pk, axis=1)
    rows = np.arange(N)
    use_min = -Pk[rows, kmin] > Pk[rows, kmax]
    k = np.where(use_min, kmin, kmax)
    u0 = U[k] * np.where(use_min, -1.0, 1.0)[:, None]
    best_u, best_P, best_r, iters = _refine(S, u0, tol, max_iter, C)
    if n_starts > 1:
        A = np.abs(Pk)
        # restarts only from discrete local maxima of |P| over the design's neighbour graph
        NB = _neighbours(n_rotations)
        Apad = np.concatenate([A, np.full((N, 1), -np.inf)], axis=1)
        A = np.where(A >= Apad[:, NB].max(axis=2), A, -np.inf)
        found = [best_u.copy()]
        cos_sep = np.cos(separation)
        for s in range(1, int(n_starts)):
            for f in found[-1:]:
                A[np.abs(f @ U.T) > cos_sep] = -np.inf
            k = np.argmax(A, axis=1)
            cand = A[rows, k]
            sel = np.flatnonzero(cand > restart_ratio * best_P)
            if sel.size == 0:
                break
            u0 = U[k[sel]] * np.sign(Pk[sel, k[sel]])[:, None]
            u, P, r, it = _refine(S[sel], u0, tol, max_iter, C[sel])
            iters = max(iters, it)
            better = P > best_P[sel]
            b = sel[better]
            best_u[b], best_P[b], best_r[b] = u[better], P[better], r[better]
            nxt = best_u.copy()
            nxt[sel] = u
            found.append(nxt)
            A[np.setdiff1d(rows, sel)] = -np.inf
    return PowerMaximum(lam=best_P * D ** 3, nu=best_u * D, residual=best_r, iterations=iters)


#: Poses per leg-power tensor of :func:`maximise_power_at`'s numpy path (memory: N·64 doubles per intermediate).
POSE_CHUNK = 8192


def maximise_power_at(model, q: np.ndarray, D: float = 1.0, n_starts: int = 3, tol: float = 1e-10,
                      max_iter: int = 50, n_rotations: int = N_ROTATIONS, separation: float = 0.5,
                      restart_ratio: float = 0.75, backend: str = "auto") -> PowerMaximum:
    """λ_pt at poses q (N, 4), twist convention: :func:`maximise_power` of
    :func:`rpsp.dynamics.leg_power_tensor`. Compiled (``backend="auto"`` with numba) the tensor, its
    monomial coefficients, the search product and the refinement run per chunk of
    :data:`rpsp._fast.LAMBDA_CHUNK` poses that stays in cache (no (N, 4, 4, 4) array); ``backend="numpy"``
    runs the two numpy references in chunks of :data:`POSE_CHUNK` poses."""
    from ..dynamics import leg_power_tensor

    if backend not in ("auto", "numpy", "numba"):
        raise ValueError(f"backend: must be 'auto', 'numpy' or 'numba', got {backend!r}")
    q = np.atleast_2d(np.asarray(q, dtype=float))
    if q.ndim != 2 or q.shape[1] != 4:
        raise ValueError(f"q: must have shape (N, 4), got {q.shape}")
    N = q.shape[0]
    if N == 0:
        return PowerMaximum(np.zeros(0), np.zeros((0, 4)), np.zeros(0), 0)
    if backend != "numpy" and _fast.HAVE_NUMBA:
        lam, u, res, iters = _fast.lambda_fast(model, q, search_directions(n_rotations),
                                               _monomial_matrix(n_rotations), _neighbours(n_rotations), n_starts,
                                               tol, max_iter, separation, restart_ratio)
        return PowerMaximum(lam=lam * D ** 3, nu=u * D, residual=res, iterations=iters)
    lam, nu, res, iters = np.empty(N), np.empty((N, 4)), np.empty(N), 0
    for s in range(0, N, POSE_CHUNK):
        m = maximise_power(leg_power_tensor(model, q[s:s + POSE_CHUNK], backend=backend), D=D, n_starts=n_starts,
                           tol=tol, max_iter=max_iter, n_rotations=n_rotations, separation=separation,
                           restart_ratio=restart_ratio, backend=backend)
        lam[s:s + POSE_CHUNK], nu[s:s + POSE_CHUNK], res[s:s + POSE_CHUNK] = m.lam, m.nu, m.residual
        iters = max(iters, m.iterations)
    return PowerMaximum(lam=lam, nu=nu, residual=res, iterations=iters)
