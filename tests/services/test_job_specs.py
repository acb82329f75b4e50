"""rpsp_services.job_specs: what a job's spec means. The service's sweep grid is the core sweep's grid."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rpsp.model import PRESETS
from rpsp.objectives import sweep
from rpsp.objectives.design_sweep import design_grid
from rpsp.optimize import DesignProblem
from rpsp_services import job_specs as js
from rpsp_services.errors import InvalidInput

RES = {"n_h": 4, "n_phi": 4}


@pytest.mark.parametrize("spec", [
    {"kind": "sweep", "n_a": 3, "n_alpha": 4},
    {"kind": "sweep", "n_a": 2, "n_alpha": 5, "params": {"a_min": 0.6, "a_max": 1.1}},
    {"kind": "sweep", "n_a": 3, "n_alpha": 3, "bounds": {"a": [0.7, 0.9], "alpha": [0.1, 1.3]}},
    {"kind": "sweep", "n_a": 1, "n_alpha": 2, "bounds": {"alpha": [0.2, 0.4]}},
])
def test_the_services_sweep_grid_is_the_core_sweeps(spec):
    designs = js.sweep_designs(spec)
    b = js.job_bounds(spec)
    r = sweep(spec["n_a"], spec["n_alpha"], RES, params=spec.get("params"), bounds=(b["a"], b["alpha"]),
              processes=1, use_symmetry=False)
    core = [(float(a), float(al)) for a in r.a for al in r.alpha]  # the core's row-major (a-major) order
    assert [(d["a"], d["alpha"]) for d in designs] == core
    assert [(e.a, e.alpha) for e in r.evaluations] == core
    assert all(d["params"] == (spec.get("params") or {}) and d["preset"] == "default" for d in designs)


def test_the_default_sweep_grid_spans_the_design_box():
    designs = js.sweep_designs({"kind": "sweep", "n_a": 3, "n_alpha": 3})
    A, AL = design_grid(3, 3, ((PRESETS["default"]["a_min"], PRESETS["default"]["a_max"]), (0.0, math.pi / 2)))
    assert [d["a"] for d in designs[::3]] == A.tolist() and [d["alpha"] for d in designs[:3]] == AL.tolist()
    assert designs[0]["a"] == 0.45 and designs[-1]["a"] == 1.5 and designs[-1]["alpha"] == math.pi / 2


def test_base_design_and_bounds():
    assert js.base_design({}) == {"a": 0.5, "alpha": math.pi / 4, "preset": "default", "params": {}}
    moved = js.base_design({"params": {"a_min": 0.8, "a_max": 1.2}})
    assert moved["a"] == pytest.approx(1.0) and moved["params"] == {"a_min": 0.8, "a_max": 1.2}
    assert js.job_bounds({"params": {"a_min": 0.8, "a_max": 1.2}}) == {"a": [0.8, 1.2], "alpha": [0.0, math.pi / 2]}
    assert js.job_bounds({"bounds": {"alpha": [0.1, 0.2], "a": None}})["alpha"] == [0.1, 0.2]


def test_job_designs_of_a_batch_and_the_hv_reference():
    spec = {"kind": "evaluate_batch", "designs": [{"a": 0.8, "alpha": 0.4}, {"a": 0.9, "alpha": 0.5, "preset": "paper"}]}
    assert js.job_designs(spec) == [{"a": 0.8, "alpha": 0.4, "preset": "default", "params": {}},
                                    {"a": 0.9, "alpha": 0.5, "preset": "paper", "params": {}}]
    with pytest.raises(ValueError, match="kind"):
        js.job_designs({"kind": "optimize"})
    assert js.hv_reference({}).tolist() == list(js.DEFAULT_HV_REF)
    assert js.hv_reference({"hv_ref": [50, 5]}).tolist() == [50.0, 5.0]


def test_make_problem():
    spec = {"kind": "optimize", "resolution": RES, "bounds": {"a": [0.7, 1.0]}, "hv_ref": [100.0, 10.0],
            "params": {"kci_min": 0.0}}
    p = js.make_problem(spec, evaluate_fn=lambda pairs: [])
    assert isinstance(p, DesignProblem)
    assert tuple(np.ravel(p.hv_ref)) == (100.0, 10.0) and p.evaluate_fn is not None


@pytest.mark.parametrize("spec, loc", [
    ({"kind": "sweep", "n_a": 2, "n_alpha": 2, "resolution": {"n_h": 1, "n_phi": 4}}, ("body", "resolution")),
    ({"kind": "evaluate_batch", "designs": [{"a": 0.8, "alpha": 0.4}, {"a": -1, "alpha": 0.4}]},
     ("body", "designs", 1, "a")),
    ({"kind": "sweep", "n_a": 2, "n_alpha": 2, "params": {"a_min": 0.9}, "bounds": {"a": [0.5, 1.0]}},
     ("body", "bounds", "a")),
    ({"kind": "sweep", "n_a": 2, "n_alpha": 2, "params": {"kci_min": -1}}, ("body", "params", "kci_min")),
])
def test_validate_job_spec_names_the_field(spec, loc):
    with pytest.raises(InvalidInput) as e:
        js.validate_job_spec(spec)
    assert e.value.loc == loc


def test_validate_job_spec_accepts_good_specs():
    js.validate_job_spec({"kind": "sweep", "n_a": 2, "n_alpha": 2})
    js.validate_job_spec({"kind": "optimize", "algorithm": "mogeo", "population": 4, "iterations": 1})
