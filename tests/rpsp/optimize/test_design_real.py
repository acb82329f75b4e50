"""DesignProblem with the real coarse evaluation (rpsp.model + rpsp.objectives); ~6 s."""

import numpy as np
import pytest
from rpsp.optimize import DesignProblem
from rpsp.optimize.design import EMPTY_OBJECTIVES

# (0.5, pi/4): the paper's non-optimal design, non-empty; (1.0, 0.3): empty workspace at coarse
X = np.array([[0.5, np.pi / 4], [1.0, 0.3]])


@pytest.fixture(scope="module")
def serial():
    p = DesignProblem(params={"kci_min": 0.0})
    return p.evaluate(X)


def test_real_coarse_evaluation(serial):
    F, G = serial
    assert F.shape == (2, 2) and G.shape == (2, 1)
    assert np.all(np.isfinite(F)) and np.all(np.isfinite(G))
    assert G[0, 0] == 0 and np.all(F[0] > 0) and np.all(F[0] < 1e6)
    assert G[1, 0] > 0 and tuple(F[1]) == EMPTY_OBJECTIVES


def test_process_pool_matches_serial(serial):
    with DesignProblem(params={"kci_min": 0.0}, processes=2) as p:
        F, G = p.evaluate(X)
    np.testing.assert_array_equal(F, serial[0])
    np.testing.assert_array_equal(G, serial[1])
