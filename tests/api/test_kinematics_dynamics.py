"""Embedded-mode API: health, kinematics, dynamics and every client-error path (no 5xx)."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from fastapi.testclient import TestClient
from rpsp.dynamics import inverse_dynamics
from rpsp.kinematics import evaluate_constraints, inverse_kinematics
from rpsp.model import make_model
from rpsp.trajectory import paper_trajectory
from rpsp_api.main import create_app

from tests._support import assert_close

from .conftest import make_settings

DESIGN = {"a": 0.83, "alpha": 0.46}
POSES = [[1.9, 0.0, 0.0, 0.0], [2.0, 0.05, -0.03, 0.1], [1.7, 0.2, 0.1, -0.2]]


def test_health(client):
    r = client.get("/health")
    assert r.status_code == 200
    assert r.json()["status"] == "ok" and r.json()["cache"] == "memory" and r.json()["executor"] == "inprocess"


def test_inverse_kinematics_matches_core(client):
    r = client.post("/api/v1/kinematics/inverse", json={"design": DESIGN, "poses": POSES})
    assert r.status_code == 200, r.text
    body = r.json()
    kin = inverse_kinematics(make_model(0.83, 0.46), np.array(POSES))
    np.testing.assert_allclose(body["strokes"], kin.strokes, rtol=1e-12)
    assert len(body["kci"]) == len(body["feasible"]) == len(body["violations"]) == 3
    assert all(isinstance(v, list) for v in body["violations"])


def test_inverse_dynamics_matches_core(client):
    r = client.post("/api/v1/dynamics/inverse", json={"design": DESIGN, "trajectory": {"kind": "paper"},
                                                      "n_samples": 51})
    assert r.status_code == 200, r.text
    body = r.json()
    ref = inverse_dynamics(make_model(0.83, 0.46), paper_trajectory(), n_samples=51)
    np.testing.assert_allclose(body["power_total"], ref.power_total, rtol=1e-10)
    assert body["power_max"] == pytest.approx(ref.power_max)
    assert set(body["violations"]) == set(ref.violations)  # eq. 98 leaves the paper's limits: reported


def test_singular_instant_reported(client):
    r = client.post("/api/v1/dynamics/inverse", json={"design": {"a": 0.96, "alpha": 0.69},
                                                      "trajectory": {"kind": "paper"}, "n_samples": 201})
    assert r.status_code == 200
    assert any(abs(t - 0.5594) < 1e-3 for t in r.json()["singular_times"])


def test_sampled_trajectory_and_forward(client):
    t = np.linspace(0, 1, 8)
    traj = paper_trajectory()
    q = traj(t)[0]
    body = {"design": DESIGN, "trajectory": {"kind": "samples", "t": t.tolist(), "q": q.tolist()}, "n_samples": 20}
    r = client.post("/api/v1/dynamics/inverse", json=body)
    assert r.status_code == 200 and len(r.json()["forces"]) == 20
    r = client.post("/api/v1/dynamics/forward", json={**body, "t_end": 0.3})
    assert r.status_code == 200, r.text
    assert r.json()["max_deviation"] < 1e-3 and len(r.json()["q"]) == len(r.json()["q_reference"]) == 20


@pytest.mark.parametrize("payload, loc", [
    ({"design": {"a": float("nan"), "alpha": 0.4}, "poses": POSES}, ["body", "design", "a"]),
    ({"design": {"a": 0.2, "alpha": 0.4}, "poses": POSES}, ["body", "design", "a"]),
    ({"design": {"a": 0.8, "alpha": 2.0}, "poses": POSES}, ["body", "design", "alpha"]),
    ({"design": {**DESIGN, "params": {"m_sc": -3.0}}, "poses": POSES}, ["body", "design", "params", "m_sc"]),
    ({"design": {**DESIGN, "params": {"I_sc": [1.0, 1.0, 5.0]}}, "poses": POSES},
     ["body", "design", "params", "I_sc"]),
    ({"design": {**DESIGN, "params": {"s_min": 2.5}}, "poses": POSES}, ["body", "design", "params", "s_min"]),
    ({"design": {**DESIGN, "params": {"bogus": 1.0}}, "poses": POSES}, ["body", "design", "params", "bogus"]),
    ({"design": {**DESIGN, "colour": "red"}, "poses": POSES}, ["body", "design", "colour"]),
    ({"design": DESIGN, "poses": [[1.9, 0, 0]]}, ["body", "poses", 0]),
    ({"design": DESIGN, "poses": [[1.9, 0, 0, float("inf")]]}, ["body", "poses", 0, 3]),
    ({"design": DESIGN, "poses": []}, ["body", "poses"]),
    ({"design": DESIGN, "poses": [[1.9, 0, 0, 0]] * 501}, ["body", "poses"]),
])
def test_kinematics_client_errors_are_422_naming_the_field(client, payload, loc):
    raw = json.dumps(payload)  # json.dumps writes NaN/Infinity literals, as a careless client would
    r = client.post("/api/v1/kinematics/inverse", content=raw, headers={"content-type": "application/json"})
    assert r.status_code == 422, r.text
    locs = [d["loc"][: len(loc)] for d in r.json()["detail"]]
    assert loc in locs, r.json()


def test_limit_error_names_the_limit(client):
    r = client.post("/api/v1/kinematics/inverse", json={"design": DESIGN, "poses": [[1.9, 0, 0, 0]] * 501})
    assert r.status_code == 422 and "max_poses" in r.json()["detail"][0]["msg"]
    r = client.post("/api/v1/dynamics/inverse", json={"design": DESIGN, "trajectory": {"kind": "paper"},
                                                      "n_samples": 10_000})
    assert r.status_code == 422 and "max_trajectory_samples" in r.json()["detail"][0]["msg"]
    r = client.post("/api/v1/dynamics/forward", json={"design": DESIGN, "trajectory": {"kind": "paper"},
                                                      "t_end": 5.0})
    assert r.status_code == 422 and "max_t_end" in r.json()["detail"][0]["msg"]


@pytest.mark.parametrize("traj", [
    {"kind": "samples", "t": [0, 1, 1, 2], "q": [[1.9, 0, 0, 0]] * 4},
    {"kind": "samples", "t": [0, 1, 2, 3], "q": [[1.9, 0, 0, 0]] * 3},
    {"kind": "helix"},
    {"kind": "paper", "extra": 1},
])
def test_bad_trajectories(client, traj):
    r = client.post("/api/v1/dynamics/inverse", json={"design": DESIGN, "trajectory": traj})
    assert r.status_code == 422, r.text


@pytest.mark.parametrize("body", [b"{not json", b"", b"[1, 2", b"\xff\xfe", b"null", b"[]", b'"text"'])
def test_malformed_bodies(client, body):
    r = client.post("/api/v1/kinematics/inverse", content=body, headers={"content-type": "application/json"})
    assert r.status_code in (400, 422), (body, r.status_code, r.text)


def test_body_too_large_is_413(client):
    big = json.dumps({"design": DESIGN, "poses": [[1.9, 0.0, 0.0, 0.0]] * 20_000})
    r = client.post("/api/v1/kinematics/inverse", content=big, headers={"content-type": "application/json"})
    assert r.status_code == 413 and "max_body_bytes" in r.json()["detail"]

    def gen():  # chunked upload with no Content-Length
        for _ in range(30):
            yield b" " * 10_000

    r = client.post("/api/v1/kinematics/inverse", content=gen(), headers={"content-type": "application/json"})
    assert r.status_code == 413


def test_bearer_token_and_cors():
    app = create_app(make_settings(api_token="s3cret", cors_origins="http://127.0.0.1:8080"))
    with TestClient(app) as c:
        assert c.get("/health").status_code == 200  # health stays open
        body = {"design": DESIGN, "poses": POSES[:1]}
        r = c.post("/api/v1/kinematics/inverse", json=body)
        assert r.status_code == 401 and r.headers["www-authenticate"] == "Bearer"
        assert c.post("/api/v1/kinematics/inverse", json=body, headers={"Authorization": "Bearer nope"}).status_code == 401
        assert c.post("/api/v1/kinematics/inverse", json=body,
                      headers={"Authorization": "Bearer s3cret"}).status_code == 200
        r = c.options("/api/v1/kinematics/inverse", headers={"Origin": "http://127.0.0.1:8080",
                                                              "Access-Control-Request-Method": "POST"})
        assert r.headers.get("access-control-allow-origin") == "http://127.0.0.1:8080"
    app.state.services.close()


def test_kinematics_at_the_pose_cap_matches_core(client):
    # speed is measured by benchmarks/bench_api.py; here the largest allowed batch (max_poses = 500) is answered
    # in full and pose by pose equal to the core
    poses = np.column_stack([np.linspace(1.5, 2.1, 500), np.zeros((500, 3))]).tolist()
    r = client.post("/api/v1/kinematics/inverse", json={"design": DESIGN, "poses": poses})
    assert r.status_code == 200 and len(r.json()["strokes"]) == 500
    model, q = make_model(0.83, 0.46), np.array(poses)
    kin = inverse_kinematics(model, q)
    assert_close(r.json()["strokes"], kin.strokes, rtol=1e-12, what="strokes")
    con = evaluate_constraints(model, q, kin=kin, with_kci=True)
    assert r.json()["feasible"] == [bool(v) for v in con.feasible]
    assert r.json()["violations"] == [list(con.names(i)) for i in range(500)]


def test_forward_simulation_has_a_wall_time_budget():
    app = create_app(make_settings(max_forward_wall_s=0.001))
    with TestClient(app) as c:
        t0 = time.perf_counter()
        r = c.post("/api/v1/dynamics/forward", json={"design": DESIGN, "trajectory": {"kind": "paper"},
                                                     "t_end": 0.5, "n_samples": 20})
        assert time.perf_counter() - t0 < 2.0
        # out of budget: an answer saying so, with the samples reached (a valid request is not a 422)
        body = r.json()
        assert r.status_code == 200 and body["success"] is False and "max_forward_wall_s" in body["reason"]
        assert len(body["t"]) < 20
    app.state.services.close()


# ---- audit regressions: singular poses in the dynamics routes -----------------------------------------
def test_forward_from_a_singular_start_answers_at_once_with_the_reason():
    """The forces are NaN at t0 (untilted pose of alpha = pi/4): the route used to block for the whole wall
    budget and then answer a 422 blaming t_end."""
    t = np.linspace(0.0, 1.0, 8)
    q = np.column_stack([1.9 + 0.05 * t, 0.1 * t, 0.05 * t, 0.0 * t])
    body = {"design": {"a": 0.5, "alpha": float(np.pi / 4), "params": {"kci_min": 0.0}},
            "trajectory": {"kind": "samples", "t": t.tolist(), "q": q.tolist()}, "t_end": 0.5, "n_samples": 20}
    app = create_app(make_settings(max_forward_wall_s=20.0))
    with TestClient(app) as c:
        t0 = time.perf_counter()
        r = c.post("/api/v1/dynamics/forward", json=body)
        wall = time.perf_counter() - t0
    app.state.services.close()
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["success"] is False and "non-finite forces" in out["reason"] and "t = 0 s" in out["reason"]
    assert out["t"] == [0.0] and out["force_peak"] is None
    assert wall < 5.0


def test_forward_through_a_singularity_carries_instants_peak_and_warning():
    app = create_app(make_settings(max_t_end=1.2))
    with TestClient(app) as c:
        r = c.post("/api/v1/dynamics/forward", json={"design": {"a": 0.96, "alpha": 0.69},
                                                     "trajectory": {"kind": "paper"}, "t_end": 1.2,
                                                     "n_samples": 20})
    app.state.services.close()
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["success"] is True and out["reason"] is None
    assert len(out["singular_times"]) == 1 and abs(out["singular_times"][0] - 0.5594) < 1e-4
    assert out["force_peak"] > 1e6 and abs(out["force_peak_t"] - 0.5594) < 1e-3
    assert "not physically meaningful" in out["warning"]


def test_inverse_singular_throughout_reports_no_maximum_and_no_noise_instants(client):
    t = np.linspace(0.0, 1.0, 10)
    q = np.column_stack([1.9 + 0.05 * t, 0 * t, 0 * t, 0.3 * t])
    r = client.post("/api/v1/dynamics/inverse", json={"design": {"a": 0.7, "alpha": float(np.pi / 4)},
                                                      "trajectory": {"kind": "samples", "t": t.tolist(),
                                                                     "q": q.tolist()}, "n_samples": 101})
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["force_max_abs"] is None and "near-singular" in out["force_max_abs_reason"]
    assert out["singular_times"] == [] and out["singular_intervals"] == [[0.0, 1.0]]
    # a regular design: a number and no reason
    r = client.post("/api/v1/dynamics/inverse", json={"design": DESIGN, "trajectory": {"kind": "paper"},
                                                      "n_samples": 51})
    assert r.json()["force_max_abs"] > 0 and r.json()["force_max_abs_reason"] is None
