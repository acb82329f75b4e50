"""The Map tab: the design map of the (a, α) plane, or of two variables of the shown N-variable job (the
others at the selected design's values), in the 3D scene (:class:`~rpsp_explorer.design_map.MapPlane`)
and its controls — which map (V_T, Γ_pt, feasibility and the reason of the empty designs), its colour legend
with values, where its computation is (coarse grid first, then finer ones), and the numbers of the cell last
clicked. Clicking the plane selects the design of the cell under the click.

The computation is the explorer's, shared by every browser (:meth:`Shared.design_map`); it starts once the
first page has loaded. Every number shown is a row of the API's sweep (a, α) or evaluate_batch (any other pair).
"""

from __future__ import annotations

import time

from .. import nvar
from ..design_map import MAPS, MapGrid, MapPlane, axis_label, legend_html
from ..map_jobs import MapComputation, MapSpec
from ..state import Latest
from .common import Panel, fmt
from .design import pm

#: How often the panel checks whether the front, Table I or the selected design moved (s): their marks.
WATCH_S = 0.5


class MapPanel(Panel):
    """The design map's tab and its plane in the scene."""

    def build(self) -> None:
        g = self.gui
        g.add_markdown("**Design map** of (a, α), or of two variables of the Spec tab's N-variable job: click a "
                       "cell of the map in the 3D view (above the front plot) to select its design.")
        self.dd_x = g.add_dropdown("Map x", list(nvar.BASE), initial_value="a",
                                   hint="The variable across the map (a job's variables once the Spec tab shows "
                                        "an N-variable front)")
        self.dd_y = g.add_dropdown("Map y", list(nvar.BASE), initial_value="alpha",
                                   hint="The variable up the map; the others stay at the selected design's values")
        self.dd_x.on_update(self._on_axes)
        self.dd_y.on_update(self._on_axes)
        self._job_vars: tuple | None = None   # (job id, bounds) the x/y dropdowns offer
        self.dd_map = g.add_dropdown("Map of", list(MAPS), initial_value="V_T",
                                     hint="V_T, Γ_pt, or feasibility with what empties each empty design")
        self.dd_map.on_update(lambda _: self.run(self.redraw, True))
        self.cb_show = g.add_checkbox("Show the map", True, hint="The map plane in the 3D view")
        self.cb_show.on_update(lambda _: self.run(self._show, bool(self.cb_show.value)))
        g.add_button("Map the selected preset / KCI", hint="A map of x and y at the selected design: its preset, "
                     "KCI threshold and other variables (shared with every browser; computed once)").on_click(
            lambda _: self.run(self.follow_selected))
        self.md_status = g.add_markdown("_design map: starts once the page has loaded_")
        self.html_legend = g.add_html("")
        self.md_cell = g.add_markdown("_No cell clicked yet._")
        self.plane = MapPlane(self.client.scene, self._on_pick)
        self.computation: MapComputation | None = None
        self._drawn: tuple | None = None      # (grid, map) drawn on the plane
        self._marked: tuple | None = None     # what the marks show
        self._t0 = time.time()
        self.redraws = Latest(self.state, lambda _v, _s: self.redraw())
        #: the grid last drawn whole (plane, legend, timing)
        self.drawn_grid: MapGrid | None = None
        #: the cell last picked: (i, j, its row)
        self.picked: tuple[int, int, dict] | None = None

    # ---- the computation -------------------------------------------------------------------------------
    def plots_ready(self) -> None:
        """The page has loaded: show the explorer's default map (started by the first page to get here)."""
        if self.computation is None:
            self.use(MapSpec.of(self.state.preset, self.state.params()))
            self.state.after(WATCH_S, self._watch)

    def use(self, spec: MapSpec) -> None:
        """Show the map of ``spec`` (the shared computation; started if none is running or finished)."""
        old = self.computation
        if old is not None:
            old.unsubscribe(self._on_progress)
        comp = self.shared.design_map(spec)
        self.computation = comp
        self._drawn = None
        comp.subscribe(self._on_progress)
        self.redraws.submit(None)

    def follow_selected(self) -> None:
        """The map of the chosen x and y at the selected design (its preset, KCI and other variables)."""
        self.use(self.chosen_spec())

    def chosen_spec(self) -> MapSpec:
        """The map the x and y dropdowns choose: the (a, α) map of the selected design's preset and parameters
        when no N-variable job is shown, else those two of the job's variables over its bounds, every other
        variable at the selected design's value."""
        st = self.state
        x, y = self.dd_x.value, self.dd_y.value
        job = nvar.shown_job(self.session)
        if job is None:
            if (x, y) != ("a", "alpha"):
                raise ValueError(f"map ({x}, {y}): show an N-variable job's front in the Spec tab first")
            return MapSpec.of(st.preset, st.params())
        _, bounds, _ = job
        return MapSpec.of_variables(x, y, bounds, nvar.design_values(st.a, st.alpha, st.params()), st.preset)

    def _on_axes(self, event) -> None:
        if event.client is None:  # options refreshed from Python
            return
        if self.dd_x.value == self.dd_y.value:
            self.md_status.content = f"_Map x and Map y are both {self.dd_x.value}: choose another for one_"
            return
        self.run(self.follow_selected)

    def offer_variables(self) -> None:
        """The x/y dropdowns offer the shown N-variable job's variables (a and α without one)."""
        job = nvar.shown_job(self.session)
        key = None if job is None else (job[0], tuple(job[1]))
        if key == self._job_vars:
            return
        self._job_vars = key
        names = list(job[1]) if job is not None else list(nvar.BASE)
        for dd, want in ((self.dd_x, "a"), (self.dd_y, "alpha")):
            cur = dd.value
            dd.options = names
            dd.value = cur if cur in names else (want if want in names else names[0])

    def _on_progress(self, comp: MapComputation) -> None:
        """The computation's thread: a status change or a finished grid (redrawn on this session's executor,
        the newest state only)."""
        if self.state.closed:
            comp.unsubscribe(self._on_progress)
            return
        if comp is self.computation:
            self.redraws.submit(None)

    # ---- drawing ---------------------------------------------------------------------------------------
    def redraw(self, force: bool = False) -> None:
        comp = self.computation
        if comp is None:
            return
        grid = comp.grid
        which = self.dd_map.value
        self.md_status.content = f"**Map** {comp.spec.label()}: {comp.describe()}"
        if grid is None or (not force and self._drawn == (id(grid), which)):
            return
        colours, scale, cats = grid.colours(which)
        title = (f"design map: {which} ({grid.shape[0]}×{grid.shape[1]}, {grid.resolution}; click a cell)")
        with self.lock, self.client.atomic():
            self.plane.show(grid, colours, title, (self._axis_label(grid.x), self._axis_label(grid.y)))
            self._marked = None
            self._mark()
        self.html_legend.content = legend_html(which, scale, cats, grid.counts() if which == "feasibility" else None)
        first = self._drawn is None
        self._drawn = (id(grid), which)
        self.state.timings.setdefault("map_shown", []).append(
            {"n": grid.shape[0], "map": which, "since_page_s": time.time() - self._t0, "first": first})
        self.drawn_grid = grid  # last: the grid on the plane, its legend and its timing are all up

    def _axis_label(self, name: str) -> str:
        space = getattr(vars(self.session.panels).get("spec"), "space", None)
        return axis_label(name, space.unit(name) if space is not None else None)

    def _mark(self) -> None:
        st = self.state
        g = self.plane.grid
        if g is None:
            return
        if (g.x, g.y) == ("a", "alpha"):
            front = st.front
        else:  # the shown N-variable front's designs, by their variables
            spec = vars(self.session.panels).get("spec")
            front = [r["variables"] for r in (getattr(spec, "front", None) or [])]
        design = nvar.design_values(st.a, st.alpha, st.params())
        selected = (design[g.x], design[g.y]) if g.x in design and g.y in design else None
        key = (tuple((p.get(g.x), p.get(g.y)) for p in front),
               tuple((p.get("a"), p.get("alpha")) for p in st.table_i), selected, id(g))
        if key == self._marked:
            return
        with self.client.atomic():
            self.plane.mark(front, st.table_i, selected)
        self._marked = key

    def _watch(self) -> None:
        """Timed step: keep the marks on the shown front, Table I and the selected design."""
        if self.state.closed:
            return
        try:
            self.offer_variables()
            with self.lock:
                self._mark()
        finally:
            self.state.after(WATCH_S, self._watch)

    def _show(self, on: bool) -> None:
        with self.lock, self.client.atomic():
            self.plane.set_visible(on)

    # ---- picking ---------------------------------------------------------------------------------------
    def _on_pick(self, i: int, j: int) -> None:
        """A click on the plane, on the websocket's thread: cell (i, j) of the shown grid."""
        self.run(self.pick, i, j)

    def pick(self, i: int, j: int) -> None:
        """Select the design of cell (i, j) and show its row's numbers."""
        grid, comp = self.plane.grid, self.computation
        if grid is None or comp is None:
            return
        row = grid.rows[i][j]
        self.picked = (i, j, row)
        self.md_cell.content = cell_markdown(grid, i, j)
        a, alpha, params = comp.spec.design_of(grid.xs[i], grid.ys[j])
        if self.state.kci_min is not None and params.get("kci_min") == self.state.kci_min:
            del params["kci_min"]  # the page's KCI threshold, sent with every design anyway
        known = None
        if not row.get("empty") and not row.get("failed") and row.get("inv_volume") is not None:
            known = {"a": a, "alpha": alpha, "inv_volume": row["inv_volume"], "gamma_pt": row["gamma_pt"]}
        self.session.set_design(a, alpha, known, params=params)
        with self.lock:
            self._mark()


