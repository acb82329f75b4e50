"""The "Design (a, α)" section of the Design tab: a, α, preset, KCI threshold and evaluation resolution
("Apply design"), and the selected design's V_T, 1/V_T, Γ_pt, h range, KCI max and feasible points from
``POST /designs/evaluate``; also the evaluation of the Table I designs shown on both front plots."""

from __future__ import annotations

import math

from rpsp.model import TABLE_I_DESIGNS

from ..client import ApiError
from ..state import log
from .common import Panel, fmt


class DesignPanel(Panel):
    """Typing a design in, and the selected design's objectives."""

    def build(self) -> None:
        g, st = self.gui, self.state
        with g.add_folder("Design (a, α)", expand_by_default=True):
            self.num_a = g.add_number("a (m)", st.a, min=0.45, max=1.5, step=0.01)
            self.num_alpha = g.add_number("α (rad)", st.alpha, min=0.0, max=round(math.pi / 2, 4), step=0.01)
            self.dd_preset = g.add_dropdown("Preset", ["default", "paper"], initial_value="default")
            self.num_kci = g.add_number("KCI threshold", 0.05, min=0.0, max=1.0, step=0.01,
                                        hint="kci_min (eq. 96g); the preset's value unless changed")
            self.dd_res = g.add_dropdown("Evaluation resolution", ["coarse", "standard", "fine"],
                                         initial_value="coarse")
            g.add_button("Apply design").on_click(lambda _: self.run(self.apply_inputs))
        self.md_design = g.add_markdown("")

    @property
    def resolution(self) -> str:
        """The evaluation resolution chosen in this panel."""
        return self.dd_res.value

    def apply_inputs(self) -> None:
        st = self.state
        st.preset = self.dd_preset.value
        st.kci_min = float(self.num_kci.value)
        self.session.set_design(float(self.num_a.value), float(self.num_alpha.value))

    def show_selected(self) -> None:
        """The inputs show the selected design."""
        self.num_a.value, self.num_alpha.value = round(self.state.a, 4), round(self.state.alpha, 4)

    def evaluate(self, a: float, alpha: float) -> dict:
        """The API's evaluation of (a, α) with the selected preset and KCI, at this panel's resolution."""
        return self.shared.evaluate(self.state.design(a, alpha), self.resolution)

    def evaluate_selected(self, force: bool = False) -> None:
        """Evaluate the selected design; its objectives mark the fronts (replacing known ones if ``force``)."""
        st = self.state
        a, alpha = st.a, st.alpha
        ev = self.evaluate(a, alpha)
        if (a, alpha) != (st.a, st.alpha):
            return  # another design was selected meanwhile
        if st.selected_eval is None or force:
            st.selected_eval = {"a": a, "alpha": alpha, "inv_volume": ev.get("inv_volume"),
                                "gamma_pt": ev.get("gamma_pt")}
        self.show_evaluation(ev)
        hr = ev.get("h_range")
        if hr and hr[0] is not None and hr[1] is not None:
            self.session.panels.workspace.num_ws_h.value = round((hr[0] + hr[1]) / 2, 3)
        self.session.panels.front.refresh()

    def show_evaluation(self, ev: dict) -> None:
        """The selected design's objectives, here and in the Workspace tab."""
        st = self.state
        hr = ev.get("h_range") or [None, None]
        empty = f" — **empty workspace**: {ev.get('empty_reason') or ''}" if ev.get("empty") else ""
        self.md_design.content = (
            f"**Selected design** a = {st.a:.4f} m, α = {st.alpha:.4f} rad, preset `{st.preset}`{empty}\n\n"
            f"| V_T (m·rad³) | 1/V_T | Γ_pt | h range (m) | KCI max | feasible pts |\n|---|---|---|---|---|---|\n"
            f"| {fmt(ev.get('volume'))} | {fmt(ev.get('inv_volume'))} | {fmt(ev.get('gamma_pt'))} | "
            f"{fmt(hr[0], 3)} – {fmt(hr[1], 3)} | {fmt(ev.get('kci_max'))} | {fmt(ev.get('n_feasible'))} |\n\n"
            f"_resolution {self.resolution}; {'cached' if ev.get('cached') else 'computed'} by the API_")
        self.session.panels.workspace.md_ws.content = self.md_design.content

    def evaluate_table_i(self) -> None:
        """The five Table I designs' objectives (None where the API fails), drawn on both front plots."""
        out = []
        for label, (a, alpha) in TABLE_I_DESIGNS.items():
            try:
                ev = self.evaluate(a, alpha)
                out.append({"label": label, "a": a, "alpha": alpha, "inv_volume": ev.get("inv_volume"),
                            "gamma_pt": ev.get("gamma_pt")})
            except ApiError as exc:  # that design stays unmarked; the others are still shown
                log.warning("Table I %s: %s", label, exc)
                out.append({"label": label, "a": a, "alpha": alpha, "inv_volume": None, "gamma_pt": None})
        self.state.table_i = out
        self.session.panels.front.refresh()
