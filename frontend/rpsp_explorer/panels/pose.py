"""The Pose tab: sliders h, φx, φy, φz and "Reset pose"; each move goes to ``POST /kinematics/inverse``
and the manipulator is redrawn (legs red where the API's numbers break a limit), with the table of strokes
s_i, offsets b_i, the KCI and the violated constraints."""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence

import numpy as np

from ..drawing import frames
from ..state import NEUTRAL_PHI_Z
from .common import Panel, Wiring, fmt, out_of_range

#: The h slider spans the design's feasible h range widened by this much on each side (m), at least, or by
#: ``H_MARGIN_FRACTION`` of the range when that is more: room to see where the workspace ends.
H_MARGIN_M = 0.15
H_MARGIN_FRACTION = 0.25


def leg_reasons(row: dict | None, model) -> list[str | None]:
    """Why each leg is out of its limits, from the API's numbers (None for a leg within them): its stroke or
    slider offset against the model's limits, or undefined (no inverse-kinematics solution)."""
    if row is None:
        return [None] * 4
    out: list[str | None] = []
    for i in range(4):
        s, b = row["strokes"][i], row["slider_offsets"][i]
        why = []
        if s is None:
            why.append("stroke undefined (no solution)")
        elif s > model.s_max:
            why.append(f"s = {s:.3f} > s_max {model.s_max:.3f} m")
        elif s < model.s_min:
            why.append(f"s = {s:.3f} < s_min {model.s_min:.3f} m")
        if b is None:
            why.append("block offset undefined (the block cannot reach its guide)")
        elif b > model.b_max:
            why.append(f"b = {b:.3f} > b_max {model.b_max:.3f} m")
        elif b < model.b_min:
            why.append(f"b = {b:.3f} < b_min {model.b_min:.3f} m")
        out.append(f"leg {i + 1}: " + "; ".join(why) if why else None)
    return out


def bad_legs(row: dict | None, model) -> list[bool]:
    """Which legs to paint red, from the API's numbers: a stroke or offset outside the model's limits (or
    undefined) marks that leg; a pose-wide violation (tilt, joint angle, KCI) marks all four."""
    if row is None:
        return [False] * 4
    bad = [r is not None for r in leg_reasons(row, model)]
    if not row["feasible"] and not any(bad):
        bad = [True] * 4
    return bad


def draw_manipulator(session: Wiring, q: Sequence[float], row: dict | None, model=None) -> str | None:
    """Place the session's manipulator of ``model`` (the selected one by default) at pose ``q``, legs red
    per :func:`bad_legs` (a leg out of its limits drawn as its axis A_i → B_i with the reason beside it);
    skipped while a new design is being drawn. Returns why nothing was drawn when the core's geometry has no
    solution at ``q`` (else None)."""
    st = session.state
    model = model or st.model
    try:
        fr = frames(model, np.asarray(q))[0]
    except ValueError as exc:
        return f"the machine is not drawn at this pose: {exc}"
    with st.view_lock:
        if session.view.model is not model:
            return None  # a new design is being drawn
        with session.client.atomic():
            session.view.update(fr, bad_legs(row, model), leg_reasons(row, model))
    return None


