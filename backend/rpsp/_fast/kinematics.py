"""Compiled twins of rpsp.kinematics: the constraints of eqs. 96c-f and the KCI (eq. 96g) per pose."""

from __future__ import annotations

import numpy as np

from ._eig import _cond_ratio
from ._jets import _cross
from ._legs import _legs
from ._numba import inline, kernel
from ._rotation import _frame


@inline
def _cons1(h, X, Y, Z, a, ca, sa, s_min, s_max, b_min, b_max, cos_g, V, joint, n, want_angles,
           want_excess=False):
    """Eqs. 96c-f at one pose: writes V[n, 0..6] (rpsp.kinematics.CONSTRAINT_NAMES[:7]) and, if
    ``want_angles``, the joint angles joint[n, :]; returns (every one holds, tilt or NaN, excess). The angle
    limits are tested on cosines (angle > γ ⟺ cos < cos γ), so arccos runs only for reported angles.
    With ``want_excess`` the excess is rpsp.objectives.workspace.violation_measure's sum of normalised
    excesses (strokes over s_max − s_min, slider offsets over b_max − b_min, angles over γ_max, 1 + (−r·e)
    per undefined slider), before its "0 where geometrically feasible" rule; else 0."""
    gamma = np.arccos(cos_g) if want_excess else 0.0
    ex = 0.0
    u = (ca * X[0] - sa * Y[0], ca * X[1] - sa * Y[1], ca * X[2] - sa * Y[2])
    v = (ca * X[0] + sa * Y[0], ca * X[1] + sa * Y[1], ca * X[2] + sa * Y[2])
    for j in range(7):
        V[n, j] = False
    def1 = u[0] > 1e-12  # legs 1 and 3 (r_1·e_1 = r_3·e_3 = u_x)
    def2 = v[1] > 1e-12  # legs 2 and 4
    V[n, 0] = not (def1 and def2)
    ct = min(1.0, max(-1.0, Z[2]))
    V[n, 5] = ct < cos_g
    b1 = a / u[0]
    b2 = a / v[1]
    if (def1 and b1 < b_min) or (def2 and b2 < b_min):
        V[n, 3] = True
    if (def1 and b1 > b_max) or (def2 and b2 > b_max):
        V[n, 4] = True
    p1y, p1z = b1 * u[1], b1 * u[2]
    p2x, p2z = b2 * v[0], b2 * v[2]
    if want_excess:
        ex += max(0.0, np.arccos(ct) - gamma) / gamma
    for leg in range(4):
        if (leg % 2 == 0 and not def1) or (leg % 2 == 1 and not def2):
            if want_angles:
                joint[n, leg] = np.nan
            V[n, 6] = True
            if want_excess:
                ex += 1.0 + max(0.0, -(u[0] if leg % 2 == 0 else v[1]))
            continue
        if leg == 0:
            dx, dy, dz = 0.0, p1y, h + p1z
        elif leg == 1:
            dx, dy, dz = p2x, 0.0, h + p2z
        elif leg == 2:
            dx, dy, dz = 0.0, -p1y, h - p1z
        else:
            dx, dy, dz = -p2x, 0.0, h - p2z
        s = np.sqrt(dx * dx + dy * dy + dz * dz)
        if s < s_min:
            V[n, 1] = True
        if s > s_max:
            V[n, 2] = True
        cj = min(1.0, max(-1.0, (dx * Z[0] + dy * Z[1] + dz * Z[2]) / s))
        if not (cj >= cos_g):  # NaN (s = 0) counts as violated
            V[n, 6] = True
        if want_angles:
            joint[n, leg] = np.arccos(cj)
        if want_excess:
            b = b1 if leg % 2 == 0 else b2
            ex += (max(0.0, s_min - s) + max(0.0, s - s_max)) / (s_max - s_min)
            ex += (max(0.0, b_min - b) + max(0.0, b - b_max)) / (b_max - b_min)
            ja = np.arccos(cj)
            if np.isfinite(ja):
                ex += max(0.0, ja - gamma) / gamma
    ok = True
    for j in range(7):
        if V[n, j]:
            ok = False
    return ok, (np.arccos(ct) if want_angles else np.nan), ex


