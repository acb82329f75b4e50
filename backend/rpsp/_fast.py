"""Compiled (numba) kernel of the leg-power tensor for λ_pt, twist convention.

Why numba: the workspace evaluation needs the tensor S (P_trans(ν) = S(ν, ν, ν)) at every feasible grid
pose, ~10⁵ poses per design. The vectorised jet code of :mod:`rpsp.dynamics` computes it at ~4·10⁴ poses/s
on one core (10 jet directions over (K, N, 4, 3) arrays: memory-bound); the target is 2·10⁵. This kernel
runs the *same* jet arithmetic per pose in registers: geometry as in :func:`rpsp.geometry.geometry` (the
two-axis closed form), body motion as in :func:`rpsp.dynamics.body_states`. It is not a second model: the
tests require it to equal :func:`rpsp.dynamics.leg_power_tensor` to 1e-10 relative on random poses and
designs, and the numpy path stays the reference (and the fallback when numba is missing).

Jets are (value, first, second Taylor coefficient) triples along the constant-twist curve
h(t) = h + ḣt, R(t) = exp([ω]t)·R.
"""

from __future__ import annotations

import contextlib
import functools

import numpy as np

try:  # pragma: no cover - exercised when numba is installed (it is a dependency)
    from numba import njit
    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    HAVE_NUMBA = False

    def njit(*args, **kwargs):
        def deco(f):
            return f
        return deco if not (len(args) == 1 and callable(args[0])) else args[0]


@njit(cache=True, inline="always", error_model="numpy")
def _jmul(a0, a1, a2, b0, b1, b2):
    return a0 * b0, a0 * b1 + a1 * b0, a0 * b2 + a1 * b1 + a2 * b0


@njit(cache=True, inline="always", error_model="numpy")
def _jdiv(a0, a1, a2, b0, b1, b2):
    q0 = a0 / b0
    q1 = (a1 - q0 * b1) / b0
    q2 = (a2 - q0 * b2 - q1 * b1) / b0
    return q0, q1, q2


@njit(cache=True, inline="always", error_model="numpy")
def _jsqrt(x0, x1, x2):
    r0 = np.sqrt(x0)
    r1 = x1 / (2.0 * r0)
    r2 = (x2 - r1 * r1) / (2.0 * r0)
    return r0, r1, r2


@njit(cache=True, inline="always", error_model="numpy")
def _cross(wx, wy, wz, x):
    return (wy * x[2] - wz * x[1], wz * x[0] - wx * x[2], wx * x[1] - wy * x[0])


# direction k of the 10 curves: unit twists e_0..e_3, then e_i + e_j for the 6 pairs i < j
_DIRS = np.zeros((10, 4))
for _k in range(4):
    _DIRS[_k, _k] = 1.0
_PAIRS = [(i, j) for i in range(4) for j in range(i + 1, 4)]
for _p, (_i, _j) in enumerate(_PAIRS):
    _DIRS[4 + _p, _i] = 1.0
    _DIRS[4 + _p, _j] = 1.0
_PAIR_I = np.array([p[0] for p in _PAIRS])
_PAIR_J = np.array([p[1] for p in _PAIRS])


@njit(cache=True, inline="always", error_model="numpy")
def _lin3(ca, X, sa, Y):
    return (ca * X[0] + sa * Y[0], ca * X[1] + sa * Y[1], ca * X[2] + sa * Y[2])


