"""Compiled twins of rpsp.kinematics: the constraints of eqs. 96c-f and the KCI (eq. 96g) per pose."""

from __future__ import annotations

import numpy as np

from ._eig import singular_ratio
from ._jets import coef, cross, jvec
from ._legs import leg_vectors
from ._numba import inline, kernel
from ._pack import pack
from ._rotation import frame_values

_Z3 = (0.0, 0.0, 0.0)


@inline
def _cons1(h, X, Y, Z, p, V, joint, n, want_angles, want_excess=False):
    """Eqs. 96c-f at one pose (R's columns X, Y, Z): writes V[n, 0..6] (rpsp.kinematics.CONSTRAINT_NAMES[:7])
    and, if ``want_angles``, the joint angles joint[n, :]; returns (every one holds, tilt or NaN, excess).
    The angle limits are tested on cosines (angle > γ ⟺ cos < cos γ), so arccos runs only for reported
    angles. With ``want_excess`` the excess is rpsp.objectives.workspace.violation_measure's sum of
    normalised excesses (strokes over s_max − s_min, slider offsets over b_max − b_min, angles over γ_max,
    1 + (−r·e) per undefined slider), before its "0 where geometrically feasible" rule; else 0."""
    cos_g, s_min, s_max, b_min, b_max = p.cos_gamma, p.s_min, p.s_max, p.b_min, p.b_max
    gamma = np.arccos(cos_g) if want_excess else 0.0
    ex = 0.0
    ux, vy, b1, b2, dj, sj = leg_vectors((h, 0.0, 0.0), jvec(X, _Z3, _Z3), jvec(Y, _Z3, _Z3), p.a, p.ca, p.sa)
    # values only, taken with constant indices (so that the compiler drops the derivative arithmetic)
    ux, vy, b1, b2 = ux[0], vy[0], b1[0], b2[0]
    d = (coef(dj[0], 0), coef(dj[1], 0), coef(dj[2], 0), coef(dj[3], 0))
    strokes = (sj[0][0], sj[1][0], sj[2][0], sj[3][0])
    for j in range(7):
        V[n, j] = False
    def1 = ux > 1e-12  # legs 1 and 3 (r_1·e_1 = r_3·e_3 = u_x)
    def2 = vy > 1e-12  # legs 2 and 4
    V[n, 0] = not (def1 and def2)
    ct = min(1.0, max(-1.0, Z[2]))
    V[n, 5] = ct < cos_g
    if (def1 and b1 < b_min) or (def2 and b2 < b_min):
        V[n, 3] = True
    if (def1 and b1 > b_max) or (def2 and b2 > b_max):
        V[n, 4] = True
    if want_excess:
        ex += max(0.0, np.arccos(ct) - gamma) / gamma
    for leg in range(4):
        if (leg % 2 == 0 and not def1) or (leg % 2 == 1 and not def2):
            if want_angles:
                joint[n, leg] = np.nan
            V[n, 6] = True
            if want_excess:
                ex += 1.0 + max(0.0, -(ux if leg % 2 == 0 else vy))
            continue
        dx, dy, dz = d[leg]
        s = strokes[leg]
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


@inline
def _stroke_jacobian(h, X0, Y0, p, J):
    """J (4, 4) = J_s_twist = ∂s/∂ν at one pose (R's first two columns X0, Y0), from first-order jets of the
    strokes along the four unit twists; returns whether every entry is finite."""
    for k in range(4):
        wx = 1.0 if k == 1 else 0.0
        wy = 1.0 if k == 2 else 0.0
        wz = 1.0 if k == 3 else 0.0
        X1 = cross(wx, wy, wz, X0)
        Y1 = cross(wx, wy, wz, Y0)
        _, _, _, _, _, s = leg_vectors((h, 1.0 if k == 0 else 0.0, 0.0), jvec(X0, X1, _Z3), jvec(Y0, Y1, _Z3),
                                       p.a, p.ca, p.sa)
        J[0, k], J[1, k], J[2, k], J[3, k] = s[0][1], s[1][1], s[2][1], s[3][1]
    for i in range(4):
        for j in range(4):
            if not np.isfinite(J[i, j]):
                return False
    return True


@inline
def _kci1(h, X0, Y0, p, J):
    """KCI = σ_min/σ_max of J_s_twist = ∂s/∂ν (= that of J_PM = J_s_twist⁻¹) at one pose (R's first two
    columns X0, Y0); 0 where not finite. J (4, 4) is scratch."""
    if not _stroke_jacobian(h, X0, Y0, p, J):
        return 0.0
    return singular_ratio(J)


