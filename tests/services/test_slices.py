"""rpsp_services.slices: the core's orientation slice of a design spec, JSON-ready, through the cache."""

from __future__ import annotations

import pytest
from rpsp.model import make_model
from rpsp.objectives import orientation_slice
from rpsp_services.cache import MemoryCache
from rpsp_services.errors import InvalidInput
from rpsp_services.slices import workspace_slice

from tests._support import assert_close

DESIGN = {"a": 0.83, "alpha": 0.46}


def test_the_slice_is_the_cores_and_is_cached():
    cache = MemoryCache(10)
    v = workspace_slice(DESIGN, 1.9, 8, cache)
    ref = orientation_slice(make_model(0.83, 0.46), 1.9, n_phi=8)
    assert v["n_feasible"] == ref["n_feasible"] > 0 and v["cached"] is False
    assert_close(v["points"], ref["points"], what="points")
    assert_close(v["lambda_pt"], ref["lambda_pt"], what="lambda_pt")
    assert v["characteristic_length"] == 1.0 and "D" not in v
    again = workspace_slice(DESIGN, 1.9, 8, cache)
    assert again["cached"] is True and again["key"] == v["key"] and again["lambda_pt"] == v["lambda_pt"]
    assert workspace_slice(DESIGN, 1.95, 8, cache)["key"] != v["key"]


@pytest.mark.parametrize("h, n_phi, loc", [(-1.0, 8, ("body", "h")), (1.9, 2, ("body", "n_phi"))])
def test_bad_inputs_name_the_field(h, n_phi, loc):
    with pytest.raises(InvalidInput) as e:
        workspace_slice(DESIGN, h, n_phi, MemoryCache(10))
    assert e.value.loc == loc
