"""Kinematics: inverse kinematics of a design at many poses (strokes, slider offsets, KCI, feasibility,
violations)."""

from __future__ import annotations

from fastapi import APIRouter
from rpsp_services import mechanics

from ..deps import SettingsDep, check_max
from ..schemas import InverseKinematicsRequest, InverseKinematicsResponse

router = APIRouter(prefix="/kinematics", tags=["kinematics"])


@router.post("/inverse", response_model=InverseKinematicsResponse)
def inverse(req: InverseKinematicsRequest, settings: SettingsDep):
    """Strokes, slider offsets, KCI and constraint violations of a design at each pose."""
    check_max(("body", "poses"), "max_poses", len(req.poses), settings.max_poses, "number of poses")
    return mechanics.inverse_kinematics(req.design.model_dump(), req.poses)
