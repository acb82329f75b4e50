"""The leg closed form (rpsp.geometry.geometry's two-axis form) on jets, per pose in registers."""

from __future__ import annotations

from ._jets import _jdiv, _jmul, _jsqrt, _lin3
from ._numba import kernel


@kernel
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
