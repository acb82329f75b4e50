"""The design map: a job's grid over two design variables ((a, α), or two of an N-variable job's) as a
coloured plane in the 3D scene.

:class:`MapGrid` holds the API's sweep rows on their grid (V_T, Γ_pt, empty or not, the API's
``empty_reason``); :func:`reason_class` names the constraint that empties a design from that reason (the
core's words, read, never recomputed); :class:`ColourScale` and :func:`categories` give the colours and the
legend (:func:`legend_html`); :class:`MapPlane` draws the grid as one image on a vertical plane beside the
front plot, with the front, the Table I designs and the selected design marked on it, and turns a click's
ray into the grid cell under it (:meth:`MapPlane.cell_of_ray`). Nothing here computes an objective or a
constraint: every number comes from the API's rows.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import viser

from .drawing import SELECTED, SOLID, SPHERE_F, SPHERE_V, TABLE_I, nice_ticks

#: Where the map plane stands (lower-left corner, m) and its side (m): a vertical plane facing the initial
#: camera, above the front plot (which spans x 1.75-3.35, z 0.45-2.05 at y = 0.3), right of the cabin and
#: clear of the workspace cloud (x -3.25 to -1.65).
MAP_ORIGIN = np.array([1.85, 0.3, 2.75])
MAP_SIZE = 1.4
#: Image pixels per grid cell are chosen so the image is about this wide (the texture is filtered linearly:
#: a few pixels per cell keep the cells' edges sharp).
IMAGE_PX = 264

#: Colours: an empty design in a value map, a design the API could not evaluate, markers.
EMPTY = (205, 205, 205)
FAILED = (90, 90, 90)
FRONT_MARK = (30, 60, 200)
FEASIBLE = (40, 160, 90)
#: The empty designs' classes, in the order of the legend, with their colours (further geometry classes
#: take the next colour of GEOMETRY_COLOURS).
KCI_CLASS = "KCI below kci_min"
RESOLUTION_CLASS = "thinner than the grid"
FAILED_CLASS = "not evaluated"
CLASS_COLOURS = {"feasible": FEASIBLE, KCI_CLASS: (235, 150, 40), RESOLUTION_CLASS: (240, 220, 90),
                 FAILED_CLASS: FAILED}
GEOMETRY_COLOURS = [(200, 50, 50), (150, 60, 170), (90, 120, 220), (200, 90, 150), (120, 70, 40),
                    (60, 170, 190), (230, 110, 90), (110, 110, 60)]

#: viridis at 9 evenly spaced stops (matplotlib's table), interpolated linearly between them
VIRIDIS = np.array([[68, 1, 84], [71, 44, 122], [59, 81, 139], [44, 113, 142], [33, 144, 141],
                    [39, 173, 129], [92, 200, 99], [170, 220, 50], [253, 231, 37]], float)

#: The maps one can choose: (label, row field, unit).
MAPS = {"V_T": ("volume", "m·rad³"), "Γ_pt": ("gamma_pt", "W"), "feasibility": ("feasibility", "")}


def reason_class(empty: bool | None, reason: str | None, failed: bool = False) -> str:
    """The class a design's map cell is coloured by: ``feasible``, or what empties its workspace, read from
    the API's ``empty_reason`` (the core's sentence): ``KCI below kci_min`` ("kci: …"), ``geometry: <the
    constraints the closest probed pose violates>`` ("geometry: … violates slider_max (…)"), ``thinner than
    the grid`` ("resolution: …"), ``not evaluated`` for a failed row; another sentence by its first word."""
    if failed or empty is None:
        return FAILED_CLASS
    if not empty:
        return "feasible"
    text = (reason or "").strip()
    head = text.split(":", 1)[0].strip().lower()
    if head == "kci":
        return KCI_CLASS
    if head == "resolution":
        return RESOLUTION_CLASS
    if head == "geometry":
        m = re.search(r"violates ([a-z_]+(?:, [a-z_]+)*)", text)
        return f"geometry: {m.group(1)}" if m else "geometry"
    return head or "empty (no reason given)"


def viridis(t: np.ndarray) -> np.ndarray:
    """(…, 3) uint8 colours of ``t`` in [0, 1] (clipped; NaN → 0)."""
    t = np.clip(np.nan_to_num(np.asarray(t, float), nan=0.0), 0.0, 1.0)
    x = t * (len(VIRIDIS) - 1)
    i = np.minimum(np.floor(x).astype(int), len(VIRIDIS) - 2)
    f = (x - i)[..., None]
    return np.round(VIRIDIS[i] * (1 - f) + VIRIDIS[i + 1] * f).astype(np.uint8)


@dataclass
class ColourScale:
    """A continuous scale over [lo, hi] (logarithmic when ``log``): value → viridis colour, tick values."""

    lo: float
    hi: float
    log: bool = False

    @classmethod
    def of(cls, values: np.ndarray) -> ColourScale | None:
        """The scale spanning the finite values (log when they are positive and span more than 10×);
        None when there is none."""
        v = np.asarray(values, float)
        v = v[np.isfinite(v)]
        if not len(v):
            return None
        lo, hi = float(v.min()), float(v.max())
        if hi <= lo:
            pad = abs(lo) * 0.01 or 1e-9
            lo, hi = lo - pad, hi + pad
        return cls(lo, hi, log=bool(lo > 0 and hi / lo > 10))

    def fraction(self, values: np.ndarray) -> np.ndarray:
        v = np.asarray(values, float)
        if self.log:
            with np.errstate(divide="ignore", invalid="ignore"):
                return (np.log10(v) - math.log10(self.lo)) / (math.log10(self.hi) - math.log10(self.lo))
        return (v - self.lo) / (self.hi - self.lo)

    def colours(self, values: np.ndarray) -> np.ndarray:
        """(…, 3) uint8; non-finite values get :data:`EMPTY`."""
        v = np.asarray(values, float)
        out = viridis(self.fraction(v))
        out[~np.isfinite(v)] = EMPTY
        return out

    def ticks(self) -> list[tuple[float, float]]:
        """(value, fraction along the bar) of round values inside the scale."""
        vals = nice_ticks(self.lo, self.hi, n=4, log=self.log)
        return [(v, float(self.fraction(np.array([v]))[0])) for v in vals]


def categories(classes: np.ndarray) -> dict[str, tuple[int, int, int]]:
    """Colour of each class present, in legend order: feasible, KCI, the geometry classes (commonest
    first), resolution, others, not evaluated."""
    names = list(dict.fromkeys(str(c) for c in np.asarray(classes, object).ravel()))
    counts = {n: int(np.sum(np.asarray(classes, object) == n)) for n in names}
    geo = sorted([n for n in names if n.startswith("geometry")], key=lambda n: (-counts[n], n))
    fixed = [n for n in ("feasible", KCI_CLASS) if n in names]
    rest = [n for n in names if n not in fixed and n not in geo and n not in (RESOLUTION_CLASS, FAILED_CLASS)]
    tail = [n for n in (RESOLUTION_CLASS, FAILED_CLASS) if n in names]
    out: dict[str, tuple[int, int, int]] = {}
    extra = iter(GEOMETRY_COLOURS * 4)
    for n in fixed + geo + sorted(rest) + tail:
        out[n] = CLASS_COLOURS.get(n) or next(extra)
    return out


@dataclass
class MapGrid:
    """A finished grid over (x, y) ((a, α), or two variables of an N-variable job): the API's rows on the
    grid, x index first."""

    xs: np.ndarray                     # (n_x,) values of x
    ys: np.ndarray                     # (n_y,) values of y
    rows: list[list[dict]]             # rows[i][j]: the API's row of (xs[i], ys[j])
    x: str = "a"
    y: str = "alpha"
    resolution: str = "coarse"
    job_id: str = ""
    classes: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.classes = np.array([[reason_class(r.get("empty"), r.get("empty_reason"), bool(r.get("failed")))
                                  for r in col] for col in self.rows], object)

    @classmethod
    def from_columns(cls, cols: dict[str, list], x: str = "a", y: str = "alpha", **kw) -> MapGrid:
        """The grid of a sweep's rows given as columns (``GET /jobs/{id}/rows?format=columns``), in any order:
        each row goes to the cell of its (x, y) values."""
        xv, yv = np.asarray(cols[x], float), np.asarray(cols[y], float)
        xs, ys = np.unique(xv), np.unique(yv)
        if len(xs) * len(ys) != len(xv):
            raise ValueError(f"rows: {len(xv)} rows are not a {len(xs)} x {len(ys)} grid of ({x}, {y})")
        keys = list(cols)
        rows: list[list[dict | None]] = [[None] * len(ys) for _ in xs]
        for k in range(len(xv)):
            i, j = int(np.searchsorted(xs, xv[k])), int(np.searchsorted(ys, yv[k]))
            rows[i][j] = {f: cols[f][k] for f in keys}
        if any(r is None for col in rows for r in col):
            raise ValueError(f"rows: the ({x}, {y}) values do not fill their grid (a value repeated)")
        return cls(xs=xs, ys=ys, rows=rows, x=x, y=y, **kw)  # type: ignore[arg-type]

    @property
    def shape(self) -> tuple[int, int]:
        return len(self.xs), len(self.ys)

    def field(self, name: str) -> np.ndarray:
        """(n_x, n_y) floats of a row field, NaN where empty, failed or missing."""
        out = np.full(self.shape, np.nan)
        for i, col in enumerate(self.rows):
            for j, r in enumerate(col):
                v = r.get(name)
                if v is not None and not r.get("empty") and not r.get("failed"):
                    out[i, j] = float(v)
        return out

    def step(self) -> tuple[float, float]:
        """The grid's spacing in x and y (1 when a variable has one value)."""
        dx = float(np.diff(self.xs).mean()) if len(self.xs) > 1 else 1.0
        dy = float(np.diff(self.ys).mean()) if len(self.ys) > 1 else 1.0
        return dx, dy

    def extent(self) -> tuple[float, float, float, float]:
        """(x0, x1, y0, y1) the plane covers: every grid point is the centre of its cell."""
        dx, dy = self.step()
        return (float(self.xs[0] - dx / 2), float(self.xs[-1] + dx / 2),
                float(self.ys[0] - dy / 2), float(self.ys[-1] + dy / 2))

    def cell_at(self, xv: float, yv: float) -> tuple[int, int] | None:
        """Indices (i, j) of the cell holding (xv, yv), None outside the plane."""
        x0, x1, y0, y1 = self.extent()
        ex, ey = 1e-9 * (x1 - x0), 1e-9 * (y1 - y0)  # an edge given in floating point belongs to the plane
        if not (x0 - ex <= xv <= x1 + ex and y0 - ey <= yv <= y1 + ey):
            return None
        xv, yv = min(max(xv, x0), x1), min(max(yv, y0), y1)
        nx, ny = self.shape
        i = min(max(int((xv - x0) / (x1 - x0) * nx), 0), nx - 1)
        j = min(max(int((yv - y0) / (y1 - y0) * ny), 0), ny - 1)
        return i, j

    def colours(self, which: str) -> tuple[np.ndarray, ColourScale | None, dict[str, tuple[int, int, int]]]:
        """(n_x, n_y, 3) uint8 colours of map ``which`` (a key of :data:`MAPS`), its scale (value maps) and
        its classes' colours (the feasibility map; the value maps' ``empty``/``not evaluated`` entries)."""
        if which == "feasibility":
            cats = categories(self.classes)
            out = np.zeros(self.shape + (3,), np.uint8)
            for name, c in cats.items():
                out[self.classes == name] = c
            return out, None, cats
        values = self.field(MAPS[which][0])
        scale = ColourScale.of(values)
        out = scale.colours(values) if scale else np.tile(np.array(EMPTY, np.uint8), self.shape + (1,))
        failed = self.classes == FAILED_CLASS
        out[failed] = FAILED
        cats = {}
        if np.any(~np.isfinite(values) & ~failed):
            cats["empty workspace"] = EMPTY
        if failed.any():
            cats[FAILED_CLASS] = FAILED
        return out, scale, cats

    def counts(self) -> dict[str, int]:
        names, n = np.unique(self.classes.astype(str), return_counts=True)
        return {str(k): int(v) for k, v in zip(names, n)}


