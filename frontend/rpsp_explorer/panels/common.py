"""What every panel of the explorer shares: the :class:`Panel` base (its session, tab, executor and deferred
plotly plots), :class:`Wiring` (what a panel sees of its session), the number format of every table and the
empty dropdown entry."""

from __future__ import annotations

import math
import threading
from typing import Any, Protocol

import numpy as np
import viser

from .. import plots
from ..client import ApiClient
from ..drawing import FrontPlot3D, ManipulatorView, WorkspaceCloud
from ..shared import TERMINAL, Shared
from ..state import SessionState

#: The dropdown entry that selects nothing.
NONE = "(none)"


def fmt(x: Any, nd: int = 4) -> str:
    """A number for a table: ``—`` for None or non-finite, integers as such, tiny values in e-notation."""
    if x is None:
        return "—"
    if isinstance(x, float) and not math.isfinite(x):
        return "—"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    return f"{x:.{nd}f}" if abs(x) >= 1e-3 or x == 0 else f"{x:.3e}"


def out_of_range(handle: Any) -> tuple[float, str] | None:
    """(the nearest value in range, the sentence that says so) when a number box or slider holds a value
    outside its [min, max] (typed: the browser clamps it only when the box loses focus), else None."""
    v, lo, hi = handle.value, getattr(handle, "min", None), getattr(handle, "max", None)
    if not isinstance(v, (int, float)) or not math.isfinite(v):
        return None
    if lo is not None and v < lo:
        near = lo
    elif hi is not None and v > hi:
        near = hi
    else:
        return None
    span = f"{fmt(lo, 3) if lo is not None else '−∞'} … {fmt(hi, 3) if hi is not None else '∞'}"
    return near, f"{handle.label} = {v:g} is outside its range {span}: set to {near:g}"


class Wiring(Protocol):
    """What a panel sees of its :class:`~rpsp_explorer.session.Session` (which imports the panels)."""

    state: SessionState
    shared: Shared
    api: ApiClient
    client: viser.ClientHandle
    view: ManipulatorView
    front3d: FrontPlot3D
    cloud: WorkspaceCloud
    panels: Any  #: the session's panels by tab: ``panels.front``, ``panels.design``, … ``panels.compare``

    def set_design(self, a: float, alpha: float, known: dict | None = None) -> None: ...

    def error(self, msg: str) -> None: ...

    def notice(self, msg: str) -> None: ...


class Panel:
    """One tab's controls (or a section of one), built inside ``tab`` at construction.

    ``session`` wires the panels together (``session.panels.<name>``); ``state`` is the browser's
    :class:`~rpsp_explorer.state.SessionState`. ``lock`` serialises this panel's redraws with the creation of
    its deferred plots.
    """

    def __init__(self, session: Wiring, tab: Any):
        self.session, self.tab = session, tab
        self.state, self.shared, self.api = session.state, session.shared, session.api
        self.client, self.gui = session.client, session.client.gui
        self.lock = threading.RLock()
        self._deferred: list[tuple[Any, str, Any, float]] = []
        with tab:
            self.build()
        for h in list(vars(self).values()):
            if isinstance(h, (viser.GuiNumberHandle, viser.GuiSliderHandle)):
                h.on_update(self._range_guard)

    def _range_guard(self, event) -> None:
        """A typed value out of its box's range is announced, and the box shows the value used."""
        h = event.target
        hit = out_of_range(h)
        if hit is not None and event.client is not None:
            h.value = hit[0]
            self.session.notice(hit[1])

    def build(self) -> None:  # pragma: no cover - every panel overrides it
        raise NotImplementedError

    def run(self, fn, *args) -> None:
        """``fn(*args)`` on the session's executor (errors reach the status panel and the log)."""
        self.state.run(fn, *args)

    def defer_plot(self, attr: str, fig: Any, aspect: float, fallback: str) -> None:
        """A placeholder now, the plotly panel ``self.<attr>`` at :meth:`create_plots`: sending plotly.js
        (~4.6 MB) at connect delays the first 3D render by seconds on a slow machine."""
        setattr(self, attr, None)
        if not plots.HAVE_PLOTLY:
            if fallback:
                self.gui.add_markdown(fallback)
            return
        self._deferred.append((self.gui.add_markdown("_loading plot…_"), attr, fig, aspect))

    def create_plots(self) -> None:
        """Replace the placeholders by their plotly panels, in place; then :meth:`plots_ready`."""
        with self.lock:
            for ph, attr, fig, aspect in self._deferred:
                with self.tab:
                    h = self.gui.add_plotly(fig, aspect=aspect, order=ph.order)
                # hidden, not removed: viser's client applies a batch's GUI updates after its adds and removes,
                # so a placeholder created, updated and removed within one batch (a tab built just before its
                # plots) logged "Tried to update non-existent component" for the update
                ph.visible = False
                setattr(self, attr, h)
            self._deferred = []
        self.plots_ready()

    def plots_ready(self) -> None:
        """Hook: fill the new plots with what was loaded before they existed."""