@njit(cache=True, error_model="numpy")
def _legs(h0, h1, h2, X0, X1, X2, Y0, Y1, Y2, a, ca, sa, l_cyl, l_pis, P, TH, S, strokes_only=False):
    """Jets of the legs from jets of h and of R's first two columns X, Y (rpsp.geometry.geometry's closed
    form). Writes P[leg, body (cyl, pis, block), xyz, coef] (mass-centre Taylor coefficients, A_i included),
    TH[leg] = (θ̇, θ̈) about e_i and S[leg, coef] (strokes); only S with ``strokes_only``."""
    u0, u1, u2 = _lin3(ca, X0, -sa, Y0), _lin3(ca, X1, -sa, Y1), _lin3(ca, X2, -sa, Y2)
    v0, v1, v2 = _lin3(ca, X0, sa, Y0), _lin3(ca, X1, sa, Y1), _lin3(ca, X2, sa, Y2)
    b10, b11, b12 = _jdiv(a, 0.0, 0.0, u0[0], u1[0], u2[0])
    b20, b21, b22 = _jdiv(a, 0.0, 0.0, v0[1], v1[1], v2[1])
    p1y = _jmul(b10, b11, b12, u0[1], u1[1], u2[1])
    p1z = _jmul(b10, b11, b12, u0[2], u1[2], u2[2])
    p2x = _jmul(b20, b21, b22, v0[0], v1[0], v2[0])
    p2z = _jmul(b20, b21, b22, v0[2], v1[2], v2[2])
    zero = (0.0, 0.0, 0.0)
    for leg in range(4):
        if leg == 0:
            dx, dy, dz = zero, p1y, (h0 + p1z[0], h1 + p1z[1], h2 + p1z[2])
            Ax, Ay, ex, ey = a, 0.0, 1.0, 0.0
        elif leg == 1:
            dx, dy, dz = p2x, zero, (h0 + p2z[0], h1 + p2z[1], h2 + p2z[2])
            Ax, Ay, ex, ey = 0.0, a, 0.0, 1.0
        elif leg == 2:
            dx, dy, dz = zero, (-p1y[0], -p1y[1], -p1y[2]), (h0 - p1z[0], h1 - p1z[1], h2 - p1z[2])
            Ax, Ay, ex, ey = -a, 0.0, -1.0, 0.0
        else:
            dx, dy, dz = (-p2x[0], -p2x[1], -p2x[2]), zero, (h0 - p2z[0], h1 - p2z[1], h2 - p2z[2])
            Ax, Ay, ex, ey = 0.0, -a, 0.0, -1.0
        xx = _jmul(dx[0], dx[1], dx[2], dx[0], dx[1], dx[2])
        yy = _jmul(dy[0], dy[1], dy[2], dy[0], dy[1], dy[2])
        zz = _jmul(dz[0], dz[1], dz[2], dz[0], dz[1], dz[2])
        sj = _jsqrt(xx[0] + yy[0] + zz[0], xx[1] + yy[1] + zz[1], xx[2] + yy[2] + zz[2])
        for j in range(3):
            S[leg, j] = sj[j]
        if strokes_only:
            continue
        fx = _jdiv(dx[0], dx[1], dx[2], sj[0], sj[1], sj[2])
        fy = _jdiv(dy[0], dy[1], dy[2], sj[0], sj[1], sj[2])
        fz = _jdiv(dz[0], dz[1], dz[2], sj[0], sj[1], sj[2])
        for c in range(3):
            f = fx if c == 0 else (fy if c == 1 else fz)
            dd = dx if c == 0 else (dy if c == 1 else dz)
            base = Ax if c == 0 else (Ay if c == 1 else 0.0)
            for j in range(3):
                b0 = base if j == 0 else 0.0
                P[leg, 0, c, j] = b0 + l_cyl * f[j]
                P[leg, 1, c, j] = b0 + dd[j] - l_pis * f[j]
                P[leg, 2, c, j] = b0 + dd[j]
        # θ̇ = e·(f × ḟ), θ̈ = e·(f × f̈) with ḟ = c1, f̈ = 2 c2
        TH[leg, 0] = ex * (fy[0] * fz[1] - fz[0] * fy[1]) + ey * (fz[0] * fx[1] - fx[0] * fz[1])
        TH[leg, 1] = 2.0 * (ex * (fy[0] * fz[2] - fz[0] * fy[2]) + ey * (fz[0] * fx[2] - fx[0] * fz[2]))


