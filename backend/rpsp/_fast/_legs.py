"""The legs' closed form of :func:`rpsp.geometry.geometry` on jets, per pose in registers.

The legs come in two opposite pairs, so everything follows from the two distinct P-joint axes
u = r_1 = ca·X − sa·Y and v = r_2 = ca·X + sa·Y (X, Y the first two columns of R): b_1 = b_3 = a/u_x,
b_2 = b_4 = a/v_y, and B_i − A_i = (0, ±b_1 u_y, h ± b_1 u_z) for legs 1, 3 and (±b_2 v_x, 0, h ± b_2 v_z)
for legs 2, 4.
"""

from __future__ import annotations

from ._jets import jadd, jdiv, jlin, jmul, jneg, jsqrt, jsub
from ._numba import inline

_ZERO = (0.0, 0.0, 0.0)


@inline
def _norm(d):
    xx, yy, zz = jmul(d[0], d[0]), jmul(d[1], d[1]), jmul(d[2], d[2])
    return jsqrt(jadd(jadd(xx, yy), zz))


@inline
def leg_vectors(h, X, Y, a, ca, sa):
    """From the jet of h and the jet vectors X, Y: (u_x, v_y) (the slider offsets are defined where these
    are positive), the offsets (b_1, b_2), the four leg vectors d_i = B_i − A_i (jet vectors) and the
    strokes s_i = ‖d_i‖ (jets)."""
    u = (jlin(ca, X[0], -sa, Y[0]), jlin(ca, X[1], -sa, Y[1]), jlin(ca, X[2], -sa, Y[2]))
    v = (jlin(ca, X[0], sa, Y[0]), jlin(ca, X[1], sa, Y[1]), jlin(ca, X[2], sa, Y[2]))
    b1 = jdiv((a, 0.0, 0.0), u[0])
    b2 = jdiv((a, 0.0, 0.0), v[1])
    p1y, p1z = jmul(b1, u[1]), jmul(b1, u[2])
    p2x, p2z = jmul(b2, v[0]), jmul(b2, v[2])
    d = ((_ZERO, p1y, jadd(h, p1z)), (p2x, _ZERO, jadd(h, p2z)), (_ZERO, jneg(p1y), jsub(h, p1z)),
         (jneg(p2x), _ZERO, jsub(h, p2z)))
    s = (_norm(d[0]), _norm(d[1]), _norm(d[2]), _norm(d[3]))
    return u[0], v[1], b1, b2, d, s
