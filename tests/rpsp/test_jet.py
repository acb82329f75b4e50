"""Jets (rpsp._jet): every rule against finite differences of the function it differentiates, the ``None``
(= exactly zero) and order conventions, the direction axis, and ``chunked``."""

from dataclasses import dataclass

import numpy as np
import pytest

from rpsp._jet import CHUNK, Jet, chunked, stack
from tests._support import assert_close

RNG = np.random.default_rng(11)
EPS = 1e-4


def curve(x0, x1, x2):
    """x(t) = x0 + x1·t + x2·t² and its jet."""
    return (lambda t: x0 + x1 * t + x2 * t * t), Jet(x0, x1, x2)


def taylor(fn):
    """(c1, c2) of fn(t) at t = 0 by central differences: c1 = f'(0), c2 = f''(0)/2."""
    fp, f0, fm = fn(EPS), fn(0.0), fn(-EPS)
    return (fp - fm) / (2 * EPS), (fp - 2 * f0 + fm) / (2 * EPS * EPS)


def check_jet(j: Jet, fn, rtol=1e-6, atol=1e-7):
    c1, c2 = taylor(fn)
    assert_close(j.c0, fn(0.0), rtol=1e-15, what="c0")
    assert_close(j.c1, c1, rtol=rtol, atol=atol, what="c1")
    assert_close(j.c2, c2, rtol=rtol, atol=atol, what="c2")


@pytest.fixture
def xy():
    x0, x1, x2 = RNG.uniform(0.5, 2.0, 5), RNG.normal(size=5), RNG.normal(size=5)
    y0, y1, y2 = RNG.uniform(0.5, 2.0, 5), RNG.normal(size=5), RNG.normal(size=5)
    return curve(x0, x1, x2), curve(y0, y1, y2)


def test_arithmetic_matches_finite_differences(xy):
    (fx, x), (fy, y) = xy
    check_jet(x + y, lambda t: fx(t) + fy(t))
    check_jet(x - y, lambda t: fx(t) - fy(t))
    check_jet(-x, lambda t: -fx(t))
    check_jet(x * y, lambda t: fx(t) * fy(t))
    check_jet(x / y, lambda t: fx(t) / fy(t))
    check_jet(3.0 - x, lambda t: 3.0 - fx(t))
    check_jet(2.0 / x, lambda t: 2.0 / fx(t))
    check_jet(x * 1.5 + 0.25, lambda t: 1.5 * fx(t) + 0.25)


def test_sqrt_and_sin_cos_match_finite_differences(xy):
    (fx, x), _ = xy
    check_jet(x.sqrt(), lambda t: np.sqrt(fx(t)))
    s, c = x.sin_cos()
    check_jet(s, lambda t: np.sin(fx(t)))
    check_jet(c, lambda t: np.cos(fx(t)))
    # the identity sin² + cos² = 1 holds for every coefficient: its derivatives vanish
    one = s * s + c * c
    assert_close(one.c0, np.ones(5), rtol=1e-15)
    assert_close(one.c1, np.zeros(5), atol=1e-15)
    assert_close(one.c2, np.zeros(5), atol=1e-15)


def test_exact_known_coefficients():
    # t² from t·t, 1/(1 - t) = 1 + t + t², sqrt(1 + 2t) = 1 + t - t²/2
    t = Jet(np.array(0.0), np.array(1.0), None)
    sq = t * t
    assert (sq.c0, sq.c1, sq.c2) == (0.0, 0.0, 1.0)
    g = 1.0 / (1.0 - t)
    assert (g.c0, g.c1, g.c2) == (1.0, 1.0, 1.0)
    r = (1.0 + 2.0 * t).sqrt()
    assert (r.c0, r.c1, r.c2) == (1.0, 1.0, -0.5)
    s, c = t.sin_cos()  # sin t = t + O(t³), cos t = 1 - t²/2
    assert (s.c0, s.c1, s.c2) == (0.0, 1.0, 0.0)
    assert (c.c0, c.c1, c.c2) == (1.0, 0.0, -0.5)


def test_none_means_zero_and_constants_have_no_derivatives():
    x = Jet(np.array([1.0, 2.0]), np.array([0.5, -1.0]), None)
    k = Jet.lift([3.0, 4.0])
    assert k.c1 is None and k.c2 is None and k.order == 2
    p = x * k
    assert_close(p.c1, [1.5, -4.0])
    assert p.c2 is None  # 0·k + x1·0 + 0·x0
    q = x * x
    assert_close(q.c2, [0.25, 1.0])  # x1² even though x2 is None
    assert (k + k).c1 is None and (k * k).c1 is None
    assert Jet.lift(x) is x


