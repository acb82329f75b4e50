"""Designs: evaluate one design's objectives (V_T, Γ_pt, through the cache), the parameter table and presets, the
workspace slice at one heave, and the check of a design against a specification (envelope, duty cycles,
actuator limits)."""

from __future__ import annotations

from fastapi import APIRouter
from rpsp_services import design_check, evaluation, slices, specs

from ..deps import (ServicesDep, SettingsDep, check_max, check_resolution, check_spec_limits, default_resolution,
                    default_within)
from ..schemas import (DesignCheck, DesignCheckRequest, Evaluation, EvaluateRequest, ParametersResponse, WorkspaceSlice, WorkspaceSliceRequest)

router = APIRouter(prefix="/designs", tags=["designs"])


@router.post("/evaluate", response_model=Evaluation)
def evaluate(req: EvaluateRequest, services: ServicesDep, settings: SettingsDep):
    """A design's objectives (workspace volume, 1/V_T, Γ_pt, ...), served from the cache when known."""
    default_resolution(req, settings)
    check_resolution(settings, req.resolution)
    resolution = req.resolution if isinstance(req.resolution, str) else req.resolution.model_dump()
    return evaluation.evaluate_one(req.design.model_dump(), resolution, services.cache,
                                   compute=services.sync_compute)


@router.post("/workspace", response_model=WorkspaceSlice)
def workspace(req: WorkspaceSliceRequest, services: ServicesDep, settings: SettingsDep):
    """The orientation workspace at heave h: every feasible [phi_x, phi_y, phi_z] cell with its λ_pt,
    served from the cache when known."""
    default_within(req, "n_phi", settings.max_n_phi)
    check_max(("body", "n_phi"), "max_n_phi", req.n_phi, settings.max_n_phi, "n_phi")
    return slices.workspace_slice(req.design.model_dump(), req.h, req.n_phi, services.cache)


@router.get("/parameters", response_model=ParametersResponse)
def parameters():
    """Every model parameter with its unit and description, and the presets' values."""
    return specs.parameters_table()


@router.post("/check", response_model=DesignCheck)
def check(req: DesignCheckRequest, services: ServicesDep, settings: SettingsDep):
    """A design against a specification: is the envelope inside the workspace (with a signed margin), and per
    duty cycle the actuator sizing (peak and RMS forces, peak speeds, powers, energy per cycle), KCI,
    singularities, constraint violations and exceeded limits, from the same inverse dynamics as
    /dynamics/inverse; one verdict ``meets_spec`` with its reasons. Served from the cache when known."""
    check_spec_limits(req.spec, settings)
    return design_check.check_design(req.design.model_dump(), req.spec.model_dump(exclude_none=True),
                                     services.cache)
