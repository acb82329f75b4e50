"""The contract, end to end: the README's whole request flow (every endpoint, every job kind's result, the
error answers) against the real app, each live response checked against the *committed*
openapi/openapi.json: every key declared (response models forbid undeclared fields:
``additionalProperties: false``), every type right."""

from __future__ import annotations

import json
import time
from pathlib import Path

import jsonschema_rs
import pytest
from fastapi.testclient import TestClient
from rpsp_api.main import create_app

from .conftest import make_settings

pytestmark = pytest.mark.timeout(300)

DOC = json.loads((Path(__file__).resolve().parents[2] / "openapi" / "openapi.json").read_text())
D = {"a": 0.83, "alpha": 0.46, "preset": "default"}


def _validator(path: str, method: str, status: int):
    op = DOC["paths"][path][method]
    schema = op["responses"][str(status)]["content"]["application/json"]["schema"]
    return jsonschema_rs.validator_for({**schema, "components": DOC["components"]})


class Checked:
    """A TestClient whose every answer is validated against the committed document's response schema."""

    def __init__(self, client: TestClient) -> None:
        self.c = client
        self.seen: set[tuple[str, str, int]] = set()

    def call(self, method: str, template: str, path: str | None = None, status: int = 200, **kw):
        r = self.c.request(method.upper(), path or template, **kw)
        assert r.status_code == status, (method, path or template, r.status_code, r.text[:500])
        body = r.json()
        errors = [f"{e.instance_path}: {e.message}" for e in _validator(template, method, status).iter_errors(body)]
        assert not errors, (method, template, status, errors[:5])
        self.seen.add((method, template, status))
        return body


@pytest.fixture(scope="module")
def api():
    app = create_app(make_settings(max_n_h=64, max_n_phi=64, max_population=20, max_iterations=10,
                                   max_evaluations=400, max_sweep_designs=9, max_batch_designs=4,
                                   max_trajectory_samples=500, max_t_end=1.0))
    with TestClient(app) as c:
        yield Checked(c)
    app.state.services.close()


def _finish(api: Checked, created: dict) -> dict:
    deadline = time.monotonic() + 120
    while True:
        st = api.call("get", "/api/v1/jobs/{job_id}", created["status_url"])
        if st["status"] not in ("queued", "running"):
            return st
        assert time.monotonic() < deadline, st
        time.sleep(0.05)