def test_order_truncates_the_higher_coefficients():
    x1 = Jet(np.array(2.0), np.array(1.0), np.array(5.0), order=1)
    assert x1.c2 is None
    y = Jet(np.array(3.0), np.array(1.0), np.array(1.0))
    p = x1 * y  # order min(1, 2) = 1
    assert p.order == 1 and p.c2 is None and float(p.c1) == 5.0
    assert (x1 / y).c2 is None and x1.sqrt().c2 is None
    z = Jet(np.array(0.3), np.array(1.0), order=0)
    assert z.c2 is None


def test_direction_axis_broadcasts_and_indexing_keeps_it():
    # K = 3 curves through the same point (c0 has no direction axis)
    x0 = RNG.uniform(0.5, 1.5, (4, 3))
    d1, d2 = RNG.normal(size=(3, 4, 3)), RNG.normal(size=(3, 4, 3))
    x = Jet(x0, d1, d2)
    p = x * x
    for k in range(3):
        one = Jet(x0, d1[k], d2[k])
        pk = one * one
        assert_close(p.c1[k], pk.c1)
        assert_close(p.c2[k], pk.c2)
    col = x[:, 1]  # indexes the trailing axes only
    assert col.c0.shape == (4,) and col.c1.shape == (3, 4)
    assert_close(col.c1, d1[:, :, 1])
    s = x.lin(lambda a: a.sum(axis=-1))
    assert_close(s.c1, d1.sum(axis=-1))


def test_acc_is_twice_c2():
    x = Jet(np.array(1.0), np.array(2.0), np.array(3.0))
    assert float(x.acc()) == 6.0
    assert Jet(np.array(1.0), np.array(2.0)).acc() is None


def test_stack():
    a0, a1, a2 = RNG.normal(size=(6, 3)), RNG.normal(size=(6, 3)), RNG.normal(size=(6, 3))
    b0, b1, b2 = RNG.normal(size=(6, 3)), RNG.normal(size=(6, 3)), RNG.normal(size=(6, 3))
    fa, a = curve(a0, a1, a2)
    fb, b = curve(b0, b1, b2)
    # a cross product written with jets, as the geometry writes its formulas
    c = stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])
    assert_close(c.c0, np.cross(a0, b0), rtol=1e-14, atol=1e-15)
    check_jet(c, lambda t: np.cross(fa(t), fb(t)))
    # stacking a jet with a constant: the constant's missing derivatives are zeros
    st = stack([a[0], Jet.lift(np.full(6, 7.0))])
    assert st.c0.shape == (6, 2)
    assert_close(st.c1[:, 0], a1[:, 0])
    assert np.all(st.c1[:, 1] == 0.0)
    st2 = stack([a[0], a[1]], axis=-2)
    assert st2.c0.shape == (2, 6)
    assert stack([Jet.lift(1.0), Jet.lift(2.0)]).c1 is None


@dataclass
class _Pair:
    per_row: np.ndarray
    shared: np.ndarray
    label: str = "x"


def test_chunked_equals_one_call():
    """Blocks of CHUNK rows, joined back: arrays, tuples and dataclasses, nested ones too."""
    n = 2 * CHUNK + 17
    x = RNG.normal(size=(n, 3))
    y = RNG.normal(size=n)
    calls = []

    def fn(a, b):
        calls.append(len(a))
        return a * b[:, None]

    out = chunked(fn, n, x, y)
    assert calls == [CHUNK, CHUNK, 17]
    assert np.array_equal(out, x * y[:, None])
    t = chunked(lambda a, b: (a.sum(axis=1), b * 2.0), n, x, y)
    assert np.array_equal(t[0], x.sum(axis=1)) and np.array_equal(t[1], 2.0 * y)
    d = chunked(lambda a: _Pair(per_row=a[:, 0], shared=np.arange(3.0)), n, x)
    assert np.array_equal(d.per_row, x[:, 0]) and np.array_equal(d.shared, np.arange(3.0)) and d.label == "x"
    nested = chunked(lambda a: (_Pair(per_row=a[:, 1], shared=np.ones(2)), (a[:, 2], "tag")), n, x)
    assert np.array_equal(nested[0].per_row, x[:, 1]) and np.array_equal(nested[0].shared, np.ones(2))
    assert np.array_equal(nested[1][0], x[:, 2]) and nested[1][1] == "tag"
    small = chunked(fn, 5, x[:5], y[:5], chunk=8)
    assert np.array_equal(small, x[:5] * y[:5, None])
    with pytest.raises(TypeError):
        chunked(lambda a: [a], n, x)
