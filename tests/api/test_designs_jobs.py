"""Embedded mode: design evaluation through the cache, and optimize/sweep/evaluate_batch jobs run by the
in-process executor (threads + a spawned process pool), compared with direct core computations."""

from __future__ import annotations

import time

import numpy as np
import pytest
from fastapi.testclient import TestClient
from rpsp.model import make_model
from rpsp.objectives import evaluate_design
from rpsp.optimize import DesignProblem, hypervolume, nondominated, run_optimizer
from rpsp_api.main import create_app

from tests._support import wait_job

from .conftest import make_settings

RES = {"n_h": 6, "n_phi": 6}
DESIGN = {"a": 0.83, "alpha": 0.46}


def _wait(client, job_id, timeout=60.0, seen=None):
    return wait_job(client, job_id, timeout, seen)


def test_evaluate_cached_second_time(client):
    body = {"design": {"a": 0.95, "alpha": 0.62}, "resolution": RES}
    r1 = client.post("/api/v1/designs/evaluate", json=body)
    assert r1.status_code == 200, r1.text
    r2 = client.post("/api/v1/designs/evaluate", json=body)
    assert r1.json()["cached"] is False and r2.json()["cached"] is True
    assert r2.json()["wall_s"] < r1.json()["wall_s"]
    ref = evaluate_design(make_model(0.95, 0.62), RES)
    assert r2.json()["inv_volume"] == pytest.approx(ref.inv_volume, rel=1e-12)
    assert r2.json()["gamma_pt"] == pytest.approx(ref.gamma_pt, rel=1e-12)
    # a different parameter set is a different cache entry
    r3 = client.post("/api/v1/designs/evaluate", json={**body, "design": {**body["design"], "params": {"kci_min": 0.0}}})
    assert r3.json()["cached"] is False


def test_empty_workspace_is_explained(client):
    r = client.post("/api/v1/designs/evaluate", json={"design": {"a": 0.83, "alpha": 0.46, "preset": "paper"},
                                                      "resolution": RES})
    assert r.status_code == 200
    assert r.json()["empty"] is True and r.json()["empty_reason"]


@pytest.mark.parametrize("resolution, text", [
    ({"n_h": 7, "n_phi": 4}, "max_n_h"), ({"n_h": 4, "n_phi": 1000}, "max_n_phi"), ("standard", "max_n_h"),
    ("ultra", None), ({"n_h": 4}, None), ({"n_h": 4.5, "n_phi": 4}, None), ({"n_h": True, "n_phi": 4}, None),
])
def test_resolution_errors(client, resolution, text):
    r = client.post("/api/v1/designs/evaluate", json={"design": DESIGN, "resolution": resolution})
    assert r.status_code == 422, r.text
    assert any(d["loc"][:2] == ["body", "resolution"] for d in r.json()["detail"])
    if text:
        assert text in r.text


def test_parameters_table(client):
    body = client.get("/api/v1/designs/parameters").json()
    assert body["parameters"]["a"]["unit"] == "m" and body["presets"]["paper"]["kci_min"] == 0.3


def test_evaluate_batch_job_goes_through_the_cache(client):
    designs = [DESIGN, {"a": 1.0, "alpha": 0.7}, {"a": 0.91, "alpha": 0.57}]  # the last two used by no other test here
    # the third design is evaluated (and cached) here, the second is not: the job must reuse the one and fill the other
    client.post("/api/v1/designs/evaluate", json={"design": designs[2], "resolution": RES}).raise_for_status()
    r = client.post("/api/v1/jobs", json={"kind": "evaluate_batch", "designs": designs, "resolution": RES})
    assert r.status_code == 202, r.text
    job = r.json()
    assert job["status_url"] == f"/api/v1/jobs/{job['id']}"
    assert _wait(client, job["id"])["status"] == "succeeded"
    res = client.get(job["result_url"]).json()
    assert [(row["a"], row["alpha"]) for row in res["results"]] == [(d["a"], d["alpha"]) for d in designs]
    assert res["results"][1]["cached"] is False and res["results"][2]["cached"] is True  # the third evaluated above
    # the job's evaluations are in the one cache: the API now serves them
    r = client.post("/api/v1/designs/evaluate", json={"design": designs[1], "resolution": RES})
    assert r.json()["cached"] is True


