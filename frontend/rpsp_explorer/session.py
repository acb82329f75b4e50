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
import threading
import time
from typing import TYPE_CHECKING

import viser

from .drawing import FrontPlot3D, ManipulatorView, WorkspaceCloud, model_for
from .panels import ComparePanel, DesignPanel, FrontPanel, JobsPanel, MotionPanel, PosePanel, WorkspacePanel
from .panels.map import MapPanel
from .page import PageProbe, parse_link
from .panels.common import Panel
from .panels.pose import draw_manipulator
from .panels.share import SharePanel
from .panels.spec import SpecPanel
from .state import SessionState, log, variable_params

if TYPE_CHECKING:  # pragma: no cover
    from .shared import Shared

#: Initial camera (position, look-at, up) and vertical field of view (rad): machine, front and cloud in view.
CAMERA = ((0.2, -6.6, 2.5), (0.2, 0.0, 1.2), (0.0, 0.0, 1.0))
CAMERA_FOV = math.radians(55.0)
#: At connect: how long to wait for the page's first frame (the manipulator drawn) before the rest of the
#: scene and the other tabs are sent (s), for the first pose to reach the scene before plotly.js is sent
#: (s), and the pause after it (s).
FIRST_FRAME_WAIT_S = 60.0
FIRST_POSE_WAIT_S = 5.0
PLOTS_DELAY_S = 0.5
#: How long a panel access waits for the tabs built after the first frame (s), and the longest wait for the
#: page to draw one of them before the next is sent (s).
PANELS_WAIT_S = 120.0
SETTLE_WAIT_S = 3.0


class Panels:
    """The session's panels in the order of the tabs (the Design tab holds the first two).

    The Design tab's panels exist from connect; the others are built after the page's first frame
    (:meth:`Session._build_gui`). Reading one of those before it is built waits for them (``ready``), except
    from the thread that builds them (an AttributeError there is a build-order mistake, not a wait).
    """

    front: FrontPanel
    design: DesignPanel
    jobs: JobsPanel
    pose: PosePanel
    motion: MotionPanel
    workspace: WorkspacePanel
    compare: ComparePanel
    share: SharePanel
    spec: SpecPanel
    map: MapPanel

    def __init__(self) -> None:
        self.ready = threading.Event()
        self.builder: int | None = None  # the thread building the later tabs

    def __getattr__(self, name: str):
        # only reached for an attribute not (yet) set: a panel of a tab built after the first frame
        if name.startswith("_") or name in ("ready", "builder"):
            raise AttributeError(name)
        if threading.get_ident() != self.builder and self.ready.wait(PANELS_WAIT_S):
            return object.__getattribute__(self, name)
        raise AttributeError(f"panel {name!r} is not built")

    def built(self) -> list:
        """The panels built so far, in the order of the tabs."""
        return [v for v in vars(self).values() if isinstance(v, Panel)]


class _SettlingTabs:
    """The tab group while the later tabs are built: each new tab first lets the page draw the one before
    (:meth:`PageProbe.settle`), so the page keeps drawing and answering while they arrive."""

    def __init__(self, group, settle):
        self.group, self._settle = group, settle

    def add_tab(self, label: str, icon=None):
        self._settle()
        return self.group.add_tab(label, icon=icon)


