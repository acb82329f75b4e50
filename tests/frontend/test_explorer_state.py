"""The explorer session's state and its one executor (no browser): background errors reach the user and
the log, the work runs on at most ``MAX_WORKERS`` threads of that session, timed steps run in order, and
closing the session shuts the executor down and drops queued and timed work."""

from __future__ import annotations

import logging
import threading
import time

import pytest

import rpsp.model
from rpsp_explorer.client import ApiError
from rpsp_explorer.panels import design as design_panel
from rpsp_explorer.state import MAX_WORKERS, SessionState


@pytest.fixture
def state():
    reports: list[str] = []
    st = SessionState(reports.append, name="t1")
    st.reports = reports
    yield st
    st.close()


def wait(st: SessionState, fn, *args):
    fut = st.run(fn, *args)
    assert fut is not None
    return fut.result(timeout=10)


@pytest.mark.parametrize("exc, shown", [
    (ApiError("POST /api/v1/designs/evaluate: HTTP 422: design.a: too small", status=422),
     "POST /api/v1/designs/evaluate: HTTP 422: design.a: too small"),
    (ValueError("no CSV uploaded yet"), "ValueError: no CSV uploaded yet"),
    (ZeroDivisionError("division by zero"), "ZeroDivisionError: division by zero"),  # unexpected: still shown
], ids=["api-error", "bad-input", "bug"])
def test_an_exception_in_a_background_task_is_reported_and_logged(state, caplog, exc, shown):
    def task():
        raise exc
    with caplog.at_level(logging.WARNING, logger="rpsp_explorer"):
        assert wait(state, task) is None  # the executor's future does not hold the error: it was handled
    assert state.reports == [shown]
    rec = [r for r in caplog.records if r.name == "rpsp_explorer"]
    assert len(rec) == 1 and "task" in rec[0].getMessage()
    if isinstance(exc, ApiError):  # the API's answer: one line
        assert rec[0].levelno == logging.WARNING and str(exc) in rec[0].getMessage()
    else:  # a bug or bad input: the traceback is logged
        assert rec[0].levelno == logging.ERROR and rec[0].exc_info[1] is exc


def test_an_error_after_close_is_logged_but_not_shown(state, caplog):
    started, go = threading.Event(), threading.Event()

    def task():
        started.set()
        go.wait(5)
        raise ValueError("too late")
    fut = state.run(task)
    assert started.wait(5)
    state.close()
    with caplog.at_level(logging.WARNING, logger="rpsp_explorer"):
        go.set()
        fut.result(timeout=5)
    assert state.reports == []
    assert any("task" in r.getMessage() for r in caplog.records)


def test_background_work_runs_on_the_sessions_own_bounded_executor(state):
    names, lock = set(), threading.Lock()
    barrier = threading.Barrier(MAX_WORKERS, timeout=5)

    def task(i):
        with lock:
            names.add(threading.current_thread().name)
        if i < MAX_WORKERS:
            barrier.wait()  # the first ones run at the same time: a slow click leaves another worker
        return i
    futs = [state.run(task, i) for i in range(8)]
    assert [f.result(timeout=10) for f in futs] == list(range(8))
    assert threading.current_thread().name not in names
    assert len(names) == MAX_WORKERS and all(n.startswith("explorer-t1") for n in names)


def test_timed_steps_run_later_in_time_order(state):
    done: list[tuple[str, float]] = []
    t0 = time.monotonic()
    state.after(0.2, lambda: done.append(("late", time.monotonic() - t0)))
    state.after(0.05, lambda: done.append(("early", time.monotonic() - t0)))
    deadline = time.monotonic() + 5
    while len(done) < 2 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert [d[0] for d in done] == ["early", "late"]
    assert done[0][1] >= 0.05 and done[1][1] >= 0.2
    assert state.reports == []


def test_a_timed_step_that_fails_is_reported(state):
    def step():
        raise KeyError("t")
    state.after(0.01, step)
    deadline = time.monotonic() + 5
    while not state.reports and time.monotonic() < deadline:
        time.sleep(0.01)
    assert state.reports == ["KeyError: 't'"]


def test_close_shuts_the_executor_down_and_drops_queued_and_timed_work(state):
    started, release = threading.Event(), threading.Event()
    ran: list[str] = []

    def blocker():
        started.set()
        release.wait(5)
        ran.append("blocker")
    for _ in range(MAX_WORKERS):
        state.run(blocker)
    assert started.wait(5)
    queued = state.run(ran.append, "queued")  # waits behind the blockers
    state.after(0.05, ran.append, "timed")
    state.close()
    release.set()
    with pytest.raises(RuntimeError, match="after shutdown"):
        state.executor.submit(ran.append, "direct")
    assert state.run(ran.append, "after close") is None
    state.after(0.0, ran.append, "timed after close")
    time.sleep(0.3)
    assert queued.cancelled()
    state.executor.shutdown(wait=True)  # the running tasks were let finish
    assert ran == ["blocker"] * MAX_WORKERS
    state._timer_thread.join(2)
    assert not state._timer_thread.is_alive()
    assert state.reports == []


def test_the_selected_design_object_and_table_i_from_the_core(state):
    assert state.design() == {"a": 0.83, "alpha": 0.46, "preset": "default"}
    state.preset, state.kci_min = "paper", 0.2
    assert state.design(0.96, 0.69) == {"a": 0.96, "alpha": 0.69, "preset": "paper", "params": {"kci_min": 0.2}}
    assert design_panel.TABLE_I_DESIGNS is rpsp.model.TABLE_I_DESIGNS  # the core's constants, not a copy
