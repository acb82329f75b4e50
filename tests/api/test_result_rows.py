"""Big results: GET /jobs/{id}/result streams past 2,000 rows, GET /jobs/{id}/rows pages them (rows or
columns), ?rows=false gives the summary only; the numbers are the stored ones either way."""

from __future__ import annotations

import json

import pytest
from fastapi.testclient import TestClient
from rpsp_api.main import create_app
from rpsp_api.routes.jobs import STREAM_ROWS
from rpsp_services.jobs import SUCCEEDED

from tests._support import wait_job

from .conftest import make_settings

RES = {"n_h": 6, "n_phi": 6}


@pytest.fixture(scope="module")
def api():
    app = create_app(make_settings(max_sweep_designs=9))
    with TestClient(app) as c:
        yield c, app.state.services
    app.state.services.close()


def _wait(client, job_id, timeout=120.0, seen=None):
    return wait_job(client, job_id, timeout, seen)


def _read_all(client, job_id, limit, fmt="rows"):
    out, offset, pages = [], 0, 0
    while offset is not None:
        r = client.get(f"/api/v1/jobs/{job_id}/rows", params={"offset": offset, "limit": limit, "format": fmt})
        assert r.status_code == 200, r.text
        b = r.json()
        if fmt == "rows":
            out += b["rows"]
        else:
            cols = b["columns"]
            out += [dict(zip(cols, vals)) for vals in zip(*cols.values())]
        offset, pages = b["next_offset"], pages + 1
    return out, pages


def test_small_sweep_rows_and_summary(api):
    client, _ = api
    r = client.post("/api/v1/jobs", json={"kind": "sweep", "n_a": 3, "n_alpha": 3, "resolution": RES})
    assert r.status_code == 202, r.text
    jid = r.json()["id"]
    assert _wait(client, jid)["status"] == "succeeded"
    whole = client.get(f"/api/v1/jobs/{jid}/result").json()
    assert len(whole["grid"]) == 9 and whole["rows"] == {"key": "grid", "total": 9, "page_size": 1000}
    summary = client.get(f"/api/v1/jobs/{jid}/result", params={"rows": "false"}).json()
    assert summary.get("grid") is None and summary["pareto"] == whole["pareto"]
    rows, pages = _read_all(client, jid, 4)
    assert rows == whole["grid"] and pages == 3
    cols, _ = _read_all(client, jid, 5, "columns")
    assert cols == whole["grid"]
    b = client.get(f"/api/v1/jobs/{jid}/rows", params={"offset": 7, "limit": 100}).json()
    assert (b["total"], b["offset"], b["next_offset"], len(b["rows"])) == (9, 7, None, 2)
    assert client.get(f"/api/v1/jobs/{jid}/rows", params={"offset": 50}).json()["rows"] == []


def test_big_result_streamed_and_paged(api):
    client, services = api
    n = STREAM_ROWS + 1234
    grid = [{"a": 0.5 + 1e-4 * i, "alpha": 0.3, "inv_volume": None if i % 5 == 0 else 10.0 + i,
             "gamma_pt": None if i % 5 == 0 else 1.0 + 1e-3 * i, "empty": i % 5 == 0, "cached": False}
            for i in range(n)]
    rec = services.store.create("sweep", {"kind": "sweep"})
    services.store.finish(rec["id"], SUCCEEDED, "done", result={
        "kind": "sweep", "pareto": [], "hypervolume": 0.0, "hv_ref": [200.0, 20.0], "evaluations": n,
        "cache_hits": 0, "wall_s": 1.0, "resolution": RES, "grid": grid, "n_a": n, "n_alpha": 1, "failed": 0})
    r = client.get(f"/api/v1/jobs/{rec['id']}/result")
    assert r.status_code == 200 and r.headers["content-type"] == "application/json"
    assert "content-length" not in r.headers  # streamed, not built whole
    body = json.loads(r.content)
    assert len(body["grid"]) == n and body["rows"]["total"] == n
    # the same fields as the response model gives a small result: every DesignRow field, nulls included
    assert set(body["grid"][0]) == set(client.get(f"/api/v1/jobs/{rec['id']}/rows",
                                                  params={"limit": 1}).json()["rows"][0])
    for got, want in zip(body["grid"], grid):
        assert {k: got[k] for k in want} == want
    rows, pages = _read_all(client, rec["id"], 1000)
    assert rows == body["grid"] and pages == 4
    summary = client.get(f"/api/v1/jobs/{rec['id']}/result", params={"rows": "false"}).json()
    assert summary["grid"] is None and summary["rows"]["total"] == n


def test_rows_errors(api):
    client, services = api
    assert client.get("/api/v1/jobs/nope/rows").status_code == 404
    for q in ({"offset": -1}, {"limit": 0}, {"limit": 10_001}, {"format": "csv"}):
        r = client.get("/api/v1/jobs/nope/rows", params=q)
        assert r.status_code == 422, (q, r.text)
    rec = services.store.create("sweep", {"kind": "sweep"})
    assert client.get(f"/api/v1/jobs/{rec['id']}/rows").status_code == 409  # not finished
