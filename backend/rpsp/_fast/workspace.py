"""Compiled twins of the workspace lattice of rpsp.objectives (workspace, evaluate): every constraint on a
product grid of poses, at the 16 sub-points of boundary cells, and the violation report of an empty design."""

from __future__ import annotations

import numpy as np

from ._eig import singular_ratio
from ._numba import inline, kernel
from ._pack import pack
from ._rotation import frame_values
from .kinematics import (
    _cons1,
    _kci1,
    _kci_bounds,
    _scratch,
    _stroke_jacobian,
    kci_at_least,
    lb_margin,
    sliders_fail,
    ub_margin,
)


@inline
def _tilted(cx, cy, p):
    """Eq. 96d on cos(tilt) = cos φx·cos φy = Z_z (the same test as _cons1's): on a product grid it holds or
    fails for a whole φz row."""
    return min(1.0, max(-1.0, cy * cx)) < p.cos_gamma


@inline
def _geo1(h, sx, cx, sy, cy, sz, cz, tilted, p, V, joint):
    """Every constraint but KCI at one pose of a product grid, eq. 96d from its row's ``tilted``: (ok, X, Y),
    R's columns X, Y for the KCI where ok."""
    if tilted:
        return False, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    X, Y, Z = frame_values(sx, cx, sy, cy, sz, cz)
    ok, _, _ = _cons1(h, X, Y, Z, p, V, joint, 0, False)
    return ok, X, Y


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
                tilted = _tilted(cx[j], cy[m], p)
                for k in range(pz.shape[0]):
                    ok, X, Y = _geo1(h, sx[j], cx[j], sy[m], cy[m], sz[k], cz[k], tilted, p, V, joint)
                    geo[i, j, m, k] = ok
                    if ok:
                        kc = _kci1(h, X, Y, p, J)
                        kci[i, j, m, k] = kc
                        feas[i, j, m, k] = not (kc < p.kci_min)
                    else:
                        kci[i, j, m, k] = np.nan
                        feas[i, j, m, k] = False


@kernel
def _grid_top_kernel(hs, px, py, pz, p, geo, feas, cand, cand_ub, out):
    """geo and feas of :func:`_grid_kernel` with, instead of the KCI at every geometrically feasible point,
    only the largest (out[0]; −inf if there is none) and the count of exact KCIs computed (out[1]). The
    KCI's bounds (:func:`.kinematics._kci_bounds`) decide
    KCI ≥ kci_min where they clear it (the same decisions, as in :func:`.kinematics.kci_at_least`), and the
    exact KCI (the Jacobi iteration, ~0.55 µs against ~0.1 µs for the bounds) runs only where they do not,
    where the lower bound reaches the largest KCI so far, and, in a second pass over the points listed in
    ``cand``/``cand_ub`` (scratch, one entry per point at most), where the widened upper bound reaches the
    final largest: every other point's KCI is below the reported largest, which is that of _grid_kernel."""
    sx, cx = np.sin(px), np.cos(px)
    sy, cy = np.sin(py), np.cos(py)
    sz, cz = np.sin(pz), np.cos(pz)
    V, joint, J = _scratch()
    kmin = p.kci_min
    top = -np.inf
    n_cand = 0
    n_exact = 0
    nx, ny, nz = px.shape[0], py.shape[0], pz.shape[0]
    for i in range(hs.shape[0]):
        h = hs[i]
        for j in range(nx):
            for m in range(ny):
                tilted = _tilted(cx[j], cy[m], p)
                for k in range(nz):
                    ok, X, Y = _geo1(h, sx[j], cx[j], sy[m], cy[m], sz[k], cz[k], tilted, p, V, joint)
                    geo[i, j, m, k] = ok
                    if not ok:
                        feas[i, j, m, k] = False
                        continue
                    if not _stroke_jacobian(h, X, Y, p, J):  # _kci1's 0
                        feas[i, j, m, k] = not (0.0 < kmin)
                        top = max(top, 0.0)
                        continue
                    lb, ub = _kci_bounds(J, np.inf)
                    ub = ub_margin(ub)
                    f = lb_margin(lb) >= kmin
                    decided = f or ub < kmin  # else the exact KCI decides
                    if not decided or lb >= top:
                        kc = singular_ratio(J)
                        n_exact += 1
                        if not decided:
                            f = not (kc < kmin)
                        top = max(top, kc)
                    elif ub >= top:
                        cand[n_cand] = ((i * nx + j) * ny + m) * nz + k
                        cand_ub[n_cand] = ub
                        n_cand += 1
                    feas[i, j, m, k] = f
    for c in range(n_cand):
        if cand_ub[c] < top:
            continue
        r = cand[c]
        k = r % nz
        r //= nz
        m = r % ny
        r //= ny
        j = r % nx
        i = r // nx
        X, Y, _ = frame_values(sx[j], cx[j], sy[m], cy[m], sz[k], cz[k])
        _stroke_jacobian(hs[i], X, Y, p, J)
        top = max(top, singular_ratio(J))
        n_exact += 1
    out[0] = top
    out[1] = n_exact


