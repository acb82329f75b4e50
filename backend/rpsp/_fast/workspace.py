"""Compiled twins of the workspace lattice of rpsp.objectives (workspace, evaluate): every constraint on a
product grid of poses, at the 16 sub-points of boundary cells, and the violation report of an empty design."""

from __future__ import annotations

import numpy as np

from ._numba import kernel
from ._pack import pack
from ._rotation import frame_values
from .kinematics import _cons1, _kci1, _scratch, kci_at_least


@kernel
def _grid_kernel(hs, px, py, pz, p, geo, feas, kci):
    """Every constraint on the product grid hs × px × py × pz (sines and cosines per axis computed once):
    geo (every constraint but KCI), feas (all, KCI ≥ kci_min) and KCI (NaN where not geo) per point."""
    sx, cx = np.sin(px), np.cos(px)
    sy, cy = np.sin(py), np.cos(py)
    sz, cz = np.sin(pz), np.cos(pz)
    V, joint, J = _scratch()
    for i in range(hs.shape[0]):
        h = hs[i]
        for j in range(px.shape[0]):
            for m in range(py.shape[0]):
                # cos(tilt) = cos φx·cos φy: the whole φz row violates eq. 96d (the same test as _cons1's)
                tilted = min(1.0, max(-1.0, cy[m] * cx[j])) < p.cos_gamma
                for k in range(pz.shape[0]):
                    if tilted:
                        ok = False
                    else:
                        X, Y, Z = frame_values(sx[j], cx[j], sy[m], cy[m], sz[k], cz[k])
                        ok, _, _ = _cons1(h, X, Y, Z, p, V, joint, 0, False)
                    geo[i, j, m, k] = ok
                    if ok:
                        kc = _kci1(h, X, Y, p, J)
                        kci[i, j, m, k] = kc
                        feas[i, j, m, k] = not (kc < p.kci_min)
                    else:
                        kci[i, j, m, k] = np.nan
                        feas[i, j, m, k] = False


@kernel
def _subcells_kernel(qc, step, p, feas):
    """Feasibility at the 2⁴ points qc[n] ± ¼·step per axis (offset bits h, φx, φy, φz, h most significant),
    generated here: no (N, 16, 4) pose array (a fresh array of that size costs more in page faults here than
    the constraints)."""
    V, joint, J = _scratch()
    G = np.zeros((4, 4))
    Li = np.zeros((4, 4))
    # sin(φ ± δ) = sin φ cos δ ± cos φ sin δ, cos(φ ± δ) = cos φ cos δ ∓ sin φ sin δ with δ = ¼ step: three
    # sine/cosine pairs per cell instead of 48
    cdx, sdx = np.cos(0.25 * step[1]), np.sin(0.25 * step[1])
    cdy, sdy = np.cos(0.25 * step[2]), np.sin(0.25 * step[2])
    cdz, sdz = np.cos(0.25 * step[3]), np.sin(0.25 * step[3])
    for n in range(qc.shape[0]):
        sx0, cx0 = np.sin(qc[n, 1]), np.cos(qc[n, 1])
        sy0, cy0 = np.sin(qc[n, 2]), np.cos(qc[n, 2])
        sz0, cz0 = np.sin(qc[n, 3]), np.cos(qc[n, 3])
        for o in range(16):
            h = qc[n, 0] + (0.25 if (o >> 3) & 1 else -0.25) * step[0]
            gx = 1.0 if (o >> 2) & 1 else -1.0
            gy = 1.0 if (o >> 1) & 1 else -1.0
            gz = 1.0 if o & 1 else -1.0
            X, Y, Z = frame_values(sx0 * cdx + gx * cx0 * sdx, cx0 * cdx - gx * sx0 * sdx,
                                   sy0 * cdy + gy * cy0 * sdy, cy0 * cdy - gy * sy0 * sdy,
                                   sz0 * cdz + gz * cz0 * sdz, cz0 * cdz - gz * sz0 * sdz)
            ok, _, _ = _cons1(h, X, Y, Z, p, V, joint, 0, False)
            if ok and p.kci_min > 0:  # a boolean only: most poses are decided by the KCI's lower bound
                ok = kci_at_least(h, X, Y, p, J, G, Li)
            feas[n, o] = ok


@kernel
def _violation_grid_kernel(hs, px, py, pz, p, V, viol):
    """On the product grid (flattened, h slowest): V (n, 7) violated constraints and the violation
    measure (0 where geometrically feasible, else ≥ 1e-12), for the report of a geometrically empty design."""
    joint = np.zeros((1, 4))
    n = 0
    for i in range(hs.shape[0]):
        for j in range(px.shape[0]):
            sx, cx = np.sin(px[j]), np.cos(px[j])
            for m in range(py.shape[0]):
                sy, cy = np.sin(py[m]), np.cos(py[m])
                for k in range(pz.shape[0]):
                    X, Y, Z = frame_values(sx, cx, sy, cy, np.sin(pz[k]), np.cos(pz[k]))
                    ok, _, ex = _cons1(hs[i], X, Y, Z, p, V, joint, n, False, True)
                    viol[n] = 0.0 if ok else max(ex, 1e-12)
                    n += 1


def subcells_feasible(model, qc: np.ndarray, step: np.ndarray) -> np.ndarray:
    """(N, 16) bool: every constraint at the 16 points qc ± ¼·step (offset o: bit 3 h, 2 φx, 1 φy, 0 φz set
    → +¼; the order of ``np.meshgrid(*[[-¼, ¼]]*4, indexing="ij")``)."""
    qc = np.ascontiguousarray(qc, dtype=float)
    out = np.empty((qc.shape[0], 16), dtype=np.bool_)
    _subcells_kernel(qc, np.ascontiguousarray(step, dtype=float), pack(model), out)
    return out


def grid_violations(model, hs: np.ndarray, px: np.ndarray, py: np.ndarray, pz: np.ndarray):
    """(violated (n, 7), violation measure (n,)) on the product grid, flattened in C order (h slowest)."""
    n = len(hs) * len(px) * len(py) * len(pz)
    V = np.empty((n, 7), dtype=np.bool_)
    viol = np.empty(n)
    f = [np.ascontiguousarray(x, dtype=float) for x in (hs, px, py, pz)]
    _violation_grid_kernel(*f, pack(model), V, viol)
    return V, viol


def grid_constraints(model, hs: np.ndarray, px: np.ndarray, py: np.ndarray, pz: np.ndarray):
    """(geo, feasible, kci float32), each shaped (len(hs), len(px), len(py), len(pz)), on a product grid."""
    shape = (len(hs), len(px), len(py), len(pz))
    geo = np.empty(shape, dtype=np.bool_)
    feas = np.empty(shape, dtype=np.bool_)
    kci = np.empty(shape, dtype=np.float32)
    f = [np.ascontiguousarray(x, dtype=float) for x in (hs, px, py, pz)]
    _grid_kernel(*f, pack(model), geo, feas, kci)
    return geo, feas, kci
