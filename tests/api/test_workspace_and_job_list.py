"""POST /api/v1/designs/workspace (orientation slice at one heave, cached) and GET /api/v1/jobs, embedded."""

from __future__ import annotations

import numpy as np
import pytest
from rpsp.model import make_model
from rpsp.objectives import orientation_slice
from rpsp_services import slices
from rpsp_services.cache import MemoryCache
from rpsp_services.errors import InvalidInput

DESIGN = {"a": 0.83, "alpha": 0.46}
URL = "/api/v1/designs/workspace"


def test_slice_matches_the_core_and_is_cached(client):
    # h = 1.93 m: a slice no other test of this module (one client, one cache) asks for, so the first is a miss
    body = {"design": DESIGN, "h": 1.93, "n_phi": 6}
    r1 = client.post(URL, json=body)
    assert r1.status_code == 200, r1.text
    r2 = client.post(URL, json=body)
    assert r2.status_code == 200
    j1, j2 = r1.json(), r2.json()
    assert j1["cached"] is False and j2["cached"] is True and j1["key"] == j2["key"]
    ref = orientation_slice(make_model(0.83, 0.46), 1.93, n_phi=6)
    for j in (j1, j2):
        assert j["h"] == 1.93 and j["n_phi"] == 6 and j["n_feasible"] == len(ref["points"]) > 0
        np.testing.assert_array_equal(np.asarray(j["points"]), ref["points"])
        np.testing.assert_allclose(j["lambda_pt"], ref["lambda_pt"], rtol=1e-12)
        assert j["volume_rad3"] == pytest.approx(ref["volume_rad3"], rel=1e-12)
        assert j["dphi"] == pytest.approx(ref["dphi"], rel=1e-15)
    # other h, n_phi or parameters: other entries
    for other in ({**body, "h": 1.94}, {**body, "n_phi": 5},
                  {**body, "design": {**DESIGN, "params": {"kci_min": 0.0}}}):
        r = client.post(URL, json=other)
        assert r.status_code == 200 and r.json()["cached"] is False and r.json()["key"] != j1["key"]


def test_slice_below_the_workspace_is_empty(client):
    r = client.post(URL, json={"design": DESIGN, "h": 1.0, "n_phi": 6})
    assert r.status_code == 200, r.text
    j = r.json()
    assert j["points"] == [] and j["lambda_pt"] == [] and j["volume_rad3"] == 0.0 and j["n_feasible"] == 0
    assert j["phi_z_range"] is None


def test_n_phi_default_is_capped_by_the_server_limit(client):
    # left out: the default (24) capped at max_n_phi = 6, as the document states; given: checked
    r = client.post(URL, json={"design": DESIGN, "h": 1.95})
    assert r.status_code == 200 and r.json()["n_phi"] == 6
    assert client.app.openapi()["components"]["schemas"]["WorkspaceSliceRequest"]["properties"]["n_phi"][
        "default"] == 6
    r = client.post(URL, json={"design": DESIGN, "h": 1.95, "n_phi": 24})
    assert r.status_code == 422
    e = r.json()["detail"][0]
    assert e["loc"] == ["body", "n_phi"] and "max_n_phi" in e["msg"]


@pytest.mark.parametrize("body, loc", [
    ({"design": DESIGN, "h": 1.95, "n_phi": 3}, ["body", "n_phi"]),
    ({"design": DESIGN, "h": 1.95, "n_phi": 97}, ["body", "n_phi"]),
    ({"design": DESIGN, "h": 1.95, "n_phi": 5.5}, ["body", "n_phi"]),
    ({"design": DESIGN, "h": 1.95, "n_phi": True}, ["body", "n_phi"]),
    ({"design": DESIGN, "h": 0.0, "n_phi": 6}, ["body", "h"]),
    ({"design": DESIGN, "h": -1.0, "n_phi": 6}, ["body", "h"]),
    ({"design": DESIGN, "h": 11.0, "n_phi": 6}, ["body", "h"]),
    ({"design": DESIGN, "h": "1.9", "n_phi": 6}, ["body", "h"]),
    ({"design": DESIGN, "n_phi": 6}, ["body", "h"]),
    ({"design": DESIGN, "h": 1.9, "n_phi": 6, "D": 2.0}, ["body", "D"]),
    ({"design": {"a": 0.2, "alpha": 0.4}, "h": 1.9, "n_phi": 6}, ["body", "design", "a"]),
    ({"design": {**DESIGN, "params": {"m_sc": -1.0}}, "h": 1.9, "n_phi": 6}, ["body", "design", "params", "m_sc"]),
])
def test_slice_errors_name_the_field(client, body, loc):
    r = client.post(URL, json=body)
    assert r.status_code == 422, r.text
    assert r.json()["detail"][0]["loc"] == loc


def test_slice_nan_h_is_refused(client):
    r = client.post(URL, content=b'{"design": {"a": 0.83, "alpha": 0.46}, "h": NaN, "n_phi": 6}',
                    headers={"content-type": "application/json"})
    assert r.status_code == 422


@pytest.mark.parametrize("h, n_phi, loc", [(0.0, 6, ("body", "h")), (float("nan"), 6, ("body", "h")),
                                           (1.9, 3, ("body", "n_phi")), (1.9, 200, ("body", "n_phi"))])
def test_core_value_error_becomes_invalid_input_at_the_field(h, n_phi, loc):
    with pytest.raises(InvalidInput) as e:
        slices.workspace_slice(DESIGN, h, n_phi, MemoryCache(10))
    assert e.value.loc == loc and e.value.message.startswith(loc[-1] + ":")


def test_list_jobs_newest_first(client):
    ids = []
    for a in (0.8, 0.9):
        r = client.post("/api/v1/jobs", json={"kind": "evaluate_batch", "designs": [{"a": a, "alpha": 0.5}],
                                              "resolution": {"n_h": 3, "n_phi": 3}})
        assert r.status_code == 202, r.text
        ids.append(r.json()["id"])
    r = client.get("/api/v1/jobs")
    assert r.status_code == 200
    jobs = r.json()["jobs"]
    listed = [j["id"] for j in jobs]
    assert listed.index(ids[1]) < listed.index(ids[0])
    assert listed == [j["id"] for j in sorted(jobs, key=lambda j: j["created_at"], reverse=True)]
    for j in jobs:
        assert {"id", "kind", "status", "progress", "created_at"} <= set(j)
        assert j["kind"] == "evaluate_batch" and 0 <= j["progress"] <= 1
    one = client.get("/api/v1/jobs", params={"limit": 1}).json()["jobs"]
    assert [j["id"] for j in one] == [ids[1]]


@pytest.mark.parametrize("limit", ["0", "501", "x", "-1", "2.5"])
def test_list_jobs_bad_limit(client, limit):
    r = client.get("/api/v1/jobs", params={"limit": limit})
    assert r.status_code == 422
    assert r.json()["detail"][0]["loc"] == ["query", "limit"]
