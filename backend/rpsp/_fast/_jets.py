"""Second-order jets in registers, the arithmetic of :class:`rpsp._jet.Jet` per scalar.

A jet is the tuple (x0, x1, x2) of Taylor coefficients of a quantity along a curve, x(t) = x0 + x1·t + x2·t²
+ …; a jet vector is a 3-tuple of jets (one per component), built from its coefficient vectors by
:func:`jvec`. A kernel that needs values only passes constant jets (:func:`const`): the compiler drops the
derivative arithmetic whose results are never used.
"""

from __future__ import annotations

import numpy as np

from ._numba import inline


@inline
def const(x):
    return (x, 0.0, 0.0)


@inline
def jneg(a):
    return (-a[0], -a[1], -a[2])


@inline
def jadd(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@inline
def jsub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@inline
def jlin(ca, a, sa, b):
    """ca·a + sa·b for scalars ca, sa."""
    return (ca * a[0] + sa * b[0], ca * a[1] + sa * b[1], ca * a[2] + sa * b[2])


@inline
def jmul(a, b):
    return (a[0] * b[0], a[0] * b[1] + a[1] * b[0], a[0] * b[2] + a[1] * b[1] + a[2] * b[0])


@inline
def jmul3(a, b, c):
    return jmul(jmul(a, b), c)


@inline
def jdiv(a, b):
    q0 = a[0] / b[0]
    q1 = (a[1] - q0 * b[1]) / b[0]
    q2 = (a[2] - q0 * b[2] - q1 * b[1]) / b[0]
    return (q0, q1, q2)


@inline
def jsqrt(x):
    r0 = np.sqrt(x[0])
    r1 = x[1] / (2.0 * r0)
    r2 = (x[2] - r1 * r1) / (2.0 * r0)
    return (r0, r1, r2)


@inline
def jsincos(x):
    """(sin x, cos x) as jets."""
    return jsincos_at(np.sin(x[0]), np.cos(x[0]), x)


@inline
def jsincos_at(s0, k0, x):
    """(sin x, cos x) as jets, given s0 = sin x₀ and k0 = cos x₀ (computed once for several curves)."""
    x11 = x[1] * x[1]
    return (s0, k0 * x[1], k0 * x[2] - 0.5 * s0 * x11), (k0, -s0 * x[1], -s0 * x[2] - 0.5 * k0 * x11)


@inline
def jvec(v0, v1, v2):
    """The jet vector with coefficient vectors v0, v1, v2."""
    return ((v0[0], v1[0], v2[0]), (v0[1], v1[1], v2[1]), (v0[2], v1[2], v2[2]))


@inline
def coef(v, i):
    """Coefficient vector i of the jet vector v."""
    return (v[0][i], v[1][i], v[2][i])


@inline
def cross(wx, wy, wz, x):
    """ω × x for the 3-vector x."""
    return (wy * x[2] - wz * x[1], wz * x[0] - wx * x[2], wx * x[1] - wy * x[0])
