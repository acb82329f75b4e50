"""rpsp_services.mechanics: inverse kinematics and dynamics of a design spec, the core's numbers as JSON."""

from __future__ import annotations

import numpy as np
import pytest
from rpsp.dynamics import inverse_dynamics as core_inverse_dynamics
from rpsp.kinematics import inverse_kinematics as core_ik
from rpsp.model import make_model
from rpsp.trajectory import paper_trajectory
from rpsp_services import mechanics
from rpsp_services.errors import InvalidInput

from tests._support import assert_close

DESIGN = {"a": 0.83, "alpha": 0.46}


def test_inverse_kinematics_is_the_cores_with_constraints():
    poses = [[1.9, 0.0, 0.0, 0.0], [1.9, 0.1, -0.05, 0.2], [1.0, 0.0, 0.0, 0.0]]
    out = mechanics.inverse_kinematics(DESIGN, poses)
    ref = core_ik(make_model(0.83, 0.46), np.array(poses))
    assert_close(out["strokes"], ref.strokes, what="strokes")
    assert_close(out["slider_offsets"], ref.slider_offsets, what="slider offsets")
    assert out["feasible"][2] is False and out["violations"][2]  # h = 1 m: strokes far below s_min
    assert len(out["kci"]) == 3 and all(isinstance(v, list) for v in out["violations"])


def test_trajectories():
    paper = mechanics.trajectory_of({"kind": "paper"})
    assert paper.t_end == paper_trajectory().t_end
    t = [0.0, 0.5, 1.0, 1.5]
    q = [[1.9, 0.0, 0.0, 0.0], [1.92, 0.01, 0.0, 0.0], [1.95, 0.02, 0.01, 0.0], [1.9, 0.0, 0.0, 0.0]]
    s = mechanics.trajectory_of({"kind": "samples", "t": t, "q": q})
    assert_close(s(np.array([0.5]))[0][0], q[1], rtol=0, atol=1e-12, what="spline through the samples")
    with pytest.raises(InvalidInput) as e:
        mechanics.trajectory_of({"kind": "samples", "t": [0.0, 1.0, 0.5, 2.0], "q": q})
    assert e.value.loc[:2] == ("body", "trajectory")


def test_inverse_dynamics_is_the_cores():
    out = mechanics.inverse_dynamics(DESIGN, {"kind": "paper"}, 21)
    ref = core_inverse_dynamics(make_model(0.83, 0.46), paper_trajectory(), n_samples=21)
    assert_close(out["forces"], ref.forces, what="forces")
    assert_close(out["power_total"], ref.power_total, what="power")
    assert isinstance(out["violations"], dict) and len(out["t"]) == 21


def test_forward_dynamics_stops_at_its_wall_budget():
    out = mechanics.forward_dynamics(DESIGN, {"kind": "paper"}, 1.0, 11, max_wall_s=0.0)
    assert out["success"] is False and "max_forward_wall_s = 0.0 s" in out["reason"]
