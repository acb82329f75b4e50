"""One browser's explorer: its own 3D scene (``client.scene``), its own side panel (``client.gui``) of six
tabs, and its own state (:class:`~rpsp_explorer.state.SessionState`: selected design, pose, fronts, motion,
and the executor all background work runs in) — two engineers never fight over one slider.

This module only wires: it builds the scene and the tabs' panels (``rpsp_explorer.panels``), loads what a
new page shows, and selects a design across the panels. Every displayed number (strokes, b_i, KCI,
feasibility, violations, V_T, Γ_pt, forces, powers) comes from the API; the scene's geometry comes from the
core's pure inverse-kinematics helper (see drawing.py).
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING

import viser

from .drawing import FrontPlot3D, ManipulatorView, WorkspaceCloud, model_for
from .panels import ComparePanel, DesignPanel, FrontPanel, JobsPanel, MotionPanel, PosePanel, WorkspacePanel
from .panels.pose import draw_manipulator
from .state import SessionState, log

if TYPE_CHECKING:  # pragma: no cover
    from .shared import Shared

#: Initial camera (position, look-at, up) and vertical field of view (rad): machine, front and cloud in view.
CAMERA = ((0.2, -6.6, 2.5), (0.2, 0.0, 1.2), (0.0, 0.0, 1.0))
CAMERA_FOV = math.radians(55.0)
#: At connect: how long to wait for the first pose to reach the scene before plotly.js is sent (s), and
#: the pause after it (s).
FIRST_POSE_WAIT_S = 5.0
PLOTS_DELAY_S = 0.5


class Panels:
    """The session's panels in the order of the tabs (the Design tab holds the first two)."""

    front: FrontPanel
    design: DesignPanel
    jobs: JobsPanel
    pose: PosePanel
    motion: MotionPanel
    workspace: WorkspacePanel
    compare: ComparePanel

    def all(self) -> list:
        return [self.front, self.design, self.jobs, self.pose, self.motion, self.workspace, self.compare]


