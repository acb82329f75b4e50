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
from .resolution import REFINEMENT, RESOLUTIONS, TOLERANCES, Resolution, resolve_resolution
from .workspace import Workspace, feasible_set, feasible_slice

#: Poses per call of leg_power_tensor (memory: N·64 doubles per intermediate).
POWER_CHUNK = 8192
CONVENTIONS = ("twist", "euler")
VOLUME_MODES = ("4d", "literal")
#: Bumped whenever this package changes a number; part of every design cache key.
OBJECTIVES_VERSION = "5"
ESTIMATORS = ("supersampled", "centres")
#: Flood-fill rings of the boundary supersampling: a sampled cell whose sub-points on the side of an unsampled
#: axis neighbour disagree with that neighbour's centre adds the neighbour, at most this many times over.
SUPERSAMPLE_RINGS = 1
#: Relative uncertainty assigned to the interior midpoint (curvature) correction of Γ_pt.
CURVATURE_UNCERTAINTY = 0.5
#: sub-point o of a cell is +¼ cell on axis d (h, φx, φy, φz) iff _BITS[o, d]
_BITS = ((np.arange(16)[:, None] >> np.array([3, 2, 1, 0])) & 1).astype(bool)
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
    # estimated errors (one standard deviation, absolute; same units as volume and gamma_pt; None when empty)
    volume_error: float | None = None
    gamma_pt_error: float | None = None
    tolerance: float | None = None       # the named resolution's promise (2σ relative); None for an explicit grid
    tolerance_met: bool | None = None    # whether 2σ/value ≤ tolerance for V_T and Γ_pt; None for explicit grids
    requested_resolution: str | dict | None = None  # what was asked for (a preset name or the grid)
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
            "volume_error": f(self.volume_error), "gamma_pt_error": f(self.gamma_pt_error),
            "volume_rel_error": f(self.volume_rel_error), "gamma_pt_rel_error": f(self.gamma_pt_rel_error),
            "tolerance": f(self.tolerance), "tolerance_met": self.tolerance_met,
            "requested_resolution": self.requested_resolution,
        }

    @property
    def volume_rel_error(self) -> float | None:
        """volume_error / volume (one σ, relative); None when empty."""
        if self.volume_error is None or not self.volume > 0:
            return None
        return float(self.volume_error / self.volume)

    @property
    def gamma_pt_rel_error(self) -> float | None:
        """gamma_pt_error / gamma_pt (one σ, relative); None when empty."""
        if self.gamma_pt_error is None or not self.gamma_pt:
            return None
        return float(self.gamma_pt_error / abs(self.gamma_pt))


