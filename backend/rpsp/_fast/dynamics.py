"""Compiled twins of rpsp.dynamics: the leg-power tensor of λ_pt (twist convention) and Kane's equations.

Why numba: the workspace evaluation needs the tensor S (P_trans(ν) = S(ν, ν, ν)) at every feasible grid
pose, ~10⁵ poses per design. The vectorised jet code of :mod:`rpsp.dynamics` computes it at ~4·10⁴ poses/s
on one core (10 jet directions over (K, N, 4, 3) arrays: memory-bound); the target is 2·10⁵. These kernels
run the *same* jet arithmetic per pose in registers: geometry as in :func:`rpsp.geometry.geometry` (the
two-axis closed form, :mod:`._legs`), body motion as in :func:`rpsp.dynamics.body_states`. They are not a
second model: the tests require them to equal :func:`rpsp.dynamics.leg_power_tensor` (1e-10 relative) and
:func:`rpsp.dynamics.dynamics_terms` (1e-12) with ``backend="numpy"`` on random poses and designs.

The tensor's jets run along the constant-twist curves h(t) = h + ḣt, R(t) = exp([ω]t)·R; Kane's along the
motion q(t) = q + q̇t + ½q̈t² and the unit Euler rates.
"""

from __future__ import annotations

import numpy as np

from ._jets import coef, cross, jdiv, jsincos_at, jvec
from ._legs import leg_vectors
from ._numba import inline, kernel
from ._pack import pack
from ._rotation import frame, frame_values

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


@kernel
def _leg_bodies(h, X, Y, a, ca, sa, l_cyl, l_pis, P, TH, S):
    """Jets of the legs' bodies from the jet of h and the jet vectors X, Y of R's first two columns (the body
    motion of rpsp.dynamics.body_states). Writes P[leg, body (cyl, pis, block), xyz, coef] (mass-centre
    Taylor coefficients, A_i included), TH[leg] = (θ̇, θ̈) about e_i and S[leg, coef] (strokes)."""
    _, _, _, _, d, s = leg_vectors(h, X, Y, a, ca, sa)
    for leg in range(4):
        if leg == 0:
            Ax, Ay, ex, ey = a, 0.0, 1.0, 0.0
        elif leg == 1:
            Ax, Ay, ex, ey = 0.0, a, 0.0, 1.0
        elif leg == 2:
            Ax, Ay, ex, ey = -a, 0.0, -1.0, 0.0
        else:
            Ax, Ay, ex, ey = 0.0, -a, 0.0, -1.0
        dx, dy, dz = d[leg]
        sj = s[leg]
        for j in range(3):
            S[leg, j] = sj[j]
        fx, fy, fz = jdiv(dx, sj), jdiv(dy, sj), jdiv(dz, sj)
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


@inline
def _pair_index(j, k):
    """Curve index of the pair (j, k) in _DIRS: j for j = k, else 4 + the pair's index in _PAIRS."""
    if j == k:
        return j
    if j > k:
        j, k = k, j
    return 4 + (j * (7 - j)) // 2 + (k - j - 1)


