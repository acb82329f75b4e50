"""A small synchronous HTTP client of the rpsp REST API (contract: openapi/openapi.json;
service: docs/service.md).

Every call has a timeout; every failure (connection refused, timeout, non-2xx answer, a body that is not
JSON) raises :class:`ApiError` with a message an engineer can read in the explorer's panel: the method, the
path, the HTTP status and the server's ``detail`` (for a 422, each field and its reason).
"""

from __future__ import annotations

from typing import Any, Sequence

import httpx

#: Default timeouts (s): connecting, and waiting for an answer. Evaluations and dynamics can take seconds.
CONNECT_TIMEOUT = 3.0
READ_TIMEOUT = 60.0


class ApiError(RuntimeError):
    """A request to the API failed. ``status`` is the HTTP status (None when no answer came)."""

    def __init__(self, message: str, status: int | None = None, detail: Any = None):
        super().__init__(message)
        self.status = status
        self.detail = detail


def _format_detail(detail: Any) -> str:
    if isinstance(detail, list):  # pydantic's 422 list
        parts = []
        for item in detail:
            if isinstance(item, dict):
                loc = ".".join(str(x) for x in item.get("loc", ()) if x != "body")
                parts.append(f"{loc}: {item.get('msg', item)}" if loc else str(item.get("msg", item)))
            else:
                parts.append(str(item))
        return "; ".join(parts)
    return str(detail)


#: A job's statuses from which it does not move on.
TERMINAL = ("succeeded", "failed", "cancelled")


def design(a: float, alpha: float, preset: str = "default", params: dict | None = None) -> dict:
    """The API's design object."""
    out: dict[str, Any] = {"a": float(a), "alpha": float(alpha), "preset": preset}
    if params:
        out["params"] = dict(params)
    return out


class ApiClient:
    """Client of one API server, e.g. ``ApiClient("http://127.0.0.1:8000")``. Thread-safe (httpx.Client)."""

    def __init__(self, base_url: str, timeout: float = READ_TIMEOUT, connect_timeout: float = CONNECT_TIMEOUT,
                 headers: dict[str, str] | None = None):
        self.base_url = base_url.rstrip("/")
        self._http = httpx.Client(base_url=self.base_url, headers=headers,
                                  timeout=httpx.Timeout(timeout, connect=connect_timeout))

    def close(self) -> None:
        self._http.close()

    def __enter__(self) -> "ApiClient":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ---- plumbing ------------------------------------------------------------------------------
    def _request(self, method: str, path: str, json: Any = None, timeout: float | None = None) -> Any:
        kwargs: dict[str, Any] = {}
        if json is not None:
            kwargs["json"] = json
        if timeout is not None:
            kwargs["timeout"] = httpx.Timeout(timeout, connect=CONNECT_TIMEOUT)
        try:
            resp = self._http.request(method, path, **kwargs)
        except httpx.TimeoutException as exc:
            raise ApiError(f"{method} {path}: no answer from {self.base_url} in time ({type(exc).__name__})") from exc
        except httpx.HTTPError as exc:
            raise ApiError(f"{method} {path}: cannot reach the API at {self.base_url} ({exc})") from exc
        try:
            body = resp.json()
        except ValueError:
            body = None
        if resp.status_code >= 400:
            detail = body.get("detail") if isinstance(body, dict) else resp.text[:300]
            raise ApiError(f"{method} {path}: HTTP {resp.status_code}: {_format_detail(detail)}",
                           status=resp.status_code, detail=detail)
        if body is None:
            raise ApiError(f"{method} {path}: HTTP {resp.status_code} with a body that is not JSON",
                           status=resp.status_code)
        return body

    # ---- endpoints -----------------------------------------------------------------------------
    def health(self) -> dict:
        return self._request("GET", "/health", timeout=5.0)

    def inverse_kinematics(self, design_: dict, poses: Sequence[Sequence[float]]) -> dict:
        """``{strokes, slider_offsets, kci, feasible, violations}`` per pose."""
        return self._request("POST", "/api/v1/kinematics/inverse",
                             {"design": design_, "poses": [[float(x) for x in p] for p in poses]})

    def inverse_dynamics(self, design_: dict, trajectory: dict, n_samples: int = 200) -> dict:
        """``trajectory`` is ``{"kind": "paper"}`` or ``{"kind": "samples", "t": [...], "q": [[4]...]}``."""
        return self._request("POST", "/api/v1/dynamics/inverse",
                             {"design": design_, "trajectory": trajectory, "n_samples": int(n_samples)})

    def evaluate(self, design_: dict, resolution: str | dict = "coarse") -> dict:
        return self._request("POST", "/api/v1/designs/evaluate", {"design": design_, "resolution": resolution})

    def workspace_slice(self, design_: dict, h: float, n_phi: int) -> dict:
        """Feasible orientations at heave ``h`` (m) with their λ_pt, ``n_phi`` cells per angle."""
        return self._request("POST", "/api/v1/designs/workspace",
                             {"design": design_, "h": float(h), "n_phi": int(n_phi)})

    def check_design(self, design_: dict, spec: dict) -> dict:
        """POST /designs/check: ``{meets_spec, reasons, envelope, duty_cycles, ...}`` of a design against a
        spec (envelope, duty cycles, limits; docs/specs.md)."""
        return self._request("POST", "/api/v1/designs/check", {"design": design_, "spec": spec})

    def parameters(self) -> dict:
        """GET /designs/parameters: every model parameter's unit and description, and the presets' values."""
        return self._request("GET", "/api/v1/designs/parameters", timeout=10.0)

    def openapi(self) -> dict:
        """The API's OpenAPI document (its design space: the N-variable jobs' variables and objectives)."""
        return self._request("GET", "/openapi.json", timeout=10.0)

    def submit_job(self, spec: dict) -> dict:
        """POST /api/v1/jobs → ``{id, status_url, ...}``."""
        return self._request("POST", "/api/v1/jobs", spec)

    def job(self, job_id: str) -> dict:
        return self._request("GET", f"/api/v1/jobs/{job_id}", timeout=10.0)

    def job_result(self, job_id: str) -> dict:
        """A finished job's result without its rows (front, hypervolume, ...; ``rows`` says how many rows a
        sweep or batch has: read them with :meth:`job_rows`), so a 40,000-design sweep is not fetched whole."""
        return self._request("GET", f"/api/v1/jobs/{job_id}/result?rows=false")

    def job_rows(self, job_id: str, page: int = 1000, columns: bool = False):
        """A finished sweep's grid or batch's results, one window of ``page`` rows at a time (a generator of
        lists of rows, or of ``{field: [values]}`` with ``columns=True``)."""
        offset: int | None = 0
        while offset is not None:
            b = self._request("GET", f"/api/v1/jobs/{job_id}/rows?offset={offset}&limit={int(page)}"
                                     f"&format={'columns' if columns else 'rows'}")
            yield b["columns"] if columns else b["rows"]
            offset = b["next_offset"]

    def cancel_job(self, job_id: str) -> dict:
        return self._request("DELETE", f"/api/v1/jobs/{job_id}", timeout=10.0)

    def list_jobs(self) -> list[dict] | None:
        """GET /api/v1/jobs if the API lists jobs (``None`` when it does not)."""
        try:
            body = self._request("GET", "/api/v1/jobs", timeout=10.0)
        except ApiError as exc:
            if exc.status in (404, 405):
                return None
            raise
        if isinstance(body, dict):
            body = body.get("jobs", body.get("items"))
        return body if isinstance(body, list) else None
