"""The array routes' fast path (rpsp_api.fastpath): the same answers as FastAPI's own request pipeline and as
the response validation it skips, for valid and invalid bodies; the bearer token; no thread hop and no
garbage collection for a 100-pose request."""

from __future__ import annotations

import gc
import json
import threading

import numpy as np
import pytest
from fastapi.testclient import TestClient
from pydantic import TypeAdapter
from rpsp_api import fastpath
from rpsp_api.main import create_app
from rpsp_api.schemas import InverseDynamicsResponse, InverseKinematicsResponse
from rpsp_services import mechanics
from starlette.requests import Request

from .conftest import make_settings

DESIGN = {"a": 0.83, "alpha": 0.46}
POSES = [[1.9, 0.0, 0.0, 0.0], [2.0, 0.05, -0.03, 0.1], [1.0, 0.0, 0.0, 0.0]]
KIN = "/api/v1/kinematics/inverse"
DYN = "/api/v1/dynamics/inverse"
SAMPLES = {"kind": "samples", "t": [0, 1, 2, 3], "q": [[1.9, 0, 0, 0], [1.92, 0.01, 0, 0], [1.95, 0.02, 0.01, 0],
                                                      [1.9, 0, 0, 0]]}


def _old_bytes(model, data: dict) -> bytes:
    """What FastAPI's response validation and encoding made of the JSON-ready lists before the fast path."""
    ta = TypeAdapter(model)
    return ta.dump_json(ta.validate_python(data))


def _both(app, client, path: str, content: str | bytes, headers: dict | None = None):
    headers = {"content-type": "application/json", **(headers or {})}
    app.state.fast_path = True
    fast = client.post(path, content=content, headers=headers)
    app.state.fast_path = False
    try:
        standard = client.post(path, content=content, headers=headers)
    finally:
        app.state.fast_path = True
    return fast, standard


BODIES = [
    # accepted
    (KIN, {"design": DESIGN, "poses": POSES}),
    (KIN, '{"design": {"a": 1, "alpha": 0}, "poses": [[2, 0, 0, 0]]}'),
    (KIN, {"design": {**DESIGN, "preset": "paper", "params": {"I_sc": [1, 2, 2], "m_sc": 14}}, "poses": POSES}),
    (KIN, {"design": {**DESIGN, "params": {"I_sc": [[1, 0, 0], [0, 2, 0], [0, 0, 2]]}}, "poses": POSES}),
    (KIN, '{"design": {"a": 0.83, "alpha": 0.4, "alpha": 0.46}, "poses": [[1.9, -0.0, 2.2250738585072011e-308, '
          '0.1000000000000000055511151231257827]]}'),
    (DYN, {"design": DESIGN, "trajectory": {"kind": "paper"}, "n_samples": 21}),
    (DYN, {"design": DESIGN, "trajectory": {"kind": "paper"}, "n_samples": 21.0}),
    (DYN, {"design": DESIGN, "trajectory": {"kind": "paper"}}),  # n_samples defaults, capped by the limit
    (DYN, {"design": DESIGN, "trajectory": SAMPLES, "n_samples": 12}),
    # refused by the JSON validator: FastAPI's own 422 (or 400)
    (KIN, {"design": DESIGN, "poses": [[1.9, 0.0, 0.0]]}),
    (KIN, {"design": DESIGN, "poses": [["1.9", 0.0, 0.0, 0.0]]}),
    (KIN, {"design": DESIGN, "poses": [[True, 0.0, 0.0, 0.0]]}),
    (KIN, '{"design": {"a": 0.83, "alpha": 0.46}, "poses": [[NaN, 0.0, 0.0, 0.0]]}'),
    (KIN, '{"design": {"a": 0.83, "alpha": 0.46}, "poses": [[1e400, 0.0, 0.0, 0.0]]}'),
    (KIN, {"design": DESIGN, "poses": [[1.9, 0.0, 2.0, 0.0]]}),
    (KIN, {"design": DESIGN, "poses": []}),
    (KIN, {"design": DESIGN, "poses": {"0": [1.9, 0, 0, 0]}}),
    (KIN, {"design": DESIGN, "poses": POSES, "extra": 1}),
    (KIN, {"design": {**DESIGN, "params": {"kci_min": 10**30}}, "poses": POSES}),
    (KIN, '{"design": {"a": 0.83, "alpha": 0.46}, "poses": [[1.9, 0, 0, 0]'),
    (KIN, ""),
    (KIN, "\ufeff" + json.dumps({"design": DESIGN, "poses": POSES})),
    (KIN, "null"),
    (DYN, {"design": DESIGN, "trajectory": {"kind": "paper"}, "n_samples": 21.5}),
    (DYN, {"design": DESIGN, "trajectory": {"kind": "paper"}, "n_samples": "21"}),
    (DYN, {"design": DESIGN, "trajectory": {"kind": "samples", "t": [0, 1, 2, 2], "q": SAMPLES["q"]}}),
    (DYN, {"design": DESIGN, "trajectory": {"kind": "circle"}}),
    # accepted by the validator, refused by the endpoint (limits, the core): the same handlers either way
    (KIN, {"design": DESIGN, "poses": [[1.9, 0.0, 0.0, 0.0]] * 501}),  # max_poses = 500 in the tests
    (DYN, {"design": DESIGN, "trajectory": {"kind": "paper"}, "n_samples": 401}),  # max_trajectory_samples
    (KIN, {"design": {**DESIGN, "params": {"s_min": 2.5}}, "poses": POSES}),  # s_min >= s_max: the core
]


@pytest.fixture(scope="module")
def app_client():
    app = create_app(make_settings())
    with TestClient(app, raise_server_exceptions=False) as c:
        yield app, c
    app.state.services.close()