def test_sweep_job_matches_core(client):
    spec = {"kind": "sweep", "n_a": 3, "n_alpha": 2, "resolution": RES,
            "bounds": {"a": [0.75, 1.05], "alpha": [0.35, 0.75]}}
    r = client.post("/api/v1/jobs", json=spec)
    seen: list = []
    assert _wait(client, r.json()["id"], seen=seen)["status"] == "succeeded"
    assert seen == sorted(seen)
    res = client.get(r.json()["result_url"]).json()
    grid = res["grid"]
    assert len(grid) == 6 and res["evaluations"] == 6
    designs = [(a, al) for a in np.linspace(0.75, 1.05, 3) for al in np.linspace(0.35, 0.75, 2)]
    evs = [evaluate_design(make_model(a, al), RES) for a, al in designs]
    for row, (a, al), ev in zip(grid, designs, evs):
        assert (row["a"], row["alpha"]) == pytest.approx((a, al)) and row["empty"] == ev.empty
        if not ev.empty:
            assert row["inv_volume"] == pytest.approx(ev.inv_volume, rel=1e-12)
    F = np.array([[ev.inv_volume, ev.gamma_pt] for ev in evs if not ev.empty])
    front = F[nondominated(F)]
    got = np.array([[p["inv_volume"], p["gamma_pt"]] for p in res["pareto"]])
    np.testing.assert_allclose(np.sort(got, axis=0), np.sort(front, axis=0), rtol=1e-12)
    assert res["hypervolume"] == pytest.approx(hypervolume(front, res["hv_ref"]))


def test_optimize_job_matches_direct_run(client):
    spec = {"kind": "optimize", "algorithm": "nsga2", "population": 6, "iterations": 3, "seed": 7,
            "resolution": RES}
    r = client.post("/api/v1/jobs", json=spec)
    assert r.status_code == 202, r.text
    seen: list = []
    j = _wait(client, r.json()["id"], seen=seen)
    assert j["status"] == "succeeded", j
    assert seen == sorted(seen) and seen[-1] == 1.0
    res = client.get(r.json()["result_url"]).json()
    ref = run_optimizer("nsga2", DesignProblem(resolution=RES), population=6, iterations=3, seed=7)
    want = sorted((float(x[0]), float(x[1])) for x, ok in zip(ref.X, ref.feasible) if ok)
    np.testing.assert_allclose(sorted((p["a"], p["alpha"]) for p in res["pareto"]), want, rtol=1e-12)
    assert res["evaluations"] == ref.evaluations == 24
    # each front design carries the error bars of its own evaluation (the same as /designs/evaluate's)
    for p in res["pareto"]:
        ev = client.post("/api/v1/designs/evaluate", json={"design": {"a": p["a"], "alpha": p["alpha"]},
                                                            "resolution": RES}).json()
        assert p["volume_error"] == ev["volume_error"] and p["gamma_pt_error"] == ev["gamma_pt_error"]
        assert 0 < p["volume_error"] < 1 / p["inv_volume"] and 0 < p["gamma_pt_error"] < p["gamma_pt"]
    # a rerun with the same seed is served from the cache
    r = client.post("/api/v1/jobs", json=spec)
    assert _wait(client, r.json()["id"])["status"] == "succeeded"
    again = client.get(r.json()["result_url"]).json()
    assert again["cache_misses"] == 0 and again["pareto"] == res["pareto"]


@pytest.fixture(scope="module")
def long_job_client():
    """A client whose caps allow a job long enough to be cancelled while it runs (200 iterations: seconds;
    the 3 iterations of the default caps took ~0.1 s once the objectives were sped up, a race)."""
    app = create_app(make_settings(max_iterations=200, max_evaluations=2_000))
    with TestClient(app) as c:
        yield c
    app.state.services.close()


def test_cancel_running_job_and_errors(long_job_client):
    client = long_job_client
    spec = {"kind": "optimize", "algorithm": "mopso", "population": 6, "iterations": 200, "seed": 11,
            "resolution": {"n_h": 6, "n_phi": 5}}
    job = client.post("/api/v1/jobs", json=spec).json()
    r = client.delete(f"/api/v1/jobs/{job['id']}")
    assert r.status_code == 200 and (r.json()["status"] == "cancelled" or r.json()["cancel_requested"])
    j = _wait(client, job["id"])
    assert j["status"] == "cancelled"
    assert client.get(job["result_url"]).status_code == 409
    assert client.delete(f"/api/v1/jobs/{job['id']}").status_code == 409
    assert client.get("/api/v1/jobs/doesnotexist").status_code == 404
    assert client.get("/api/v1/jobs/doesnotexist/result").status_code == 404
    assert client.delete("/api/v1/jobs/doesnotexist").status_code == 404


def test_result_not_ready_is_409(client):
    job = client.post("/api/v1/jobs", json={"kind": "sweep", "n_a": 2, "n_alpha": 3,
                                            "resolution": {"n_h": 6, "n_phi": 6}}).json()
    r = client.get(job["result_url"])
    if r.status_code != 200:  # unless it already finished
        assert r.status_code == 409
    _wait(client, job["id"])


