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
OBJECTIVES_VERSION = "6"
ESTIMATORS = ("supersampled", "centres")
#: Flood-fill rings of the boundary supersampling: a sampled cell whose sub-points on the side of an unsampled
#: axis neighbour disagree with that neighbour's centre adds the neighbour, at most this many times over.
SUPERSAMPLE_RINGS = 1
#: Relative uncertainty assigned to the interior midpoint (curvature) correction of Γ_pt.
CURVATURE_UNCERTAINTY = 0.5
#: A named resolution evaluates λ_pt on a stratified random sample of the workspace's cells (instead of at
#: every one) once more than LAMBDA_SAMPLE_MIN cells carry weight, sized so that the sample's relative σ of
#: Γ_pt is about LAMBDA_SAMPLING_SHARE × the preset's tolerance (its 2σ then takes half the tolerance at most);
#: the pilot that sizes it draws twice in each run of LAMBDA_SUPER cells. See :func:`_stratified_gamma`.
LAMBDA_SAMPLE_MIN = 1024
LAMBDA_SAMPLING_SHARE = 0.35
LAMBDA_SUPER = 64
LAMBDA_SPLIT = 4
LAMBDA_SPREAD_FLOOR = 0.1
#: ... at most LAMBDA_BUDGET × the tolerance (1σ) together with the feasible fractions' term of Γ_pt's σ (so that
#: 2σ stays within 0.9 × the tolerance where the grid allows); a sample that misses its target by more than
#: LAMBDA_SLACK is drawn again, Neyman-allocated with its own strata's spreads, up to LAMBDA_ROUNDS samples.
LAMBDA_BUDGET = 0.45
LAMBDA_SLACK = 1.15
LAMBDA_ROUNDS = 3
LAMBDA_SMOOTH = 2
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


