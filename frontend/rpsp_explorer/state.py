"""One browser's state and its background work: the selected design (a, α, preset, KCI threshold and its
model), the pose, the shown fronts, the evaluations of the selected and the compared design, the loaded
motion — and the session's one executor, through which every click's work runs off the websocket thread.

Errors of background work are never lost: each one is written to the log and handed to ``report`` (the
session shows it in its status panel and as a notification).
"""

from __future__ import annotations

import heapq
import itertools
import logging
import math
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

from .client import ApiError, design as design_obj
from .drawing import model_for

log = logging.getLogger("rpsp_explorer")

#: φz (rad) at which the four P-joint axes sit symmetrically about the R joints (r_i·e_i all equal)
NEUTRAL_PHI_Z = round(math.pi / 4, 3)
#: Worker threads of a session's executor: a slow click (an evaluation, a motion) leaves one free for the
#: next click and for the timed steps (job polling, playback).
MAX_WORKERS = 2


def describe(exc: BaseException) -> str:
    """The line a user reads for a failed background task: the API's own message, else type and text."""
    return str(exc) if isinstance(exc, ApiError) else f"{type(exc).__name__}: {exc}"


def variable_params(known: dict | None) -> dict[str, float]:
    """The parameters a selected front row sets besides a and α: its ``variables`` (an N-variable job's
    row), none for a row of (a, α) only."""
    v = (known or {}).get("variables")
    return {k: float(x) for k, x in v.items() if k not in ("a", "alpha")} if isinstance(v, dict) else {}


class SessionState:
    """What one browser has selected and loaded, plus the executor its background work runs in.

    ``report(message)`` is called with the readable line of every exception a background task raises
    (not after :meth:`close`). ``lock`` guards the fields that several tasks write together (design and
    model, front and its title); ``view_lock`` serialises redrawing the manipulator for a new design
    against moving it (pose, motion).
    """

    def __init__(self, report: Callable[[str], None], name: str = "session", max_workers: int = MAX_WORKERS):
        self.report = report
        self.name = name
        self.lock = threading.RLock()
        self.view_lock = threading.RLock()
        self.closed = False
        # ---- the selected design and pose ----
        self.a, self.alpha, self.preset = 0.83, 0.46, "default"
        self.kci_min: float | None = None
        #: further parameters of the selected design (every variable of an N-variable design but a, α)
        self.design_params: dict[str, float] = {}
        self.model = model_for(self.a, self.alpha)
        self.pose = [1.95, 0.0, 0.0, NEUTRAL_PHI_Z]
        self.last_ik: dict | None = None  # the API's inverse kinematics at the shown pose
        # ---- fronts and evaluations ----
        self.front: list[dict] = []
        self.sweep_front: list[dict] | None = None
        self.front_title = ""
        self.table_i: list[dict] = []
        self.selected_eval: dict | None = None  # {a, alpha, inv_volume, gamma_pt}
        self.compare_eval: dict | None = None
        # ---- motion ----
        self.motion: dict | None = None  # {t, q, frames, ik, dyn, model}
        self.timings: dict[str, Any] = {"pose_latency_s": []}
        self.notices: list[str] = []  # what the page announced (typed values out of range, a moved pose)
        # ---- background work ----
        self.executor = ThreadPoolExecutor(max_workers=max_workers, thread_name_prefix=f"explorer-{name}")
        self._timers: list[tuple[float, int, Callable, tuple]] = []
        self._timer_seq = itertools.count()
        self._timer_cv = threading.Condition()
        self._timer_thread: threading.Thread | None = None

    # ---- the selected design --------------------------------------------------------------------------
    def params(self) -> dict | None:
        """The design's parameter overrides for the API: the KCI threshold once the user set one, then the
        design's own parameters (``design_params``: an N-variable design's variables but a, α)."""
        out = {"kci_min": self.kci_min} if self.kci_min is not None else {}
        out.update(self.design_params)
        return out or None

    def design(self, a: float | None = None, alpha: float | None = None) -> dict:
        """The API's design object of the selected design, or of (a, α) with the selected preset and KCI."""
        return design_obj(self.a if a is None else a, self.alpha if alpha is None else alpha, self.preset,
                          self.params())

    # ---- background work ------------------------------------------------------------------------------
    def run(self, fn: Callable, *args: Any) -> Future | None:
        """Run ``fn(*args)`` on the session's executor; an exception is logged and reported, not raised.
        ``None`` once the session is closed (the task is dropped)."""
        if self.closed:
            return None
        try:
            return self.executor.submit(self.guarded, fn, *args)
        except RuntimeError:  # shut down between the check and the submit
            return None

    def guarded(self, fn: Callable, *args: Any) -> Any:
        """``fn(*args)``; an exception goes to the log and to ``report`` instead of up."""
        try:
            return fn(*args)
        except Exception as exc:  # noqa: BLE001 - every failure must reach the user
            self.fail(exc, getattr(fn, "__qualname__", repr(fn)))
            return None

    def fail(self, exc: BaseException, where: str = "", message: str | None = None) -> None:
        """Log ``exc`` (with its traceback unless it is the API's answer) and report ``message`` (by default
        :func:`describe` of it) to the user."""
        if isinstance(exc, ApiError):
            log.warning("%s %s: %s", self.name, where, exc)
        else:
            log.error("%s %s failed", self.name, where, exc_info=exc)
        if not self.closed:
            try:
                self.report(message or describe(exc))
            except Exception:
                log.exception("%s: could not show an error", self.name)

    def after(self, delay_s: float, fn: Callable, *args: Any) -> None:
        """Run ``fn(*args)`` on the executor in ``delay_s`` seconds (timed steps: job polling, playback)."""
        with self._timer_cv:
            if self.closed:
                return
            heapq.heappush(self._timers, (time.monotonic() + delay_s, next(self._timer_seq), fn, args))
            if self._timer_thread is None:
                self._timer_thread = threading.Thread(target=self._timer_loop, daemon=True,
                                                      name=f"explorer-{self.name}-timer")
                self._timer_thread.start()
            self._timer_cv.notify()

    def _timer_loop(self) -> None:
        with self._timer_cv:
            while not self.closed:
                if not self._timers:
                    self._timer_cv.wait()
                    continue
                wait = self._timers[0][0] - time.monotonic()
                if wait > 0:
                    self._timer_cv.wait(wait)
                    continue
                _, _, fn, args = heapq.heappop(self._timers)
                self.run(fn, *args)

    def close(self) -> None:
        """The browser is gone: drop queued and timed work, let running tasks finish on their own."""
        with self._timer_cv:
            self.closed = True
            self._timers.clear()
            self._timer_cv.notify_all()
        self.executor.shutdown(wait=False, cancel_futures=True)


