"""rpsp_services.executor: the in-process executor's pool keeps the designs' order; the Celery executor
publishes ids only and turns a dead broker into ServiceUnavailable."""

from __future__ import annotations

import pytest
from kombu.exceptions import OperationalError
from rpsp_services import evaluation as ev
from rpsp_services.errors import ServiceUnavailable
from rpsp_services.executor import CeleryExecutor, InProcessExecutor

RES = {"n_h": 4, "n_phi": 4}


def test_in_process_compute_keeps_the_order_over_two_processes():
    designs = [{"a": a, "alpha": 0.5} for a in (0.7, 0.8, 0.9)]
    ex = InProcessExecutor(processes=2)
    try:
        out = ex.compute(designs, RES)
    finally:
        ex.shutdown()
    assert [v["cache_key"] for v in out] == [v["cache_key"] for v in ev.compute_evaluations(designs, RES)]
    assert ex.compute([], RES) == []


class App:
    def __init__(self, fail: Exception | None = None) -> None:
        self.sent: list[tuple] = []
        self.fail = fail

    def send_task(self, name, args, retry, retry_policy):
        if self.fail is not None:
            raise self.fail
        self.sent.append((name, args))


def test_celery_executor_publishes_ids():
    app = App()
    ex = CeleryExecutor(app)
    ex.submit_job(None, "j1")
    ex.submit_chunks(None, "j1", [0, 2])
    assert app.sent == [("rpsp.run_job", ["j1"]), ("rpsp.run_chunk", ["j1", 0]), ("rpsp.run_chunk", ["j1", 2])]
    assert ex.warm_up() == 0


def test_a_dead_broker_is_service_unavailable():
    with pytest.raises(ServiceUnavailable, match="broker unavailable"):
        CeleryExecutor(App(OperationalError("connection refused"))).submit_job(None, "j1")
