"""N design variables, k objectives, a spec (issue 14): the registries, SpecProblem (its 2-variable special
case is DesignProblem exactly), NSGA-III, Sobol/LHS sampling; real evaluations at a tiny grid."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rpsp.design_space import (INVALID_MODEL_VIOLATION, OBJECTIVES, VARIABLE_NAMES, DesignSpaceError,
                               check_objectives, design_of, make_variables)
from rpsp.model import make_model
from rpsp.optimize import DesignProblem, Problem, hypervolume, run_optimizer
from rpsp.optimize.sampling import sample, sample_points
from rpsp.optimize.spec_problem import PLACEHOLDER, SpecProblem

RES = {"n_h": 6, "n_phi": 6}
#: a box inside the workspace of (0.83, 0.46) with the default strokes (margin 0.19), and a heave sine
SPEC = {"envelope": {"centre": [1.95, 0.0, 0.0, 0.7854], "half_widths": [0.05, 0.03, 0.03, 0.05], "n": 3},
        "duty_cycles": [{"name": "heave", "trajectory": {"kind": "sine", "axis": "h", "amplitude": 0.05,
                                                          "frequency": 0.5, "centre": [1.95, 0, 0, 0.7854],
                                                          "duration": 2.0}, "n_samples": 101}],
        "limits": {"force_max": 2000.0}}
VARS4 = {"a": (0.7, 1.0), "alpha": (0.3, 0.8), "s_min": (1.7, 1.85), "s_max": (2.15, 2.4)}


def test_registries():
    for name in ("a", "alpha", "s_min", "s_max", "b_max", "l_pl", "gamma_max"):
        assert name in VARIABLE_NAMES
    assert "a_min" not in VARIABLE_NAMES and "I_sc" not in VARIABLE_NAMES and "d_sc" not in VARIABLE_NAMES
    assert set(OBJECTIVES) == {"inv_volume", "gamma_pt", "force_peak", "power_peak", "stroke_range", "margin"}
    assert OBJECTIVES["margin"].direction == "max" and OBJECTIVES["margin"].internal(0.2) == -0.2
    assert OBJECTIVES["force_peak"].unit == "N" and OBJECTIVES["gamma_pt"].unit == "W"
    # listed in any order, the variables come in the model's order
    v = make_variables({"s_max": (2.1, 2.3), "alpha": (0.1, 1.0), "a": (0.6, 1.0)}, make_model())
    assert [x.name for x in v] == ["a", "alpha", "s_max"]


@pytest.mark.parametrize("bounds, field, text", [
    ({"nope": (0, 1)}, ("variables", "nope"), "unknown design variable"),
    ({"a_min": (0.4, 0.5)}, ("variables", "a_min"), "unknown design variable"),
    ({"s_max": (2.4, 2.1)}, ("variables", "s_max"), "lo < hi"),
    ({"s_max": (2.1, math.inf)}, ("variables", "s_max"), "finite"),
    ({"alpha": (0.0, 2.0)}, ("variables", "alpha"), "physical range"),
    ({"a": (0.3, 1.0)}, ("variables", "a"), "physical range"),
    ({"gamma_max": (0.01, 0.5)}, ("variables", "gamma_max"), "physical range"),
    ({"l_pl": (0.0, 1.0)}, ("variables", "l_pl"), "physical range"),
    ({"kci_min": (0.0, 1.0)}, ("variables", "kci_min"), "physical range"),
    ({"s_max": (2.1,)}, ("variables", "s_max"), "pair"),
    ({}, ("variables",), "at least one"),
])
def test_bad_variables_name_the_field(bounds, field, text):
    with pytest.raises(DesignSpaceError, match=text) as e:
        make_variables(bounds, make_model())
    assert e.value.field == field


@pytest.mark.parametrize("names, dc, env, text", [
    (["inv_volume", "volume"], True, True, "unknown objective"),
    (["inv_volume", "inv_volume"], True, True, "twice"),
    (["inv_volume", "margin"], True, False, "needs spec.envelope"),
    (["force_peak", "gamma_pt"], False, True, "needs spec.duty_cycles"),
])
def test_bad_objectives(names, dc, env, text):
    with pytest.raises(DesignSpaceError, match=text):
        check_objectives(names, dc, env)


def test_an_invalid_combination_is_an_infeasible_design_with_a_reason():
    _, model, reason, viol = design_of({"preset": "default"}, ["s_min", "s_max"], [2.3, 2.1])
    assert model is None and "s_min" in reason and viol == pytest.approx(INVALID_MODEL_VIOLATION + 0.2 / 2.1)
    p = SpecProblem(variables={"s_min": (1.6, 2.35), "s_max": (2.0, 2.4)}, objectives=["inv_volume", "stroke_range"],
                    resolution=RES)
    F, G = p.evaluate(np.array([[2.3, 2.1], [1.8, 2.2]]))
    row = p.details([[2.3, 2.1]])[0]
    assert not row["feasible"] and "invalid design: s_min" in row["reasons"][0]
    assert G[0, 0] > INVALID_MODEL_VIOLATION > G[1, 0] and F[0, 0] == PLACEHOLDER
    assert F[0, 1] == pytest.approx(-0.2) and F[1, 1] == pytest.approx(0.4)  # s_max - s_min, as given


@pytest.mark.parametrize("algorithm", ["mogeo", "mopso", "nsga2"])
def test_the_two_variable_special_case_is_todays_problem_exactly(algorithm):
    kw = dict(population=6, iterations=3, seed=5)
    old = run_optimizer(algorithm, DesignProblem(resolution=RES, hv_ref=(200, 20)), **kw)
    new = run_optimizer(algorithm, SpecProblem(resolution=RES), **kw)  # defaults: (a, alpha), (1/V_T, Γ_pt)
    assert new.history == old.history and new.evaluations == old.evaluations
    for name in ("X", "F", "G", "feasible"):
        np.testing.assert_array_equal(getattr(new, name), getattr(old, name))
    assert len(old.X) >= 1


@pytest.fixture(scope="module")
def four_var():
    return SpecProblem(variables=VARS4, objectives=["inv_volume", "force_peak", "margin"], spec=SPEC, resolution=RES)


def test_spec_rows_match_the_core_check(four_var):
    from rpsp.objectives import evaluate_design
    from rpsp.spec import Spec, check_design

    assert four_var.var_names == ["a", "alpha", "s_min", "s_max"] and four_var.constraint_names == ["workspace", "spec"]
    assert four_var.hv_ref.tolist() == [200.0, 2000.0, 0.0]
    x = [0.83, 0.46, 1.8, 2.2]
    row = four_var.details([x])[0]
    m = make_model(0.83, 0.46, params={"s_min": 1.8, "s_max": 2.2})
    chk = check_design(m, Spec.from_dict(SPEC))
    assert row["objectives"]["margin"] == chk.envelope.margin > 0
    assert row["objectives"]["force_peak"] == max(float(np.max(c.force_peak)) for c in chk.duty_cycles)
    assert row["objectives"]["inv_volume"] == evaluate_design(m, RES).inv_volume
    assert row["feasible"] and row["meets_spec"] and row["G"] == [0.0, 0.0]
    assert row["F"] == [row["objectives"]["inv_volume"], row["objectives"]["force_peak"], -chk.envelope.margin]


def test_an_impossible_spec_leaves_no_feasible_design_with_reasons():
    far = {"envelope": {"centre": [1.95, 0.0, 0.0, 0.7854], "half_widths": [0.6, 0.5, 0.5, 0.5], "n": 3}}
    p = SpecProblem(variables={"a": (0.7, 1.0), "s_max": (2.15, 2.4)}, objectives=["inv_volume", "margin"], spec=far,
                    resolution=RES)
    res = run_optimizer("nsga2", p, population=6, iterations=2, seed=0)
    assert not res.feasible.any() and len(res.X) >= 1
    rows = p.search_rows(res.X)
    assert all(not r["feasible"] and any("envelope" in x for x in r["reasons"]) for r in rows)
    assert all(r["G"][1] > 0 for r in rows)  # graded: -margin


@pytest.mark.parametrize("algorithm", ["mogeo", "mopso", "nsga2", "nsga3"])
def test_n_variables_k_objectives_seeded_and_cancellable(algorithm):
    def problem():
        return SpecProblem(variables=VARS4, objectives=["inv_volume", "gamma_pt", "stroke_range"], resolution=RES)

    a = run_optimizer(algorithm, problem(), population=8, iterations=2, seed=1)
    b = run_optimizer(algorithm, problem(), population=8, iterations=2, seed=1)
    np.testing.assert_array_equal(a.X, b.X)
    assert a.history == b.history and a.X.shape[1] == 4 and a.F.shape[1] == 3 and a.evaluations == 24
    assert a.feasible.all() and a.history[-1][1] == pytest.approx(hypervolume(a.F, problem().hv_ref))
    calls = []
    c = run_optimizer(algorithm, problem(), population=8, iterations=5, seed=1,
                      should_stop=lambda: calls.append(1) or len(calls) > 1)
    assert c.cancelled and c.evaluations == 16


class DTLZ2(Problem):
    def __init__(self, n_var=6):
        super().__init__(n_var, 3, np.zeros(n_var), np.ones(n_var), hv_ref=(1.1, 1.1, 1.1))

    def _evaluate(self, X):
        g = ((X[:, 2:] - 0.5) ** 2).sum(axis=1)
        c, s = np.cos(X[:, :2] * np.pi / 2), np.sin(X[:, :2] * np.pi / 2)
        r = 1 + g
        return np.column_stack([r * c[:, 0] * c[:, 1], r * c[:, 0] * s[:, 1], r * s[:, 0]]), None


def test_nsga3_converges_on_dtlz2():
    from pymoo.util.ref_dirs import get_reference_directions

    res = run_optimizer("nsga3", DTLZ2(), population=28, iterations=150, seed=0)
    radius = np.linalg.norm(res.F, axis=1)  # the front is the unit sphere's positive octant
    assert len(res.F) >= 20 and np.median(radius) < 1.01 and radius.max() < 1.1
    # against the 28 Das-Dennis directions (p = 6) placed on the front itself
    ideal = get_reference_directions("das-dennis", 3, n_partitions=6)
    ideal = ideal / np.linalg.norm(ideal, axis=1, keepdims=True)
    assert hypervolume(res.F, (1.1, 1.1, 1.1)) > 0.97 * hypervolume(ideal, (1.1, 1.1, 1.1))


def test_sample_points():
    xl, xu = np.array([0.5, 0.0, 2.0]), np.array([1.0, 1.5, 2.5])
    S = sample_points(xl, xu, 64, "sobol", seed=3)
    assert S.shape == (64, 3) and np.all(S >= xl) and np.all(S <= xu)
    np.testing.assert_array_equal(S, sample_points(xl, xu, 64, "sobol", seed=3))
    assert not np.array_equal(S, sample_points(xl, xu, 64, "sobol", seed=4))
    L = sample_points(xl, xu, 10, "lhs", seed=0)
    for j in range(3):  # one point in each tenth of every axis
        strata = np.floor((L[:, j] - xl[j]) / (xu[j] - xl[j]) * 10).astype(int)
        assert sorted(strata) == list(range(10))
    with pytest.raises(ValueError, match="method"):
        sample_points(xl, xu, 4, "grid")


def test_sample_gives_a_front_of_the_points():
    p = SpecProblem(variables={"a": (0.6, 1.2), "alpha": (0.2, 1.2), "s_max": (2.1, 2.4)},
                    objectives=["inv_volume", "gamma_pt", "stroke_range"], resolution=RES)
    s = sample(p, 16, "sobol", seed=0, batch=5)
    assert s.X.shape == (16, 3) and s.evaluations == 16 and len(s.front) >= 1
    F = s.F[s.feasible]
    front = s.F[s.front]
    # no feasible point dominates a front point
    assert not np.any(np.all(F[:, None] <= front[None], axis=2) & np.any(F[:, None] < front[None], axis=2))
    assert s.hypervolume == pytest.approx(hypervolume(front, p.hv_ref))
    c = sample(p, 16, seed=0, batch=5, should_stop=lambda: True)
    assert c.cancelled and c.evaluations == 0