def test_readme_flow_matches_the_committed_document(api):
    h = api.call("get", "/health")
    assert h["status"] == "ok"
    kin = api.call("post", "/api/v1/kinematics/inverse",
                   json={"design": D, "poses": [[1.95, 0.05, -0.03, 0.785], [2.6, 0, 0, 0.785]]})
    assert len(kin["strokes"]) == 2
    dyn = api.call("post", "/api/v1/dynamics/inverse",
                   json={"design": {"a": 0.96, "alpha": 0.69}, "trajectory": {"kind": "paper"}, "n_samples": 401})
    assert len(dyn["forces"]) == 401 and len(dyn["near_singular"]) == 401
    t = [0.0, 0.25, 0.5, 0.75, 1.0]
    q = [[1.95, 0.02 * k, 0.0, 0.785] for k in range(5)]
    api.call("post", "/api/v1/dynamics/inverse",
             json={"design": D, "trajectory": {"kind": "samples", "t": t, "q": q}, "n_samples": 11})
    fwd = api.call("post", "/api/v1/dynamics/forward",
                   json={"design": D, "trajectory": {"kind": "paper"}, "t_end": 0.5})
    assert len(fwd["deviation"]) == len(fwd["t"])
    ev = api.call("post", "/api/v1/designs/evaluate",
                  json={"design": {**D, "params": {"kci_min": 0.0}}, "resolution": "coarse"})
    assert ev["cached"] is False and ev["resolution"] == {"n_h": 12, "n_phi": 16}  # `coarse`
    empty = api.call("post", "/api/v1/designs/evaluate",
                     json={"design": {"a": 0.45, "alpha": 0.0, "params": {"s_max": 1.81}},
                           "resolution": {"n_h": 6, "n_phi": 6}})
    assert empty["empty"] is True and empty["inv_volume"] is None
    api.call("post", "/api/v1/designs/workspace", json={"design": D, "h": 1.95, "n_phi": 12})
    api.call("get", "/api/v1/designs/parameters")
    chk = api.call("post", "/api/v1/designs/check", json={"design": D, "spec": {
        "envelope": {"centre": [1.95, 0.0, 0.0, 0.7854], "half_widths": [0.05, 0.02, 0.02, 0.05], "n": 3},
        "duty_cycles": [{"name": "heave", "trajectory": {"kind": "sine", "axis": "h", "amplitude": 0.02,
                                                         "frequency": 0.5, "centre": [1.95, 0, 0, 0.7854],
                                                         "duration": 2.0}, "n_samples": 101}],
        "limits": {"force_max": 2000.0}}})
    assert chk["envelope"]["n_points"] == 81 and len(chk["duty_cycles"][0]["force_peak"]) == 4

    results = {}
    for spec in [{"kind": "optimize", "algorithm": "mogeo", "population": 6, "iterations": 3, "seed": 1,
                  "resolution": "coarse"},
                 {"kind": "optimize", "algorithm": "nsga2", "population": 6, "iterations": 2, "seed": 1,
                  "resolution": "coarse"},
                 {"kind": "sweep", "n_a": 3, "n_alpha": 3, "resolution": "coarse"},
                 {"kind": "evaluate_batch", "designs": [D, {"a": 0.96, "alpha": 0.69}], "resolution": "coarse"}]:
        created = api.call("post", "/api/v1/jobs", status=202, json=spec)
        assert _finish(api, created)["status"] == "succeeded"
        results[spec["kind"] + spec.get("algorithm", "")] = api.call("get", "/api/v1/jobs/{job_id}/result",
                                                                    created["result_url"])
        results[spec["kind"] + spec.get("algorithm", "") + "_url"] = created["result_url"]
    assert results["optimizemogeo"]["algorithm"] == "mogeo" and results["optimizemogeo"]["history"]
    assert len(results["sweep"]["grid"]) == 9 and results["sweep"]["n_a"] == 3
    assert results["sweep"]["hv_ref"] == [200.0, 20.0]
    assert len(results["evaluate_batch"]["results"]) == 2
    sweep_url = results["sweep_url"]
    page = api.call("get", "/api/v1/jobs/{job_id}/rows", sweep_url.replace("/result", "/rows"),
                    params={"offset": 4, "limit": 3, "format": "columns"})
    assert page["total"] == 9 and page["next_offset"] == 7
    assert page["columns"]["a"] == [r["a"] for r in results["sweep"]["grid"][4:7]]
    summary = api.call("get", "/api/v1/jobs/{job_id}/result", sweep_url, params={"rows": "false"})
    assert summary["grid"] is None and summary["rows"]["total"] == 9
    api.call("get", "/api/v1/jobs", params={"limit": 20})

    # cancel a running job; the errors a client meets
    long = api.call("post", "/api/v1/jobs", status=202,
                    json={"kind": "optimize", "population": 20, "iterations": 10, "resolution": "standard"})
    job_id = long["id"]
    api.call("delete", "/api/v1/jobs/{job_id}", f"/api/v1/jobs/{job_id}")
    assert _finish(api, long)["status"] == "cancelled"
    api.call("get", "/api/v1/jobs/{job_id}/result", long["result_url"], status=409)
    api.call("delete", "/api/v1/jobs/{job_id}", f"/api/v1/jobs/{job_id}", status=409)
    api.call("get", "/api/v1/jobs/{job_id}", "/api/v1/jobs/nope", status=404)
    err = api.call("post", "/api/v1/designs/evaluate", status=422, json={"design": {"a": 5.0, "alpha": 0.4}})
    assert err["detail"][0]["loc"] == ["body", "design", "a"]
    api.call("post", "/api/v1/kinematics/inverse", status=422,
             json={"design": {"a": 0.83, "alpha": 0.46, "params": {"l_pl": [1.0, 2.0, 3.0]}}, "poses": [[1.9, 0, 0, 0]]})

    # every operation of the document was called at least once
    ops = {(m, p) for p, o in DOC["paths"].items() for m in o}
    assert ops == {(m, p) for m, p, _ in api.seen}, ops - {(m, p) for m, p, _ in api.seen}


def test_every_response_model_forbids_undeclared_fields():
    """So a field added to a response later, without a declaration, fails the flow above."""
    refs = set()
    for ops in DOC["paths"].values():
        for op in ops.values():
            for resp in op["responses"].values():
                s = resp.get("content", {}).get("application/json", {}).get("schema", {})
                if "$ref" in s:
                    refs.add(s["$ref"].rsplit("/", 1)[1])
    todo, seen = list(refs), set()
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        schema = DOC["components"]["schemas"][name]
        if name not in ("HTTPValidationError", "ValidationError"):  # FastAPI's own 422 body
            assert schema.get("additionalProperties") is False, name
        todo += [r.rsplit("/", 1)[1] for r in _refs(schema)]
    assert {"Evaluation", "JobResult", "DesignRow", "WorkspaceSlice", "ForwardDynamicsResponse"} <= seen


def _refs(x):
    if isinstance(x, dict):
        if "$ref" in x:
            yield x["$ref"]
        for v in x.values():
            yield from _refs(v)
    elif isinstance(x, list):
        for v in x:
            yield from _refs(v)


def test_discriminators_are_consts_with_defaults_and_operation_ids_are_uniform():
    s = DOC["components"]["schemas"]
    for name, kind in [("PaperTrajectory", "paper"), ("SampledTrajectory", "samples"), ("OptimizeJob", "optimize"),
                       ("SweepJob", "sweep"), ("EvaluateBatchJob", "evaluate_batch")]:
        p = s[name]["properties"]["kind"]
        assert p["const"] == kind and p["default"] == kind and "kind" in s[name]["required"], name
    ids = [op["operationId"] for ops in DOC["paths"].values() for op in ops.values()]
    for op_id, (path, method) in zip(ids, [(p, m) for p, o in DOC["paths"].items() for m in o]):
        tag = DOC["paths"][path][method]["tags"][0]
        assert op_id.startswith(tag + "-") and op_id.count(tag) == 1, op_id