@kernel
def _constraints_kernel(q, a, ca, sa, s_min, s_max, b_min, b_max, gamma_max, V, tilt, joint):
    """Eqs. 96c-f per pose (the columns 0..6 of rpsp.kinematics.CONSTRAINT_NAMES), compiled."""
    N = q.shape[0]
    cos_g = np.cos(gamma_max)
    for n in range(N):
        X, Y, Z = _frame(np.sin(q[n, 1]), np.cos(q[n, 1]), np.sin(q[n, 2]), np.cos(q[n, 2]), np.sin(q[n, 3]),
                         np.cos(q[n, 3]))
        _, tilt[n], _ = _cons1(q[n, 0], X, Y, Z, a, ca, sa, s_min, s_max, b_min, b_max, cos_g, V, joint, n,
                               True)


def constraints_fast(model, q: np.ndarray):
    """(violated (N, 7) for CONSTRAINT_NAMES[:7], tilt (N,), joint angles (N, 4)), compiled."""
    q = np.ascontiguousarray(q, dtype=float)
    N = q.shape[0]
    V = np.empty((N, 7), dtype=np.bool_)
    tilt = np.empty(N)
    joint = np.empty((N, 4))
    _constraints_kernel(q, float(model.a), float(np.cos(model.alpha)), float(np.sin(model.alpha)),
                        float(model.s_min), float(model.s_max), float(model.b_min), float(model.b_max),
                        float(model.gamma_max), V, tilt, joint)
    return V, tilt, joint


@inline
def _kci1(h, X0, Y0, a, ca, sa, l_cyl, l_pis, P, TH, S, J):
    """KCI = σ_min/σ_max of J_s_twist = ∂s/∂ν (= that of J_PM = J_s_twist⁻¹) at one pose, from first-order
    jets along the four unit twists (the same jets as the tensor kernel); 0 where not finite."""
    zero3 = (0.0, 0.0, 0.0)
    for k in range(4):
        wx = 1.0 if k == 1 else 0.0
        wy = 1.0 if k == 2 else 0.0
        wz = 1.0 if k == 3 else 0.0
        X1 = _cross(wx, wy, wz, X0)
        Y1 = _cross(wx, wy, wz, Y0)
        _legs(h, 1.0 if k == 0 else 0.0, 0.0, X0, X1, zero3, Y0, Y1, zero3, a, ca, sa, l_cyl, l_pis, P, TH, S,
              True)
        for leg in range(4):
            J[leg, k] = S[leg, 1]
    for i in range(4):
        for j in range(4):
            if not np.isfinite(J[i, j]):
                return 0.0
    return _cond_ratio(J)


@kernel
def _kci_kernel(q, a, ca, sa, l_cyl, l_pis, out):
    _, _, P, TH, S, J = _scratch()
    for n in range(q.shape[0]):
        X0, Y0, _ = _frame(np.sin(q[n, 1]), np.cos(q[n, 1]), np.sin(q[n, 2]), np.cos(q[n, 2]), np.sin(q[n, 3]),
                           np.cos(q[n, 3]))
        out[n] = _kci1(q[n, 0], X0, Y0, a, ca, sa, l_cyl, l_pis, P, TH, S, J)


def kci_fast(model, q: np.ndarray) -> np.ndarray:
    q = np.ascontiguousarray(q, dtype=float)
    out = np.empty(q.shape[0])
    _kci_kernel(q, float(model.a), float(np.cos(model.alpha)), float(np.sin(model.alpha)), float(model.l_cyl),
                float(model.l_pis), out)
    return out


@kernel
def _scratch():
    """Per-kernel scratch of _cons1 and _kci1: V (1, 7), joint (1, 4), P, TH, S (legs' jets), J (4, 4)."""
    return (np.zeros((1, 7), dtype=np.bool_), np.zeros((1, 4)), np.zeros((4, 3, 3, 3)), np.zeros((4, 2)),
            np.zeros((4, 3)), np.zeros((4, 4)))
