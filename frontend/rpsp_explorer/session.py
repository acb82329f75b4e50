"""One browser's explorer: its own GUI panels (``client.gui``), its own 3D scene (``client.scene``), its own
selected design, pose, job and motion — two engineers never fight over one slider.

Every displayed number (strokes, b_i, KCI, feasibility, violations, V_T, Γ_pt, forces, powers) comes from
the API; the scene's geometry comes from the core's pure inverse-kinematics helper (see drawing.py).
"""

from __future__ import annotations

import io
import math
import threading
import time
from typing import TYPE_CHECKING, Any

import numpy as np
import viser

from . import plots
from .client import ApiError, design as design_obj
from .drawing import (COMPARE, SELECTED, FrontPlot3D, ManipulatorView, WorkspaceCloud, frames, model_for)

if TYPE_CHECKING:  # pragma: no cover
    from .app import Shared

TABLE_I = {"mogeo_1": (0.83, 0.46), "mogeo_2": (0.96, 0.69), "mopso_1": (0.84, 0.45), "mopso_2": (0.99, 0.70),
           "non_optimal": (0.5, math.pi / 4)}
NONE = "(none)"
#: φz at which the four P-joint axes sit symmetrically about the R joints (r_i·e_i all equal)
NEUTRAL_PHI_Z = round(math.pi / 4, 3)
#: Initial camera (position, look-at, up) and vertical field of view (rad): machine, front and cloud in view.
CAMERA = ((0.2, -6.6, 2.5), (0.2, 0.0, 1.2), (0.0, 0.0, 1.0))
CAMERA_FOV = math.radians(55.0)
LEG_LIMITS = {"stroke": ("s_min", "s_max"), "slider": ("b_min", "b_max")}


def fmt(x: Any, nd: int = 4) -> str:
    if x is None:
        return "—"
    if isinstance(x, float) and not math.isfinite(x):
        return "—"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    return f"{x:.{nd}f}" if abs(x) >= 1e-3 or x == 0 else f"{x:.3e}"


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


