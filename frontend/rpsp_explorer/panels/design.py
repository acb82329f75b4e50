"""The "Design (a, α)" section of the Design tab: a, α (and one slider per further variable of a selected
N-variable design, bounded by its job's bounds), preset, KCI threshold and evaluation resolution ("Apply design"), and the selected design's V_T, 1/V_T, Γ_pt, h range, KCI max and feasible points from
``POST /designs/evaluate``; also the evaluation of the Table I designs shown on both front plots."""

from __future__ import annotations

import math
import time

from rpsp.model import TABLE_I_DESIGNS

from .. import nvar
from ..client import ApiError
from ..client import design as design_obj
from ..state import Latest, log
from .common import Panel, fmt, out_of_range

#: Resolution of the numbers while a design slider moves, and once it rests (``REST_S`` without a move).
LIVE_RESOLUTION = "coarse"
REST_RESOLUTION = "standard"
REST_S = 0.3


def pm(value, error, nd: int = 4) -> str:
    """``value ± error`` (one σ) when the API gave an error estimate, both to the decimal of the error's
    second significant digit (``0.022947 ± 0.000032``); else the value alone."""
    if value is None or error is None or not math.isfinite(error) or not math.isfinite(value):
        return fmt(value, nd)
    if error <= 0:
        return f"{fmt(value, nd)} ± 0"
    digits = min(10, max(0, 1 - math.floor(math.log10(error))))
    return f"{value:.{digits}f} ± {error:.{digits}f}"


