"""R = Rz(φz)·Ry(φy)·Rx(φx) (eq. 4) in registers: the products of :func:`rpsp.geometry.rotation_jet`, in its
order, on jets of the angles' sines and cosines (or on plain values through :func:`frame_values`)."""

from __future__ import annotations

from ._jets import coef, const, jadd, jmul, jmul3, jneg, jsub
from ._numba import inline


@inline
def frame(sx, cx, sy, cy, sz, cz):
    """The columns X, Y, Z of R (jet vectors) from jets of sin and cos of φx, φy, φz."""
    X = (jmul(cz, cy), jmul(sz, cy), jneg(sy))
    Y = (jsub(jmul3(cz, sy, sx), jmul(sz, cx)), jadd(jmul3(sz, sy, sx), jmul(cz, cx)), jmul(cy, sx))
    Z = (jadd(jmul3(cz, sy, cx), jmul(sz, sx)), jsub(jmul3(sz, sy, cx), jmul(cz, sx)), jmul(cy, cx))
    return X, Y, Z


@inline
def frame_values(sx, cx, sy, cy, sz, cz):
    """The columns X, Y, Z of R (3-vectors) from the angles' sines and cosines."""
    X, Y, Z = frame(const(sx), const(cx), const(sy), const(cy), const(sz), const(cz))
    return coef(X, 0), coef(Y, 0), coef(Z, 0)
