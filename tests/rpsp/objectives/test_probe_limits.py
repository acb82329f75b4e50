"""The probe of a design with a small spherical-joint range stays bounded. Schemathesis found gamma_max values
that divided by zero (5e-324) and then one (1e-3 rad) whose stride-1 probe pass at `coarse` visited 77 million
cells and held 9 GB for minutes; the model now refuses gamma_max < 0.05 rad, where that pass is 1.6 million
cells, and a probe pass over MAX_PROBE_POINTS cells is a ValueError naming gamma_max."""

from __future__ import annotations

import time

import pytest
from rpsp.model import make_model
from rpsp.objectives import evaluate_design, resolve_resolution
from rpsp.objectives import workspace

EMPTY = {"gamma_max": 0.05}  # (0.83, 0.46) with a 0.05 rad joint range: empty, so the probe runs both passes


def test_the_smallest_joint_range_is_evaluated_with_bounded_work():
    for res, most in (("coarse", 1_700_000), ({"n_h": 64, "n_phi": 64}, 2_300_000)):
        t0 = time.perf_counter()
        ev = evaluate_design(make_model(0.83, 0.46, params=EMPTY), resolve_resolution(res))
        assert ev.empty and ev.n_evaluated <= most, (res, ev.n_evaluated)
        assert "violates" in ev.empty_reason
        print(res, ev.n_evaluated, f"{time.perf_counter() - t0:.2f} s")


def test_a_probe_over_the_cap_is_a_clear_error(monkeypatch):
    monkeypatch.setattr(workspace, "MAX_PROBE_POINTS", 1_000_000)  # below the 1.6 M cells of this probe
    with pytest.raises(ValueError, match=r"gamma_max: 0.05 rad is too small for the resolution 12x16"):
        evaluate_design(make_model(0.83, 0.46, params=EMPTY), resolve_resolution("coarse"))


def test_the_report_is_the_same_in_chunks(monkeypatch):
    whole = evaluate_design(make_model(0.83, 0.46, params=EMPTY), resolve_resolution("coarse"))
    monkeypatch.setattr(workspace, "PROBE_CHUNK", 10_000)  # many chunks along φz
    chunked = evaluate_design(make_model(0.83, 0.46, params=EMPTY), resolve_resolution("coarse"))
    assert chunked.empty_reason == whole.empty_reason and chunked.infeasibility == whole.infeasibility
