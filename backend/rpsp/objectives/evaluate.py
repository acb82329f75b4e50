"""V_T, Γ_pt and the rest of one design's objectives (eqs. 90-93)."""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..dynamics import leg_power_tensor
from ..model import Model
from .power import PowerMaximum, maximise_power, maximise_power_at
from .resolution import Resolution, resolve_resolution
from .workspace import Workspace, feasible_set, feasible_slice

#: Poses per call of leg_power_tensor (memory: N·64 doubles per intermediate).
POWER_CHUNK = 8192
CONVENTIONS = ("twist", "euler")
VOLUME_MODES = ("4d", "literal")
#: Bumped whenever this package changes a number; part of every design cache key.
OBJECTIVES_VERSION = "4"
ESTIMATORS = ("supersampled", "centres")
#: Angle cells per axis of an orientation slice (:func:`orientation_slice`).
SLICE_N_PHI_MIN, SLICE_N_PHI_MAX = 4, 96


def check_D(D: Any) -> float:
    try:
        d = float(D)
    except (TypeError, ValueError):
        raise ValueError(f"D: must be a positive number (platform speed ‖ν‖), got {D!r}") from None
    if isinstance(D, bool) or not math.isfinite(d) or d <= 0:
        raise ValueError(f"D: must be finite and > 0 (platform speed ‖ν‖), got {D!r}")
    return d


def check_convention(convention: str) -> str:
    if convention not in CONVENTIONS:
        raise ValueError(f"convention: must be one of {CONVENTIONS}, got {convention!r}")
    return convention


def check_volume_mode(volume_mode: str) -> str:
    if volume_mode not in VOLUME_MODES:
        raise ValueError(f"volume_mode: must be one of {VOLUME_MODES}, got {volume_mode!r}")
    return volume_mode


def lambda_pt(model: Model, q: np.ndarray, D: float = 1.0, convention: str = "twist") -> np.ndarray:
    """λ_pt (W) at poses q (N, 4): max over ‖ν‖ = D of |P_trans(ν)| (eq. 90), in chunks. The maximiser and
    its residual come with :func:`power_maximum`."""
    return power_maximum(model, q, D=D, convention=convention).lam


def power_maximum(model: Model, q: np.ndarray, D: float = 1.0, convention: str = "twist") -> PowerMaximum:
    """Eq. 90 at poses q (N, 4): λ_pt (W), the maximising ν (‖ν‖ = D) and the relative stationarity residual
    per pose, and the most refinement iterations any pose needed; in chunks of POWER_CHUNK poses."""
    D = check_D(D)
    check_convention(convention)
    q = np.atleast_2d(np.asarray(q, dtype=float))
    if convention == "twist":  # tensor and maximiser per chunk of poses in cache when compiled (power.py)
        return maximise_power_at(model, q, D=D)
    lam = np.empty(q.shape[0])
    nu = np.empty((q.shape[0], 4))
    res = np.empty(q.shape[0])
    iters = 0
    for s in range(0, q.shape[0], POWER_CHUNK):
        S = leg_power_tensor(model, q[s:s + POWER_CHUNK], convention=convention)
        m = maximise_power(S, D=D)
        lam[s:s + POWER_CHUNK], nu[s:s + POWER_CHUNK], res[s:s + POWER_CHUNK] = m.lam, m.nu, m.residual
        iters = max(iters, m.iterations)
    return PowerMaximum(lam=lam, nu=nu, residual=res, iterations=iters)