@kernel
def _grid_geo_kernel(hs, px, py, pz, p, geo):
    """geo of :func:`_grid_kernel` alone (every constraint but KCI; no KCI at the geometrically feasible
    points): the probe, which needs only where those are."""
    sx, cx = np.sin(px), np.cos(px)
    sy, cy = np.sin(py), np.cos(py)
    sz, cz = np.sin(pz), np.cos(pz)
    V, joint, _ = _scratch()
    for i in range(hs.shape[0]):
        h = hs[i]
        for j in range(px.shape[0]):
            for m in range(py.shape[0]):
                tilted = _tilted(cx[j], cy[m], p)
                for k in range(pz.shape[0]):
                    geo[i, j, m, k] = _geo1(h, sx[j], cx[j], sy[m], cy[m], sz[k], cz[k], tilted, p, V, joint)[0]


@kernel
def _subcells_kernel(qc, step, p, feas):
    """Feasibility at the 2⁴ points qc[n] ± ¼·step per axis (offset bits h, φx, φy, φz, h most significant),
    generated here: no (N, 16, 4) pose array (a fresh array of that size costs more in page faults here than
    the constraints)."""
    V, joint, J = _scratch()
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
            cx, cy = cx0 * cdx - gx * sx0 * sdx, cy0 * cdy - gy * sy0 * sdy
            if _tilted(cx, cy, p):
                feas[n, o] = False
                continue
            X, Y, Z = frame_values(sx0 * cdx + gx * cx0 * sdx, cx, sy0 * cdy + gy * cy0 * sdy, cy,
                                   sz0 * cdz + gz * cz0 * sdz, cz0 * cdz - gz * sz0 * sdz)
            ok, _, _ = _cons1(h, X, Y, Z, p, V, joint, 0, False)
            if ok and p.kci_min > 0:  # a boolean only: most poses are decided by the KCI's lower bound
                ok = kci_at_least(h, X, Y, p, J)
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


@kernel
def _probe_report_kernel(hs, px, py, pz, step, p, geo_first, geo, counts, best_v, best_at, best_V):
    """The violation report of the product grid without its per-pose arrays: geo (grid-shaped) whether each
    pose meets every constraint but KCI; counts (7,) += the poses violating each constraint; per chunk c of
    ``step`` φz layers (layers c·step ..), best_v[c] and best_at[c] (i, j, m, k) the value and place of
    np.argmin of the violation measure over that chunk in C order (its first minimum, or its first NaN), and
    best_V[c] that pose's violated constraints. The measure is _violation_grid_kernel's, evaluated only at
    the poses whose lower bound (_cons1's want_excess=2) does not exceed the chunk's least so far by a
    relative 1e-9 plus 1e-12 (far above the rounding of either; the others cannot be its least).

    The report is for a grid without a geometrically feasible pose. With ``geo_first`` geo is computed
    first on its own, orientation by orientation: one that fails at every h (a tilted row, or
    :func:`.kinematics.sliders_fail`: on the probe's nominal orientations only 0.4-1.1 % hold for the small
    workspaces (1.05, 0.673), (0.9, 1.346) at `coarse`, none for the empty designs (1.2, 0.8), (1.5, 1.5),
    (0.75, 0)) without its legs, the others at every h; the report follows only if it is all False (else
    counts, best_* are left as they came). Without it, or in the report that follows, from the first geometrically feasible pose on only geo is computed (as
    :func:`_grid_geo_kernel` does), and counts, best_* are incomplete."""
    V = np.zeros((1, 7), dtype=np.bool_)
    joint = np.zeros((1, 4))
    sz, cz = np.sin(pz), np.cos(pz)
    for c in range(best_v.shape[0]):
        best_at[c, 0] = -1
    if geo_first:
        sxa, cxa = np.empty(px.shape[0]), np.empty(px.shape[0])
        sya, cya = np.empty(py.shape[0]), np.empty(py.shape[0])
        for j in range(px.shape[0]):  # element by element, as the report below takes them
            sxa[j], cxa[j] = np.sin(px[j]), np.cos(px[j])
        for m in range(py.shape[0]):
            sya[m], cya[m] = np.sin(py[m]), np.cos(py[m])
        geo[:] = False
        any_geo = False
        for j in range(px.shape[0]):  # each orientation once, its legs at every h only if it can hold
            for m in range(py.shape[0]):
                if _tilted(cxa[j], cya[m], p):
                    continue
                for k in range(pz.shape[0]):
                    X, Y, Z = frame_values(sxa[j], cxa[j], sya[m], cya[m], sz[k], cz[k])
                    if sliders_fail(X, Y, p):
                        continue
                    for i in range(hs.shape[0]):
                        g = _cons1(hs[i], X, Y, Z, p, V, joint, 0, False)[0]
                        geo[i, j, m, k] = g
                        any_geo = any_geo or g
        if any_geo:  # the report is moot
            return
    found = False
    for i in range(hs.shape[0]):
        for j in range(px.shape[0]):
            sx, cx = np.sin(px[j]), np.cos(px[j])
            for m in range(py.shape[0]):
                sy, cy = np.sin(py[m]), np.cos(py[m])
                tilted = _tilted(cx, cy, p)
                for k in range(pz.shape[0]):
                    if found:  # the report is moot: geo alone
                        geo[i, j, m, k] = _geo1(hs[i], sx, cx, sy, cy, sz[k], cz[k], tilted, p, V, joint)[0]
                        continue
                    X, Y, Z = frame_values(sx, cx, sy, cy, sz[k], cz[k])
                    ok, _, lb = _cons1(hs[i], X, Y, Z, p, V, joint, 0, False, 2)
                    geo[i, j, m, k] = ok
                    found = ok
                    for t in range(7):
                        if V[0, t]:
                            counts[t] += 1
                    c = k // step
                    b = best_v[c]
                    if ok:
                        v = 0.0
                    elif best_at[c, 0] < 0 or not lb * (1.0 - 1e-9) - 1e-12 > b:
                        # the measure itself only where its lower bound does not exceed the chunk's least
                        _, _, ex = _cons1(hs[i], X, Y, Z, p, V, joint, 0, False, 1)
                        v = max(ex, 1e-12)
                    else:
                        continue  # v ≥ lb > b: not the chunk's least
                    if best_at[c, 0] < 0 or (not np.isnan(b) and (np.isnan(v) or v < b)):
                        best_v[c] = v
                        best_at[c, 0], best_at[c, 1], best_at[c, 2], best_at[c, 3] = i, j, m, k
                        for t in range(7):
                            best_V[c, t] = V[0, t]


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