class Latest:
    """The newest of a stream of values, worked on one at a time on a session's executor: :meth:`submit`
    replaces the waiting value (never a queue of stale ones) and at most one call runs at a time.
    ``work(value, seq)`` is called for the newest value as soon as the previous call returned; once the
    stream has been quiet for ``rest_s`` seconds, ``rest(value, seq)`` is called for the last value through
    the same one-at-a-time path (so a refinement never runs beside a request of a move, and a move that
    comes first replaces it). ``seq`` counts submissions, so a call can tell whether a newer value came.

    This is how a dragged slider talks to the API: every move is drawn, but only the newest value is sent,
    as soon as the previous answer is in.
    """

    def __init__(self, state: SessionState, work: Callable[[Any, int], None],
                 rest: Callable[[Any, int], None] | None = None, rest_s: float = 0.3):
        self.state, self.work, self.rest, self.rest_s = state, work, rest, rest_s
        self._lock = threading.Lock()
        self._pending: tuple[Callable, Any, int] | None = None
        self._busy = False
        self._last: Any = None
        self.seq = 0
        self.in_flight_max = 0  # the most calls seen running at once (1, by construction)
        self._running = 0

    def submit(self, value: Any) -> int:
        """The newest value; returns its sequence number."""
        with self._lock:
            self.seq += 1
            seq = self.seq
            self._last = value
        self._put(self.work, value, seq)
        if self.rest is not None:
            self.state.after(self.rest_s, self._maybe_rest, seq)
        return seq

    def _put(self, fn: Callable, value: Any, seq: int) -> None:
        with self._lock:
            self._pending = (fn, value, seq)
            start = not self._busy
            self._busy = True
        if start and self.state.run(self._drain) is None:
            with self._lock:
                self._busy = False

    def _drain(self) -> None:
        while True:
            with self._lock:
                item, self._pending = self._pending, None
                if item is None or self.state.closed:
                    self._busy = False
                    return
                self._running += 1
                self.in_flight_max = max(self.in_flight_max, self._running)
            fn, value, seq = item
            try:
                fn(value, seq)
            except Exception as exc:  # noqa: BLE001 - shown; the next value is still worked on
                self.state.fail(exc, getattr(fn, "__qualname__", "work"))
            finally:
                with self._lock:
                    self._running -= 1

    def _maybe_rest(self, seq: int) -> None:
        with self._lock:
            if seq != self.seq:
                return  # moved again since: that move's own timer decides
            value = self._last
        self._put(self.rest, value, seq)
