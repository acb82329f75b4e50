"""Small symmetric eigen-problems in registers, by Jacobi rotations (a LAPACK call per 4×4 matrix costs
more than the rest of a kernel).

Both routines rotate with :func:`jacobi_rotation`: :func:`sym_eig` is the cyclic two-sided Jacobi method
on a symmetric matrix, :func:`singular_ratio` the one-sided (Hestenes) method, which is the same iteration
on JᵀJ applied to the columns of J (JᵀJ's entries recomputed from the rotated columns, so the small singular
values keep their relative accuracy).
"""

from __future__ import annotations

import numpy as np

from ._numba import inline, kernel


@inline
def jacobi_rotation(app, aqq, apq):
    """(c, s) of the plane rotation [[c, s], [−s, c]] that zeroes apq in the symmetric 2×2 matrix
    [[app, apq], [apq, aqq]] (the smaller of the two angles, |θ| ≤ π/4)."""
    zeta = (aqq - app) / (2.0 * apq)
    t = (1.0 if zeta >= 0 else -1.0) / (abs(zeta) + np.sqrt(1.0 + zeta * zeta))
    c = 1.0 / np.sqrt(1.0 + t * t)
    return c, c * t


@inline
def _rotate_columns(A, p, r, c, s, n):
    for i in range(n):
        x, y = A[i, p], A[i, r]
        A[i, p] = c * x - s * y
        A[i, r] = s * x + c * y


@inline
def sym_eig(E, V, n):
    """Eigen-decomposition of the symmetric n×n block E[:n, :n] in place: its eigenvalues end on E's
    diagonal, the eigenvectors in the columns of V[:n, :n] (set to the identity first)."""
    for a in range(n):
        for b in range(n):
            V[a, b] = 1.0 if a == b else 0.0
    for _sweep in range(50):
        off = 0.0
        diag = 0.0
        for p in range(n):
            diag += E[p, p] ** 2
            for q in range(p + 1, n):
                off += E[p, q] ** 2
        if off <= 1e-30 * diag + 1e-300:
            break
        for p in range(n - 1):
            for q in range(p + 1, n):
                if E[p, q] == 0.0:
                    continue
                cc, ss = jacobi_rotation(E[p, p], E[q, q], E[p, q])
                _rotate_columns(E, p, q, cc, ss, n)
                for k in range(n):
                    x, z = E[p, k], E[q, k]
                    E[p, k] = cc * x - ss * z
                    E[q, k] = ss * x + cc * z
                _rotate_columns(V, p, q, cc, ss, n)


@inline
def _hestenes(J, k):
    """The one-sided Jacobi sweeps of J in place; (σ_min/σ_max, decision). With k > 0 the sweeps stop early
    once rigorous bounds of the ratio are clear of k by a relative 1e-9 (decision 1: ratio ≥ k, 0: ratio <
    k; −1: not decided, the ratio is the converged one). The bounds after a sweep, from the rotated columns
    a_j (A = J·V, V orthogonal: AᵀA has J's σ² as eigenvalues): σ_max² ≥ max ‖a_j‖² and σ_min² ≤ min
    ‖a_j‖² (Rayleigh quotients) give ratio² ≤ min/max; Gershgorin's discs of AᵀA give σ_max² ≤ max_j
    (‖a_j‖² + Σ_i≠j |a_i·a_j|) and σ_min² ≥ min_j (‖a_j‖² − Σ_i≠j |a_i·a_j|)."""
    A = J
    for sweep in range(30):
        rotated = False
        for p in range(3):
            for r in range(p + 1, 4):
                al = 0.0
                be = 0.0
                ga = 0.0
                for i in range(4):
                    al += A[i, p] * A[i, p]
                    be += A[i, r] * A[i, r]
                    ga += A[i, p] * A[i, r]
                if abs(ga) <= 1e-15 * np.sqrt(al * be) or ga == 0.0:
                    continue
                rotated = True
                c, sn = jacobi_rotation(al, be, ga)
                _rotate_columns(A, p, r, c, sn, 4)
        if not rotated:
            break
        if k > 0:
            n0 = n1 = n2 = n3 = 0.0
            g01 = g02 = g03 = g12 = g13 = g23 = 0.0
            for i in range(4):
                x0, x1, x2, x3 = A[i, 0], A[i, 1], A[i, 2], A[i, 3]
                n0 += x0 * x0
                n1 += x1 * x1
                n2 += x2 * x2
                n3 += x3 * x3
                g01 += x0 * x1
                g02 += x0 * x2
                g03 += x0 * x3
                g12 += x1 * x2
                g13 += x1 * x3
                g23 += x2 * x3
            k2 = k * k
            if min(n0, n1, n2, n3) < k2 * (1.0 - 2e-9) * max(n0, n1, n2, n3):
                return 0.0, 0
            r0 = abs(g01) + abs(g02) + abs(g03)
            r1 = abs(g01) + abs(g12) + abs(g13)
            r2 = abs(g02) + abs(g12) + abs(g23)
            r3 = abs(g03) + abs(g13) + abs(g23)
            lo = min(n0 - r0, n1 - r1, n2 - r2, n3 - r3)
            if lo > 0 and lo >= k2 * (1.0 + 2e-9) * max(n0 + r0, n1 + r1, n2 + r2, n3 + r3):
                return 1.0, 1
    smax = 0.0
    smin = np.inf
    for j in range(4):
        nrm = 0.0
        for i in range(4):
            nrm += A[i, j] * A[i, j]
        nrm = np.sqrt(nrm)
        smax = max(smax, nrm)
        smin = min(smin, nrm)
    return (smin / smax if smax > 0 else 0.0), -1


@kernel
def singular_ratio(J):
    """σ_min/σ_max of the 4×4 matrix J (0 if J = 0). J is scratch: it is rotated in place (no allocation
    per pose)."""
    return _hestenes(J, -1.0)[0]


@kernel
def ratio_at_least(J, k):
    """Whether σ_min/σ_max of J ≥ k: the decision ``not (singular_ratio(J) < k)``, taken as soon as the
    sweeps' bounds are clear of k (:func:`_hestenes`), else from the converged ratio. J is scratch."""
    r, d = _hestenes(J, k)
    return d == 1 if d >= 0 else not (r < k)