@njit(cache=True, error_model="numpy")
def _tensor_kernel(h, R, a, ca, sa, l_cyl, l_pis, m_cyl, m_pis, m_bl, J_axis, dirs, pair_i, pair_j, out):
    N = h.shape[0]
    # flattened per direction: 36 = leg × body (cyl, pis, bl) × xyz mass-centre terms, then 4 leg rotations
    MV = np.zeros((4, 40))        # unit-twist velocities, times the body mass (or J_axis for rotations)
    A = np.zeros((10, 40))        # accelerations along the 10 curves (4 unit twists, 6 pair sums)
    Q = np.zeros((10, 40))        # the symmetric bilinear acceleration terms a(e_j, e_k), j ≤ k
    T = np.zeros((4, 4, 4))
    P = np.zeros((4, 3, 3, 3))
    TH = np.zeros((4, 2))
    S = np.zeros((4, 3))
    masses = (m_cyl, m_pis, m_bl)
    # pair index of (j, k), j ≤ k, in Q: the 4 diagonal curves first, then the 6 pairs in _DIRS order
    PJK = np.zeros((4, 4), dtype=np.int64)
    for j in range(4):
        PJK[j, j] = j
    for pp in range(6):
        PJK[pair_i[pp], pair_j[pp]] = 4 + pp
        PJK[pair_j[pp], pair_i[pp]] = 4 + pp
    for n in range(N):
        R0 = R[n]
        X0 = (R0[0, 0], R0[1, 0], R0[2, 0])
        Y0 = (R0[0, 1], R0[1, 1], R0[2, 1])
        for k in range(10):
            wx, wy, wz = dirs[k, 1], dirs[k, 2], dirs[k, 3]
            # constant twist: R1 = [ω]·R0, R2 = ½[ω]²·R0
            X1 = _cross(wx, wy, wz, X0)
            Y1 = _cross(wx, wy, wz, Y0)
            X2c = _cross(wx, wy, wz, X1)
            Y2c = _cross(wx, wy, wz, Y1)
            X2 = (0.5 * X2c[0], 0.5 * X2c[1], 0.5 * X2c[2])
            Y2 = (0.5 * Y2c[0], 0.5 * Y2c[1], 0.5 * Y2c[2])
            _legs(h[n], dirs[k, 0], 0.0, X0, X1, X2, Y0, Y1, Y2, a, ca, sa, l_cyl, l_pis, P, TH, S)
            for leg in range(4):
                for b in range(3):
                    for c in range(3):
                        f = 9 * leg + 3 * b + c
                        if k < 4:
                            MV[k, f] = masses[b] * P[leg, b, c, 1]
                        A[k, f] = 2.0 * P[leg, b, c, 2]
                if k < 4:
                    MV[k, 36 + leg] = J_axis * TH[leg, 0]
                A[k, 36 + leg] = TH[leg, 1]
        # a(e_j, e_j) = A_j; a(e_j, e_k) = ½(A_{j+k} − A_j − A_k) (polarisation)
        for j in range(4):
            for f in range(40):
                Q[j, f] = A[j, f]
        for pp in range(6):
            j, kk = pair_i[pp], pair_j[pp]
            for f in range(40):
                Q[4 + pp, f] = 0.5 * (A[4 + pp, f] - A[j, f] - A[kk, f])
        # T_ijk = Σ m V_i · a(e_j, e_k) + J θ̇_i θ̈(e_j, e_k): a (4 × 40)·(40 × 10) product
        for i in range(4):
            for j in range(4):
                for kk in range(j, 4):
                    qrow = Q[PJK[j, kk]]
                    acc = 0.0
                    for f in range(40):
                        acc += MV[i, f] * qrow[f]
                    T[i, j, kk] = acc
                    T[i, kk, j] = acc
        # symmetrise over i and the (already symmetric) pair j, k
        for i in range(4):
            for j in range(4):
                for kk in range(4):
                    out[n, i, j, kk] = (T[i, j, kk] + T[j, kk, i] + T[kk, i, j]) / 3.0


@njit(cache=True, inline="always", error_model="numpy")
def _jsincos(x0, x1, x2):
    s0, k0 = np.sin(x0), np.cos(x0)
    x11 = x1 * x1
    return (s0, k0 * x1, k0 * x2 - 0.5 * s0 * x11), (k0, -s0 * x1, -s0 * x2 - 0.5 * k0 * x11)


@njit(cache=True, inline="always", error_model="numpy")
def _j3mul(a, b, c):
    ab = _jmul(a[0], a[1], a[2], b[0], b[1], b[2])
    return _jmul(ab[0], ab[1], ab[2], c[0], c[1], c[2])


@njit(cache=True, inline="always", error_model="numpy")
def _jm(a, b):
    return _jmul(a[0], a[1], a[2], b[0], b[1], b[2])


@njit(cache=True, inline="always", error_model="numpy")
def _jadd(a, b, sgn):
    return (a[0] + sgn * b[0], a[1] + sgn * b[1], a[2] + sgn * b[2])


