"""The ``rpsp`` console script, run as a subprocess (the installed entry point)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import pytest
from rpsp.model import make_model
from rpsp.objectives import evaluate_design

RPSP = shutil.which("rpsp") or str((__import__("pathlib").Path(sys.executable).parent / "rpsp"))


def run(*args, timeout=120):
    return subprocess.run([RPSP, *args], capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL)


@pytest.mark.parametrize("cmd", ["", "serve", "worker", "explorer", "evaluate", "optimize", "sweep", "openapi",
                                 "reproduce"])
def test_help(cmd):
    r = run(*([cmd] if cmd else []), "--help")
    assert r.returncode == 0 and "usage: rpsp" in r.stdout


def test_evaluate_json_matches_core():
    r = run("evaluate", "--a", "0.83", "--alpha", "0.46", "--resolution", "6x6", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    ref = evaluate_design(make_model(0.83, 0.46), {"n_h": 6, "n_phi": 6})
    assert out["inv_volume"] == pytest.approx(ref.inv_volume, rel=1e-12)


def test_evaluate_bad_input_exit_2():
    r = run("evaluate", "--a", "0.1", "--alpha", "0.46", "--resolution", "6x6")
    assert r.returncode == 2 and "a:" in r.stderr


def test_optimize_with_progress_bar(tmp_path):
    out = tmp_path / "front.json"
    r = run("optimize", "--algorithm", "mopso", "--population", "4", "--iterations", "2", "--seed", "1",
            "--resolution", "6x6", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "mopso" in r.stderr and "100%" in r.stderr  # tqdm on stderr
    res = json.loads(out.read_text())
    assert res["evaluations"] == 12 and isinstance(res["pareto"], list)


def test_sweep(tmp_path):
    """The job's grid, each row the design's own evaluation (mirror pairs alpha <-> pi/2 - alpha included)."""
    from rpsp_services.evaluation import compute_evaluations
    from rpsp_services.job_specs import sweep_designs
    from rpsp_services.results import design_row

    out = tmp_path / "sweep.json"
    r = run("sweep", "--n-a", "2", "--n-alpha", "3", "--resolution", "6x6", "--processes", "2", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "sweep" in r.stderr
    res = json.loads(out.read_text())
    designs = sweep_designs({"kind": "sweep", "n_a": 2, "n_alpha": 3})
    direct = compute_evaluations(designs, {"n_h": 6, "n_phi": 6})
    assert res["grid"] == [design_row({**v, "a": d["a"], "alpha": d["alpha"]}) for d, v in zip(designs, direct)]
    assert (res["n_a"], res["n_alpha"], res["evaluations"]) == (2, 3, 6) and res["hv_ref"] == [200.0, 20.0]


def test_sweep_beyond_the_core_cap_exit_2():
    import os

    env = {**os.environ, "RPSP_MAX_SWEEP_DESIGNS": "50000"}
    r = subprocess.run([RPSP, "sweep", "--n-a", "250", "--n-alpha", "200"], capture_output=True, text=True,
                       timeout=120, stdin=subprocess.DEVNULL, env=env)
    assert r.returncode == 2 and "MAX_SWEEP_DESIGNS = 40000" in r.stderr and "Traceback" not in r.stderr


def test_openapi_prints_the_document():
    r = run("openapi")
    assert r.returncode == 0 and json.loads(r.stdout)["openapi"].startswith("3.")


def test_worker_without_redis_url_exit_2():
    r = run("worker")
    assert r.returncode == 2 and "REDIS_URL" in r.stderr
