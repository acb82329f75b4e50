"""Optimiser quality on ZDT1/ZDT2, GEO on a sphere, determinism, callback, cancellation, constraints.

ZDT quality (30 variables, hypervolume at ref (1.1, 1.1) as a fraction of the analytic front's). A
100-point archive can reach at most 0.9948 (ZDT1) / 0.9918 (ZDT2) with optimally placed points, so 0.98
on the concave ZDT2 needs an almost perfectly spaced archive. Budgets are the smallest measured (seeds 0-2,
docs/optimisers.md) at which each algorithm passes 0.98:
- NSGA-II: 20k (ZDT1) / 25k (ZDT2) evaluations, population 100.
- MOGEO (variant "code"): ZDT1 at population 50 x 20k with the published archive of 100 (0.9846 / 0.9818
  / 0.9849); ZDT2 only with an archive of 200 (50 x 20k: 0.9850 / 0.9866 / 0.9852). With 100 it plateaus
  at 0.97-0.98 at every budget measured (up to 200 x 200k; 0.9764 at 100 x 20k, asserted below as the
  plateau minus a margin).
- MOPSO 2004: ZDT1 at population 100 x 300k with the published repository of 100 (0.9811 / 0.9812 /
  0.9821); ZDT2 only with a repository of 200 at 100 x 500k (0.9814 / 0.9819 / 0.9795: seed 2 misses by
  0.0005; ~31 s of CPU, the slowest test here). With 100 it reaches 0.9684-0.9715 at 500k: the
  repository spreads unevenly on the concave front.
The archive size is a parameter of the published algorithms (K), not a change to them.
"""

import numpy as np
import pytest

from rpsp.optimize import hypervolume, igd, run_optimizer
from rpsp.optimize.base import Problem
from rpsp.optimize.problems import Constr, Sphere, ZDT1, ZDT2

MOO = ["mogeo", "mopso", "nsga2"]

# (algorithm, problem, case) -> (population, evaluations, archive size (None: the default), minimum fraction
# of the true hypervolume)
QUALITY = {
    ("nsga2", "zdt1", "98%"): (100, 20_000, None, 0.98),
    ("nsga2", "zdt2", "98%"): (100, 25_000, None, 0.98),
    ("mogeo", "zdt1", "98%"): (50, 20_000, None, 0.98),  # measured 0.9846 (seed 0)
    ("mogeo", "zdt2", "98%"): (50, 20_000, 200, 0.98),  # measured 0.9850 (seed 0), archive 200
    ("mogeo", "zdt2", "plateau"): (100, 20_000, None, 0.965),  # measured 0.9764 (seed 0), archive 100
    ("mopso", "zdt1", "98%"): (100, 300_000, None, 0.98),  # measured 0.9811 (seed 0); 0.9521 at 100k
    ("mopso", "zdt2", "98%"): (100, 500_000, 200, 0.98),  # measured 0.9814 (seed 0), repository 200
}
PROBLEMS = {"zdt1": ZDT1, "zdt2": ZDT2}


@pytest.mark.parametrize("name,pname,case", sorted(QUALITY))
def test_zdt_hypervolume(name, pname, case):
    problem = PROBLEMS[pname](30)
    pop, budget, archive, minimum = QUALITY[(name, pname, case)]
    opts = {} if archive is None else {"archive_size": archive}
    res = run_optimizer(name, problem, pop, max_evaluations=budget, seed=0, **opts)
    assert res.evaluations <= budget
    frac = hypervolume(res.F, problem.hv_ref) / problem.true_hypervolume()
    assert frac >= minimum, f"{name} on {pname}: {frac:.4f} of the true hypervolume"
    assert res.history[-1][1] == pytest.approx(hypervolume(res.F, problem.hv_ref))
    assert igd(res.F, problem.true_front()) < 0.1


@pytest.mark.parametrize("variant", ["code", "paper"])
def test_geo_minimises_sphere(variant):
    res = run_optimizer("geo", Sphere(10, shift=1.0), 50, iterations=300, seed=0, variant=variant)
    assert res.F.shape == (1, 1) and res.X.shape == (1, 10)
    # the code variant converges to machine-ish precision; the paper variant's unit-length steps
    # (at most pa + pc) leave it coarser
    assert res.F[0, 0] < (1e-6 if variant == "code" else 0.5)
    best = [h for _, h in res.history]
    assert all(b2 <= b1 for b1, b2 in zip(best, best[1:]))


def test_geo_rejects_multi_objective():
    with pytest.raises(ValueError, match="name"):
        run_optimizer("geo", ZDT1(5), 10, iterations=2)


# the "paper" variant exists for GEO and MOGEO only
@pytest.mark.parametrize("name, variant", [(n, None) for n in MOO + ["geo"]] + [("geo", "paper"), ("mogeo", "paper")])
def test_same_seed_same_front(name, variant):
    problem = Sphere(5) if name == "geo" else ZDT1(10)
    opts = {"variant": variant} if variant else {}
    a = run_optimizer(name, problem, 20, iterations=15, seed=7, **opts)
    b = run_optimizer(name, problem, 20, iterations=15, seed=7, **opts)
    np.testing.assert_array_equal(a.X, b.X)
    np.testing.assert_array_equal(a.F, b.F)
    assert a.history == b.history
    c = run_optimizer(name, problem, 20, iterations=15, seed=8, **opts)
    assert not np.array_equal(a.F, c.F) if a.F.shape == c.F.shape else True
    # an injected Generator works like a seed
    d = run_optimizer(name, problem, 20, iterations=15, seed=np.random.default_rng(7), **opts)
    np.testing.assert_array_equal(a.F, d.F)


