"""The Compare tab: a second design (from the dropdown, or typed a₂, α₂) beside the selected one — V_T,
1/V_T, Γ_pt, h range, KCI max, feasible points, strokes at the current pose and that pose's feasibility —
and marked on both front plots ("Compare", "Clear comparison")."""

from __future__ import annotations

import math

from .common import NONE, Panel, fmt

ROWS = ["a (m)", "α (rad)", "V_T (m·rad³)", "1/V_T", "Γ_pt", "h range (m)", "KCI max", "feasible pts",
        "strokes at pose (m)", "pose feasible"]


def _column(ev: dict, ik: dict, a: float, alpha: float) -> list[str]:
    """One design's column of the comparison table (evaluation ``ev``, inverse kinematics ``ik`` at the pose)."""
    hr = ev.get("h_range") or [None, None]
    s = ik["strokes"][0]
    return [f"{a:.4f}", f"{alpha:.4f}", fmt(ev.get("volume")), fmt(ev.get("inv_volume")),
            fmt(ev.get("gamma_pt")), f"{fmt(hr[0], 3)} – {fmt(hr[1], 3)}", fmt(ev.get("kci_max")),
            fmt(ev.get("n_feasible")), ", ".join(fmt(x, 3) for x in s),
            "yes" if ik["feasible"][0] else "no: " + ", ".join(ik["violations"][0])]


class ComparePanel(Panel):
    """The compared design's objectives live in ``state.compare_eval``."""

    def build(self) -> None:
        g = self.gui
        self.dd_cmp = g.add_dropdown("Compare with", [NONE])
        self.num_a2 = g.add_number("a₂ (m)", 0.96, min=0.45, max=1.5, step=0.01)
        self.num_alpha2 = g.add_number("α₂ (rad)", 0.69, min=0.0, max=round(math.pi / 2, 4), step=0.01)
        self.dd_cmp.on_update(self._on_dropdown)
        g.add_button("Compare").on_click(lambda _: self.run(self.compare))
        g.add_button("Clear comparison").on_click(lambda _: self.clear())
        self.md_cmp = g.add_markdown("")

    def set_options(self, labels: list[str]) -> None:
        """The dropdown lists the Front design dropdown's entries."""
        self.dd_cmp.options = labels

    def _on_dropdown(self, event) -> None:
        label = self.dd_cmp.value
        options = self.session.panels.front.options
        if label in options and label != NONE:
            a, alpha, _ = options[label]
            self.num_a2.value, self.num_alpha2.value = round(a, 4), round(alpha, 4)

    def compare(self) -> None:
        st, design = self.state, self.session.panels.design
        a1, al1, pose = st.a, st.alpha, st.pose
        a2, al2 = float(self.num_a2.value), float(self.num_alpha2.value)
        ev1, ev2 = design.evaluate(a1, al1), design.evaluate(a2, al2)
        ik1 = self.api.inverse_kinematics(st.design(a1, al1), [pose])
        ik2 = self.api.inverse_kinematics(st.design(a2, al2), [pose])
        st.compare_eval = {"a": a2, "alpha": al2, "inv_volume": ev2.get("inv_volume"),
                           "gamma_pt": ev2.get("gamma_pt")}
        if st.selected_eval is None:
            st.selected_eval = {"a": a1, "alpha": al1, "inv_volume": ev1.get("inv_volume"),
                                "gamma_pt": ev1.get("gamma_pt")}
        c1, c2 = _column(ev1, ik1, a1, al1), _column(ev2, ik2, a2, al2)
        rows = "\n".join(f"| {n} | {x} | {y} |" for n, x, y in zip(ROWS, c1, c2))
        # marks first, table last: the table's appearance tells a user (and the browser test) the marks are drawn
        self.session.panels.front.refresh()
        self.md_cmp.content = ("| | selected (yellow) | compared (magenta) |\n|---|---|---|\n" + rows +
                               f"\n\n_pose {[round(x, 3) for x in pose]}, resolution {design.resolution}_")

    def clear(self) -> None:
        self.state.compare_eval = None
        self.md_cmp.content = ""
        self.run(self.session.panels.front.refresh)