@njit(cache=True, error_model="numpy")
def _dynamics_kernel(q, qd, qdd, a, ca, sa, l_cyl, l_pis, l_pl, m_mp, m_sc, m_pl, m_cyl, m_pis, m_bl,
                     d_sc, I_rot, J_axis, grav, M_out, Q_out, G_out, T_out, U_out, s_out, sd_out, Js_out):
    """Kane's equations at N states, the compiled twin of rpsp.dynamics._dynamics_terms (Euler coordinates):
    curve 0 is the motion (q̇, q̈), curves 1..4 the unit Euler rates (Jacobian columns)."""
    N = q.shape[0]
    P = np.zeros((4, 3, 3, 3))
    TH = np.zeros((4, 2))
    S = np.zeros((4, 3))
    Vb = np.zeros((5, 4, 3, 3))   # leg bodies' velocities per curve
    Ab = np.zeros((4, 3, 3))      # leg bodies' accelerations, curve 0
    Zb = np.zeros((4, 3))         # leg bodies' heights
    Vp = np.zeros((5, 3, 3))      # platform, cabin, PS leg velocities per curve
    Ap = np.zeros((3, 3))         # their accelerations, curve 0
    W = np.zeros((5, 3))          # platform angular velocity per curve
    Wd = np.zeros(3)              # platform angular acceleration, curve 0
    THd = np.zeros((5, 4))        # leg rates per curve
    THdd = np.zeros(4)            # leg angular accelerations, curve 0
    Iw = np.zeros((3, 3))
    masses = (m_cyl, m_pis, m_bl)
    pmasses = (m_mp, m_sc, m_pl)
    for n in range(N):
        for k in range(5):
            if k == 0:
                c1 = (qd[n, 0], qd[n, 1], qd[n, 2], qd[n, 3])
                c2 = (0.5 * qdd[n, 0], 0.5 * qdd[n, 1], 0.5 * qdd[n, 2], 0.5 * qdd[n, 3])
            else:
                c1 = (1.0 if k == 1 else 0.0, 1.0 if k == 2 else 0.0, 1.0 if k == 3 else 0.0, 1.0 if k == 4 else 0.0)
                c2 = (0.0, 0.0, 0.0, 0.0)
            sx, cx = _jsincos(q[n, 1], c1[1], c2[1])
            sy, cy = _jsincos(q[n, 2], c1[2], c2[2])
            sz, cz = _jsincos(q[n, 3], c1[3], c2[3])
            # R = Rz·Ry·Rx (eq. 4), entry jets
            r00 = _jm(cz, cy)
            r10 = _jm(sz, cy)
            r20 = (-sy[0], -sy[1], -sy[2])
            r01 = _jadd(_j3mul(cz, sy, sx), _jm(sz, cx), -1.0)
            r11 = _jadd(_j3mul(sz, sy, sx), _jm(cz, cx), 1.0)
            r21 = _jm(cy, sx)
            r02 = _jadd(_j3mul(cz, sy, cx), _jm(sz, sx), 1.0)
            r12 = _jadd(_j3mul(sz, sy, cx), _jm(cz, sx), -1.0)
            r22 = _jm(cy, cx)
            X0, X1, X2 = (r00[0], r10[0], r20[0]), (r00[1], r10[1], r20[1]), (r00[2], r10[2], r20[2])
            Y0, Y1, Y2 = (r01[0], r11[0], r21[0]), (r01[1], r11[1], r21[1]), (r01[2], r11[2], r21[2])
            Z1, Z2 = (r02[1], r12[1], r22[1]), (r02[2], r12[2], r22[2])
            h0, h1, h2 = q[n, 0], c1[0], c2[0]
            _legs(h0, h1, h2, X0, X1, X2, Y0, Y1, Y2, a, ca, sa, l_cyl, l_pis, P, TH, S)
            for leg in range(4):
                THd[k, leg] = TH[leg, 0]
                if k == 0:
                    THdd[leg] = TH[leg, 1]
                    sd_out[n, leg] = S[leg, 1]
                    s_out[n, leg] = S[leg, 0]
                else:
                    Js_out[n, leg, k - 1] = S[leg, 1]
                for b in range(3):
                    for c in range(3):
                        Vb[k, leg, b, c] = P[leg, b, c, 1]
                        if k == 0:
                            Ab[leg, b, c] = 2.0 * P[leg, b, c, 2]
                    if k == 0:
                        Zb[leg, b] = P[leg, b, 2, 0]
            # platform (C), cabin (C + R d_sc), PS leg: velocities and accelerations
            for c in range(3):
                hz1 = h1 if c == 2 else 0.0
                hz2 = h2 if c == 2 else 0.0
                cab1 = d_sc[0] * X1[c] + d_sc[1] * Y1[c] + d_sc[2] * Z1[c]
                cab2 = d_sc[0] * X2[c] + d_sc[1] * Y2[c] + d_sc[2] * Z2[c]
                Vp[k, 0, c] = hz1
                Vp[k, 1, c] = hz1 + cab1
                Vp[k, 2, c] = hz1
                if k == 0:
                    Ap[0, c] = 2.0 * hz2
                    Ap[1, c] = 2.0 * (hz2 + cab2)
                    Ap[2, c] = 2.0 * hz2
            # ω from [ω] = Ṙ Rᵀ, ω̇ from [ω̇] = (R̈ − [ω]Ṙ) Rᵀ (rpsp.geometry.angular_velocity_acceleration)
            R0 = ((r00[0], r01[0], r02[0]), (r10[0], r11[0], r12[0]), (r20[0], r21[0], r22[0]))
            R1 = ((r00[1], r01[1], r02[1]), (r10[1], r11[1], r12[1]), (r20[1], r21[1], r22[1]))
            R2 = ((r00[2], r01[2], r02[2]), (r10[2], r11[2], r12[2]), (r20[2], r21[2], r22[2]))
            Wm = np.zeros((3, 3))
            for i in range(3):
                for j in range(3):
                    acc = 0.0
                    for l in range(3):
                        acc += R1[i][l] * R0[j][l]
                    Wm[i, j] = acc
            W[k, 0] = 0.5 * (Wm[2, 1] - Wm[1, 2])
            W[k, 1] = 0.5 * (Wm[0, 2] - Wm[2, 0])
            W[k, 2] = 0.5 * (Wm[1, 0] - Wm[0, 1])
            if k == 0:
                w = (W[0, 0], W[0, 1], W[0, 2])
                Dm = np.zeros((3, 3))
                for i in range(3):
                    for l in range(3):
                        # (2 R2 − [ω] R1)_il
                        wr = 0.0
                        if i == 0:
                            wr = -w[2] * R1[1][l] + w[1] * R1[2][l]
                        elif i == 1:
                            wr = w[2] * R1[0][l] - w[0] * R1[2][l]
                        else:
                            wr = -w[1] * R1[0][l] + w[0] * R1[1][l]
                        Dm[i, l] = 2.0 * R2[i][l] - wr
                Wd2 = np.zeros((3, 3))
                for i in range(3):
                    for j in range(3):
                        acc = 0.0
                        for l in range(3):
                            acc += Dm[i, l] * R0[j][l]
                        Wd2[i, j] = acc
                Wd[0] = 0.5 * (Wd2[2, 1] - Wd2[1, 2])
                Wd[1] = 0.5 * (Wd2[0, 2] - Wd2[2, 0])
                Wd[2] = 0.5 * (Wd2[1, 0] - Wd2[0, 1])
                # base-frame inertia of platform + cabin + blocks: R0 · I_rot · R0ᵀ
                for i in range(3):
                    for j in range(3):
                        acc = 0.0
                        for l in range(3):
                            for m in range(3):
                                acc += R0[i][l] * I_rot[l, m] * R0[j][m]
                        Iw[i, j] = acc
        # assemble
        T = 0.0
        U = 0.0
        for kk in range(4):
            Q_out[n, kk] = 0.0
            G_out[n, kk] = 0.0
            for ll in range(4):
                M_out[n, kk, ll] = 0.0
        for leg in range(4):
            for b in range(3):
                mb = masses[b]
                U += mb * grav * Zb[leg, b]
                for c in range(3):
                    T += 0.5 * mb * Vb[0, leg, b, c] * Vb[0, leg, b, c]
                    fc = mb * (Ab[leg, b, c] + (grav if c == 2 else 0.0))
                    for kk in range(4):
                        Q_out[n, kk] += Vb[kk + 1, leg, b, c] * fc
                        if c == 2:
                            G_out[n, kk] += mb * grav * Vb[kk + 1, leg, b, c]
                        for ll in range(4):
                            M_out[n, kk, ll] += mb * Vb[kk + 1, leg, b, c] * Vb[ll + 1, leg, b, c]
            # leg rotor about e_i: T = ½ J θ̇², Q_k += J θ̇_k θ̈, M_kl += J θ̇_k θ̇_l
            T += 0.5 * J_axis * THd[0, leg] * THd[0, leg]
            for kk in range(4):
                Q_out[n, kk] += J_axis * THd[kk + 1, leg] * THdd[leg]
                for ll in range(4):
                    M_out[n, kk, ll] += J_axis * THd[kk + 1, leg] * THd[ll + 1, leg]
        for b in range(3):
            mb = pmasses[b]
            for c in range(3):
                T += 0.5 * mb * Vp[0, b, c] * Vp[0, b, c]
                fc = mb * (Ap[b, c] + (grav if c == 2 else 0.0))
                for kk in range(4):
                    Q_out[n, kk] += Vp[kk + 1, b, c] * fc
                    if c == 2:
                        G_out[n, kk] += mb * grav * Vp[kk + 1, b, c]
                    for ll in range(4):
                        M_out[n, kk, ll] += mb * Vp[kk + 1, b, c] * Vp[ll + 1, b, c]
        hplat = q[n, 0]
        zc = hplat + d_sc[0] * R0[2][0] + d_sc[1] * R0[2][1] + d_sc[2] * R0[2][2]
        U += grav * (m_mp * hplat + m_sc * zc + m_pl * (hplat - 0.5 * l_pl))
        # platform group rotor
        Iw0 = (Iw[0, 0] * W[0, 0] + Iw[0, 1] * W[0, 1] + Iw[0, 2] * W[0, 2],
               Iw[1, 0] * W[0, 0] + Iw[1, 1] * W[0, 1] + Iw[1, 2] * W[0, 2],
               Iw[2, 0] * W[0, 0] + Iw[2, 1] * W[0, 1] + Iw[2, 2] * W[0, 2])
        T += 0.5 * (W[0, 0] * Iw0[0] + W[0, 1] * Iw0[1] + W[0, 2] * Iw0[2])
        tau = np.zeros(3)
        for i in range(3):
            tau[i] = Iw[i, 0] * Wd[0] + Iw[i, 1] * Wd[1] + Iw[i, 2] * Wd[2]
        tau[0] += W[0, 1] * Iw0[2] - W[0, 2] * Iw0[1]
        tau[1] += W[0, 2] * Iw0[0] - W[0, 0] * Iw0[2]
        tau[2] += W[0, 0] * Iw0[1] - W[0, 1] * Iw0[0]
        for kk in range(4):
            for i in range(3):
                Q_out[n, kk] += W[kk + 1, i] * tau[i]
                for ll in range(4):
                    for j in range(3):
                        M_out[n, kk, ll] += W[kk + 1, i] * Iw[i, j] * W[ll + 1, j]
        T_out[n] = T
        U_out[n] = U


