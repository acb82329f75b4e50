"""The Motion tab: the paper's trajectory (eq. 98) or an uploaded CSV, "Load motion" (``POST
/dynamics/inverse`` then ``/kinematics/inverse`` on its poses), Play/Pause and the time slider animating the
machine, and plotly plots of the actuator forces, stroke rates and input power against time."""

from __future__ import annotations

import io
import time

import numpy as np

from .. import plots
from ..drawing import frames
from .common import Panel, fmt
from .pose import bad_legs, leg_reasons

#: Seconds between two frames of the playback.
FRAME_S = 0.05


def parse_csv(content: bytes) -> tuple[np.ndarray, np.ndarray]:
    """A motion CSV: columns ``t, h, phi_x, phi_y, phi_z`` (s, m, rad), optional header line."""
    text = content.decode("utf-8-sig", errors="replace")
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if lines:
        try:
            [float(x) for x in lines[0].replace(";", ",").split(",")]
        except ValueError:
            lines = lines[1:]
    data = np.loadtxt(io.StringIO("\n".join(lines).replace(";", ",")), delimiter=",", ndmin=2)
    if data.shape[1] != 5:
        raise ValueError(f"the CSV needs 5 columns t,h,phi_x,phi_y,phi_z; got {data.shape[1]}")
    if len(data) < 4:
        raise ValueError("the CSV needs at least 4 samples")
    return data[:, 0], data[:, 1:]


def _t(x) -> str:
    return "—" if x is None else f"{float(x):.2f}"


def violation_summary(violations: dict | None) -> str:
    """The motion's violated constraints and when, from the API's ``{name: [[t_from, t_to], ...]}`` (s):
    ``"stroke_min violated over 0.00–6.28 s"``; ``"none"`` when nothing is violated."""
    parts = []
    for name, intervals in (violations or {}).items():
        spans = [iv for iv in intervals or [] if iv and len(iv) == 2]
        if not spans:
            continue
        when = ", ".join(f"{_t(t0)}–{_t(t1)}" for t0, t1 in spans[:6])
        more = f" and {len(spans) - 6} more intervals" if len(spans) > 6 else ""
        parts.append(f"{name} violated over {when} s{more}")
    return "; ".join(parts) or "none"


