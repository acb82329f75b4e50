"""Unit-level pieces of the explorer: the HTTP client's errors, CSV parsing, drawing placement, leg colouring
(the session's state and executor: test_explorer_state.py)."""

from __future__ import annotations

import httpx
import numpy as np
import pytest
import viser.transforms as vtf

from rpsp_explorer.client import ApiClient, ApiError
from rpsp_explorer.drawing import rotation_z_to, segment
from rpsp_explorer.panels.motion import parse_csv
from rpsp_explorer.panels.pose import bad_legs


def mock_client(handler) -> ApiClient:
    c = ApiClient("http://api.test")
    c._http = httpx.Client(base_url="http://api.test", transport=httpx.MockTransport(handler))
    return c


def test_client_reports_422_fields_and_reasons():
    def handler(req):
        return httpx.Response(422, json={"detail": [{"loc": ["body", "design", "a"], "msg": "too small"}]})
    with pytest.raises(ApiError) as exc:
        mock_client(handler).evaluate({"a": 0.1, "alpha": 0.4}, "coarse")
    assert exc.value.status == 422
    assert "design.a: too small" in str(exc.value) and "/api/v1/designs/evaluate" in str(exc.value)


def test_client_unreachable_api_is_a_clear_error():
    with socket_free() as port:
        c = ApiClient(f"http://127.0.0.1:{port}", connect_timeout=0.5)
    with pytest.raises(ApiError, match="cannot reach the API"):
        c.health()


def test_client_optional_job_list_is_none_on_404_and_other_404s_are_errors():
    c = mock_client(lambda req: httpx.Response(404, json={"detail": "Not Found"}))
    assert c.list_jobs() is None
    with pytest.raises(ApiError, match="HTTP 404") as exc:
        c.workspace_slice({"a": 0.8, "alpha": 0.5}, 1.9, 5)  # the API has the endpoint: no fallback
    assert exc.value.status == 404 and "/api/v1/designs/workspace" in str(exc.value)
    with pytest.raises(ApiError, match="HTTP 404"):
        c.job("nope")


def test_client_sends_the_documented_bodies():
    seen = []

    def handler(req):
        seen.append((req.method, req.url.path, req.content))
        return httpx.Response(200, json={"ok": True})
    c = mock_client(handler)
    c.inverse_kinematics({"a": 0.8, "alpha": 0.5}, [[1.9, 0, 0, 0.78]])
    c.inverse_dynamics({"a": 0.8, "alpha": 0.5}, {"kind": "paper"}, 50)
    c.cancel_job("j1")
    c.workspace_slice({"a": 0.8, "alpha": 0.5}, 1.9, 9)
    assert [s[:2] for s in seen] == [("POST", "/api/v1/kinematics/inverse"), ("POST", "/api/v1/dynamics/inverse"),
                                     ("DELETE", "/api/v1/jobs/j1"), ("POST", "/api/v1/designs/workspace")]
    assert b'"h":1.9,"n_phi":9' in seen[3][2].replace(b" ", b"")
    assert b'"poses":[[1.9,0.0,0.0,0.78]]' in seen[0][2].replace(b" ", b"")


def test_parse_csv_with_and_without_header():
    t, q = parse_csv(b"t,h,phi_x,phi_y,phi_z\n0,1.9,0,0,0.78\n1,1.95,0.01,0,0.78\n2,2.0,0,0,0.78\n3,1.9,0,0,0.7\n")
    assert t.tolist() == [0, 1, 2, 3] and q.shape == (4, 4)
    t, q = parse_csv(b"0;1.9;0;0;0\n1;1.9;0;0;0\n2;1.9;0;0;0\n3;1.9;0;0;0\n")
    assert q.shape == (4, 4)
    with pytest.raises(ValueError, match="5 columns"):
        parse_csv(b"0,1\n1,2\n2,3\n3,4\n")


@pytest.mark.parametrize("d", [[0, 0, 1], [0, 0, -1], [1, 0, 0], [0.3, -0.4, 0.8]])
def test_rotation_takes_z_onto_the_direction(d):
    d = np.asarray(d, float) / np.linalg.norm(d)
    R = vtf.SO3(rotation_z_to(d)).as_matrix()
    np.testing.assert_allclose(R[:, 2], d, atol=1e-12)


def test_segment_midpoint_and_length():
    mid, length, wxyz = segment([0, 0, 0], [0, 3, 4])
    np.testing.assert_allclose(mid, [0, 1.5, 2])
    assert length == pytest.approx(5)


def test_bad_legs_from_api_numbers():
    class M:
        s_min, s_max, b_min, b_max = 1.8, 2.2, 0.0, 1.1
    ok = {"strokes": [2.0] * 4, "slider_offsets": [0.9] * 4, "feasible": True}
    assert bad_legs(ok, M) == [False] * 4
    one = dict(ok, strokes=[2.0, 2.3, 2.0, 2.0], feasible=False)
    assert bad_legs(one, M) == [False, True, False, False]
    undefined = dict(ok, slider_offsets=[0.9, None, 0.9, 0.9], feasible=False)
    assert bad_legs(undefined, M)[1]
    tilt = dict(ok, feasible=False)  # a pose-wide violation: all four
    assert bad_legs(tilt, M) == [True] * 4


class socket_free:
    def __enter__(self):
        import socket
        self.s = socket.socket()
        self.s.bind(("127.0.0.1", 0))
        return self.s.getsockname()[1]

    def __exit__(self, *exc):
        self.s.close()