class Session:
    """The explorer of one browser (built in ``on_client_connect``, closed in ``on_client_disconnect``)."""

    def __init__(self, shared: Shared, client: viser.ClientHandle):
        self.shared, self.client, self.api = shared, client, shared.api
        self.state = SessionState(self.error, name=str(client.client_id))
        t0 = time.perf_counter()
        self._build_scene()
        self._build_gui()
        self.state.timings["build_s"] = time.perf_counter() - t0
        self.panels.pose.start()
        self.state.run(self._startup)

    # ---- building --------------------------------------------------------------------------------------
    def _build_scene(self) -> None:
        sc = self.client.scene
        sc.set_up_direction("+z")
        sc.add_grid("/grid", width=8, height=4, cell_size=0.25, section_size=1.0, position=(0.5, 0, -0.05))
        self.view = ManipulatorView(sc, self.state.model)
        self.front3d = FrontPlot3D(sc, on_pick=lambda idx: self.panels.front.on_pick(idx))
        self.cloud = WorkspaceCloud(sc)
        cam = self.client.camera
        cam.position, cam.look_at, cam.up_direction = CAMERA
        cam.fov = CAMERA_FOV
        draw_manipulator(self, self.state.pose, None)

    def _build_gui(self) -> None:
        g = self.client.gui
        self.md_status = g.add_markdown("**4RPSP+PS explorer** — connecting to the API…")
        tabs = g.add_tab_group()
        p = self.panels = Panels()
        design_tab = tabs.add_tab("Design", icon=None)
        p.front = FrontPanel(self, design_tab)
        p.design = DesignPanel(self, design_tab)
        p.jobs = JobsPanel(self, tabs.add_tab("Jobs"))
        p.pose = PosePanel(self, tabs.add_tab("Pose"))
        p.motion = MotionPanel(self, tabs.add_tab("Motion"))
        p.workspace = WorkspacePanel(self, tabs.add_tab("Workspace"))
        p.compare = ComparePanel(self, tabs.add_tab("Compare"))

    # ---- a new page ------------------------------------------------------------------------------------
    def _startup(self) -> None:
        hl = self.api.health()
        self.status(f"**4RPSP+PS explorer** — API `{self.api.base_url}`: {hl.get('status')} "
                    f"(cache {hl.get('cache')}, executor {hl.get('executor')})")
        self.panels.pose.request(self.state.pose)
        self._await_first_pose(time.time() + FIRST_POSE_WAIT_S)

    def _await_first_pose(self, deadline: float) -> None:
        """Let the first pose reach the scene before plotly.js is sent (it delays the first 3D render)."""
        st = self.state
        if not st.timings["pose_latency_s"] and time.time() < deadline and not st.closed:
            st.after(0.05, self._await_first_pose, deadline)
        else:
            st.after(PLOTS_DELAY_S, self._load_page)

    def _load_page(self) -> None:
        """The plotly plots, the jobs list (the latest front), the selected design's and Table I's objectives."""
        p = self.panels
        for panel in p.all():
            panel.create_plots()
        for step in (lambda: p.front.refresh_jobs(False), p.design.evaluate_selected, p.design.evaluate_table_i):
            try:
                step()
            except Exception as exc:  # noqa: BLE001 - reported; the next step still runs
                self.state.fail(exc, "page load")

    # ---- across the panels -----------------------------------------------------------------------------
    def set_design(self, a: float, alpha: float, known: dict | None = None) -> None:
        """Select design (a, α); ``known`` = its objectives when it comes from a front."""
        st, p = self.state, self.panels
        model = model_for(a, alpha, st.preset, st.params())
        with st.lock:
            st.a, st.alpha, st.model = float(a), float(alpha), model
            st.selected_eval = dict(known) if known else None
            st.motion = None
        p.motion.design_changing()
        p.design.show_selected()
        p.front.design_selected(st.a, st.alpha)
        with st.view_lock, self.client.atomic():
            self.view.rebuild(model)
        p.pose.draw(st.pose, None, model)
        p.motion.design_changed()
        p.pose.request(st.pose)
        p.front.refresh()
        st.run(p.design.evaluate_selected)

    def preview_design(self, a: float, alpha: float) -> None:
        """A design slider moved to (a, α): select it and redraw the machine at the current pose now (its
        numbers follow from the design panel's live evaluation; the plots refresh once the slider rests)."""
        st, p = self.state, self.panels
        model = model_for(a, alpha, st.preset, st.params())
        with st.lock:
            st.a, st.alpha, st.model = float(a), float(alpha), model
            st.selected_eval = None
            st.motion = None
        p.motion.design_changing()
        p.front.design_selected(st.a, st.alpha)
        with st.view_lock, self.client.atomic():  # the new machine appears already at the pose
            self.view.rebuild(model)
            p.pose.draw(st.pose, None, model)
        p.motion.design_changed()
        p.pose.request(st.pose)

    def error(self, msg: str) -> None:
        """Show an error in the status line and as a notification."""
        if self.state.closed:
            return
        self.md_status.content = f"**Error:** {msg}"
        try:
            self.client.add_notification("Error", msg[:300], color="red", auto_close_seconds=6.0)
        except Exception:  # noqa: BLE001 - notifications are cosmetic (the status line has the message)
            log.debug("%s: no notification shown", self.state.name, exc_info=True)

    def notice(self, msg: str) -> None:
        """Tell the user something they should know (not an error): the status line and a notification."""
        if self.state.closed:
            return
        self.state.notices.append(msg)
        self.md_status.content = f"**Note:** {msg}"
        try:
            self.client.add_notification("Note", msg[:300], color="yellow", auto_close_seconds=6.0)
        except Exception:  # noqa: BLE001 - cosmetic, as for errors
            log.debug("%s: no notification shown", self.state.name, exc_info=True)

    def status(self, msg: str) -> None:
        if not self.state.closed:
            self.md_status.content = msg

    def close(self) -> None:
        """The browser is gone: stop the playback, the pose thread and the executor."""
        self.panels.motion.playing = False
        self.state.close()
        self.panels.pose.close()