@inline
def pose_tensor(h, X0, Y0, p, dirs, pair_i, pair_j, L0, MV, A, T, out):
    """The symmetric leg-power tensor at one pose (R's first two columns X0, Y0) into out (4, 4, 4): the
    arithmetic of :func:`_leg_bodies` along the 10 curves, with every value (order 0) computed once per pose
    and every division by a value a product with its reciprocal. Legs 1, 3 move in the y-z plane and legs 2, 4
    in the x-z plane, so each leg has two nonzero components of d and f; the three bodies' kinetic terms
    Σ_b m_b V_b·A_b (cylinder l_cyl·f, piston d − l_pis·f, block d) are α dV·dA + β fV·fA − γ (dV·fA + fV·dA)
    with α = m_pis + m_bl, β = m_cyl l_cyl² + m_pis l_pis², γ = m_pis l_pis: 5 features per leg (2 of d, 2 of
    f, the rotation) instead of 10. Scratch: L0 (4, 8), MV (4, 20), A (20, 10) (feature, curve), T (4, 10)."""
    a, ca, sa = p.a, p.ca, p.sa
    al = p.m_pis + p.m_bl
    be = p.m_cyl * p.l_cyl * p.l_cyl + p.m_pis * p.l_pis * p.l_pis
    ga = p.m_pis * p.l_pis
    ux0, uy0, uz0 = ca * X0[0] - sa * Y0[0], ca * X0[1] - sa * Y0[1], ca * X0[2] - sa * Y0[2]
    vx0, vy0, vz0 = ca * X0[0] + sa * Y0[0], ca * X0[1] + sa * Y0[1], ca * X0[2] + sa * Y0[2]
    ru = 1.0 / ux0
    rv = 1.0 / vy0
    b10 = a * ru
    b20 = a * rv
    # per leg, order 0: the two components (D0, D1) of d, 1/s, and f = d/s
    for leg in range(4):
        sg = 1.0 if leg < 2 else -1.0
        if leg % 2 == 0:
            D0, D1 = sg * b10 * uy0, h + sg * b10 * uz0
        else:
            D0, D1 = sg * b20 * vx0, h + sg * b20 * vz0
        s0 = np.sqrt(D0 * D0 + D1 * D1)
        rs = 1.0 / s0
        L0[leg, 0] = D0
        L0[leg, 1] = D1
        L0[leg, 2] = rs
        L0[leg, 3] = D0 * rs
        L0[leg, 4] = D1 * rs
    for k in range(10):
        hd, wx, wy, wz = dirs[k, 0], dirs[k, 1], dirs[k, 2], dirs[k, 3]
        X1 = cross(wx, wy, wz, X0)
        Y1 = cross(wx, wy, wz, Y0)
        X2c = cross(wx, wy, wz, X1)
        Y2c = cross(wx, wy, wz, Y1)
        ux1, uy1, uz1 = ca * X1[0] - sa * Y1[0], ca * X1[1] - sa * Y1[1], ca * X1[2] - sa * Y1[2]
        vx1, vy1, vz1 = ca * X1[0] + sa * Y1[0], ca * X1[1] + sa * Y1[1], ca * X1[2] + sa * Y1[2]
        ux2 = 0.5 * (ca * X2c[0] - sa * Y2c[0])
        uy2 = 0.5 * (ca * X2c[1] - sa * Y2c[1])
        uz2 = 0.5 * (ca * X2c[2] - sa * Y2c[2])
        vx2 = 0.5 * (ca * X2c[0] + sa * Y2c[0])
        vy2 = 0.5 * (ca * X2c[1] + sa * Y2c[1])
        vz2 = 0.5 * (ca * X2c[2] + sa * Y2c[2])
        # b1 = a/u_x, b2 = a/v_y (jets), and the products b1·u_y, b1·u_z, b2·v_x, b2·v_z
        b11 = -b10 * ux1 * ru
        b12 = -(b10 * ux2 + b11 * ux1) * ru
        b21 = -b20 * vy1 * rv
        b22 = -(b20 * vy2 + b21 * vy1) * rv
        pa1, pa2 = b10 * uy1 + b11 * uy0, b10 * uy2 + b11 * uy1 + b12 * uy0
        pb1, pb2 = b10 * uz1 + b11 * uz0, b10 * uz2 + b11 * uz1 + b12 * uz0
        qa1, qa2 = b20 * vx1 + b21 * vx0, b20 * vx2 + b21 * vx1 + b22 * vx0
        qb1, qb2 = b20 * vz1 + b21 * vz0, b20 * vz2 + b21 * vz1 + b22 * vz0
        for leg in range(4):
            sg = 1.0 if leg < 2 else -1.0
            if leg % 2 == 0:
                d01, d02, d11, d12 = sg * pa1, sg * pa2, hd + sg * pb1, sg * pb2
            else:
                d01, d02, d11, d12 = sg * qa1, sg * qa2, hd + sg * qb1, sg * qb2
            D0, D1, rs, F0, F1 = L0[leg, 0], L0[leg, 1], L0[leg, 2], L0[leg, 3], L0[leg, 4]
            # s = ‖d‖: s1 = d·ḋ/s, s2 = (2 d·d₂ + ‖ḋ‖² − s1²)/(2s); f = d/s
            s1 = (D0 * d01 + D1 * d11) * rs
            s2 = (2.0 * (D0 * d02 + D1 * d12) + d01 * d01 + d11 * d11 - s1 * s1) * (0.5 * rs)
            f01 = (d01 - F0 * s1) * rs
            f11 = (d11 - F1 * s1) * rs
            f02 = (d02 - F0 * s2 - f01 * s1) * rs
            f12 = (d12 - F1 * s2 - f11 * s1) * rs
            # θ about e_i: θ̇ = e·(f × ḟ), θ̈ = 2 e·(f × f₂); e·(f × g) = τ (f0 g1 − f1 g0)
            tau = 1.0 if (leg == 0 or leg == 3) else -1.0
            c = 5 * leg
            if k < 4:
                MV[k, c] = al * d01 - ga * f01
                MV[k, c + 1] = al * d11 - ga * f11
                MV[k, c + 2] = be * f01 - ga * d01
                MV[k, c + 3] = be * f11 - ga * d11
                MV[k, c + 4] = p.J_axis * tau * (F0 * f11 - F1 * f01)
            A[c, k] = 2.0 * d02
            A[c + 1, k] = 2.0 * d12
            A[c + 2, k] = 2.0 * f02
            A[c + 3, k] = 2.0 * f12
            A[c + 4, k] = 2.0 * tau * (F0 * f12 - F1 * f02)
    # a(e_j, e_j) = A_j; a(e_j, e_k) = ½(A_{j+k} − A_j − A_k) (polarisation), in place
    for pp in range(6):
        j, kk = pair_i[pp], pair_j[pp]
        for f in range(20):
            A[f, 4 + pp] = 0.5 * (A[f, 4 + pp] - A[f, j] - A[f, kk])
    # T_i(jk) = Σ_f MV_if · a_f(e_j, e_k): a (4 × 20)·(20 × 10) product, the 10 sums of a row in registers
    # (each summed over f in order)
    for i in range(4):
        t0 = t1 = t2 = t3 = t4 = t5 = t6 = t7 = t8 = t9 = 0.0
        for f in range(20):
            mv = MV[i, f]
            t0 += mv * A[f, 0]
            t1 += mv * A[f, 1]
            t2 += mv * A[f, 2]
            t3 += mv * A[f, 3]
            t4 += mv * A[f, 4]
            t5 += mv * A[f, 5]
            t6 += mv * A[f, 6]
            t7 += mv * A[f, 7]
            t8 += mv * A[f, 8]
            t9 += mv * A[f, 9]
        T[i, 0] = t0
        T[i, 1] = t1
        T[i, 2] = t2
        T[i, 3] = t3
        T[i, 4] = t4
        T[i, 5] = t5
        T[i, 6] = t6
        T[i, 7] = t7
        T[i, 8] = t8
        T[i, 9] = t9
    # symmetrise: S_ijk = (T_i(jk) + T_j(ki) + T_k(ij))/3, curve index of a pair (j, k) as in _DIRS
    for i in range(4):
        for j in range(i, 4):
            for kk in range(j, 4):
                v = (T[i, _pair_index(j, kk)] + T[j, _pair_index(i, kk)] + T[kk, _pair_index(i, j)]) / 3.0
                out[i, j, kk] = v
                out[i, kk, j] = v
                out[j, i, kk] = v
                out[j, kk, i] = v
                out[kk, i, j] = v
                out[kk, j, i] = v


