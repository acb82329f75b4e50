"""Exhaustive sweep of the design box (a, α) and its exact Pareto front of (1/V_T, Γ_pt); the one builder of
the sweep grid (:func:`design_grid`) and of its mirror pairs (a, α) ↔ (a, π/2 − α) (:func:`mirror_sources`)."""

from __future__ import annotations

import math
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from ..model import make_model
from ..pareto import nondominated
from .evaluate import (DesignEvaluation, check_convention, check_D, check_volume_mode, design_cache_key,
                       evaluate_design)
from .resolution import resolve_resolution

DEFAULT_BOUNDS = ((0.45, 1.5), (0.0, math.pi / 2))
MAX_SWEEP_DESIGNS = 40_000


def design_grid(n_a: int, n_alpha: int, bounds: Sequence[Sequence[float]]) -> tuple[np.ndarray, np.ndarray]:
    """The sweep's grid: ``n_a`` values of a (m) and ``n_alpha`` values of α (rad), each ``np.linspace`` over
    its ``bounds`` pair (both ends included; a single value is the lower bound). Every sweep builds its grid
    here: :func:`sweep` and the service's sweep jobs (``rpsp_services.job_specs.sweep_designs``)."""
    (a_lo, a_hi), (al_lo, al_hi) = bounds
    return (np.linspace(float(a_lo), float(a_hi), int(n_a)),
            np.linspace(float(al_lo), float(al_hi), int(n_alpha)))


def mirror_sources(n_alpha: int, alpha_bounds: Sequence[float]) -> np.ndarray | None:
    """For an α grid symmetric about π/4 (``alpha_bounds`` lo + hi = π/2, two values or more): the column
    each column copies, ``min(j, n_alpha − 1 − j)`` (column j is the mirror α ↔ π/2 − α of column
    n_alpha − 1 − j; the middle column of an odd grid, α = π/4, is its own mirror and computed). ``None``
    for any other grid: a mirror outside the grid cannot be reused."""
    lo, hi = (float(x) for x in alpha_bounds)
    if n_alpha < 2 or abs(lo + hi - math.pi / 2) >= 1e-12:
        return None
    j = np.arange(int(n_alpha))
    return np.minimum(j, n_alpha - 1 - j)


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
          convention: str = "twist", volume_mode: str = "4d", use_symmetry: bool = False) -> SweepResult:
    """Evaluate every design of an n_a × n_alpha grid (:func:`design_grid`) over ``bounds`` and find the
    exact Pareto front.

    Every design is its own evaluation. ``use_symmetry=True`` (an α grid symmetric about π/4 only) computes
    one design of each mirror pair (a, α) ↔ (a, π/2 − α) and copies it to the other (:func:`mirror_sources`),
    halving the work, for a screening where a few per cent of V_T do not matter: the two are one machine
    turned 90° about z (docs/model.md, "Frames and geometry"), but a copy is not the other design's own
    evaluation: V_T is the volume in the ZYX Euler angles (h, φx, φy,
    φz), whose volume element the quarter turn does not preserve (it preserves cos φy·dφ), and the lattice
    is not mapped onto itself. Measured for (0.6, 0.3) against (0.6, π/2 − 0.3): V_T differs by 2.3 % at
    ``coarse`` and 2.5 % at 48×72 (the cos φy-weighted volumes agree to 0.05 %), Γ_pt by the discretisation
    error (0.5 % at ``coarse``, 0.06 % at 48×72). ``processes``: worker processes (None → all cores,
    1 → in this process). ``progress(fraction)`` after each computed design.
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
    A, AL = design_grid(n_a, n_alpha, ((a_lo, a_hi), (al_lo, al_hi)))
    sources = mirror_sources(n_alpha, (al_lo, al_hi))
    if use_symmetry and convention != "twist":
        raise ValueError("use_symmetry: the mirror copy holds for the twist convention only")
    if use_symmetry and sources is None:
        raise ValueError("use_symmetry: the alpha grid must be symmetric about pi/4 (bounds.alpha lo + hi = pi/2)")
    src = sources if use_symmetry else np.arange(n_alpha)
    cols = [j for j in range(n_alpha) if src[j] == j]
    # a named preset is passed by name, so each design refines to its tolerance as evaluate_design does
    # (the same numbers as a sweep job's rows); an explicit grid is evaluated on exactly that grid
    per_design = resolution if isinstance(resolution, str) else res
    tasks = [(float(A[i]), float(AL[j]), preset, dict(params or {}), per_design, D, convention, volume_mode)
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
                key = design_cache_key(make_model(float(A[i]), float(AL[j]), preset=preset, params=params),
                                       per_design, D, convention, volume_mode)
                evaluations.append(_mirror(out[(i, int(src[j]))], float(AL[j]), key))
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
