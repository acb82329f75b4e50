"""A client generated from the committed openapi/openapi.json by openapi-python-client (a dev dependency), with
no hand edits, runs the README's request flow against the real app using typed attributes only: no dict
access, no ``additional_properties`` anywhere (every response field is declared)."""

from __future__ import annotations

import importlib
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from rpsp_api.main import create_app

from .conftest import make_settings

pytestmark = pytest.mark.timeout(300)
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def gen(tmp_path_factory):
    exe = shutil.which("openapi-python-client") or str(Path(sys.executable).parent / "openapi-python-client")
    if not Path(exe).exists():
        pytest.fail("openapi-python-client is a dev dependency (pip install -e '.[dev]')")
    out = tmp_path_factory.mktemp("client")
    cfg = out / "cfg.yaml"
    cfg.write_text("package_name_override: rpsp_client\npost_hooks: []\n")
    r = subprocess.run([exe, "generate", "--path", str(ROOT / "openapi" / "openapi.json"), "--config", str(cfg),
                        "--meta", "none", "--output-path", str(out / "rpsp_client")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "Warning" not in r.stdout + r.stderr, r.stdout + r.stderr  # nothing skipped or left untyped
    sys.path.insert(0, str(out))
    try:
        yield importlib.import_module("rpsp_client")
    finally:
        sys.path.remove(str(out))


@pytest.fixture(scope="module")
def client(gen):
    app = create_app(make_settings(max_n_h=64, max_n_phi=64, max_population=20, max_iterations=10,
                                   max_evaluations=400, max_sweep_designs=9, max_batch_designs=4,
                                   max_trajectory_samples=500))
    with TestClient(app) as tc:
        c = gen.Client(base_url="http://testserver", raise_on_unexpected_status=True)
        c.set_httpx_client(tc)
        yield c
    app.state.services.close()


def _typed(obj, seen=None) -> None:
    """Every model in the answer is a generated class with no undeclared (additional) properties."""
    seen = seen if seen is not None else set()
    if id(obj) in seen:
        return
    seen.add(id(obj))
    if hasattr(obj, "to_dict") and hasattr(obj, "__attrs_attrs__"):
        assert not getattr(obj, "additional_properties", None), (type(obj).__name__, obj.additional_properties)
        for a in obj.__attrs_attrs__:
            _typed(getattr(obj, a.name), seen)
    elif isinstance(obj, list):
        for x in obj:
            _typed(x, seen)


def test_readme_flow_through_the_generated_client(gen, client):
    from rpsp_client.api.designs import designs_evaluate, designs_parameters, designs_workspace
    from rpsp_client.api.dynamics import dynamics_forward, dynamics_inverse
    from rpsp_client.api.health import health_check
    from rpsp_client.api.jobs import jobs_cancel, jobs_create, jobs_list, jobs_result, jobs_status
    from rpsp_client import models as m

    h = health_check.sync(client=client)
    assert isinstance(h, m.Health) and h.status == m.HealthStatus.OK
    design = m.Design(a=0.83, alpha=0.46)
    from rpsp_client.api.kinematics import kinematics_inverse

    kin = kinematics_inverse.sync(client=client, body=m.InverseKinematicsRequest(
        design=design, poses=[(1.95, 0.05, -0.03, 0.785), (2.6, 0.0, 0.0, 0.785)]))
    assert isinstance(kin, m.InverseKinematicsResponse) and len(kin.strokes) == 2 and kin.feasible[0] is True
    dyn = dynamics_inverse.sync(client=client, body=m.InverseDynamicsRequest(
        design=m.Design(a=0.96, alpha=0.69), trajectory=m.PaperTrajectory(), n_samples=401))
    assert isinstance(dyn, m.InverseDynamicsResponse)
    assert dyn.power_max == pytest.approx(69.9, abs=0.05) and dyn.singular_times[0] == pytest.approx(0.5594, abs=1e-4)
    fwd = dynamics_forward.sync(client=client, body=m.ForwardDynamicsRequest(
        design=design, trajectory=m.PaperTrajectory(), t_end=0.5))
    assert isinstance(fwd, m.ForwardDynamicsResponse) and fwd.success is True and len(fwd.deviation) == len(fwd.t)
    ev = designs_evaluate.sync(client=client, body=m.EvaluateRequest(
        design=m.Design(a=0.83, alpha=0.46, params=m.Params(kci_min=0.0)),
        resolution=m.EvaluateRequestResolutionType0.COARSE))
    assert isinstance(ev, m.Evaluation) and ev.volume > 0 and ev.gamma_pt > 0 and ev.resolution.n_h > 0
    ws = designs_workspace.sync(client=client, body=m.WorkspaceSliceRequest(design=design, h=1.95, n_phi=12))
    assert isinstance(ws, m.WorkspaceSlice) and ws.n_feasible == len(ws.points) == len(ws.lambda_pt)
    params = designs_parameters.sync(client=client)
    assert isinstance(params, m.ParametersResponse) and params.parameters.m_sc.unit == "kg"

    bodies = [m.OptimizeJob(kind="optimize", algorithm=m.OptimizeJobAlgorithm.NSGA2, population=6, iterations=2,
                            seed=1, resolution=m.OptimizeJobResolutionType0.COARSE),
              m.SweepJob(kind="sweep", n_a=3, n_alpha=3, resolution=m.SweepJobResolutionType0.COARSE),
              m.EvaluateBatchJob(kind="evaluate_batch", designs=[design, m.Design(a=0.96, alpha=0.69)],
                                 resolution=m.EvaluateBatchJobResolutionType0.COARSE)]
    results = []
    for body in bodies:
        created = jobs_create.sync(client=client, body=body)
        assert isinstance(created, m.JobCreated)
        deadline = time.monotonic() + 120
        while (st := jobs_status.sync(job_id=created.id, client=client)).status in (
                m.JobStatusStatus.QUEUED, m.JobStatusStatus.RUNNING):
            assert time.monotonic() < deadline
            time.sleep(0.05)
        assert st.status == m.JobStatusStatus.SUCCEEDED, st.message
        res = jobs_result.sync(job_id=created.id, client=client)
        assert isinstance(res, m.JobResult)
        _typed(res)
        results.append(res)
    opt, sweep, batch = results
    assert opt.algorithm == m.JobResultAlgorithmType0.NSGA2 and opt.pareto and opt.pareto[0].inv_volume > 0
    assert len(sweep.grid) == 9 and sweep.n_a == 3 and isinstance(sweep.grid[0], m.DesignRow)
    assert [r.a for r in batch.results] == [0.83, 0.96]
    listed = jobs_list.sync(client=client, limit=10)
    assert isinstance(listed, m.JobList) and len(listed.jobs) >= 3
    long = jobs_create.sync(client=client, body=m.OptimizeJob(kind="optimize", population=20, iterations=10))
    cancelled = jobs_cancel.sync(job_id=long.id, client=client)
    assert isinstance(cancelled, m.JobStatus) and cancelled.cancel_requested is True
    for obj in (h, kin, dyn, fwd, ev, ws, params, listed):
        _typed(obj)