@inline
def tensor_scratch():
    """Scratch of :func:`pose_tensor`: L0 (4, 8), MV (4, 20), A (20, 10), T (4, 10)."""
    return np.zeros((4, 8)), np.zeros((4, 20)), np.zeros((20, 10)), np.zeros((4, 10))


@kernel
def _tensor_kernel(q, p, dirs, pair_i, pair_j, out):
    L0, MV, A, T = tensor_scratch()
    for n in range(q.shape[0]):
        X0, Y0, _ = frame_values(np.sin(q[n, 1]), np.cos(q[n, 1]), np.sin(q[n, 2]), np.cos(q[n, 2]),
                                 np.sin(q[n, 3]), np.cos(q[n, 3]))
        pose_tensor(q[n, 0], X0, Y0, p, dirs, pair_i, pair_j, L0, MV, A, T, out[n])


@inline
def _accumulate(q0, q1, q2, q3, g0, g1, g2, g3, m00, m01, m02, m03, m11, m12, m13, m22, m23, m33, mb, grav, vertical,
                fc, v1, v2, v3, v4):
    """One body's velocity component (v1..v4 along the 4 Jacobian curves) into Q (v·f), G (m g v where it is
    vertical) and M's upper triangle (m v_k v_l), in the numpy reference's order (k, then l ≥ k)."""
    q0 += v1 * fc
    if vertical:
        g0 += mb * grav * v1
    m00 += mb * v1 * v1
    m01 += mb * v1 * v2
    m02 += mb * v1 * v3
    m03 += mb * v1 * v4
    q1 += v2 * fc
    if vertical:
        g1 += mb * grav * v2
    m11 += mb * v2 * v2
    m12 += mb * v2 * v3
    m13 += mb * v2 * v4
    q2 += v3 * fc
    if vertical:
        g2 += mb * grav * v3
    m22 += mb * v3 * v3
    m23 += mb * v3 * v4
    q3 += v4 * fc
    if vertical:
        g3 += mb * grav * v4
    m33 += mb * v4 * v4
    return q0, q1, q2, q3, g0, g1, g2, g3, m00, m01, m02, m03, m11, m12, m13, m22, m23, m33