@pytest.mark.parametrize("path, body", BODIES)
def test_fast_path_answers_as_fastapi_does(app_client, path, body, monkeypatch):
    app, client = app_client
    content = body if isinstance(body, str) else json.dumps(body)
    parsed = []  # FastAPI's pipeline parses the body with Request.json; the fast path does not
    real_json = Request.json

    async def counting_json(self):
        parsed.append(self.url.path)
        return await real_json(self)

    monkeypatch.setattr(Request, "json", counting_json)
    fast, standard = _both(app, client, path, content)
    assert fast.status_code == standard.status_code and fast.status_code < 500, fast.text
    assert fast.content == standard.content
    assert fast.headers["content-type"] == standard.headers["content-type"]
    if fast.status_code == 200 and not content.startswith("\ufeff"):  # a BOM: json.loads takes it, jiter not
        assert parsed == [path]  # only the standard run: the fast path answered the first


def test_other_content_types_and_the_bearer_token_take_fastapis_path():
    app = create_app(make_settings(api_token="s3cret"))
    body = json.dumps({"design": DESIGN, "poses": POSES})
    with TestClient(app) as client:
        for headers, status in [({}, 401), ({"authorization": "Bearer wrong"}, 401),
                                ({"authorization": "Basic s3cret"}, 401), ({"authorization": "Bearer s3cret"}, 200),
                                ({"authorization": "bearer s3cret"}, 200),
                                ({"authorization": "Bearer s3cret", "content-type": "text/plain"}, 422),
                                ({"authorization": "Bearer s3cret", "content-type": "application/vnd.x+json"}, 200)]:
            fast, standard = _both(app, client, KIN, body, headers)
            assert fast.status_code == standard.status_code == status, headers
            assert fast.content == standard.content
    app.state.services.close()


def test_answers_are_the_bytes_of_the_validated_response(app_client):
    """Byte for byte what FastAPI's response validation and pydantic's encoder gave (fields, order, numbers,
    nulls for NaN/inf), including singular and infeasible poses, and a paper-preset design whose inverse
    dynamics has non-finite samples."""
    _, client = app_client
    rng = np.random.default_rng(0)
    poses = np.column_stack([rng.uniform(0.5, 3, 300), rng.uniform(-1, 1, 300), rng.uniform(-1.5, 1.5, 300),
                             rng.uniform(-3, 3, 300)]).tolist()
    nulls = 0
    for design in [DESIGN, {"a": 0.96, "alpha": 0.69}, {"a": 0.5, "alpha": 0.0, "preset": "paper"}]:
        r = client.post(KIN, json={"design": design, "poses": poses})
        assert r.status_code == 200
        assert r.content == _old_bytes(InverseKinematicsResponse, mechanics.inverse_kinematics(design, poses))
        for n in (4, 201):
            r = client.post(DYN, json={"design": design, "trajectory": {"kind": "paper"}, "n_samples": n})
            assert r.status_code == 200
            assert r.content == _old_bytes(InverseDynamicsResponse,
                                           mechanics.inverse_dynamics(design, {"kind": "paper"}, n))
            nulls += r.content.count(b"null")
        InverseKinematicsResponse.model_validate_json(client.post(KIN, json={"design": design, "poses": poses}).content)
    assert nulls > 100  # the paper-preset design crosses singular poses: NaN forces answered as null


def test_json_response_fills_defaults_and_refuses_undeclared_fields():
    out = mechanics.inverse_dynamics_arrays(DESIGN, {"kind": "paper"}, 11)
    out.pop("force_max_abs_reason", None)
    body = json.loads(fastpath.json_response(InverseDynamicsResponse, out).body)
    assert list(body) == list(InverseDynamicsResponse.model_fields) and body["force_max_abs_reason"] is None
    with pytest.raises(KeyError, match="undeclared"):
        fastpath.json_response(InverseDynamicsResponse, {**out, "bogus": 1})
    del out["forces"]
    with pytest.raises(KeyError, match="forces"):
        fastpath.json_response(InverseDynamicsResponse, out)


def test_small_kinematics_runs_on_the_event_loop_without_collections(app_client, monkeypatch):
    """100 poses: computed on the event loop's thread (no thread-pool hop) and answered without setting off
    the garbage collector (the lists FastAPI built for it did, and a full collection every few hundred
    requests made the one-client p99); 201 poses and the dynamics go to the thread pool."""
    app, client = app_client
    seen = []
    real = mechanics.inverse_kinematics_arrays

    def spy(design, poses):
        seen.append(threading.current_thread().name)
        return real(design, poses)

    monkeypatch.setattr(mechanics, "inverse_kinematics_arrays", spy)
    poses = np.column_stack([np.linspace(1.85, 2.05, 100), np.linspace(-0.1, 0.1, 100),
                             np.linspace(0.05, -0.05, 100), np.linspace(-0.2, 0.2, 100)]).tolist()
    body = json.dumps({"design": DESIGN, "poses": poses})
    for _ in range(3):
        client.post(KIN, content=body, headers={"content-type": "application/json"})
    gc.collect()
    before = [g["collections"] for g in gc.get_stats()]
    for _ in range(50):
        assert client.post(KIN, content=body, headers={"content-type": "application/json"}).status_code == 200
    collections = [g["collections"] - b for g, b in zip(gc.get_stats(), before)]
    # TestClient's own per-request objects may trip a young collection; a 100-pose request does not need one
    assert collections[2] == 0 and collections[0] <= 10, collections
    assert len(set(seen)) == 1
    client.post(KIN, json={"design": DESIGN, "poses": poses * 3})  # 300 > INLINE_POSES: the thread pool
    assert seen[-1] != seen[0]