class Session:
    """The explorer of one browser (built in ``on_client_connect``, closed in ``on_client_disconnect``)."""

    def __init__(self, shared: Shared, client: viser.ClientHandle):
        self.shared, self.client, self.api = shared, client, shared.api
        self.state = SessionState(self.error, name=str(client.client_id))
        self.page = PageProbe(client)
        self._t_connect = t0 = time.perf_counter()
        self._build_manipulator()
        self._build_first_tab()
        self.page.send()  # its answers: the page's URL, and when the page drew what was sent until now
        self.state.timings["build_s"] = time.perf_counter() - t0
        self.state.run(self._startup)

    # ---- building: the manipulator and the first tab at connect, the rest after the first frame -----------
    def _build_manipulator(self) -> None:
        sc = self.client.scene
        sc.set_up_direction("+z")
        self.view = ManipulatorView(sc, self.state.model)
        cam = self.client.camera
        cam.position, cam.look_at, cam.up_direction = CAMERA
        cam.fov = CAMERA_FOV
        draw_manipulator(self, self.state.pose, None)

    def _build_first_tab(self) -> None:
        g = self.client.gui
        self.md_status = g.add_markdown("**4RPSP+PS explorer** — connecting to the API…")
        self.tabs = g.add_tab_group()
        p = self.panels = Panels()
        design_tab = self.tabs.add_tab("Design", icon=None)
        p.front = FrontPanel(self, design_tab)
        p.design = DesignPanel(self, design_tab)

    def _build_scene(self) -> None:
        """The scene beside the manipulator: the floor grid, the clickable 3D front, the workspace cloud."""
        sc = self.client.scene
        sc.add_grid("/grid", width=8, height=4, cell_size=0.25, section_size=1.0, position=(0.5, 0, -0.05))
        self.front3d = FrontPlot3D(sc, on_pick=lambda idx: self.panels.front.on_pick(idx))
        self.cloud = WorkspaceCloud(sc)

    def _build_gui(self) -> None:
        """The tabs after the first (built after the first frame): one line per panel."""
        tabs, p = self.tabs, self.panels
        p.jobs = JobsPanel(self, tabs.add_tab("Jobs"))
        p.pose = PosePanel(self, tabs.add_tab("Pose"))
        p.motion = MotionPanel(self, tabs.add_tab("Motion"))
        p.workspace = WorkspacePanel(self, tabs.add_tab("Workspace"))
        p.compare = ComparePanel(self, tabs.add_tab("Compare"))
        p.share = SharePanel(self, tabs.add_tab("Share"))
        p.map = MapPanel(self, tabs.add_tab("Map"))
        p.spec = SpecPanel(self, tabs.add_tab("Spec"))

    # ---- a new page ------------------------------------------------------------------------------------
    def _startup(self) -> None:
        st, p = self.state, self.panels
        frame = self.page.wait_first_frame(FIRST_FRAME_WAIT_S, closed=lambda: st.closed)
        st.timings["first_frame_s"] = time.perf_counter() - self._t_connect  # connect → the page's mark
        if st.closed:
            return
        t0 = time.perf_counter()
        p.builder = threading.get_ident()
        try:
            self._build_scene()
            self.tabs = _SettlingTabs(self.tabs, lambda: self.page.settle(SETTLE_WAIT_S, lambda: st.closed))
            self._build_gui()
            self.tabs = self.tabs.group
        finally:
            p.builder = None
            p.ready.set()
        st.timings["build_rest_s"] = time.perf_counter() - t0
        if not frame:
            log.info("%s: no first-frame mark from the page; the other tabs were built after %.0f s", st.name,
                     FIRST_FRAME_WAIT_S)
        p.pose.start()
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
        """The plotly plots, the jobs list (the latest front), the design and job a share link names, the
        selected design's and Table I's objectives."""
        p = self.panels
        for panel in p.built():
            panel.create_plots()
        for step in (lambda: p.front.refresh_jobs(False), self._open_link, p.design.evaluate_selected,
                     p.design.evaluate_table_i):
            try:
                step()
            except Exception as exc:  # noqa: BLE001 - reported; the next step still runs
                self.state.fail(exc, "page load")

    def _open_link(self) -> None:
        """A share link (``?a=…&alpha=…&job=…``, see page.py): show that job's front, select that design."""
        try:
            link = parse_link(self.page.href())
        except ValueError as exc:
            self.notice(f"{exc}: the link's design is not opened")
            return
        finally:
            self.page.forget()
        self.link = link
        job = link.get("job")
        if job:
            self.shared.discover_jobs()
            if job in {j["id"] for j in self.shared.finished_jobs()}:
                self.panels.front.show_job(job)
            else:
                self.notice(f"link field job: no finished optimise or sweep job {job!r}")
        if "a" in link:
            self.set_design(link["a"], link["alpha"])

    # ---- across the panels -----------------------------------------------------------------------------
    def set_design(self, a: float, alpha: float, known: dict | None = None, params: dict | None = None) -> None:
        """Select design (a, α); ``known`` = its objectives when it comes from a front; ``params`` = the
        design's other parameters (default: the variables of an N-variable front row ``known``, else none)."""
        st, p = self.state, self.panels
        with st.lock:
            st.design_params = dict(params) if params is not None else variable_params(known)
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
        built = vars(self.panels)
        if "motion" in built:
            built["motion"].playing = False
        self.state.close()
        self.panels.ready.set()  # nobody waits for tabs that will not be built
        if "pose" in built:
            built["pose"].close()
