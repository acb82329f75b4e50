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

from ._jets import coef, cross, jdiv, jsincos, jvec
from ._legs import leg_vectors
from ._numba import kernel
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


@kernel
def _tensor_kernel(q, p, dirs, pair_i, pair_j, out):
    N = q.shape[0]
    # flattened per direction: 36 = leg × body (cyl, pis, bl) × xyz mass-centre terms, then 4 leg rotations
    MV = np.zeros((4, 40))        # unit-twist velocities, times the body mass (or J_axis for rotations)
    A = np.zeros((10, 40))        # accelerations along the 10 curves (4 unit twists, 6 pair sums)
    Q = np.zeros((10, 40))        # the symmetric bilinear acceleration terms a(e_j, e_k), j ≤ k
    T = np.zeros((4, 4, 4))
    P = np.zeros((4, 3, 3, 3))
    TH = np.zeros((4, 2))
    S = np.zeros((4, 3))
    masses = (p.m_cyl, p.m_pis, p.m_bl)
    # pair index of (j, k), j ≤ k, in Q: the 4 diagonal curves first, then the 6 pairs in _DIRS order
    PJK = np.zeros((4, 4), dtype=np.int64)
    for j in range(4):
        PJK[j, j] = j
    for pp in range(6):
        PJK[pair_i[pp], pair_j[pp]] = 4 + pp
        PJK[pair_j[pp], pair_i[pp]] = 4 + pp
    for n in range(N):
        X0, Y0, _ = frame_values(np.sin(q[n, 1]), np.cos(q[n, 1]), np.sin(q[n, 2]), np.cos(q[n, 2]),
                                 np.sin(q[n, 3]), np.cos(q[n, 3]))
        for k in range(10):
            wx, wy, wz = dirs[k, 1], dirs[k, 2], dirs[k, 3]
            # constant twist: R1 = [ω]·R0, R2 = ½[ω]²·R0
            X1 = cross(wx, wy, wz, X0)
            Y1 = cross(wx, wy, wz, Y0)
            X2c = cross(wx, wy, wz, X1)
            Y2c = cross(wx, wy, wz, Y1)
            X2 = (0.5 * X2c[0], 0.5 * X2c[1], 0.5 * X2c[2])
            Y2 = (0.5 * Y2c[0], 0.5 * Y2c[1], 0.5 * Y2c[2])
            _leg_bodies((q[n, 0], dirs[k, 0], 0.0), jvec(X0, X1, X2), jvec(Y0, Y1, Y2), p.a, p.ca, p.sa,
                        p.l_cyl, p.l_pis, P, TH, S)
            for leg in range(4):
                for b in range(3):
                    for c in range(3):
                        f = 9 * leg + 3 * b + c
                        if k < 4:
                            MV[k, f] = masses[b] * P[leg, b, c, 1]
                        A[k, f] = 2.0 * P[leg, b, c, 2]
                if k < 4:
                    MV[k, 36 + leg] = p.J_axis * TH[leg, 0]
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
    masses = (p.m_cyl, p.m_pis, p.m_bl)
    pmasses = (p.m_mp, p.m_sc, p.m_pl)
    d_sc, I_rot, J_axis, grav = p.d_sc, p.I_rot, p.J_axis, p.g
    for n in range(N):
        for k in range(5):
            if k == 0:
                c1 = (qd[n, 0], qd[n, 1], qd[n, 2], qd[n, 3])
                c2 = (0.5 * qdd[n, 0], 0.5 * qdd[n, 1], 0.5 * qdd[n, 2], 0.5 * qdd[n, 3])
            else:
                c1 = (1.0 if k == 1 else 0.0, 1.0 if k == 2 else 0.0, 1.0 if k == 3 else 0.0, 1.0 if k == 4 else 0.0)
                c2 = (0.0, 0.0, 0.0, 0.0)
            sx, cx = jsincos((q[n, 1], c1[1], c2[1]))
            sy, cy = jsincos((q[n, 2], c1[2], c2[2]))
            sz, cz = jsincos((q[n, 3], c1[3], c2[3]))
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
        U += grav * (p.m_mp * hplat + p.m_sc * zc + p.m_pl * (hplat - 0.5 * p.l_pl))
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
