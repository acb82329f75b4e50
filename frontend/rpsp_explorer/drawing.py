"""The 3D scene of one browser: the manipulator, the clickable front plot and the workspace cloud.

Positions of the mechanism's points come from the core's pure helper
:func:`rpsp.kinematics.inverse_kinematics` (A_i, B_i, C, R, f); nothing here computes a stroke, an offset,
a KCI or a constraint for display — those numbers come from the API. The drawing itself is placement
only: a cylinder between two points, a box in a frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
import viser
import viser.transforms as vtf

from rpsp.kinematics import inverse_kinematics
from rpsp.model import make_model


def remove_handles(*handles) -> None:
    """Remove scene handles from the scene, skipping ``None`` and handles already gone (a client that left
    takes its scene with it)."""
    for h in handles:
        if h is None:
            continue
        try:
            h.remove()
        except Exception:  # noqa: BLE001 - already gone
            pass


# ---- colours -------------------------------------------------------------------------------------------
BASE = (120, 120, 130)
AXIS = (230, 170, 40)
CYLINDER = (60, 110, 200)
PISTON = (170, 200, 235)
RED = (220, 30, 30)
RED_LIGHT = (255, 120, 120)
BLOCK = (40, 160, 90)
GUIDE = (90, 90, 90)
PS_LEG = (150, 150, 160)
PLATFORM = (200, 200, 205)
CABIN = (240, 200, 120)
FRONT = (60, 110, 200)
SWEEP = (150, 150, 150)
SELECTED = (255, 200, 0)
COMPARE = (220, 0, 200)
TABLE_I = (20, 160, 60)

#: The material of every solid body the explorer draws. viser's default ("standard": three.js
#: MeshStandardMaterial, lit by an environment map) is what a first frame waits for in a software WebGL
#: (SwiftShader): the manipulator alone took 9.4 s to its first frame with it and 2.5 s with this one
#: (median of 3, headless Debian Chromium, ``benchmarks/bench_first_render.py``'s page), four bare cylinders
#: 6.6 s with the default and 2.3 s with toon. Nothing receives a shadow: a toon body that receives its own
#: shadow is striped (shadow acne), so there is no shadow pass either.
SOLID = {"material": "toon5", "cast_shadow": False, "receive_shadow": False}

#: Where the clickable front plot and the workspace cloud stand, beside the manipulator (m).
FRONT_ORIGIN = np.array([1.75, 0.3, 0.45])
FRONT_SIZE = 1.6
WORKSPACE_ORIGIN = np.array([-2.45, 0.0, 1.2])


def rotation_z_to(d: np.ndarray) -> np.ndarray:
    """wxyz of a rotation taking +Z onto the unit vector ``d``."""
    d = np.asarray(d, float)
    d = d / np.linalg.norm(d)
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, d)
    s = np.linalg.norm(axis)
    c = float(np.clip(d @ z, -1.0, 1.0))
    if s < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0]) if c > 0 else np.array([0.0, 1.0, 0.0, 0.0])
    return vtf.SO3.exp(axis / s * np.arctan2(s, c)).wxyz


def segment(p0: np.ndarray, p1: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """(midpoint, length, wxyz) of a +Z cylinder spanning p0 → p1."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    d = p1 - p0
    length = float(np.linalg.norm(d))
    if length < 1e-9:
        return p0, 1e-6, np.array([1.0, 0.0, 0.0, 0.0])
    return (p0 + p1) / 2, length, rotation_z_to(d / length)


@dataclass
class Frame:
    """What the drawing needs at one pose (all from the core's inverse kinematics)."""

    A: np.ndarray  # (4, 3)
    B: np.ndarray  # (4, 3), NaN rows where the block cannot reach
    C: np.ndarray  # (3,)
    R: np.ndarray  # (3, 3)
    f: np.ndarray  # (4, 3)
    r: np.ndarray  # (4, 3)


