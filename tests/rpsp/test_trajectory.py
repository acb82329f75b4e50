"""Trajectories (rpsp.trajectory): eq. 98's values and derivatives, the splines' interpolation, exactness on
polynomials and derivatives, and the input checks."""

import math

import numpy as np
import pytest

from rpsp.trajectory import (MAX_SAMPLES, PAPER_Q0, PAPER_QD0, PAPER_T_END, Trajectory, check_times,
                             paper_trajectory, spline_trajectory)
from tests._support import assert_close

RNG = np.random.default_rng(98)
EPS = 1e-5


def fd(fn, t):
    """Central differences of fn(t) (n, 4)."""
    return (fn(t + EPS) - fn(t - EPS)) / (2 * EPS)


def test_paper_trajectory_is_eq_98():
    tr = paper_trajectory()
    assert (tr.t_start, tr.t_end, tr.kind) == (0.0, PAPER_T_END, "paper") and PAPER_T_END == 2 * math.pi
    t = np.array([0.0, 1.0, 2.5, 2 * math.pi])
    q, _, _ = tr(t)
    ref = np.stack([1.2 * (np.sin(0.2 * t) + 0.8 * np.cos(0.2 * t)), 0.37 + 0.1 * np.cos(t),
                    0.2 * (np.cos(0.2 * t) - 0.4 * np.sin(t)) + 0.3, 0.1 * np.sin(t) + 0.4], -1)
    assert_close(q, ref, rtol=1e-15)
    q0, qd0, _ = tr(0.0)
    assert_close(q0[0], PAPER_Q0, rtol=1e-15)   # eq. 103
    assert_close(qd0[0], PAPER_QD0, atol=1e-16)


def test_paper_derivatives_match_finite_differences():
    tr = paper_trajectory()
    t = np.linspace(0.1, 6.0, 40)
    q, qd, qdd = tr(t)
    assert_close(qd, fd(lambda x: tr(x)[0], t), rtol=1e-8, atol=1e-10)
    assert_close(qdd, fd(lambda x: tr(x)[1], t), rtol=1e-8, atol=1e-10)


def test_spline_interpolates_and_differentiates():
    t = np.linspace(0.0, 2.0, 15)
    q = np.column_stack([1.8 + 0.1 * np.sin(t), 0.2 * np.cos(t), 0.1 * t, 0.05 * t * t])
    tr = spline_trajectory(t, q)
    assert (tr.t_start, tr.t_end, tr.kind) == (0.0, 2.0, "samples")
    assert_close(tr(t)[0], q, rtol=1e-13, atol=1e-15)
    tt = np.linspace(0.05, 1.95, 31)
    _, qd, qdd = tr(tt)
    assert_close(qd, fd(lambda x: tr(x)[0], tt), rtol=1e-7, atol=1e-9)
    assert_close(qdd, fd(lambda x: tr(x)[1], tt), rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize("n, degree", [(4, 3), (5, 3), (6, 5), (9, 5)])
def test_spline_reproduces_polynomials_of_its_degree(n, degree):
    """Cubic from 4-5 samples, quintic from 6: a polynomial of that degree is reproduced with its derivatives."""
    t = np.sort(RNG.uniform(0.0, 1.0, n))
    t[0], t[-1] = 0.0, 1.0
    c = RNG.normal(size=(degree + 1, 4))
    P = [np.polynomial.polynomial.Polynomial(c[:, j]) for j in range(4)]
    tr = spline_trajectory(t, np.column_stack([p(t) for p in P]))
    tt = np.linspace(0.0, 1.0, 23)
    q, qd, qdd = tr(tt)
    assert_close(q, np.column_stack([p(tt) for p in P]), rtol=1e-9, atol=1e-10)
    assert_close(qd, np.column_stack([p.deriv(1)(tt) for p in P]), rtol=1e-8, atol=1e-8)
    assert_close(qdd, np.column_stack([p.deriv(2)(tt) for p in P]), rtol=1e-7, atol=1e-7)


def test_spline_holds_its_end_values_outside_the_samples():
    t = np.linspace(1.0, 2.0, 6)
    q = RNG.normal(size=(6, 4))
    tr = spline_trajectory(t, q)
    assert_close(tr(np.array([0.0, 5.0]))[0], q[[0, -1]], rtol=1e-13, atol=1e-14)


@pytest.mark.parametrize("t, q, message", [
    (np.zeros((2, 3)), np.zeros((2, 4)), "1-D"),
    (np.arange(5.0), np.zeros((5, 3)), "shape (5, 4)"),
    (np.arange(3.0), np.zeros((3, 4)), "at least 4"),
    (np.array([0.0, 1.0, np.nan, 3.0]), np.zeros((4, 4)), "finite"),
    (np.array([0.0, 1.0, 1.0, 3.0]), np.zeros((4, 4)), "strictly increasing (t[2] = 1.0 <= t[1] = 1.0)"),
])
def test_spline_refuses_bad_samples(t, q, message):
    with pytest.raises(ValueError) as exc:
        spline_trajectory(t, q)
    assert message in str(exc.value)


def test_sample_and_check_times():
    tr = paper_trajectory()
    s = tr.sample(5)
    assert_close(s, np.linspace(0.0, 2 * math.pi, 5), rtol=1e-15)
    for n in (1, MAX_SAMPLES + 1):
        with pytest.raises(ValueError, match="n_samples"):
            tr.sample(n)
    assert check_times([0.0, 1.0]).dtype == float
    for bad, msg in [([], "non-empty"), ([[0.0]], "1-D"), ([0.0, math.inf], "finite"),
                     (np.zeros(MAX_SAMPLES + 1), "at most")]:
        with pytest.raises(ValueError, match=msg):
            check_times(bad, "t_eval")


def test_evaluate_names_the_first_bad_output():
    def fn(t):
        q = np.column_stack([1.8 + 0 * t, 0 * t, 0 * t, 0 * t])
        qdd = np.zeros_like(q)
        qdd[2, 3] = np.nan
        return q, np.zeros_like(q), qdd

    tr = Trajectory(fn, 0.0, 1.0)
    t = np.linspace(0.0, 1.0, 5)
    with pytest.raises(ValueError, match=r"qdd is NaN or inf at t = 0.5 s \(sample 2\)"):
        tr.evaluate(t)
    with pytest.raises(ValueError, match=r"qd must have shape \(5, 4\)"):
        Trajectory(lambda t: (fn(t)[0], np.zeros(3), fn(t)[2]), 0.0, 1.0).evaluate(t)
    with pytest.raises(ValueError, match="must return"):
        Trajectory(lambda t: fn(t)[0], 0.0, 1.0).evaluate(t)
    q, qd, qdd = paper_trajectory().evaluate(t)
    assert q.shape == qd.shape == qdd.shape == (5, 4)
