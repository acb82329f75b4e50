"""Helpers shared by the test modules (import as ``from tests._support import assert_close``)."""

from __future__ import annotations

import numpy as np


def assert_close(actual, expected, rtol: float = 1e-12, atol: float = 0.0, what: str = "") -> None:
    """``|actual - expected| <= atol + rtol·|expected|`` elementwise, shapes equal, NaN only where expected has NaN.

    On failure the message names ``what``, the worst element's index, both values and the largest relative
    error, so a failing tolerance test says by how much it failed."""
    a = np.asarray(actual, dtype=float)
    e = np.asarray(expected, dtype=float)
    assert a.shape == e.shape, f"{what}: shape {a.shape} != expected {e.shape}"
    nan_a, nan_e = np.isnan(a), np.isnan(e)
    assert np.array_equal(nan_a, nan_e), f"{what}: NaN pattern differs ({int(nan_a.sum())} vs {int(nan_e.sum())})"
    ok = ~nan_e
    if not ok.any():
        return
    err = np.where(ok, np.abs(a - e), 0.0)
    bound = atol + rtol * np.abs(np.where(ok, e, 0.0))
    bad = err > bound
    if bad.any():
        i = tuple(int(k) for k in np.unravel_index(int(np.argmax(np.where(bad, err - bound, -np.inf))), a.shape))
        scale = np.maximum(np.abs(np.where(ok, e, 0.0)), np.finfo(float).tiny)
        raise AssertionError(
            f"{what or 'values'}: {int(bad.sum())} of {int(ok.sum())} elements outside atol={atol:g} rtol={rtol:g}; "
            f"worst at {i}: {a[i]!r} vs {e[i]!r}; max rel error {float(np.max(err / scale)):.3g}")


def wait_job(client, job_id: str, timeout: float = 120.0, seen: list | None = None, poll: float = 0.05) -> dict:
    """Poll ``GET /api/v1/jobs/{job_id}`` on ``client`` (a TestClient or an httpx client with a base URL) until
    the job is no longer queued or running; returns its record. ``seen`` collects each poll's progress."""
    import time

    deadline = time.monotonic() + timeout
    j: dict = {}
    while time.monotonic() < deadline:
        j = client.get(f"/api/v1/jobs/{job_id}").json()
        if seen is not None:
            seen.append(j["progress"])
        if j["status"] not in ("queued", "running"):
            return j
        time.sleep(poll)
    raise AssertionError(f"job did not finish within {timeout} s: {j}")
