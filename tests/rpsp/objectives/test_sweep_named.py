"""The core's sweep at a named resolution keeps the preset's promise as evaluate_design does: each design
refines to its tolerance (the same numbers as evaluate_design and a sweep job's rows), and an explicit grid is
evaluated on exactly that grid."""

from __future__ import annotations

from rpsp.model import make_model
from rpsp.objectives import evaluate_design, sweep

NOKCI = {"kci_min": 0.0}
THIN = (0.7397, 0.0)  # a thin workspace: coarse's 12x16 grid misses 3 %, the preset refines it


def test_named_sweep_equals_evaluate_design_with_its_refinement():
    r = sweep(1, 2, resolution="coarse", params=NOKCI, bounds=((THIN[0], THIN[0]), (0.0, 0.2)), processes=1)
    for ev in r.evaluations:
        ref = evaluate_design(make_model(ev.a, ev.alpha, params=NOKCI), "coarse")
        assert (ev.volume, ev.gamma_pt, ev.volume_error, ev.gamma_pt_error) == \
               (ref.volume, ref.gamma_pt, ref.volume_error, ref.gamma_pt_error)
        assert ev.tolerance_met == ref.tolerance_met is not None and ev.cache_key == ref.cache_key
    thin = r.evaluations[0]
    assert (thin.resolution.n_h, thin.resolution.n_phi) != (12, 16)  # it was refined past coarse's grid


def test_explicit_grid_sweep_is_not_refined():
    r = sweep(1, 1, resolution={"n_h": 12, "n_phi": 16}, params=NOKCI, bounds=((THIN[0], THIN[0]), (0.0, 0.0)),
              processes=1)
    ev = r.evaluations[0]
    assert (ev.resolution.n_h, ev.resolution.n_phi) == (12, 16) and ev.tolerance_met is None
