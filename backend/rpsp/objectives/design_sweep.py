"""Exhaustive sweep of the design box (a, α) and its exact Pareto front of (1/V_T, Γ_pt)."""

from __future__ import annotations

import math
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from ..model import make_model
from .evaluate import DesignEvaluation, check_convention, check_D, check_volume_mode, evaluate_design
from .resolution import resolve_resolution

DEFAULT_BOUNDS = ((0.45, 1.5), (0.0, math.pi / 2))
MAX_SWEEP_DESIGNS = 40_000


def nondominated(F: np.ndarray) -> np.ndarray:
    """Indices of the non-dominated rows of F (N, 2), objectives minimised (rpsp.optimize's filter)."""
    try:
        from ..optimize.metrics import nondominated as nd
    except Exception:  # pragma: no cover - fallback if the optimiser package is unavailable
        return _nondominated_2d(F)
    return nd(F)


def _nondominated_2d(F: np.ndarray) -> np.ndarray:
    """Exact 2-D filter: sort by f1 then f2; keep rows whose f2 beats every earlier row's."""
    F = np.asarray(F, dtype=float)
    if len(F) == 0:
        return np.zeros(0, dtype=int)
    order = np.lexsort((F[:, 1], F[:, 0]))
    keep = np.zeros(len(F), dtype=bool)
    best = np.inf
    i = 0
    while i < len(order):
        j = i
        while j + 1 < len(order) and np.all(F[order[j + 1]] == F[order[i]]):
            j += 1
        if F[order[i], 1] < best:
            keep[order[i:j + 1]] = True
            best = F[order[i], 1]
        i = j + 1
    return np.flatnonzero(keep)


@dataclass
class SweepResult:
    a: np.ndarray                    # (n_a,)
    alpha: np.ndarray                # (n_alpha,)
    evaluations: list[DesignEvaluation]  # row-major over (a, alpha)
    volume: np.ndarray               # (n_a, n_alpha), 0 when empty
    gamma_pt: np.ndarray             # (n_a, n_alpha), NaN when empty
    empty: np.ndarray                # (n_a, n_alpha) bool
    infeasibility: np.ndarray        # (n_a, n_alpha)
    pareto: np.ndarray               # flat indices (into evaluations) of the non-dominated non-empty designs
    mirrored: np.ndarray             # (n_a, n_alpha) bool: copied from the mirror design (a, π/2 − α)
    wall_s: float
    n_computed: int
    settings: dict = field(default_factory=dict)

    def pareto_front(self) -> np.ndarray:
        """(k, 4) rows [a, α, 1/V_T, Γ_pt] of the non-dominated designs, sorted by 1/V_T."""
        rows = [[self.evaluations[i].a, self.evaluations[i].alpha, self.evaluations[i].inv_volume,
                 self.evaluations[i].gamma_pt] for i in self.pareto]
        rows = np.array(rows, dtype=float).reshape(-1, 4)
        return rows[np.argsort(rows[:, 2])] if len(rows) else rows

    def to_dict(self) -> dict[str, Any]:
        return {"a": self.a.tolist(), "alpha": self.alpha.tolist(),
                "designs": [e.to_dict() for e in self.evaluations], "pareto": [int(i) for i in self.pareto],
                "mirrored": self.mirrored.ravel().tolist(), "wall_s": float(self.wall_s),
                "n_computed": int(self.n_computed), "settings": dict(self.settings)}


def _eval_one(args) -> DesignEvaluation:
    a, alpha, preset, params, res, D, convention, volume_mode = args
    model = make_model(a, alpha, preset=preset, params=params)
    return evaluate_design(model, res, D=D, convention=convention, volume_mode=volume_mode)


def _mirror(ev: DesignEvaluation, alpha: float, model_key: str) -> DesignEvaluation:
    d = dict(ev.__dict__)
    d.update(alpha=alpha, wall_s=0.0, workspace=None, lam=None, notes=list(ev.notes) + [
        f"copied from the mirror design (a, pi/2 - alpha) = ({ev.a}, {ev.alpha}): same machine turned 90 deg about z"])
    d["cache_key"] = model_key
    return DesignEvaluation(**d)