@dataclass
class DesignEvaluation:
    a: float
    alpha: float
    volume: float                 # V_T, m·rad³ (4d) or rad³ summed over h slices (literal, eq. 92)
    inv_volume: float | None      # 1/V_T (None when empty)
    gamma_pt: float | None        # Γ_pt, W (None when empty)
    n_feasible: int
    h_range: tuple[float, float] | None
    kci_max: float | None         # largest KCI over poses meeting every other constraint
    empty: bool
    empty_reason: str | None
    infeasibility: float          # 0 when non-empty; > 0 grows with the distance from feasibility
    wall_s: float
    resolution: Resolution
    convention: str
    D: float = 1.0
    volume_mode: str = "4d"
    lambda_max: float | None = None
    lambda_min: float | None = None
    max_residual: float | None = None
    n_evaluated: int = 0
    cache_key: str = ""
    notes: list[str] = field(default_factory=list)
    workspace: Workspace | None = field(default=None, repr=False)
    lam: np.ndarray | None = field(default=None, repr=False)  # λ_pt per feasible cell (workspace order)

    def to_dict(self) -> dict[str, Any]:
        def f(x):
            return None if x is None or not math.isfinite(x) else float(x)
        return {
            "a": float(self.a), "alpha": float(self.alpha), "volume": float(self.volume),
            "inv_volume": f(self.inv_volume), "gamma_pt": f(self.gamma_pt), "n_feasible": int(self.n_feasible),
            "h_range": None if self.h_range is None else [float(self.h_range[0]), float(self.h_range[1])],
            "kci_max": f(self.kci_max), "empty": bool(self.empty), "empty_reason": self.empty_reason,
            "infeasibility": float(self.infeasibility), "wall_s": float(self.wall_s),
            "resolution": self.resolution.to_dict(), "convention": self.convention, "D": float(self.D),
            "volume_mode": self.volume_mode, "lambda_max": f(self.lambda_max), "lambda_min": f(self.lambda_min),
            "max_residual": f(self.max_residual), "n_evaluated": int(self.n_evaluated),
            "cache_key": self.cache_key, "notes": list(self.notes),
        }


