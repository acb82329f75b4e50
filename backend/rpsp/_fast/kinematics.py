"""Compiled twins of rpsp.kinematics: the constraints of eqs. 96c-f and the KCI (eq. 96g) per pose."""

from __future__ import annotations

import numpy as np

from ._eig import ratio_at_least, singular_ratio
from ._jets import coef, cross, jvec
from ._legs import leg_vectors
from ._numba import inline, kernel
from ._pack import pack
from ._rotation import frame_values

_Z3 = (0.0, 0.0, 0.0)


@inline
def sliders_fail(X, Y, p):
    """Whether an orientation (R's columns X, Y) fails eq. 96c-f at every h: a slider undefined (u_x or v_y
    ≤ 1e-12) or an offset b_1 = a/u_x, b_2 = a/v_y out of [b_min, b_max]. None of these involves h; the
    numbers are :func:`._legs.leg_vectors`' and the tests :func:`_cons1`'s flags V[0], V[3], V[4]
    (tests/rpsp/test_fast_grid_kernels.py checks the kernels that use it against _cons1 pose by pose)."""
    ux, vy, b1, b2, _, _ = leg_vectors((0.0, 0.0, 0.0), jvec(X, _Z3, _Z3), jvec(Y, _Z3, _Z3), p.a, p.ca, p.sa)
    ux, vy, b1, b2 = ux[0], vy[0], b1[0], b2[0]
    if not (ux > 1e-12 and vy > 1e-12):
        return True
    return b1 < p.b_min or b2 < p.b_min or b1 > p.b_max or b2 > p.b_max