class OneJobPanel(Panel):
    """A panel that runs at most one job of this page at a time (``job_id``): :meth:`start` submits it
    (``POST /jobs``), :meth:`poll` looks at it every ``poll_s`` on the session's timer until it ends (or the
    page closes), :meth:`cancel_job` asks the API to cancel it. The panel's ``btn_run``, ``btn_cancel``,
    ``progress`` and ``md_job`` follow; the subclass words the lines and says what a success shows."""

    #: seconds between two polls of the running job's status
    poll_s = 0.3
    #: what a second "Run" while one runs says
    busy = "a job from this page is still running; cancel it first"
    job_id: str | None = None

    def submitted_line(self, job_id: str, body: dict) -> str:
        return f"job `{job_id}` ({body['kind']}) submitted"

    def status_line(self, job_id: str, status: str, pct: float, message: str) -> str:
        return f"job `{job_id}`: **{status}** — progress: {pct:.0f} % {message}"

    def cancel_line(self, job_id: str, status: str) -> str:
        return f"job `{job_id}`: cancel requested ({status})"

    def job_succeeded(self, job_id: str) -> None:
        """What the page shows of a job that succeeded (run on the session's executor)."""

    def start(self, body: dict) -> str | None:
        """Submit ``body`` as this page's job and start polling it; None (and an error shown) while one runs."""
        if self.job_id is not None:
            self.session.error(self.busy)
            return None
        job_id = self.api.submit_job(body)["id"]
        self.shared.register_job(job_id, body, owner=self.state.name)
        self.job_id = job_id
        self.btn_cancel.disabled, self.btn_run.disabled = False, True
        self.progress.value = 0.0
        self.md_job.content = self.submitted_line(job_id, body)
        self.run(self.poll, job_id)
        return job_id

    def poll(self, job_id: str) -> None:
        """One look at the job's status; the next in ``poll_s`` until it ends; :meth:`job_succeeded` then."""
        try:
            status = self.api.job(job_id)
            pct = 100.0 * float(status.get("progress") or 0.0)
            self.progress.value = pct
            st = status.get("status")
            self.md_job.content = self.status_line(job_id, st, pct, status.get("message") or "")
        except Exception:  # reported by the executor's guard; the page can start another job
            self._finished()
            raise
        if st not in TERMINAL and not self.state.closed:
            self.state.after(self.poll_s, self.poll, job_id)
            return
        self._finished()
        self.shared.mark_finished(job_id, status)
        if st == "succeeded" and not self.state.closed:
            self.progress.value = 100.0
            self.job_succeeded(job_id)

    def _finished(self) -> None:
        self.job_id = None
        self.btn_cancel.disabled, self.btn_run.disabled = True, False

    def cancel_job(self) -> None:
        if self.job_id:
            job_id = self.job_id
            st = self.api.cancel_job(job_id)
            self.md_job.content = self.cancel_line(job_id, st.get("status"))
