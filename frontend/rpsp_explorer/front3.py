"""Scene pieces of the Spec tab: an N-variable front of three objectives as clickable spheres in a cube with
labelled axes and tick values (:class:`FrontPlot3Obj`), and the spec's envelope box in the workspace view
(:class:`EnvelopeBox`, the frame of :class:`~rpsp_explorer.drawing.WorkspaceCloud`: 1 rad ↦ 1 m, φz relative
to the pose's φz). Placement only: the values drawn are the API's.
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np
import viser
import viser.transforms as vtf

from .drawing import SELECTED, SOLID, SPHERE_F, SPHERE_V, WORKSPACE_ORIGIN, nice_ticks, remove_handles

#: Where the cube of the 3-objective front stands (m; its corner at the three axes' origin): above the
#: workspace cloud (the design map stands above the 2-objective front plot), in view of the initial camera
FRONT3_ORIGIN = np.array([-2.8, 0.0, 2.65])
FRONT3_SIZE = 1.0
#: The cube's orientation: turned −30° about z, then tipped 20° about x (its far side up), so that from the
#: initial, nearly level camera its floor is seen from above and its axes point three ways on the screen:
#: x down-right, y up-right, z up
FRONT3_ROTATION = (vtf.SO3.from_x_radians(np.radians(20.0)) @ vtf.SO3.from_z_radians(np.radians(-30.0))).as_matrix()
FRONT3_COLOR = (230, 120, 20)
ENVELOPE_OK = (30, 170, 60)
ENVELOPE_BAD = (220, 30, 30)
ENVELOPE_UNCHECKED = (120, 120, 120)
#: an axis is drawn on a log scale when its values are positive and span more than this ratio
LOG_RATIO = 20.0


class Axis:
    """One axis of the cube: the values' range (log10 when ``log``), padded by 5 %."""

    def __init__(self, values: np.ndarray):
        v = np.asarray(values, float)
        v = v[np.isfinite(v)]
        self.log = bool(len(v) and v.min() > 0 and v.max() / v.min() > LOG_RATIO)
        u = np.log10(v) if self.log else v
        if len(u) == 0:
            lo, hi = 0.0, 1.0
        else:
            lo, hi = float(u.min()), float(u.max())
        if hi - lo < 1e-12:
            pad = max(abs(lo) * 0.05, 1e-6)
            lo, hi = lo - pad, hi + pad
        else:
            pad = 0.05 * (hi - lo)
            lo, hi = lo - pad, hi + pad
        self.lo, self.hi = lo, hi

    def unit(self, values: np.ndarray) -> np.ndarray:
        """Values mapped to [0, 1] of the axis (NaN stays NaN)."""
        v = np.asarray(values, float)
        u = np.log10(np.where(v > 0, v, np.nan)) if self.log else v
        return (u - self.lo) / (self.hi - self.lo)

    def ticks(self) -> list[float]:
        if self.log:
            return nice_ticks(10 ** self.lo, 10 ** self.hi, log=True)
        return nice_ticks(self.lo, self.hi)


