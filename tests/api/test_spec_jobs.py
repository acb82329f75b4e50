"""N-variable jobs through the API in embedded mode (in-process executor, a spawned process pool): a
4-variable, 3-objective NSGA-II job with a spec, its front re-evaluated through POST /designs/check and
/designs/evaluate; the same front as the core's run; a sample job; the limits and 422s."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient
from rpsp.optimize import SpecProblem, run_optimizer
from rpsp_api.main import create_app

from tests._support import wait_job

from .conftest import make_settings

RES = {"n_h": 6, "n_phi": 6}
FINAL = {"n_h": 8, "n_phi": 8}
SPEC = {"envelope": {"centre": [1.95, 0.0, 0.0, 0.7854], "half_widths": [0.05, 0.03, 0.03, 0.05], "n": 3},
        "duty_cycles": [{"name": "heave", "trajectory": {"kind": "sine", "axis": "h", "amplitude": 0.05,
                                                          "frequency": 0.5, "centre": [1.95, 0, 0, 0.7854],
                                                          "duration": 2.0}, "n_samples": 101}],
        "limits": {"force_max": 2000.0}}
VARIABLES = {"a": [0.7, 1.0], "alpha": [0.3, 0.8], "s_min": [1.7, 1.85], "s_max": [2.15, 2.4]}
OBJECTIVES = ["inv_volume", "force_peak", "margin"]
JOB = {"kind": "optimize", "algorithm": "nsga2", "population": 8, "iterations": 2, "seed": 4, "resolution": RES,
       "variables": VARIABLES, "objectives": OBJECTIVES, "spec": SPEC, "final_resolution": FINAL}


@pytest.fixture(scope="module")
def client():
    app = create_app(make_settings(max_n_h=8, max_n_phi=8, max_population=8, max_iterations=3, max_evaluations=40,
                                   max_sweep_designs=16))
    with TestClient(app) as c:
        yield c
    app.state.services.close()


def _wait(client, job_id, timeout=120.0, seen=None):
    return wait_job(client, job_id, timeout, seen)


def check_front_against_the_api(client, res):
    """Every front design's reported numbers equal /designs/check (force_peak, margin, meets_spec) and
    /designs/evaluate at the final resolution (inv_volume)."""
    assert res["pareto"], res
    for p in res["pareto"]:
        params = {k: v for k, v in p["variables"].items() if k not in ("a", "alpha")}
        design = {"a": p["a"], "alpha": p["alpha"], "params": params}
        chk = client.post("/api/v1/designs/check", json={"design": design, "spec": SPEC})
        assert chk.status_code == 200, chk.text
        chk = chk.json()
        assert p["objectives"]["margin"] == chk["envelope"]["margin"] >= 0
        assert p["objectives"]["force_peak"] == max(max(c["force_peak"]) for c in chk["duty_cycles"])
        assert p["meets_spec"] is chk["meets_spec"] is True and p["feasible"]
        ev = client.post("/api/v1/designs/evaluate", json={"design": design, "resolution": FINAL}).json()
        assert p["objectives"]["inv_volume"] == ev["inv_volume"] == p["inv_volume"]
        assert p["volume_error"] == ev["volume_error"] > 0 and p["gamma_pt_error"] == ev["gamma_pt_error"] > 0
        search = client.post("/api/v1/designs/evaluate", json={"design": design, "resolution": RES}).json()
        assert p["objectives_search"]["inv_volume"] == search["inv_volume"]


def core_front():
    p = SpecProblem(variables=VARIABLES, objectives=OBJECTIVES, spec=SPEC, resolution=RES)
    r = run_optimizer("nsga2", p, population=8, iterations=2, seed=4)
    return sorted(map(tuple, r.X[r.feasible].tolist()))


def test_four_variables_three_objectives_with_a_spec(client):
    r = client.post("/api/v1/jobs", json=JOB)
    assert r.status_code == 202, r.text
    j = _wait(client, r.json()["id"])
    assert j["status"] == "succeeded", j
    res = client.get(r.json()["result_url"]).json()
    assert res["variable_names"] == ["a", "alpha", "s_min", "s_max"] and res["objective_names"] == OBJECTIVES
    assert res["objective_directions"] == ["min", "min", "max"] and res["hv_ref"] == [200.0, 2000.0, 0.0]
    assert res["evaluations"] == 24 and res["final_resolution"] == FINAL and res["hypervolume"] > 0
    got = sorted(tuple(p["variables"][n] for n in res["variable_names"]) for p in res["pareto"])
    assert got == core_front()  # the same front as the core's run with the same seed
    check_front_against_the_api(client, res)


def test_a_sample_job_and_the_limits(client):
    body = {"kind": "sample", "n": 8, "resolution": RES,
            "variables": {"a": [0.7, 1.0], "alpha": [0.3, 0.8], "s_max": [2.15, 2.4]},
            "objectives": ["inv_volume", "stroke_range"]}
    r = client.post("/api/v1/jobs", json=body)
    assert r.status_code == 202, r.text
    assert _wait(client, r.json()["id"])["status"] == "succeeded"
    res = client.get(r.json()["result_url"]).json()
    assert res["kind"] == "sample" and len(res["samples"]) == 8 and res["method"] == "sobol" and res["pareto"]
    r = client.post("/api/v1/jobs", json=dict(body, n=17))
    assert r.status_code == 422 and "max_sweep_designs" in r.text
    r = client.post("/api/v1/jobs", json=dict(JOB, spec=dict(SPEC, duty_cycles=[dict(SPEC["duty_cycles"][0],
                                                                                     n_samples=401)])))
    assert r.status_code == 422 and "max_trajectory_samples" in r.text


@pytest.mark.parametrize("extra, loc", [
    ({"variables": {"nope": [0.0, 1.0]}}, ["body", "optimize", "variables", "nope"]),
    ({"variables": {"s_max": [2.4, 2.1]}}, ["body", "variables", "s_max"]),
    ({"objectives": ["inv_volume"]}, ["body", "optimize", "objectives"]),
    ({"objectives": ["inv_volume", "volume"]}, ["body", "optimize", "objectives", 1]),
    ({"spec": {"envelope": {"centre": [1.95, 0, 0, 0]}}}, ["body", "optimize", "spec", "envelope", "half_widths"]),
    ({"spec": None, "objectives": ["inv_volume", "margin"]}, ["body", "objectives", 1]),
    ({"hv_ref": [1.0, 2.0]}, ["body", "hv_ref"]),
    ({"final_resolution": {"n_h": 9, "n_phi": 4}}, ["body", "final_resolution", "n_h"]),
])
def test_bad_n_variable_jobs_are_422_naming_the_field(client, extra, loc):
    r = client.post("/api/v1/jobs", json={**JOB, **extra})
    assert r.status_code == 422, r.text
    assert any(d["loc"][:len(loc)] == loc for d in r.json()["detail"]), r.json()