@inline
def _add_wt(acc, W, tau, k):
    """acc + Σ_i W[k, i] τ_i, term by term."""
    for i in range(3):
        acc += W[k, i] * tau[i]
    return acc


@inline
def _add_wiw(acc, W, Iw, k, l):
    """acc + Σ_ij W[k, i] Iw[i, j] W[l, j], term by term (i, then j)."""
    for i in range(3):
        for j in range(3):
            acc += W[k, i] * Iw[i, j] * W[l, j]
    return acc


@kernel
def _dynamics_kernel(q, qd, qdd, p, M_out, Q_out, G_out, T_out, U_out, s_out, sd_out, Js_out):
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
    Wm = np.zeros((3, 3))         # per-pose scratch, allocated once
    Dm = np.zeros((3, 3))
    Wd2 = np.zeros((3, 3))
    tau = np.zeros(3)
    masses = (p.m_cyl, p.m_pis, p.m_bl)
    pmasses = (p.m_mp, p.m_sc, p.m_pl)
    d_sc, I_rot, J_axis, grav = p.d_sc, p.I_rot, p.J_axis, p.g
    for n in range(N):
        # the angles' sines and cosines, once for the five curves
        s1, k1 = np.sin(q[n, 1]), np.cos(q[n, 1])
        s2, k2 = np.sin(q[n, 2]), np.cos(q[n, 2])
        s3, k3 = np.sin(q[n, 3]), np.cos(q[n, 3])
        for k in range(5):
            if k == 0:
                c1 = (qd[n, 0], qd[n, 1], qd[n, 2], qd[n, 3])
                c2 = (0.5 * qdd[n, 0], 0.5 * qdd[n, 1], 0.5 * qdd[n, 2], 0.5 * qdd[n, 3])
            else:
                c1 = (1.0 if k == 1 else 0.0, 1.0 if k == 2 else 0.0, 1.0 if k == 3 else 0.0, 1.0 if k == 4 else 0.0)
                c2 = (0.0, 0.0, 0.0, 0.0)
            sx, cx = jsincos_at(s1, k1, (q[n, 1], c1[1], c2[1]))
            sy, cy = jsincos_at(s2, k2, (q[n, 2], c1[2], c2[2]))
            sz, cz = jsincos_at(s3, k3, (q[n, 3], c1[3], c2[3]))
            X, Y, Z = frame(sx, cx, sy, cy, sz, cz)
            X0, X1, X2 = coef(X, 0), coef(X, 1), coef(X, 2)
            Y0, Y1, Y2 = coef(Y, 0), coef(Y, 1), coef(Y, 2)
            Z0, Z1, Z2 = coef(Z, 0), coef(Z, 1), coef(Z, 2)
            h1, h2 = c1[0], c2[0]
            _leg_bodies((q[n, 0], h1, h2), X, Y, p.a, p.ca, p.sa, p.l_cyl, p.l_pis, P, TH, S)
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
            R0 = ((X0[0], Y0[0], Z0[0]), (X0[1], Y0[1], Z0[1]), (X0[2], Y0[2], Z0[2]))
            R1 = ((X1[0], Y1[0], Z1[0]), (X1[1], Y1[1], Z1[1]), (X1[2], Y1[2], Z1[2]))
            R2 = ((X2[0], Y2[0], Z2[0]), (X2[1], Y2[1], Z2[1]), (X2[2], Y2[2], Z2[2]))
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
        # assemble: M (upper triangle), Q and G in registers, each summed in the order of the numpy reference
        T = 0.0
        U = 0.0
        q0 = q1 = q2 = q3 = 0.0
        g0 = g1 = g2 = g3 = 0.0
        m00 = m01 = m02 = m03 = m11 = m12 = m13 = m22 = m23 = m33 = 0.0
        for leg in range(4):
            for b in range(3):
                mb = masses[b]
                U += mb * grav * Zb[leg, b]
                for c in range(3):
                    T += 0.5 * mb * Vb[0, leg, b, c] * Vb[0, leg, b, c]
                    fc = mb * (Ab[leg, b, c] + (grav if c == 2 else 0.0))
                    v1, v2, v3, v4 = Vb[1, leg, b, c], Vb[2, leg, b, c], Vb[3, leg, b, c], Vb[4, leg, b, c]
                    q0, q1, q2, q3, g0, g1, g2, g3, m00, m01, m02, m03, m11, m12, m13, m22, m23, m33 = _accumulate(
                        q0, q1, q2, q3, g0, g1, g2, g3, m00, m01, m02, m03, m11, m12, m13, m22, m23, m33,
                        mb, grav, c == 2, fc, v1, v2, v3, v4)
            # leg rotor about e_i: T = ½ J θ̇², Q_k += J θ̇_k θ̈, M_kl += J θ̇_k θ̇_l
            T += 0.5 * J_axis * THd[0, leg] * THd[0, leg]
            t1, t2, t3, t4, tdd = THd[1, leg], THd[2, leg], THd[3, leg], THd[4, leg], THdd[leg]
            q0 += J_axis * t1 * tdd
            m00 += J_axis * t1 * t1
            m01 += J_axis * t1 * t2
            m02 += J_axis * t1 * t3
            m03 += J_axis * t1 * t4
            q1 += J_axis * t2 * tdd
            m11 += J_axis * t2 * t2
            m12 += J_axis * t2 * t3
            m13 += J_axis * t2 * t4
            q2 += J_axis * t3 * tdd
            m22 += J_axis * t3 * t3
            m23 += J_axis * t3 * t4
            q3 += J_axis * t4 * tdd
            m33 += J_axis * t4 * t4
        for b in range(3):
            mb = pmasses[b]
            for c in range(3):
                T += 0.5 * mb * Vp[0, b, c] * Vp[0, b, c]
                fc = mb * (Ap[b, c] + (grav if c == 2 else 0.0))
                v1, v2, v3, v4 = Vp[1, b, c], Vp[2, b, c], Vp[3, b, c], Vp[4, b, c]
                q0, q1, q2, q3, g0, g1, g2, g3, m00, m01, m02, m03, m11, m12, m13, m22, m23, m33 = _accumulate(
                    q0, q1, q2, q3, g0, g1, g2, g3, m00, m01, m02, m03, m11, m12, m13, m22, m23, m33,
                    mb, grav, c == 2, fc, v1, v2, v3, v4)
        hplat = q[n, 0]
        zc = hplat + d_sc[0] * R0[2][0] + d_sc[1] * R0[2][1] + d_sc[2] * R0[2][2]
        U += grav * (p.m_mp * hplat + p.m_sc * zc + p.m_pl * (hplat - 0.5 * p.l_pl))
        # platform group rotor
        Iw0 = (Iw[0, 0] * W[0, 0] + Iw[0, 1] * W[0, 1] + Iw[0, 2] * W[0, 2],
               Iw[1, 0] * W[0, 0] + Iw[1, 1] * W[0, 1] + Iw[1, 2] * W[0, 2],
               Iw[2, 0] * W[0, 0] + Iw[2, 1] * W[0, 1] + Iw[2, 2] * W[0, 2])
        T += 0.5 * (W[0, 0] * Iw0[0] + W[0, 1] * Iw0[1] + W[0, 2] * Iw0[2])
        for i in range(3):
            tau[i] = Iw[i, 0] * Wd[0] + Iw[i, 1] * Wd[1] + Iw[i, 2] * Wd[2]
        tau[0] += W[0, 1] * Iw0[2] - W[0, 2] * Iw0[1]
        tau[1] += W[0, 2] * Iw0[0] - W[0, 0] * Iw0[2]
        tau[2] += W[0, 0] * Iw0[1] - W[0, 1] * Iw0[0]
        q0 = _add_wt(q0, W, tau, 1)
        m00, m01, m02, m03 = (_add_wiw(m00, W, Iw, 1, 1), _add_wiw(m01, W, Iw, 1, 2), _add_wiw(m02, W, Iw, 1, 3),
                              _add_wiw(m03, W, Iw, 1, 4))
        q1 = _add_wt(q1, W, tau, 2)
        m11, m12, m13 = _add_wiw(m11, W, Iw, 2, 2), _add_wiw(m12, W, Iw, 2, 3), _add_wiw(m13, W, Iw, 2, 4)
        q2 = _add_wt(q2, W, tau, 3)
        m22, m23 = _add_wiw(m22, W, Iw, 3, 3), _add_wiw(m23, W, Iw, 3, 4)
        q3 = _add_wt(q3, W, tau, 4)
        m33 = _add_wiw(m33, W, Iw, 4, 4)
        Q_out[n, 0], Q_out[n, 1], Q_out[n, 2], Q_out[n, 3] = q0, q1, q2, q3
        G_out[n, 0], G_out[n, 1], G_out[n, 2], G_out[n, 3] = g0, g1, g2, g3
        M_out[n, 0, 0], M_out[n, 0, 1], M_out[n, 0, 2], M_out[n, 0, 3] = m00, m01, m02, m03
        M_out[n, 1, 0], M_out[n, 1, 1], M_out[n, 1, 2], M_out[n, 1, 3] = m01, m11, m12, m13
        M_out[n, 2, 0], M_out[n, 2, 1], M_out[n, 2, 2], M_out[n, 2, 3] = m02, m12, m22, m23
        M_out[n, 3, 0], M_out[n, 3, 1], M_out[n, 3, 2], M_out[n, 3, 3] = m03, m13, m23, m33
        T_out[n] = T
        U_out[n] = U


