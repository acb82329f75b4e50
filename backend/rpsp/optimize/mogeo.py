"""Multi-objective Golden Eagle Optimizer (MOGEO), after the authors' MATLAB (MOGEO.m, UpdateArchive.m,
CalcCrowdingScores.m, DetermineDestinationEagles.m).

Eagles keep no memory; each iteration every eagle picks a prey from the external archive by roulette
wheel on the crowding score (with replacement) and moves as in GEO (``variant`` "code" or "paper", see
:mod:`rpsp.optimize.geo`). The archive update follows UpdateArchive.m, newcomer by newcomer:

- "dominates" means strictly better in every objective (docs/optimisers.md, "GEO / MOGEO variants"): a
  newcomer strictly better than some members replaces all of them; one that is strictly better than every
  member in some objective and not in all objectives is admitted (appended, or when the archive is full it
  overwrites a member drawn with weight ``1 - CS``; extreme points are not protected); anything else is
  discarded.
- the initial archive is the strictly non-dominated part of the first population, down-sampled without
  replacement with weight CS when larger than the archive size;
- an archive of fewer than 3 members is padded with copies of random members.

Constraints (not in the paper): the archive holds points of one total violation only. A newcomer with a
smaller violation replaces the whole archive, one with a larger violation is discarded, equal violation
applies the rules above; so once a feasible point is found only feasible points are archived.

The result is the Pareto non-dominated, de-duplicated part of the final archive (the archive itself may
hold weakly dominated points and padding copies).
"""

from __future__ import annotations

import numpy as np

from .base import Algorithm, final_front
from .geo import VARIANTS, check_propensity_options, geo_step, propensities
from .metrics import total_violation

__all__ = ["MOGEO", "crowding_scores"]

_EPS = np.finfo(float).eps


def crowding_scores(F) -> np.ndarray:
    """CalcCrowdingScores.m: F ``(K, M)`` -> ``(K,)``. Min-max normalised per objective; interior members
    score ``f_next - f_prev``, the smallest ``f_(2) - f_(1)``, the largest ``f_(K) - f_(K-1)``; mean over
    objectives; 0 or NaN become eps. Larger = more isolated."""
    F = np.asarray(F, dtype=float)
    K, M = F.shape
    if K == 1:
        return np.full(1, _EPS)
    lo, hi = F.min(axis=0), F.max(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        Fn = (F - lo) / (hi - lo)
    order = np.argsort(Fn, axis=0, kind="stable")
    S = np.take_along_axis(Fn, order, axis=0)
    scores_sorted = np.zeros_like(S)
    if K > 2:
        scores_sorted[1:-1] = S[2:] - S[:-2]
    scores_sorted[0] = S[1] - S[0]
    scores_sorted[-1] = S[-1] - S[-2]
    scores = np.zeros_like(S)
    np.put_along_axis(scores, order, scores_sorted, axis=0)
    cs = scores.mean(axis=1)
    cs[(cs == 0) | np.isnan(cs)] = _EPS
    return cs


def _weights(w: np.ndarray) -> np.ndarray:
    w = np.clip(np.asarray(w, dtype=float), 0.0, None)
    s = w.sum()
    return np.full(len(w), 1.0 / len(w)) if not s > 0 else w / s


def _strict_nondominated(F: np.ndarray) -> np.ndarray:
    """Rows not strictly dominated (worse in every objective) by another row; boolean mask."""
    better = np.all(F[None, :, :] < F[:, None, :], axis=2)  # [i, j]: j strictly better than i
    return ~np.any(better, axis=1)


class MOGEO(Algorithm):
    """MOGEO. Options: ``variant`` ("code" | "paper"), ``archive_size`` = 100, ``pa`` = (0.5, 2),
    ``pc`` = (1, 0.5). Published population 200, iterations 1000."""

    name = "mogeo"
    defaults = {"variant": "code", "archive_size": 100, "pa": (0.5, 2.0), "pc": (1.0, 0.5)}

    def _check_options(self):
        if self.options["variant"] not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {self.options['variant']!r}")
        if int(self.options["archive_size"]) < 3:
            raise ValueError(f"archive_size must be >= 3, got {self.options['archive_size']}")
        self.options["archive_size"] = int(self.options["archive_size"])
        check_propensity_options(self.options)

    def _setup(self):
        v = self.options["variant"]
        self.pa = propensities(*self.options["pa"], self.T, v)
        self.pc = propensities(*self.options["pc"], self.T, v)

    # -- archive -------------------------------------------------------------------------------------
    def _initialize(self, X, F, G):
        self.X = X
        CV = total_violation(G)
        pool = np.flatnonzero(CV == CV.min())
        pool = pool[_strict_nondominated(F[pool])]
        K = self.options["archive_size"]
        if len(pool) > K:
            cs = crowding_scores(F[pool])
            pool = self.rng.choice(pool, size=K, replace=False, p=_weights(cs))
        self.aX, self.aF, self.aG = X[pool].copy(), F[pool].copy(), G[pool].copy()
        self.aCV = float(CV.min())

    def _update_archive(self, X, F, G):
        K = self.options["archive_size"]
        M = F.shape[1]
        CV = total_violation(G)
        aX, aF, aG = list(self.aX), list(self.aF), list(self.aG)
        aFarr = np.asarray(self.aF)
        for i in range(len(X)):
            if CV[i] > self.aCV:
                continue
            if CV[i] < self.aCV:
                aX, aF, aG = [X[i]], [F[i]], [G[i]]
                aFarr = F[i][None, :].copy()
                self.aCV = float(CV[i])
                continue
            cnt = np.sum(F[i][None, :] < aFarr, axis=1)
            dominated = cnt == M
            if dominated.any():
                keep = np.flatnonzero(~dominated)
                aX = [aX[j] for j in keep] + [X[i]]
                aF = [aF[j] for j in keep] + [F[i]]
                aG = [aG[j] for j in keep] + [G[i]]
                aFarr = np.vstack([aFarr[keep], F[i][None, :]])
            elif np.all((cnt > 0) & (cnt < M)):
                if len(aF) < K:
                    aX.append(X[i]); aF.append(F[i]); aG.append(G[i])
                    aFarr = np.vstack([aFarr, F[i][None, :]])
                else:
                    w = 1.0 - crowding_scores(aFarr)
                    j = self.rng.choice(len(aF), p=_weights(w))
                    aX[j], aF[j], aG[j] = X[i], F[i], G[i]
                    aFarr[j] = F[i]
        self.aX, self.aF, self.aG = np.array(aX), np.array(aF), np.array(aG)

    # -- loop ----------------------------------------------------------------------------------------
    def _infill(self, t):
        if len(self.aF) < 3:
            extra = self.rng.integers(len(self.aF), size=3 - len(self.aF))
            self.aX = np.vstack([self.aX, self.aX[extra]])
            self.aF = np.vstack([self.aF, self.aF[extra]])
            self.aG = np.vstack([self.aG, self.aG[extra]])
        cs = crowding_scores(self.aF)
        prey = self.rng.choice(len(self.aF), size=self.population, replace=True, p=_weights(cs))
        p = self.problem
        self.X = geo_step(self.X, self.aX[prey], self.pa[t - 1], self.pc[t - 1], p.xl, p.xu, self.rng,
                          self.options["variant"])
        return self.X

    def _advance(self, t, X, F, G):
        self._update_archive(X, F, G)

    def _front(self):
        return final_front(self.aX, self.aF, self.aG)