@inline
def _cons1(h, X, Y, Z, p, V, joint, n, want_angles, want_excess=0):
    """Eqs. 96c-f at one pose (R's columns X, Y, Z): writes V[n, 0..6] (rpsp.kinematics.CONSTRAINT_NAMES[:7])
    and, if ``want_angles``, the joint angles joint[n, :]; returns (every one holds, tilt or NaN, excess).
    The angle limits are tested on cosines (angle > γ ⟺ cos < cos γ), so arccos runs only for reported
    angles. With ``want_excess`` the excess is rpsp.objectives.workspace.violation_measure's sum of
    normalised excesses (strokes over s_max − s_min, slider offsets over b_max − b_min, angles over γ_max,
    1 + (−r·e) per undefined slider), before its "0 where geometrically feasible" rule; else 0. An angle's
    excess term is computed only where its cosine is below cos γ + 1e-12 (elsewhere the angle is below
    γ − 1e-12 and the term max(0, angle − γ) is exactly 0), so arccos runs only near or past the limit.
    ``want_excess`` 2 returns instead a lower bound of that excess without arccos: each angle's term
    (angle − γ)/γ bounded below by (cos γ − cos angle)/γ (|d arccos c/dc| ≥ 1), the other terms with reciprocals
    for divisions (equal to within rounding, so a caller compares it with a relative margin)."""
    cos_g, s_min, s_max, b_min, b_max = p.cos_gamma, p.s_min, p.s_max, p.b_min, p.b_max
    exact = want_excess == 1
    bound = want_excess == 2
    gamma = -1.0  # arccos(cos γ), computed on first use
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
    if exact and ct < cos_g + 1e-12:
        gamma = np.arccos(cos_g)
        ex += max(0.0, np.arccos(ct) - gamma) / gamma
    elif bound and ct < cos_g:
        ex += (cos_g - ct) * (1.0 / p.gamma_max)
    for leg in range(4):
        if (leg % 2 == 0 and not def1) or (leg % 2 == 1 and not def2):
            if want_angles:
                joint[n, leg] = np.nan
            V[n, 6] = True
            if exact or bound:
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
        if exact or bound:
            b = b1 if leg % 2 == 0 else b2
            if bound:  # reciprocals: a bound needs no exact rounding
                ex += (max(0.0, s_min - s) + max(0.0, s - s_max)) * (1.0 / (s_max - s_min))
                ex += (max(0.0, b_min - b) + max(0.0, b - b_max)) * (1.0 / (b_max - b_min))
                if cj < cos_g:
                    ex += (cos_g - cj) * (1.0 / p.gamma_max)
                continue
            ex += (max(0.0, s_min - s) + max(0.0, s - s_max)) / (s_max - s_min)
            ex += (max(0.0, b_min - b) + max(0.0, b - b_max)) / (b_max - b_min)
            if cj < cos_g + 1e-12:  # False for NaN, whose arccos the reference skips as not finite
                if gamma < 0.0:
                    gamma = np.arccos(cos_g)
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
def _kci_bounds(J, lb_enough):
    """(lower, upper) bounds of σ_min/σ_max of J, in registers (G = JᵀJ, its Cholesky factor L, L⁻¹ and
    G⁻¹ = L⁻ᵀL⁻¹ as scalars).

    Lower: (‖G‖_F·‖G⁻¹‖_F)^(−½) (λ_max ≤ ‖G‖_F and 1/λ_min ≤ ‖G⁻¹‖_F, each within a factor 2 for 4×4, so
    the bound is within a factor 2 of the KCI); 0 where G is not numerically positive definite. Upper, from
    Rayleigh quotients of G (any u, v ≠ 0: λ_max ≥ ‖Ju‖²/‖u‖², λ_min ≤ ‖Jv‖²/‖v‖²): u = G·e_i for J's
    longest column i, v = G⁻¹·e_j for the largest diagonal entry j of G⁻¹ (one step of the power and of
    the inverse iteration from the best unit vector), and the unit vectors themselves (J's column norms;
    alone where G is not positive definite); measured within 1.0001 of the KCI at the 90th percentile of
    three designs' feasible poses. Each quotient is a sum of squares of a product with J, so its rounding is
    a few ulps (callers widen by :func:`ub_margin`; the lower bound's is ~ε/KCI², :func:`lb_margin`). The
    upper bound is computed only where :func:`lb_margin` of the lower one is below ``lb_enough`` (else
    +inf)."""
    g00 = g10 = g11 = g20 = g21 = g22 = g30 = g31 = g32 = g33 = 0.0
    for i in range(4):
        j0, j1, j2, j3 = J[i, 0], J[i, 1], J[i, 2], J[i, 3]
        g00 += j0 * j0
        g10 += j1 * j0
        g11 += j1 * j1
        g20 += j2 * j0
        g21 += j2 * j1
        g22 += j2 * j2
        g30 += j3 * j0
        g31 += j3 * j1
        g32 += j3 * j2
        g33 += j3 * j3
    fro = (g00 * g00 + g11 * g11 + g22 * g22 + g33 * g33
           + 2.0 * (g10 * g10 + g20 * g20 + g21 * g21 + g30 * g30 + g31 * g31 + g32 * g32))
    cmax = max(g00, g11, g22, g33)
    cmin = min(g00, g11, g22, g33)
    tol = 1e-13 * np.sqrt(fro)
    lb = 0.0
    pd = False
    i00 = i10 = i11 = i20 = i21 = i22 = i30 = i31 = i32 = i33 = 0.0
    d0 = g00
    if d0 > tol:  # Cholesky G = L Lᵀ, then L⁻¹, pivots through their reciprocals
        l00 = np.sqrt(d0)
        r0 = 1.0 / l00
        l10, l20, l30 = g10 * r0, g20 * r0, g30 * r0
        d1 = g11 - l10 * l10
        if d1 > tol:
            l11 = np.sqrt(d1)
            r1 = 1.0 / l11
            l21, l31 = (g21 - l20 * l10) * r1, (g31 - l30 * l10) * r1
            d2 = g22 - l20 * l20 - l21 * l21
            if d2 > tol:
                l22 = np.sqrt(d2)
                r2 = 1.0 / l22
                l32 = (g32 - l30 * l20 - l31 * l21) * r2
                d3 = g33 - l30 * l30 - l31 * l31 - l32 * l32
                if d3 > tol:
                    r3 = 1.0 / np.sqrt(d3)
                    i00, i11, i22, i33 = r0, r1, r2, r3
                    i10 = -(l10 * i00) * r1
                    i20 = -(l20 * i00 + l21 * i10) * r2
                    i21 = -(l21 * i11) * r2
                    i30 = -(l30 * i00 + l31 * i10 + l32 * i20) * r3
                    i31 = -(l31 * i11 + l32 * i21) * r3
                    i32 = -(l32 * i22) * r3
                    pd = True
    # G⁻¹ = Liᵀ Li, h_ab = Σ_{i ≥ a} Li[i, a]·Li[i, b] (a ≥ b)
    h00 = i00 * i00 + i10 * i10 + i20 * i20 + i30 * i30
    h11 = i11 * i11 + i21 * i21 + i31 * i31
    h22 = i22 * i22 + i32 * i32
    h33 = i33 * i33
    h10 = i10 * i11 + i20 * i21 + i30 * i31
    h20 = i20 * i22 + i30 * i32
    h30 = i30 * i33
    h21 = i21 * i22 + i31 * i32
    h31 = i31 * i33
    h32 = i32 * i33
    if pd:
        fi = (h00 * h00 + h11 * h11 + h22 * h22 + h33 * h33
              + 2.0 * (h10 * h10 + h20 * h20 + h21 * h21 + h30 * h30 + h31 * h31 + h32 * h32))
        lb = 1.0 / np.sqrt(np.sqrt(fro * fi))
    if lb_margin(lb) >= lb_enough:
        return lb, np.inf
    if not cmax > 0.0:
        return lb, 0.0
    if not pd:
        return lb, np.sqrt(cmin / cmax)
    # u = G·e_top (G's column top), ‖Ju‖²/‖u‖²
    if g00 == cmax:
        u0, u1, u2, u3 = g00, g10, g20, g30
    elif g11 == cmax:
        u0, u1, u2, u3 = g10, g11, g21, g31
    elif g22 == cmax:
        u0, u1, u2, u3 = g20, g21, g22, g32
    else:
        u0, u1, u2, u3 = g30, g31, g32, g33
    # v = G⁻¹·e_j for the largest (G⁻¹)_jj
    hmax = max(h00, h11, h22, h33)
    if h00 == hmax:
        v0, v1, v2, v3 = h00, h10, h20, h30
    elif h11 == hmax:
        v0, v1, v2, v3 = h10, h11, h21, h31
    elif h22 == hmax:
        v0, v1, v2, v3 = h20, h21, h22, h32
    else:
        v0, v1, v2, v3 = h30, h31, h32, h33
    ww = zz = 0.0
    for i in range(4):
        w = J[i, 0] * u0 + J[i, 1] * u1 + J[i, 2] * u2 + J[i, 3] * u3
        z = J[i, 0] * v0 + J[i, 1] * v1 + J[i, 2] * v2 + J[i, 3] * v3
        ww += w * w
        zz += z * z
    hi = max(cmax, ww / (u0 * u0 + u1 * u1 + u2 * u2 + u3 * u3))
    lo = min(cmin, zz / (v0 * v0 + v1 * v1 + v2 * v2 + v3 * v3))
    return lb, np.sqrt(lo / hi)