@inline
def _kci_lower_bound(J, G, Li):
    """A lower bound of σ_min/σ_max of J: (‖G‖_F·‖G⁻¹‖_F)^(−½) for G = JᵀJ (λ_max ≤ ‖G‖_F and 1/λ_min ≤
    ‖G⁻¹‖_F, each within a factor 2 for 4×4, so the bound is within a factor 2 of the KCI), G⁻¹ = L⁻ᵀL⁻¹
    through the Cholesky factor L of G; 0 where G is not numerically positive definite. G and Li (4, 4)
    are scratch."""
    fro = 0.0
    for i in range(4):
        for j in range(i + 1):
            g = J[0, i] * J[0, j] + J[1, i] * J[1, j] + J[2, i] * J[2, j] + J[3, i] * J[3, j]
            G[i, j] = g
            fro += g * g if i == j else 2.0 * g * g
    for j in range(4):  # Cholesky G = L Lᵀ in G's lower triangle
        d = G[j, j]
        for k in range(j):
            d -= G[j, k] * G[j, k]
        if not d > 1e-13 * np.sqrt(fro):
            return 0.0
        d = np.sqrt(d)
        G[j, j] = d
        for i in range(j + 1, 4):
            sm = G[i, j]
            for k in range(j):
                sm -= G[i, k] * G[j, k]
            G[i, j] = sm / d
    for j in range(4):  # Li = L⁻¹ (lower triangular)
        Li[j, j] = 1.0 / G[j, j]
        for i in range(j + 1, 4):
            sm = 0.0
            for k in range(j, i):
                sm += G[i, k] * Li[k, j]
            Li[i, j] = -sm / G[i, i]
    fi = 0.0  # ‖G⁻¹‖_F² with G⁻¹ = Liᵀ Li
    for a in range(4):
        for b in range(a + 1):
            sm = 0.0
            for i in range(a, 4):
                sm += Li[i, a] * Li[i, b]
            fi += sm * sm if a == b else 2.0 * sm * sm
    return (fro * fi) ** -0.25


@inline
def kci_at_least(h, X0, Y0, p, J, G, Li):
    """Whether KCI ≥ kci_min at one pose, the same decision as ``not (_kci1(...) < kci_min)``: a pose whose
    lower bound (:func:`_kci_lower_bound`) clears kci_min by a relative 1e-9 (far above its rounding) is
    decided without the Jacobi iteration; the others run it."""
    if not _stroke_jacobian(h, X0, Y0, p, J):
        return not (0.0 < p.kci_min)
    if _kci_lower_bound(J, G, Li) >= p.kci_min * (1.0 + 1e-9):
        return True
    return not (singular_ratio(J) < p.kci_min)


@kernel
def _scratch():
    """Per-kernel scratch of _cons1 and _kci1: V (1, 7), joint (1, 4), J (4, 4)."""
    return np.zeros((1, 7), dtype=np.bool_), np.zeros((1, 4)), np.zeros((4, 4))


@kernel
def _constraints_kernel(q, p, V, tilt, joint):
    """Eqs. 96c-f per pose (the columns 0..6 of rpsp.kinematics.CONSTRAINT_NAMES), compiled."""
    for n in range(q.shape[0]):
        X, Y, Z = frame_values(np.sin(q[n, 1]), np.cos(q[n, 1]), np.sin(q[n, 2]), np.cos(q[n, 2]),
                               np.sin(q[n, 3]), np.cos(q[n, 3]))
        _, tilt[n], _ = _cons1(q[n, 0], X, Y, Z, p, V, joint, n, True)


@kernel
def _kci_kernel(q, p, out):
    _, _, J = _scratch()
    for n in range(q.shape[0]):
        X0, Y0, _ = frame_values(np.sin(q[n, 1]), np.cos(q[n, 1]), np.sin(q[n, 2]), np.cos(q[n, 2]),
                                 np.sin(q[n, 3]), np.cos(q[n, 3]))
        out[n] = _kci1(q[n, 0], X0, Y0, p, J)


def constraints_fast(model, q: np.ndarray):
    """(violated (N, 7) for CONSTRAINT_NAMES[:7], tilt (N,), joint angles (N, 4)), compiled."""
    q = np.ascontiguousarray(q, dtype=float)
    N = q.shape[0]
    V = np.empty((N, 7), dtype=np.bool_)
    tilt = np.empty(N)
    joint = np.empty((N, 4))
    _constraints_kernel(q, pack(model), V, tilt, joint)
    return V, tilt, joint


def kci_fast(model, q: np.ndarray) -> np.ndarray:
    """KCI (N,) of :func:`rpsp.kinematics.jacobians`, compiled (0 where not finite)."""
    q = np.ascontiguousarray(q, dtype=float)
    out = np.empty(q.shape[0])
    _kci_kernel(q, pack(model), out)
    return out
