"""`rpsp result JOB_ID`: a finished job's rows from a running API (uvicorn, embedded mode), read page by
page, as CSV, JSON lines or the summary; equal to the API's whole result."""

from __future__ import annotations

import csv
import io
import json
import os
import socket
import subprocess
import sys
import time

import httpx
import pytest

RES = {"n_h": 6, "n_phi": 6}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def api(tmp_path_factory):
    port = _free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("RPSP_") and k != "REDIS_URL"}
    env.update(RPSP_WARM_START="false", RPSP_PROCESSES="1")
    log = tmp_path_factory.mktemp("api") / "api.log"
    p = subprocess.Popen([sys.executable, "-m", "uvicorn", "--factory", "rpsp_api.main:create_app", "--host",
                          "127.0.0.1", "--port", str(port), "--log-level", "warning"], env=env,
                         stdout=open(log, "wb"), stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}"
    try:
        for _ in range(600):
            try:
                if httpx.get(url + "/health", timeout=1).status_code == 200:
                    break
            except httpx.HTTPError:
                time.sleep(0.1)
        else:
            raise RuntimeError(log.read_text())
        r = httpx.post(url + "/api/v1/jobs", json={"kind": "sweep", "n_a": 3, "n_alpha": 4, "resolution": RES})
        assert r.status_code == 202, r.text
        jid = r.json()["id"]
        for _ in range(1200):
            if httpx.get(f"{url}/api/v1/jobs/{jid}").json()["status"] == "succeeded":
                break
            time.sleep(0.1)
        yield url, jid
    finally:
        p.terminate()
        p.wait(20)


def _rpsp(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "rpsp_cli.cli", *args], capture_output=True, text=True,
                          timeout=120, stdin=subprocess.DEVNULL)


def test_rows_as_csv_jsonl_and_summary(api, tmp_path):
    url, jid = api
    whole = httpx.get(f"{url}/api/v1/jobs/{jid}/result").json()
    p = _rpsp("result", jid, "--api-url", url, "--page", "5", "--format", "jsonl")
    assert p.returncode == 0, p.stderr
    assert [json.loads(line) for line in p.stdout.splitlines()] == whole["grid"]
    assert "12 rows" in p.stderr
    out = tmp_path / "grid.csv"
    p = _rpsp("result", jid, "--api-url", url, "--page", "7", "--out", str(out))
    assert p.returncode == 0, p.stderr
    rows = list(csv.DictReader(io.StringIO(out.read_text())))
    assert len(rows) == 12
    assert [float(r["a"]) for r in rows] == [g["a"] for g in whole["grid"]]
    assert [float(r["inv_volume"]) if r["inv_volume"] else None for r in rows] == \
        [g["inv_volume"] for g in whole["grid"]]
    p = _rpsp("result", jid, "--api-url", url, "--format", "summary")
    assert p.returncode == 0, p.stderr
    summary = json.loads(p.stdout)
    assert summary["pareto"] == whole["pareto"] and summary.get("grid") is None
    assert summary["rows"]["total"] == 12


def test_unknown_job_is_a_usage_error(api):
    url, _ = api
    p = _rpsp("result", "no-such-job", "--api-url", url)
    assert p.returncode == 2 and "404" in p.stderr and "Traceback" not in p.stderr
