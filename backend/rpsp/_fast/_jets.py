"""Second-order jets in registers: a jet is the triple (value, first, second Taylor coefficient) of a
quantity along a curve t ↦ x(t) = x0 + x1·t + x2·t² + …, the arithmetic of :class:`rpsp._jet.Jet` per scalar.
Also the two 3-vector helpers the kernels build jets of directions with."""

from __future__ import annotations

import numpy as np

from ._numba import inline


@inline
def _jmul(a0, a1, a2, b0, b1, b2):
    return a0 * b0, a0 * b1 + a1 * b0, a0 * b2 + a1 * b1 + a2 * b0


@inline
def _jdiv(a0, a1, a2, b0, b1, b2):
    q0 = a0 / b0
    q1 = (a1 - q0 * b1) / b0
    q2 = (a2 - q0 * b2 - q1 * b1) / b0
    return q0, q1, q2


@inline
def _jsqrt(x0, x1, x2):
    r0 = np.sqrt(x0)
    r1 = x1 / (2.0 * r0)
    r2 = (x2 - r1 * r1) / (2.0 * r0)
    return r0, r1, r2


@inline
def _jsincos(x0, x1, x2):
    s0, k0 = np.sin(x0), np.cos(x0)
    x11 = x1 * x1
    return (s0, k0 * x1, k0 * x2 - 0.5 * s0 * x11), (k0, -s0 * x1, -s0 * x2 - 0.5 * k0 * x11)


@inline
def _jm(a, b):
    return _jmul(a[0], a[1], a[2], b[0], b[1], b[2])


@inline
def _j3mul(a, b, c):
    ab = _jmul(a[0], a[1], a[2], b[0], b[1], b[2])
    return _jmul(ab[0], ab[1], ab[2], c[0], c[1], c[2])


@inline
def _jadd(a, b, sgn):
    return (a[0] + sgn * b[0], a[1] + sgn * b[1], a[2] + sgn * b[2])


@inline
def _cross(wx, wy, wz, x):
    return (wy * x[2] - wz * x[1], wz * x[0] - wx * x[2], wx * x[1] - wy * x[0])


@inline
def _lin3(ca, X, sa, Y):
    return (ca * X[0] + sa * Y[0], ca * X[1] + sa * Y[1], ca * X[2] + sa * Y[2])
