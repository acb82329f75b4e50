"""Truncated Taylor polynomials ("jets") of order ≤ 2 over numpy arrays.

A jet carries the value ``c0`` and the Taylor coefficients ``c1``, ``c2`` of a quantity along a curve
``x(t) = x0 + c1·t + c2·t² + O(t³)``: velocity = c1, acceleration = 2·c2. ``c1``/``c2`` may carry an extra
leading *direction* axis (K curves through the same point at once); ``c0`` never does.

``None`` means "exactly zero" for ``c1``/``c2`` up to ``order``; coefficients above ``order`` are not
tracked. Constants have order 2 and no derivatives. This is the one differentiation mechanism of the core:
body velocities, accelerations, every Jacobian and the power tensor come from pushing pose jets through the
geometry of :mod:`rpsp.geometry`, so no derivative is written by hand twice.
"""

from __future__ import annotations

from typing import Callable

import numpy as np


def _add(x, y):
    if x is None:
        return y
    if y is None:
        return x
    return x + y


def _mul(x, y):
    if x is None or y is None:
        return None
    return x * y


def _neg(x):
    return None if x is None else -x


class Jet:
    __slots__ = ("c0", "c1", "c2", "order")

    def __init__(self, c0, c1=None, c2=None, order: int = 2):
        self.c0 = c0
        self.c1 = c1
        self.c2 = c2 if order >= 2 else None
        self.order = order

    # ---- helpers ------------------------------------------------------------------------------
    @staticmethod
    def lift(x) -> "Jet":
        return x if isinstance(x, Jet) else Jet(np.asarray(x, dtype=float))

    def lin(self, fn: Callable) -> "Jet":
        """Apply a linear map to every coefficient (indexing, sums, matrix products, stacking)."""
        return Jet(fn(self.c0),
                   None if self.c1 is None else fn(self.c1),
                   None if self.c2 is None else fn(self.c2),
                   self.order)

    def __getitem__(self, idx) -> "Jet":
        # Index the trailing axes only, so a direction axis on c1/c2 is left alone.
        if not isinstance(idx, tuple):
            idx = (idx,)
        full = (Ellipsis,) + idx
        return self.lin(lambda x: x[full])

    def acc(self):
        return None if self.c2 is None else 2.0 * self.c2

    # ---- arithmetic ---------------------------------------------------------------------------
    def __add__(self, other) -> "Jet":
        o = Jet.lift(other)
        return Jet(self.c0 + o.c0, _add(self.c1, o.c1), _add(self.c2, o.c2), min(self.order, o.order))

    __radd__ = __add__

    def __neg__(self) -> "Jet":
        return Jet(-self.c0, _neg(self.c1), _neg(self.c2), self.order)

    def __sub__(self, other) -> "Jet":
        return self + (-Jet.lift(other))

    def __rsub__(self, other) -> "Jet":
        return Jet.lift(other) + (-self)

    def __mul__(self, other) -> "Jet":
        o = Jet.lift(other)
        order = min(self.order, o.order)
        c1 = _add(_mul(self.c0, o.c1), _mul(self.c1, o.c0)) if order >= 1 else None
        c2 = None
        if order >= 2:
            c2 = _add(_add(_mul(self.c0, o.c2), _mul(self.c1, o.c1)), _mul(self.c2, o.c0))
        return Jet(self.c0 * o.c0, c1, c2, order)

    __rmul__ = __mul__

    def __truediv__(self, other) -> "Jet":
        o = Jet.lift(other)
        order = min(self.order, o.order)
        q0 = self.c0 / o.c0
        q1 = q2 = None
        if order >= 1:
            num = _add(self.c1, _neg(_mul(q0, o.c1)))
            q1 = None if num is None else num / o.c0
        if order >= 2:
            num = _add(_add(self.c2, _neg(_mul(q0, o.c2))), _neg(_mul(q1, o.c1)))
            q2 = None if num is None else num / o.c0
        return Jet(q0, q1, q2, order)

    def __rtruediv__(self, other) -> "Jet":
        return Jet.lift(other) / self

    def sqrt(self) -> "Jet":
        r0 = np.sqrt(self.c0)
        r1 = None if self.c1 is None else self.c1 / (2.0 * r0)
        r2 = None
        if self.order >= 2:
            num = _add(self.c2, _neg(_mul(r1, r1)))
            r2 = None if num is None else num / (2.0 * r0)
        return Jet(r0, r1, r2, self.order)

    def sin_cos(self) -> tuple["Jet", "Jet"]:
        s0, k0 = np.sin(self.c0), np.cos(self.c0)
        s1 = _mul(k0, self.c1)
        k1 = _neg(_mul(s0, self.c1))
        s2 = k2 = None
        if self.order >= 2:
            x11 = _mul(self.c1, self.c1)
            s2 = _add(_mul(k0, self.c2), _neg(_mul(0.5 * s0, x11)))
            k2 = _add(_neg(_mul(s0, self.c2)), _neg(_mul(0.5 * k0, x11)))
        return Jet(s0, s1, s2, self.order), Jet(k0, k1, k2, self.order)


def stack(parts: list[Jet], axis: int = -1) -> Jet:
    """Stack jets along a new trailing axis (coefficients must broadcast to a common shape)."""
    order = min(p.order for p in parts)

    def _st(coefs):
        if all(c is None for c in coefs):
            return None
        shape = np.broadcast_shapes(*[c.shape for c in coefs if c is not None])
        return np.stack([np.broadcast_to(c, shape) if c is not None else np.zeros(shape) for c in coefs],
                        axis=axis)

    c0 = np.stack(np.broadcast_arrays(*[p.c0 for p in parts]), axis=axis)
    c1 = _st([p.c1 for p in parts]) if order >= 1 else None
    c2 = _st([p.c2 for p in parts]) if order >= 2 else None
    return Jet(c0, c1, c2, order)


#: Poses per block in the vectorised kernels: small enough that the (K, n, 4, 3) jet coefficients stay in
#: cache, large enough that numpy's per-call overhead is amortised.
CHUNK = 2048


def chunked(fn, n: int, *arrays, chunk: int = CHUNK):
    """Run ``fn(*[a[i:j] for a in arrays])`` over blocks of the leading axis and concatenate the results.

    ``fn`` returns an array, a tuple of arrays or a dataclass of arrays; tuples and dataclasses may nest
    (fields that are not arrays with a leading axis of the block's length are taken from the first block).
    """
    import dataclasses

    if n <= chunk:
        return fn(*arrays)
    parts = [fn(*[a[i:i + chunk] for a in arrays]) for i in range(0, n, chunk)]
    first = parts[0]
    m = min(chunk, n)

    def cat(vals):
        v0 = vals[0]
        if isinstance(v0, np.ndarray) and v0.ndim and v0.shape[0] == m:
            return np.concatenate(vals, axis=0)
        if isinstance(v0, tuple) or (dataclasses.is_dataclass(v0) and not isinstance(v0, type)):
            return join(vals)
        return v0

    def join(vals):
        v0 = vals[0]
        if isinstance(v0, tuple):
            return tuple(cat([p[k] for p in vals]) for k in range(len(v0)))
        return dataclasses.replace(v0, **{f.name: cat([getattr(p, f.name) for p in vals])
                                          for f in dataclasses.fields(v0) if f.init})

    if isinstance(first, np.ndarray):
        return np.concatenate(parts, axis=0)
    if isinstance(first, tuple) or dataclasses.is_dataclass(first):
        return join(parts)
    raise TypeError(f"chunked: cannot concatenate {type(first)}")