def leg_power_tensor_fast(model, q: np.ndarray) -> np.ndarray:
    """S (N, 4, 4, 4) of :func:`rpsp.dynamics.leg_power_tensor` (twist convention), compiled."""
    from .geometry import rotation_matrix

    q = np.ascontiguousarray(q, dtype=float)
    R = np.ascontiguousarray(rotation_matrix(q[:, 1:4]))
    out = np.empty((q.shape[0], 4, 4, 4))
    _tensor_kernel(np.ascontiguousarray(q[:, 0]), R, float(model.a), float(np.cos(model.alpha)),
                   float(np.sin(model.alpha)), float(model.l_cyl), float(model.l_pis), float(model.m_cyl),
                   float(model.m_pis), float(model.m_bl), float(model.I_cyl[0, 0] + model.I_pis[0, 0]),
                   _DIRS, _PAIR_I, _PAIR_J, out)
    return out


def dynamics_terms_fast(model, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray):
    """(M, Q, G, T, U, s, sd, J_s) of :func:`rpsp.dynamics.dynamics_terms`, compiled."""
    from .dynamics import block_group_inertia

    q, qd, qdd = (np.ascontiguousarray(x, dtype=float) for x in (q, qd, qdd))
    N = q.shape[0]
    M = np.empty((N, 4, 4))
    Q = np.empty((N, 4))
    G = np.empty((N, 4))
    T = np.empty(N)
    U = np.empty(N)
    s = np.empty((N, 4))
    sd = np.empty((N, 4))
    Js = np.empty((N, 4, 4))
    I_rot = np.ascontiguousarray(model.I_mp + model.I_sc + block_group_inertia(model))
    _dynamics_kernel(q, qd, qdd, float(model.a), float(np.cos(model.alpha)), float(np.sin(model.alpha)),
                     float(model.l_cyl), float(model.l_pis), float(model.l_pl), float(model.m_mp),
                     float(model.m_sc), float(model.m_pl), float(model.m_cyl), float(model.m_pis),
                     float(model.m_bl), np.ascontiguousarray(model.d_sc, dtype=float), I_rot,
                     float(model.I_cyl[0, 0] + model.I_pis[0, 0]), float(model.g), M, Q, G, T, U, s, sd, Js)
    return M, Q, G, T, U, s, sd, Js


