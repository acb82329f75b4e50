"""The sweep's grid builder and its mirror pairs: a sweep over an α grid symmetric about π/4 evaluates only
one design of each pair (a, α) ↔ (a, π/2 − α) (the diagonal α = π/4 once), any other grid every design;
the filter and hypervolume are rpsp.pareto's."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rpsp import pareto
from rpsp.objectives import design_sweep
from rpsp.objectives.design_sweep import design_grid, mirror_sources, sweep

RES = {"n_h": 4, "n_phi": 4}


def test_design_grid_is_linspace_with_both_ends():
    A, AL = design_grid(3, 4, ((0.5, 1.1), (0.0, math.pi / 2)))
    assert A.tolist() == [0.5, 0.8, 1.1]
    assert AL[0] == 0.0 and AL[-1] == math.pi / 2 and len(AL) == 4
    A, AL = design_grid(1, 1, ((0.6, 1.0), (0.2, 1.2)))
    assert A.tolist() == [0.6] and AL.tolist() == [0.2]  # one value: the lower bound


def test_mirror_sources():
    assert mirror_sources(5, (0.0, math.pi / 2)).tolist() == [0, 1, 2, 1, 0]  # middle column α = π/4: itself
    assert mirror_sources(4, (0.3, math.pi / 2 - 0.3)).tolist() == [0, 1, 1, 0]
    assert mirror_sources(4, (0.0, 1.5)) is None  # the mirrors of this grid are not in it
    assert mirror_sources(1, (0.0, math.pi / 2)) is None


@pytest.fixture
def counted(monkeypatch):
    """The (a, α) of every design the sweep evaluates (in this process)."""
    seen: list[tuple[float, float]] = []
    real = design_sweep.evaluate_design

    def counting(model, *args, **kw):
        seen.append((model.a, model.alpha))
        return real(model, *args, **kw)

    monkeypatch.setattr(design_sweep, "evaluate_design", counting)
    return seen


@pytest.mark.parametrize("n_alpha, computed", [(4, 2), (5, 3)])
def test_a_symmetric_sweep_evaluates_only_the_non_mirrored_half(counted, n_alpha, computed):
    r = sweep(2, n_alpha, RES, bounds=((0.7, 0.9), (0.0, math.pi / 2)), processes=1, use_symmetry=True)
    assert len(counted) == 2 * computed == r.n_computed
    A, AL = design_grid(2, n_alpha, ((0.7, 0.9), (0.0, math.pi / 2)))
    assert sorted(counted) == sorted((float(a), float(AL[j])) for a in A for j in range(computed))
    assert r.mirrored.sum() == 2 * (n_alpha - computed)
    assert not r.mirrored[:, :computed].any() and r.mirrored[:, computed:].all()
    for i in range(2):  # each copy carries its own (a, α) and the values of its mirror
        for j in range(computed, n_alpha):
            e, m = r.evaluations[i * n_alpha + j], r.evaluations[i * n_alpha + n_alpha - 1 - j]
            assert (e.a, e.alpha) == (A[i], AL[j]) and (e.volume, e.gamma_pt) == (m.volume, m.gamma_pt)


def test_a_sweep_off_the_symmetry_evaluates_every_design(counted):
    r = sweep(2, 3, RES, bounds=((0.7, 0.9), (0.1, 1.2)), processes=1)
    assert len(counted) == 6 == r.n_computed and not r.mirrored.any()
    counted.clear()
    r = sweep(1, 4, RES, bounds=((0.8, 0.8), (0.0, math.pi / 2)), processes=1)  # symmetric grid: still exact
    assert len(counted) == 4 and not r.mirrored.any()
    with pytest.raises(ValueError, match="use_symmetry"):
        sweep(1, 3, RES, bounds=((0.8, 0.8), (0.1, 1.2)), processes=1, use_symmetry=True)


def test_the_front_is_rpsp_pareto_nondominated():
    from rpsp import optimize

    assert optimize.nondominated is pareto.nondominated and optimize.hypervolume is pareto.hypervolume
    r = sweep(3, 4, "coarse", params={"kci_min": 0.0}, bounds=((0.6, 1.0), (0.0, math.pi / 2)), processes=1)
    ok = np.flatnonzero(~r.empty.ravel())
    F = np.stack([1.0 / r.volume.ravel()[ok], r.gamma_pt.ravel()[ok]], axis=1)
    assert len(ok) > 2 and r.pareto.tolist() == ok[pareto.nondominated(F)].tolist()