def design_cache_key(model: Model, resolution="standard", D: float = 1.0, convention: str = "twist",
                     volume_mode: str = "4d", estimator: str = "supersampled") -> str:
    """Stable key of one evaluation: the model's key plus resolution, D, convention, volume mode, estimator.
    A preset name (refined adaptively) keys apart from its grid given explicitly (never refined)."""
    res = resolve_resolution(resolution)
    r = [res.n_h, res.n_phi] if not isinstance(resolution, str) else [res.n_h, res.n_phi, resolution]
    payload = json.dumps({"m": model.cache_key(), "r": r, "D": repr(check_D(D)),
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


def _seed(key: str) -> int:
    """A fixed seed from a hex digest (of the model's key and the grid: the same design and grid give the same
    sample points whatever D, convention or volume mode, so λ_pt(D) = D³·λ_pt(1) holds exactly)."""
    return int(key[:16], 16)


def _supersampled(model: Model, ws, D: float, convention: str, unit: float, seed: int):
    """V_T and Γ_pt with the boundary cells supersampled, and their estimated errors.

    Cells: every cell whose feasibility differs from an axis neighbour's is sampled at 2⁴ points, one in each
    of its 2⁴ sub-cells (±¼ cell per axis, the pattern shifted by a random offset in [−¼, ¼]⁴ cell per cell:
    randomised stratified sampling, so a cell's feasible fraction is unbiased and a wall aligned with the
    lattice cannot alias). A sampled cell whose sub-points on the side of an unsampled axis neighbour
    disagree with that neighbour's centre adds the neighbour (SUPERSAMPLE_RINGS times over): thin fins and
    corners the centres miss. Other cells count their centre (1 or 0).

    λ_pt: at the centre of every unsampled feasible cell (with a second-order midpoint correction
    Σ_d δ²_d λ / 24 where both axis neighbours are such cells) and, for a sampled cell with a feasible
    sub-point, at one of its feasible sub-points picked at random (an unbiased estimate of the cell's
    ∫ λ over its feasible part), weighted by its fraction.

    Errors (one σ): V_T from the sampled cells, each contributing (discordant sub-cell edges)/256 of a cell²
    (a stratum cut by the boundary has variance p(1−p) ≤ ¼ and shows as a discordant edge; measured against
    Monte Carlo references, docs/objectives.md); Γ_pt from the same fraction variances weighted by
    (λ_b − Γ)², the one-point λ sampling (within-cell variance from the neighbours' λ differences, Σ_d Δλ_d²/12)
    and CURVATURE_UNCERTAINTY × the midpoint correction. Returns (volume, gamma, λ per feasible cell in
    workspace order, residuals, volume σ, gamma σ, sub-points evaluated)."""
    lat = ws.lattice
    F = ws.feasible
    off0 = np.array([lo for lo, _ in ws.box])
    offs = np.array(np.meshgrid(*[[-0.25, 0.25]] * 4, indexing="ij")).reshape(4, -1).T  # (16, 4)
    step = np.array([lat.dh, lat.dphi, lat.dphi, lat.dphi])
    rng = np.random.default_rng(seed)
    # box arrays padded by one cell (never feasible, never sampled), addressed by flat index: an axis
    # neighbour is flat ± stride[d]
    pshape = tuple(n + 2 for n in F.shape)
    stride = np.array([pshape[1] * pshape[2] * pshape[3], pshape[2] * pshape[3], pshape[3], 1])
    Fp = np.zeros(pshape, dtype=bool)
    Fp[1:-1, 1:-1, 1:-1, 1:-1] = F
    Fp = Fp.ravel()
    sampled = np.zeros(Fp.size, dtype=bool)
    frontier = np.pad(ws.boundary_cells(), 1).ravel()
    flat_l, fs_l, jit_l = [], [], []
    for ring in range(SUPERSAMPLE_RINGS + 1):
        flat = np.flatnonzero(frontier & ~sampled)
        if len(flat) == 0:
            break
        sampled[flat] = True
        jit = (rng.random((len(flat), 4)) - 0.5) * 0.5
        idx = np.stack(np.unravel_index(flat, pshape), axis=1) - 1
        fs = _subcells_feasible(model, lat.poses(idx + off0) + jit * step, step, offs)
        flat_l.append(flat), fs_l.append(fs), jit_l.append(jit)
        if ring == SUPERSAMPLE_RINGS:
            break
        frontier = np.zeros(Fp.size, dtype=bool)
        f5 = fs.reshape(-1, 2, 2, 2, 2)
        for d in range(4):
            for side in (0, 1):
                half = np.take(f5, side, axis=d + 1).reshape(len(fs), 8)
                nb = flat + (stride[d] if side else -stride[d])
                differ = np.where(Fp[nb], ~half.all(axis=1), half.any(axis=1))
                frontier[nb[differ]] = True
        frontier &= np.pad(np.ones(F.shape, dtype=bool), 1).ravel()  # not into the padding
    flat = np.concatenate(flat_l)
    fs = np.concatenate(fs_l)
    jit = np.concatenate(jit_l)
    idx = np.stack(np.unravel_index(flat, pshape), axis=1) - 1
    n_sub = fs.size
    cnt = fs.sum(axis=1)
    frac = cnt / 16.0
    centre = Fp[flat]
    # λ: unsampled feasible centres; one random feasible sub-point per sampled cell with any; the centre of a
    # sampled feasible cell none of whose sub-points is feasible (weight 0, for the per-cell λ only)
    inner = Fp & ~sampled
    iflat = np.flatnonzero(inner)
    rows = np.flatnonzero(cnt > 0)
    k = np.minimum((rng.random(len(rows)) * cnt[rows]).astype(np.int64), cnt[rows] - 1)
    pick = np.argmax(np.cumsum(fs[rows], axis=1) > k[:, None], axis=1)
    pos = jit[rows] + offs[pick]                     # sampled point's offset from its cell centre (cells)
    q_s = lat.poses(idx[rows] + off0) + pos * step
    bare = np.flatnonzero(centre & (cnt == 0))
    q_i = lat.poses(np.stack(np.unravel_index(iflat, pshape), axis=1) - 1 + off0)
    pm = power_maximum(model, np.concatenate([q_i, q_s, lat.poses(idx[bare] + off0)]), D=D, convention=convention)
    lam_all, resid_all = pm.lam, pm.residual
    n_i, n_s = len(q_i), len(q_s)
    lam_s = lam_all[n_i:n_i + n_s]
    if n_s and not np.all(np.isfinite(lam_s)):  # a feasible pose where λ is undefined: the others' mean
        good = np.isfinite(lam_s)
        lam_s[~good] = np.mean(lam_s[good]) if good.any() else 0.0
    L = np.full(Fp.size, np.nan)   # λ used per cell (NaN: none)
    W = np.zeros(Fp.size)          # weight (feasible fraction) per cell
    L[iflat] = lam_all[:n_i]
    W[iflat] = 1.0
    L[flat[rows]] = lam_s
    W[flat] = frac
    if len(bare):
        Lb = L.copy()
        Lb[flat[bare]] = lam_all[n_i + n_s:]
        lam_cells = Lb[Fp]
    else:
        lam_cells = L[Fp]
    cells = float(W.sum())
    volume = cells * unit
    if not cells > 0:
        return 0.0, float("nan"), lam_cells, resid_all, 0.0, None, n_sub
    num = float(np.sum(W[iflat] * L[iflat]) + np.sum(W[flat[rows]] * lam_s))
    # second-order midpoint correction over the unsampled interior: Σ_d f''_d / 24 per cell, f''_d from the
    # cell's λ and its two axis neighbours' (at the neighbour's centre, or at its sampled point, whose offset
    # along d is known: a parabola through three unequally spaced points)
    Pd = np.zeros((4, Fp.size))
    Pd[:, flat[rows]] = pos.T
    f0 = L[iflat]
    corr = 0.0
    for d in range(4):
        xm = -1.0 + Pd[d, iflat - stride[d]]
        xp = 1.0 + Pd[d, iflat + stride[d]]
        fm, fp = L[iflat - stride[d]], L[iflat + stride[d]]
        with np.errstate(invalid="ignore"):
            f2 = 2 * ((fp - f0) / xp - (f0 - fm) / (-xm)) / (xp - xm)
        corr += float(np.nansum(f2)) / 24.0
    gamma = (num + corr) / cells
    # errors: V_T from the discordant sub-cell edges of the sampled cells
    f5 = fs.reshape(-1, 2, 2, 2, 2)
    disc = ((f5[:, 0] != f5[:, 1]).reshape(len(fs), -1).sum(axis=1)
            + (f5[:, :, 0] != f5[:, :, 1]).reshape(len(fs), -1).sum(axis=1)
            + (f5[:, :, :, 0] != f5[:, :, :, 1]).reshape(len(fs), -1).sum(axis=1)
            + (f5[..., 0] != f5[..., 1]).reshape(len(fs), -1).sum(axis=1))
    var_f = disc / 256.0
    vol_sigma = unit * math.sqrt(float(var_f.sum()))
    lb = L[flat]
    lb = np.where(np.isfinite(lb), lb, gamma)
    # one-point λ of a sampled cell: its within-cell variance from the axis neighbours' λ, (λ_b − λ_n)²/2
    # averaged over them (two independent points when the neighbour is sampled too; a cell without any
    # neighbour's λ gets the mean over the others; with no neighbour λ anywhere, λ_b² itself: ±100 %)
    acc = np.zeros(len(flat))
    m = np.zeros(len(flat))
    for d in range(4):
        for sd in (-stride[d], stride[d]):
            ln = L[flat + sd]
            g = np.isfinite(ln)
            acc[g] += (lb[g] - ln[g]) ** 2 / 2
            m[g] += 1
    has = (m > 0) & (cnt > 0)
    s2 = np.where(m > 0, acc / np.maximum(m, 1), float(np.mean(acc[has] / m[has])) if has.any() else lb ** 2)
    var_num = float(np.sum(var_f * (lb - gamma) ** 2) + np.sum(frac ** 2 * s2 * (cnt > 0)))
    gamma_sigma = math.sqrt(var_num / cells ** 2 + (CURVATURE_UNCERTAINTY * corr / cells) ** 2)
    return volume, float(gamma), lam_cells, resid_all, vol_sigma, gamma_sigma, n_sub


def evaluate_design(model: Model, resolution="standard", D: float = 1.0, convention: str = "twist",
                    volume_mode: str = "4d", keep_workspace: bool = False,
                    estimator: str = "supersampled") -> DesignEvaluation:
    """V_T, Γ_pt, their estimated errors and diagnostics of one design (see docs/objectives.md).

    ``estimator="supersampled"`` (default) evaluates the boundary cells on a twice finer, randomly shifted
    lattice (:func:`_supersampled`); ``"centres"`` counts feasible cell centres only (no error estimate).

    A preset name (``"coarse"``, ``"standard"``, ``"fine"``) promises 2σ relative errors of V_T and Γ_pt
    within ``TOLERANCES[name]``: when its grid misses that, the design is re-evaluated on the grids of
    ``REFINEMENT[name]`` in turn (the last is the cost cap) and the first that meets it is returned, else the
    last with ``tolerance_met=False``; ``resolution`` is the grid used. An explicit ``{"n_h", "n_phi"}`` (or
    a :class:`Resolution`) is evaluated on exactly that grid (``tolerance``/``tolerance_met`` None).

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
    named = isinstance(resolution, str) and resolution in TOLERANCES and estimator == "supersampled"
    key = design_cache_key(model, resolution if named else res, D, convention, volume_mode, estimator)
    ev = _evaluate_grid(model, res, D, convention, volume_mode, keep_workspace, estimator, key)
    if not named:
        ev.requested_resolution = res.to_dict()
        return ev
    tol = TOLERANCES[resolution]
    n_eval = ev.n_evaluated
    met = _meets(ev, tol)
    if ev.empty and _near_empty(ev, model):  # a sliver or a near miss: a finer grid may find cells
        met = False
    tried = res
    for nxt in REFINEMENT[resolution]:
        if met is not False:
            break
        tried = nxt
        nev = _evaluate_grid(model, nxt, D, convention, volume_mode, keep_workspace, estimator, key)
        n_eval += nev.n_evaluated
        if nev.empty and not ev.empty:
            # feasible sub-points found on a coarser grid prove the set non-empty: keep that result
            ev.notes.append(f"{nxt.n_h}×{nxt.n_phi} found no feasible cell; the coarser result is kept")
            break
        ev = nev
        met = _meets(ev, tol)
        if ev.empty and _near_empty(ev, model):
            met = False
    if ev.empty:
        met = None
    ev.tolerance, ev.tolerance_met, ev.requested_resolution = tol, met, resolution
    ev.n_evaluated, ev.wall_s = n_eval, time.perf_counter() - t0
    if ev.resolution != res:
        ev.notes.append(f"refined from {resolution} ({res.n_h}×{res.n_phi}) to {ev.resolution.n_h}×"
                        f"{ev.resolution.n_phi}: 2σ relative error above {tol:g} on the coarser grid(s)")
    if met is False:
        ev.notes.append(f"tolerance {tol:g} (2σ relative) not met up to the cost cap {tried.n_h}×"
                        f"{tried.n_phi}: V_T ±{2 * ev.volume_rel_error:.2%}, Γ_pt "
                        f"±{2 * ev.gamma_pt_rel_error:.2%} (2σ)")
    return ev


#: An empty result at a named resolution is refined when its largest KCI is at least this fraction of kci_min
#: (a KCI-limited near miss) or when cell centres were feasible but no sub-point (a sliver).
NEAR_EMPTY_KCI = 0.8
#: ... or when the probe's closest pose misses geometric feasibility by less than this normalised excess
#: (2 % of a stroke range, say: (1.0227, 0.4284) and (0.7824, 0.0385) miss by 0.020 and 0.024 at `coarse` and
#: have workspaces at `standard`; 1 of 38 random geometric empties of the default box missed by < 0.05).
NEAR_EMPTY_VIOLATION = 0.05


def _near_empty(ev: DesignEvaluation, model: Model) -> bool:
    if ev.empty_reason and ev.empty_reason.startswith("resolution:"):
        return True
    if ev.kci_max is None:  # geometric: infeasibility = kci_min + 1 + the probe's smallest excess
        return ev.infeasibility - model.kci_min - 1.0 < NEAR_EMPTY_VIOLATION
    return model.kci_min > 0 and ev.kci_max >= NEAR_EMPTY_KCI * model.kci_min


def _meets(ev: DesignEvaluation, tol: float) -> bool | None:
    """2σ relative errors of V_T and Γ_pt both ≤ tol; None for an empty result (nothing to refine: an empty
    result's reason says whether a finer grid could find cells)."""
    if ev.empty or ev.volume_error is None or ev.gamma_pt_error is None:
        return None
    return bool(2 * ev.volume_rel_error <= tol and 2 * ev.gamma_pt_rel_error <= tol)


def _evaluate_grid(model: Model, res: Resolution, D: float, convention: str, volume_mode: str,
                   keep_workspace: bool, estimator: str, key: str) -> DesignEvaluation:
    """One evaluation on exactly the grid ``res`` (inputs checked by :func:`evaluate_design`)."""
    t0 = time.perf_counter()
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
    v_err = g_err = None
    n_sub = 0
    if estimator == "centres":
        pm = power_maximum(model, q, D=D, convention=convention)
        lam, resid = pm.lam, pm.residual
        volume = n * unit
        gamma = float(np.mean(lam))
    else:
        volume, gamma, lam, resid, v_err, g_err, n_sub = _supersampled(
            model, ws, D, convention, unit, _seed(hashlib.sha256(f"{model.cache_key()}|{res.n_h}x{res.n_phi}".encode()).hexdigest()))
        common["n_evaluated"] = ws.n_evaluated + n_sub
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
                            max_residual=float(resid.max()), volume_error=v_err, gamma_pt_error=g_err,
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