@njit(cache=True, inline="always", error_model="numpy")
def _frame(sx, cx, sy, cy, sz, cz):
    """The platform axes X, Y, Z (columns of R = Rz(φz)·Ry(φy)·Rx(φx)) from the angles' sines and cosines."""
    X = (cz * cy, sz * cy, -sy)
    Y = (cz * sy * sx - sz * cx, sz * sy * sx + cz * cx, cy * sx)
    Z = (cz * sy * cx + sz * sx, sz * sy * cx - cz * sx, cy * cx)
    return X, Y, Z


@njit(cache=True, inline="always", error_model="numpy")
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


@njit(cache=True, error_model="numpy")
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


def warmup() -> None:
    """Compile (or load from numba's on-disk cache) every kernel once, e.g. at image build time."""
    if not HAVE_NUMBA:
        return
    from .model import make_model

    m = make_model(0.83, 0.46)
    q = np.array([[1.9, 0.05, -0.03, 0.1]])
    leg_power_tensor_fast(m, q)
    dynamics_terms_fast(m, q, q * 0.1, q * 0.1)
    constraints_fast(m, q)
    kci_fast(m, q)
    subcells_feasible(m, q, np.full(4, 0.01))
    grid_violations(m, q[:, 0], q[:, 1], q[:, 2], q[:, 3])
    grid_constraints(m, q[:, 0], q[:, 1], q[:, 2], q[:, 3])
    from .objectives.power import maximise_power
    maximise_power(leg_power_tensor_fast(m, q))


# ----------------------------------------------------------------------------------------------------
# λ_pt maximiser (rpsp.objectives.power.maximise_power's algorithm, per pose in registers)


@njit(cache=True, error_model="numpy")
def _cubic(S, u):
    p = 0.0
    for i in range(4):
        for j in range(4):
            sij = 0.0
            for k in range(4):
                sij += S[i, j, k] * u[k]
            p += sij * u[i] * u[j]
    return p


