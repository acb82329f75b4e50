"""NSGA-II (pymoo) behind the common interface.

pymoo's ``NSGA2`` (defaults: binary tournament, SBX(eta=15, prob=0.9), PM(eta=20), rank-and-crowding
survival, duplicate elimination) is driven by ask/tell from :meth:`Algorithm.run`, so termination,
callback, cancellation and evaluation counting are the same as for the other optimisers. A pymoo
``Problem`` wrapper forwards the population to our ``evaluate``. pymoo's seed is drawn from the injected
Generator. pymoo handles constraints itself (feasible first, then smaller violation); the result is the
constrained non-dominated part of the final population.
"""

from __future__ import annotations

import numpy as np
from pymoo.algorithms.moo.nsga2 import NSGA2 as _PymooNSGA2
from pymoo.core.evaluator import Evaluator as _PymooEvaluator
from pymoo.core.population import Population
from pymoo.core.problem import Problem as _PymooProblem
from pymoo.operators.crossover.sbx import SBX
from pymoo.operators.mutation.pm import PM

from .base import Algorithm, final_front

__all__ = ["NSGA2"]


class _Wrapped(_PymooProblem):
    def __init__(self, evaluate, n_var, n_obj, n_constr, xl, xu):
        super().__init__(n_var=n_var, n_obj=n_obj, n_ieq_constr=n_constr, xl=xl, xu=xu)
        self._f = evaluate

    def _evaluate(self, X, out, *args, **kwargs):
        F, G = self._f(X)
        out["F"] = F
        if self.n_ieq_constr:
            out["G"] = G


class NSGA2(Algorithm):
    """NSGA-II via pymoo. Options: ``crossover_eta`` = 15, ``crossover_prob`` = 0.9, ``mutation_eta`` = 20,
    ``eliminate_duplicates`` = True."""

    name = "nsga2"
    defaults = {"crossover_eta": 15.0, "crossover_prob": 0.9, "mutation_eta": 20.0, "eliminate_duplicates": True}

    def _setup(self):
        p = self.problem
        self._last = None
        self._pp = _Wrapped(self._store, p.n_var, p.n_obj, int(getattr(p, "n_constr", 0)), p.xl, p.xu)
        self._algo = self._make_algo()
        seed = int(self.rng.integers(2**31 - 1))
        self._algo.setup(self._pp, termination=("n_gen", 2**31 - 1), seed=seed, verbose=False)
        self._pending = None

    def _make_algo(self):
        o = self.options
        return _PymooNSGA2(
            pop_size=self.population,
            crossover=SBX(eta=o["crossover_eta"], prob=o["crossover_prob"]),
            mutation=PM(eta=o["mutation_eta"]),
            eliminate_duplicates=o["eliminate_duplicates"],
        )

    def _store(self, X):
        # values were computed by Algorithm.run's evaluator; hand them to pymoo
        F, G = self._last
        return F, G

    def _initial_X(self):
        self._pending = self._algo.ask()
        return self._pending.get("X")

    def _tell(self, X, F, G):
        pop = self._pending
        self._last = (F, G)
        _PymooEvaluator().eval(self._pp, pop)
        self._algo.tell(infills=pop)
        self._pending = None

    def _initialize(self, X, F, G):
        self._tell(X, F, G)

    def _infill(self, t):
        self._pending = self._algo.ask()
        return self._pending.get("X")

    def _advance(self, t, X, F, G):
        self._tell(X, F, G)

    def _front(self):
        pop: Population = self._algo.pop
        X, F = pop.get("X"), pop.get("F")
        n_constr = int(getattr(self.problem, "n_constr", 0))
        G = pop.get("G") if n_constr else np.zeros((len(X), 0))
        return final_front(np.asarray(X, float), np.asarray(F, float), np.asarray(G, float).reshape(len(X), n_constr))