@kernel
def _actuator_kernel(J, Q, F, singular):
    """F = J_sᵀ⁻¹·Q per state by LU with partial pivoting (LAPACK's getrf/getrs: first largest pivot,
    multipliers by the pivot's reciprocal), det J_s from the same factors; singular where det is not finite or
    |det| ≤ 1e-12 (F = NaN there), the numpy reference's rule."""
    A = np.zeros((4, 4))
    b = np.zeros(4)
    for n in range(J.shape[0]):
        for i in range(4):
            for j in range(4):
                A[i, j] = J[n, j, i]
            b[i] = Q[n, i]
        det = 1.0
        for k in range(4):
            p = k
            amax = abs(A[k, k])
            for i in range(k + 1, 4):
                if abs(A[i, k]) > amax:
                    amax = abs(A[i, k])
                    p = i
            if p != k:
                for j in range(4):
                    A[k, j], A[p, j] = A[p, j], A[k, j]
                b[k], b[p] = b[p], b[k]
                det = -det
            piv = A[k, k]
            det *= piv
            if piv == 0.0:
                continue
            r = 1.0 / piv
            for i in range(k + 1, 4):
                f = A[i, k] * r
                for j in range(k + 1, 4):
                    A[i, j] -= f * A[k, j]
                b[i] -= f * b[k]
        ok = np.isfinite(det) and abs(det) > 1e-12
        singular[n] = not ok
        if not ok:
            for i in range(4):
                F[n, i] = np.nan
            continue
        for i in range(3, -1, -1):
            sm = b[i]
            for j in range(i + 1, 4):
                sm -= A[i, j] * F[n, j]
            F[n, i] = sm / A[i, i]


def actuator_forces_fast(J_s: np.ndarray, Q: np.ndarray):
    """(F, singular) of :func:`rpsp.dynamics.actuator_forces`, compiled."""
    J_s, Q = (np.ascontiguousarray(x, dtype=float) for x in (J_s, Q))
    F = np.empty(Q.shape)
    singular = np.empty(Q.shape[0], dtype=np.bool_)
    _actuator_kernel(J_s, Q, F, singular)
    return F, singular


def leg_power_tensor_fast(model, q: np.ndarray) -> np.ndarray:
    """S (N, 4, 4, 4) of :func:`rpsp.dynamics.leg_power_tensor` (twist convention), compiled."""
    q = np.ascontiguousarray(q, dtype=float)
    out = np.empty((q.shape[0], 4, 4, 4))
    _tensor_kernel(q, pack(model), _DIRS, _PAIR_I, _PAIR_J, out)
    return out


def dynamics_terms_fast(model, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray):
    """(M, Q, G, T, U, s, sd, J_s) of :func:`rpsp.dynamics.dynamics_terms`, compiled."""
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
    _dynamics_kernel(q, qd, qdd, pack(model), M, Q, G, T, U, s, sd, Js)
    return M, Q, G, T, U, s, sd, Js
