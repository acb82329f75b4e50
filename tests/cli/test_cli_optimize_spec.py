"""``rpsp optimize`` with an N-variable job's fields (--variable, --objectives, --spec, --final-resolution,
--job): the same front as the same job posted to POST /api/v1/jobs, and bad fields as exit code 2 with one
line naming the option or field."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from rpsp_api.main import create_app
from rpsp_services import Settings

from tests._support import wait_job

RPSP = shutil.which("rpsp") or str(Path(sys.executable).parent / "rpsp")
SPEC = {"envelope": {"centre": [1.95, 0.0, 0.0, 0.7854], "half_widths": [0.05, 0.04, 0.04, 0.05], "n": 3}}
VARIABLES = {"a": [0.5, 1.0], "alpha": [0.3, 1.2], "s_max": [2.0, 2.6]}
OBJECTIVES = ["inv_volume", "gamma_pt", "margin"]
JOB = {"kind": "optimize", "algorithm": "nsga2", "population": 6, "iterations": 2, "seed": 3,
       "resolution": "coarse", "variables": VARIABLES, "objectives": OBJECTIVES, "spec": SPEC,
       "final_resolution": "coarse"}


def run(*args, timeout=600):
    return subprocess.run([RPSP, *args], capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL)


def _api_result(job: dict) -> dict:
    app = create_app(Settings(redis_url=None, api_token=None, warm_start=False, processes=1))
    try:
        with TestClient(app) as c:
            r = c.post("/api/v1/jobs", json=job)
            assert r.status_code == 202, r.text
            j = wait_job(c, r.json()["id"], timeout=600, poll=0.2)
            assert j["status"] == "succeeded", j
            return c.get(f"/api/v1/jobs/{j['id']}/result").json()
    finally:
        app.state.services.close()


def _front(res: dict) -> list:
    return sorted((tuple(round(v, 12) for v in p["variables"].values()),
                   tuple(round(v, 12) for v in p["objectives"].values()), p["meets_spec"]) for p in res["pareto"])


def test_cli_n_variable_job_equals_the_api_job(tmp_path):
    spec_file = tmp_path / "spec.json"
    spec_file.write_text(json.dumps(SPEC))
    out = tmp_path / "front.json"
    r = run("optimize", "--algorithm", "nsga2", "--population", "6", "--iterations", "2", "--seed", "3",
            "--resolution", "coarse", "--processes", "1", *[f"--variable={k}={lo}:{hi}" for k, (lo, hi) in
                                                             VARIABLES.items()],
            "--objectives", ",".join(OBJECTIVES), "--spec", str(spec_file), "--final-resolution", "coarse",
            "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "re-evaluating the front" in r.stderr
    cli = json.loads(out.read_text())
    assert cli["variable_names"] == list(VARIABLES) and cli["objective_names"] == OBJECTIVES
    assert cli["final_resolution"] == "coarse" and cli["pareto"]
    api = _api_result(JOB)
    assert _front(cli) == _front(api)
    # the same fields from one --job file give the same front
    job_file = tmp_path / "job.json"
    job_file.write_text(json.dumps({k: JOB[k] for k in ("variables", "objectives", "spec", "final_resolution")}))
    out2 = tmp_path / "front2.json"
    r = run("optimize", "--algorithm", "nsga2", "--population", "6", "--iterations", "2", "--seed", "3",
            "--resolution", "coarse", "--processes", "1", "--job", str(job_file), "--out", str(out2))
    assert r.returncode == 0, r.stderr
    assert _front(json.loads(out2.read_text())) == _front(cli)


@pytest.mark.parametrize("args, where", [
    (["--variable", "a=0.5"], "--variable: 'a=0.5' is not NAME=LO:HI"),
    (["--variable", "a=0.4:1.0"], "leave the physical range"),
    (["--variable", "nope=1:2"], "nope"),
    (["--objectives", "inv_volume,wattage"], "wattage"),
    (["--job", "/nonexistent/job.json"], "--job: cannot read"),
])
def test_bad_n_variable_fields_are_one_line(args, where):
    r = run("optimize", "--population", "4", "--iterations", "1", *args, timeout=120)
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert where in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_job_file_with_unknown_field(tmp_path):
    p = tmp_path / "job.json"
    p.write_text(json.dumps({"variables": VARIABLES, "populaton": 5}))
    r = run("optimize", "--job", str(p), timeout=120)
    assert r.returncode == 2 and "--job: unknown field(s) populaton" in r.stderr, r.stderr