@pytest.mark.parametrize("name", MOO + ["geo"])
def test_callback_fractions_increase_to_one(name):
    problem = Sphere(3) if name == "geo" else ZDT1(5)
    calls = []
    res = run_optimizer(name, problem, 10, max_evaluations=100, seed=1,
                        callback=lambda f, hv, info: calls.append((f, hv, info)))
    fr = [c[0] for c in calls]
    assert len(fr) == 9 == res.iterations  # (100 - 10) // 10
    assert all(b > a for a, b in zip(fr, fr[1:])) and fr[-1] == 1.0
    assert res.evaluations == 100
    if name == "geo":
        assert all(c[1] is None for c in calls) and "best_f" in calls[-1][2]
    else:
        assert all(isinstance(c[1], float) for c in calls)  # ZDT has hv_ref
        assert calls[-1][2]["evaluations"] == 100


def test_evaluation_budget_whole_generations():
    res = run_optimizer("mopso", ZDT1(5), 30, max_evaluations=100, seed=0)
    assert res.evaluations == 90 and res.iterations == 2
    res = run_optimizer("mopso", ZDT1(5), 30, iterations=1, max_evaluations=1000, seed=0)
    assert res.evaluations == 60 and res.iterations == 1
    res = run_optimizer("mogeo", ZDT1(5), 30, max_evaluations=30, seed=0)
    assert res.evaluations == 30 and res.iterations == 0


@pytest.mark.parametrize("name", MOO + ["geo"])
def test_cancellation(name):
    problem = Sphere(3) if name == "geo" else ZDT1(5)
    n = {"calls": 0}

    def stop():
        n["calls"] += 1
        return n["calls"] > 3

    res = run_optimizer(name, problem, 10, iterations=50, seed=0, should_stop=stop)
    assert res.cancelled and res.iterations == 3 and res.evaluations == 40
    assert len(res.F) >= 1 and len(res.history) == 4
    res = run_optimizer(name, problem, 10, iterations=5, seed=0, should_stop=lambda: False)
    assert not res.cancelled and res.iterations == 5


@pytest.mark.parametrize("name", MOO)
def test_constraints(name):
    problem = Constr()
    res = run_optimizer(name, problem, 40, max_evaluations=4000, seed=0)
    assert res.G.shape == (len(res.F), 2)
    assert np.all(res.G <= 0) and np.all(res.feasible)
    true = problem.true_front()
    ref = problem.hv_ref
    assert hypervolume(res.F, ref) / hypervolume(true, ref) > 0.9
    # the unconstrained optimum (x2 = 0, small x1) is infeasible and must not appear
    assert res.F[:, 0].min() > 7 / 18 - 1e-9


class _MostlyInfeasible(Problem):
    """Feasible only in a small corner; the unconstrained front is infeasible."""

    def __init__(self):
        super().__init__(2, 2, [0, 0], [1, 1], n_constr=1)

    def _evaluate(self, X):
        F = np.column_stack([X[:, 0], 1 - X[:, 0] + X[:, 1]])
        G = (0.9 - X[:, 1])[:, None]  # feasible iff x2 >= 0.9
        return F, G


@pytest.mark.parametrize("name", MOO)
def test_archive_feasible_when_any_feasible(name):
    res = run_optimizer(name, _MostlyInfeasible(), 20, iterations=30, seed=3)
    assert np.all(res.G <= 0)
    assert res.X[:, 1].mean() < 0.95  # pushed towards the constraint boundary x2 = 0.9


class _NeverFeasible(Problem):
    def __init__(self):
        super().__init__(2, 2, [0, 0], [1, 1], n_constr=1)

    def _evaluate(self, X):
        return X.copy(), (1.0 + X[:, 0] + X[:, 1])[:, None]  # violation smallest at the origin


@pytest.mark.parametrize("name", MOO)
def test_smaller_violation_wins_when_none_feasible(name):
    res = run_optimizer(name, _NeverFeasible(), 20, iterations=30, seed=0)
    assert not res.feasible.any()
    cv = res.G[:, 0]
    assert np.all(cv == cv.min()) and cv.min() < 1.2


def test_mogeo_paper_variant_runs_on_zdt():
    problem = ZDT1(30)
    res = run_optimizer("mogeo", problem, 100, max_evaluations=20_000, seed=0, variant="paper")
    # measured 0.642 of the true hypervolume (seed 0): unit-length steps converge slower than "code"
    assert hypervolume(res.F, problem.hv_ref) / problem.true_hypervolume() > 0.55


def test_results_are_nondominated_and_unique():
    from rpsp.optimize import nondominated

    for name in MOO:
        res = run_optimizer(name, ZDT2(10), 20, iterations=20, seed=0)
        assert len(nondominated(res.F)) == len(res.F)
        assert len(np.unique(res.F, axis=0)) == len(res.F)
