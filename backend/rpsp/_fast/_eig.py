"""Small dense linear algebra in registers: the singular-value ratio of a 4×4 matrix."""

from __future__ import annotations

import numpy as np

from ._numba import kernel


@kernel
def _cond_ratio(J):
    """σ_min/σ_max of a 4×4 matrix by one-sided Jacobi (Hestenes) rotations: singular values to high
    relative accuracy, in registers (a LAPACK call per 4×4 matrix costs more than the rest of the kernel).
    J is scratch: it is rotated in place (no allocation per pose)."""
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
                zeta = (be - al) / (2.0 * ga)
                t = (1.0 if zeta >= 0 else -1.0) / (abs(zeta) + np.sqrt(1.0 + zeta * zeta))
                c = 1.0 / np.sqrt(1.0 + t * t)
                sn = c * t
                for i in range(4):
                    x, y = A[i, p], A[i, r]
                    A[i, p] = c * x - sn * y
                    A[i, r] = sn * x + c * y
        if not rotated:
            break
    smax = 0.0
    smin = np.inf
    for j in range(4):
        nrm = 0.0
        for i in range(4):
            nrm += A[i, j] * A[i, j]
        nrm = np.sqrt(nrm)
        smax = max(smax, nrm)
        smin = min(smin, nrm)
    return smin / smax if smax > 0 else 0.0