class FrontPlot3Obj:
    """An N-variable front shown by three of its objectives: spheres in a cube of side ``FRONT3_SIZE`` at
    ``FRONT3_ORIGIN``, each axis named (objective and unit) with round tick values. Clicking a sphere calls
    ``on_pick(index)`` with the row's index. Two objectives: the third axis is flat (not drawn)."""

    def __init__(self, scene: viser.SceneApi, on_pick: Callable[[int], None], name: str = "/front3"):
        self.scene, self.name, self.on_pick = scene, name, on_pick
        self.points = None
        self.mark_handle = None
        self._handles: list = []
        self.axes: list[Axis] = []
        #: tick texts per axis as last drawn (x, y, z), and the axis titles (the tests read them)
        self.tick_texts: list[list[str]] = [[], [], []]
        self.axis_titles: list[str] = []
        self.values = np.zeros((0, 3))

    def clear(self) -> None:
        remove_handles(*self._handles, self.points, self.mark_handle)
        self._handles = []
        self.points = self.mark_handle = None
        self.tick_texts = [[], [], []]
        self.axis_titles = []
        self.values = np.zeros((0, 3))

    def to_scene(self, values: np.ndarray) -> np.ndarray:
        """Scene positions of objective rows (n, k ≤ 3) on the current axes."""
        v = np.atleast_2d(np.asarray(values, float))
        local = np.full((len(v), 3), 0.5)
        for j in range(min(3, len(self.axes), v.shape[1])):
            local[:, j] = np.nan_to_num(self.axes[j].unit(v[:, j]), nan=0.0)
        return self.at(0.05 + 0.9 * local)

    @staticmethod
    def at(local: np.ndarray) -> np.ndarray:
        """Scene points of cube coordinates ``local`` (…, 3) in [0, 1]."""
        return FRONT3_ORIGIN + FRONT3_SIZE * np.asarray(local, float) @ FRONT3_ROTATION.T

    def set_front(self, values: np.ndarray, titles: Sequence[str], title: str = "") -> None:
        """Draw rows ``values`` (n, k) of k = 2 or 3 objectives; ``titles`` name the axes."""
        self.clear()
        v = np.atleast_2d(np.asarray(values, float))
        if v.size == 0:
            return
        k = min(v.shape[1], 3)
        self.values = v[:, :k]
        self.axes = [Axis(v[:, j]) for j in range(k)]
        self.axis_titles = list(titles[:k])
        sc, n = self.scene, self.name
        eye = np.eye(3)
        corners = np.array([[i, j, m] for i in (0, 1) for j in (0, 1) for m in (0, 1)], float)
        edges = [[self.at(corners[i]), self.at(corners[j])] for i in range(8) for j in range(i + 1, 8)
                 if np.sum(corners[i] != corners[j]) == 1 and not (corners[i].sum() == 0 and
                                                                    np.argmax(corners[j]) < k)]
        self._handles.append(sc.add_line_segments(f"{n}/box", np.asarray(edges, np.float32), colors=(185, 185, 185),
                                                  thickness=0.005))
        axes = np.asarray([[self.at(np.zeros(3)), self.at(eye[j])] for j in range(k)], np.float32)
        self._handles.append(sc.add_line_segments(f"{n}/axes", axes, colors=(40, 40, 40), thickness=0.012))
        # where each axis' tick marks point (away from the cube) and its title sits
        out = [np.array([0.0, -1.0, 0.0]), np.array([0.0, 0.0, -1.0]), np.array([-1.0, 0.0, 0.0])]
        anchors = ["top-right", "top-center", "center-right"]
        for j in range(k):
            log = " (log)" if self.axes[j].log else ""
            self._handles.append(sc.add_label(f"{n}/axis_{j}", f"{titles[j]}{log}",
                                              position=self.at(eye[j] * 1.08 + 0.16 * out[j]),
                                              anchor=("top-left", "center-left", "bottom-center")[j],
                                              font_screen_scale=0.85))
        tick_segs = []
        for j in range(k):
            texts = []
            ax = self.axes[j]
            for t in ax.ticks():
                u = float(ax.unit(np.array([t]))[0])
                if not (0.0 <= u <= 1.0):
                    continue
                base = eye[j] * (0.05 + 0.9 * u)
                tick_segs.append([self.at(base), self.at(base + 0.04 * out[j])])
                texts.append(f"{t:.3g}")
                self._handles.append(sc.add_label(f"{n}/tick_{j}_{len(texts)}", texts[-1],
                                                  position=self.at(base + 0.06 * out[j]), anchor=anchors[j],
                                                  font_screen_scale=0.75))
            self.tick_texts[j] = texts
        if tick_segs:
            self._handles.append(sc.add_line_segments(f"{n}/ticks", np.asarray(tick_segs, np.float32),
                                                      colors=(40, 40, 40), thickness=0.006))
        self._handles.append(sc.add_label(f"{n}/title", title or "N-variable front (click a point)",
                                          position=self.at(np.array([0.0, 1.0, 1.0])) + [0, 0, 0.08],
                                          anchor="bottom-left"))
        pos = self.to_scene(self.values).astype(np.float32)
        m = len(pos)
        self.points = sc.add_batched_meshes_simple(
            f"{n}/points", SPHERE_V, SPHERE_F, batched_wxyzs=np.tile([1.0, 0, 0, 0], (m, 1)),
            batched_positions=pos, batched_scales=np.full(m, 0.06, np.float32),
            batched_colors=np.tile(np.array(FRONT3_COLOR, np.uint8), (m, 1)), lod="off", **SOLID)

        @self.points.on_click
        def _(event) -> None:
            idx = event.instance_index
            if idx is not None:
                self.on_pick(int(idx))

    def mark(self, index: int | None) -> None:
        """A halo on row ``index`` (None hides it)."""
        if index is None or not (0 <= index < len(self.values)):
            if self.mark_handle is not None:
                self.mark_handle.visible = False
            return
        pos = self.to_scene(self.values[index:index + 1])[0]
        if self.mark_handle is None:
            self.mark_handle = self.scene.add_icosphere(f"{self.name}/mark", radius=0.085, color=SELECTED,
                                                        opacity=0.6, position=pos, **SOLID)
        self.mark_handle.position = pos
        self.mark_handle.visible = True