def model_for(a: float, alpha: float, preset: str = "default", params: dict | None = None):
    return make_model(a, alpha, preset=preset, params=params or None)


def frames(model, q: np.ndarray) -> list[Frame]:
    """Drawing frames at poses ``q`` (N, 4) via the core's inverse kinematics."""
    kin = inverse_kinematics(model, np.atleast_2d(np.asarray(q, float)))
    return [Frame(A=kin.A, B=kin.B[i], C=kin.C[i], R=kin.R[i], f=kin.f[i], r=kin.r[i])
            for i in range(kin.B.shape[0])]


class ManipulatorView:
    """Handles of one manipulator drawing in a scene; :meth:`update` moves them (call inside atomic)."""

    def __init__(self, scene: viser.SceneApi, model, name: str = "/manip"):
        self.scene = scene
        self.name = name
        self.model = model
        self._build(model)

    def _build(self, model) -> None:
        sc, n = self.scene, self.name
        a = model.a
        self.l_cyl = 2 * model.l_cyl   # cylinder body length: its mass centre sits at l_cyl from A_i
        self.l_pis = 2 * model.l_pis   # piston rod length: its mass centre sits at l_pis from B_i
        self.l_pl = model.l_pl
        self.base = sc.add_cylinder(f"{n}/base", radius=a + 0.15, height=0.04, color=BASE,
                                    position=(0, 0, -0.03), **SOLID)
        self.axes = []
        for i, (A, e) in enumerate(zip(model.A, model.e)):
            mid, length, wxyz = segment(A - 0.12 * e, A + 0.12 * e)
            self.axes.append(sc.add_cylinder(f"{n}/r_axis_{i}", radius=0.035, height=length, color=AXIS,
                                             position=mid, wxyz=wxyz, **SOLID))
        self.cyl = [sc.add_cylinder(f"{n}/leg_{i}/cylinder", radius=0.055, height=self.l_cyl, color=CYLINDER, **SOLID)
                    for i in range(4)]
        self.pis = [sc.add_cylinder(f"{n}/leg_{i}/piston", radius=0.03, height=self.l_pis, color=PISTON, **SOLID)
                    for i in range(4)]
        #: a leg out of its limits: why, beside it (hidden otherwise)
        self.why = [sc.add_label(f"{n}/leg_{i}/why", "", visible=False, anchor="bottom-left",
                                 font_screen_scale=0.75) for i in range(4)]
        self.blocks = [sc.add_box(f"{n}/block_{i}", color=BLOCK, dimensions=(0.16, 0.1, 0.08), **SOLID) for i in range(4)]
        self.guides = [sc.add_cylinder(f"{n}/guide_{i}", radius=0.018, height=model.b_max, color=GUIDE, **SOLID)
                       for i in range(4)]
        self.ps_sleeve = sc.add_cylinder(f"{n}/ps_sleeve", radius=0.06, height=0.5, color=BASE,
                                         position=(0, 0, 0.25), **SOLID)
        self.ps_leg = sc.add_cylinder(f"{n}/ps_leg", radius=0.035, height=self.l_pl, color=PS_LEG, **SOLID)
        self.platform = sc.add_cylinder(f"{n}/platform", radius=0.35, height=0.05, color=PLATFORM, **SOLID)
        self.cabin = sc.add_box(f"{n}/cabin", color=CABIN, dimensions=(1.0, 0.8, 1.2), opacity=0.5, **SOLID)
        self.post = sc.add_cylinder(f"{n}/cabin_post", radius=0.05, height=0.4, color=PS_LEG, **SOLID)
        self.d_sc = np.asarray(model.d_sc, float)

    def remove(self) -> None:
        remove_handles(self.base, *self.axes, *self.cyl, *self.pis, *self.why, *self.blocks, *self.guides,
                       self.ps_sleeve, self.ps_leg, self.platform, self.cabin, self.post)

    def rebuild(self, model) -> None:
        """Redraw for a new design (base radius and R joints move). When only the base changed (a, α: the
        bodies' lengths and the cabin are the same), the base and the R-joint axes are moved in place, a
        few messages instead of the whole machine's (a dragged design slider does this on every move)."""
        old = self.model
        same = all(getattr(old, k) == getattr(model, k) for k in ("l_cyl", "l_pis", "l_pl", "b_max")) and \
            np.array_equal(np.asarray(old.d_sc, float), np.asarray(model.d_sc, float))
        self.model = model
        if same:
            self.base.radius = model.a + 0.15
            for h, A, e in zip(self.axes, model.A, model.e):
                mid, _, wxyz = segment(A - 0.12 * e, A + 0.12 * e)
                h.position, h.wxyz = mid, wxyz
            return
        self.remove()
        self._build(model)

    def update(self, fr: Frame, bad_legs: Sequence[bool] = (False,) * 4,
               reasons: Sequence[str | None] = (None,) * 4) -> None:
        """Place every body at frame ``fr``; legs in ``bad_legs`` (and unreachable ones) turn red. A leg with a
        reason (out of its stroke or offset limits) is drawn as what is defined, its axis A_i → B_i in one
        piece (a cylinder and piston of fixed lengths would float apart), with the reason beside it; a leg
        whose B_i is undefined shows only its reason at A_i."""
        R = fr.R
        k_mp = R[:, 2]
        for i in range(4):
            A, B, f, r = fr.A[i], fr.B[i], fr.f[i], fr.r[i]
            ok = bool(np.all(np.isfinite(B)))
            red = bool(bad_legs[i]) or not ok
            why = reasons[i] if i < len(reasons) else None
            whole = ok and why is not None  # out of limits: one piece A_i → B_i
            if whole:
                mid, length, wxyz = segment(A, B)
                self.cyl[i].position, self.cyl[i].wxyz, self.cyl[i].height = mid, wxyz, length
            elif ok:
                mid, _, wxyz = segment(A, A + self.l_cyl * f)
                self.cyl[i].position, self.cyl[i].wxyz, self.cyl[i].height = mid, wxyz, self.l_cyl
                mid, _, wxyz = segment(B - self.l_pis * f, B)
                self.pis[i].position, self.pis[i].wxyz = mid, wxyz
            if ok:
                y = np.cross(k_mp, r)
                self.blocks[i].position = B
                self.blocks[i].wxyz = vtf.SO3.from_matrix(np.stack([r, y, k_mp], -1)).wxyz
            self.cyl[i].visible = self.blocks[i].visible = ok
            self.pis[i].visible = ok and not whole
            self.cyl[i].color = RED if red else CYLINDER
            self.pis[i].color = RED_LIGHT if red else PISTON
            label = why or (None if ok else f"leg {i + 1}: B_{i + 1} undefined (no solution)")
            if label:
                self.why[i].text = label
                self.why[i].position = (A + B) / 2 if ok else A + np.array([0.0, 0.0, 0.15])
            self.why[i].visible = bool(label)
            mid, _, wxyz = segment(fr.C, fr.C + self.model.b_max * r)
            self.guides[i].position, self.guides[i].wxyz = mid, wxyz
        mid, _, wxyz = segment(fr.C - self.l_pl * np.array([0, 0, 1.0]), fr.C)
        self.ps_leg.position, self.ps_leg.wxyz = mid, wxyz
        wxyz = vtf.SO3.from_matrix(R).wxyz
        self.platform.position, self.platform.wxyz = fr.C, wxyz
        self.cabin.position = fr.C + R @ self.d_sc  # the cabin's mass centre (d_sc, platform frame)
        self.cabin.wxyz = wxyz
        mid, _, wxyz = segment(fr.C, fr.C + R @ np.array([0.0, 0.0, 0.4]))
        self.post.position, self.post.wxyz = mid, wxyz


