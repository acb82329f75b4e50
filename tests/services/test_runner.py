"""rpsp_services.runner: a job's steps, run here one by one (a serial executor, the memory store). A sweep's
rows are the designs' own evaluations, in the grid's order, whatever the chunking."""

from __future__ import annotations

import math

import pytest
from rpsp_services import Settings
from rpsp_services import evaluation as ev
from rpsp_services.cache import MemoryCache
from rpsp_services.job_specs import sweep_designs
from rpsp_services.jobs import CANCELLED, SUCCEEDED, MemoryJobStore
from rpsp_services.results import design_row
from rpsp_services.runner import JobRunner, _elapsed

RES = {"n_h": 6, "n_phi": 8}


class Serial:
    """Runs nothing by itself (the test calls the steps); evaluates here and counts the designs."""

    kind = "serial"

    def __init__(self) -> None:
        self.jobs: list[str] = []
        self.chunks: list[int] = []
        self.computed = 0

    def submit_job(self, runner, job_id):
        self.jobs.append(job_id)

    def submit_chunks(self, runner, job_id, indices):
        self.chunks += list(indices)

    def compute(self, designs, resolution):
        self.computed += len(designs)
        return ev.compute_evaluations(designs, resolution)

    def warm_up(self):
        return 0

    def ping(self):
        return None

    def shutdown(self):
        return None


def _run(runner: JobRunner, spec: dict) -> dict:
    job = runner.submit(spec)
    runner.run_job(job["id"])
    for i in list(runner.executor.chunks):
        runner.run_chunk(job["id"], i)
    runner.executor.chunks.clear()
    return runner.store.get(job["id"]) | {"result": runner.store.result(job["id"])}


@pytest.fixture
def runner():
    return JobRunner(MemoryJobStore(), MemoryCache(1000), Serial(), Settings(chunk_size=4, max_jobs_per_client=100))


def test_sweep_rows_are_each_designs_own_evaluation_in_grid_order(runner):
    spec = {"kind": "sweep", "n_a": 3, "n_alpha": 3, "resolution": RES}
    job = _run(runner, spec)
    assert job["status"] == SUCCEEDED and job["progress"] == 1.0 and job["message"] == "9 designs evaluated"
    res = job["result"]
    designs = sweep_designs(spec)
    assert runner.store.n_chunks(job["id"]) == math.ceil(9 / 4) and runner.executor.computed == 9
    direct = [design_row({**v, "a": d["a"], "alpha": d["alpha"], "cached": False})
              for d, v in zip(designs, ev.compute_evaluations(designs, RES))]
    assert res["grid"] == direct  # mirror pairs (alpha, pi/2 - alpha) are evaluated, not copied
    assert (res["n_a"], res["n_alpha"], res["evaluations"], res["failed"]) == (3, 3, 9, 0)
    assert res["hv_ref"] == [200.0, 20.0] and res["cache_hits"] == 0


def test_a_repeated_sweep_reads_every_design_from_the_cache(runner):
    spec = {"kind": "sweep", "n_a": 2, "n_alpha": 3, "resolution": RES}
    first = _run(runner, spec)["result"]
    second = _run(runner, spec)["result"]
    assert runner.executor.computed == 6 and second["cache_hits"] == 6
    assert [dict(r, cached=None) for r in second["grid"]] == [dict(r, cached=None) for r in first["grid"]]
    assert second["pareto"] == first["pareto"] and second["hypervolume"] == first["hypervolume"]


def test_a_batch_job_keeps_its_order_and_cancel_stops_a_job(runner):
    spec = {"kind": "evaluate_batch", "designs": [{"a": 0.9, "alpha": 0.5}, {"a": 0.8, "alpha": 0.4}],
            "resolution": RES}
    rows = _run(runner, spec)["result"]["results"]
    assert [(r["a"], r["alpha"]) for r in rows] == [(0.9, 0.5), (0.8, 0.4)]
    job = runner.submit(spec)
    runner.cancel(job["id"])
    runner.run_job(job["id"])
    assert runner.store.get(job["id"])["status"] == CANCELLED and runner.executor.computed == 2


def test_an_optimize_job_runs_through_the_cache(runner):
    job = _run(runner, {"kind": "optimize", "algorithm": "mogeo", "population": 4, "iterations": 1, "seed": 3,
                        "resolution": {"n_h": 4, "n_phi": 4}})
    res = job["result"]
    assert job["status"] == SUCCEEDED and res["evaluations"] == res["cache_misses"] + res["cache_hits"] == 8
    assert runner.executor.computed == res["cache_misses"] and res["population"] == 4


def test_elapsed():
    assert _elapsed({"started_at": "", "created_at": "2000-01-01T00:00:00+00:00"}) > 7e8
    assert _elapsed({"started_at": None, "created_at": "not a time"}) == 0.0


def test_an_optimize_job_handed_back_replays_from_the_cache_to_the_same_result(runner):
    from rpsp_services.jobs import RUNNING
    from rpsp_services.runner import JobHandedBack

    spec = {"kind": "optimize", "algorithm": "mogeo", "population": 4, "iterations": 5, "seed": 3,
            "resolution": {"n_h": 4, "n_phi": 4}}
    reference = _run(runner, dict(spec))["result"]
    fresh = JobRunner(MemoryJobStore(), MemoryCache(1000), Serial(), runner.settings)
    job = fresh.submit(dict(spec))
    asked = []

    def hand_back():  # the worker starts shutting down after the optimiser's second iteration
        asked.append(1)
        return len(asked) > 2

    with pytest.raises(JobHandedBack):
        fresh.run_job(job["id"], owner="w1", hand_back=hand_back)
    rec = fresh.store.get(job["id"])
    assert rec["status"] == RUNNING and "handed back" in rec["message"]
    assert fresh.store.acquire_lease(job["id"], "w2", 5.0)  # released: the next worker may take it
    fresh.store.release_lease(job["id"], "w2")
    computed_before = fresh.executor.computed
    assert 0 < computed_before < reference["evaluations"]
    fresh.run_job(job["id"], owner="w2")  # the redelivered task on the next worker
    res = fresh.store.result(job["id"])
    assert fresh.store.get(job["id"])["status"] == SUCCEEDED
    assert res["pareto"] == reference["pareto"] and res["evaluations"] == reference["evaluations"]
    # the replay computed only what the first worker had not: the rest came from the cache
    assert fresh.executor.computed == reference["cache_misses"]


def test_flags_lapse():
    store = MemoryJobStore()
    store.set_flag("stopping:w1", 0.05)
    assert store.flag("stopping:w1") and not store.flag("stopping:w2")
    import time

    time.sleep(0.08)
    assert not store.flag("stopping:w1")