def box_edges(centre: Sequence[float], half: Sequence[float]) -> np.ndarray:
    """The 12 edges (12, 2, 3) of the axis-aligned box ``centre ± half``."""
    c, h = np.asarray(centre, float), np.asarray(half, float)
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    pts = c + corners * h
    edges = []
    for i in range(8):
        for j in range(i + 1, 8):
            if np.sum(corners[i] != corners[j]) == 1:
                edges.append([pts[i], pts[j]])
    return np.asarray(edges)


class EnvelopeBox:
    """The spec's envelope in the workspace view: the box (φx, φy, φz) ± half-widths in the frame of the
    workspace cloud (1 rad ↦ 1 m, φz relative to ``phi_z_ref``), green when the API found it contained, red
    when not, grey before a check; a sphere at the worst check point; a label with its heave range."""

    def __init__(self, scene: viser.SceneApi, name: str = "/workspace/envelope"):
        self.scene, self.name = scene, name
        self.lines = self.label = self.worst = None
        self.corners: np.ndarray | None = None  #: the box's scene edges as last drawn (tests read them)

    def remove(self) -> None:
        remove_handles(self.lines, self.label, self.worst)
        self.lines = self.label = self.worst = None
        self.corners = None

    def set(self, envelope: dict | None, phi_z_ref: float, contained: bool | None = None,
            worst_pose: Sequence[float | None] | None = None) -> None:
        self.remove()
        if not envelope:
            return
        c, hw = [float(x) for x in envelope["centre"]], [float(x) for x in envelope["half_widths"]]
        centre = WORKSPACE_ORIGIN + np.array([c[1], c[2], c[3] - phi_z_ref])
        edges = box_edges(centre, hw[1:4])
        color = ENVELOPE_UNCHECKED if contained is None else (ENVELOPE_OK if contained else ENVELOPE_BAD)
        self.corners = edges
        self.lines = self.scene.add_line_segments(f"{self.name}/box", edges.astype(np.float32), colors=color,
                                                  thickness=0.02)
        state = "" if contained is None else (" — contained" if contained else " — NOT contained")
        self.label = self.scene.add_label(
            f"{self.name}/label", f"envelope h {c[0] - hw[0]:.3f}…{c[0] + hw[0]:.3f} m{state}",
            position=centre + np.array([hw[1], -hw[2], hw[3] + 0.05]), anchor="bottom-left", font_screen_scale=0.8)
        if worst_pose and all(x is not None for x in worst_pose) and contained is not None:
            w = WORKSPACE_ORIGIN + np.array([worst_pose[1], worst_pose[2], worst_pose[3] - phi_z_ref])
            self.worst = self.scene.add_icosphere(f"{self.name}/worst", radius=0.03, color=color, position=w, **SOLID)