@inline
def lb_margin(lb):
    """``lb`` (:func:`_kci_bounds`' lower bound) narrowed by far more than its rounding: G = JᵀJ and its
    Cholesky factor carry an absolute error of a few ε·σ_max², a relative ~ε/KCI² in the bound, so a relative 1e-9 and
    1e-13/lb (measured: (lb/KCI − 1)·lb² ≤ 6.7e-17 over 36,000 random matrices with KCI down to 1e-7; a
    relative 1e-9 alone fails below lb ≈ 4e-5): a KCI computed by :func:`._eig.singular_ratio` is at least
    the result wherever ``lb`` is positive."""
    return lb * (1.0 - 1e-9) - 1e-13 / lb if lb > 0.0 else 0.0


@inline
def ub_margin(ub):
    """``ub`` widened by far more than its rounding (a relative 1e-9, as the lower bound's margin, and an
    absolute 1e-12): a KCI computed by :func:`._eig.singular_ratio` is below it wherever ``ub`` bounds the
    ratio."""
    return ub * (1.0 + 1e-9) + 1e-12


@inline
def kci_at_least(h, X0, Y0, p, J):
    """Whether KCI ≥ kci_min at one pose, the same decision as ``not (_kci1(...) < kci_min)``: a pose whose
    lower bound (:func:`_kci_bounds`, narrowed by :func:`lb_margin`) clears kci_min is
    decided without the Jacobi iteration, and so is one whose upper bound (widened by
    :func:`ub_margin`) is below kci_min; the others run it, stopped as soon as its own bounds decide
    (:func:`._eig.ratio_at_least`)."""
    if not _stroke_jacobian(h, X0, Y0, p, J):
        return not (0.0 < p.kci_min)
    lb, ub = _kci_bounds(J, p.kci_min)
    if lb_margin(lb) >= p.kci_min:
        return True
    if ub_margin(ub) < p.kci_min:
        return False
    return ratio_at_least(J, p.kci_min)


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
