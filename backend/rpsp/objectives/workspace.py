"""The feasible set (eqs. 96c-g) on a cell-centred lattice over (h, φx, φy, φz), memory-bounded.

Lattice (for a :class:`~rpsp.objectives.resolution.Resolution` (n_h, n_phi)):

* h = h0 + (i + ½)·Δh with h0 = s_min·cos γ_max, Δh = (s_max − h0)/n_h (i any integer: the box may grow
  beyond the nominal range if the feasible set reaches it);
* φx, φy = −γ_max + (j + ½)·Δφ, j ∈ [0, n_phi), Δφ = 2γ_max/n_phi. This range is *provably* complete: the
  platform tilt satisfies cos(tilt) = cos φx·cos φy, so tilt ≥ max(|φx|, |φy|) and eq. 96d excludes
  |φx| > γ_max or |φy| > γ_max;
* φz = π/4 + (k + ½)·Δφ, k any integer. (At zero tilt the sliders are defined only for φz in an interval
  centred on π/4, whatever α; the lattice is centred there and the mirror designs (a, α) ↔ (a, π/2 − α)
  see the same lattice.)

Algorithm: a probe on every ``stride``-th lattice point over the nominal box (h in the nominal range,
φz ∈ π/4 ± (π/2 + γ_max)) locates the poses that meet every constraint but KCI ("geometric" feasibility);
their index bounding box, dilated by one stride, is evaluated by one compiled kernel over the lattice
(:func:`evaluate_grid`; numpy in chunks of ``CHUNK`` poses without numba). If any geometrically feasible
point lies on a face of the box that could still move out, that face is pushed out by a stride and only
the new slabs are evaluated, so on return **no feasible cell lies on the outer layer** of the box in
h or φz, nor on a φx or φy face other than the proven bound ±γ_max. The check covers every component the
probe touched;
a component smaller than the probe spacing that the probe misses entirely would be missed (the probe is
repeated at half the stride before a design is declared empty).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import _fast
from ..kinematics import CONSTRAINT_NAMES, evaluate_constraints, inverse_kinematics
from ..model import Model
from .resolution import Resolution, resolve_resolution

#: Poses evaluated per call of the core (bounds the memory of one chunk to a few tens of MB).
CHUNK = 32768
#: Growth attempts before giving up (each pushes the touched faces out by a stride).
MAX_GROW = 12
GEO = len(CONSTRAINT_NAMES) - 1  # columns 0..GEO-1 of Constraints.violated: every constraint but KCI
assert CONSTRAINT_NAMES[GEO] == "kci"
#: n_h of the Resolution a slice's lattice is built from (only n_phi matters there: h is fixed).
MIN_SLICE_N_H = 2


@dataclass(frozen=True)
class Lattice:
    h0: float
    dh: float
    dphi: float
    gamma: float
    n_h: int
    n_phi: int

    @classmethod
    def for_model(cls, model: Model, resolution: Resolution) -> "Lattice":
        h0 = model.s_min * math.cos(model.gamma_max)
        return cls(h0=h0, dh=(model.s_max - h0) / resolution.n_h, dphi=2 * model.gamma_max / resolution.n_phi,
                   gamma=model.gamma_max, n_h=resolution.n_h, n_phi=resolution.n_phi)

    def h(self, i):
        return self.h0 + (np.asarray(i) + 0.5) * self.dh

    def phi_xy(self, j):
        return -self.gamma + (np.asarray(j) + 0.5) * self.dphi

    def phi_z(self, k):
        return math.pi / 4 + (np.asarray(k) + 0.5) * self.dphi

    @property
    def i_min(self) -> int:
        """Smallest h index with h > 0."""
        return int(math.floor(-self.h0 / self.dh - 0.5)) + 1

    @property
    def k_limit(self) -> int:
        """|k + ½|·Δφ < π: the φz range never spans a full turn."""
        return int(math.floor(math.pi / self.dphi - 0.5))

    @property
    def cell_volume(self) -> float:
        return self.dh * self.dphi ** 3

    def poses(self, idx: np.ndarray) -> np.ndarray:
        """(n, 4) cell-centre poses [h, φx, φy, φz] of the lattice indices ``idx`` (n, 4)."""
        idx = np.asarray(idx)
        return np.stack([self.h(idx[:, 0]), self.phi_xy(idx[:, 1]), self.phi_xy(idx[:, 2]),
                         self.phi_z(idx[:, 3])], axis=1)

    def nominal_box(self) -> tuple[tuple[int, int], ...]:
        kz = min(int(math.ceil((math.pi / 2 + self.gamma) / self.dphi)), self.k_limit)
        return ((max(0, self.i_min), self.n_h), (0, self.n_phi), (0, self.n_phi), (-kz, kz))


@dataclass
class PoseBatch:
    """Constraint results for a set of lattice points."""

    idx: np.ndarray        # (n, 4) lattice indices
    q: np.ndarray          # (n, 4) poses
    geo: np.ndarray        # (n,) every constraint but KCI holds
    feasible: np.ndarray   # (n,) every constraint holds
    kci: np.ndarray        # (n,) KCI where geo (NaN elsewhere)
    violation: np.ndarray | None = None      # (n,) normalised distance from geometric feasibility
    violated: np.ndarray | None = None       # (n, K) bool


def violation_measure(model: Model, q: np.ndarray, kin, cons) -> np.ndarray:
    """A dimensionless, finite distance from geometric feasibility per pose (0 iff geometrically feasible).

    Sum over legs and constraints of the normalised excesses: strokes over (s_max − s_min), slider offsets
    over (b_max − b_min), angles over γ_max; an undefined slider (r_i·e_i ≤ 0) counts 1 + (−r_i·e_i).
    """
    re = kin.re
    undefined = ~(re > 1e-12)
    ds = model.s_max - model.s_min
    db = model.b_max - model.b_min
    with np.errstate(invalid="ignore"):
        s = np.where(undefined, 0.5 * (model.s_min + model.s_max), kin.strokes)
        b = np.where(undefined, 0.5 * (model.b_min + model.b_max), kin.slider_offsets)
        v = np.sum(np.maximum(0, model.s_min - s) + np.maximum(0, s - model.s_max), axis=1) / ds
        v += np.sum(np.maximum(0, model.b_min - b) + np.maximum(0, b - model.b_max), axis=1) / db
        v += np.sum(np.where(undefined, 1.0 + np.maximum(0.0, -re), 0.0), axis=1)
        v += np.maximum(0, cons.tilt - model.gamma_max) / model.gamma_max
        ja = np.where(np.isfinite(cons.joint_angle), cons.joint_angle, model.gamma_max)
        v += np.sum(np.maximum(0, ja - model.gamma_max), axis=1) / model.gamma_max
    geo = ~cons.violated[:, :GEO].any(axis=1)
    return np.where(geo, 0.0, np.maximum(v, 1e-12))


def evaluate_points(model: Model, lat: Lattice, idx: np.ndarray, with_violation: bool = False) -> PoseBatch:
    """Constraints at lattice points ``idx`` (n, 4), in chunks. Points with tilt > γ_max by the cheap test
    cos φx·cos φy < cos γ_max are not sent to the core (they violate eq. 96d) unless ``with_violation``."""
    idx = np.asarray(idx, dtype=np.int64).reshape(-1, 4)
    n = idx.shape[0]
    q = lat.poses(idx)
    geo = np.zeros(n, dtype=bool)
    feas = np.zeros(n, dtype=bool)
    kci = np.full(n, np.nan)
    viol = np.full(n, np.inf) if with_violation else None
    violated = np.zeros((n, len(CONSTRAINT_NAMES)), dtype=bool) if with_violation else None
    if with_violation:
        send = np.arange(n)
    else:
        send = np.flatnonzero(np.cos(q[:, 1]) * np.cos(q[:, 2]) >= math.cos(model.gamma_max) - 1e-12)
    for s in range(0, send.size, CHUNK):
        sel = send[s:s + CHUNK]
        qq = q[sel]
        with np.errstate(all="ignore"):
            if with_violation:
                kin = inverse_kinematics(model, qq)
                c = evaluate_constraints(model, qq, kin=kin, with_kci=True)
            else:  # the compiled constraint kernel (no kinematics arrays needed)
                c = evaluate_constraints(model, qq, with_kci=True)
        g = ~c.violated[:, :GEO].any(axis=1)
        geo[sel] = g
        feas[sel] = c.feasible
        kci[sel] = np.where(g, c.kci, np.nan)
        if with_violation:
            viol[sel] = violation_measure(model, qq, kin, c)
            violated[sel] = c.violated
    return PoseBatch(idx=idx, q=q, geo=geo, feasible=feas, kci=kci, violation=viol, violated=violated)


def evaluate_grid(model: Model, lat: Lattice, axes: tuple[np.ndarray, ...]) -> tuple[np.ndarray, np.ndarray,
                                                                                     np.ndarray]:
    """(geo, feasible, kci) on the product of lattice index vectors ``axes`` = (i, j, l, k), each shaped
    (len(i), len(j), len(l), len(k)); kci float32, NaN where not geo. Compiled over the grid when numba is
    available (per-axis sines and cosines, no pose arrays), else through :func:`evaluate_points`."""
    ii, jj, ll, kk = (np.asarray(a, dtype=np.int64) for a in axes)
    shape = (len(ii), len(jj), len(ll), len(kk))
    if _fast.HAVE_NUMBA:
        return _fast.grid_constraints(model, lat.h(ii), lat.phi_xy(jj), lat.phi_xy(ll), lat.phi_z(kk))
    grids = np.meshgrid(ii, jj, ll, kk, indexing="ij")
    b = evaluate_points(model, lat, np.stack([g.reshape(-1) for g in grids], axis=1))
    return b.geo.reshape(shape), b.feasible.reshape(shape), b.kci.reshape(shape).astype(np.float32)


def evaluate_grid_top(model: Model, lat: Lattice, axes: tuple[np.ndarray, ...]
                      ) -> tuple[np.ndarray, np.ndarray, float | None]:
    """(geo, feasible, largest KCI over geo or None) of :func:`evaluate_grid` without its KCI array: compiled,
    the exact KCI only where its bounds leave a decision or the largest open (``rpsp._fast.grid_feasible``;
    the same geo, feasible and largest KCI, float32-rounded as the array's)."""
    ii, jj, ll, kk = (np.asarray(a, dtype=np.int64) for a in axes)
    if _fast.HAVE_NUMBA:
        g, f, top = _fast.grid_feasible(model, lat.h(ii), lat.phi_xy(jj), lat.phi_xy(ll), lat.phi_z(kk))
        return g, f, None if top is None else float(np.float32(top))
    g, f, k = evaluate_grid(model, lat, axes)
    return g, f, float(np.nanmax(k[g])) if g.any() else None


def _top(a: float | None, b: float | None) -> float | None:
    return b if a is None else (a if b is None else max(a, b))


def _evaluate_box(model: Model, lat: Lattice, box, prev=None):
    """(geo, feasible, largest KCI over geo or None, points evaluated) on ``box``; with ``prev`` = (old box ⊆
    box, its arrays and largest KCI) only box \\ old is evaluated, as at most 8 slabs: slab (d, side) = old
    extent on the axes before d, the part of box outside old on axis d, box's extent on the axes after d."""
    box = [tuple(x) for x in box]
    if prev is None:
        g, f, top = evaluate_grid_top(model, lat, tuple(np.arange(lo, hi) for lo, hi in box))
        return g, f, top, g.size
    obox, og, of, top = prev
    shape = tuple(hi - lo for lo, hi in box)
    geo = np.zeros(shape, dtype=bool)
    feas = np.zeros(shape, dtype=bool)
    core = tuple(slice(olo - lo, ohi - lo) for (lo, _), (olo, ohi) in zip(box, obox))
    geo[core], feas[core] = og, of
    n = 0
    for d in range(4):
        for lo_d, hi_d in ((box[d][0], obox[d][0]), (obox[d][1], box[d][1])):
            if hi_d <= lo_d:
                continue
            ext = [obox[e] if e < d else ((lo_d, hi_d) if e == d else box[e]) for e in range(4)]
            if any(hi <= lo for lo, hi in ext):
                continue
            g, f, t = evaluate_grid_top(model, lat, tuple(np.arange(lo, hi) for lo, hi in ext))
            sl = tuple(slice(lo - b0, hi - b0) for (lo, hi), (b0, _) in zip(ext, box))
            geo[sl], feas[sl] = g, f
            top = _top(top, t)
            n += g.size
    return geo, feas, top, n


def probe_violations(model: Model, lat: Lattice, axes: tuple[np.ndarray, ...]):
    """(q (n, 4), violated (n, len(CONSTRAINT_NAMES)) without KCI, violation measure (n,)) on the product
    of lattice index vectors ``axes``, in C order: compiled when numba is available (tested equal to
    :func:`violation_measure` on the numpy kinematics), else through :func:`evaluate_points`."""
    ii, jj, ll, kk = (np.asarray(a, dtype=np.int64) for a in axes)
    grids = np.meshgrid(ii, jj, ll, kk, indexing="ij")
    idx = np.stack([g.reshape(-1) for g in grids], axis=1)
    if not _fast.HAVE_NUMBA:
        pb = evaluate_points(model, lat, idx, with_violation=True)
        return pb.q, pb.violated, pb.violation
    q = lat.poses(idx)
    V7, viol = _fast.grid_violations(model, lat.h(ii), lat.phi_xy(jj), lat.phi_xy(ll), lat.phi_z(kk))
    violated = np.zeros((len(q), len(CONSTRAINT_NAMES)), dtype=bool)
    violated[:, :GEO] = V7
    return q, violated, viol


def _probe_axes(box, stride: int, offset: int) -> tuple[np.ndarray, ...]:
    axes = []
    for d, (lo, hi) in enumerate(box):
        start = lo + min(offset, max(0, hi - lo - 1))
        axes.append(np.arange(start, hi, stride))
    return tuple(axes)


@dataclass
class Workspace:
    """The feasible set of one design on one lattice."""

    lattice: Lattice
    box: tuple[tuple[int, int], ...] | None       # evaluated index box [lo, hi) per axis (None if empty)
    geo: np.ndarray | None                         # box-shaped bool: every constraint but KCI
    feasible: np.ndarray | None                    # box-shaped bool: every constraint
    kci_top: float | None = None                   # the largest KCI over geo (float32-rounded), None if no geo
    model: Model | None = field(default=None, repr=False)  # for :attr:`kci`, computed on first use
    n_evaluated: int = 0
    grow_steps: int = 0
    probe_best: dict | None = None                  # closest probe pose to geometric feasibility if empty
    notes: list[str] = field(default_factory=list)
    _kci: np.ndarray | None = field(default=None, repr=False)

    @property
    def kci(self) -> np.ndarray | None:
        """Box-shaped float32 KCI (NaN where not geo; None if empty), computed on first use: the evaluation
        needs only its largest value (:attr:`kci_max`), which the lattice kernel finds without it."""
        if self._kci is None and self.box is not None and self.model is not None:
            _, _, self._kci = evaluate_grid(self.model, self.lattice,
                                            tuple(np.arange(lo, hi) for lo, hi in self.box))
        return self._kci

    @property
    def n_feasible(self) -> int:
        return 0 if self.feasible is None else int(self.feasible.sum())

    @property
    def n_geo(self) -> int:
        return 0 if self.geo is None else int(self.geo.sum())

    @property
    def kci_max(self) -> float | None:
        if self.geo is None or not self.geo.any():
            return None
        return self.kci_top if self.kci_top is not None else float(np.nanmax(self.kci[self.geo]))

    def boundary_cells(self) -> np.ndarray:
        """Box-shaped mask of the cells whose feasibility differs from one of their 8 axis neighbours."""
        F = self.feasible
        P = np.pad(F, 1, mode="constant", constant_values=False)
        core = tuple(slice(1, -1) for _ in range(4))
        out = np.zeros_like(F)
        for d in range(4):
            hi, lo = list(core), list(core)
            hi[d], lo[d] = slice(2, None), slice(0, -2)
            out |= (P[tuple(hi)] != F) | (P[tuple(lo)] != F)
        return out

    def cell_poses(self, mask: np.ndarray) -> np.ndarray:
        """(n, 4) cell-centre poses of the box cells selected by ``mask`` (box-shaped bool), lattice order."""
        return self.lattice.poses(np.argwhere(mask) + np.array([lo for lo, _ in self.box]))

    def feasible_poses(self) -> np.ndarray:
        """(n, 4) poses of the feasible cells (cell centres), in lattice order."""
        return np.zeros((0, 4)) if self.feasible is None else self.cell_poses(self.feasible)

    def axes(self) -> tuple[np.ndarray, ...]:
        """Cell-centre coordinates along each axis of the box: (h, φx, φy, φz)."""
        (i0, i1), (j0, j1), (l0, l1), (k0, k1) = self.box
        lat = self.lattice
        return (lat.h(np.arange(i0, i1)), lat.phi_xy(np.arange(j0, j1)), lat.phi_xy(np.arange(l0, l1)),
                lat.phi_z(np.arange(k0, k1)))

    def h_slices(self) -> list[dict]:
        """Per-h orientation workspaces (Fig. 6): for each h with a feasible cell, its points and volume."""
        if self.feasible is None:
            return []
        hs, px, py, pz = self.axes()
        out = []
        for i, h in enumerate(hs):
            m = self.feasible[i]
            if not m.any():
                continue
            jj = np.argwhere(m)
            pts = np.stack([px[jj[:, 0]], py[jj[:, 1]], pz[jj[:, 2]]], axis=1)
            out.append({"h": float(h), "n_cells": int(m.sum()), "volume_rad3": float(m.sum() * self.lattice.dphi ** 3),
                        "points": pts})
        return out

    def orientation_workspace(self, h: float) -> dict:
        """The orientation workspace on the h slice nearest ``h`` (φx, φy, φz cell centres; Fig. 6)."""
        if self.feasible is None:
            return {"h": float(h), "points": np.zeros((0, 3)), "volume_rad3": 0.0}
        hs, px, py, pz = self.axes()
        i = int(np.argmin(np.abs(hs - h)))
        m = self.feasible[i]
        jj = np.argwhere(m)
        return {"h": float(hs[i]), "points": np.stack([px[jj[:, 0]], py[jj[:, 1]], pz[jj[:, 2]]], axis=1),
                "volume_rad3": float(m.sum() * self.lattice.dphi ** 3), "mask": m, "phi_x": px, "phi_y": py,
                "phi_z": pz}

    def touches_faces(self) -> dict[str, bool]:
        """Whether any geometrically feasible cell lies on a face of the box that could still move out.

        h and φz faces always count; a φx or φy face counts unless it is the proven bound ±γ_max (cell 0 or
        n_phi − 1), beyond which the tilt constraint (eq. 96d) excludes every pose.
        """
        g = self.geo
        if g is None:
            return {}
        (_, _), (j0, j1), (l0, l1), (_, _) = self.box
        n = self.lattice.n_phi
        return {"h_lo": bool(g[0].any()), "h_hi": bool(g[-1].any()),
                "phi_x_lo": bool(j0 > 0 and g[:, 0].any()), "phi_x_hi": bool(j1 < n and g[:, -1].any()),
                "phi_y_lo": bool(l0 > 0 and g[:, :, 0].any()), "phi_y_hi": bool(l1 < n and g[:, :, -1].any()),
                "phi_z_lo": bool(g[..., 0].any()), "phi_z_hi": bool(g[..., -1].any())}


#: most lattice cells one probe pass may visit: the nominal box's cells (its φz range grows as 1/gamma_max)
MAX_PROBE_POINTS = 60_000_000
#: lattice cells per chunk of the probe's violation report (its pose and violation arrays: ~120 B a cell)
PROBE_CHUNK = 2_000_000


def _probe_chunk_layers(axes: tuple[np.ndarray, ...]) -> int:
    """φz layers per chunk of the probe report (PROBE_CHUNK cells)."""
    return max(1, PROBE_CHUNK // max(1, len(axes[0]) * len(axes[1]) * len(axes[2])))


def _probe_report(model: Model, lat: Lattice, axes: tuple[np.ndarray, ...], stats=None) -> dict:
    """The closest probe pose to geometric feasibility and the violation counts, over the product of
    ``axes``: the first pose of least violation measure in the order of chunks of PROBE_CHUNK cells along φz
    (C order within a chunk). Compiled, one kernel keeps per chunk only its least violation (``stats``: the
    last four values of :func:`rpsp._fast.probe_report` when the probe pass already ran it); the numpy path
    evaluates chunk by chunk so that memory stays bounded (~0.25 GB) whatever the box."""
    step = _probe_chunk_layers(axes)
    best = None
    counts = np.zeros(len(CONSTRAINT_NAMES), dtype=np.int64)
    n = 0
    if _fast.HAVE_NUMBA:
        if stats is None:
            stats = _fast.probe_report(model, lat.h(axes[0]), lat.phi_xy(axes[1]), lat.phi_xy(axes[2]),
                                       lat.phi_z(axes[3]), step, geo_first=False)[1:]
        c7, best_v, best_at, best_V = stats
        counts[:GEO] += c7
        n = len(axes[0]) * len(axes[1]) * len(axes[2]) * len(axes[3])
        for c in range(len(best_v)):
            if best is None or best_v[c] < best["violation"]:
                i, j, l, kk = (int(x) for x in best_at[c])
                best = {"violation": float(best_v[c]),
                        "q": [float(lat.h(axes[0][i])), float(lat.phi_xy(axes[1][j])),
                              float(lat.phi_xy(axes[2][l])), float(lat.phi_z(axes[3][kk]))],
                        "violated": [nm for nm, v in zip(CONSTRAINT_NAMES, list(best_V[c]) + [False]) if v]}
        best.update(counts={nm: int(c) for nm, c in zip(CONSTRAINT_NAMES, counts)}, n_probe=int(n))
        return best
    for s0 in range(0, len(axes[3]), step):
        ax = axes[:3] + (axes[3][s0:s0 + step],)
        q_p, violated, violation = probe_violations(model, lat, ax)
        counts += violated.sum(axis=0)
        n += len(q_p)
        k = int(np.argmin(violation))
        if best is None or violation[k] < best["violation"]:
            best = {"violation": float(violation[k]), "q": q_p[k].tolist(),
                    "violated": [nm for nm, v in zip(CONSTRAINT_NAMES, violated[k]) if v]}
    best.update(counts={nm: int(c) for nm, c in zip(CONSTRAINT_NAMES, counts)}, n_probe=int(n))
    return best


def probe_stride(resolution: Resolution) -> int:
    return max(1, resolution.n_phi // 8)


def feasible_set(model: Model, resolution="standard") -> Workspace:
    """Locate, bound (with the face check) and evaluate the feasible set of ``model`` on the lattice."""
    res = resolve_resolution(resolution)
    lat = Lattice.for_model(model, res)
    nominal = lat.nominal_box()
    stride = probe_stride(res)
    n_eval = 0
    found = None
    empty_passes = []  # (axes, compiled report or None) of the passes that found nothing
    for pass_no, (st, off) in enumerate(((stride, stride // 2), (max(1, stride // 2), 0))):
        axes = _probe_axes(nominal, st, off)
        n_probe = int(np.prod([len(a) for a in axes], dtype=np.int64))
        if n_probe > MAX_PROBE_POINTS:
            raise ValueError(
                f"gamma_max: {model.gamma_max:.4g} rad is too small for the resolution {res.n_h}x{res.n_phi}: "
                f"the lattice cell is 2·gamma_max/n_phi = {lat.dphi:.3g} rad, so probing the φz range "
                f"±(π/2 + gamma_max) takes {n_probe:,} cells, over the cap MAX_PROBE_POINTS = "
                f"{MAX_PROBE_POINTS:,}; use a coarser resolution or a larger gamma_max")
        stats = None
        if _fast.HAVE_NUMBA and (pass_no == 1 or st == 1):
            # the last pass: geometric feasibility and the violation report in one kernel (a design it
            # finds empty needs the report; the pass before it costs a sixteenth of it at most)
            pgeo, *stats = _fast.probe_report(model, lat.h(axes[0]), lat.phi_xy(axes[1]), lat.phi_xy(axes[2]),
                                              lat.phi_z(axes[3]), _probe_chunk_layers(axes))
        elif _fast.HAVE_NUMBA:  # where the poses meeting every constraint but KCI are: no KCI needed
            pgeo = _fast.grid_geo(model, lat.h(axes[0]), lat.phi_xy(axes[1]), lat.phi_xy(axes[2]),
                                  lat.phi_z(axes[3]))
        else:
            pgeo, _, _ = evaluate_grid(model, lat, axes)
        n_eval += pgeo.size
        if pgeo.any():
            hit = np.argwhere(pgeo)
            found = (np.stack([axes[d][hit[:, d]] for d in range(4)], axis=1), st)
            break
        empty_passes.append((axes, stats))
        if st == 1:
            break
    if found is None:
        # nothing geometrically feasible: the closest probe pose and its violations, for the report (the
        # first pass's unless the last pass found a pose of smaller violation)
        best = None
        for axes, stats in empty_passes:
            rep = _probe_report(model, lat, axes, stats)
            if best is None or rep["violation"] < best["violation"]:
                best = rep
        return Workspace(lattice=lat, box=None, geo=None, feasible=None, n_evaluated=n_eval, probe_best=best)
    gi, st = found
    box = [[int(gi[:, d].min()) - st, int(gi[:, d].max()) + st + 1] for d in range(4)]
    box[0][0] = max(box[0][0], lat.i_min)
    for d in (1, 2):
        box[d] = [max(box[d][0], 0), min(box[d][1], lat.n_phi)]
    grow = 0
    prev = None  # (box, geo, feas, largest KCI) of the last evaluation: a grown box evaluates its new slabs
    while True:
        geo, feas, top, n_new = _evaluate_box(model, lat, box, prev)
        prev = (tuple(tuple(x) for x in box), geo, feas, top)
        n_eval += n_new
        ws = Workspace(lattice=lat, box=tuple(tuple(x) for x in box), geo=geo, feasible=feas, kci_top=top,
                       model=model, n_evaluated=n_eval, grow_steps=grow)
        faces = ws.touches_faces()
        if not any(faces.values()):
            return ws
        if grow >= MAX_GROW:
            ws.notes.append(f"feasible cells still on faces {sorted(k for k, v in faces.items() if v)} after "
                            f"{grow} growth steps")
            return ws
        grow += 1
        if faces["h_lo"] and box[0][0] > lat.i_min:
            box[0][0] = max(lat.i_min, box[0][0] - st)
        elif faces["h_lo"]:
            ws.notes.append("feasible cells down to the smallest positive h")
        if faces["h_hi"]:
            box[0][1] += st
        for d, name in ((1, "phi_x"), (2, "phi_y")):
            if faces[name + "_lo"]:
                box[d][0] = max(0, box[d][0] - st)
            if faces[name + "_hi"]:
                box[d][1] = min(lat.n_phi, box[d][1] + st)
        if faces["phi_z_lo"]:
            box[3][0] = max(-lat.k_limit, box[3][0] - st)
        if faces["phi_z_hi"]:
            box[3][1] = min(lat.k_limit, box[3][1] + st)
        if box[3] == [-lat.k_limit, lat.k_limit] and (faces["phi_z_lo"] or faces["phi_z_hi"]):
            ws.notes.append("phi_z range reached a full turn")


@dataclass
class SliceSet:
    """The feasible set at one heave h on the angle lattice of :class:`Lattice` (φx, φy, φz cell centres).

    ``feasible``/``geo``/``kci`` are shaped (n_phi, n_phi, n_z) over φx index j ∈ [0, n_phi), φy index
    l ∈ [0, n_phi) and φz index k ∈ [k0, k1).
    """

    h: float
    lattice: Lattice
    k_range: tuple[int, int] | None                 # evaluated φz index range [k0, k1) (None if empty)
    geo: np.ndarray | None
    feasible: np.ndarray | None
    kci: np.ndarray | None
    n_evaluated: int = 0
    grow_steps: int = 0
    notes: list[str] = field(default_factory=list)

    @property
    def n_feasible(self) -> int:
        return 0 if self.feasible is None else int(self.feasible.sum())

    @property
    def n_grid(self) -> int:
        """Lattice points of the evaluated box (n_phi² · n_z)."""
        return 0 if self.feasible is None else int(self.feasible.size)

    def axes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        lat = self.lattice
        j = np.arange(lat.n_phi)
        return lat.phi_xy(j), lat.phi_xy(j), lat.phi_z(np.arange(*self.k_range))

    def feasible_orientations(self) -> np.ndarray:
        """(n, 3) [φx, φy, φz] of the feasible cells, in lattice order (as :meth:`Workspace.h_slices`)."""
        if self.feasible is None:
            return np.zeros((0, 3))
        px, py, pz = self.axes()
        jj = np.argwhere(self.feasible)
        return np.stack([px[jj[:, 0]], py[jj[:, 1]], pz[jj[:, 2]]], axis=1)


def feasible_slice(model: Model, h: float, n_phi: int) -> SliceSet:
    """The feasible set at heave ``h`` on the angle lattice of ``Lattice.for_model`` with ``n_phi`` cells.

    φx and φy always cover their complete range ±γ_max (see the module docstring). The φz range is found as
    in :func:`feasible_set`: a probe over the nominal φz range (every φx, φy cell, every ``stride``-th φz
    cell, then at half the stride before the slice is declared empty) locates the geometrically feasible
    poses; their φz index range, dilated by one stride, is evaluated cell by cell and pushed out by a stride
    while any geometrically feasible cell lies on one of its φz faces. Inputs are not checked here (see
    :func:`rpsp.objectives.orientation_slice`).
    """
    from dataclasses import replace

    res = Resolution(MIN_SLICE_N_H, n_phi)
    # h fixed: dh = 0 makes every h index map to exactly h (only the angle lattice is used)
    base = Lattice.for_model(model, res)
    kz = base.nominal_box()[3]
    lat = replace(base, h0=float(h), dh=0.0)
    stride = probe_stride(res)
    n_eval = 0
    j = np.arange(lat.n_phi)

    def layers(ks):
        """(geo, feasible, kci) shaped (n_phi, n_phi, len(ks)) at the φz indices ks."""
        g, f, c = evaluate_grid(model, lat, (np.zeros(1, dtype=np.int64), j, j, np.asarray(ks, dtype=np.int64)))
        return g[0], f[0], c[0]

    found = None
    for st, off in ((stride, stride // 2), (max(1, stride // 2), 0)):
        ks = np.arange(kz[0] + min(off, kz[1] - kz[0] - 1), kz[1], st)
        pg, _, _ = layers(ks)
        n_eval += pg.size
        if pg.any():
            found = (ks[np.flatnonzero(pg.any(axis=(0, 1)))], st)
            break
        if st == 1:
            break
    if found is None:
        return SliceSet(h=float(h), lattice=lat, k_range=None, geo=None, feasible=None, kci=None,
                        n_evaluated=n_eval)
    gk, st = found
    k0, k1 = max(int(gk.min()) - st, -lat.k_limit), min(int(gk.max()) + st + 1, lat.k_limit)
    cache: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}  # φz index -> (geo, feasible, kci) layers
    grow = 0
    notes: list[str] = []
    while True:
        new = [k for k in range(k0, k1) if k not in cache]
        if new:
            g, f, c = layers(new)
            n_eval += g.size
            for t, k in enumerate(new):
                cache[k] = (g[..., t], f[..., t], c[..., t])
        lo, hi = bool(cache[k0][0].any()), bool(cache[k1 - 1][0].any())
        lo_moves, hi_moves = lo and k0 > -lat.k_limit, hi and k1 < lat.k_limit
        if not (lo_moves or hi_moves):
            if lo or hi:
                notes.append("phi_z range reached a full turn")
            break
        if grow >= MAX_GROW:
            notes.append(f"feasible cells still on a phi_z face after {grow} growth steps")
            break
        grow += 1
        if lo:
            k0 = max(-lat.k_limit, k0 - st)
        if hi:
            k1 = min(lat.k_limit, k1 + st)
    ks = range(k0, k1)
    geo = np.stack([cache[k][0] for k in ks], axis=-1)
    feas = np.stack([cache[k][1] for k in ks], axis=-1)
    kci = np.stack([cache[k][2] for k in ks], axis=-1).astype(np.float32)
    return SliceSet(h=float(h), lattice=lat, k_range=(k0, k1), geo=geo, feasible=feas, kci=kci,
                    n_evaluated=n_eval, grow_steps=grow, notes=notes)