class DesignPanel(Panel):
    """Typing a design in, and the selected design's objectives."""

    def build(self) -> None:
        g, st = self.gui, self.state
        with g.add_folder("Design (a, α)", expand_by_default=True):
            # live design: dragging redraws the machine on every move and evaluates at coarse (the newest
            # value only, one request at a time); at rest the numbers refine to standard
            self.sl_a = g.add_slider("a (m)", 0.45, 1.5, 0.005, st.a)
            self.sl_alpha = g.add_slider("α (rad)", 0.0, round(math.pi / 2, 4), 0.005, st.alpha)
            self.sl_a.on_update(self._on_slider)
            self.sl_alpha.on_update(self._on_slider)
            # one slider per further variable of a selected N-variable design (hidden for an (a, α) design)
            self.fold_vars = g.add_folder("Design variables of the job", expand_by_default=True, visible=False)
            #: name -> slider of the shown further variables; the (name, lo, hi) they were made for
            self.var_sliders: dict = {}
            self._var_key: tuple = ()
            self.dd_preset = g.add_dropdown("Preset", ["default", "paper"], initial_value="default")
            self.num_kci = g.add_number("KCI threshold", 0.05, min=0.0, max=1.0, step=0.01,
                                        hint="kci_min (eq. 96g); the preset's value unless changed")
            self.dd_res = g.add_dropdown("Evaluation resolution", ["coarse", "standard", "fine"],
                                         initial_value="coarse")
            g.add_button("Apply design").on_click(lambda _: self.run(self.apply_inputs))
        self.md_design = g.add_markdown("")
        self.live = Latest(st, self._live_work, self._live_rest, REST_S)
        self._refined_seq = 0

    # ---- live design (the a and α sliders) -------------------------------------------------------------
    def _on_slider(self, event) -> None:
        if event.client is None:  # set from Python (a design selected elsewhere)
            return
        a, alpha = (float(h[0]) if (h := out_of_range(s)) else float(s.value) for s in (self.sl_a, self.sl_alpha))
        if (a, alpha) == (self.state.a, self.state.alpha):
            return
        self.session.preview_design(a, alpha)  # drawn now, at the current pose
        self.live.submit(self._live_value(a, alpha))

    def _on_var_slider(self, event, name: str) -> None:
        """A further variable's slider moved: the design's parameter, then the same live path as a and α."""
        if event.client is None:
            return
        h = self.var_sliders.get(name)
        if h is None:
            return
        v = float(hit[0]) if (hit := out_of_range(h)) else float(h.value)
        st = self.state
        with st.lock:
            if st.design_params.get(name) == v:
                return
            st.design_params = {**st.design_params, name: v}
        self.session.preview_design(st.a, st.alpha)  # the machine of the new parameters (model_for with them)
        self.live.submit(self._live_value(st.a, st.alpha))

    def _live_value(self, a: float, alpha: float) -> tuple:
        """What the live path evaluates: (a, α, the design's parameters as sorted pairs)."""
        return float(a), float(alpha), tuple(sorted((self.state.params() or {}).items()))

    def _live_design(self, value: tuple) -> dict:
        a, alpha, params = value
        return design_obj(a, alpha, self.state.preset, dict(params) or None)

    def _is_current(self, value: tuple) -> bool:
        return value == self._live_value(self.state.a, self.state.alpha)

    def _live_work(self, design: tuple, seq: int) -> None:
        """The newest dragged design at coarse; shown unless its refined numbers are already up."""
        a, alpha = design[:2]
        t0 = time.perf_counter()
        ev = self.shared.evaluate(self._live_design(design), LIVE_RESOLUTION)
        self.state.timings.setdefault("live_eval_s", []).append(time.perf_counter() - t0)
        if seq <= self._refined_seq:
            return  # the refined numbers of this or a later move are up (answers come in move order)
        self.show_evaluation(ev, a, alpha, f"{LIVE_RESOLUTION}…")
        self.session.panels.pose.set_h_range(ev.get("h_range"))
        self._mark(ev, a, alpha, refresh=False)

    def _live_rest(self, design: tuple, seq: int) -> None:
        """The slider rests: the same design at standard (or fine when chosen), marked so."""
        a, alpha = design[:2]
        res = self.resolution if self.resolution == "fine" else REST_RESOLUTION
        ev = self.shared.evaluate(self._live_design(design), res)
        if seq != self.live.seq or not self._is_current(design):
            return  # moved again meanwhile
        self._refined_seq = seq
        self.show_evaluation(ev, a, alpha, res)
        self.session.panels.pose.set_h_range(ev.get("h_range"))
        self._mark(ev, a, alpha, refresh=True)

    def _mark(self, ev: dict, a: float, alpha: float, refresh: bool) -> None:
        """The dragged design's objectives mark the fronts (the 3D mark only while it moves)."""
        st = self.state
        st.selected_eval = {"a": a, "alpha": alpha, "inv_volume": ev.get("inv_volume"),
                            "gamma_pt": ev.get("gamma_pt")}
        if refresh:
            self.session.panels.front.refresh()
        else:
            from ..drawing import SELECTED
            with self.client.atomic():
                self.session.front3d.mark("selected", st.selected_eval, SELECTED)

    @property
    def resolution(self) -> str:
        """The evaluation resolution chosen in this panel."""
        return self.dd_res.value

    def apply_inputs(self) -> None:
        st = self.state
        st.preset = self.dd_preset.value
        st.kci_min = float(self.num_kci.value)
        self.session.set_design(float(self.sl_a.value), float(self.sl_alpha.value))

    def show_selected(self) -> None:
        """The inputs show the selected design (one slider per further variable of an N-variable design)."""
        self.sl_a.value, self.sl_alpha.value = round(self.state.a, 4), round(self.state.alpha, 4)
        self.show_variables()

    def show_variables(self) -> None:
        """A slider per variable of the selected design's job but a and α (the Spec tab's shown job; bounds
        from the job), at the design's values; none, and the folder hidden, for an (a, α) design."""
        job = nvar.shown_job(self.session)
        rows = nvar.slider_variables(job[1], self.state.design_params) if job is not None else []
        key = tuple((n, lo, hi) for n, lo, hi, _ in rows)
        with self.lock:
            if key != self._var_key:
                for h in self.var_sliders.values():
                    h.remove()
                self.var_sliders = {}
                space = getattr(vars(self.session.panels).get("spec"), "space", None)
                with self.fold_vars:
                    for n, lo, hi, v in rows:
                        unit = space.unit(n) if space is not None else ""
                        h = self.gui.add_slider(f"{n} ({unit})" if unit else n, lo, hi, nvar.slider_step(lo, hi),
                                                min(max(v, lo), hi), hint=f"{n}: the job's bounds [{lo:g}, {hi:g}]")
                        h.on_update(self._range_guard)
                        h.on_update(lambda e, name=n: self._on_var_slider(e, name))
                        self.var_sliders[n] = h
                self._var_key = key
            else:
                for n, lo, hi, v in rows:
                    self.var_sliders[n].value = min(max(v, lo), hi)
            self.fold_vars.visible = bool(rows)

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
        self.show_evaluation(ev, a, alpha, self.resolution)
        hr = ev.get("h_range")
        if hr and hr[0] is not None and hr[1] is not None:
            self.session.panels.workspace.num_ws_h.value = round((hr[0] + hr[1]) / 2, 3)
            self.session.panels.pose.set_h_range(hr)
        self.session.panels.front.refresh()

    def show_evaluation(self, ev: dict, a: float | None = None, alpha: float | None = None,
                        label: str | None = None) -> None:
        """Design (a, α)'s objectives (the selected design's by default), here and in the Workspace tab;
        ``label`` names the resolution, e.g. ``coarse…`` while a slider moves, ``standard`` once refined.
        V_T and Γ_pt carry ± one σ when the API estimates their error."""
        st = self.state
        a = st.a if a is None else a
        alpha = st.alpha if alpha is None else alpha
        hr = ev.get("h_range") or [None, None]
        empty = f" — **empty workspace**: {ev.get('empty_reason') or ''}" if ev.get("empty") else ""
        sigma = " (± one σ, the API's error estimate)" if ev.get("volume_error") is not None else ""
        extra = "".join(f", {n} = {st.design_params[n]:.4g}" for n in self.var_sliders if n in st.design_params)
        self.md_design.content = (
            f"**Selected design** a = {a:.4f} m, α = {alpha:.4f} rad{extra}, preset `{st.preset}`{empty} "
            f"— **({label or self.resolution})**\n\n"
            f"| V_T (m·rad³) | 1/V_T | Γ_pt | h range (m) | KCI max | feasible pts |\n|---|---|---|---|---|---|\n"
            f"| {pm(ev.get('volume'), ev.get('volume_error'))} | {fmt(ev.get('inv_volume'))} | "
            f"{pm(ev.get('gamma_pt'), ev.get('gamma_pt_error'))} | "
            f"{fmt(hr[0], 3)} – {fmt(hr[1], 3)} | {fmt(ev.get('kci_max'))} | {fmt(ev.get('n_feasible'))} |\n\n"
            f"_resolution ({label or self.resolution}){sigma}; "
            f"{'cached' if ev.get('cached') else 'computed'} by the API_")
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