@njit(cache=True, error_model="numpy")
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
                    Vv[a, b] = 1.0 if a == b else 0.0
            for _sweep in range(50):
                off = E[0, 1] ** 2 + E[0, 2] ** 2 + E[1, 2] ** 2
                if off <= 1e-30 * (E[0, 0] ** 2 + E[1, 1] ** 2 + E[2, 2] ** 2) + 1e-300:
                    break
                for p in range(2):
                    for q in range(p + 1, 3):
                        if E[p, q] == 0.0:
                            continue
                        th = (E[q, q] - E[p, p]) / (2.0 * E[p, q])
                        tt = (1.0 if th >= 0 else -1.0) / (abs(th) + np.sqrt(th * th + 1.0))
                        cc = 1.0 / np.sqrt(tt * tt + 1.0)
                        ss = tt * cc
                        for k in range(3):
                            x, z = E[k, p], E[k, q]
                            E[k, p] = cc * x - ss * z
                            E[k, q] = ss * x + cc * z
                        for k in range(3):
                            x, z = E[p, k], E[q, k]
                            E[p, k] = cc * x - ss * z
                            E[q, k] = ss * x + cc * z
                        for k in range(3):
                            x, z = Vv[k, p], Vv[k, q]
                            Vv[k, p] = cc * x - ss * z
                            Vv[k, q] = ss * x + cc * z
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


@njit(cache=True, error_model="numpy")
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


@njit(cache=True, error_model="numpy")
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


@njit(cache=True, error_model="numpy")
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


@njit(cache=True, inline="always", error_model="numpy")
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


@njit(cache=True, error_model="numpy")
def _kci_kernel(q, a, ca, sa, l_cyl, l_pis, out):
    _, _, P, TH, S, J = _scratch()
    for n in range(q.shape[0]):
        X0, Y0, _ = _frame(np.sin(q[n, 1]), np.cos(q[n, 1]), np.sin(q[n, 2]), np.cos(q[n, 2]), np.sin(q[n, 3]),
                           np.cos(q[n, 3]))
        out[n] = _kci1(q[n, 0], X0, Y0, a, ca, sa, l_cyl, l_pis, P, TH, S, J)


@njit(cache=True, error_model="numpy")
def _scratch():
    """Per-kernel scratch of _cons1 and _kci1: V (1, 7), joint (1, 4), P, TH, S (legs' jets), J (4, 4)."""
    return (np.zeros((1, 7), dtype=np.bool_), np.zeros((1, 4)), np.zeros((4, 3, 3, 3)), np.zeros((4, 2)),
            np.zeros((4, 3)), np.zeros((4, 4)))


@njit(cache=True, error_model="numpy")
def _grid_kernel(hs, px, py, pz, a, ca, sa, s_min, s_max, b_min, b_max, gamma_max, kci_min, l_cyl, l_pis,
                 geo, feas, kci):
    """Every constraint on the product grid hs × px × py × pz (sines and cosines per axis computed once):
    geo (every constraint but KCI), feas (all, KCI ≥ kci_min) and KCI (NaN where not geo) per point."""
    cos_g = np.cos(gamma_max)
    sx, cx = np.sin(px), np.cos(px)
    sy, cy = np.sin(py), np.cos(py)
    sz, cz = np.sin(pz), np.cos(pz)
    V, joint, P, TH, S, J = _scratch()
    for i in range(hs.shape[0]):
        h = hs[i]
        for j in range(px.shape[0]):
            for m in range(py.shape[0]):
                # cos(tilt) = cos φx·cos φy: the whole φz row violates eq. 96d (the same test as _cons1's)
                tilted = min(1.0, max(-1.0, cy[m] * cx[j])) < cos_g
                for k in range(pz.shape[0]):
                    if tilted:
                        ok = False
                    else:
                        X, Y, Z = _frame(sx[j], cx[j], sy[m], cy[m], sz[k], cz[k])
                        ok, _, _ = _cons1(h, X, Y, Z, a, ca, sa, s_min, s_max, b_min, b_max, cos_g, V, joint,
                                          0, False)
                    geo[i, j, m, k] = ok
                    if ok:
                        kc = _kci1(h, X, Y, a, ca, sa, l_cyl, l_pis, P, TH, S, J)
                        kci[i, j, m, k] = kc
                        feas[i, j, m, k] = not (kc < kci_min)
                    else:
                        kci[i, j, m, k] = np.nan
                        feas[i, j, m, k] = False


