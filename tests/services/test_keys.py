"""rpsp_services.keys: the cache key of a design spec is the core's design_cache_key (D = 1, twist)."""

from __future__ import annotations

import pytest
from rpsp.model import make_model
from rpsp.objectives import design_cache_key, resolve_resolution
from rpsp_services import keys
from rpsp_services.errors import InvalidInput


def test_design_key_is_the_cores_key():
    d = {"a": 0.83, "alpha": 0.46, "params": {"kci_min": 0.1}}
    core = design_cache_key(make_model(0.83, 0.46, params={"kci_min": 0.1}), "coarse", 1.0, "twist")
    assert keys.design_key(d, "coarse", ("body",)) == core
    assert keys.cache_key(make_model(0.83, 0.46, params={"kci_min": 0.1}), "coarse") == core
    grid = design_cache_key(make_model(0.83, 0.46, params={"kci_min": 0.1}), resolve_resolution("coarse"), 1.0,
                            "twist")  # the preset's grid given explicitly: never refined, its own key
    assert keys.design_key(d, {"n_h": 12, "n_phi": 16}, ("body",)) == grid != core


def test_design_key_separates_what_changes_a_number_only():
    base = keys.design_key({"a": 0.83, "alpha": 0.46}, "coarse", ("body",))
    assert keys.design_key({"a": 0.83, "alpha": 0.46, "preset": "default", "params": {}}, "coarse", ()) == base
    # coarse is 12x16 refined to its tolerance where needed; 12x16 given explicitly is never refined
    assert keys.design_key({"a": 0.83, "alpha": 0.46}, {"n_h": 12, "n_phi": 16}, ()) != base
    assert keys.design_key({"a": 0.83 + 1e-15, "alpha": 0.46}, "coarse", ()) != base
    assert keys.design_key({"a": 0.83, "alpha": 0.46, "preset": "paper"}, "coarse", ()) != base
    assert keys.design_key({"a": 0.83, "alpha": 0.46}, "standard", ()) != base


def test_design_key_is_memoised():
    keys._memo_key.cache_clear()
    d = {"a": 0.91, "alpha": 0.33}
    first = keys.design_key(d, "coarse", ())
    assert keys.design_key(dict(d), "coarse", ()) == first
    info = keys._memo_key.cache_info()
    assert info.misses == 1 and info.hits == 1


def test_a_bad_design_is_reported_at_the_callers_location():
    with pytest.raises(InvalidInput) as e:
        keys.design_key({"a": -1.0, "alpha": 0.4}, "coarse", ("body", "designs", 3))
    assert e.value.loc == ("body", "designs", 3, "a")
    with pytest.raises(InvalidInput) as e:  # not JSON (NaN): validated without the memo
        keys.design_key({"a": float("nan"), "alpha": 0.4}, "coarse", ("body", "design"))
    assert e.value.loc[:3] == ("body", "design", "a")