def design_cache_key(model: Model, resolution="standard", D: float = 1.0, convention: str = "twist",
                     volume_mode: str = "4d", estimator: str = "supersampled") -> str:
    """Stable key of one evaluation: the model's key plus resolution, D, convention, volume mode, estimator."""
    res = resolve_resolution(resolution)
    payload = json.dumps({"m": model.cache_key(), "r": [res.n_h, res.n_phi], "D": repr(check_D(D)),
                          "c": check_convention(convention), "v": check_volume_mode(volume_mode), "e": estimator,
                          "ov": OBJECTIVES_VERSION}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(payload.encode()).hexdigest()[:32]


def _fmt_q(q) -> str:
    return f"(h={q[0]:.3f} m, φx={q[1]:.3f}, φy={q[2]:.3f}, φz={q[3]:.3f} rad)"


def _subcells_feasible(model: Model, qb: np.ndarray, step: np.ndarray, offs: np.ndarray) -> np.ndarray:
    """(n, 16) feasibility (every constraint of eq. 96c-g) at the points qb[n] + offs[o]·step, compiled when
    numba is available (the kernel generates the points in ``offs``' order)."""
    from .. import _fast
    if len(qb) == 0:
        return np.zeros((0, len(offs)), dtype=bool)
    if _fast.HAVE_NUMBA:
        return _fast.subcells_feasible(model, qb, step)
    from ..kinematics import evaluate_constraints
    q = (qb[:, None, :] + offs[None] * step).reshape(-1, 4)
    with np.errstate(all="ignore"):
        return evaluate_constraints(model, q, with_kci=model.kci_min > 0).feasible.reshape(-1, len(offs))


def _supersampled(model: Model, ws, D: float, convention: str, unit: float):
    """V_T and Γ_pt with the boundary cells supersampled: each cell whose feasibility differs from an axis
    neighbour is evaluated at the 2⁴ points (±¼ cell per axis) of a twice finer lattice and counts the
    fraction of them that are feasible. Point sampling stays unbiased; the boundary, where a plain count of
    cell centres is quantised by whole layers, gets the finer lattice. λ_pt is evaluated at every feasible
    cell centre (a boundary cell with a feasible centre weighs it by its fraction) and, for a boundary cell
    whose centre is infeasible, once at the centroid of its feasible sub-points, weighted by its fraction
    (midpoint rule on the feasible part; λ at every feasible sub-point instead moved Γ_pt by ≤ 0.15 % on
    Table I for 4× the evaluations, docs/objectives.md)."""
    lat = ws.lattice
    B = ws.boundary_cells()
    F = ws.feasible
    offs = np.array(np.meshgrid(*[[-0.25, 0.25]] * 4, indexing="ij")).reshape(4, -1).T  # (16, 4)
    step = np.array([lat.dh, lat.dphi, lat.dphi, lat.dphi])
    qb = ws.cell_poses(B)
    feas_sub = _subcells_feasible(model, qb, step, offs)  # (n_boundary, 16)
    frac_b = feas_sub.mean(axis=1)
    centre_b = F[B]
    q_c = ws.feasible_poses()
    outside = ~centre_b & (frac_b > 0)

    def sub_poses(rows, sel):  # the selected sub-points of boundary cells ``rows`` (no (n, 16, 4) array)
        r, o = np.nonzero(sel)
        return qb[rows[r]] + offs[o] * step

    fo = feas_sub[outside]
    q_o = qb[outside] + (fo @ offs) / fo.sum(axis=1)[:, None] * step
    w_o = frac_b[outside]
    pm = power_maximum(model, np.concatenate([q_c, q_o]), D=D, convention=convention)
    lam_all, resid_all = pm.lam, pm.residual
    lam_c, lam_o = lam_all[:len(q_c)], lam_all[len(q_c):]
    if len(lam_o) and not np.all(np.isfinite(lam_o)):
        # a centroid outside the set where λ is undefined: that cell's feasible sub-points instead
        bad = np.flatnonzero(~np.isfinite(lam_o))
        rows = np.flatnonzero(outside)[bad]
        sel = feas_sub[rows]
        lam_s = lambda_pt(model, sub_poses(rows, sel), D=D, convention=convention)
        owner = np.repeat(np.arange(len(rows)), sel.sum(axis=1))
        lam_o[bad] = np.bincount(owner, weights=lam_s, minlength=len(rows)) / sel.sum(axis=1)
    # weights: interior feasible centres 1; boundary cells with a feasible centre their fraction (λ of the
    # centre); the other boundary cells their fraction (λ at their centroid)
    Fb = np.zeros_like(F, dtype=float)
    Fb[B] = frac_b
    w_c = np.where(B[F], Fb[F], 1.0)
    cells = float(w_c.sum() + w_o.sum())
    volume = cells * unit
    gamma = float((np.sum(w_c * lam_c) + np.sum(w_o * lam_o)) / cells) if cells > 0 else float("nan")
    return volume, gamma, lam_c, resid_all if len(resid_all) else np.zeros(1)


def evaluate_design(model: Model, resolution="standard", D: float = 1.0, convention: str = "twist",
                    volume_mode: str = "4d", keep_workspace: bool = False,
                    estimator: str = "supersampled") -> DesignEvaluation:
    """V_T, Γ_pt and diagnostics of one design (see docs/objectives.md).

    ``estimator="supersampled"`` (default) evaluates the boundary cells on a twice finer lattice
    (:func:`_supersampled`); ``"centres"`` counts feasible cell centres only.

    An empty workspace is a result (``empty=True`` with ``empty_reason`` and ``infeasibility`` > 0),
    not an error. Bad inputs raise ``ValueError`` naming the limit.
    """
    t0 = time.perf_counter()
    res = resolve_resolution(resolution)
    D = check_D(D)
    check_convention(convention)
    check_volume_mode(volume_mode)
    if estimator not in ESTIMATORS:
        raise ValueError(f"estimator: must be one of {ESTIMATORS}, got {estimator!r}")
    key = design_cache_key(model, res, D, convention, volume_mode, estimator)
    ws = feasible_set(model, res)
    lat = ws.lattice
    common = dict(a=model.a, alpha=model.alpha, resolution=res, convention=convention, D=D,
                  volume_mode=volume_mode, n_evaluated=ws.n_evaluated, cache_key=key, notes=list(ws.notes))
    if ws.n_feasible == 0:
        if ws.n_geo > 0:
            kmax = ws.kci_max
            reason = (f"kci: largest KCI over poses meeting every other constraint is {kmax:.4g} "
                      f"< kci_min {model.kci_min:.4g}")
            infeas = max(model.kci_min - kmax, 1e-12)
        else:
            kmax = None
            b = ws.probe_best
            counts = ", ".join(f"{n} {c}/{b['n_probe']}" for n, c in b["counts"].items() if c)
            reason = (f"geometry: no pose meets the stroke, slider, tilt and joint-angle constraints; the "
                      f"closest probed pose {_fmt_q(b['q'])} violates {', '.join(b['violated'])} "
                      f"(normalised excess {b['violation']:.3g}; violations over the probe: {counts})")
            infeas = model.kci_min + 1.0 + b["violation"]  # always above any KCI-only shortfall
        return DesignEvaluation(volume=0.0, inv_volume=None, gamma_pt=None, n_feasible=0, h_range=None,
                                kci_max=kmax, empty=True, empty_reason=reason, infeasibility=float(infeas),
                                wall_s=time.perf_counter() - t0,
                                workspace=ws if keep_workspace else None, **common)
    q = ws.feasible_poses()
    n = q.shape[0]
    unit = lat.cell_volume if volume_mode == "4d" else lat.dphi ** 3
    if estimator == "centres":
        pm = power_maximum(model, q, D=D, convention=convention)
        lam, resid = pm.lam, pm.residual
        volume = n * unit
        gamma = float(np.mean(lam))
    else:
        volume, gamma, lam, resid = _supersampled(model, ws, D, convention, unit)
        if not volume > 0:
            # every feasible centre is a boundary cell none of whose 2⁴ sub-points is feasible: the set is
            # thinner than this lattice resolves (e.g. a KCI-limited sliver); a result, not 1/0
            reason = (f"resolution: {n} cell centre(s) are feasible but none of their 2⁴ sub-points at "
                      f"{res.n_h}×{res.n_phi}: the feasible set is thinner than this grid resolves (largest "
                      f"KCI {ws.kci_max:.4g}); evaluate at a finer resolution")
            return DesignEvaluation(volume=0.0, inv_volume=None, gamma_pt=None, n_feasible=0, h_range=None,
                                    kci_max=ws.kci_max, empty=True, empty_reason=reason, infeasibility=1e-12,
                                    wall_s=time.perf_counter() - t0,
                                    workspace=ws if keep_workspace else None, **common)
    return DesignEvaluation(volume=float(volume), inv_volume=1.0 / volume, gamma_pt=gamma, n_feasible=n,
                            h_range=(float(q[:, 0].min()), float(q[:, 0].max())), kci_max=ws.kci_max,
                            empty=False, empty_reason=None, infeasibility=0.0, wall_s=time.perf_counter() - t0,
                            lambda_max=float(lam.max()), lambda_min=float(lam.min()),
                            max_residual=float(resid.max()),
                            workspace=ws if keep_workspace else None, lam=lam if keep_workspace else None,
                            **common)


def lambda_slice(model: Model, h: float, phi_z: float, n: int = 81, D: float = 1.0, convention: str = "twist",
                 phi_max: float | None = None) -> dict[str, Any]:
    """λ_pt on a (φx, φy) grid at given h and φz (Figs. 4, 7, 8); NaN where the pose is infeasible."""
    from ..kinematics import evaluate_constraints
    if not (isinstance(n, (int, np.integer)) and 2 <= n <= 401):
        raise ValueError(f"n: must be an integer in [2, 401], got {n!r}")
    for name, v in (("h", h), ("phi_z", phi_z)):
        if not math.isfinite(float(v)):
            raise ValueError(f"{name}: must be finite, got {v!r}")
    if float(h) <= 0:
        raise ValueError(f"h: must be > 0 m, got {h}")
    g = model.gamma_max if phi_max is None else float(phi_max)
    x = np.linspace(-g, g, n)
    X, Y = np.meshgrid(x, x, indexing="ij")
    q = np.stack([np.full(X.size, float(h)), X.ravel(), Y.ravel(), np.full(X.size, float(phi_z))], axis=1)
    c = evaluate_constraints(model, q, with_kci=True)
    lam = np.full(X.size, np.nan)
    if c.feasible.any():
        lam[c.feasible] = lambda_pt(model, q[c.feasible], D=D, convention=convention)
    return {"h": float(h), "phi_z": float(phi_z), "phi_x": x, "phi_y": x, "lambda_pt": lam.reshape(X.shape),
            "feasible": c.feasible.reshape(X.shape)}


def check_h(h: Any) -> float:
    if isinstance(h, bool):
        raise ValueError(f"h: must be a finite number > 0 (m), got {h!r}")
    try:
        v = float(h)
    except (TypeError, ValueError):
        raise ValueError(f"h: must be a finite number > 0 (m), got {h!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise ValueError(f"h: must be finite and > 0 m, got {h!r}")
    return v


def check_slice_n_phi(n_phi: Any) -> int:
    ok = isinstance(n_phi, (int, np.integer)) and not isinstance(n_phi, bool)
    if not ok or not SLICE_N_PHI_MIN <= int(n_phi) <= SLICE_N_PHI_MAX:
        raise ValueError(f"n_phi: must be an integer in [{SLICE_N_PHI_MIN}, {SLICE_N_PHI_MAX}], got {n_phi!r}")
    return int(n_phi)


def slice_cache_key(model: Model, h: float, n_phi: int = 24, D: float = 1.0, convention: str = "twist") -> str:
    """Stable key of one :func:`orientation_slice`: the model's key plus h, n_phi, D and convention."""
    payload = json.dumps({"kind": "orientation_slice", "m": model.cache_key(), "h": repr(check_h(h)),
                          "n_phi": check_slice_n_phi(n_phi), "D": repr(check_D(D)),
                          "c": check_convention(convention), "ov": OBJECTIVES_VERSION},
                         sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(payload.encode()).hexdigest()[:32]


def orientation_slice(model: Model, h: float, n_phi: int = 24, D: float = 1.0,
                      convention: str = "twist") -> dict[str, Any]:
    """The orientation workspace at heave ``h`` (m) with λ_pt at every feasible cell (Fig. 6).

    The cells are those of :class:`~rpsp.objectives.workspace.Lattice` for ``n_phi`` angle cells:
    φx, φy = −γ_max + (j + ½)·Δφ over ±γ_max, φz = π/4 + (k + ½)·Δφ over the whole feasible φz range (found
    and face-checked as in :func:`feasible_set`), Δφ = 2γ_max/n_phi; h itself is exact (no h lattice).

    Returns ``{"h", "points" (n, 3) [φx, φy, φz] rad, "lambda_pt" (n,) W, "volume_rad3" (n·Δφ³),
    "n_phi", "dphi", "n_feasible", "n_grid" (lattice points of the evaluated box), "phi_z_range"
    ([first, last] φz cell centre of that box, or None), "kci_max", "n_evaluated", "D", "convention",
    "notes"}``. No feasible pose is a result (0 points), not an error. Bad inputs raise ``ValueError``
    naming the field (h > 0 finite; n_phi an integer in [4, 96]; D; convention).
    """
    h = check_h(h)
    n_phi = check_slice_n_phi(n_phi)
    D = check_D(D)
    check_convention(convention)
    s = feasible_slice(model, h, n_phi)
    pts = s.feasible_orientations()
    if len(pts):
        q = np.column_stack([np.full(len(pts), h), pts])
        lam = lambda_pt(model, q, D=D, convention=convention)
    else:
        lam = np.zeros(0)
    kci_max = None
    if s.geo is not None and s.geo.any():
        kci_max = float(np.nanmax(s.kci[s.geo]))
    phi_z_range = None if s.k_range is None else [float(s.lattice.phi_z(s.k_range[0])),
                                                  float(s.lattice.phi_z(s.k_range[1] - 1))]
    dphi = s.lattice.dphi
    return {"h": h, "points": pts, "lambda_pt": lam, "volume_rad3": float(len(pts) * dphi ** 3),
            "n_phi": n_phi, "dphi": float(dphi), "n_feasible": int(len(pts)), "n_grid": s.n_grid,
            "phi_z_range": phi_z_range, "kci_max": kci_max, "n_evaluated": int(s.n_evaluated), "D": D,
            "convention": convention, "notes": list(s.notes)}