@pytest.mark.parametrize("spec, limit", [
    ({"kind": "optimize", "population": 8, "iterations": 3}, "max_evaluations"),
    ({"kind": "optimize", "population": 9, "iterations": 1}, "max_population"),
    ({"kind": "optimize", "population": 4, "iterations": 4}, "max_iterations"),
    ({"kind": "sweep", "n_a": 3, "n_alpha": 3}, "max_sweep_designs"),
    ({"kind": "evaluate_batch", "designs": [DESIGN] * 5}, "max_batch_designs"),
    ({"kind": "sweep", "n_a": 1, "n_alpha": 1, "resolution": {"n_h": 60, "n_phi": 4}}, "max_n_h"),
])
def test_job_limits(client, spec, limit):
    r = client.post("/api/v1/jobs", json={"resolution": RES, **spec})
    assert r.status_code == 422 and limit in r.text, r.text


@pytest.mark.parametrize("spec, loc", [
    ({"kind": "optimize", "algorithm": "simplex"}, ["body", "optimize", "algorithm"]),
    # a bound of one parameter alone is in the schema now (the union's tag is in the loc)
    ({"kind": "optimize", "population": 4, "iterations": 1, "params": {"kci_min": 2.0}},
     ["body", "optimize", "params", "kci_min"]),
    ({"kind": "optimize", "population": 4, "iterations": 1, "params": {"nope": 1.0}},
     ["body", "optimize", "params", "nope"]),
    ({"kind": "sweep", "n_a": 2, "n_alpha": 2, "bounds": {"a": [1.2, 0.8]}}, ["body", "sweep", "bounds"]),
    ({"kind": "sweep", "n_a": 2, "n_alpha": 2, "params": {"a_min": 0.9}, "bounds": {"a": [0.5, 1.0]}},
     ["body", "bounds", "a"]),
    ({"kind": "evaluate_batch", "designs": [{"a": 0.8, "alpha": 0.4, "params": {"m_sc": -1.0}}]},
     ["body", "evaluate_batch", "designs", 0, "params", "m_sc"]),
    # a pair rule is the core's: named by the parameter, without the tag
    ({"kind": "optimize", "population": 4, "iterations": 1, "params": {"s_min": 2.5, "s_max": 2.4}},
     ["body", "params", "s_min"]),
    ({"kind": "teleport"}, ["body"]),
    ({"kind": "sweep", "n_a": 2, "n_alpha": 2, "unknown": 1}, ["body", "sweep", "unknown"]),
])
def test_job_validation_errors(client, spec, loc):
    r = client.post("/api/v1/jobs", json={"resolution": RES, **spec})
    assert r.status_code == 422, r.text
    assert any(d["loc"][: len(loc)] == loc for d in r.json()["detail"]), r.json()


def test_jobs_per_client_limit_is_429():
    app = create_app(make_settings(max_jobs_per_client=1, max_n_h=12, max_n_phi=16, max_sweep_designs=1600))
    with TestClient(app) as c:
        # a job that cannot finish before the second request (~1,600 designs at 12x16 take minutes), so the
        # limit is met for certain; it is cancelled afterwards and then the slot is free again
        spec = {"kind": "sweep", "n_a": 40, "n_alpha": 40, "resolution": {"n_h": 12, "n_phi": 16}}
        first = c.post("/api/v1/jobs", json=spec)
        assert first.status_code == 202, first.text
        second = c.post("/api/v1/jobs", json=spec)
        assert second.status_code == 429 and "max_jobs_per_client" in second.text
        assert c.delete(f"/api/v1/jobs/{first.json()['id']}").status_code in (200, 202)
        assert _wait(c, first.json()["id"])["status"] == "cancelled"
        small = {"kind": "sweep", "n_a": 2, "n_alpha": 2, "resolution": {"n_h": 6, "n_phi": 6}}
        third = c.post("/api/v1/jobs", json=small)
        assert third.status_code == 202, third.text
        assert _wait(c, third.json()["id"])["status"] == "succeeded"
    app.state.services.close()


def test_api_answers_while_a_sweep_runs(client):
    job = client.post("/api/v1/jobs", json={"kind": "sweep", "n_a": 2, "n_alpha": 3,
                                            "resolution": {"n_h": 6, "n_phi": 6},
                                            "bounds": {"alpha": [0.2, 0.4]}})
    assert job.status_code == 202, job.text
    job = job.json()
    t0 = time.perf_counter()
    for _ in range(10):
        assert client.get("/health").status_code == 200
    assert (time.perf_counter() - t0) / 10 < 0.1
    _wait(client, job["id"])
