"""NSGA-III (pymoo) behind the common interface, for three and more objectives.

pymoo's ``NSGA3`` with Das-Dennis reference directions, driven by ask/tell exactly as :mod:`.nsga2` (same
budget, callback, cancellation, seeding and evaluation counting). pymoo's published defaults: SBX(eta=30,
prob=1.0), PM(eta=20), duplicate elimination; the population is the caller's (every iteration evaluates
``population`` points). ``n_partitions`` (default: the largest whose Das-Dennis set, C(p + M - 1, M - 1)
directions, is no larger than the population) sets the reference directions. The result is the
constrained non-dominated part of the final population.
"""

from __future__ import annotations

from math import comb

from pymoo.algorithms.moo.nsga3 import NSGA3 as _PymooNSGA3
from pymoo.operators.crossover.sbx import SBX
from pymoo.operators.mutation.pm import PM
from pymoo.util.ref_dirs import get_reference_directions

from .nsga2 import NSGA2

__all__ = ["NSGA3", "default_partitions"]


def default_partitions(n_obj: int, population: int) -> int:
    """The largest p >= 1 with C(p + M - 1, M - 1) <= population (at least 1)."""
    p = 1
    while comb(p + 1 + n_obj - 1, n_obj - 1) <= population:
        p += 1
    return p


class NSGA3(NSGA2):
    """NSGA-III via pymoo. Options: ``crossover_eta`` = 30, ``crossover_prob`` = 1.0, ``mutation_eta`` = 20,
    ``eliminate_duplicates`` = True, ``n_partitions`` = None (see the module docstring)."""

    name = "nsga3"
    defaults = {"crossover_eta": 30.0, "crossover_prob": 1.0, "mutation_eta": 20.0, "eliminate_duplicates": True,
                "n_partitions": None}

    def _check_options(self):
        p = self.options["n_partitions"]
        if p is not None and (isinstance(p, bool) or int(p) != p or p < 1):
            raise ValueError(f"n_partitions must be a positive integer, got {p!r}")

    def _make_algo(self):
        o = self.options
        M = int(self.problem.n_obj)
        if M < 2:
            raise ValueError(f"name: 'nsga3' is multi-objective, the problem has n_obj={M}")
        p = int(o["n_partitions"] or default_partitions(M, self.population))
        ref_dirs = get_reference_directions("das-dennis", M, n_partitions=p)
        return _PymooNSGA3(
            ref_dirs=ref_dirs, pop_size=self.population,
            crossover=SBX(eta=o["crossover_eta"], prob=o["crossover_prob"]),
            mutation=PM(eta=o["mutation_eta"]),
            eliminate_duplicates=o["eliminate_duplicates"],
        )