def nice_ticks(lo: float, hi: float, n: int = 4, log: bool = False) -> list[float]:
    """Round tick values inside [lo, hi]: steps of 1, 2 or 5 × 10^k, about ``n`` of them; on a log axis
    (``lo > 0``) the decades 10^k inside, or 1-2-5 within a decade when fewer than two fit."""
    if not (np.isfinite(lo) and np.isfinite(hi)) or hi <= lo:
        return []
    if log:
        if lo <= 0:
            return []
        decades = [10.0 ** k for k in range(int(np.ceil(np.log10(lo) - 1e-9)), int(np.floor(np.log10(hi) + 1e-9)) + 1)]
        if len(decades) >= 2:
            step = max(1, int(np.ceil(len(decades) / n)))
            return decades[::step]
        out = [m * 10.0 ** k for k in range(int(np.floor(np.log10(lo))) - 1, int(np.ceil(np.log10(hi))) + 1)
               for m in (1, 2, 5)]
        out = [x for x in out if lo <= x <= hi]
        if len(out) >= 2:
            return out
        return nice_ticks(lo, hi, n)  # a narrow range: linear ticks read better
    raw = (hi - lo) / max(n, 1)
    mag = 10.0 ** np.floor(np.log10(raw))
    step = next(m * mag for m in (1, 2, 5, 10) if m * mag >= raw)
    first = np.ceil(lo / step - 1e-9) * step
    vals = np.arange(first, hi + 1e-9 * step, step)
    return [float(round(v / step) * step) for v in vals]