def sweep(n_a: int, n_alpha: int, resolution="coarse", preset: str = "default",
          params: Mapping[str, Any] | None = None, bounds: Sequence[Sequence[float]] | None = None,
          processes: int | None = None, progress: Callable[[float], Any] | None = None, D: float = 1.0,
          convention: str = "twist", volume_mode: str = "4d", use_symmetry: bool | None = None) -> SweepResult:
    """Evaluate every design of an n_a × n_alpha grid over ``bounds`` and find the exact Pareto front.

    With the twist convention and an α grid symmetric about π/4, only one design of each mirror pair
    (a, α) ↔ (a, π/2 − α) is computed (the same machine turned 90° about z; docs/model.md, "Frames and
    geometry"). ``processes``: worker processes (None → all cores, 1 → in this process).
    ``progress(fraction)`` after each design.
    """
    for name, v in (("n_a", n_a), ("n_alpha", n_alpha)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ValueError(f"{name}: must be a positive integer, got {v!r}")
    if n_a * n_alpha > MAX_SWEEP_DESIGNS:
        raise ValueError(f"n_a·n_alpha = {n_a * n_alpha} exceeds the cap MAX_SWEEP_DESIGNS = {MAX_SWEEP_DESIGNS}")
    res = resolve_resolution(resolution)
    D = check_D(D)
    check_convention(convention)
    check_volume_mode(volume_mode)
    (a_lo, a_hi), (al_lo, al_hi) = bounds if bounds is not None else DEFAULT_BOUNDS
    for name, v in (("bounds.a", a_lo), ("bounds.a", a_hi), ("bounds.alpha", al_lo), ("bounds.alpha", al_hi)):
        if not math.isfinite(float(v)):
            raise ValueError(f"{name}: must be finite, got {v!r}")
    if a_lo > a_hi or al_lo > al_hi:
        raise ValueError(f"bounds: each lower bound must be <= its upper bound, got {bounds!r}")
    if not (0.0 <= al_lo and al_hi <= math.pi / 2 + 1e-12):
        raise ValueError(f"bounds.alpha: must lie in [0, pi/2], got [{al_lo}, {al_hi}]")
    al_hi = min(al_hi, math.pi / 2)
    # validate the preset/params once (raises ValueError naming the parameter)
    make_model(a_lo, al_lo, preset=preset, params=params)
    make_model(a_hi, al_hi, preset=preset, params=params)
    A = np.linspace(a_lo, a_hi, n_a) if n_a > 1 else np.array([0.5 * (a_lo + a_hi)])
    AL = np.linspace(al_lo, al_hi, n_alpha) if n_alpha > 1 else np.array([0.5 * (al_lo + al_hi)])
    symmetric = abs(al_lo + al_hi - math.pi / 2) < 1e-12 and n_alpha > 1
    if use_symmetry is None:
        use_symmetry = symmetric and convention == "twist"
    if use_symmetry and not symmetric:
        raise ValueError("use_symmetry: the alpha grid must be symmetric about pi/4 (bounds.alpha lo + hi = pi/2)")
    # the mirror of column j is column n_alpha - 1 - j; compute j <= n_alpha - 1 - j
    cols = [j for j in range(n_alpha) if not use_symmetry or j <= n_alpha - 1 - j]
    tasks = [(float(A[i]), float(AL[j]), preset, dict(params or {}), res, D, convention, volume_mode)
             for i in range(n_a) for j in cols]
    keys = [(i, j) for i in range(n_a) for j in cols]
    t0 = time.perf_counter()
    out: dict[tuple[int, int], DesignEvaluation] = {}
    n_total = len(tasks)
    if processes is None:
        processes = os.cpu_count() or 1
    done = 0
    if processes <= 1 or n_total <= 1:
        for k, t in zip(keys, tasks):
            out[k] = _eval_one(t)
            done += 1
            if progress:
                progress(done / n_total)
    else:
        chunk = max(1, n_total // (processes * 8))
        with ProcessPoolExecutor(max_workers=processes) as ex:
            for k, ev in zip(keys, ex.map(_eval_one, tasks, chunksize=chunk)):
                out[k] = ev
                done += 1
                if progress:
                    progress(done / n_total)
    mirrored = np.zeros((n_a, n_alpha), dtype=bool)
    evaluations: list[DesignEvaluation] = []
    for i in range(n_a):
        for j in range(n_alpha):
            if (i, j) in out:
                evaluations.append(out[(i, j)])
            else:
                src = out[(i, n_alpha - 1 - j)]
                from .evaluate import design_cache_key
                key = design_cache_key(make_model(float(A[i]), float(AL[j]), preset=preset, params=params),
                                       res, D, convention, volume_mode)
                evaluations.append(_mirror(src, float(AL[j]), key))
                mirrored[i, j] = True
    V = np.array([e.volume for e in evaluations]).reshape(n_a, n_alpha)
    G = np.array([np.nan if e.gamma_pt is None else e.gamma_pt for e in evaluations]).reshape(n_a, n_alpha)
    E = np.array([e.empty for e in evaluations]).reshape(n_a, n_alpha)
    INF = np.array([e.infeasibility for e in evaluations]).reshape(n_a, n_alpha)
    ok = np.flatnonzero(~E.ravel())
    if ok.size:
        F = np.stack([1.0 / V.ravel()[ok], G.ravel()[ok]], axis=1)
        pareto = ok[nondominated(F)]
    else:
        pareto = np.zeros(0, dtype=int)
    return SweepResult(a=A, alpha=AL, evaluations=evaluations, volume=V, gamma_pt=G, empty=E, infeasibility=INF,
                       pareto=pareto, mirrored=mirrored, wall_s=time.perf_counter() - t0, n_computed=n_total,
                       settings={"resolution": res.to_dict(), "preset": preset, "params": dict(params or {}),
                                 "bounds": [[float(a_lo), float(a_hi)], [float(al_lo), float(al_hi)]],
                                 "D": D, "convention": convention, "volume_mode": volume_mode,
                                 "use_symmetry": bool(use_symmetry), "processes": int(processes)})
