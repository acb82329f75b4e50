"""Optimisers for the design problem: GEO, MOGEO, MOPSO (2004), NSGA-II and NSGA-III (pymoo), and their metrics.

``run_optimizer(name, problem, population, iterations=None, max_evaluations=None, seed=0, ...)`` is the
entry point; see docs/optimisers.md.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from .base import Algorithm, OptResult, Problem, Termination, check_problem, constrained_dominates
from .geo import GEO
from .metrics import (constrained_nondominated, coverage, eta, hypervolume, igd, nondominated,
                      total_violation)
from .mogeo import MOGEO
from .mopso import MOPSO
from .nsga2 import NSGA2
from .nsga3 import NSGA3

__all__ = [
    "ALGORITHMS", "run_optimizer", "Problem", "OptResult", "Termination", "DesignProblem",
    "nondominated", "constrained_nondominated", "total_violation", "constrained_dominates",
    "hypervolume", "igd", "coverage", "eta", "GEO", "MOGEO", "MOPSO", "NSGA2", "NSGA3", "SpecProblem", "sample",
]

ALGORITHMS: dict[str, type[Algorithm]] = {"geo": GEO, "mogeo": MOGEO, "mopso": MOPSO, "nsga2": NSGA2,
                                      "nsga3": NSGA3}

#: smallest population accepted (GEO's prey permutation and MOGEO's archive need a few eagles)
MIN_POPULATION = 4


def _int_field(name, value, minimum):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


def run_optimizer(name: str, problem, population: int, iterations: int | None = None,
                  max_evaluations: int | None = None, seed: int | np.random.Generator = 0,
                  callback: Callable[[float, "float | None", dict], None] | None = None,
                  should_stop: Callable[[], bool] | None = None, hv_ref=None, **options) -> OptResult:
    """Run optimiser ``name`` ("geo" single-objective only, "mogeo", "mopso", "nsga2", "nsga3") on ``problem``.

    Stops after ``iterations`` or before exceeding ``max_evaluations`` (whichever first; at least one is
    required). ``seed`` is an int or a ``numpy.random.Generator`` (same seed -> identical result).
    ``callback(fraction_done, best_hv, info)`` runs after every iteration (fractions increase to 1.0;
    ``best_hv`` needs ``hv_ref`` or ``problem.hv_ref``, else None). ``should_stop()`` is checked before
    every iteration; when it returns True the run returns what it has with ``cancelled=True``.
    ``options`` are algorithm options (e.g. ``variant="paper"``). Bad input -> ``ValueError`` naming the field.
    """
    if not isinstance(name, str) or name.lower() not in ALGORITHMS:
        raise ValueError(f"name: unknown algorithm {name!r} (known: {', '.join(ALGORITHMS)})")
    cls = ALGORITHMS[name.lower()]
    population = _int_field("population", population, MIN_POPULATION)
    if iterations is None and max_evaluations is None:
        raise ValueError("iterations: give iterations or max_evaluations")
    if iterations is not None:
        iterations = _int_field("iterations", iterations, 1)
    if max_evaluations is not None:
        max_evaluations = _int_field("max_evaluations", max_evaluations, population)
    check_problem(problem)
    if cls.single_objective and int(problem.n_obj) != 1:
        raise ValueError(f"name: {name!r} is single-objective, the problem has n_obj={problem.n_obj}")
    if callback is not None and not callable(callback):
        raise ValueError("callback must be callable")
    if should_stop is not None and not callable(should_stop):
        raise ValueError("should_stop must be callable")
    if isinstance(seed, np.random.Generator):
        rng = seed
    else:
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0):
            raise ValueError(f"seed must be a non-negative integer or a numpy Generator, got {seed!r}")
        rng = np.random.default_rng(seed)
    algo = cls(**options)
    return algo.run(problem, population, Termination(iterations, max_evaluations), rng,
                    callback=callback, should_stop=should_stop, hv_ref=hv_ref)


def __getattr__(attr):  # DesignProblem and SpecProblem import rpsp.model lazily
    if attr == "DesignProblem":
        from .design import DesignProblem

        return DesignProblem
    if attr == "SpecProblem":
        from .spec_problem import SpecProblem

        return SpecProblem
    if attr == "sample":
        from .sampling import sample

        return sample
    raise AttributeError(attr)