def _sphere_mesh(subdiv: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """A unit icosphere (vertices, faces) for batched markers."""
    t = (1 + 5 ** 0.5) / 2
    v = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t], [0, 1, -t],
                  [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], float)
    f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2],
                  [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5],
                  [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]])
    verts = list(v / np.linalg.norm(v, axis=1, keepdims=True))
    faces = [tuple(x) for x in f]
    for _ in range(subdiv):
        cache: dict[tuple[int, int], int] = {}

        def mid(i, j):
            key = (min(i, j), max(i, j))
            if key not in cache:
                m = verts[i] + verts[j]
                verts.append(m / np.linalg.norm(m))
                cache[key] = len(verts) - 1
            return cache[key]

        new = []
        for a, b, c in faces:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            new += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new
    return np.asarray(verts, np.float32), np.asarray(faces, np.uint32)


SPHERE_V, SPHERE_F = _sphere_mesh(1)


class FrontPlot3D:
    """The Pareto front drawn as clickable spheres in a vertical plane beside the manipulator.

    Horizontal axis: log10(1/V_T) (fronts span decades of volume); vertical axis: Γ_pt; both scaled to the box of side ``FRONT_SIZE``. Clicking a
    sphere calls ``on_pick(index)`` with the index of the front design.
    """

    def __init__(self, scene: viser.SceneApi, on_pick: Callable[[int], None], name: str = "/front"):
        self.scene, self.name, self.on_pick = scene, name, on_pick
        self.points = None
        self.extras = None
        self.marks: dict[str, object] = {}
        self._bounds = (0.0, 1.0, 0.0, 1.0)
        o, s = FRONT_ORIGIN, FRONT_SIZE
        axes = np.array([[o, o + [s, 0, 0]], [o, o + [0, 0, s]]])
        scene.add_line_segments(f"{name}/axes", axes, colors=(40, 40, 40), thickness=0.01)
        # the axis name below the tick values (1/V_T's values on a log scale)
        scene.add_label(f"{name}/xlabel", "1/V_T (log) →", position=o + [s, 0, -0.2], anchor="top-right")
        scene.add_label(f"{name}/ylabel", "Γ_pt ↑", position=o + [-0.05, 0, s], anchor="top-right")
        self.title = scene.add_label(f"{name}/title", "front (click a point)", position=o + [0, 0, s + 0.15],
                                     anchor="bottom-left")
        #: the tick labels' texts, x (1/V_T) then y (Γ_pt), as last drawn (the browser test reads them)
        self.tick_texts: list[str] = []
        self._ticks: list = []
        self._tick_marks = None

    def to_scene(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Scene positions of objective pairs (x = 1/V_T > 0, y = Γ_pt)."""
        x0, x1, y0, y1 = self._bounds
        u = (np.log10(np.maximum(np.asarray(x, float), 1e-12)) - x0) / max(x1 - x0, 1e-12)
        v = (np.asarray(y, float) - y0) / max(y1 - y0, 1e-12)
        o = FRONT_ORIGIN
        return np.stack([o[0] + 0.05 + 0.9 * FRONT_SIZE * u, np.full_like(u, o[1]),
                         o[2] + 0.05 + 0.9 * FRONT_SIZE * v], -1)

    def set_front(self, front: list[dict], extras: list[dict] | None = None, title: str = "") -> None:
        """Draw the front (clickable) and ``extras`` (sweep front, Table I marks: not clickable)."""
        pts = [(p["inv_volume"], p["gamma_pt"]) for p in front]
        others = [(p["inv_volume"], p["gamma_pt"]) for p in (extras or []) if p.get("inv_volume") is not None
                  and p.get("gamma_pt") is not None]
        allp = np.array(pts + others, float).reshape(-1, 2)
        allp[:, 0] = np.log10(np.maximum(allp[:, 0], 1e-12))
        if len(allp):
            x0, y0 = allp.min(0)
            x1, y1 = allp.max(0)
            px, py = 0.05 * max(x1 - x0, 1e-9), 0.05 * max(y1 - y0, 1e-9)
            self._bounds = (x0 - px, x1 + px, y0 - py, y1 + py)
        self._draw_ticks()
        if self.points is not None:
            self.points.remove()
            self.points = None
        if self.extras is not None:
            self.extras.remove()
            self.extras = None
        if pts:
            xy = np.array(pts)
            pos = self.to_scene(xy[:, 0], xy[:, 1])
            n = len(pos)
            self.points = self.scene.add_batched_meshes_simple(
                f"{self.name}/points", SPHERE_V, SPHERE_F, batched_wxyzs=np.tile([1.0, 0, 0, 0], (n, 1)),
                batched_positions=pos.astype(np.float32), batched_scales=np.full(n, 0.06, np.float32),
                batched_colors=np.tile(np.array(FRONT, np.uint8), (n, 1)), lod="off", **SOLID)

            @self.points.on_click
            def _(event) -> None:
                idx = event.instance_index
                if idx is not None:
                    self.on_pick(int(idx))
        if others:
            xy = np.array(others)
            pos = self.to_scene(xy[:, 0], xy[:, 1])
            n = len(pos)
            colors = np.array([TABLE_I if p.get("table_i") else SWEEP for p in extras
                               if p.get("inv_volume") is not None and p.get("gamma_pt") is not None], np.uint8)
            self.extras = self.scene.add_batched_meshes_simple(
                f"{self.name}/extras", SPHERE_V, SPHERE_F, batched_wxyzs=np.tile([1.0, 0, 0, 0], (n, 1)),
                batched_positions=pos.astype(np.float32), batched_scales=np.full(n, 0.028, np.float32),
                batched_colors=colors, lod="off", opacity=0.8, **SOLID)
        if title:
            self.title.text = title

    def _draw_ticks(self) -> None:
        """Tick marks and values on both axes: 1/V_T (log scale) across, Γ_pt up."""
        x0, x1, y0, y1 = self._bounds
        xs, ys = nice_ticks(10 ** x0, 10 ** x1, log=True), nice_ticks(y0, y1)
        for h in self._ticks:
            h.remove()
        self._ticks = []
        o = FRONT_ORIGIN
        segs, texts = [], []
        if xs:
            px = self.to_scene(np.asarray(xs), np.full(len(xs), y0))
            for x, p in zip(xs, px):
                at = np.array([p[0], o[1], o[2]])
                segs.append([at, at - [0, 0, 0.04]])
                texts.append(f"{x:.3g}")
                self._ticks.append(self.scene.add_label(f"{self.name}/xtick_{len(self._ticks)}", texts[-1],
                                                        position=at - [0, 0, 0.05], anchor="top-center",
                                                        font_screen_scale=0.8))
        if ys:
            py = self.to_scene(np.full(len(ys), 10 ** x0), np.asarray(ys))
            for y, p in zip(ys, py):
                at = np.array([o[0], o[1], p[2]])
                segs.append([at, at - [0.04, 0, 0]])
                texts.append(f"{y:.3g}")
                self._ticks.append(self.scene.add_label(f"{self.name}/ytick_{len(self._ticks)}", texts[-1],
                                                        position=at - [0.05, 0, 0], anchor="center-right",
                                                        font_screen_scale=0.8))
        if self._tick_marks is not None:
            self._tick_marks.remove()
            self._tick_marks = None
        if segs:
            self._tick_marks = self.scene.add_line_segments(f"{self.name}/ticks", np.asarray(segs, np.float32),
                                                            colors=(40, 40, 40), thickness=0.006)
        self.tick_texts = texts

    def mark(self, key: str, point: dict | None, color: tuple[int, int, int]) -> None:
        """A highlight ring (bigger sphere) at a design's objectives; ``None`` hides it."""
        h = self.marks.get(key)
        ok = point is not None and point.get("inv_volume") is not None and point.get("gamma_pt") is not None
        if not ok:
            if h is not None:
                h.visible = False
            return
        pos = self.to_scene(np.array([point["inv_volume"]]), np.array([point["gamma_pt"]]))[0]
        if h is None:
            h = self.scene.add_icosphere(f"{self.name}/mark_{key}", radius=0.075, color=color, opacity=0.6,
                                         position=pos, **SOLID)
            self.marks[key] = h
        h.position = pos
        h.visible = True


class WorkspaceCloud:
    """Feasible orientations (φx, φy, φz) at one heave as a point cloud (1 rad ↦ 1 m) beside the machine."""

    def __init__(self, scene: viser.SceneApi, name: str = "/workspace"):
        self.scene, self.name = scene, name
        self.cloud = None
        o = WORKSPACE_ORIGIN
        L = 0.8
        seg = np.array([[o - [L, 0, 0], o + [L, 0, 0]], [o - [0, L, 0], o + [0, L, 0]], [o - [0, 0, L], o + [0, 0, L]]])
        scene.add_line_segments(f"{name}/axes", seg, colors=(80, 80, 80), thickness=0.006)
        scene.add_label(f"{name}/lx", "φx", position=o + [L, 0, 0])
        scene.add_label(f"{name}/ly", "φy", position=o + [0, L, 0])
        scene.add_label(f"{name}/lz", "φz", position=o + [0, 0, L])
        self.title = scene.add_label(f"{name}/title", "workspace slice", position=o + [0, 0, L + 0.2],
                                     anchor="bottom-center")

    def set_points(self, phis: np.ndarray, values: np.ndarray, title: str) -> None:
        """``phis`` (M, 3) rad; ``values`` (M,) in [0, 1] mapped blue → red."""
        if self.cloud is not None:
            self.cloud.remove()
            self.cloud = None
        self.title.text = title
        if len(phis) == 0:
            return
        v = np.clip(np.asarray(values, float), 0, 1)[:, None]
        colors = ((1 - v) * np.array([40, 80, 220]) + v * np.array([230, 40, 30])).astype(np.uint8)
        self.cloud = self.scene.add_point_cloud(f"{self.name}/cloud", points=(WORKSPACE_ORIGIN + phis).astype(
            np.float32), colors=colors, point_size=0.035, point_shape="circle")
