"""Metrics against hand-computed values."""

import numpy as np
import pytest

from rpsp.optimize import constrained_nondominated, coverage, eta, hypervolume, igd, nondominated


def test_hypervolume_three_points():
    # staircase of (1,3), (2,2), (3,1) under ref (4,4): 3*1 + 2*1 + 1*1 = 6
    F = np.array([[1.0, 3.0], [2.0, 2.0], [3.0, 1.0]])
    assert hypervolume(F, [4.0, 4.0]) == pytest.approx(6.0)
    # a dominated point and a point beyond the reference change nothing
    assert hypervolume(np.vstack([F, [[3.0, 3.0], [5.0, 0.5]]]), [4.0, 4.0]) == pytest.approx(6.0)
    assert hypervolume(np.zeros((0, 2)), [1.0, 1.0]) == 0.0


def test_hypervolume_3d_box():
    assert hypervolume([[0.0, 0.0, 0.0]], [1.0, 2.0, 3.0]) == pytest.approx(6.0)


def test_igd_self_is_zero_and_hand_value():
    R = np.array([[0.0, 1.0], [1.0, 0.0]])
    assert igd(R, R) == 0.0
    # one point at (0,0): both reference points at distance 1
    assert igd([[0.0, 0.0]], R) == pytest.approx(1.0)
    # (0, 1) found exactly, (1, 0) at distance sqrt(2) -> mean sqrt(2)/2
    assert igd([[0.0, 1.0]], R) == pytest.approx(np.sqrt(2) / 2)


def test_coverage():
    A = np.array([[1.0, 1.0]])
    B = np.array([[2.0, 2.0], [1.0, 1.0], [0.5, 3.0], [3.0, 0.5]])
    assert coverage(A, B) == pytest.approx(0.5)  # dominates (2,2), equals (1,1)
    assert coverage(B, A) == pytest.approx(1.0)  # (1,1) in B weakly dominates A
    assert coverage(A, A) == 1.0


def test_eta():
    assert eta(1.1, 1.0) == pytest.approx(0.1)
    assert eta(0.9, 1.0) == pytest.approx(0.1)
    np.testing.assert_allclose(eta([2.0, 3.0], [1.0, 2.0]), [1.0, 0.5])
    # one return type: an array of the broadcast shape, 0-d for two numbers
    for v, r, shape in [(1.1, 1.0, ()), ([2.0, 3.0], [1.0, 2.0], (2,)), ([[2.0], [4.0]], 2.0, (2, 1))]:
        out = eta(v, r)
        assert type(out) is np.ndarray and out.shape == shape
    assert float(eta(3.0, 2.0)) == 0.5
    with pytest.raises(ValueError, match="reference"):
        eta(1.0, 0.0)


def _brute(F):
    F = np.asarray(F)
    keep = []
    for i in range(len(F)):
        dom = np.any(np.all(F <= F[i], axis=1) & np.any(F < F[i], axis=1))
        if not dom:
            keep.append(i)
    return np.array(keep, dtype=int)


@pytest.mark.parametrize("M", [1, 2, 3])
def test_nondominated_matches_brute_force(M):
    rng = np.random.default_rng(3)
    for _ in range(20):
        F = rng.integers(0, 6, size=(40, M)).astype(float)  # many ties and duplicates
        np.testing.assert_array_equal(nondominated(F), _brute(F))


def test_nondominated_hand_case():
    F = np.array([[1, 3], [2, 2], [2, 2], [3, 1], [3, 3], [1, 4], [0.5, 5]], dtype=float)
    np.testing.assert_array_equal(nondominated(F), [0, 1, 2, 3, 6])
    assert nondominated(np.zeros((0, 2))).size == 0
    with pytest.raises(ValueError, match="finite"):
        nondominated([[np.nan, 1.0]])


def test_nondominated_large_2d_is_fast():
    rng = np.random.default_rng(0)
    F = rng.random((200_000, 2))
    idx = nondominated(F)
    assert 1 <= len(idx) < 100


def test_constrained_nondominated():
    F = np.array([[0.0, 0.0], [1.0, 2.0], [2.0, 1.0], [3.0, 3.0]])
    CV = np.array([1.0, 0.0, 0.0, 0.0])  # the best point is infeasible
    np.testing.assert_array_equal(constrained_nondominated(F, CV), [1, 2])
    CV = np.array([0.5, 0.2, 0.2, 0.7])  # none feasible: the smaller violation wins, then Pareto
    np.testing.assert_array_equal(constrained_nondominated(F, CV), [1, 2])