@njit(cache=True, error_model="numpy")
def _subcells_kernel(qc, step, a, ca, sa, s_min, s_max, b_min, b_max, gamma_max, kci_min, l_cyl, l_pis, feas):
    """Feasibility at the 2⁴ points qc[n] ± ¼·step per axis (offset bits h, φx, φy, φz, h most significant),
    generated here: no (N, 16, 4) pose array (a fresh array of that size costs more in page faults here than
    the constraints)."""
    cos_g = np.cos(gamma_max)
    V, joint, P, TH, S, J = _scratch()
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
            X, Y, Z = _frame(sx0 * cdx + gx * cx0 * sdx, cx0 * cdx - gx * sx0 * sdx,
                             sy0 * cdy + gy * cy0 * sdy, cy0 * cdy - gy * sy0 * sdy,
                             sz0 * cdz + gz * cz0 * sdz, cz0 * cdz - gz * sz0 * sdz)
            ok, _, _ = _cons1(h, X, Y, Z, a, ca, sa, s_min, s_max, b_min, b_max, cos_g, V, joint, 0, False)
            if ok and kci_min > 0:
                ok = not (_kci1(h, X, Y, a, ca, sa, l_cyl, l_pis, P, TH, S, J) < kci_min)
            feas[n, o] = ok


def subcells_feasible(model, qc: np.ndarray, step: np.ndarray) -> np.ndarray:
    """(N, 16) bool: every constraint at the 16 points qc ± ¼·step (offset o: bit 3 h, 2 φx, 1 φy, 0 φz set
    → +¼; the order of ``np.meshgrid(*[[-¼, ¼]]*4, indexing="ij")``)."""
    qc = np.ascontiguousarray(qc, dtype=float)
    out = np.empty((qc.shape[0], 16), dtype=np.bool_)
    _subcells_kernel(qc, np.ascontiguousarray(step, dtype=float), float(model.a), float(np.cos(model.alpha)),
                     float(np.sin(model.alpha)), float(model.s_min), float(model.s_max), float(model.b_min),
                     float(model.b_max), float(model.gamma_max), float(model.kci_min), float(model.l_cyl),
                     float(model.l_pis), out)
    return out


@njit(cache=True, error_model="numpy")
def _violation_grid_kernel(hs, px, py, pz, a, ca, sa, s_min, s_max, b_min, b_max, gamma_max, V, viol):
    """On the product grid (flattened, h slowest): V (n, 7) violated constraints and the violation
    measure (0 where geometrically feasible, else ≥ 1e-12), for the report of a geometrically empty design."""
    cos_g = np.cos(gamma_max)
    joint = np.zeros((1, 4))
    n = 0
    for i in range(hs.shape[0]):
        for j in range(px.shape[0]):
            sx, cx = np.sin(px[j]), np.cos(px[j])
            for m in range(py.shape[0]):
                sy, cy = np.sin(py[m]), np.cos(py[m])
                for k in range(pz.shape[0]):
                    X, Y, Z = _frame(sx, cx, sy, cy, np.sin(pz[k]), np.cos(pz[k]))
                    ok, _, ex = _cons1(hs[i], X, Y, Z, a, ca, sa, s_min, s_max, b_min, b_max, cos_g, V, joint, n,
                                       False, True)
                    viol[n] = 0.0 if ok else max(ex, 1e-12)
                    n += 1


def grid_violations(model, hs: np.ndarray, px: np.ndarray, py: np.ndarray, pz: np.ndarray):
    """(violated (n, 7), violation measure (n,)) on the product grid, flattened in C order (h slowest)."""
    n = len(hs) * len(px) * len(py) * len(pz)
    V = np.empty((n, 7), dtype=np.bool_)
    viol = np.empty(n)
    f = [np.ascontiguousarray(x, dtype=float) for x in (hs, px, py, pz)]
    _violation_grid_kernel(*f, float(model.a), float(np.cos(model.alpha)), float(np.sin(model.alpha)),
                           float(model.s_min), float(model.s_max), float(model.b_min), float(model.b_max),
                           float(model.gamma_max), V, viol)
    return V, viol


def grid_constraints(model, hs: np.ndarray, px: np.ndarray, py: np.ndarray, pz: np.ndarray):
    """(geo, feasible, kci float32), each shaped (len(hs), len(px), len(py), len(pz)), on a product grid."""
    shape = (len(hs), len(px), len(py), len(pz))
    geo = np.empty(shape, dtype=np.bool_)
    feas = np.empty(shape, dtype=np.bool_)
    kci = np.empty(shape, dtype=np.float32)
    f = [np.ascontiguousarray(x, dtype=float) for x in (hs, px, py, pz)]
    _grid_kernel(*f, float(model.a), float(np.cos(model.alpha)), float(np.sin(model.alpha)), float(model.s_min),
                 float(model.s_max), float(model.b_min), float(model.b_max), float(model.gamma_max),
                 float(model.kci_min), float(model.l_cyl), float(model.l_pis), geo, feas, kci)
    return geo, feas, kci


def kci_fast(model, q: np.ndarray) -> np.ndarray:
    q = np.ascontiguousarray(q, dtype=float)
    out = np.empty(q.shape[0])
    _kci_kernel(q, float(model.a), float(np.cos(model.alpha)), float(np.sin(model.alpha)), float(model.l_cyl),
                float(model.l_pis), out)
    return out
