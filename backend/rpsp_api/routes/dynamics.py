"""Dynamics: inverse dynamics (actuator forces and powers along a trajectory) and forward dynamics (those forces
replayed open-loop)."""

from __future__ import annotations

from fastapi import APIRouter
from rpsp_services import mechanics

from ..deps import SettingsDep, check_max, default_within
from ..fastpath import ArrayRoute, fast_path, json_response
from ..schemas import (ForwardDynamicsRequest, ForwardDynamicsResponse, InverseDynamicsRequest,
                       InverseDynamicsResponse, SampledTrajectory)

router = APIRouter(prefix="/dynamics", tags=["dynamics"], route_class=ArrayRoute)


def _check(req, settings) -> None:
    default_within(req, "n_samples", settings.max_trajectory_samples)
    check_max(("body", "n_samples"), "max_trajectory_samples", req.n_samples, settings.max_trajectory_samples,
              "n_samples")
    if isinstance(req.trajectory, SampledTrajectory):
        check_max(("body", "trajectory", "t"), "max_trajectory_samples", len(req.trajectory.t),
                  settings.max_trajectory_samples, "trajectory samples")


@router.post("/inverse", response_model=InverseDynamicsResponse)
@fast_path()  # in the thread pool: 2,001 samples take tens of milliseconds
def inverse(req: InverseDynamicsRequest, settings: SettingsDep):
    """Actuator forces (N), stroke rates, powers (W), singular instants and constraint violations along a
    trajectory."""
    _check(req, settings)
    return json_response(InverseDynamicsResponse, mechanics.inverse_dynamics_arrays(
        req.design.model_dump(), req.trajectory.model_dump(), req.n_samples))


@router.post("/forward", response_model=ForwardDynamicsResponse)
def forward(req: ForwardDynamicsRequest, settings: SettingsDep):
    """The motion the inverse-dynamics forces produce when applied open-loop, against the reference."""
    _check(req, settings)
    default_within(req, "t_end", settings.max_t_end)
    check_max(("body", "t_end"), "max_t_end", req.t_end, settings.max_t_end, "t_end (s)")
    return mechanics.forward_dynamics(req.design.model_dump(), req.trajectory.model_dump(), req.t_end,
                                       req.n_samples, max_wall_s=settings.max_forward_wall_s)
