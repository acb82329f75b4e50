"""N-variable optimize jobs and sample jobs through the runner (serial executor, memory store and cache):
the 2-variable job is today's front, the final re-evaluation, an impossible spec, sample rows, 422s."""

from __future__ import annotations

import numpy as np
import pytest
from rpsp.model import make_model
from rpsp.objectives import evaluate_design
from rpsp.optimize import SpecProblem, run_optimizer
from rpsp_services import Settings
from rpsp_services.cache import MemoryCache
from rpsp_services.errors import InvalidInput
from rpsp_services.job_specs import is_spec_job, sample_designs, validate_job_spec
from rpsp_services.jobs import SUCCEEDED, MemoryJobStore
from rpsp_services.runner import JobRunner

from .test_runner import Serial, _run

RES = {"n_h": 6, "n_phi": 6}
FINAL = {"n_h": 8, "n_phi": 8}
PLAIN = {"kind": "optimize", "algorithm": "mogeo", "population": 6, "iterations": 3, "seed": 3, "resolution": RES}


@pytest.fixture
def runner():
    return JobRunner(MemoryJobStore(), MemoryCache(5000), Serial(), Settings(chunk_size=4, max_jobs_per_client=100))


def test_the_two_variable_job_gives_todays_front(runner):
    plain = _run(runner, dict(PLAIN))["result"]
    assert not is_spec_job(PLAIN) and "variables" not in plain["pareto"][0]
    explicit = _run(runner, dict(PLAIN, variables={"a": [0.45, 1.5], "alpha": [0.0, np.pi / 2]},
                                 objectives=["inv_volume", "gamma_pt"], final_resolution=RES))
    res = explicit["result"]
    assert explicit["status"] == SUCCEEDED
    keep = ("a", "alpha", "inv_volume", "gamma_pt", "volume_error", "gamma_pt_error", "tolerance_met")
    assert [{k: p[k] for k in keep} for p in res["pareto"]] == plain["pareto"]  # error bars too
    assert all(p["volume_error"] > 0 and p["gamma_pt_error"] > 0 for p in plain["pareto"])
    assert res["hypervolume"] == plain["hypervolume"] and res["history"] == plain["history"]
    for p in res["pareto"]:  # final resolution = the search's: the same numbers twice
        assert p["objectives"] == p["objectives_search"] == {"inv_volume": p["inv_volume"], "gamma_pt": p["gamma_pt"]}
        assert p["variables"] == {"a": p["a"], "alpha": p["alpha"]} and p["feasible"] and p["reasons"] == []


def test_the_front_is_evaluated_again_at_the_final_resolution(runner):
    spec = dict(PLAIN, variables={"a": [0.7, 1.1], "alpha": [0.3, 0.9], "s_max": [2.1, 2.4]},
                objectives=["inv_volume", "gamma_pt", "stroke_range"], final_resolution=FINAL)
    res = _run(runner, spec)["result"]
    problem = SpecProblem(variables={"a": (0.7, 1.1), "alpha": (0.3, 0.9), "s_max": (2.1, 2.4)},
                          objectives=["inv_volume", "gamma_pt", "stroke_range"], resolution=RES)
    ref = run_optimizer("mogeo", problem, population=6, iterations=3, seed=3)
    got = sorted(tuple(p["variables"][n] for n in ("a", "alpha", "s_max")) for p in res["pareto"])
    assert got == sorted(map(tuple, ref.X[ref.feasible].tolist())) and res["variable_names"] == ["a", "alpha", "s_max"]
    assert res["final_resolution"] == FINAL and res["objective_units"] == ["1/(m·rad³)", "W", "m"]
    for p in res["pareto"]:
        m = make_model(p["a"], p["alpha"], params={"s_max": p["variables"]["s_max"]})
        fine, coarse = evaluate_design(m, FINAL), evaluate_design(m, RES)
        assert p["objectives"]["gamma_pt"] == fine.gamma_pt and p["objectives_search"]["gamma_pt"] == coarse.gamma_pt
        assert p["inv_volume"] == fine.inv_volume and p["objectives"]["stroke_range"] == pytest.approx(
            p["variables"]["s_max"] - 1.8, rel=1e-12)


def test_an_impossible_spec_gives_an_empty_front_with_reasons(runner):
    spec = dict(PLAIN, algorithm="nsga2", variables={"a": [0.7, 1.0], "s_max": [2.15, 2.4]},
                objectives=["inv_volume", "margin"], final_resolution=RES,
                spec={"envelope": {"centre": [1.95, 0.0, 0.0, 0.7854], "half_widths": [0.6, 0.5, 0.5, 0.5], "n": 3}})
    job = _run(runner, spec)
    res = job["result"]
    assert job["status"] == SUCCEEDED and res["pareto"] == [] and res["hypervolume"] == 0.0
    assert res["closest"] and any(r.startswith("envelope:") for r in res["reasons"])
    assert all(not c["feasible"] for c in res["closest"])


def test_a_sample_job(runner):
    spec = {"kind": "sample", "n": 10, "method": "lhs", "seed": 2, "resolution": RES,
            "variables": {"a": [0.7, 1.1], "alpha": [0.3, 0.9], "s_max": [2.1, 2.4]},
            "objectives": ["inv_volume", "gamma_pt", "stroke_range"]}
    job = _run(runner, spec)
    res = job["result"]
    assert job["status"] == SUCCEEDED and res["evaluations"] == 10 and len(res["samples"]) == 10
    pts = [d["variables"] for d in sample_designs(spec)]
    assert [s["variables"] for s in res["samples"]] == pts
    F = np.array([[s["objectives"][k] for k in res["objective_names"]] for s in res["samples"] if s["feasible"]])
    for p in res["pareto"]:
        f = np.array([p["objectives"][k] for k in res["objective_names"]])
        assert not np.any(np.all(F <= f, axis=1) & np.any(F < f, axis=1))
    assert len(res["pareto"]) >= 1 and res["hv_ref"] == [200.0, 20.0, pytest.approx(0.6006)]
    again = _run(runner, dict(spec))["result"]  # the same points, from the cache
    assert again["cache_hits"] == 10 and again["pareto"] == res["pareto"]


@pytest.mark.parametrize("extra, loc", [
    ({"variables": {"s_max": [2.4, 2.1]}}, ("body", "variables", "s_max")),
    ({"variables": {"gamma_max": [0.0, 0.5]}}, ("body", "variables", "gamma_max")),
    ({"objectives": ["inv_volume"]}, ("body", "objectives")),
    ({"objectives": ["inv_volume", "force_peak"]}, ("body", "objectives", 1)),
    ({"spec": {"envelope": {"centre": [1.95, 0, 0, 0], "half_widths": [-1, 0, 0, 0]}}}, ("body", "spec", "envelope")),
    ({"objectives": ["inv_volume", "gamma_pt", "stroke_range"], "hv_ref": [200.0, 20.0]}, ("body", "hv_ref")),
    ({"final_resolution": "finest"}, ("body", "final_resolution")),
])
def test_bad_n_variable_jobs_name_the_field(extra, loc):
    with pytest.raises(InvalidInput) as e:
        validate_job_spec(dict(PLAIN, **extra))
    assert tuple(e.value.loc[:len(loc)]) == loc, e.value.loc