class MotionPanel(Panel):
    """The loaded motion lives in ``state.motion``; playback is a chain of timed steps on the executor."""

    def build(self) -> None:
        g = self.gui
        self.uploaded: tuple[np.ndarray, np.ndarray] | None = None
        self.playing = False
        self._play_run = 0  # which Play press the running chain of steps belongs to
        self.md_motion_head = ""
        self.dd_traj = g.add_dropdown("Trajectory", ["paper (eq. 98)", "uploaded CSV"],
                                      initial_value="paper (eq. 98)")
        self.btn_upload = g.add_upload_button("Upload CSV (t,h,φx,φy,φz)", mime_type="text/csv,.csv,text/plain")
        self.btn_upload.on_upload(self._on_upload)
        self.num_samples = g.add_number("Samples", 120, min=4, max=20000, step=1)
        g.add_button("Load motion").on_click(lambda _: self.run(self.load))
        self.btn_play = g.add_button("Play", icon=None, disabled=True)
        self.btn_play.on_click(lambda _: self.toggle_play())
        self.sl_t = g.add_slider("t (s)", 0.0, 1.0, 0.01, 0.0, disabled=True)
        self.sl_t.on_update(self._on_time_slider)
        self.md_motion = g.add_markdown("Load a motion to see forces, stroke rates and power.")
        self.plot_force = self.plot_rate = self.plot_power = None
        if plots.HAVE_PLOTLY:
            e = plots.empty_figure("no motion loaded")
            for name in ("plot_force", "plot_rate", "plot_power"):
                self.defer_plot(name, e, 1.5, "")

    def plots_ready(self) -> None:
        if self.state.motion is not None and self.plot_force is not None:
            self._show_plots(self.state.motion["dyn"])

    def _show_plots(self, dyn: dict) -> None:
        f1, f2, f3 = plots.dynamics_figures(dyn)
        self.plot_force.figure, self.plot_rate.figure, self.plot_power.figure = f1, f2, f3

    def design_changing(self) -> None:
        """A new design is being selected (``state.motion`` is dropped): stop the playback."""
        self.playing = False

    def design_changed(self) -> None:
        """The loaded motion belonged to the previous design: nothing to play until the next load."""
        self.btn_play.disabled = True
        self.sl_t.disabled = True

    def _on_upload(self, event) -> None:
        f = self.btn_upload.value
        try:
            self.uploaded = parse_csv(f.content)
        except ValueError as exc:
            self.session.error(f"{f.name}: {exc}")
            return
        self.dd_traj.value = "uploaded CSV"
        self.md_motion.content = f"uploaded `{f.name}`: {len(self.uploaded[0])} samples — press Load motion"

    def load(self) -> None:
        st = self.state
        self.playing = False
        if self.dd_traj.value == "uploaded CSV":
            if self.uploaded is None:
                raise ValueError("no CSV uploaded yet")
            t, q = self.uploaded
            traj = {"kind": "samples", "t": t.tolist(), "q": q.tolist()}
        else:
            traj = {"kind": "paper"}
        design, model = st.design(), st.model
        dyn = self.api.inverse_dynamics(design, traj, int(self.num_samples.value))
        q = np.asarray([[np.nan if x is None else x for x in row] for row in dyn["q"]], float)
        ik = self.api.inverse_kinematics(design, q.tolist())
        frs = frames(model, q)
        t = np.asarray(dyn["t"], float)
        st.motion = {"t": t, "q": q, "frames": frs, "ik": ik, "dyn": dyn, "model": model}
        if self.plot_force is not None:
            self._show_plots(dyn)
        sing = [x for x in dyn.get("singular_times", []) if x is not None]
        self.md_motion_head = (
            f"{len(t)} samples over {t[0]:.2f}–{t[-1]:.2f} s; P_max = {fmt(dyn.get('power_max'), 1)} W, "
            f"P_min = {fmt(dyn.get('power_min'), 1)} W; singular instants: "
            f"{', '.join(f'{x:.3f}' for x in sing[:8]) or 'none'}; "
            f"violations: {violation_summary(dyn.get('violations'))}")
        self.sl_t.min, self.sl_t.max = float(t[0]), float(t[-1])
        self.sl_t.step = float((t[-1] - t[0]) / max(len(t) - 1, 1))
        self.sl_t.disabled = False
        self.btn_play.disabled = False
        self.sl_t.value = float(t[0])
        self.show_frame(0)

    def _frame_index(self, tv: float) -> int:
        t = self.state.motion["t"]
        return int(np.clip(np.searchsorted(t, tv - 1e-12), 0, len(t) - 1))

    def _on_time_slider(self, event) -> None:
        if self.state.motion is not None:
            self.show_frame(self._frame_index(float(self.sl_t.value)))

    def show_frame(self, i: int) -> None:
        """The machine, forces, power and strokes at the motion's i-th sample."""
        st = self.state
        m = st.motion
        if m is None or m["model"] is not st.model:
            return
        ik, dyn = m["ik"], m["dyn"]
        row = {k: ik[k][i] for k in ("strokes", "slider_offsets", "kci", "feasible", "violations")}
        view = self.session.view
        with st.view_lock:
            if view.model is not m["model"]:
                return
            with self.client.atomic():
                view.update(m["frames"][i], bad_legs(row, m["model"]), leg_reasons(row, m["model"]))
        F = dyn["forces"][i]
        violated = ("" if row["feasible"] else
                    f" — <span style='color:#d00'>violated: {', '.join(row['violations'])}</span>")
        self.md_motion.content = (
            self.md_motion_head + f"\n\n**t = {m['t'][i]:.3f} s** — F = [{', '.join(fmt(x, 1) for x in F)}] N, "
            f"P = {fmt(dyn['power_total'][i], 1)} W, strokes = [{', '.join(fmt(x, 3) for x in row['strokes'])}] m"
            + violated)

    # ---- playback --------------------------------------------------------------------------------------
    def toggle_play(self) -> None:
        m = self.state.motion
        if m is None:
            return
        if self.playing:
            self.playing = False
            self.btn_play.label = "Play"
            return
        self.playing = True
        self.btn_play.label = "Pause"
        self._play_run += 1
        t = m["t"]
        t_wall0 = time.perf_counter() - (float(self.sl_t.value) - t[0])  # resume where the slider stands
        self.run(self._play_step, self._play_run, m, t_wall0)

    def _play_step(self, run: int, m: dict, t_wall0: float) -> None:
        """One frame of playback in real time (looping), then the next in ``FRAME_S``."""
        if run != self._play_run:
            return  # Pause then Play again: a newer chain plays
        if not (self.playing and not self.state.closed and self.state.motion is m):
            self.btn_play.label = "Play"
            return
        t = m["t"]
        tv = t[0] + (time.perf_counter() - t_wall0)
        if tv > t[-1]:
            t_wall0 = time.perf_counter()
            tv = t[0]
        self.sl_t.value = float(t[self._frame_index(tv)])
        self.state.after(FRAME_S, self._play_step, run, m, t_wall0)