def cell_markdown(grid: MapGrid, i: int, j: int) -> str:
    """The numbers of cell (i, j): its design, V_T (± σ), 1/V_T, Γ_pt (± σ), feasible points, KCI max, and
    what empties it (the API's reason)."""
    r = grid.rows[i][j]
    head = (f"**Map cell** ({i + 1}, {j + 1}) of {grid.shape[0]}×{grid.shape[1]}: a = {r['a']:.4f} m, "
            f"α = {r['alpha']:.4f} rad")
    if (grid.x, grid.y) != ("a", "alpha"):
        head += "".join(f", {n} = {v:.4g}" for n, v in ((grid.x, grid.xs[i]), (grid.y, grid.ys[j]))
                        if n not in ("a", "alpha"))
    head += f" ({grid.resolution})"
    if r.get("failed"):
        return f"{head}\n\n**not evaluated**: {r.get('error') or ''}"
    if r.get("empty"):
        return (f"{head}\n\n**empty workspace** — {grid.classes[i, j]}\n\n_{r.get('empty_reason') or ''}_\n\n"
                f"KCI max {fmt(r.get('kci_max'))}")
    return (f"{head}\n\n| V_T (m·rad³) | 1/V_T | Γ_pt (W) | feasible pts | KCI max |\n|---|---|---|---|---|\n"
            f"| {pm(r.get('volume'), r.get('volume_error'))} | {fmt(r.get('inv_volume'))} | "
            f"{pm(r.get('gamma_pt'), r.get('gamma_pt_error'))} | {fmt(r.get('n_feasible'))} | "
            f"{fmt(r.get('kci_max'))} |")
