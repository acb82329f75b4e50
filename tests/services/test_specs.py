"""rpsp_services.specs: design specs -> validated core models, core errors -> the field's location, resolutions,
the parameter table."""

from __future__ import annotations

import math

import pytest
from rpsp.model import PARAMETERS, PRESETS, make_model
from rpsp.objectives import resolve_resolution
from rpsp_services.errors import InvalidInput
from rpsp_services.specs import (build_model, design_loc, field_of, parameters_table, resolution_json,
                                 resolve)


def test_field_of_reads_the_name_before_the_colon():
    assert field_of(ValueError("kci_min: must be >= 0, got -1")) == "kci_min"
    assert field_of(ValueError("l_cyl/l_pis: too long")) == "l_cyl/l_pis"
    assert field_of(ValueError("something went wrong: here")) == ""  # a sentence, not a name
    assert field_of(ValueError("no colon")) == ""


@pytest.mark.parametrize("msg, loc", [("a: must be > 0", ("body", "design", "a")),
                                      ("kci_min: must be >= 0", ("body", "design", "params", "kci_min")),
                                      ("l_cyl/l_pis: too long", ("body", "design", "params", "l_cyl")),
                                      ("a mystery", ("body", "design"))])
def test_design_loc(msg, loc):
    assert design_loc(ValueError(msg), ("body", "design")) == loc


def test_build_model_is_the_cores_model():
    m = build_model({"a": 0.83, "alpha": 0.46, "preset": None, "params": {"kci_min": 0.1}})
    ref = make_model(0.83, 0.46, preset="default", params={"kci_min": 0.1})
    assert m.cache_key() == ref.cache_key() and m.kci_min == 0.1


def test_build_model_errors_name_the_field():
    with pytest.raises(InvalidInput) as e:
        build_model({"a": -1.0, "alpha": 0.4}, ("body", "designs", 2))
    assert e.value.loc == ("body", "designs", 2, "a") and "a" in e.value.message
    with pytest.raises(InvalidInput) as e:
        build_model({"a": 0.8, "alpha": 0.4, "params": {"kci_min": -1}})
    assert e.value.loc == ("body", "design", "params", "kci_min")


def test_resolve_and_its_json():
    assert resolve("coarse") == resolve_resolution("coarse")
    with pytest.raises(InvalidInput) as e:
        resolve({"n_h": 1, "n_phi": 4})
    assert e.value.loc == ("body", "resolution")
    assert resolution_json("fine") == "fine"
    assert resolution_json({"n_h": 6, "n_phi": 8}) == {"n_h": 6, "n_phi": 8}
    assert resolution_json(resolve_resolution({"n_h": 6, "n_phi": 8})) == {"n_h": 6, "n_phi": 8}


def test_parameters_table_lists_every_parameter_and_preset():
    t = parameters_table()
    assert set(t["parameters"]) == set(PARAMETERS) and set(t["presets"]) == set(PRESETS)
    assert t["parameters"]["a"]["unit"] == "m" and t["parameters"]["I_sc"]["kind"] == "inertia"
    assert t["presets"]["default"]["d_sc"] == [0.0, 0.0, 1.1] and t["presets"]["paper"]["kci_min"] == 0.3
    assert t["presets"]["default"]["gamma_max"] == pytest.approx(math.radians(40.0), rel=1e-15)


def test_build_model_memoises_by_the_exact_spec():
    m = build_model({"a": 0.83, "alpha": 0.46})
    assert build_model({"a": 0.83, "alpha": 0.46, "preset": "default", "params": {}}) is m
    assert build_model({"a": 0.7 + 0.1, "alpha": 0.46}) is not build_model({"a": 0.8, "alpha": 0.46})
    p = build_model({"a": 0.83, "alpha": 0.46, "params": {"kci_min": 0.1}})
    assert p is not m and p.kci_min == 0.1 and m.kci_min != 0.1
    assert build_model({"a": 0.83, "alpha": 0.46, "params": {"kci_min": 0.1}}) is p
