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
from ..shared import Shared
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
                ph.remove()
                setattr(self, attr, h)
            self._deferred = []
        self.plots_ready()

    def plots_ready(self) -> None:
        """Hook: fill the new plots with what was loaded before they existed."""