class PosePanel(Panel):
    """Slider moves are coalesced: one thread per session sends only the latest pose to the API."""

    def build(self) -> None:
        g = self.gui
        h, px, py, pz = self.state.pose
        self._request: tuple[list[float], float] | None = None
        self._event = threading.Event()
        self.sl_h = g.add_slider("h (m)", 1.0, 3.0, 0.005, h)  # until the design's h range is known
        self.sl_px = g.add_slider("φx (rad)", -0.8, 0.8, 0.005, px)
        self.sl_py = g.add_slider("φy (rad)", -0.8, 0.8, 0.005, py)
        self.sl_pz = g.add_slider("φz (rad)", -1.57, 1.57, 0.005, pz)
        for s in self.sliders:
            s.on_update(self._on_slider)
        g.add_button("Reset pose").on_click(lambda _: self.reset())
        self.md_pose = g.add_markdown("")

    @property
    def sliders(self) -> tuple:
        return self.sl_h, self.sl_px, self.sl_py, self.sl_pz

    def start(self) -> None:
        """Start the session's pose thread (it ends when the session closes)."""
        threading.Thread(target=self._worker, daemon=True, name=f"explorer-{self.state.name}-pose").start()

    def close(self) -> None:
        self._event.set()

    def _on_slider(self, event) -> None:
        if event.client is None:  # set from Python (reset / motion)
            return
        q = []
        for s in self.sliders:
            hit = out_of_range(s)  # a typed value beyond the slider: the nearest end (announced by the guard)
            q.append(float(hit[0] if hit else s.value))
        self.request(q)

    def set_h_range(self, h_range: Sequence[float | None] | None) -> None:
        """The h slider spans the design's feasible h range (from its evaluation) plus a margin; a pose
        outside the new span moves to its nearest end, and the page says so."""
        if not h_range or h_range[0] is None or h_range[1] is None:
            return
        lo, hi = float(h_range[0]), float(h_range[1])
        m = max(H_MARGIN_M, H_MARGIN_FRACTION * (hi - lo))
        s = self.sl_h
        new_lo, new_hi = round(lo - m, 3), round(hi + m, 3)
        if (s.min, s.max) == (new_lo, new_hi):
            return
        s.min, s.max = new_lo, new_hi
        h = self.state.pose[0]
        if not (new_lo <= h <= new_hi):
            h2 = min(max(h, new_lo), new_hi)
            s.value = h2
            self.session.notice(f"h = {h:.3f} m is outside this design's h range {lo:.3f} … {hi:.3f} m "
                                f"(± {m:.2f} m): moved to {h2:.3f} m")
            self.request([h2, *self.state.pose[1:]])

    def reset(self) -> None:
        """Back to the neutral orientation at the Workspace tab's slice height."""
        q = [float(self.session.panels.workspace.num_ws_h.value), 0.0, 0.0, NEUTRAL_PHI_Z]
        for s, v in zip(self.sliders, q):
            s.value = v
        self.request(q)

    def request(self, q: Sequence[float]) -> None:
        """Show pose ``q`` (replacing a request not yet sent)."""
        with self.state.lock:
            self._request = (list(q), time.perf_counter())
        self._event.set()

    def _worker(self) -> None:
        st = self.state
        while not st.closed:
            if not self._event.wait(0.5):
                continue
            self._event.clear()
            if st.closed:
                break
            with st.lock:
                req = self._request
            if req is None:
                continue
            try:
                self._apply(*req)
            except ValueError as exc:  # the pose, not the API: say which
                st.fail(exc, "pose", f"pose {req[0]}: {exc}")
            except Exception as exc:  # noqa: BLE001 - reported, and the thread keeps serving
                st.fail(exc, "pose")

    def _apply(self, q: list[float], t_req: float) -> None:
        st = self.state
        design, model = st.design(), st.model
        ik = self.api.inverse_kinematics(design, [q])
        row = {k: ik[k][0] for k in ("strokes", "slider_offsets", "kci", "feasible", "violations")}
        st.pose, st.last_ik = q, row
        not_drawn = self.draw(q, row, model)
        self._show_table(q, row, design, model, not_drawn)
        st.timings["pose_latency_s"].append(time.perf_counter() - t_req)

    def draw(self, q: Sequence[float], row: dict | None, model=None) -> str | None:
        return draw_manipulator(self.session, q, row, model)

    def _show_table(self, q: list[float], row: dict, design: dict, model=None,
                    not_drawn: str | None = None) -> None:
        viol = row["violations"]
        state = ("**feasible**" if row["feasible"] else
                 f"<span style='color:#d00'>**INFEASIBLE — violated: {', '.join(viol) or 'unknown'}**</span>")
        lines = [f"pose q = [{q[0]:.3f}, {q[1]:.3f}, {q[2]:.3f}, {q[3]:.3f}] — {state}", "",
                 "| leg | stroke s_i (m) | slider b_i (m) |", "|---|---|---|"]
        for i in range(4):
            lines.append(f"| {i + 1} | {fmt(row['strokes'][i])} | {fmt(row['slider_offsets'][i])} |")
        lines += ["", f"KCI = {fmt(row['kci'])}  (design a={design['a']:.3f}, α={design['alpha']:.3f})"]
        reasons = [r for r in leg_reasons(row, model or self.state.model) if r]
        if reasons:  # the red legs are drawn as their axes A_i → B_i: say why
            lines += ["", "Legs out of their limits (drawn red along A_i → B_i): " + "; ".join(reasons)]
        elif not row["feasible"]:
            lines += ["", "Every leg is within its limits; the pose-wide constraint above paints all four red."]
        if not_drawn:
            lines += ["", f"_{not_drawn}_"]
        self.md_pose.content = "\n".join(lines)
