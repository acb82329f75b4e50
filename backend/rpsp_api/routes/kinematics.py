"""Kinematics: inverse kinematics of a design at many poses (strokes, slider offsets, KCI, feasibility,
violations)."""

from __future__ import annotations

from fastapi import APIRouter
from rpsp_services import mechanics

from ..deps import SettingsDep, check_max
from ..fastpath import ArrayRoute, fast_path, json_response
from ..schemas import InverseKinematicsRequest, InverseKinematicsResponse

router = APIRouter(prefix="/kinematics", tags=["kinematics"], route_class=ArrayRoute)

#: poses computed on the event loop by the fast path (~1 ms of work at 200); larger requests go to the thread pool
INLINE_POSES = 200


@router.post("/inverse", response_model=InverseKinematicsResponse)
@fast_path(inline=lambda req: len(req.poses) <= INLINE_POSES)
def inverse(req: InverseKinematicsRequest, settings: SettingsDep):
    """Strokes, slider offsets, KCI and constraint violations of a design at each pose."""
    check_max(("body", "poses"), "max_poses", len(req.poses), settings.max_poses, "number of poses")
    return json_response(InverseKinematicsResponse,
                         mechanics.inverse_kinematics_arrays(req.design.model_dump(), req.poses))