def _supersampled(model: Model, ws, D: float, convention: str, unit: float, seed: int,
                 lam_tol: float | None = None, all_centres: bool = False):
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
    and CURVATURE_UNCERTAINTY × the midpoint correction.

    With ``lam_tol`` (a named preset's tolerance) and more than LAMBDA_SAMPLE_MIN weighted cells, λ_pt is
    evaluated on a stratified random sample of the cells instead (:func:`_stratified_gamma`; V_T and its σ
    are the same), unless that sample would exceed half the cells. ``all_centres``: λ per feasible cell (at
    its centre) is computed for the maps even then. Returns (volume, gamma, λ per feasible cell in workspace
    order or None, residuals, volume σ, gamma σ, sub-points evaluated, every λ evaluated, sampling info or
    None)."""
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
        bits = _pack16(fs)
        for d in range(4):
            for side in (0, 1):
                half = bits & _HALF[d][side]
                nb = flat + (stride[d] if side else -stride[d])
                differ = np.where(Fp[nb], half != _HALF[d][side], half != 0)
                frontier[nb[differ]] = True
        frontier &= np.pad(np.ones(F.shape, dtype=bool), 1).ravel()  # not into the padding
    flat = np.concatenate(flat_l)
    fs = np.concatenate(fs_l)
    jit = np.concatenate(jit_l)
    idx = np.stack(np.unravel_index(flat, pshape), axis=1) - 1
    n_sub = fs.size
    cnt = _POP16[_pack16(fs)].astype(np.int64)
    frac = cnt / 16.0
    centre = Fp[flat]
    # λ: unsampled feasible centres; one random feasible sub-point per sampled cell with any; the centre of a
    # sampled feasible cell none of whose sub-points is feasible (weight 0, for the per-cell λ only)
    inner = Fp & ~sampled
    iflat = np.flatnonzero(inner)
    rows = np.flatnonzero(cnt > 0)
    if lam_tol is not None and len(iflat) + len(rows) > LAMBDA_SAMPLE_MIN:
        # a stream of its own: where the sample is not taken, the full path's numbers are the grid's
        out = _stratified_gamma(model, D, convention, unit, np.random.default_rng([seed, 1]), lat, off0, pshape, Fp,
                                iflat, flat, idx, fs, jit, cnt, rows, offs, step, lam_tol, all_centres, n_sub)
        if out is not None:
            return out
    pos = _feasible_subpoint(rng, fs, cnt, jit, offs, rows)  # sampled point's offset from its cell centre (cells)
    q_s = lat.poses(idx[rows] + off0) + pos * step
    bare = np.flatnonzero(centre & (cnt == 0))
    q_i = lat.poses(np.stack(np.unravel_index(iflat, pshape), axis=1) - 1 + off0)
    pm = power_maximum(model, np.concatenate([q_i, q_s, lat.poses(idx[bare] + off0)]), D=D, convention=convention)
    lam_all, resid_all = pm.lam, pm.residual
    n_i, n_s = len(q_i), len(q_s)
    lam_s = lam_all[n_i:n_i + n_s]
    _fill_undefined(lam_s)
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
        return 0.0, float("nan"), lam_cells, resid_all, 0.0, None, n_sub, lam_all, None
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
    var_f = _fraction_variance(fs)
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
    return volume, float(gamma), lam_cells, resid_all, vol_sigma, gamma_sigma, n_sub, lam_all, None


def _feasible_subpoint(rng, fs: np.ndarray, cnt: np.ndarray, jit: np.ndarray, offs: np.ndarray,
                       rows: np.ndarray) -> np.ndarray:
    """(len(rows), 4) offsets from their cell centres (cells) of one feasible sub-point per sampled cell
    ``rows`` (each with cnt > 0 of them), picked uniformly: the cell's shift ``jit`` plus its sub-cell's."""
    k = np.minimum((rng.random(len(rows)) * cnt[rows]).astype(np.int64), cnt[rows] - 1)
    pick = np.argmax(np.cumsum(fs[rows], axis=1) > k[:, None], axis=1)
    return jit[rows] + offs[pick]


def _fill_undefined(lam: np.ndarray) -> None:
    """λ undefined at a feasible pose (NaN): the mean of the others there, in place (0 if none is defined)."""
    good = np.isfinite(lam)
    if not good.all():
        lam[~good] = np.mean(lam[good]) if good.any() else 0.0


def _pack16(fs: np.ndarray) -> np.ndarray:
    """(n,) uint16 of (n, 16) bools: bit o is sub-point o (a row is two bytes of the flat packing; packbits
    along axis 1 took ~60× as long)."""
    return np.packbits(np.ascontiguousarray(fs).reshape(-1), bitorder="little").view("<u2")


#: popcount of a uint16; _HALF[d][side]: the bits of the sub-points on ``side`` of axis d (o's bit 3 − d)
_POP16 = np.array([bin(i).count("1") for i in range(1 << 16)], dtype=np.uint8)
_HALF = [[np.uint16(sum(1 << o for o in range(16) if _BITS[o, d] == side)) for side in (0, 1)] for d in range(4)]


def _fraction_variance(fs: np.ndarray) -> np.ndarray:
    """Per sampled cell, the variance (cells²) of its feasible fraction: discordant sub-cell edges / 256."""
    bits = _pack16(fs)
    disc = np.zeros(len(bits), dtype=np.int64)
    for d in range(4):  # the edge (o, o + 2^(3 − d)) for each o on the low side of axis d
        disc += _POP16[(bits ^ (bits >> np.uint16(1 << (3 - d)))) & _HALF[d][0]]
    return disc / 256.0


#: bits[x] spreads the 12 bits of x to every fourth bit (a 4-D Morton code from four coordinates < 4096).
_SPREAD = np.zeros(4096, dtype=np.int64)
for _b in range(12):
    _SPREAD |= ((np.arange(4096) >> _b) & 1) << (4 * _b)


def _morton_order(coords: tuple[np.ndarray, ...]) -> np.ndarray:
    """The order of the cells at (non-negative) ``coords`` along a 4-D Z curve (lexicographic beyond 4096)."""
    if max(int(c.max()) for c in coords) >= 4096:
        return np.arange(len(coords[0]))
    code = (_SPREAD[coords[0]] << 3) | (_SPREAD[coords[1]] << 2) | (_SPREAD[coords[2]] << 1) | _SPREAD[coords[3]]
    return np.argsort(code, kind="stable")


def _runs(n: int, n_runs: int) -> tuple[np.ndarray, np.ndarray]:
    """[start, end) of ``n_runs`` runs of consecutive items of about equal count covering range(n)."""
    start = (np.arange(n_runs, dtype=np.int64) * n) // n_runs
    return start, np.append(start[1:], n)


def _stratified_sample(rng, cw: np.ndarray, lam_at, tol: float, grid_var=None):
    """A stratified random estimate of ∫λ = Σ_c w_c·λ̄_c over a population of cells in a locality order.

    ``cw``: the cells' cumulative weights (n,); ``lam_at(pos)``: λ at one random point of each cell ``pos``
    (independent draws, each uniform over the cell's feasible part, so that its expectation is λ̄_c);
    ``tol``: the preset's tolerance (2σ relative); ``grid_var(start, ybar, gamma)``: the variance of ∫λ that
    the weights themselves add (for the budget; None: 0). A stratum is a run of consecutive cells; a draw
    picks one of its cells with probability ∝ weight, so that with n_s ≥ 2 draws stratum s of weight W_s
    contributes W_s·mean(λ) (unbiased) and W_s²·s²_s/n_s to the variance (s²_s the draws' sample
    variance: an unbiased estimate).

    Allocation (the earlier phases only size the last one, whose draws alone make the estimate): a pilot of
    two draws in each run of LAMBDA_SUPER cells gives each run's spread σ_S = |λ₁ − λ₂|/√2, smoothed over
    LAMBDA_SMOOTH runs either side and at least LAMBDA_SPREAD_FLOOR × the mean; the target relative σ is
    t = min(LAMBDA_SAMPLING_SHARE·tol, √((LAMBDA_BUDGET·tol)² − grid term)) (at least 0.1·tol); the sample has
    n = (Σ W_S σ_S / (t·Σ W_S λ̄_S))² draws (Neyman allocation), n_S ∝ W_S σ_S of them in run S (≥ 2), a run
    with n_S ≥ 2·LAMBDA_SPLIT split into LAMBDA_SPLIT strata. A sample whose relative σ misses t by more than
    LAMBDA_SLACK is drawn afresh, allocated by its own strata's spreads, up to LAMBDA_ROUNDS samples.

    Returns (∫λ estimate, its variance, stratum starts, stratum means, λ draws evaluated) or None where the
    sample would need more than half as many draws as cells."""
    n_pop = len(cw)

    def draw(start, end, n_s):
        c0 = np.where(start > 0, cw[np.maximum(start - 1, 0)], 0.0)
        tot = cw[end - 1] - c0
        sid = np.repeat(np.arange(len(start)), n_s)
        u = c0[sid] + rng.random(len(sid)) * tot[sid]
        pos = np.clip(np.searchsorted(cw, u, side="right"), start[sid], end[sid] - 1)
        return sid, np.asarray(lam_at(pos), dtype=float), tot

    ps, pe = _runs(n_pop, max(1, n_pop // LAMBDA_SUPER))
    sid, lam, tot = draw(ps, pe, np.full(len(ps), 2))
    n_eval = len(lam)
    y = lam.reshape(-1, 2)
    ybar = y.mean(axis=1)
    num_p = float(np.sum(tot * ybar))
    if not num_p > 0:
        return None
    g2 = (grid_var(ps, ybar, num_p / cw[-1]) if grid_var is not None else 0.0) / num_p ** 2
    t = min(LAMBDA_SAMPLING_SHARE * tol, math.sqrt(max((LAMBDA_BUDGET * tol) ** 2 - g2, (0.1 * tol) ** 2)))
    sig = np.abs(y[:, 0] - y[:, 1]) / math.sqrt(2.0)
    win = np.ones(2 * LAMBDA_SMOOTH + 1)  # one pair of draws is a noisy spread: its neighbours' too
    sig = np.sqrt(np.convolve(sig ** 2, win, mode="same") / np.convolve(np.ones_like(sig), win, mode="same"))
    sig = np.maximum(sig, LAMBDA_SPREAD_FLOOR * max(float(np.mean(sig)), 1e-300))
    ws_ = tot * sig
    n_tot = (float(ws_.sum()) / (t * num_p)) ** 2
    n_S = np.maximum(2, np.ceil(n_tot * ws_ / ws_.sum())).astype(np.int64)
    split = (n_S >= 2 * LAMBDA_SPLIT) & (pe - ps >= LAMBDA_SPLIT)
    parts = np.where(split, LAMBDA_SPLIT, 1)
    sub = np.repeat(np.arange(len(ps)), parts)
    k = np.arange(len(sub)) - np.repeat(np.cumsum(parts) - parts, parts)
    ln = pe[sub] - ps[sub]
    start = ps[sub] + (k * ln) // parts[sub]
    end = ps[sub] + ((k + 1) * ln) // parts[sub]
    n_s = np.maximum(2, -(-n_S[sub] // parts[sub]))
    for attempt in range(LAMBDA_ROUNDS):
        if n_s.sum() > n_pop // 2:
            return None
        sid, lam, tot = draw(start, end, n_s)
        n_eval += len(lam)
        ym = np.bincount(sid, lam, minlength=len(start)) / n_s
        s2 = np.bincount(sid, (lam - ym[sid]) ** 2, minlength=len(start)) / (n_s - 1)
        num = float(np.sum(tot * ym))
        var = float(np.sum(tot ** 2 * s2 / n_s))
        if not num > 0:
            return None
        if math.sqrt(var) / num <= LAMBDA_SLACK * t:
            break
        if attempt == LAMBDA_ROUNDS - 1:
            break
        sg = np.sqrt(s2)
        sg = np.maximum(sg, LAMBDA_SPREAD_FLOOR * max(float(np.mean(sg)), 1e-300))
        wn = tot * sg
        n_new = (float(wn.sum()) / (t * num)) ** 2 * LAMBDA_SLACK
        n_s = np.maximum(2, np.ceil(n_new * wn / wn.sum())).astype(np.int64)
    return num, var, start, ym, n_eval


def _stratified_gamma(model, D, convention, unit, rng, lat, off0, pshape, Fp, iflat, flat, idx, fs, jit, cnt, rows,
                      offs, step, lam_tol, all_centres, n_sub):
    """Γ_pt from λ_pt at a stratified random sample of the workspace (:func:`_stratified_sample`).

    Population: the unsampled feasible cells (weight 1) and the sampled cells with a feasible sub-point
    (weight = their feasible fraction), ordered along a 4-D Z curve, so that a run of consecutive cells is a
    compact block of the lattice. A draw's point is uniform in its cell (an unsampled cell) or one of its
    feasible sub-points at random (a sampled cell, with its own random shift). No midpoint correction: the
    points are random within their cells. The feasible fractions' own variance adds Σ var_f·(λ̄_s − Γ)²
    (λ̄_s: the mean of the cell's stratum), as in the full path. None where the sample would exceed half
    the cells (then :func:`_supersampled`'s full path evaluates every cell)."""
    n_i = len(iflat)
    frac = cnt / 16.0
    var_f = _fraction_variance(fs)
    vol_sigma = unit * math.sqrt(float(var_f.sum()))
    cells = float(n_i + frac.sum())
    volume = cells * unit
    pflat = np.concatenate([iflat, flat[rows]])
    prow = np.concatenate([np.full(n_i, -1, dtype=np.int64), rows])
    order = _morton_order(np.unravel_index(pflat, pshape))
    pflat, prow = pflat[order], prow[order]
    w = np.where(prow < 0, 1.0, frac[np.maximum(prow, 0)])
    pidx = np.stack(np.unravel_index(pflat, pshape), axis=1) - 1 + off0
    bpos = np.flatnonzero(prow >= 0)          # the sampled cells' places in the order
    seen, resid_l = [], []

    def lam_at(pos):
        r = prow[pos]
        off = rng.random((len(pos), 4)) - 0.5                 # unsampled cells: uniform in the cell
        b = r >= 0
        if b.any():                                           # sampled cells: a random feasible sub-point
            off[b] = _feasible_subpoint(rng, fs, cnt, jit, offs, r[b])
        pm = power_maximum(model, lat.poses(pidx[pos]) + off * step, D=D, convention=convention)
        lam = pm.lam.copy()
        _fill_undefined(lam)
        seen.append(lam), resid_l.append(pm.residual)
        return lam

    def grid_var(start, ym, gamma):
        s_of = np.searchsorted(start, bpos, side="right") - 1
        return float(np.sum(var_f[prow[bpos]] * (ym[s_of] - gamma) ** 2))

    out = _stratified_sample(rng, np.cumsum(w), lam_at, lam_tol, grid_var)
    if out is None:
        return None
    num, var, start, ym, n_eval = out
    gamma = num / cells
    gamma_sigma = math.sqrt(var + grid_var(start, ym, gamma)) / cells
    lam_seen = np.concatenate(seen)
    resid = np.concatenate(resid_l)
    lam_cells = None
    if all_centres:  # per-cell λ for maps (keep_workspace): at every feasible cell's centre
        fc = np.flatnonzero(Fp)
        pmc = power_maximum(model, lat.poses(np.stack(np.unravel_index(fc, pshape), axis=1) - 1 + off0), D=D,
                            convention=convention)
        lam_cells = pmc.lam
    info = {"n_lambda": int(n_eval), "n_population": int(len(pflat)), "n_strata": int(len(start)),
            "sampling_rel_sigma": math.sqrt(var) / num}
    return volume, float(gamma), lam_cells, resid, vol_sigma, gamma_sigma, n_sub, lam_seen, info


def evaluate_design(model: Model, resolution="standard", D: float = 1.0, convention: str = "twist",
                    volume_mode: str = "4d", keep_workspace: bool = False,
                    estimator: str = "supersampled") -> DesignEvaluation:
    """V_T, Γ_pt, their estimated errors and diagnostics of one design (see docs/objectives.md).

    ``estimator="supersampled"`` (default) evaluates the boundary cells on a twice finer, randomly shifted
    lattice (:func:`_supersampled`); ``"centres"`` counts feasible cell centres only (no error estimate).

    A preset name (``"coarse"``, ``"standard"``, ``"fine"``) promises 2σ relative errors of V_T and Γ_pt
    within ``TOLERANCES[name]``: when its grid misses that, the design is re-evaluated on the grids of
    ``REFINEMENT[name]`` in turn (the last is the cost cap) and the first that meets it is returned, else the
    last with ``tolerance_met=False``; ``resolution`` is the grid used. On a workspace of more than
    LAMBDA_SAMPLE_MIN cells a preset evaluates λ_pt on a stratified random sample of them, sized so that
    its share of Γ_pt's σ is about LAMBDA_SAMPLING_SHARE × the tolerance (a note gives the poses and that σ,
    which ``gamma_pt_error`` includes). An explicit ``{"n_h", "n_phi"}`` (or a :class:`Resolution`) is
    evaluated on exactly that grid with λ_pt at every cell (``tolerance``/``tolerance_met`` None).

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
    lam_tol = TOLERANCES[resolution] if named else None
    ev = _evaluate_grid(model, res, D, convention, volume_mode, keep_workspace, estimator, key, lam_tol)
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
        nev = _evaluate_grid(model, nxt, D, convention, volume_mode, keep_workspace, estimator, key, lam_tol)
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
                   keep_workspace: bool, estimator: str, key: str, lam_tol: float | None = None) -> DesignEvaluation:
    """One evaluation on exactly the grid ``res`` (inputs checked by :func:`evaluate_design`); ``lam_tol``:
    the relative σ of Γ_pt a stratified sample of λ_pt may add (None: λ_pt at every cell)."""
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
    n = ws.n_feasible
    rows_h = np.flatnonzero(ws.feasible.reshape(ws.feasible.shape[0], -1).any(axis=1)) + ws.box[0][0]
    h_range = (float(lat.h(rows_h[0])), float(lat.h(rows_h[-1])))
    unit = lat.cell_volume if volume_mode == "4d" else lat.dphi ** 3
    v_err = g_err = None
    n_sub = 0
    if estimator == "centres":
        pm = power_maximum(model, ws.feasible_poses(), D=D, convention=convention)
        lam, resid = pm.lam, pm.residual
        lam_seen = lam
        volume = n * unit
        gamma = float(np.mean(lam))
    else:
        volume, gamma, lam, resid, v_err, g_err, n_sub, lam_seen, info = _supersampled(
            model, ws, D, convention, unit, _seed(hashlib.sha256(f"{model.cache_key()}|{res.n_h}x{res.n_phi}".encode()).hexdigest()),
            lam_tol=lam_tol, all_centres=keep_workspace)
        common["n_evaluated"] = ws.n_evaluated + n_sub
        if info is not None:
            common["notes"].append(
                f"λ_pt on a stratified sample: {info['n_lambda']:,} poses over {info['n_population']:,} cells "
                f"({info['n_strata']:,} strata), ±{info['sampling_rel_sigma']:.2%} (1σ) of Γ_pt from sampling")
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
                            h_range=h_range, kci_max=ws.kci_max,
                            empty=False, empty_reason=None, infeasibility=0.0, wall_s=time.perf_counter() - t0,
                            lambda_max=float(lam_seen.max()), lambda_min=float(lam_seen.min()),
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
