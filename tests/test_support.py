"""The shared tolerance helper fails when it should and says by how much."""

import math

import numpy as np
import pytest

from tests._support import assert_close


def test_assert_close_passes_within_tolerance_and_fails_outside_with_the_worst_element():
    assert_close([1.0, 2.0], [1.0, 2.0 * (1 + 5e-13)])
    assert_close(1e-20, 0.0, atol=1e-15)
    with pytest.raises(AssertionError, match=r"worst at \(1,\).*max rel error 0.001"):
        assert_close([1.0, 2.002], [1.0, 2.0], rtol=1e-6, what="strokes")


def test_assert_close_checks_shape_and_nan_pattern():
    with pytest.raises(AssertionError, match="shape"):
        assert_close(np.zeros(3), np.zeros(4))
    with pytest.raises(AssertionError, match="NaN pattern"):
        assert_close([math.nan, 1.0], [0.0, 1.0])
    assert_close([math.nan, 1.0], [math.nan, 1.0])