def probe_report(model, hs: np.ndarray, px: np.ndarray, py: np.ndarray, pz: np.ndarray, step: int,
                 geo_first: bool = True):
    """(geo grid-shaped bool, counts (7,) int64, per chunk of ``step`` φz layers: best violation (n_c,), its
    grid indices (n_c, 4), its violated constraints (n_c, 7)) on the product grid, the report only where geo is
    all False; ``geo_first=False`` where the caller knows it is (no geo pass first); see
    _probe_report_kernel."""
    f = [np.ascontiguousarray(x, dtype=float) for x in (hs, px, py, pz)]
    geo = np.empty(tuple(len(x) for x in f), dtype=np.bool_)
    n_c = max(1, -(-len(f[3]) // step))
    counts = np.zeros(7, dtype=np.int64)
    best_v = np.full(n_c, np.inf)
    best_at = np.zeros((n_c, 4), dtype=np.int64)
    best_V = np.zeros((n_c, 7), dtype=np.bool_)
    _probe_report_kernel(*f, int(step), pack(model), bool(geo_first), geo, counts, best_v, best_at, best_V)
    return geo, counts, best_v, best_at, best_V


def grid_geo(model, hs: np.ndarray, px: np.ndarray, py: np.ndarray, pz: np.ndarray) -> np.ndarray:
    """geo of :func:`grid_constraints` alone, shaped (len(hs), len(px), len(py), len(pz))."""
    f = [np.ascontiguousarray(x, dtype=float) for x in (hs, px, py, pz)]
    geo = np.empty(tuple(len(x) for x in f), dtype=np.bool_)
    _grid_geo_kernel(*f, pack(model), geo)
    return geo


def grid_feasible(model, hs: np.ndarray, px: np.ndarray, py: np.ndarray, pz: np.ndarray, stats: dict | None = None):
    """(geo, feasible, largest KCI over geo or None) of :func:`grid_constraints` without the KCI array: the
    exact KCI only where its bounds leave the decision or the largest open (:func:`_grid_top_kernel`);
    ``stats["n_exact"]`` gets the count of exact KCIs."""
    f = [np.ascontiguousarray(x, dtype=float) for x in (hs, px, py, pz)]
    shape = tuple(len(x) for x in f)
    geo = np.empty(shape, dtype=np.bool_)
    feas = np.empty(shape, dtype=np.bool_)
    n = int(np.prod(shape, dtype=np.int64))
    # untouched pages of np.empty cost nothing: only the listed candidates' entries are written
    cand, cand_ub, out = np.empty(n, dtype=np.int64), np.empty(n), np.zeros(2)
    _grid_top_kernel(*f, pack(model), geo, feas, cand, cand_ub, out)
    if stats is not None:
        stats["n_exact"] = int(out[1])
    return geo, feas, (None if out[0] == -np.inf else float(out[0]))


def grid_constraints(model, hs: np.ndarray, px: np.ndarray, py: np.ndarray, pz: np.ndarray):
    """(geo, feasible, kci float32), each shaped (len(hs), len(px), len(py), len(pz)), on a product grid."""
    shape = (len(hs), len(px), len(py), len(pz))
    geo = np.empty(shape, dtype=np.bool_)
    feas = np.empty(shape, dtype=np.bool_)
    kci = np.empty(shape, dtype=np.float32)
    f = [np.ascontiguousarray(x, dtype=float) for x in (hs, px, py, pz)]
    _grid_kernel(*f, pack(model), geo, feas, kci)
    return geo, feas, kci
