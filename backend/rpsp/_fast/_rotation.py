"""R = Rz(φz)·Ry(φy)·Rx(φx) (eq. 4) in registers."""

from __future__ import annotations

from ._numba import inline


@inline
def _frame(sx, cx, sy, cy, sz, cz):
    """The platform axes X, Y, Z (columns of R = Rz(φz)·Ry(φy)·Rx(φx)) from the angles' sines and cosines."""
    X = (cz * cy, sz * cy, -sy)
    Y = (cz * sy * sx - sz * cx, sz * sy * sx + cz * cx, cy * sx)
    Z = (cz * sy * cx + sz * sx, sz * sy * cx - cz * sx, cy * cx)
    return X, Y, Z
