"""Error bars of V_T and Γ_pt against the stored Monte Carlo references (benchmarks/error_bars.py), and the
named resolutions' tolerance (refinement up to a cost cap, reported)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from rpsp.model import make_model
from rpsp.objectives import REFINEMENT, RESOLUTIONS, TOLERANCES, evaluate_design

DATA = Path(__file__).resolve().parents[3] / "benchmarks" / "data" / "error_reference.json"
REFS = [r for r in json.loads(DATA.read_text())["designs"] if not r["empty"]]


def model_of(r):
    return make_model(r["a"], r["alpha"], params={"kci_min": 0.0} if r["kci"] == "off" else None)


def z(ev, r):
    return ((ev.volume - r["V"]) / math.hypot(ev.volume_error, r["V_sigma"]),
            (ev.gamma_pt - r["G"]) / math.hypot(ev.gamma_pt_error, r["G_sigma"]))


def test_references_are_converged_and_many():
    assert len(REFS) >= 30
    for r in REFS:
        assert r["shell_hits"] == 0, r["name"]           # the sampled box held the whole feasible set
        assert r["V_sigma"] / r["V"] < 0.01 and r["G_sigma"] / r["G"] < 0.01


def test_coarse_error_bars_cover_the_reference_and_are_not_inflated():
    """Every stored design at the coarse grid (exact, no refinement): within 2σ in ≥ 90 % of cases, and the
    median |error|/σ ≥ 0.3 (σ not inflated), for V_T and Γ_pt alike."""
    zs = []
    for r in REFS:
        ev = evaluate_design(model_of(r), dict(RESOLUTIONS["coarse"].to_dict()))
        if not ev.empty:
            zs.append(z(ev, r))
    zs = np.abs(np.array(zs))
    assert len(zs) >= 25
    for k, name in enumerate(("V_T", "Γ_pt")):
        assert np.mean(zs[:, k] <= 2) >= 0.9, (name, np.round(zs[:, k], 2))
        assert np.median(zs[:, k]) >= 0.3, (name, np.round(zs[:, k], 2))


def test_standard_error_bars_on_table_one_and_the_thin_design():
    zs = []
    for r in REFS:
        if r["name"] in ("mogeo_1", "mogeo_2", "mopso_2", "non_optimal", "thin", "small_3"):
            ev = evaluate_design(model_of(r), dict(RESOLUTIONS["standard"].to_dict()))
            zs.append(z(ev, r))
    zs = np.abs(np.array(zs))
    assert len(zs) >= 7
    assert np.mean(zs <= 2) >= 0.9, np.round(zs, 2)


def test_the_thin_design_keeps_the_promise_of_its_preset_or_says_so():
    """(0.7397, 0), KCI off: once 13 % off in V_T at standard without a word; now `coarse` meets its 3 % (refined
    to 16×24) and `standard` either meets its 1 % or says it did not (Γ_pt's 2σ at 40×56 is ~1.4 %: the
    midpoint correction of this thin set is uncertain), with the reached errors; the reference is within 2σ."""
    r = next(r for r in REFS if r["name"] == "thin" and r["kci"] == "off")
    for preset in ("coarse", "standard"):
        ev = evaluate_design(model_of(r), preset)
        assert ev.tolerance == TOLERANCES[preset]
        met = 2 * ev.volume_rel_error <= ev.tolerance and 2 * ev.gamma_pt_rel_error <= ev.tolerance
        assert ev.tolerance_met is met
        if preset == "coarse":
            assert met
        if not met:
            assert ev.resolution == REFINEMENT[preset][-1] and any("not met" in s for s in ev.notes)
        zv, zg = z(ev, r)
        assert abs(zv) <= 2 and abs(zg) <= 2, (preset, zv, zg)
        assert abs(ev.volume / r["V"] - 1) <= ev.tolerance


def test_explicit_grids_are_exact_named_ones_refine_up_to_their_cap():
    m = make_model(1.0227, 0.8568)  # small_3: a near-empty, KCI-limited workspace
    g = evaluate_design(m, {"n_h": 12, "n_phi": 16})
    assert g.resolution == RESOLUTIONS["coarse"] and g.tolerance is None and g.tolerance_met is None
    assert g.volume_error > 0 and g.gamma_pt_error > 0
    n = evaluate_design(m, "coarse")
    assert n.resolution in (RESOLUTIONS["coarse"],) + REFINEMENT["coarse"]
    assert n.tolerance_met is not None
    if n.resolution != RESOLUTIONS["coarse"]:
        assert any("refined from coarse" in s for s in n.notes)
    if n.tolerance_met is False:
        assert any("not met up to the cost cap 24×36" in s for s in n.notes)
    d = n.to_dict()
    for k in ("volume_error", "gamma_pt_error", "volume_rel_error", "gamma_pt_rel_error", "tolerance",
              "tolerance_met", "requested_resolution"):
        assert k in d
    assert d["requested_resolution"] == "coarse" and g.to_dict()["requested_resolution"] == {"n_h": 12, "n_phi": 16}


def test_same_inputs_same_numbers():
    m = make_model(0.83, 0.46)
    a, b = evaluate_design(m, "coarse"), evaluate_design(m, "coarse")
    assert (a.volume, a.gamma_pt, a.volume_error, a.gamma_pt_error) == (b.volume, b.gamma_pt, b.volume_error,
                                                                         b.gamma_pt_error)


@pytest.mark.parametrize("res", ["coarse", {"n_h": 12, "n_phi": 16}])
def test_empty_results_carry_no_error_bar(res):
    ev = evaluate_design(make_model(0.5, math.pi / 4), res)  # KCI-limited: empty
    assert ev.empty and ev.volume_error is None and ev.gamma_pt_error is None
    assert ev.to_dict()["tolerance_met"] is None


def test_named_standard_samples_lambda_on_a_large_workspace_and_stays_honest():
    """(0.5, π/4) KCI off (83,000 weighted cells at 24×36): the named preset evaluates λ_pt on a stratified
    sample (a note says how many poses and the sampling σ), meets its 1 % without refining, and its Γ_pt is
    within 2σ of the Monte Carlo reference; its σ is the full grid's and the sampling's together (larger
    than the grid's alone, within the tolerance's half at 1σ). Same inputs, same numbers; λ_pt(D) = D³·λ_pt(1)
    holds exactly (the sample does not depend on D)."""
    r = next(r for r in REFS if r["name"] == "non_optimal" and r["kci"] == "off")
    m = model_of(r)
    ev = evaluate_design(m, "standard")
    grid = evaluate_design(m, dict(RESOLUTIONS["standard"].to_dict()))
    note = [s for s in ev.notes if s.startswith("λ_pt on a stratified sample")]
    assert len(note) == 1, ev.notes
    n_lam = int(note[0].split(": ")[1].split(" poses")[0].replace(",", ""))
    assert n_lam < 0.5 * ev.n_feasible
    assert ev.resolution == RESOLUTIONS["standard"] and ev.tolerance_met is True
    assert grid.gamma_pt_error < ev.gamma_pt_error <= 0.5 * TOLERANCES["standard"] * ev.gamma_pt
    assert ev.volume == grid.volume and ev.volume_error == grid.volume_error  # V_T is the grid's
    zv, zg = z(ev, r)
    assert abs(zg) <= 2 and abs(zv) <= 2, (zv, zg)
    again = evaluate_design(m, "standard")
    assert (again.gamma_pt, again.gamma_pt_error) == (ev.gamma_pt, ev.gamma_pt_error)
    d2 = evaluate_design(m, "standard", D=2.0)
    assert d2.gamma_pt == pytest.approx(8 * ev.gamma_pt, rel=1e-12)
    assert d2.gamma_pt_error == pytest.approx(8 * ev.gamma_pt_error, rel=1e-9)


def test_small_workspaces_evaluate_lambda_everywhere():
    """Below LAMBDA_SAMPLE_MIN weighted cells every cell gets λ_pt (no sampling note), as on the grid."""
    from rpsp.objectives.evaluate import LAMBDA_SAMPLE_MIN
    ev = evaluate_design(make_model(0.83, 0.46), "coarse")
    assert ev.n_feasible < LAMBDA_SAMPLE_MIN
    assert not any(s.startswith("λ_pt on a stratified sample") for s in ev.notes)
    g = evaluate_design(make_model(0.83, 0.46), dict(RESOLUTIONS["coarse"].to_dict()))
    assert (ev.gamma_pt, ev.gamma_pt_error) == (g.gamma_pt, g.gamma_pt_error)


def test_stratified_sample_is_unbiased_with_honest_sigma_on_a_known_population():
    """The sampler alone on a synthetic heavy-tailed λ (the full path's estimate known exactly): over 40 seeds
    the sampled Γ's errors against the exact population mean lie within 2σ in ≥ 85 % of cases, their mean is
    within 3 standard errors of 0, and the median |error|/σ ≥ 0.3."""
    from rpsp.objectives import evaluate as E
    rng0 = np.random.default_rng(5)
    n = 20_000
    coords = np.stack(np.unravel_index(rng0.permutation(40 ** 3 * 8)[:n], (8, 40, 40, 40)), axis=1)
    x = coords / 40.0
    lam_true = 1.0 + 30.0 * np.exp(-((x[:, 1] - 0.5) ** 2 + (x[:, 2] - 0.3) ** 2) / 0.002) + x[:, 3]
    w = np.ones(n)
    cw = np.cumsum(w)
    zs, errs = [], []
    for seed in range(40):
        rng = np.random.default_rng(seed)
        num, var, *_ = E._stratified_sample(rng, cw, lambda pos: lam_true[pos], 0.03)
        est, sig = num / cw[-1], math.sqrt(var) / cw[-1]
        errs.append(est - lam_true.mean())
        zs.append(errs[-1] / sig)
    zs = np.abs(np.array(zs))
    assert np.mean(zs <= 2) >= 0.85, np.round(zs, 2)
    assert np.median(zs) >= 0.3
    assert abs(np.mean(errs)) <= 3 * np.std(errs) / math.sqrt(len(errs))


def test_where_the_sample_is_not_taken_the_numbers_are_the_grids():
    """(0.5, π/4) KCI off at `coarse`: ~4,000 weighted cells, too few for the sample to pay (it would need
    more than half of them): λ_pt at every cell, the same numbers as the 12×16 grid given explicitly."""
    m = make_model(0.5, math.pi / 4, params={"kci_min": 0.0})
    ev = evaluate_design(m, "coarse")
    g = evaluate_design(m, dict(RESOLUTIONS["coarse"].to_dict()))
    assert ev.resolution == RESOLUTIONS["coarse"]
    assert not any(s.startswith("λ_pt on a stratified sample") for s in ev.notes)
    assert (ev.volume, ev.gamma_pt, ev.gamma_pt_error) == (g.volume, g.gamma_pt, g.gamma_pt_error)
