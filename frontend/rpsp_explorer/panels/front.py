"""The front section at the top of the Design tab: which finished job's front is shown ("Front of job",
"Refresh jobs"), which of its designs (or of Table I) is selected ("Front design"), the plotly Pareto plot,
and the clickable 3D front plot of the scene with its selected/compared marks."""

from __future__ import annotations

from .. import plots
from ..drawing import COMPARE, SELECTED
from .common import NONE, Panel, fmt


class FrontPanel(Panel):
    """Front data on screen: the Pareto plot, the 3D front (``session.front3d``) and the dropdowns."""

    def build(self) -> None:
        g = self.gui
        #: dropdown label -> (a, alpha, known objectives or None), front designs first, then Table I
        self.options: dict[str, tuple[float, float, dict | None]] = {}
        self._job_labels: dict[str, str] = {}
        self.dd_front = g.add_dropdown("Front design", [NONE], hint="Designs of the shown front and Table I; "
                                       "or click a sphere in the 3D front plot.")
        self.dd_front.on_update(self._on_front_dropdown)
        self.dd_job = g.add_dropdown("Front of job", [NONE], hint="Which optimise/sweep job's front is shown.")
        self.dd_job.on_update(self._on_job_dropdown)
        g.add_button("Refresh jobs").on_click(lambda _: self.run(self.refresh_jobs, True))
        fig = plots.pareto_figure([], None, [], None, None) if plots.HAVE_PLOTLY else None
        self.defer_plot("plot_front", fig, 1.3, "(install plotly for the Pareto plot)")

    # ---- selecting a design of the front ---------------------------------------------------------------
    def on_pick(self, idx: int) -> None:
        """A click on the idx-th sphere of the 3D front plot."""
        if 0 <= idx < len(self.state.front):
            label = list(self.options)[idx + 1]  # front options come first, in the order of state.front
            if self.dd_front.value == label:  # no dropdown event for an unchanged value: select directly
                a, alpha, known = self.options[label]
                self.run(self.session.set_design, a, alpha, known)
            else:
                self.dd_front.value = label  # its on_update selects the design

    def _on_front_dropdown(self, event) -> None:
        label = self.dd_front.value
        if label == NONE or label not in self.options:
            return
        a, alpha, known = self.options[label]
        self.run(self.session.set_design, a, alpha, known)

    def design_selected(self, a: float, alpha: float) -> None:
        """(a, α) is now selected: the dropdown shows ``(none)`` unless it names that design."""
        cur = self.options.get(self.dd_front.value)
        if cur is not None and (cur[0], cur[1]) != (a, alpha):
            self.dd_front.value = NONE

    # ---- drawing ---------------------------------------------------------------------------------------
    def option_labels(self) -> dict[str, tuple[float, float, dict | None]]:
        st = self.state
        out: dict[str, tuple[float, float, dict | None]] = {NONE: (0, 0, None)}
        for i, p in enumerate(st.front):
            out[f"#{i + 1}: a={p['a']:.3f} α={p['alpha']:.3f} | 1/V={p['inv_volume']:.3g} Γ={p['gamma_pt']:.3g}"] = (
                p["a"], p["alpha"], p)
        for p in st.table_i:
            out[f"Table I {p['label']}: a={p['a']:.2f} α={p['alpha']:.2f}"] = (
                p["a"], p["alpha"], p if p.get("inv_volume") is not None else None)
        return out

    def refresh(self) -> None:
        """Redraw the Pareto panel, the 3D front plot and the marks; update the front/compare dropdowns."""
        with self.lock:
            st = self.state
            opts = self.option_labels()
            if list(opts) != list(self.options):
                self.options = opts
                cur = self.dd_front.value
                self.dd_front.options = list(opts)
                if cur in opts:
                    self.dd_front.value = cur
                self.session.panels.compare.set_options(list(opts))
            sel = st.selected_eval
            if self.plot_front is not None:
                self.plot_front.figure = plots.pareto_figure(st.front, st.sweep_front, st.table_i, sel,
                                                             st.compare_eval, st.front_title)
            extras = [dict(p, table_i=False) for p in (st.sweep_front or []) if st.sweep_front is not st.front]
            extras += [dict(p, table_i=True) for p in st.table_i]
            front3d = self.session.front3d
            with self.client.atomic():
                front3d.set_front(st.front, extras, st.front_title or "front (click a point)")
                front3d.mark("selected", sel, SELECTED)
                front3d.mark("compare", st.compare_eval, COMPARE)

    # ---- jobs and their fronts -------------------------------------------------------------------------
    def refresh_jobs(self, load: bool) -> None:
        """List the finished jobs; when none is shown (or ``load``) show the default one (``Shared.default_front_job``:
        this page's newest non-empty front, else anyone's), else the shown one if unloaded."""
        self.shared.discover_jobs()
        jobs = self.shared.finished_jobs()
        labels = {NONE: ""}
        for j in jobs:
            labels[j["label"]] = j["id"]
        self._job_labels = labels
        cur = self.dd_job.value
        self.dd_job.options = list(labels)
        if jobs and (cur == NONE or cur not in labels or load):
            best = self.shared.default_front_job(self.state.name)  # the newest non-empty, this page's first
            if best is not None and best["label"] != cur:
                self.dd_job.value = best["label"]  # on_update loads it
            elif best is not None and not self.state.front:
                self.load_front(best["id"])
        elif cur in labels and cur != NONE and not self.state.front:
            self.load_front(labels[cur])

    def _on_job_dropdown(self, event) -> None:
        job_id = self._job_labels.get(self.dd_job.value)
        if job_id:
            self.run(self.load_front, job_id)

    def load_front(self, job_id: str) -> None:
        res = self.shared.result(job_id)
        info = self.shared.job_info(job_id)
        front = [p for p in res.get("pareto", []) if p.get("inv_volume") is not None]
        sweep = self.shared.latest_sweep_front()
        st = self.state
        with st.lock:
            st.front = front
            st.sweep_front = front if info.get("kind") == "sweep" else sweep
            st.front_title = (f"{info.get('kind')} {info.get('algorithm') or ''} {job_id[:8]}: "
                              f"{len(front)} points, HV {fmt(res.get('hypervolume'), 3)}")
        self.options = {}
        self.refresh()

    def show_job(self, job_id: str) -> None:
        """A job of this page succeeded: list it and show its front."""
        self.refresh_jobs(False)
        label = self.shared.jobs[job_id]["label"]
        if self.dd_job.value != label:
            self.dd_job.value = label  # loads the front
        else:
            self.load_front(job_id)