def image_of(colours: np.ndarray, px: int = IMAGE_PX) -> np.ndarray:
    """The plane's image (H, W, 3) of cell colours (n_x, n_y, 3): x across (left → right), y up (the first
    row of the image is the largest y), each cell a block of pixels."""
    nx, ny = colours.shape[:2]
    k = max(1, px // max(nx, ny))
    img = np.transpose(colours, (1, 0, 2))[::-1]  # (n_y, n_x, 3), largest y first
    return np.repeat(np.repeat(img, k, axis=0), k, axis=1)


def legend_html(which: str, scale: ColourScale | None, cats: dict[str, tuple[int, int, int]],
                counts: dict[str, int] | None = None) -> str:
    """The colour legend with values: a gradient bar with tick values for V_T / Γ_pt (plus the swatches of
    empty and failed designs), one swatch per class for the feasibility map."""
    def swatch(c, label):
        return (f'<div style="display:flex;align-items:center;gap:6px;margin:2px 0">'
                f'<span style="display:inline-block;width:14px;height:14px;border:1px solid #555;'
                f'background:rgb{tuple(int(x) for x in c)}"></span><span>{label}</span></div>')
    parts = ['<div style="font-size:0.8em;padding:0 8px">']
    if scale is not None:
        stops = ", ".join(f"rgb{tuple(int(x) for x in viridis(np.array([t]))[0])} {100 * t:.0f}%"
                          for t in np.linspace(0, 1, 9))
        unit = MAPS[which][1]
        parts.append(f"<div><b>{which}</b> ({unit}{', log scale' if scale.log else ''}): "
                     f"{scale.lo:.4g} … {scale.hi:.4g}</div>")
        parts.append(f'<div style="height:14px;border:1px solid #555;background:linear-gradient(to right, '
                     f'{stops})"></div><div style="position:relative;height:1.2em">')
        for v, t in scale.ticks():
            parts.append(f'<span style="position:absolute;left:{100 * t:.1f}%;transform:translateX(-50%)">'
                         f"{v:.3g}</span>")
        parts.append("</div>")
    elif which == "feasibility":
        parts.append("<div><b>feasibility</b>: what empties the workspace (the API's reason)</div>")
    for name, c in cats.items():
        n = f" ({counts[name]})" if counts and name in counts else ""
        parts.append(swatch(c, f"{name}{n}"))
    parts.append("</div>")
    return "".join(parts)


#: The symbols and units of the (a, α) map's axes; another variable is named as the API names it.
AXIS_NAMES = {"a": ("a", "m"), "alpha": ("α", "rad")}


def axis_label(name: str, unit: str | None = None) -> str:
    """An axis title: ``a (m)``, ``α (rad)``, ``s_max (m)`` (``unit`` for a variable other than a, α)."""
    sym, u = AXIS_NAMES.get(name, (name, unit or ""))
    return f"{sym} ({u})" if u else sym


class MapPlane:
    """The map in the scene: one image on a vertical plane (x = the first variable across, y = the second
    up), axis ticks, a title, and markers (front, Table I, selected). Clicking the plane calls
    ``on_pick(i, j)`` with the grid cell under the click."""

    def __init__(self, scene: viser.SceneApi, on_pick: Callable[[int, int], None], name: str = "/map"):
        self.scene, self.name, self.on_pick = scene, name, on_pick
        self.grid: MapGrid | None = None
        self.image = None
        self._ticks: list = []
        self._marks: dict[str, object] = {}
        o, s = MAP_ORIGIN, MAP_SIZE
        self.frame = scene.add_line_segments(
            f"{name}/frame", np.array([[o, o + [s, 0, 0]], [o + [s, 0, 0], o + [s, 0, s]], [o + [s, 0, s], o + [0, 0, s]],
                                       [o + [0, 0, s], o]], np.float32), colors=(40, 40, 40), thickness=0.008)
        self.title = scene.add_label(f"{name}/title", "design map: waiting for the first sweep…",
                                     position=o + [0, 0, s + 0.08], anchor="bottom-left")
        self.xlabel = scene.add_label(f"{name}/xlabel", "a (m) →", position=o + [s, 0, -0.17], anchor="top-right")
        self.ylabel = scene.add_label(f"{name}/ylabel", "α (rad) ↑", position=o + [-0.05, 0, s + 0.08],
                                      anchor="bottom-right")
        #: the tick labels' texts, x then y, as last drawn
        self.tick_texts: list[str] = []
        self.visible = True

    # ---- geometry ---------------------------------------------------------------------------------------
    def to_scene(self, xv: np.ndarray, yv: np.ndarray) -> np.ndarray:
        """Scene positions (just in front of the plane) of design-variable values, on the shown grid's extent."""
        if self.grid is None:
            raise ValueError("map: no grid shown yet")
        x0, x1, y0, y1 = self.grid.extent()
        u = (np.asarray(xv, float) - x0) / (x1 - x0)
        v = (np.asarray(yv, float) - y0) / (y1 - y0)
        o = MAP_ORIGIN
        return np.stack([o[0] + MAP_SIZE * u, np.full_like(u, o[1] - 0.03), o[2] + MAP_SIZE * v], -1)

    def values_of_ray(self, origin: Sequence[float], direction: Sequence[float]) -> tuple[float, float] | None:
        """The (x, y) design-variable values where a click's ray meets the plane (None if it misses it)."""
        if self.grid is None:
            return None
        p0, d = np.asarray(origin, float), np.asarray(direction, float)
        if abs(d[1]) < 1e-12:
            return None
        t = (MAP_ORIGIN[1] - p0[1]) / d[1]
        if t <= 0:
            return None
        hit = p0 + t * d
        u, v = (hit[0] - MAP_ORIGIN[0]) / MAP_SIZE, (hit[2] - MAP_ORIGIN[2]) / MAP_SIZE
        if not (-1e-6 <= u <= 1 + 1e-6 and -1e-6 <= v <= 1 + 1e-6):
            return None
        x0, x1, y0, y1 = self.grid.extent()
        u, v = min(max(u, 0.0), 1.0), min(max(v, 0.0), 1.0)
        return x0 + u * (x1 - x0), y0 + v * (y1 - y0)

    def cell_of_ray(self, origin: Sequence[float], direction: Sequence[float]) -> tuple[int, int] | None:
        vals = self.values_of_ray(origin, direction)
        return None if vals is None or self.grid is None else self.grid.cell_at(*vals)

    # ---- drawing ----------------------------------------------------------------------------------------
    def show(self, grid: MapGrid, colours: np.ndarray, title: str,
             labels: tuple[str, str] | None = None) -> None:
        """Draw ``grid`` coloured by ``colours`` (n_x, n_y, 3) with axis titles ``labels`` (default: the grid's
        variables, :func:`axis_label`; call inside ``client.atomic()``)."""
        xl, yl = labels or (axis_label(grid.x), axis_label(grid.y))
        self.xlabel.text, self.ylabel.text = f"{xl} →", f"{yl} ↑"
        self.grid = grid
        img = image_of(colours)
        o, s = MAP_ORIGIN, MAP_SIZE
        # the image's local x is across, its local y is down the picture: x ↦ world +x, y ↦ world −z
        self.image = self.scene.add_image(f"{self.name}/image", img, render_width=s, render_height=s,
                                          format="png", position=o + [s / 2, 0, s / 2],
                                          wxyz=(math.cos(-math.pi / 4), math.sin(-math.pi / 4), 0.0, 0.0),
                                          cast_shadow=False, receive_shadow=False, visible=self.visible)

        @self.image.on_click
        def _(event) -> None:
            cell = self.cell_of_ray(event.ray_origin, event.ray_direction)
            if cell is not None:
                self.on_pick(*cell)

        self.title.text = title
        self._draw_ticks()

    def _draw_ticks(self) -> None:
        g = self.grid
        if g is None:
            return
        for h in self._ticks:
            h.remove()
        self._ticks, texts = [], []
        x0, x1, y0, y1 = g.extent()
        o = MAP_ORIGIN
        for v in nice_ticks(max(x0, g.xs[0]), min(x1, g.xs[-1])):
            p = self.to_scene(np.array([v]), np.array([y0]))[0]
            texts.append(f"{v:.3g}")
            self._ticks.append(self.scene.add_label(f"{self.name}/xtick_{len(self._ticks)}", texts[-1],
                                                    position=(p[0], o[1], o[2] - 0.03), anchor="top-center",
                                                    font_screen_scale=0.8, visible=self.visible))
        for v in nice_ticks(max(y0, g.ys[0]), min(y1, g.ys[-1])):
            p = self.to_scene(np.array([x0]), np.array([v]))[0]
            texts.append(f"{v:.3g}")
            self._ticks.append(self.scene.add_label(f"{self.name}/ytick_{len(self._ticks)}", texts[-1],
                                                    position=(o[0] - 0.03, o[1], p[2]), anchor="center-right",
                                                    font_screen_scale=0.8, visible=self.visible))
        self.tick_texts = texts

    def mark(self, front: Sequence[dict], table_i: Sequence[dict], selected: tuple[float, float] | None) -> None:
        """Markers on the plane: the shown front's designs (blue), Table I (green), the selected design
        (a yellow ring; call inside ``client.atomic()``)."""
        if self.grid is None:
            return
        for key, pts, colour, size in (("front", front, FRONT_MARK, 0.025), ("table_i", table_i, TABLE_I, 0.03)):
            old = self._marks.pop(key, None)
            if old is not None:
                old.remove()
            xy = np.array([(p[self.grid.x], p[self.grid.y]) for p in pts
                           if p.get(self.grid.x) is not None and p.get(self.grid.y) is not None], float).reshape(-1, 2)
            if not len(xy):
                continue
            pos = self.to_scene(xy[:, 0], xy[:, 1]).astype(np.float32)
            n = len(pos)
            self._marks[key] = self.scene.add_batched_meshes_simple(
                f"{self.name}/{key}", SPHERE_V, SPHERE_F, batched_wxyzs=np.tile([1.0, 0, 0, 0], (n, 1)),
                batched_positions=pos, batched_scales=np.full(n, size, np.float32),
                batched_colors=np.tile(np.array(colour, np.uint8), (n, 1)), lod="off", **SOLID,
                visible=self.visible)
        h = self._marks.get("selected")
        if selected is None:
            if h is not None:
                h.visible = False
            return
        pos = self.to_scene(np.array([selected[0]]), np.array([selected[1]]))[0]
        if h is None:
            ring = _ring(0.055, 0.012)
            h = self.scene.add_mesh_simple(f"{self.name}/selected", ring[0], ring[1], color=SELECTED,
                                           position=pos, side="double", **SOLID)
            self._marks["selected"] = h
        h.position = pos
        h.visible = self.visible

    def set_visible(self, on: bool) -> None:
        self.visible = on
        for h in [self.image, self.frame, self.title, self.xlabel, self.ylabel, *self._ticks, *self._marks.values()]:
            if h is not None:
                h.visible = on


def _ring(radius: float, width: float, n: int = 32) -> tuple[np.ndarray, np.ndarray]:
    """A flat annulus in the xz plane (facing the camera), as (vertices, faces)."""
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    outer = np.stack([(radius + width) * np.cos(t), np.full(n, -0.005), (radius + width) * np.sin(t)], -1)
    inner = np.stack([radius * np.cos(t), np.full(n, -0.005), radius * np.sin(t)], -1)
    v = np.concatenate([outer, inner]).astype(np.float32)
    f = []
    for k in range(n):
        k2 = (k + 1) % n
        f += [[k, k2, n + k], [k2, n + k2, n + k]]
    return v, np.asarray(f, np.uint32)
