"""Dependencies (declared once as ``Annotated`` aliases) and the request-limit checks."""

from __future__ import annotations

import secrets
from typing import Annotated, Any

from fastapi import Depends, HTTPException, Request
from fastapi.exceptions import RequestValidationError
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from rpsp_services import Services, Settings

_bearer = HTTPBearer(auto_error=False, description="Needed only when the server sets RPSP_API_TOKEN.")


def get_services(request: Request) -> Services:
    return request.app.state.services


def get_settings(request: Request) -> Settings:
    return request.app.state.services.settings


ServicesDep = Annotated[Services, Depends(get_services)]
SettingsDep = Annotated[Settings, Depends(get_settings)]


def require_token(settings: SettingsDep,
                  cred: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]) -> None:
    if not settings.api_token:
        return
    if cred is None or not secrets.compare_digest(cred.credentials.encode(), settings.api_token.encode()):
        raise HTTPException(401, "missing or wrong bearer token", headers={"WWW-Authenticate": "Bearer"})


def client_id(request: Request) -> str:
    return request.client.host if request.client else "unknown"


ClientDep = Annotated[str, Depends(client_id)]


def limit_error(loc: tuple, limit: str, value: Any, maximum: Any, what: str) -> RequestValidationError:
    return RequestValidationError([{
        "type": "limit_exceeded", "loc": loc,
        "msg": f"{what}: {value} exceeds the server limit {limit} = {maximum}",
        "input": value, "ctx": {"limit": limit, "max": maximum}}])


def default_within(req, name: str, maximum: int | float) -> None:
    """A field the client left out takes its default, capped at the server's limit (the document states
    the capped default: ``rpsp_api.main._limits_into_document``); a value the client gave is checked."""
    if name not in req.model_fields_set and getattr(req, name) > maximum:
        setattr(req, name, type(getattr(req, name))(maximum))


def fitting_resolutions(settings: Settings) -> list[str]:
    """The named resolutions within max_n_h / max_n_phi, coarsest first."""
    from rpsp.objectives import RESOLUTIONS

    fit = [(r.n_h * r.n_phi, n) for n, r in RESOLUTIONS.items()
           if r.n_h <= settings.max_n_h and r.n_phi <= settings.max_n_phi]
    return [n for _, n in sorted(fit)]


def default_resolution(req, settings: Settings) -> None:
    """A left-out resolution is the default ('standard'), or the finest named one under the server's grid
    limits when 'standard' does not fit (the document states the same default)."""
    fit = fitting_resolutions(settings)
    if "resolution" not in req.model_fields_set and isinstance(req.resolution, str) and fit \
            and req.resolution not in fit:
        req.resolution = fit[-1]


def check_max(loc: tuple, limit: str, value: int | float, maximum: int | float, what: str) -> None:
    if value > maximum:
        raise limit_error(loc, limit, value, maximum, what)


def check_resolution(settings: Settings, resolution: Any, loc: tuple = ("body", "resolution")) -> None:
    """Explicit grids are capped by max_n_h / max_n_phi; named ones by the core's own table."""
    if isinstance(resolution, str):
        from rpsp.objectives import RESOLUTIONS

        r = RESOLUTIONS.get(resolution)
        if r is None:
            return
        n_h, n_phi = int(r.n_h), int(r.n_phi)
    else:
        n_h, n_phi = int(resolution.n_h), int(resolution.n_phi)
    check_max(loc + ("n_h",), "max_n_h", n_h, settings.max_n_h, "resolution n_h")
    check_max(loc + ("n_phi",), "max_n_phi", n_phi, settings.max_n_phi, "resolution n_phi")


def check_spec_limits(spec, settings) -> None:
    """A spec's duty cycles within max_trajectory_samples (n_samples defaulted to the cap, sampled
    trajectories' length checked): POST /designs/check and N-variable jobs."""
    from .schemas import SampledTrajectory

    for i, cycle in enumerate(spec.duty_cycles if spec is not None else []):
        default_within(cycle, "n_samples", settings.max_trajectory_samples)
        check_max(("body", "spec", "duty_cycles", i, "n_samples"), "max_trajectory_samples", cycle.n_samples,
                  settings.max_trajectory_samples, "n_samples")
        if isinstance(cycle.trajectory, SampledTrajectory):
            check_max(("body", "spec", "duty_cycles", i, "trajectory", "t"), "max_trajectory_samples",
                      len(cycle.trajectory.t), settings.max_trajectory_samples, "trajectory samples")