class Session:
    def __init__(self, shared: "Shared", client: viser.ClientHandle):
        self.shared, self.client, self.api = shared, client, shared.api
        self.lock = threading.RLock()
        self.closed = False
        self.a, self.alpha, self.preset, self.kci_min = 0.83, 0.46, "default", None
        self.model = model_for(self.a, self.alpha)
        self.pose = [1.95, 0.0, 0.0, NEUTRAL_PHI_Z]
        self.front: list[dict] = []
        self.sweep_front: list[dict] | None = None
        self.front_title = ""
        self.table_i: list[dict] = []
        self.selected_eval: dict | None = None
        self.compare_eval: dict | None = None
        self.last_ik: dict | None = None
        self.job_id: str | None = None
        self.motion: dict | None = None
        self.uploaded: tuple[np.ndarray, np.ndarray] | None = None
        self.playing = False
        self.timings: dict[str, Any] = {"pose_latency_s": []}
        self._pose_req: tuple[list[float], float] | None = None
        self._pose_event = threading.Event()
        self._front_lock = threading.RLock()
        self._view_lock = threading.RLock()  # rebuild (new design) vs. pose/motion updates
        self._job_labels: dict[str, str] = {}
        self._front_options: dict[str, tuple[float, float, dict | None]] = {}

        t0 = time.perf_counter()
        self._build_scene()
        self._build_gui()
        self.timings["build_s"] = time.perf_counter() - t0
        threading.Thread(target=self._pose_worker, daemon=True, name=f"pose-{client.client_id}").start()
        threading.Thread(target=self._startup, daemon=True, name=f"start-{client.client_id}").start()

    # ================================================================================================
    # building
    # ================================================================================================
    def _build_scene(self) -> None:
        sc = self.client.scene
        sc.set_up_direction("+z")
        sc.add_grid("/grid", width=8, height=4, cell_size=0.25, section_size=1.0, position=(0.5, 0, -0.05))
        self.view = ManipulatorView(sc, self.model)
        self.front3d = FrontPlot3D(sc, on_pick=self._on_front_pick)
        self.cloud = WorkspaceCloud(sc)
        cam = self.client.camera
        cam.position, cam.look_at, cam.up_direction = CAMERA
        cam.fov = CAMERA_FOV
        self._draw_pose(self.pose, None)

    def _build_gui(self) -> None:
        g = self.client.gui
        self.md_status = g.add_markdown("**4RPSP+PS explorer** — connecting to the API…")
        tabs = g.add_tab_group()
        self._deferred: list[tuple[Any, Any, str, Any, float]] = []
        self.tab_design = tabs.add_tab("Design", icon=None)
        with self.tab_design:
            self._gui_design(g)
        with tabs.add_tab("Jobs"):
            self._gui_jobs(g)
        with tabs.add_tab("Pose"):
            self._gui_pose(g)
        self.tab_motion = tabs.add_tab("Motion")
        with self.tab_motion:
            self._gui_motion(g)
        with tabs.add_tab("Workspace"):
            self._gui_workspace(g)
        with tabs.add_tab("Compare"):
            self._gui_compare(g)

    def _gui_design(self, g) -> None:
        self.dd_front = g.add_dropdown("Front design", [NONE], hint="Designs of the shown front and Table I; "
                                       "or click a sphere in the 3D front plot.")
        self.dd_front.on_update(self._on_front_dropdown)
        self.dd_job = g.add_dropdown("Front of job", [NONE], hint="Which optimise/sweep job's front is shown.")
        self.dd_job.on_update(self._on_job_dropdown)
        g.add_button("Refresh jobs").on_click(lambda _: self._bg(self._refresh_jobs, True))
        self.plot_front = None
        self._defer_plot(g, "tab_design", "plot_front", plots.pareto_figure([], None, [], None, None), 1.3,
                         "(install plotly for the Pareto plot)")
        with g.add_folder("Design (a, α)", expand_by_default=True):
            self.num_a = g.add_number("a (m)", self.a, min=0.45, max=1.5, step=0.01)
            self.num_alpha = g.add_number("α (rad)", self.alpha, min=0.0, max=round(math.pi / 2, 4), step=0.01)
            self.dd_preset = g.add_dropdown("Preset", ["default", "paper"], initial_value="default")
            self.num_kci = g.add_number("KCI threshold", 0.05, min=0.0, max=1.0, step=0.01,
                                        hint="kci_min (eq. 96g); the preset's value unless changed")
            self.dd_res = g.add_dropdown("Evaluation resolution", ["coarse", "standard", "fine"],
                                         initial_value="coarse")
            g.add_button("Apply design").on_click(lambda _: self._bg(self._apply_design_inputs))
        self.md_design = g.add_markdown("")

    def _gui_jobs(self, g) -> None:
        self.dd_algo = g.add_dropdown("Algorithm", ["mogeo", "mopso", "nsga2", "sweep"], initial_value="mogeo")
        self.num_pop = g.add_number("Population", 8, min=2, max=500, step=1)
        self.num_iter = g.add_number("Iterations", 3, min=0, max=1000, step=1)
        self.num_seed = g.add_number("Seed", 0, min=0, step=1)
        self.num_na = g.add_number("Sweep n_a", 5, min=1, max=200, step=1)
        self.num_nalpha = g.add_number("Sweep n_α", 5, min=1, max=200, step=1)
        self.num_a_lo = g.add_number("a from (m)", 0.45, min=0.45, max=1.5, step=0.01)
        self.num_a_hi = g.add_number("a to (m)", 1.5, min=0.45, max=1.5, step=0.01)
        self.num_al_lo = g.add_number("α from (rad)", 0.0, min=0.0, max=1.5708, step=0.01)
        self.num_al_hi = g.add_number("α to (rad)", 1.5708, min=0.0, max=1.5708, step=0.01)
        self.dd_job_res = g.add_dropdown("Resolution", ["coarse", "standard", "fine", "custom"],
                                         initial_value="coarse")
        self.num_nh = g.add_number("custom n_h", 6, min=2, max=64, step=1)
        self.num_nphi = g.add_number("custom n_φ", 6, min=2, max=64, step=1)
        self.dd_job_preset = g.add_dropdown("Job preset", ["default", "paper"], initial_value="default")
        self.num_job_kci = g.add_number("Job KCI threshold", 0.05, min=0.0, max=1.0, step=0.01)
        self.btn_run = g.add_button("Run job", color="green")
        self.btn_run.on_click(lambda _: self._bg(self._run_job))
        self.btn_cancel = g.add_button("Cancel job", color="red", disabled=True)
        self.btn_cancel.on_click(lambda _: self._bg(self._cancel_job))
        self.progress = g.add_progress_bar(0.0, animated=False)
        self.md_job = g.add_markdown("No job started from this page.")

    def _gui_pose(self, g) -> None:
        h, px, py, pz = self.pose
        self.sl_h = g.add_slider("h (m)", 1.0, 3.0, 0.005, h)
        self.sl_px = g.add_slider("φx (rad)", -0.8, 0.8, 0.005, px)
        self.sl_py = g.add_slider("φy (rad)", -0.8, 0.8, 0.005, py)
        self.sl_pz = g.add_slider("φz (rad)", -1.57, 1.57, 0.005, pz)
        for s in (self.sl_h, self.sl_px, self.sl_py, self.sl_pz):
            s.on_update(self._on_pose_slider)
        g.add_button("Reset pose").on_click(lambda _: self._reset_pose())
        self.md_pose = g.add_markdown("")

    def _gui_motion(self, g) -> None:
        self.dd_traj = g.add_dropdown("Trajectory", ["paper (eq. 98)", "uploaded CSV"],
                                      initial_value="paper (eq. 98)")
        self.btn_upload = g.add_upload_button("Upload CSV (t,h,φx,φy,φz)", mime_type="text/csv,.csv,text/plain")
        self.btn_upload.on_upload(self._on_upload)
        self.num_samples = g.add_number("Samples", 120, min=4, max=20000, step=1)
        g.add_button("Load motion").on_click(lambda _: self._bg(self._load_motion))
        self.btn_play = g.add_button("Play", icon=None, disabled=True)
        self.btn_play.on_click(lambda _: self._toggle_play())
        self.sl_t = g.add_slider("t (s)", 0.0, 1.0, 0.01, 0.0, disabled=True)
        self.sl_t.on_update(self._on_time_slider)
        self.md_motion = g.add_markdown("Load a motion to see forces, stroke rates and power.")
        self.plot_force = self.plot_rate = self.plot_power = None
        if plots.HAVE_PLOTLY:
            e = plots.empty_figure("no motion loaded")
            for name in ("plot_force", "plot_rate", "plot_power"):
                self._defer_plot(g, "tab_motion", name, e, 1.5, "")

    def _defer_plot(self, g, tab: str, attr: str, fig, aspect: float, fallback: str) -> None:
        """A placeholder now; the plotly panel after the first scene update. Sending plotly.js (~4.6 MB)
        at connect delays the first 3D render by seconds on a slow machine."""
        if not plots.HAVE_PLOTLY:
            if fallback:
                g.add_markdown(fallback)
            return
        ph = g.add_markdown("_loading plot…_")
        self._deferred.append((tab, ph, attr, fig, aspect))

    def _create_deferred_plots(self) -> None:
        with self._front_lock:
            for tab, ph, attr, fig, aspect in self._deferred:
                with getattr(self, tab):
                    h = self.client.gui.add_plotly(fig, aspect=aspect, order=ph.order)
                ph.remove()
                setattr(self, attr, h)
            self._deferred = []
        if self.motion is not None and plots.HAVE_PLOTLY:
            f1, f2, f3 = plots.dynamics_figures(self.motion["dyn"])
            self.plot_force.figure, self.plot_rate.figure, self.plot_power.figure = f1, f2, f3

    def _gui_workspace(self, g) -> None:
        self.num_ws_h = g.add_number("Slice at h (m)", 1.95, min=0.5, max=3.5, step=0.01)
        self.num_ws_n = g.add_number("Grid per angle", 9, min=3, max=21, step=1)
        self.num_ws_range = g.add_number("Angle range ± (rad)", 0.6, min=0.05, max=1.5, step=0.05)
        g.add_button("Compute slice").on_click(lambda _: self._bg(self._workspace_slice))
        g.add_button("Evaluate design (V_T, Γ_pt)").on_click(lambda _: self._bg(self._evaluate_selected, True))
        self.md_ws = g.add_markdown("The cloud beside the machine shows feasible (φx, φy, φz) at the chosen h.")

    def _gui_compare(self, g) -> None:
        self.dd_cmp = g.add_dropdown("Compare with", [NONE])
        self.num_a2 = g.add_number("a₂ (m)", 0.96, min=0.45, max=1.5, step=0.01)
        self.num_alpha2 = g.add_number("α₂ (rad)", 0.69, min=0.0, max=round(math.pi / 2, 4), step=0.01)
        self.dd_cmp.on_update(self._on_cmp_dropdown)
        g.add_button("Compare").on_click(lambda _: self._bg(self._compare))
        g.add_button("Clear comparison").on_click(lambda _: self._clear_compare())
        self.md_cmp = g.add_markdown("")

    # ================================================================================================
    # plumbing
    # ================================================================================================
    def _bg(self, fn, *args) -> None:
        """Run ``fn`` off the websocket thread; errors land in the status panel."""
        def run():
            try:
                fn(*args)
            except ApiError as exc:
                self._error(str(exc))
            except (ValueError, KeyError, TypeError) as exc:
                self._error(f"{type(exc).__name__}: {exc}")
        threading.Thread(target=run, daemon=True).start()

    def _error(self, msg: str) -> None:
        if self.closed:
            return
        self.md_status.content = f"**Error:** {msg}"
        try:
            self.client.add_notification("Error", msg[:300], color="red", auto_close_seconds=6.0)
        except Exception:  # noqa: BLE001 - notifications are cosmetic
            pass

    def _status(self, msg: str) -> None:
        if not self.closed:
            self.md_status.content = msg

    def close(self) -> None:
        self.closed = True
        self.playing = False
        self._pose_event.set()

    def design(self) -> dict:
        params = {"kci_min": self.kci_min} if self.kci_min is not None else None
        return design_obj(self.a, self.alpha, self.preset, params)

    def _startup(self) -> None:
        try:
            hl = self.api.health()
            self._status(f"**4RPSP+PS explorer** — API `{self.api.base_url}`: {hl.get('status')} "
                         f"(cache {hl.get('cache')}, executor {hl.get('executor')})")
        except ApiError as exc:
            self._error(str(exc))
            return
        self._request_pose(self.pose)
        deadline = time.time() + 5.0  # let the first pose reach the scene before plotly.js is sent
        while not self.timings["pose_latency_s"] and time.time() < deadline and not self.closed:
            time.sleep(0.05)
        time.sleep(0.5)
        self._create_deferred_plots()
        for fn in (lambda: self._refresh_jobs(False), self._evaluate_selected, self._evaluate_table_i):
            try:
                fn()
            except ApiError as exc:
                self._error(str(exc))

    # ================================================================================================
    # design selection
    # ================================================================================================
    def set_design(self, a: float, alpha: float, known: dict | None = None) -> None:
        """Select design (a, α); ``known`` = its objectives when it comes from a front."""
        model = model_for(a, alpha, self.preset, {"kci_min": self.kci_min} if self.kci_min is not None else None)
        with self.lock:
            self.a, self.alpha, self.model = float(a), float(alpha), model
            self.selected_eval = dict(known) if known else None
            self.motion = None
        self.playing = False
        self.num_a.value, self.num_alpha.value = round(self.a, 4), round(self.alpha, 4)
        cur = self._front_options.get(self.dd_front.value)
        if cur is not None and (cur[0], cur[1]) != (self.a, self.alpha):
            self.dd_front.value = NONE  # the dropdown no longer names the selected design
        with self._view_lock, self.client.atomic():
            self.view.rebuild(model)
        self._draw_pose(self.pose, None, model)
        self.btn_play.disabled = True
        self.sl_t.disabled = True
        self._request_pose(self.pose)
        self._refresh_front_views()
        self._bg(self._evaluate_selected)

    def _apply_design_inputs(self) -> None:
        self.preset = self.dd_preset.value
        self.kci_min = float(self.num_kci.value)
        self.set_design(float(self.num_a.value), float(self.num_alpha.value))

    def _on_front_pick(self, idx: int) -> None:
        """A click on the idx-th sphere of the 3D front plot."""
        if 0 <= idx < len(self.front):
            label = list(self._front_options)[idx + 1]  # front options come first, in the order of self.front
            if self.dd_front.value == label:  # no dropdown event for an unchanged value: select directly
                a, alpha, known = self._front_options[label]
                self._bg(self.set_design, a, alpha, known)
            else:
                self.dd_front.value = label  # its on_update selects the design

    def _on_front_dropdown(self, event) -> None:
        label = self.dd_front.value
        if label == NONE or label not in self._front_options:
            return
        a, alpha, known = self._front_options[label]
        self._bg(self.set_design, a, alpha, known)

    def _front_option_labels(self) -> dict[str, tuple[float, float, dict | None]]:
        out: dict[str, tuple[float, float, dict | None]] = {NONE: (0, 0, None)}
        for i, p in enumerate(self.front):
            out[f"#{i + 1}: a={p['a']:.3f} α={p['alpha']:.3f} | 1/V={p['inv_volume']:.3g} Γ={p['gamma_pt']:.3g}"] = (
                p["a"], p["alpha"], p)
        for p in self.table_i:
            out[f"Table I {p['label']}: a={p['a']:.2f} α={p['alpha']:.2f}"] = (
                p["a"], p["alpha"], p if p.get("inv_volume") is not None else None)
        return out

    def _refresh_front_views(self) -> None:
        """Redraw the Pareto panel, the 3D front plot and the front dropdown."""
        with self._front_lock:
            self._refresh_front_views_locked()

    def _refresh_front_views_locked(self) -> None:
        opts = self._front_option_labels()
        if list(opts) != list(self._front_options):
            self._front_options = opts
            cur = self.dd_front.value
            self.dd_front.options = list(opts)
            if cur in opts:
                self.dd_front.value = cur
            self.dd_cmp.options = list(opts)
        sel = self.selected_eval
        if self.plot_front is not None:
            self.plot_front.figure = plots.pareto_figure(self.front, self.sweep_front, self.table_i, sel,
                                                         self.compare_eval, self.front_title)
        extras = [dict(p, table_i=False) for p in (self.sweep_front or []) if self.sweep_front is not self.front]
        extras += [dict(p, table_i=True) for p in self.table_i]
        with self.client.atomic():
            self.front3d.set_front(self.front, extras, self.front_title or "front (click a point)")
            self.front3d.mark("selected", sel, SELECTED)
            self.front3d.mark("compare", self.compare_eval, COMPARE)

    def _evaluate(self, a: float, alpha: float) -> dict:
        params = {"kci_min": self.kci_min} if self.kci_min is not None else None
        return self.shared.evaluate(design_obj(a, alpha, self.preset, params), self.dd_res.value)

    def _evaluate_selected(self, force: bool = False) -> None:
        a, alpha = self.a, self.alpha
        ev = self._evaluate(a, alpha)
        if (a, alpha) != (self.a, self.alpha):
            return  # another design was selected meanwhile
        if self.selected_eval is None or force:
            self.selected_eval = {"a": a, "alpha": alpha, "inv_volume": ev.get("inv_volume"),
                                  "gamma_pt": ev.get("gamma_pt")}
        self._design_md(ev)
        hr = ev.get("h_range")
        if hr and hr[0] is not None and hr[1] is not None:
            self.num_ws_h.value = round((hr[0] + hr[1]) / 2, 3)
        self._refresh_front_views()

    def _design_md(self, ev: dict) -> None:
        hr = ev.get("h_range") or [None, None]
        empty = f" — **empty workspace**: {ev.get('empty_reason') or ''}" if ev.get("empty") else ""
        self.md_design.content = (
            f"**Selected design** a = {self.a:.4f} m, α = {self.alpha:.4f} rad, preset `{self.preset}`{empty}\n\n"
            f"| V_T (m·rad³) | 1/V_T | Γ_pt | h range (m) | KCI max | feasible pts |\n|---|---|---|---|---|---|\n"
            f"| {fmt(ev.get('volume'))} | {fmt(ev.get('inv_volume'))} | {fmt(ev.get('gamma_pt'))} | "
            f"{fmt(hr[0], 3)} – {fmt(hr[1], 3)} | {fmt(ev.get('kci_max'))} | {fmt(ev.get('n_feasible'))} |\n\n"
            f"_resolution {self.dd_res.value}; {'cached' if ev.get('cached') else 'computed'} by the API_")
        self.md_ws.content = self.md_design.content

    def _evaluate_table_i(self) -> None:
        out = []
        for label, (a, alpha) in TABLE_I.items():
            try:
                ev = self._evaluate(a, alpha)
                out.append({"label": label, "a": a, "alpha": alpha, "inv_volume": ev.get("inv_volume"),
                            "gamma_pt": ev.get("gamma_pt")})
            except ApiError:
                out.append({"label": label, "a": a, "alpha": alpha, "inv_volume": None, "gamma_pt": None})
        self.table_i = out
        self._refresh_front_views()

    # ================================================================================================
    # jobs and fronts
    # ================================================================================================
    def _refresh_jobs(self, load: bool) -> None:
        self.shared.discover_jobs()
        jobs = self.shared.finished_jobs()
        labels = {NONE: ""}
        for j in jobs:
            labels[j["label"]] = j["id"]
        self._job_labels = labels
        cur = self.dd_job.value
        self.dd_job.options = list(labels)
        if jobs and (cur == NONE or cur not in labels or load):
            self.dd_job.value = jobs[-1]["label"]  # the latest; on_update loads it
        elif cur in labels and cur != NONE and not self.front:
            self._load_front(labels[cur])

    def _on_job_dropdown(self, event) -> None:
        job_id = self._job_labels.get(self.dd_job.value)
        if job_id:
            self._bg(self._load_front, job_id)

    def _load_front(self, job_id: str) -> None:
        res = self.shared.result(job_id)
        info = self.shared.job_info(job_id)
        front = [p for p in res.get("pareto", []) if p.get("inv_volume") is not None]
        sweep = self.shared.latest_sweep_front()
        with self.lock:
            self.front = front
            self.sweep_front = front if info.get("kind") == "sweep" else sweep
            hv = res.get("hypervolume")
            self.front_title = (f"{info.get('kind')} {info.get('algorithm') or ''} {job_id[:8]}: "
                                f"{len(front)} points, HV {fmt(hv, 3)}")
        self._front_options = {}
        self._refresh_front_views()

    def job_spec(self) -> dict:
        res: Any = self.dd_job_res.value
        if res == "custom":
            res = {"n_h": int(self.num_nh.value), "n_phi": int(self.num_nphi.value)}
        spec: dict[str, Any] = {"resolution": res, "preset": self.dd_job_preset.value,
                                "params": {"kci_min": float(self.num_job_kci.value)},
                                "bounds": {"a": [float(self.num_a_lo.value), float(self.num_a_hi.value)],
                                           "alpha": [float(self.num_al_lo.value),
                                                     min(float(self.num_al_hi.value), math.pi / 2)]}}
        if self.dd_algo.value == "sweep":
            spec.update(kind="sweep", n_a=int(self.num_na.value), n_alpha=int(self.num_nalpha.value))
        else:
            spec.update(kind="optimize", algorithm=self.dd_algo.value, population=int(self.num_pop.value),
                        iterations=int(self.num_iter.value), seed=int(self.num_seed.value))
        return spec

    def _run_job(self) -> None:
        if self.job_id is not None:
            self._error("a job from this page is still running; cancel it first")
            return
        spec = self.job_spec()
        created = self.api.submit_job(spec)
        job_id = created["id"]
        self.shared.register_job(job_id, spec)
        self.job_id = job_id
        self.btn_cancel.disabled = False
        self.btn_run.disabled = True
        self.progress.value = 0.0
        self.md_job.content = f"job `{job_id}` ({spec['kind']}) submitted"
        threading.Thread(target=self._poll_job, args=(job_id,), daemon=True).start()

    def _poll_job(self, job_id: str) -> None:
        status: dict = {}
        try:
            while not self.closed:
                status = self.api.job(job_id)
                pct = 100.0 * float(status.get("progress") or 0.0)
                self.progress.value = pct
                st = status.get("status")
                self.md_job.content = (f"job `{job_id}`: **{st}** — progress: {pct:.0f} % "
                                       f"{status.get('message') or ''}")
                if st in ("succeeded", "failed", "cancelled"):
                    break
                time.sleep(0.3)
        except ApiError as exc:
            self._error(str(exc))
        finally:
            self.job_id = None
            self.btn_cancel.disabled = True
            self.btn_run.disabled = False
        if status.get("status") == "succeeded" and not self.closed:
            self.progress.value = 100.0
            self.shared.mark_finished(job_id, status)
            self._refresh_jobs(False)
            label = self.shared.jobs[job_id]["label"]
            if self.dd_job.value != label:
                self.dd_job.value = label  # loads the front
            else:
                self._load_front(job_id)

    def _cancel_job(self) -> None:
        if self.job_id:
            st = self.api.cancel_job(self.job_id)
            self.md_job.content = f"job `{self.job_id}`: cancel requested ({st.get('status')})"

    # ================================================================================================
    # pose
    # ================================================================================================
    def _on_pose_slider(self, event) -> None:
        if event.client is None:  # set from Python (reset / motion)
            return
        self._request_pose([float(self.sl_h.value), float(self.sl_px.value), float(self.sl_py.value),
                            float(self.sl_pz.value)])

    def _reset_pose(self) -> None:
        h = float(self.num_ws_h.value)
        q = [h, 0.0, 0.0, NEUTRAL_PHI_Z]
        for s, v in zip((self.sl_h, self.sl_px, self.sl_py, self.sl_pz), q):
            s.value = v
        self._request_pose(q)

    def _request_pose(self, q: list[float]) -> None:
        with self.lock:
            self._pose_req = (list(q), time.perf_counter())
        self._pose_event.set()

    def _pose_worker(self) -> None:
        while not self.closed:
            if not self._pose_event.wait(0.5):
                continue
            self._pose_event.clear()
            if self.closed:
                break
            with self.lock:
                req = self._pose_req
            if req is None:
                continue
            try:
                self._apply_pose(*req)
            except ApiError as exc:
                self._error(str(exc))
            except ValueError as exc:
                self._error(f"pose {req[0]}: {exc}")

    def _apply_pose(self, q: list[float], t_req: float) -> None:
        design, model = self.design(), self.model
        ik = self.api.inverse_kinematics(design, [q])
        row = {k: ik[k][0] for k in ("strokes", "slider_offsets", "kci", "feasible", "violations")}
        self.pose, self.last_ik = q, row
        self._draw_pose(q, row, model)
        self._pose_md(q, row, design)
        self.timings["pose_latency_s"].append(time.perf_counter() - t_req)

    def bad_legs(self, row: dict | None, model=None) -> list[bool]:
        """Which legs to paint red, from the API's numbers: a stroke or offset outside its limits (or
        undefined) marks that leg; a pose-wide violation (tilt, joint angle, KCI) marks all four."""
        if row is None:
            return [False] * 4
        model = model or self.model
        bad = [False] * 4
        for i in range(4):
            s, b = row["strokes"][i], row["slider_offsets"][i]
            if s is None or not (model.s_min <= s <= model.s_max):
                bad[i] = True
            if b is None or not (model.b_min <= b <= model.b_max):
                bad[i] = True
        if not row["feasible"] and not any(bad):
            bad = [True] * 4
        return bad

    def _draw_pose(self, q: list[float], row: dict | None, model=None) -> None:
        model = model or self.model
        try:
            fr = frames(model, np.asarray(q))[0]
        except ValueError:
            return
        with self._view_lock:
            if self.view.model is not model:
                return  # a new design is being drawn
            with self.client.atomic():
                self.view.update(fr, self.bad_legs(row, model))

    def _pose_md(self, q: list[float], row: dict, design: dict) -> None:
        viol = row["violations"]
        state = ("**feasible**" if row["feasible"] else
                 f"<span style='color:#d00'>**INFEASIBLE — violated: {', '.join(viol) or 'unknown'}**</span>")
        lines = [f"pose q = [{q[0]:.3f}, {q[1]:.3f}, {q[2]:.3f}, {q[3]:.3f}] — {state}", "",
                 "| leg | stroke s_i (m) | slider b_i (m) |", "|---|---|---|"]
        for i in range(4):
            lines.append(f"| {i + 1} | {fmt(row['strokes'][i])} | {fmt(row['slider_offsets'][i])} |")
        lines += ["", f"KCI = {fmt(row['kci'])}  (design a={design['a']:.3f}, α={design['alpha']:.3f})"]
        self.md_pose.content = "\n".join(lines)

    # ================================================================================================
    # motion
    # ================================================================================================
    def _on_upload(self, event) -> None:
        f = self.btn_upload.value
        try:
            self.uploaded = parse_csv(f.content)
        except ValueError as exc:
            self._error(f"{f.name}: {exc}")
            return
        self.dd_traj.value = "uploaded CSV"
        self.md_motion.content = f"uploaded `{f.name}`: {len(self.uploaded[0])} samples — press Load motion"

    def _load_motion(self) -> None:
        self.playing = False
        if self.dd_traj.value == "uploaded CSV":
            if self.uploaded is None:
                raise ValueError("no CSV uploaded yet")
            t, q = self.uploaded
            traj = {"kind": "samples", "t": t.tolist(), "q": q.tolist()}
        else:
            traj = {"kind": "paper"}
        design, model = self.design(), self.model
        dyn = self.api.inverse_dynamics(design, traj, int(self.num_samples.value))
        q = np.asarray([[np.nan if x is None else x for x in row] for row in dyn["q"]], float)
        ik = self.api.inverse_kinematics(design, q.tolist())
        frs = frames(model, q)
        t = np.asarray(dyn["t"], float)
        self.motion = {"t": t, "q": q, "frames": frs, "ik": ik, "dyn": dyn, "model": model}
        if self.plot_force is not None:
            f1, f2, f3 = plots.dynamics_figures(dyn)
            self.plot_force.figure, self.plot_rate.figure, self.plot_power.figure = f1, f2, f3
        sing = [x for x in dyn.get("singular_times", []) if x is not None]
        viol = {k: len(v) for k, v in (dyn.get("violations") or {}).items() if v}
        self.md_motion_head = (
            f"{len(t)} samples over {t[0]:.2f}–{t[-1]:.2f} s; P_max = {fmt(dyn.get('power_max'), 1)} W, "
            f"P_min = {fmt(dyn.get('power_min'), 1)} W; singular instants: "
            f"{', '.join(f'{x:.3f}' for x in sing[:8]) or 'none'}; "
            f"violations: {', '.join(f'{k} ({n} samples)' for k, n in viol.items()) or 'none'}")
        self.sl_t.min, self.sl_t.max = float(t[0]), float(t[-1])
        self.sl_t.step = float((t[-1] - t[0]) / max(len(t) - 1, 1))
        self.sl_t.disabled = False
        self.btn_play.disabled = False
        self.sl_t.value = float(t[0])
        self._show_frame(0)

    def _frame_index(self, tv: float) -> int:
        t = self.motion["t"]
        return int(np.clip(np.searchsorted(t, tv - 1e-12), 0, len(t) - 1))

    def _on_time_slider(self, event) -> None:
        if self.motion is not None:
            self._show_frame(self._frame_index(float(self.sl_t.value)))

    def _show_frame(self, i: int) -> None:
        m = self.motion
        if m is None or m["model"] is not self.model:
            return
        ik, dyn = m["ik"], m["dyn"]
        row = {k: ik[k][i] for k in ("strokes", "slider_offsets", "kci", "feasible", "violations")}
        with self._view_lock:
            if self.view.model is not m["model"]:
                return
            with self.client.atomic():
                self.view.update(m["frames"][i], self.bad_legs(row, m["model"]))
        F = dyn["forces"][i]
        self.md_motion.content = (
            self.md_motion_head + f"\n\n**t = {m['t'][i]:.3f} s** — F = [{', '.join(fmt(x, 1) for x in F)}] N, "
            f"P = {fmt(dyn['power_total'][i], 1)} W, strokes = [{', '.join(fmt(x, 3) for x in row['strokes'])}] m"
            + ("" if row["feasible"] else f" — <span style='color:#d00'>violated: {', '.join(row['violations'])}</span>"))

    def _toggle_play(self) -> None:
        if self.motion is None:
            return
        if self.playing:
            self.playing = False
            self.btn_play.label = "Play"
            return
        self.playing = True
        self.btn_play.label = "Pause"
        threading.Thread(target=self._play, daemon=True).start()

    def _play(self) -> None:
        m = self.motion
        t = m["t"]
        t_wall0 = time.perf_counter() - (float(self.sl_t.value) - t[0])
        while self.playing and not self.closed and self.motion is m:
            tv = t[0] + (time.perf_counter() - t_wall0)
            if tv > t[-1]:
                t_wall0 = time.perf_counter()
                tv = t[0]
            i = self._frame_index(tv)
            self.sl_t.value = float(t[i])
            time.sleep(0.05)
        self.btn_play.label = "Play"

    # ================================================================================================
    # workspace
    # ================================================================================================
    def _workspace_slice(self) -> None:
        h, n, rng = float(self.num_ws_h.value), int(self.num_ws_n.value), float(self.num_ws_range.value)
        zc = float(self.sl_pz.value)  # the φz range is centred on the pose's φz
        design = self.design()
        refused = ""
        try:
            sl = self.api.workspace_slice(design, h, n)
        except ApiError as exc:  # e.g. a grid outside the API's n_phi limits: use the pose-by-pose path
            if exc.status != 422:
                raise
            sl, refused = None, f"POST /designs/workspace refused this grid ({exc})"
        if sl is not None and "points" in sl:
            pts = np.asarray(sl["points"], float).reshape(-1, 3)
            lam = np.asarray([np.nan if v is None else v for v in sl.get("lambda_pt") or [0.0] * len(pts)], float)
            lo = np.nanmin(lam) if np.isfinite(lam).any() else 0.0
            span = np.nanmax(lam) - lo if np.isfinite(lam).any() else 0.0
            val = (lam - lo) / span if span > 0 else np.zeros(len(lam))
            dphi = float(sl.get("dphi") or 0.0)
            zr = sl.get("phi_z_range")
            if zr:
                where = (f"{int(sl.get('n_grid') or 0)} grid poses (φx, φy ∈ ±{dphi * int(sl.get('n_phi', n)) / 2:.3f} "
                         f"rad, φz over its whole feasible range {zr[0]:.3f} … {zr[1]:.3f} rad, Δφ = {dphi:.3f} rad")
            else:
                where = f"{int(sl.get('n_evaluated') or 0)} probed grid poses (Δφ = {dphi:.3f} rad"
            cached = " (cached)" if sl.get("cached") else ""
            note = (f"{len(pts)} feasible of {where}; the angle-range box is not used), orientation volume "
                    f"{float(sl.get('volume_rad3') or 0.0):.4g} rad³, from POST /designs/workspace{cached}; "
                    "coloured by λ_pt (blue low → red high)")
        else:
            g = np.linspace(-rng, rng, n)
            PX, PY, PZ = np.meshgrid(g, g, g + zc, indexing="ij")
            phis = np.stack([PX.ravel(), PY.ravel(), PZ.ravel()], -1)
            poses = np.column_stack([np.full(len(phis), h), phis])
            ik = self.api.inverse_kinematics(design, poses.tolist())
            ok = np.asarray(ik["feasible"], bool)
            kci = np.asarray([np.nan if k is None else k for k in ik["kci"]], float)
            pts = phis[ok]
            kk = kci[ok]
            val = kk / np.nanmax(kk) if len(kk) and np.nanmax(kk) > 0 else np.zeros(len(kk))
            note = (f"{int(ok.sum())} feasible of {len(phis)} grid poses (φx, φy ∈ ±{rng:.2f} rad, φz ∈ {zc:.3f} ± {rng:.2f} rad, {n} per angle), "
                    "from POST /kinematics/inverse; " +
                    (refused or "the API offers no workspace-slice endpoint with λ_pt") +
                    ", so points are coloured by KCI (blue low → red high)")
        with self.client.atomic():
            self.cloud.set_points(pts - [0.0, 0.0, zc], np.nan_to_num(val),
                                  f"feasible orientations at h = {h:.3f} m (φz − {zc:.3f})")
        base = self.md_design.content
        self.md_ws.content = f"**Slice at h = {h:.3f} m**: {note}\n\n{base}"

    # ================================================================================================
    # compare
    # ================================================================================================
    def _on_cmp_dropdown(self, event) -> None:
        label = self.dd_cmp.value
        if label in self._front_options and label != NONE:
            a, alpha, _ = self._front_options[label]
            self.num_a2.value, self.num_alpha2.value = round(a, 4), round(alpha, 4)

    def _compare(self) -> None:
        a2, al2 = float(self.num_a2.value), float(self.num_alpha2.value)
        ev1, ev2 = self._evaluate(self.a, self.alpha), self._evaluate(a2, al2)
        params = {"kci_min": self.kci_min} if self.kci_min is not None else None
        d2 = design_obj(a2, al2, self.preset, params)
        ik1 = self.api.inverse_kinematics(self.design(), [self.pose])
        ik2 = self.api.inverse_kinematics(d2, [self.pose])
        self.compare_eval = {"a": a2, "alpha": al2, "inv_volume": ev2.get("inv_volume"),
                             "gamma_pt": ev2.get("gamma_pt")}
        if self.selected_eval is None:
            self.selected_eval = {"a": self.a, "alpha": self.alpha, "inv_volume": ev1.get("inv_volume"),
                                  "gamma_pt": ev1.get("gamma_pt")}

        def col(ev, ik, a, al):
            hr = ev.get("h_range") or [None, None]
            s = ik["strokes"][0]
            return [f"{a:.4f}", f"{al:.4f}", fmt(ev.get("volume")), fmt(ev.get("inv_volume")),
                    fmt(ev.get("gamma_pt")), f"{fmt(hr[0], 3)} – {fmt(hr[1], 3)}", fmt(ev.get("kci_max")),
                    fmt(ev.get("n_feasible")), ", ".join(fmt(x, 3) for x in s),
                    "yes" if ik["feasible"][0] else "no: " + ", ".join(ik["violations"][0])]
        names = ["a (m)", "α (rad)", "V_T (m·rad³)", "1/V_T", "Γ_pt", "h range (m)", "KCI max", "feasible pts",
                 "strokes at pose (m)", "pose feasible"]
        c1, c2 = col(ev1, ik1, self.a, self.alpha), col(ev2, ik2, a2, al2)
        rows = "\n".join(f"| {n} | {x} | {y} |" for n, x, y in zip(names, c1, c2))
        # marks first, table last: the table's appearance tells a user (and the browser test) the marks are drawn
        self._refresh_front_views()
        self.md_cmp.content = ("| | selected (yellow) | compared (magenta) |\n|---|---|---|\n" + rows +
                               f"\n\n_pose {[round(x, 3) for x in self.pose]}, resolution {self.dd_res.value}_")

    def _clear_compare(self) -> None:
        self.compare_eval = None
        self.md_cmp.content = ""
        self._bg(self._refresh_front_views)
