"""An N-variable job in Redis/Celery mode for real (private redis-server, a Celery worker, the API under
uvicorn): a 4-variable, 3-objective NSGA-II job with a spec gives the core's seeded front, and its rows equal
POST /designs/check and /designs/evaluate of each design; a sample job runs in chunks on the worker."""

from __future__ import annotations

import httpx
import pytest
from rpsp.optimize import SpecProblem, run_optimizer

pytestmark = [pytest.mark.redis, pytest.mark.slow, pytest.mark.timeout(300)]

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


def test_an_n_variable_job_and_a_sample_job_on_celery(redis_server, stack_factory, waiter):
    st = stack_factory(redis_server.url)
    st.worker("w1")
    api = st.api()
    http = httpx.Client(base_url=api + "/api/v1", timeout=60)
    r = http.post("/jobs", json=JOB)
    assert r.status_code == 202, r.text
    j = waiter(api, r.json()["id"], 240)
    assert j["status"] == "succeeded", j
    res = http.get(f"/jobs/{r.json()['id']}/result").json()
    problem = SpecProblem(variables=VARIABLES, objectives=OBJECTIVES, spec=SPEC, resolution=RES)
    ref = run_optimizer("nsga2", problem, population=8, iterations=2, seed=4)
    got = sorted(tuple(p["variables"][n] for n in res["variable_names"]) for p in res["pareto"])
    assert got == sorted(map(tuple, ref.X[ref.feasible].tolist())) and got
    for p in res["pareto"]:
        design = {"a": p["a"], "alpha": p["alpha"],
                  "params": {k: v for k, v in p["variables"].items() if k not in ("a", "alpha")}}
        chk = http.post("/designs/check", json={"design": design, "spec": SPEC}).json()
        assert p["objectives"]["margin"] == chk["envelope"]["margin"] >= 0
        assert p["objectives"]["force_peak"] == max(max(c["force_peak"]) for c in chk["duty_cycles"])
        assert p["meets_spec"] is chk["meets_spec"] is True
        ev = http.post("/designs/evaluate", json={"design": design, "resolution": FINAL}).json()
        assert ev["cached"] is True  # the job's final re-evaluation put it in the shared cache
        assert p["objectives"]["inv_volume"] == ev["inv_volume"] == p["inv_volume"]

    r = http.post("/jobs", json={"kind": "sample", "n": 6, "resolution": RES, "seed": 1, "method": "lhs",
                                 "variables": {"a": [0.7, 1.0], "alpha": [0.3, 0.8], "s_max": [2.15, 2.4]},
                                 "objectives": ["inv_volume", "stroke_range"]})
    assert r.status_code == 202, r.text
    assert waiter(api, r.json()["id"], 120)["status"] == "succeeded"
    s = http.get(f"/jobs/{r.json()['id']}/result").json()
    assert len(s["samples"]) == s["evaluations"] == 6 and s["pareto"] and s["method"] == "lhs"
